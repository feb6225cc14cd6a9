// Writer throughput of the session file (io/session_store.h): 8 devices x 2 bodies per frame, every frame
// committed (Finish included: the last batch, the checkpoint and the switch back to a rollback journal).
// Goal context (issue 15 "Goals"): the session file is written at >= 10x the live rate, 8 devices x 30 fps
// = 240 frames/s, i.e. >= 2,400 frames/s committed. Each iteration writes 10 s of the live rig (2,400
// frames) into a new file in the temp folder as fast as Add* accepts them; /imu:1 adds the devices' IMU
// samples at 1.6 kHz (53 per device per frame period). Counters: frames_per_s (committed, wall clock),
// x_live_rate (frames_per_s / 240), bytes_per_frame (file size / frames).
#include "kinmocap/io/session_store.h"

#include <benchmark/benchmark.h>
#include <chrono>
#include <filesystem>
#include <random>
#include <string>
#include <unistd.h>

namespace kinmocap {
namespace {

constexpr int kDevices = 8;
constexpr int kFramesPerDevice = 300;  // 10 s at 30 fps
constexpr int kImuPerFrame = 53;       // 1.6 kHz at 30 fps

std::vector<LiveBodyFrame> MakeFrames() {
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0.0f, 300.0f);
  std::vector<LiveBodyFrame> frames;
  for (int s = 0; s < kFramesPerDevice; ++s) {
    for (int d = 0; d < kDevices; ++d) {
      LiveBodyFrame& f = frames.emplace_back();
      f.frame.device_index = d;
      f.frame.device_timestamp = std::chrono::microseconds(800222 + 33333LL * s + 160 * d);
      f.sequence = s;
      f.host_timestamp_us = 1000000000LL + 33333LL * s;
      f.tracker_latency_us = 15000;
      for (int b = 0; b < 2; ++b) {
        Body& body = f.frame.bodies.emplace_back();
        body.id = static_cast<std::uint32_t>(b + 1);
        for (Joint& joint : body.joints) {
          joint.position_mm = Eigen::Vector3f(noise(rng), noise(rng), 2500.0f + noise(rng));
          joint.orientation = Eigen::Quaternionf(1.0f, noise(rng), noise(rng), noise(rng)).normalized();
          joint.confidence = Confidence::kMedium;
        }
      }
    }
  }
  return frames;
}

void BM_SessionWriter(benchmark::State& state) {
  const bool imu = state.range(0) != 0;
  const std::vector<LiveBodyFrame> frames = MakeFrames();
  std::vector<DeviceInfo> devices(kDevices);
  for (int d = 0; d < kDevices; ++d) {
    devices[d].serial = "00000000000" + std::to_string(d);
    devices[d].role = d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate;
  }
  const std::filesystem::path path = std::filesystem::temp_directory_path() /
                                     ("kinmocap_bench_" + std::to_string(::getpid()) + ".kmsession");
  double seconds = 0.0;
  std::int64_t bytes = 0;
  for (auto _ : state) {
    std::filesystem::remove(path);
    const auto start = std::chrono::steady_clock::now();
    StatusOr<std::unique_ptr<SessionWriter>> writer = SessionWriter::Create(path, {}, devices);
    if (!writer.ok()) {
      state.SkipWithError(writer.status().message().c_str());
      return;
    }
    std::int64_t imu_index = 0;
    for (const LiveBodyFrame& frame : frames) {
      (*writer)->AddFrame(frame);
      if (!imu) continue;
      for (int i = 0; i < kImuPerFrame; ++i, ++imu_index) {
        LiveImuSample sample;
        sample.device_index = frame.frame.device_index;
        sample.acc_timestamp_us = 625 * imu_index;
        sample.gyro_timestamp_us = 625 * imu_index + 7;
        (*writer)->AddImu(sample);
      }
    }
    const Status finished = (*writer)->Finish();
    if (!finished.ok()) {
      state.SkipWithError(finished.message().c_str());
      return;
    }
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    bytes = static_cast<std::int64_t>(std::filesystem::file_size(path));
  }
  std::filesystem::remove(path);
  const double committed = static_cast<double>(state.iterations()) * static_cast<double>(frames.size());
  state.SetItemsProcessed(static_cast<std::int64_t>(committed));
  state.counters["frames_per_s"] = committed / seconds;
  state.counters["x_live_rate"] = committed / seconds / (kDevices * 30.0);
  state.counters["bytes_per_frame"] = static_cast<double>(bytes) / static_cast<double>(frames.size());
}
BENCHMARK(BM_SessionWriter)->ArgName("imu")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace kinmocap
