#include "kinmocap/io/bvh_writer.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/io/number_text.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace kinmocap {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
constexpr double kMinEndSiteMm = 20.0;

constexpr int kDecimals = 6;

void AppendVector(std::string* out, const Eigen::Vector3d& v) {
  for (int axis = 0; axis < 3; ++axis) {
    if (axis > 0) out->push_back(' ');
    AppendFixed(out, v[axis], kDecimals);
  }
}

std::vector<int> Children(int joint) {
  std::vector<int> children;
  for (int j = 0; j < kNumJoints; ++j) {
    const std::optional<JointId> parent = JointParent(AllJoints()[j]);
    if (parent && Index(*parent) == joint) children.push_back(j);
  }
  return children;
}

// HIERARCHY, depth-first in SDK index order; `order` receives the joints in channel order.
void AppendJoint(std::string* out,
                 int joint,
                 int depth,
                 const SkeletonAnimation& animation,
                 double units_per_mm,
                 std::vector<int>* order) {
  const std::string indent(static_cast<std::size_t>(2 * depth), ' ');
  out->append(indent)
      .append(depth == 0 ? "ROOT " : "JOINT ")
      .append(JointName(AllJoints()[joint]))
      .append("\n");
  out->append(indent).append("{\n");
  out->append(indent).append("  OFFSET ");
  AppendVector(out, animation.rest_offset_mm[joint] * units_per_mm);
  out->append("\n").append(indent);
  out->append(depth == 0 ? "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
                         : "  CHANNELS 3 Zrotation Yrotation Xrotation\n");
  order->push_back(joint);
  const std::vector<int> children = Children(joint);
  for (int child : children) AppendJoint(out, child, depth + 1, animation, units_per_mm, order);
  if (children.empty()) {
    out->append(indent)
        .append("  End Site\n")
        .append(indent)
        .append("  {\n")
        .append(indent)
        .append("    OFFSET ");
    AppendVector(out, BvhEndSiteOffsetMm(animation.rest_offset_mm[joint]) * units_per_mm);
    out->append("\n").append(indent).append("  }\n");
  }
  out->append(indent).append("}\n");
}

// The angle equal to `angle` modulo 360 that is closest to `previous`.
double Unwrap(double angle, double previous) {
  return angle - 360.0 * std::round((angle - previous) / 360.0);
}

// Of the two Z-Y-X angle triples of a rotation, (z, y, x) and (z + 180, 180 - y, x + 180), the one
// closest to the previous frame's, each angle unwrapped: the channels stay continuous.
Eigen::Vector3d ContinuousZyx(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& previous) {
  const Eigen::Vector3d first = ZyxEulerDegrees(rotation);
  const Eigen::Vector3d second(first[0] + 180.0, 180.0 - first[1], first[2] + 180.0);
  Eigen::Vector3d best = first;
  double best_distance = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& candidate : {first, second}) {
    Eigen::Vector3d unwrapped;
    for (int k = 0; k < 3; ++k) unwrapped[k] = Unwrap(candidate[k], previous[k]);
    const double distance = (unwrapped - previous).cwiseAbs().sum();
    if (distance < best_distance) {
      best_distance = distance;
      best = unwrapped;
    }
  }
  return best;
}

}  // namespace

Eigen::Vector3d BvhEndSiteOffsetMm(const Eigen::Vector3d& bone_mm) {
  const double length = std::max(kMinEndSiteMm, 0.25 * bone_mm.norm());
  const Eigen::Vector3d along =
      bone_mm.norm() > 1e-9 ? Eigen::Vector3d(bone_mm.normalized()) : Eigen::Vector3d::UnitY();
  return along * length;
}

std::string_view BvhLengthUnitName(BvhLengthUnit unit) {
  switch (unit) {
    case BvhLengthUnit::kMillimetre:
      return "mm";
    case BvhLengthUnit::kCentimetre:
      return "cm";
    case BvhLengthUnit::kMetre:
      return "m";
  }
  return "?";
}

std::optional<BvhLengthUnit> BvhLengthUnitFromName(std::string_view name) {
  for (BvhLengthUnit unit : {BvhLengthUnit::kMillimetre, BvhLengthUnit::kCentimetre, BvhLengthUnit::kMetre}) {
    if (name == BvhLengthUnitName(unit)) return unit;
  }
  return std::nullopt;
}

double MillimetresPerUnit(BvhLengthUnit unit) {
  switch (unit) {
    case BvhLengthUnit::kMillimetre:
      return 1.0;
    case BvhLengthUnit::kCentimetre:
      return 10.0;
    case BvhLengthUnit::kMetre:
      return 1000.0;
  }
  return 1.0;
}

void BvhWriteOptions::Check() const {
  THROW_CHECK(std::isfinite(frame_time_s) && frame_time_s > 0.0 && frame_time_s <= 10.0,
              "frame_time_s must be in (0, 10]");
}

Eigen::Vector3d ZyxEulerDegrees(const Eigen::Quaterniond& rotation) {
  const Eigen::Matrix3d r = rotation.normalized().toRotationMatrix();
  const double sin_y = std::clamp(-r(2, 0), -1.0, 1.0);
  const double y = std::asin(sin_y);
  double z = 0.0;
  double x = 0.0;
  if (std::abs(sin_y) < 1.0 - 1e-12) {
    z = std::atan2(r(1, 0), r(0, 0));
    x = std::atan2(r(2, 1), r(2, 2));
  } else {  // gimbal lock: only z - x (or z + x) is defined; put it all in z
    z = std::atan2(-r(0, 1), r(1, 1));
  }
  return Eigen::Vector3d(z, y, x) * kDegPerRad;
}

std::string BvhToText(const SkeletonAnimation& animation, const BvhWriteOptions& options) {
  options.Check();
  THROW_CHECK(!animation.frames.empty(), "BvhToText: no frames");
  const double units_per_mm = 1.0 / MillimetresPerUnit(options.length_unit);
  std::string out = "HIERARCHY\n";
  std::vector<int> order;
  AppendJoint(&out, Index(JointId::kPelvis), 0, animation, units_per_mm, &order);
  out += "MOTION\nFrames: " + std::to_string(animation.frames.size()) + "\nFrame Time: ";
  AppendFixed(&out, options.frame_time_s, kDecimals);
  out += "\n";
  std::vector<Eigen::Vector3d> previous(kNumJoints, Eigen::Vector3d::Zero());
  for (const SkeletonAnimation::Pose& pose : animation.frames) {
    AppendVector(&out, pose.root_position_mm * units_per_mm);
    for (int joint : order) {
      const Eigen::Vector3d angles = ContinuousZyx(pose.local_rotation[joint], previous[joint]);
      previous[joint] = angles;
      out.push_back(' ');
      AppendVector(&out, angles);
    }
    out.push_back('\n');
  }
  return out;
}

Status WriteBvhFile(const std::filesystem::path& path,
                    const SkeletonAnimation& animation,
                    const BvhWriteOptions& options) {
  if (animation.frames.empty()) return InvalidArgumentError("'" + path.string() + "': no frames to write");
  return WriteFileAtomically(path, BvhToText(animation, options));
}

}  // namespace kinmocap
