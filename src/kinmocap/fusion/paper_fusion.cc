#include "kinmocap/fusion/paper_fusion.h"

#include "kinmocap/fusion/body_selection.h"
#include "kinmocap/util/check.h"

namespace kinmocap {
namespace {

void ResizeStats(std::size_t num_devices, FusionStats& stats) {
  if (stats.num_sets_present.size() >= num_devices) return;
  stats.num_sets_present.resize(num_devices, 0);
  stats.num_bodies_selected.resize(num_devices, 0);
  stats.num_reference.resize(num_devices, 0);
  stats.num_joints_contributed.resize(num_devices, 0);
  stats.num_joints_outranked.resize(num_devices, 0);
}

}  // namespace

std::string_view FusionMethodName(FusionMethod method) {
  switch (method) {
    case FusionMethod::kPaper:
      return "paper";
    case FusionMethod::kKinmocap:
      return "kinmocap";
  }
  return "invalid";
}

std::optional<FusionMethod> FusionMethodFromName(std::string_view name) {
  if (name == "paper") return FusionMethod::kPaper;
  if (name == "kinmocap") return FusionMethod::kKinmocap;
  return std::nullopt;
}

void FusionOptions::Check() const {
  THROW_CHECK(method == FusionMethod::kPaper || method == FusionMethod::kKinmocap, "unknown fusion method");
  THROW_CHECK_GE(static_cast<int>(min_confidence),
                 static_cast<int>(Confidence::kLow),
                 "min_confidence must be LOW, MEDIUM or HIGH");
  THROW_CHECK_LE(static_cast<int>(min_confidence),
                 static_cast<int>(Confidence::kHigh),
                 "min_confidence must be LOW, MEDIUM or HIGH");
}

std::vector<Rigid3d> MasterColorFromDeviceDepth(const RigCalibration& rig) {
  std::vector<Rigid3d> out;
  out.reserve(rig.devices.size());
  for (std::size_t d = 0; d < rig.devices.size(); ++d) out.push_back(rig.MasterColorFromDeviceDepth(d));
  return out;
}

std::vector<const BodyFrame*> FramesOfSet(const SyncedSet& set, const std::vector<DeviceStream>& streams) {
  THROW_CHECK_EQ(set.frame_index.size(), streams.size(), "synced set and streams disagree in device count");
  std::vector<const BodyFrame*> frames(streams.size(), nullptr);
  for (std::size_t d = 0; d < streams.size(); ++d) {
    if (!set.frame_index[d]) continue;
    THROW_CHECK_LT(*set.frame_index[d], streams[d].frames.size(), "synced set frame index out of range");
    frames[d] = &streams[d].frames[*set.frame_index[d]];
  }
  return frames;
}

FusedBody FuseBodiesPaper(const std::vector<const Body*>& bodies_in_master_color,
                          const FusionOptions& options) {
  const std::size_t num_devices = bodies_in_master_color.size();
  THROW_CHECK_LE(num_devices, static_cast<std::size_t>(kMaxDevices), "too many devices for provenance masks");
  FusedBody fused;
  for (int j = 0; j < kNumJoints; ++j) {
    // The highest usable level present among the devices.
    Confidence level = Confidence::kNone;
    for (const Body* body : bodies_in_master_color) {
      if (body == nullptr) continue;
      const Confidence c = body->joints[j].confidence;
      if (c >= options.min_confidence && c > level) level = c;
    }
    FusedJoint& out = fused.joints[j];
    if (level == Confidence::kNone) continue;  // explicit NONE joint, zero provenance (P10)

    Eigen::Vector3f position_sum = Eigen::Vector3f::Zero();
    Eigen::Vector4f orientation_sum = Eigen::Vector4f::Zero();
    Eigen::Vector4f orientation_reference = Eigen::Vector4f::Zero();
    int count = 0;
    for (std::size_t d = 0; d < num_devices; ++d) {
      const Body* body = bodies_in_master_color[d];
      if (body == nullptr) continue;
      const Joint& joint = body->joints[j];
      if (joint.confidence != level) {
        if (joint.confidence >= options.min_confidence) out.rejected_devices |= 1u << d;
        continue;
      }
      out.contributing_devices |= 1u << d;
      position_sum += joint.position_mm;
      Eigen::Vector4f q = joint.orientation.coeffs();
      if (count == 0) {
        orientation_reference = q;
      } else if (q.dot(orientation_reference) < 0.0f) {
        q = -q;  // q and -q are the same rotation: align before averaging (P7)
      }
      orientation_sum += q;
      ++count;
    }
    out.confidence = level;
    out.position_mm = position_sum / static_cast<float>(count);
    // Every aligned term has a positive dot with the reference, so the sum is never zero.
    orientation_sum.normalize();
    if (orientation_sum.w() < 0.0f) orientation_sum = -orientation_sum;  // Eigen coeffs are (x, y, z, w)
    out.orientation = Eigen::Quaternionf(orientation_sum);
  }
  return fused;
}

FusedFrame FusePaper(const std::vector<const BodyFrame*>& frames,
                     const std::vector<Rigid3d>& master_color_from_device_depth,
                     std::chrono::microseconds timestamp,
                     const FusionOptions& options,
                     FusionStats* stats) {
  options.Check();
  THROW_CHECK_EQ(frames.size(),
                 master_color_from_device_depth.size(),
                 "one master_color_from_device_depth transform per device");
  THROW_CHECK_LE(
      frames.size(), static_cast<std::size_t>(kMaxDevices), "too many devices for provenance masks");
  const std::size_t num_devices = frames.size();

  FusedFrame fused;
  fused.timestamp = timestamp;
  for (std::size_t d = 0; d < num_devices; ++d) {
    if (frames[d] != nullptr) fused.devices_present |= 1u << d;
  }

  const BodySelection selection =
      SelectOneBodyPerDevice(frames, master_color_from_device_depth, options.min_confidence);

  if (stats != nullptr) {
    ResizeStats(num_devices, *stats);
    ++stats->num_sets;
    for (std::size_t d = 0; d < num_devices; ++d) {
      if (frames[d] != nullptr) ++stats->num_sets_present[d];
      if (selection.body_index[d]) ++stats->num_bodies_selected[d];
    }
    if (selection.reference_device >= 0) ++stats->num_reference[selection.reference_device];
  }

  if (selection.reference_device < 0) {
    if (stats != nullptr) ++stats->num_sets_without_body;
    return fused;
  }

  std::vector<Body> transformed(num_devices);
  std::vector<const Body*> bodies(num_devices, nullptr);
  for (std::size_t d = 0; d < num_devices; ++d) {
    if (!selection.body_index[d]) continue;
    transformed[d] =
        TransformBody(master_color_from_device_depth[d], frames[d]->bodies[*selection.body_index[d]]);
    bodies[d] = &transformed[d];
  }
  fused.bodies.push_back(FuseBodiesPaper(bodies, options));

  if (stats != nullptr) {
    for (const FusedJoint& joint : fused.bodies.front().joints) {
      ++stats->num_joints_by_confidence[static_cast<int>(joint.confidence)];
      for (std::size_t d = 0; d < num_devices; ++d) {
        if (joint.Contributed(static_cast<int>(d))) ++stats->num_joints_contributed[d];
        if ((joint.rejected_devices >> d) & 1u) ++stats->num_joints_outranked[d];
      }
    }
  }
  return fused;
}

FusedFrame Fuse(const std::vector<const BodyFrame*>& frames,
                const std::vector<Rigid3d>& master_color_from_device_depth,
                std::chrono::microseconds timestamp,
                const FusionOptions& options,
                FusionStats* stats) {
  options.Check();
  switch (options.method) {
    case FusionMethod::kPaper:
      return FusePaper(frames, master_color_from_device_depth, timestamp, options, stats);
    case FusionMethod::kKinmocap:
      THROW_CHECK(
          false, "FusionMethod::kKinmocap keeps state across sets: use RobustFuser (fusion/robust_fusion.h)");
  }
  THROW_CHECK(false, "unknown fusion method");
  return FusedFrame();
}

}  // namespace kinmocap
