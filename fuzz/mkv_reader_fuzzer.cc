// libFuzzer target for the k4arecorder Matroska reader (io/mkv_reader.h): every input is read from
// memory through MkvReader::OpenMemory (a custom AVIOContext), header, captures, IMU samples and the
// summary scan. Any outcome but a crash, a sanitizer report or a hang is fine: malformed input must
// come back as a Status.
//
// Build: clang++ -fsanitize=fuzzer,address,undefined, linked against kinmocap::io.
// Seed corpus: tests/data/pyk4a-recording/recording.mkv plus truncated copies of it.
//   ./mkv_reader_fuzzer -max_len=2000000 -max_total_time=60 corpus/
#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/io/recording_summary.h"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

namespace {

constexpr int kMaxCaptures = 8;  // bounds the time per input
constexpr int kMaxImuSamples = 4096;

void ReadSome(kinmocap::MkvReader& reader) {
  for (int i = 0; i < kMaxCaptures; ++i) {
    kinmocap::StatusOr<std::optional<kinmocap::Capture>> capture = reader.NextCapture();
    if (!capture.ok() || !capture->has_value()) break;
  }
  for (int i = 0; i < kMaxImuSamples; ++i) {
    kinmocap::StatusOr<std::optional<kinmocap::ImuSample>> sample = reader.NextImuSample();
    if (!sample.ok() || !sample->has_value()) break;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto bytes = std::make_shared<const std::string>(reinterpret_cast<const char*>(data), size);
  for (const bool allow_truncated : {false, true}) {
    kinmocap::MkvReaderOptions options;
    options.allow_truncated = allow_truncated;
    options.skip_corrupt_frames = allow_truncated;
    kinmocap::StatusOr<std::unique_ptr<kinmocap::MkvReader>> reader =
        kinmocap::MkvReader::OpenMemory("fuzz.mkv", bytes, options);
    if (reader.ok()) {
      ReadSome(**reader);
      if ((*reader)->Rewind().ok()) ReadSome(**reader);
    }
  }
  kinmocap::StatusOr<kinmocap::RecordingSummary> summary =
      kinmocap::SummarizeRecordingMemory("fuzz.mkv", bytes);
  if (summary.ok()) {
    (void)kinmocap::FormatRecordingSummary(*summary);
    (void)kinmocap::RecordingSummaryToJson(*summary);
  }
  return 0;
}
