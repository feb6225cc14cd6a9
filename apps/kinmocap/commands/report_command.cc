// `kinmocap report`: a fused take's folder as one self-contained HTML page of plots (io/html_report.h;
// docs/formats.md "Visual report (report.html)"). Reads fused.jsonl (required), angles.csv,
// sync_report.json and quality.json (each optional: its plots then say "no data"), never writes into
// the take, and writes the page atomically.
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/html_report.h"
#include "kinmocap/io/output_set.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::Fixed;
using internal::FolderOf;
namespace fs = std::filesystem;

// The folder holding fused.jsonl: DIR itself (fuse) or DIR/fused (demo).
StatusOr<fs::path> TakeFolder(const fs::path& dir) {
  std::error_code error;
  if (!fs::is_directory(dir, error)) {
    return InvalidArgumentError(
        std::string("'")
            .append(dir.string())
            .append("' is not a folder (expected the output folder of `kinmocap fuse` or `kinmocap demo`)"));
  }
  if (fs::is_regular_file(dir / "fused.jsonl", error)) return dir;
  if (fs::is_regular_file(dir / "fused" / "fused.jsonl", error)) return dir / "fused";
  return InvalidArgumentError(std::string("'")
                                  .append(dir.string())
                                  .append("' holds no fused.jsonl (nor fused/fused.jsonl): expected the "
                                          "output folder of `kinmocap fuse` or "
                                          "`kinmocap demo`"));
}

// The fused stream, one frame at a time, reduced to what the report plots.
StatusOr<FusedTimeline> ReadTimeline(const fs::path& path, bool strict) {
  std::vector<std::string> warnings;
  KINMOCAP_ASSIGN_OR_RETURN(FusedStreamReader reader, FusedStreamReader::Open(path, {strict}, &warnings));
  for (const std::string& warning : warnings) spdlog::warn("{}", warning);
  FusedTimelineBuilder builder(reader.device_serials());
  FusedFrame frame;
  while (true) {
    KINMOCAP_ASSIGN_OR_RETURN(const bool more, reader.Next(&frame));
    if (!more) break;
    builder.Add(frame);
  }
  return builder.Finish();
}

// An optional input: nullopt (and a note) when the file is not there, else the parsed file.
template <typename T, typename Parse>
StatusOr<std::optional<T>> ReadOptional(const fs::path& path,
                                        Parse parse,
                                        std::vector<std::string>* notes,
                                        std::vector<fs::path>* read) {
  std::error_code error;
  if (!fs::exists(path, error)) {
    notes->push_back(path.filename().string() + " is missing: its plots are empty");
    return std::optional<T>();
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  KINMOCAP_ASSIGN_OR_RETURN(T value, parse(text, path.string()));
  read->push_back(path);
  return std::optional<T>(std::move(value));
}

std::string Size(std::size_t bytes) {
  if (bytes < 10 * 1024) return std::to_string(bytes) + " bytes";
  if (bytes < 10 * 1024 * 1024) return Fixed(static_cast<double>(bytes) / 1024.0, 0) + " KiB";
  return Fixed(static_cast<double>(bytes) / (1024.0 * 1024.0), 1) + " MiB";
}

}  // namespace

Status RunReportImpl(const ReportCommandOptions& command, std::ostream& out) {
  KINMOCAP_ASSIGN_OR_RETURN(const fs::path folder, TakeFolder(command.dir));
  const fs::path fused_path = folder / "fused.jsonl";
  const std::vector<fs::path> candidates = {
      fused_path, folder / "angles.csv", folder / "sync_report.json", folder / "quality.json"};
  std::vector<fs::path> inputs;
  std::error_code error;
  for (const fs::path& path : candidates) {
    if (fs::exists(path, error)) inputs.push_back(path);
  }
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out}, inputs));

  ReportInput input;
  fs::path named = fs::weakly_canonical(command.dir, error);
  if (named.filename().empty()) named = named.parent_path();  // "take/"
  input.title = !command.title.empty() ? command.title : named.filename().string();
  if (input.title.empty()) input.title = command.dir.string();
  KINMOCAP_ASSIGN_OR_RETURN(input.fused, ReadTimeline(fused_path, command.strict));
  std::vector<fs::path> read = {fused_path};
  KINMOCAP_ASSIGN_OR_RETURN(
      input.angles, ReadOptional<AnglesTable>(folder / "angles.csv", ParseAnglesCsv, &input.notes, &read));
  KINMOCAP_ASSIGN_OR_RETURN(
      input.sync,
      ReadOptional<SyncReportData>(folder / "sync_report.json", ParseSyncReportJson, &input.notes, &read));
  KINMOCAP_ASSIGN_OR_RETURN(
      input.quality,
      ReadOptional<ReportQuality>(folder / "quality.json", ParseQualityJson, &input.notes, &read));
  if (input.sync && input.sync->devices.size() != input.fused->device_serials.size()) {
    return InvalidArgumentError((folder / "sync_report.json").string() +
                                ": devices: " + std::to_string(input.sync->devices.size()) +
                                " devices, but " + fused_path.string() + " names " +
                                std::to_string(input.fused->device_serials.size()));
  }
  for (const std::string& note : input.notes) spdlog::warn("report: {}", note);

  return internal::Guard("report", [&]() -> Status {
    const HtmlReport report = BuildHtmlReport(input, {});
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet files, OutputSet::Begin(FolderOf(command.out), inputs));
    KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(files.Staged(command.out.filename()), report.html));
    KINMOCAP_RETURN_IF_ERROR(files.Commit());
    const FusedPersonTrack* person = input.fused->FollowedPerson();
    out << "wrote " << command.out.string() << ": " << report.figure_ids.size() << " plots, "
        << Size(report.html.size()) << "; " << input.fused->timestamp_us.size() << " fused frames, "
        << input.fused->device_serials.size() << " devices, " << input.fused->people.size()
        << (input.fused->people.size() == 1 ? " person" : " people")
        << (person != nullptr ? " (plots follow person " + std::to_string(person->person_id) + ")" : "")
        << "\n";
    out << "read:";
    for (const fs::path& path : read) out << " " << path.string();
    out << "\n";
    return Status::Ok();
  });
}

}  // namespace kinmocap
