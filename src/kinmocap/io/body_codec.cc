#include "kinmocap/io/body_codec.h"

#include <cmath>

namespace kinmocap::internal {
namespace {

constexpr std::size_t kJointBytes = 7 * 4 + 1;
static_assert(kBodyStreamBodyBytes == 4 + kNumJoints * kJointBytes);

bool IsFinite(const Eigen::Vector3f& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}
bool IsFinite(const Eigen::Quaternionf& q) {
  return std::isfinite(q.w()) && std::isfinite(q.x()) && std::isfinite(q.y()) && std::isfinite(q.z());
}

}  // namespace

unsigned char* EncodeBody(const Body& body, unsigned char* p) {
  p = StoreLe<std::uint32_t>(p, body.id);
  for (const Joint& joint : body.joints) {
    p = StoreF32(p, joint.position_mm.x());
    p = StoreF32(p, joint.position_mm.y());
    p = StoreF32(p, joint.position_mm.z());
    p = StoreF32(p, joint.orientation.w());
    p = StoreF32(p, joint.orientation.x());
    p = StoreF32(p, joint.orientation.y());
    p = StoreF32(p, joint.orientation.z());
    *p++ = static_cast<unsigned char>(joint.confidence);
  }
  return p;
}

std::optional<BodyDecodeError> DecodeBody(const unsigned char* p, Body* body) {
  const unsigned char* const begin = p;
  body->id = LoadLe<std::uint32_t>(p);
  p += 4;
  for (int j = 0; j < kNumJoints; ++j) {
    Joint& joint = body->joints[j];
    joint.position_mm = Eigen::Vector3f(LoadF32(p), LoadF32(p + 4), LoadF32(p + 8));
    joint.orientation =
        Eigen::Quaternionf(LoadF32(p + 12), LoadF32(p + 16), LoadF32(p + 20), LoadF32(p + 24));
    const auto name = [j] { return "joint " + std::string(JointName(JointFromIndex(j))); };
    const unsigned char confidence = p[28];
    if (confidence >= kNumConfidenceLevels) {
      return BodyDecodeError{j,
                             static_cast<std::size_t>(p + 28 - begin),
                             name() + ": confidence " + std::to_string(confidence) + " not in 0..3"};
    }
    joint.confidence = static_cast<Confidence>(confidence);
    if (!IsFinite(joint.position_mm) || !IsFinite(joint.orientation)) {
      return BodyDecodeError{
          j, static_cast<std::size_t>(p - begin), name() + ": position or orientation is not finite"};
    }
    p += kJointBytes;
  }
  return std::nullopt;
}

}  // namespace kinmocap::internal
