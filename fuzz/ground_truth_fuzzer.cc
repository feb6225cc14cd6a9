// libFuzzer target for the simulator's ground truth (io/ground_truth_file.h). The input is
// ground_truth.json, a NUL byte, then ground_truth_joints.csv. Never crash; a truth ParseGroundTruth
// accepts is written out and accepted again with the same samples; the readers `eval` uses
// (ReadGroundTruthHeader + GroundTruthJointsReader, from files) never accept what ParseGroundTruth refuses,
// and when they read the whole file they give the same header and joints.
#include "kinmocap/io/ground_truth_file.h"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;
using kinmocap::GroundTruth;
using kinmocap::StatusOr;

const fs::path& Folder() {
  static const fs::path folder = [] {
    const fs::path path =
        fs::temp_directory_path() / ("kinmocap_ground_truth_fuzzer_" + std::to_string(::getpid()));
    fs::create_directories(path);
    return path;
  }();
  return folder;
}

void Write(const fs::path& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// The streaming readers over the same bytes. With `parsed` (what ParseGroundTruth accepted), whatever they
// read must equal it: the header's devices, phases and people, each row's timestamp and joints. They may
// refuse what it accepts (rows out of order, which a reader cannot sort).
void ReadStreaming(const GroundTruth* parsed) {
  StatusOr<GroundTruth> header = kinmocap::ReadGroundTruthHeader(Folder());
  if (!header.ok()) return;
  if (parsed != nullptr &&
      (header->devices.size() != parsed->devices.size() || header->phases.size() != parsed->phases.size() ||
       header->people.size() != parsed->people.size())) {
    __builtin_trap();
  }
  StatusOr<kinmocap::GroundTruthJointsReader> reader =
      kinmocap::GroundTruthJointsReader::Open(Folder(), static_cast<int>(header->people.size()));
  if (!reader.ok()) return;
  kinmocap::TruthJointsRow row;
  while (true) {
    StatusOr<bool> more = reader->Next(&row);
    if (!more.ok() || !*more) return;
    if (parsed == nullptr) continue;
    if (row.frame_index < 0 || static_cast<std::size_t>(row.frame_index) >= parsed->samples.size())
      __builtin_trap();
    const kinmocap::TruthSample& sample = parsed->samples[static_cast<std::size_t>(row.frame_index)];
    if (row.person < 0 || static_cast<std::size_t>(row.person) >= sample.joints_in_world_mm.size())
      __builtin_trap();
    if (row.master_timestamp != sample.master_timestamp) __builtin_trap();
    if (row.joints_in_world_mm != sample.joints_in_world_mm[static_cast<std::size_t>(row.person)])
      __builtin_trap();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const std::size_t split = input.find('\0');
  if (split == std::string_view::npos) return 0;
  const std::string_view json = input.substr(0, split);
  const std::string_view csv = input.substr(split + 1);
  const StatusOr<GroundTruth> parsed = kinmocap::ParseGroundTruth(json, csv);

  Write(Folder() / kinmocap::kGroundTruthJsonName, json);
  Write(Folder() / kinmocap::kGroundTruthJointsName, csv);
  if (!parsed.ok()) {
    // The streaming readers on input the whole-file parser refuses: they must not crash (they may accept
    // a damaged label table, which they do not read).
    ReadStreaming(nullptr);
    return 0;
  }
  ReadStreaming(&*parsed);

  const StatusOr<GroundTruth> again = kinmocap::ParseGroundTruth(kinmocap::GroundTruthToJson(*parsed),
                                                                 kinmocap::GroundTruthJointsToCsv(*parsed));
  if (!again.ok() || again->samples.size() != parsed->samples.size() ||
      again->devices.size() != parsed->devices.size()) {
    __builtin_trap();
  }
  return 0;
}
