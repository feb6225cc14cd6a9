// Import speed of the k4abt semicolon CSV (io/k4abt_csv_reader.h) on the real file
// tests/data/pymocapviewer-azure-vicon/azure_positions.csv (+ azure_orientations.csv, 1,105 frames).
// Goal (issue 4 §6): >= 100,000 frames/s. The counter "frames/s" is frames parsed per second of
// wall time (positions + orientations, both already in memory, unless the name says "FromDisk").
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/k4abt_csv_reader.h"

#include <benchmark/benchmark.h>
#include <filesystem>
#include <string>

namespace kinmocap {
namespace {

const std::filesystem::path kDir =
    std::filesystem::path(KINMOCAP_TEST_DATA_DIR) / "pymocapviewer-azure-vicon";

std::string ReadOrEmpty(const std::filesystem::path& path) {
  StatusOr<std::string> text = ReadFileToString(path);
  return text.ok() ? *text : std::string();
}

void Run(benchmark::State& state, bool with_orientations) {
  const std::string positions = ReadOrEmpty(kDir / "azure_positions.csv");
  const std::string orientations = ReadOrEmpty(kDir / "azure_orientations.csv");
  std::size_t frames = 0;
  for (auto _ : state) {
    StatusOr<DeviceStream> stream =
        ParseK4abtCsv(positions,
                      with_orientations ? std::optional<std::string_view>(orientations) : std::nullopt,
                      "azure_positions.csv");
    if (!stream.ok()) {
      state.SkipWithError(stream.status().ToString().c_str());
      return;
    }
    frames += stream->frames.size();
    benchmark::DoNotOptimize(stream->frames.data());
  }
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
  state.SetBytesProcessed(
      static_cast<std::int64_t>(state.iterations()) *
      static_cast<std::int64_t>(positions.size() + (with_orientations ? orientations.size() : 0)));
}

void BM_ParseK4abtCsvPositionsAndOrientations(benchmark::State& state) { Run(state, true); }
void BM_ParseK4abtCsvPositionsOnly(benchmark::State& state) { Run(state, false); }

void BM_ReadK4abtCsvFromDisk(benchmark::State& state) {
  std::size_t frames = 0;
  for (auto _ : state) {
    StatusOr<DeviceStream> stream = ReadK4abtCsv(kDir / "azure_positions.csv");
    if (!stream.ok()) {
      state.SkipWithError(stream.status().ToString().c_str());
      return;
    }
    frames += stream->frames.size();
    benchmark::DoNotOptimize(stream->frames.data());
  }
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
}

void BM_FormatK4abtCsv(benchmark::State& state) {
  const StatusOr<DeviceStream> stream = ReadK4abtCsv(kDir / "azure_positions.csv");
  if (!stream.ok()) {
    state.SkipWithError(stream.status().ToString().c_str());
    return;
  }
  for (auto _ : state) {
    K4abtCsvText text = FormatK4abtCsv(*stream);
    benchmark::DoNotOptimize(text.positions.data());
  }
  state.counters["frames/s"] = benchmark::Counter(
      static_cast<double>(stream->frames.size() * state.iterations()), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_ParseK4abtCsvPositionsAndOrientations)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ParseK4abtCsvPositionsOnly)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReadK4abtCsvFromDisk)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FormatK4abtCsv)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace kinmocap
