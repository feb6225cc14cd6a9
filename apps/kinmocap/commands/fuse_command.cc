#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/pipeline/fuse_stages.h"

#include "commands/command_util.h"
#include "commands/commands.h"
#include "commands/fuse_outputs.h"

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::Clock;
using internal::Fixed;
using internal::FormatFuseSummary;
using internal::FuseOutputs;
using internal::FuseStagedPaths;
using internal::Guard;
using internal::kFuseOutputNames;
using internal::MakeSyncOptions;
using internal::SecondsSince;
using internal::WriteFuseOutputs;
namespace fs = std::filesystem;

}  // namespace

Status RunFuseImpl(const FuseCommandOptions& command, std::ostream& out) {
  std::vector<fs::path> inputs = command.streams;
  inputs.push_back(command.calib);
  std::vector<fs::path> outputs_to_write;
  for (const char* name : kFuseOutputNames) outputs_to_write.push_back(command.out_dir / name);
  for (const std::string& format : command.exports)
    outputs_to_write.push_back(command.out_dir / ("take." + format));
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs(outputs_to_write, inputs));
  KINMOCAP_ASSIGN_OR_RETURN(SessionSources sources, OpenSessionSources(command.streams, {command.strict}));
  KINMOCAP_ASSIGN_OR_RETURN(RigCalibration rig, ReadRigCalibration(command.calib));
  {
    std::vector<const DeviceInfo*> infos;
    for (const auto& source : sources.sources) infos.push_back(&source->info());
    const StatusOr<std::vector<DeviceJointMap>> maps = DeviceJointMaps(rig, infos);
    if (!maps.ok()) return maps.status().WithPrefix(command.calib.string());
  }
  KINMOCAP_ASSIGN_OR_RETURN(SessionSyncOptions sync, MakeSyncOptions(command.sync));
  FuseSessionOptions options;
  options.sync = sync;
  const std::optional<FusionMethod> method = FusionMethodFromName(command.fusion_method);
  if (!method) return InvalidArgumentError("--fusion: unknown method '" + command.fusion_method + "'");
  options.fusion.method = *method;
  if (command.causal_filter) options.filter = LiveFusedStreamFilterOptions();
  options.causal_filter = command.causal_filter;
  options.filter.enabled = !command.no_filter;
  options.robust.bones.enabled = !command.free_bone_lengths;
  options.filter.bones.enabled = !command.free_bone_lengths;
  options.zero_distortion = command.zero_distortion;
  return Guard("fuse", [&]() -> Status {
    const Clock::time_point start = Clock::now();
    // The fused data are written as they are made, into the output set's staging folder.
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(command.out_dir, inputs));
    FileFuseSink sink(FuseStagedPaths(&outputs), options.zero_distortion);
    KINMOCAP_ASSIGN_OR_RETURN(const FuseSessionResult result, FuseSources(sources, rig, options, &sink));
    KINMOCAP_RETURN_IF_ERROR(sink.Close());
    KINMOCAP_ASSIGN_OR_RETURN(FuseOutputs files,
                              WriteFuseOutputs(&outputs, "", result, options, {{"command", "fuse"}}, true));
    const double seconds = SecondsSince(start);
    KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
    out << FormatFuseSummary(result);
    out << "fused " << result.sync.result.sets.size() << " sets in " << Fixed(seconds, 2) << " s; wrote:\n";
    for (const fs::path& path : {files.fused_jsonl,
                                 files.fused_csv,
                                 files.angles_csv,
                                 files.projections_csv,
                                 files.sync_report,
                                 files.options,
                                 files.quality,
                                 files.quality_json}) {
      out << "  " << path.string() << "\n";
    }
    // The exports read the committed fused stream; each writes its own files atomically.
    for (const std::string& format : command.exports) {
      ExportCommandOptions export_options;
      export_options.fused = files.fused_jsonl;
      export_options.format = format;
      export_options.out = command.out_dir / ("take." + format);
      export_options.calib = command.calib;
      export_options.strict = command.strict;
      const Status exported = RunExportImpl(export_options, out);
      if (!exported.ok()) {
        return exported.WithPrefix("fuse --export " + format + " (the fused outputs were written)");
      }
    }
    return Status::Ok();
  });
}

}  // namespace kinmocap
