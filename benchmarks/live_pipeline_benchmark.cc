// The latency the live pipeline adds (issue 15 goal: p99 <= 2 ms for 4 devices x 2 people on the 2-core
// machine; the frame budget at 30 fps is 33.3 ms): from the arrival of the last body frame of a
// synchronized set to its fused frame (robust fusion, causal filter, joint and clinical angles, 2-D
// projections) ready for the sinks — OnlineSynchronizer::Add + Poll + LiveFusion::Fuse, the work
// pipeline/live_capture.h does on its thread per set (the session store's appends are not in it: they
// only move the frame into the writer's pending batch).
// Inputs: the "two_people" simulated take (one person walks around a second who squats, occlusions, id
// changes, frame drops) on a ring of N devices, 20 s, delivered interleaved as live trackers deliver
// (per-device latency 15 + 3 d ms, 0-6 ms noise). Each iteration replays the whole take through a fresh
// synchronizer and fusion; counters give the percentiles of the per-set times over every set that left
// complete at the arrival of its last frame.
#include "kinmocap/pipeline/live_fusion.h"
#include "kinmocap/sim/simulator.h"
#include "kinmocap/sync/online_synchronizer.h"
#include "kinmocap/util/statistics.h"

#include "../tests/pipeline/live_arrivals.h"

#include <algorithm>
#include <benchmark/benchmark.h>
#include <chrono>
#include <vector>

namespace kinmocap {
namespace {

struct Take {
  std::vector<DeviceInfo> devices;
  RigCalibration rig;
  std::vector<testing::LiveArrival> arrivals;
};

Take MakeTake(int num_devices) {
  SimulatorOptions options = *PresetByName("two_people");
  options.rig.num_devices = num_devices;
  options.duration_s = 20.0;
  options.seed = 9;
  const SimulationResult sim = Simulate(options);
  Take take;
  take.rig = TrueRigCalibration(sim.truth);
  for (const DeviceStream& stream : sim.streams) take.devices.push_back(stream.info);
  take.arrivals = testing::LiveArrivals(sim.streams);
  return take;
}

void BM_LiveAddedLatency(benchmark::State& state) {
  const Take take = MakeTake(static_cast<int>(state.range(0)));
  std::vector<double> per_set_us;
  std::int64_t sets = 0, bodies = 0, present = 0;
  for (auto _ : state) {
    OnlineSynchronizer sync(take.devices, OnlineSyncOptions());
    std::unique_ptr<LiveFusion> fusion = *LiveFusion::Create(take.devices, take.rig, LiveFuseOptions());
    for (const testing::LiveArrival& a : take.arrivals) {
      const auto start = std::chrono::steady_clock::now();
      sync.Add(a.frame, a.host_us);
      std::vector<OnlineSet> left = sync.Poll(a.host_us);
      bool complete = false;
      for (const OnlineSet& set : left) {
        bodies +=
            static_cast<std::int64_t>(fusion->Fuse(set.timestamp_us, set.BodyFrames()).fused.bodies.size());
        complete = complete || set.decision == "complete";
        present += set.NumPresent();
      }
      const auto end = std::chrono::steady_clock::now();
      sets += static_cast<std::int64_t>(left.size());
      if (left.size() == 1 && complete) {
        per_set_us.push_back(std::chrono::duration<double, std::micro>(end - start).count());
      }
    }
  }
  state.SetItemsProcessed(sets);
  state.counters["p50_us"] = Percentile(per_set_us, 0.50);
  state.counters["p99_us"] = Percentile(per_set_us, 0.99);
  state.counters["max_us"] = *std::max_element(per_set_us.begin(), per_set_us.end());
  state.counters["bodies_per_set"] =
      static_cast<double>(bodies) / static_cast<double>(std::max<std::int64_t>(1, sets));
  state.counters["devices_per_set"] =
      static_cast<double>(present) / static_cast<double>(std::max<std::int64_t>(1, sets));
  state.counters["sets_timed"] = static_cast<double>(per_set_us.size());
}
BENCHMARK(BM_LiveAddedLatency)->Arg(2)->Arg(4)->Arg(8)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace kinmocap

BENCHMARK_MAIN();
