// File: simulated_take.h
// -----------------------------------------------------------------------------
// Test and benchmark fixture: a simulated take arranged as the fusion sees it,
// one frame pointer per device for every capture of the ground truth (nullptr
// where the device dropped it), with the true extrinsics. Shared by
// tests/fusion/robust_fusion_test.cc and benchmarks/robust_fusion_benchmark.cc.
//
// Example:
//   const testing::SimulatedTake take = testing::SimulateTake(*PresetByName("turning"));
//   RobustFuser fuser(take.devices);
//   for (std::size_t k = 0; k < take.frames.size(); ++k) fuser.Fuse(take.frames[k], take.Timestamp(k));
#pragma once

#include "kinmocap/fusion/robust_fusion.h"
#include "kinmocap/sim/simulator.h"

#include <chrono>
#include <cstddef>
#include <vector>

namespace kinmocap::testing {

struct SimulatedTake {
  SimulationResult result;
  std::vector<DeviceGeometry> devices;                  // true extrinsics, session order
  std::vector<Rigid3d> master_color_from_device_depth;  // the same transforms
  std::vector<std::vector<const BodyFrame*>> frames;    // per truth sample, per device (nullptr: dropped)

  // The master timestamp of truth sample k (the set time the fusion gets).
  std::chrono::microseconds Timestamp(std::size_t k) const {
    return result.truth.samples[k].master_timestamp;
  }
};

inline SimulatedTake SimulateTake(const SimulatorOptions& options) {
  SimulatedTake take;
  take.result = Simulate(options);
  const GroundTruth& truth = take.result.truth;
  const int num_devices = static_cast<int>(take.result.streams.size());
  for (int d = 0; d < num_devices; ++d) {
    // True extrinsics: device depth -> master depth -> master colour.
    const Rigid3d t = truth.master_color_from_master_depth * truth.devices[d].master_depth_from_device_depth;
    take.master_color_from_device_depth.push_back(t);
    take.devices.push_back({t, options.rig.depth_mode});
  }
  std::vector<std::size_t> next(num_devices, 0);
  for (const TruthSample& sample : truth.samples) {
    std::vector<const BodyFrame*>& set = take.frames.emplace_back(num_devices, nullptr);
    for (int d = 0; d < num_devices; ++d) {
      const std::vector<BodyFrame>& stream = take.result.streams[d].frames;
      if (sample.devices[d].dropped || next[d] >= stream.size()) continue;
      if (stream[next[d]].device_timestamp != sample.devices[d].device_timestamp) continue;
      set[d] = &stream[next[d]++];
    }
  }
  return take;
}

}  // namespace kinmocap::testing
