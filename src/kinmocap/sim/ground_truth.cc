#include "kinmocap/sim/ground_truth.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cstdlib>

namespace kinmocap {
namespace {

JointPositions Transform(const Rigid3d& target_from_world, const JointPositions& joints_in_world) {
  JointPositions out;
  for (int j = 0; j < kNumJoints; ++j) out[j] = target_from_world * joints_in_world[j];
  return out;
}

}  // namespace

std::optional<size_t> GroundTruth::FindSample(std::chrono::microseconds master_timestamp,
                                              std::chrono::microseconds tolerance) const {
  if (samples.empty()) return std::nullopt;
  auto it = std::lower_bound(
      samples.begin(),
      samples.end(),
      master_timestamp,
      [](const TruthSample& s, std::chrono::microseconds t) { return s.master_timestamp < t; });
  std::optional<size_t> best;
  std::int64_t best_error = 0;
  for (auto candidate : {it, it == samples.begin() ? it : it - 1}) {
    if (candidate == samples.end()) continue;
    const std::int64_t error = std::llabs((candidate->master_timestamp - master_timestamp).count());
    if (error <= tolerance.count() && (!best || error < best_error)) {
      best = static_cast<size_t>(candidate - samples.begin());
      best_error = error;
    }
  }
  return best;
}

const PhaseGroundTruth* GroundTruth::PhaseAt(std::chrono::microseconds master_timestamp) const {
  for (const PhaseGroundTruth& phase : phases) {
    if (master_timestamp >= phase.start && master_timestamp < phase.end) return &phase;
  }
  return nullptr;
}

const JointPositions& TrueJointsInWorld(const GroundTruth& truth, size_t sample_index, int person) {
  THROW_CHECK_LT(sample_index, truth.samples.size(), "truth sample index");
  const TruthSample& sample = truth.samples[sample_index];
  THROW_CHECK_GE(person, 0, "person index");
  THROW_CHECK_LT(person, static_cast<int>(sample.joints_in_world_mm.size()), "person index");
  return sample.joints_in_world_mm[person];
}

JointPositions TrueJointsInDeviceDepth(const GroundTruth& truth,
                                       size_t sample_index,
                                       int person,
                                       int device) {
  THROW_CHECK_GE(device, 0, "device index");
  THROW_CHECK_LT(device, static_cast<int>(truth.devices.size()), "device index");
  return Transform(truth.devices[device].world_from_device_depth.Inverse(),
                   TrueJointsInWorld(truth, sample_index, person));
}

JointPositions TrueJointsInMasterColor(const GroundTruth& truth, size_t sample_index, int person) {
  return TrueJointsInMasterColor(truth, TrueJointsInWorld(truth, sample_index, person));
}

JointPositions TrueJointsInMasterColor(const GroundTruth& truth, const JointPositions& joints_in_world_mm) {
  THROW_CHECK(!truth.devices.empty(), "truth has no devices");
  const Rigid3d master_color_from_world =
      truth.master_color_from_master_depth * truth.devices[0].world_from_device_depth.Inverse();
  return Transform(master_color_from_world, joints_in_world_mm);
}

RigCalibration TrueRigCalibration(const GroundTruth& truth) {
  RigCalibration rig;
  rig.master_color_from_master_depth = truth.master_color_from_master_depth;
  for (const DeviceGroundTruth& device : truth.devices) {
    DeviceExtrinsics extrinsics;
    extrinsics.serial = device.serial;
    extrinsics.role = device.role;
    extrinsics.master_depth_from_device_depth = device.master_depth_from_device_depth;
    extrinsics.method = "truth";
    rig.devices.push_back(extrinsics);
  }
  return rig;
}

}  // namespace kinmocap
