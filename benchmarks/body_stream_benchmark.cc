// Throughput of the io formats on the `fuse` path: per-device body streams (.kmbs) in, fused
// JSONL + CSV out. Goal context (issue 3 §8): the whole `fuse` of a 10-minute 3-device session
// (3 x 18,000 frames in, 18,000 fused sets out) at >= 500x real time, i.e. < 1.2 s in total.
// Each benchmark processes one device's 10-minute stream (18,000 frames, 1 body) or the
// session's 18,000 fused frames; items = frames.
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/fused_stream.h"

#include <benchmark/benchmark.h>
#include <filesystem>
#include <random>
#include <string>
#include <unistd.h>

namespace kinmocap {
namespace {

constexpr int kTenMinuteFrames = 18000;  // 10 min at 30 fps

DeviceStream MakeDeviceStream(int num_frames) {
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0.0f, 300.0f);
  DeviceStream stream;
  stream.info.serial = "000123";
  stream.info.role = DeviceRole::kSubordinate;
  stream.info.subordinate_delay_off_master_us = 160;
  stream.info.source = "benchmark";
  for (int f = 0; f < num_frames; ++f) {
    BodyFrame& frame = stream.frames.emplace_back();
    frame.device_timestamp = std::chrono::microseconds(800222 + 33333LL * f);
    Body& body = frame.bodies.emplace_back();
    body.id = 1;
    for (Joint& joint : body.joints) {
      joint.position_mm = Eigen::Vector3f(noise(rng), noise(rng), 2500.0f + noise(rng));
      joint.orientation = Eigen::Quaternionf(1.0f, noise(rng), noise(rng), noise(rng)).normalized();
      joint.confidence = Confidence::kMedium;
    }
  }
  return stream;
}

FusedSession MakeFusedSession(int num_frames) {
  std::mt19937 rng(2);
  std::normal_distribution<float> noise(0.0f, 300.0f);
  FusedSession session;
  session.device_serials = {"000111", "000222", "000333"};
  for (int f = 0; f < num_frames; ++f) {
    FusedFrame& frame = session.frames.emplace_back();
    frame.timestamp = std::chrono::microseconds(800222 + 33333LL * f);
    frame.devices_present = 0b111;
    FusedBody& body = frame.bodies.emplace_back();
    for (FusedJoint& joint : body.joints) {
      joint.position_mm = Eigen::Vector3f(noise(rng), noise(rng), 2500.0f + noise(rng));
      joint.orientation = Eigen::Quaternionf(1.0f, noise(rng), noise(rng), noise(rng)).normalized();
      joint.confidence = Confidence::kMedium;
      joint.contributing_devices = 0b111;
    }
  }
  return session;
}

void BM_SerializeBodyStream(benchmark::State& state) {
  const DeviceStream stream = MakeDeviceStream(static_cast<int>(state.range(0)));
  std::size_t bytes = 0;
  for (auto _ : state) {
    std::string out = SerializeBodyStream(stream);
    bytes = out.size();
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes));
}
BENCHMARK(BM_SerializeBodyStream)->Arg(kTenMinuteFrames)->Unit(benchmark::kMillisecond);

void BM_ParseBodyStream(benchmark::State& state) {
  const std::string bytes = SerializeBodyStream(MakeDeviceStream(static_cast<int>(state.range(0))));
  for (auto _ : state) {
    StatusOr<DeviceStream> stream = ParseBodyStream(bytes, "bench.kmbs");
    if (!stream.ok()) state.SkipWithError(stream.status().message().c_str());
    benchmark::DoNotOptimize(stream);
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes.size()));
}
BENCHMARK(BM_ParseBodyStream)->Arg(kTenMinuteFrames)->Unit(benchmark::kMillisecond);

// From the page cache: the file read plus the parse.
void BM_ReadBodyStream(benchmark::State& state) {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("kinmocap_bench_" + std::to_string(::getpid()) + ".kmbs");
  if (!WriteBodyStream(path, MakeDeviceStream(static_cast<int>(state.range(0)))).ok()) {
    state.SkipWithError("cannot write the benchmark stream");
    return;
  }
  for (auto _ : state) {
    StatusOr<DeviceStream> stream = ReadBodyStream(path);
    if (!stream.ok()) state.SkipWithError(stream.status().message().c_str());
    benchmark::DoNotOptimize(stream);
  }
  std::filesystem::remove(path);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_ReadBodyStream)->Arg(kTenMinuteFrames)->Unit(benchmark::kMillisecond);

void BM_FusedSessionToJsonLines(benchmark::State& state) {
  const FusedSession session = MakeFusedSession(static_cast<int>(state.range(0)));
  std::size_t bytes = 0;
  for (auto _ : state) {
    std::string out = FusedSessionToJsonLines(session);
    bytes = out.size();
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes));
}
BENCHMARK(BM_FusedSessionToJsonLines)->Arg(kTenMinuteFrames)->Unit(benchmark::kMillisecond);

// Formatting alone (chunks discarded): the CPU cost without memory or disk.
void BM_FormatFusedJsonLines(benchmark::State& state) {
  const FusedSession session = MakeFusedSession(static_cast<int>(state.range(0)));
  std::size_t bytes = 0;
  for (auto _ : state) {
    bytes = 0;
    const Status status = internal::FormatFusedJsonLines(session, [&](std::string_view chunk) {
      bytes += chunk.size();
      benchmark::DoNotOptimize(chunk.data());
      return Status::Ok();
    });
    benchmark::DoNotOptimize(status);
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes));
}
BENCHMARK(BM_FormatFusedJsonLines)->Arg(kTenMinuteFrames)->Unit(benchmark::kMillisecond);

// What `fuse` does: JSONL and CSV streamed to files (page cache; includes the fsync).
void BM_WriteFusedStreamAndCsv(benchmark::State& state) {
  const FusedSession session = MakeFusedSession(static_cast<int>(state.range(0)));
  const std::filesystem::path dir = std::filesystem::temp_directory_path();
  const std::string stem = "kinmocap_bench_" + std::to_string(::getpid());
  for (auto _ : state) {
    if (!WriteFusedStream(dir / (stem + ".jsonl"), session).ok() ||
        !WriteFusedCsv(dir / (stem + ".csv"), session).ok()) {
      state.SkipWithError("cannot write");
    }
  }
  std::filesystem::remove(dir / (stem + ".jsonl"));
  std::filesystem::remove(dir / (stem + ".csv"));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_WriteFusedStreamAndCsv)->Arg(kTenMinuteFrames)->Unit(benchmark::kMillisecond);

void BM_FusedSessionToCsv(benchmark::State& state) {
  const FusedSession session = MakeFusedSession(static_cast<int>(state.range(0)));
  std::size_t bytes = 0;
  for (auto _ : state) {
    std::string out = FusedSessionToCsv(session);
    bytes = out.size();
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes));
}
BENCHMARK(BM_FusedSessionToCsv)->Arg(kTenMinuteFrames)->Unit(benchmark::kMillisecond);

void BM_ParseFusedStream(benchmark::State& state) {
  const std::string text = FusedSessionToJsonLines(MakeFusedSession(static_cast<int>(state.range(0))));
  for (auto _ : state) {
    StatusOr<FusedSession> session = ParseFusedStream(text, "bench.jsonl");
    if (!session.ok()) state.SkipWithError(session.status().message().c_str());
    benchmark::DoNotOptimize(session);
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * text.size()));
}
BENCHMARK(BM_ParseFusedStream)->Arg(kTenMinuteFrames)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace kinmocap
