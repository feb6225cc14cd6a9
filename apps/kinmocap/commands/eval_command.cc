#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/pipeline/evaluation.h"
#include "kinmocap/pipeline/fuse_stages.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <nlohmann/json.hpp>
#include <optional>
#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::FolderOf;
using internal::Guard;
namespace fs = std::filesystem;

}  // namespace

// Streamed (pipeline/evaluation.h EvaluateFiles): the truth row by row, the fused stream frame by frame,
// each device set by set.
Status RunEvalImpl(const EvalCommandOptions& command, std::ostream& out) {
  fs::path fused_path = command.fused;
  if (fs::is_directory(fused_path)) fused_path /= "fused.jsonl";
  std::vector<fs::path> input_paths = command.streams;
  for (const fs::path& path : {command.truth_dir, fused_path, command.calib}) input_paths.push_back(path);
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.report}, input_paths));
  if (!command.streams.empty() && command.calib.empty())
    return InvalidArgumentError("--streams needs --calib to place each device in the master frame");
  std::optional<RigCalibration> rig;
  if (!command.calib.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(rig, ReadRigCalibration(command.calib));
  }
  std::optional<SessionSources> sources;
  if (!command.streams.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(sources, OpenSessionSources(command.streams, {command.strict}));
  }
  EvaluationFiles files;
  files.truth_dir = command.truth_dir;
  files.fused_jsonl = fused_path;
  files.streams = sources ? &*sources : nullptr;
  files.rig = rig ? &*rig : nullptr;
  files.strict = command.strict;
  return Guard("eval", [&]() -> Status {
    std::vector<std::string> warnings;
    StatusOr<SessionEvaluation> evaluated = EvaluateFiles(files, EvaluationOptions(), &warnings);
    for (const std::string& warning : warnings) spdlog::warn("{}", warning);
    if (!evaluated.ok()) return evaluated.status();
    const SessionEvaluation& evaluation = *evaluated;
    out << FormatEvaluationTable(evaluation);
    if (!evaluation.calibration.empty())
      out << "calibration error vs truth:\n" << FormatCalibrationTable(evaluation);
    nlohmann::ordered_json report = {{"format", "kinmocap-report"}, {"version", 1}, {"command", "eval"}};
    report["evaluation"] = EvaluationToJson(evaluation);
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(FolderOf(command.report), input_paths));
    KINMOCAP_RETURN_IF_ERROR(
        WriteFileAtomically(outputs.Staged(command.report.filename()), report.dump(2) + "\n"));
    KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
    out << "wrote " << command.report.string() << "\n";
    return Status::Ok();
  });
}

}  // namespace kinmocap
