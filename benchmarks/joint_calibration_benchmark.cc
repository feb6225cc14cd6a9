// Joint-based extrinsic calibration (calib/joint_calibration.h) of a 3-device rig from
// synchronized sets of the synthetic walking-person fixture (tests/calib/synthetic_joint_rig.h):
// 30 % of device 1's frames and all of device 2's frames left/right swapped, 4 % outlier joints.
// Goal (issue 3 §8): 3,000 sets in < 1 s on one core. Items = synchronized sets.
#include "kinmocap/calib/joint_calibration.h"
#include "kinmocap/calib/kabsch.h"
#include "kinmocap/sync/synchronizer.h"

#include "../tests/calib/synthetic_joint_rig.h"

#include <benchmark/benchmark.h>

namespace kinmocap {
namespace {

void BM_CalibrateFromJoints(benchmark::State& state) {
  testing::SyntheticJointRigOptions rig_options;
  rig_options.num_frames = static_cast<int>(state.range(0));
  for (testing::SyntheticDevice& device : rig_options.devices) device.drop_fraction = 0.0;
  const testing::SyntheticJointRig rig = testing::MakeSyntheticJointRig(rig_options);
  const std::vector<SyncedSet> sets = Synchronize(rig.streams, SyncOptions{}).sets;
  double worst_mm = 0.0;
  double worst_deg = 0.0;
  for (auto _ : state) {
    StatusOr<RigCalibration> calibration = CalibrateFromJoints(rig.streams, sets, JointCalibrationOptions{});
    if (!calibration.ok()) {
      state.SkipWithError(calibration.status().ToString().c_str());
      return;
    }
    for (int d = 1; d < 3; ++d) {
      worst_mm = std::max(worst_mm,
                          TranslationDistanceMm(calibration->devices[d].master_depth_from_device_depth,
                                                rig.master_depth_from_device_depth[d]));
      worst_deg = std::max(worst_deg,
                           RotationDistanceDeg(calibration->devices[d].master_depth_from_device_depth,
                                               rig.master_depth_from_device_depth[d]));
    }
    benchmark::DoNotOptimize(calibration);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(sets.size()));
  state.counters["error_mm"] = worst_mm;
  state.counters["error_deg"] = worst_deg;
}
BENCHMARK(BM_CalibrateFromJoints)->Arg(300)->Arg(3000)->Unit(benchmark::kMillisecond);

void BM_FitRigidTransform(benchmark::State& state) {
  testing::SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 1;
  const testing::SyntheticJointRig rig = testing::MakeSyntheticJointRig(rig_options);
  std::vector<Eigen::Vector3d> source;
  std::vector<Eigen::Vector3d> target;
  const Rigid3d& truth = rig.master_depth_from_device_depth[1];
  for (const Joint& joint : rig.streams[1].frames[0].bodies.back().joints) {
    source.push_back(joint.position_mm.cast<double>());
    target.push_back(truth * source.back());
  }
  source.resize(static_cast<std::size_t>(state.range(0)), source.back());
  target.resize(source.size(), target.back());
  for (auto _ : state) benchmark::DoNotOptimize(FitRigidTransform(source, target));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_FitRigidTransform)->Arg(25);

}  // namespace
}  // namespace kinmocap
