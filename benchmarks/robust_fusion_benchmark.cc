// Per-synchronized-set cost of the robust multi-person fusion (fusion/robust_fusion.h): association
// (gated Hungarian per device + grouping of new people), flip check, robust weighted fusion and each
// person's bone lengths held. Issue 6 §7 goal: 4 devices x 2 people < 50 us per set on one core for
// association + flip check + robust fusion + temporal filter; issue 13 item 4: the whole live per-set path
// <= 100 us. BM_RobustFuseAndFilter: the live path (causal filter, pipeline/session.h
// LiveFusedStreamFilterOptions); BM_RobustFuseAndTwoSidedFilter: the offline path of `kinmocap fuse`
// (filter/two_sided_filter.h, FusedStreamFilterOptions); BM_RobustFuse without a filter.
// Inputs: a simulated take (sim/, the "two_people" preset: one person walks a 1.3 m circle around a second
// who squats, cross-person occlusion, id changes, frame drops) on a ring of N devices, 10 s = 300 sets, fused
// in order and cycled (the time base moves on by the take's length per cycle, so a cycle restart looks like
// both people jumping: new tracks, as in a real take). For comparison the paper's rule on the same sets.
// Items = synchronized sets.
#include "kinmocap/filter/temporal_filter.h"
#include "kinmocap/filter/two_sided_filter.h"
#include "kinmocap/fusion/paper_fusion.h"
#include "kinmocap/fusion/robust_fusion.h"
#include "kinmocap/sim/simulator.h"

#include "../tests/fusion/simulated_take.h"

#include <benchmark/benchmark.h>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

testing::SimulatedTake MakeTake(const std::string& preset, int num_devices) {
  SimulatorOptions options = *PresetByName(preset);
  options.rig.num_devices = num_devices;
  options.duration_s = 10.0;
  options.phases = {{"normal", 0.0, 10.0}};
  options.seed = 9;
  return testing::SimulateTake(options);
}

enum class Filter { kNone, kCausal, kTwoSided };

// The pipeline's filter settings (pipeline/session.h), restated: benchmarks link the algorithm modules only.
TemporalFilterOptions FilterSettings(Filter filter) {
  TemporalFilterOptions options;
  options.position.min_cutoff_hz = 1.0;
  options.position.beta = 0.4;
  options.position.noise_deadband_factor = 0.3;
  if (filter == Filter::kCausal) {
    options.position.compensate_lag = true;  // LiveFusedStreamFilterOptions()
  } else {
    options.position.d_cutoff_hz = 1.5;  // FusedStreamFilterOptions()
  }
  return options;
}

void RobustFuse(benchmark::State& state, const std::string& preset, Filter filter) {
  const testing::SimulatedTake take = MakeTake(preset, static_cast<int>(state.range(0)));
  RobustFuser fuser(take.devices);
  TemporalFilter causal(FilterSettings(Filter::kCausal));
  TwoSidedFilterOptions two_sided_options;
  two_sided_options.filter = FilterSettings(Filter::kTwoSided);
  TwoSidedFilter two_sided(two_sided_options);
  const std::chrono::microseconds length =
      take.Timestamp(take.frames.size() - 1) - take.Timestamp(0) + std::chrono::microseconds(33'333);
  std::size_t i = 0;
  std::chrono::microseconds base{0};
  std::int64_t bodies = 0;
  for (auto _ : state) {
    FusedFrame fused = fuser.Fuse(take.frames[i], base + take.Timestamp(i));
    if (filter == Filter::kCausal) {
      fused = causal.Process(fused);
      bodies += static_cast<std::int64_t>(fused.bodies.size());
      benchmark::DoNotOptimize(fused);
    } else if (filter == Filter::kTwoSided) {
      std::vector<FusedFrame> out = two_sided.Process(fused);  // a block every 90 sets
      for (const FusedFrame& f : out) bodies += static_cast<std::int64_t>(f.bodies.size());
      benchmark::DoNotOptimize(out);
    } else {
      bodies += static_cast<std::int64_t>(fused.bodies.size());
      benchmark::DoNotOptimize(fused);
    }
    if (++i == take.frames.size()) {
      i = 0;
      base += length;
    }
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["people_per_set"] =
      benchmark::Counter(static_cast<double>(bodies) / static_cast<double>(state.iterations()));
}

void BM_RobustFuse(benchmark::State& state, const std::string& preset) {
  RobustFuse(state, preset, Filter::kNone);
}
void BM_RobustFuseAndFilter(benchmark::State& state, const std::string& preset) {
  RobustFuse(state, preset, Filter::kCausal);
}
void BM_RobustFuseAndTwoSidedFilter(benchmark::State& state, const std::string& preset) {
  RobustFuse(state, preset, Filter::kTwoSided);
}
BENCHMARK_CAPTURE(BM_RobustFuseAndTwoSidedFilter, two_people, std::string("two_people"))
    ->ArgName("devices")
    ->Arg(4);
BENCHMARK_CAPTURE(BM_RobustFuseAndFilter, two_people, std::string("two_people"))
    ->ArgName("devices")
    ->Arg(4)
    ->Arg(3);
BENCHMARK_CAPTURE(BM_RobustFuse, two_people, std::string("two_people"))->ArgName("devices")->Arg(4)->Arg(3);
BENCHMARK_CAPTURE(BM_RobustFuse, turning, std::string("turning"))->ArgName("devices")->Arg(3)->Arg(4);

void BM_PaperFuseSameSets(benchmark::State& state) {
  const testing::SimulatedTake take = MakeTake("two_people", static_cast<int>(state.range(0)));
  const FusionOptions options;
  std::size_t i = 0;
  for (auto _ : state) {
    FusedFrame fused =
        FusePaper(take.frames[i], take.master_color_from_device_depth, take.Timestamp(i), options);
    benchmark::DoNotOptimize(fused);
    i = (i + 1) % take.frames.size();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PaperFuseSameSets)->ArgName("devices")->Arg(4);

}  // namespace
}  // namespace kinmocap
