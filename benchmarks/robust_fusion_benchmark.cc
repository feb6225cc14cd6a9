// Per-synchronized-set cost of the robust multi-person fusion (fusion/robust_fusion.h): association
// (gated Hungarian per device + grouping of new people), flip check and robust weighted fusion.
// Issue 6 §7 goal: 4 devices x 2 people < 50 us per set on one core for association + flip check +
// robust fusion + temporal filter: BM_RobustFuseAndFilter (the whole per-set path of `kinmocap fuse
// --fusion kinmocap`, with the pipeline's FusedStreamFilterOptions); BM_RobustFuse without the filter. Inputs: a simulated take (sim/, the "two_people" preset: one person walks a
// 1.3 m circle around a second who squats, cross-person occlusion, id changes, frame drops) on a ring
// of N devices, 10 s = 300 sets, fused in order and cycled (the time base moves on by the take's
// length per cycle, so a cycle restart looks like both people jumping: new tracks, as in a real
// take). For comparison the paper's rule on the same sets. Items = synchronized sets.
#include "kinmocap/filter/temporal_filter.h"
#include "kinmocap/fusion/paper_fusion.h"
#include "kinmocap/fusion/robust_fusion.h"
#include "kinmocap/sim/simulator.h"

#include <benchmark/benchmark.h>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

struct Take {
  SimulationResult result;
  std::vector<DeviceGeometry> devices;
  std::vector<Rigid3d> master_color_from_device_depth;
  std::vector<std::vector<const BodyFrame*>> frames;  // per set, per device
  std::vector<std::chrono::microseconds> timestamps;
};

Take MakeTake(const std::string& preset, int num_devices) {
  Take take;
  SimulatorOptions options = *PresetByName(preset);
  options.rig.num_devices = num_devices;
  options.duration_s = 10.0;
  options.phases = {{"normal", 0.0, 10.0}};
  options.seed = 9;
  take.result = Simulate(options);
  const GroundTruth& truth = take.result.truth;
  for (int d = 0; d < num_devices; ++d) {
    const Rigid3d t = truth.master_color_from_master_depth * truth.devices[d].master_depth_from_device_depth;
    take.master_color_from_device_depth.push_back(t);
    take.devices.push_back({t, options.rig.depth_mode});
  }
  std::vector<std::size_t> next(num_devices, 0);
  for (const TruthSample& sample : truth.samples) {
    std::vector<const BodyFrame*>& set = take.frames.emplace_back(num_devices, nullptr);
    for (int d = 0; d < num_devices; ++d) {
      const std::vector<BodyFrame>& stream = take.result.streams[d].frames;
      if (next[d] < stream.size() && stream[next[d]].device_timestamp == sample.devices[d].device_timestamp) {
        set[d] = &stream[next[d]++];
      }
    }
    take.timestamps.push_back(sample.master_timestamp);
  }
  return take;
}

// filter: run the temporal filter after the fusion (the pipeline's settings, pipeline/session.h).
void RobustFuse(benchmark::State& state, const std::string& preset, bool filter) {
  const Take take = MakeTake(preset, static_cast<int>(state.range(0)));
  RobustFuser fuser(take.devices);
  TemporalFilterOptions filter_options;
  filter_options.position.min_cutoff_hz = 1.0;  // = pipeline FusedStreamFilterOptions()
  filter_options.position.beta = 0.2;
  filter_options.enabled = filter;
  TemporalFilter temporal(filter_options);
  const std::chrono::microseconds length =
      take.timestamps.back() - take.timestamps.front() + std::chrono::microseconds(33'333);
  std::size_t i = 0;
  std::chrono::microseconds base{0};
  std::int64_t bodies = 0;
  for (auto _ : state) {
    FusedFrame fused = temporal.Process(fuser.Fuse(take.frames[i], base + take.timestamps[i]));
    bodies += static_cast<std::int64_t>(fused.bodies.size());
    benchmark::DoNotOptimize(fused);
    if (++i == take.frames.size()) {
      i = 0;
      base += length;
    }
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["people_per_set"] =
      benchmark::Counter(static_cast<double>(bodies) / static_cast<double>(state.iterations()));
}
void BM_RobustFuse(benchmark::State& state, const std::string& preset) { RobustFuse(state, preset, false); }
void BM_RobustFuseAndFilter(benchmark::State& state, const std::string& preset) { RobustFuse(state, preset, true); }
BENCHMARK_CAPTURE(BM_RobustFuseAndFilter, two_people, std::string("two_people"))->ArgName("devices")->Arg(4)->Arg(3);
BENCHMARK_CAPTURE(BM_RobustFuse, two_people, std::string("two_people"))->ArgName("devices")->Arg(4)->Arg(3);
BENCHMARK_CAPTURE(BM_RobustFuse, turning, std::string("turning"))->ArgName("devices")->Arg(3)->Arg(4);

void BM_PaperFuseSameSets(benchmark::State& state) {
  const Take take = MakeTake("two_people", static_cast<int>(state.range(0)));
  const FusionOptions options;
  std::size_t i = 0;
  for (auto _ : state) {
    FusedFrame fused =
        FusePaper(take.frames[i], take.master_color_from_device_depth, take.timestamps[i], options);
    benchmark::DoNotOptimize(fused);
    i = (i + 1) % take.frames.size();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PaperFuseSameSets)->ArgName("devices")->Arg(4);

}  // namespace
}  // namespace kinmocap
