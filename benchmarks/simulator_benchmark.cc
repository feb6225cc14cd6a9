// Speed of the rig simulator (sim/simulator.h): simulated device-frames per second on one core.
// Items = device-frames (devices x captures). Counter real_time_x = simulated seconds per wall-clock
// second (goal: >= 50 for 3 devices at 30 fps, i.e. 60 s simulated in <= 1.2 s; docs/benchmarks.md).
#include "kinmocap/sim/simulator.h"

#include <benchmark/benchmark.h>
#include <string>

namespace kinmocap {
namespace {

void RunPreset(benchmark::State& state, const SimulatorOptions& options) {
  const double device_frames = options.rig.num_devices * options.rig.fps * options.duration_s;
  for (auto _ : state) {
    SimulationResult result = Simulate(options);
    benchmark::DoNotOptimize(result.streams.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * device_frames));
  state.counters["real_time_x"] = benchmark::Counter(
      options.duration_s * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// The built-in default: 3 devices, 60 s, one person, every effect on.
void BM_SimulateDefaultPreset(benchmark::State& state) { RunPreset(state, DefaultPreset()); }
BENCHMARK(BM_SimulateDefaultPreset)->Unit(benchmark::kMillisecond);

// Other presets (two people: twice the bodies and cross-person occlusion tests).
void BM_SimulatePreset(benchmark::State& state, const std::string& name) {
  RunPreset(state, *PresetByName(name));
}
BENCHMARK_CAPTURE(BM_SimulatePreset, walk_circle, std::string("walk_circle"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePreset, two_people, std::string("two_people"))->Unit(benchmark::kMillisecond);

// Scaling with the number of devices (default preset, 20 s).
void BM_SimulateDevices(benchmark::State& state) {
  SimulatorOptions options = DefaultPreset();
  options.rig.num_devices = static_cast<int>(state.range(0));
  options.duration_s = 20.0;
  options.effects.occluders.clear();
  RunPreset(state, options);
}
BENCHMARK(BM_SimulateDevices)->Arg(1)->Arg(3)->Arg(6)->Arg(9)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace kinmocap
