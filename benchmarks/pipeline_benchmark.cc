// Whole-session throughput: fusing a simulated 10-minute, 3-device session (18,000 sets), in memory and as
// the `kinmocap fuse` command (read the .kmbs streams, fuse, angles, projections, write every output).
// Goal (seed-system issue): >= 500x real time, i.e. a 10-minute session in < 1.2 s.
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"

#include "commands/commands.h"

#include <benchmark/benchmark.h>
#include <filesystem>
#include <sstream>

namespace kinmocap {
namespace {

constexpr double kSessionSeconds = 600.0;

struct Session {
  SimulationResult sim;
  RigCalibration rig;
  std::filesystem::path dir;
  std::vector<std::filesystem::path> stream_paths;
};

const Session& TenMinuteSession() {
  static const Session* session = [] {
    auto* s = new Session;
    SimulatorOptions options = DefaultPreset();
    const double scale = kSessionSeconds / options.duration_s;
    options.duration_s = kSessionSeconds;
    for (PhaseOptions& phase : options.phases) {
      phase.start_s *= scale;
      phase.end_s *= scale;
    }
    s->sim = Simulate(options);
    // Fuse with the true extrinsics: this measures fusion, not calibration.
    for (const DeviceGroundTruth& device : s->sim.truth.devices) {
      DeviceExtrinsics extrinsics;
      extrinsics.serial = device.serial;
      extrinsics.role = device.role;
      extrinsics.master_depth_from_device_depth = device.master_depth_from_device_depth;
      extrinsics.method = "truth";
      s->rig.devices.push_back(extrinsics);
    }
    s->rig.master_color_from_master_depth = s->sim.truth.master_color_from_master_depth;
    s->rig.master_factory = s->sim.streams[0].info.calibration;
    s->dir = std::filesystem::temp_directory_path() / "kinmocap_pipeline_benchmark";
    std::filesystem::create_directories(s->dir);
    for (std::size_t d = 0; d < s->sim.streams.size(); ++d) {
      const std::filesystem::path path = s->dir / ("device" + std::to_string(d) + ".kmbs");
      if (!WriteBodyStream(path, s->sim.streams[d]).ok()) std::abort();
      s->stream_paths.push_back(path);
    }
    if (!WriteRigCalibration(s->dir / "calib.json", s->rig).ok()) std::abort();
    return s;
  }();
  return *session;
}

void BM_FuseSessionInMemory(benchmark::State& state) {
  const Session& session = TenMinuteSession();
  for (auto _ : state) {
    StatusOr<FuseSessionResult> result = FuseSession(session.sim.streams, session.rig, FuseSessionOptions());
    benchmark::DoNotOptimize(result);
  }
  state.counters["x_real_time"] =
      benchmark::Counter(kSessionSeconds * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FuseSessionInMemory)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same with a calibration that carries depth offsets (joint calibration on a calibration walk):
// FuseSession first removes them from a copy of the streams.
void BM_FuseSessionWithDepthOffsets(benchmark::State& state) {
  const Session& session = TenMinuteSession();
  RigCalibration rig = session.rig;
  for (std::size_t d = 0; d < rig.devices.size(); ++d)
    rig.devices[d].depth_offset_mm = -10.0 - 5.0 * static_cast<double>(d);
  for (auto _ : state) {
    StatusOr<FuseSessionResult> result = FuseSession(session.sim.streams, rig, FuseSessionOptions());
    benchmark::DoNotOptimize(result);
  }
  state.counters["x_real_time"] =
      benchmark::Counter(kSessionSeconds * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FuseSessionWithDepthOffsets)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_FuseCommandFiles(benchmark::State& state) {
  const Session& session = TenMinuteSession();
  FuseCommandOptions options;
  options.streams = session.stream_paths;
  options.calib = session.dir / "calib.json";
  options.out_dir = session.dir / "fused";
  for (auto _ : state) {
    std::ostringstream out;
    const Status status = RunFuseImpl(options, out);
    if (!status.ok()) state.SkipWithError(status.ToString().c_str());
  }
  state.counters["x_real_time"] =
      benchmark::Counter(kSessionSeconds * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FuseCommandFiles)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace kinmocap
