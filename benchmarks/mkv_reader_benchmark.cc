// Reading + decoding a k4arecorder recording (io/mkv_reader.h) on one core: the real
// tests/data/pyk4a-recording/recording.mkv (720P MJPG colour + NFOV unbinned depth + IR, 5 fps,
// one capture). Goal (issue 4 §6): >= 4x real time per device on one core, i.e. at 30 fps
// >= 120 colour+depth captures/s (<= 8.3 ms per capture). The file holds one capture, so each
// iteration decodes it again; items = captures. Counters: frames_per_s (colour + depth images),
// realtime_x_30fps and realtime_x_5fps (captures/s over the capture rate).
//   BM_ReadColorDepth      open from memory + demux + MJPG decode + b16g swap (the whole per-file cost)
//   BM_NextCaptureColorDepth Rewind + NextCapture (what a long recording costs per capture)
//   BM_OpenHeader          header, tags and calibration only
//   BM_MjpegOnly / BM_DepthOnly  the two halves of a capture
#include "kinmocap/io/mkv_reader.h"

#include <benchmark/benchmark.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

namespace kinmocap {
namespace {

std::filesystem::path RecordingPath() {
  return std::filesystem::path(KINMOCAP_TEST_DATA_DIR) / "pyk4a-recording" / "recording.mkv";
}

std::shared_ptr<const std::string> RecordingBytes() {
  static const std::shared_ptr<const std::string> bytes = [] {
    std::ifstream in(RecordingPath(), std::ios::binary);
    std::ostringstream out;
    out << in.rdbuf();
    return std::make_shared<const std::string>(out.str());
  }();
  return bytes;
}

MkvReaderOptions ColorDepthOptions() {
  MkvReaderOptions options;
  options.read_ir = false;
  options.decoder_threads = 1;
  return options;
}

void SetCounters(benchmark::State& state, std::int64_t captures, std::int64_t frames) {
  state.SetItemsProcessed(captures);
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
  state.counters["realtime_x_30fps"] =
      benchmark::Counter(static_cast<double>(captures) / 30.0, benchmark::Counter::kIsRate);
  state.counters["realtime_x_5fps"] =
      benchmark::Counter(static_cast<double>(captures) / 5.0, benchmark::Counter::kIsRate);
}

// Counts images; stops the benchmark with an error message on failure.
bool DrainCaptures(benchmark::State& state, MkvReader& reader, std::int64_t* captures, std::int64_t* frames) {
  while (true) {
    StatusOr<std::optional<Capture>> capture = reader.NextCapture();
    if (!capture.ok()) {
      state.SkipWithError(capture.status().ToString().c_str());
      return false;
    }
    if (!*capture) return true;
    ++*captures;
    *frames += ((*capture)->color ? 1 : 0) + ((*capture)->depth ? 1 : 0) + ((*capture)->ir ? 1 : 0);
    benchmark::DoNotOptimize((*capture)->color);
    benchmark::DoNotOptimize((*capture)->depth);
  }
}

void ReadAll(benchmark::State& state, const MkvReaderOptions& options) {
  const std::shared_ptr<const std::string> bytes = RecordingBytes();
  std::int64_t captures = 0, frames = 0;
  for (auto _ : state) {
    StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::OpenMemory("recording.mkv", bytes, options);
    if (!reader.ok()) {
      state.SkipWithError(reader.status().ToString().c_str());
      return;
    }
    if (!DrainCaptures(state, **reader, &captures, &frames)) return;
  }
  SetCounters(state, captures, frames);
}

void BM_ReadColorDepth(benchmark::State& state) { ReadAll(state, ColorDepthOptions()); }
BENCHMARK(BM_ReadColorDepth)->Unit(benchmark::kMillisecond);

void BM_NextCaptureColorDepth(benchmark::State& state) {
  StatusOr<std::unique_ptr<MkvReader>> reader =
      MkvReader::OpenMemory("recording.mkv", RecordingBytes(), ColorDepthOptions());
  if (!reader.ok()) {
    state.SkipWithError(reader.status().ToString().c_str());
    return;
  }
  std::int64_t captures = 0, frames = 0;
  for (auto _ : state) {
    if (!DrainCaptures(state, **reader, &captures, &frames)) return;
    state.PauseTiming();
    const Status rewound = (*reader)->Rewind();
    state.ResumeTiming();
    if (!rewound.ok()) {
      state.SkipWithError(rewound.ToString().c_str());
      return;
    }
  }
  SetCounters(state, captures, frames);
}
BENCHMARK(BM_NextCaptureColorDepth)->Unit(benchmark::kMillisecond);

void BM_OpenHeader(benchmark::State& state) {
  const std::shared_ptr<const std::string> bytes = RecordingBytes();
  for (auto _ : state) {
    StatusOr<std::unique_ptr<MkvReader>> reader =
        MkvReader::OpenMemory("recording.mkv", bytes, ColorDepthOptions());
    if (!reader.ok()) {
      state.SkipWithError(reader.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(reader);
  }
}
BENCHMARK(BM_OpenHeader)->Unit(benchmark::kMillisecond);

void BM_MjpegOnly(benchmark::State& state) {
  MkvReaderOptions options = ColorDepthOptions();
  options.read_depth = false;
  ReadAll(state, options);
}
BENCHMARK(BM_MjpegOnly)->Unit(benchmark::kMillisecond);

void BM_DepthOnly(benchmark::State& state) {
  MkvReaderOptions options = ColorDepthOptions();
  options.read_color = false;
  ReadAll(state, options);
}
BENCHMARK(BM_DepthOnly)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace kinmocap
