#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/pipeline/fuse_stages.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <cstdio>
#include <nlohmann/json.hpp>

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::Fixed;
using internal::FolderOf;
using internal::Guard;
using internal::MakeSyncOptions;
using internal::SyncOptionsJson;
namespace fs = std::filesystem;

nlohmann::ordered_json JointCalibrationOptionsJson(const JointCalibrationOptions& o) {
  return {{"min_confidence", ConfidenceName(o.min_confidence)},
          {"inlier_threshold_mm", o.inlier_threshold_mm},
          {"min_frame_inlier_fraction", o.min_frame_inlier_fraction},
          {"ransac_min_iterations", o.ransac_min_iterations},
          {"ransac_max_iterations", o.ransac_max_iterations},
          {"ransac_confidence", o.ransac_confidence},
          {"refit_iterations", o.refit_iterations},
          {"min_joint_pairs", o.min_joint_pairs},
          {"min_frames", o.min_frames},
          {"consider_mirrored_labelings", o.consider_mirrored_labelings},
          {"random_seed", o.random_seed},
          {"depth_offsets", DepthOffsetModeName(o.depth_offsets)},
          {"depth_offset_max_sigma_mm", o.depth_offset.max_offset_sigma_mm},
          {"depth_offset_per_joint_bias_prior_mm", o.depth_offset.per_joint_bias_prior_mm}};
}

std::string FormatCalibrationSummary(const CalibrateSessionResult& result) {
  std::string out;
  char buffer[512];
  std::snprintf(buffer,
                sizeof(buffer),
                "%-16s %-11s %7s %8s %8s %8s %9s %10s %12s %14s\n",
                "device",
                "role",
                "frames",
                "pairs",
                "rejected",
                "mirrored",
                "RMS mm",
                "median mm",
                "held-out mm",
                "depth off. mm");
  out += buffer;
  for (std::size_t d = 0; d < result.rig.devices.size(); ++d) {
    const DeviceExtrinsics& device = result.rig.devices[d];
    const JointCalibrationDeviceSummary* summary =
        d < result.summary.devices.size() ? &result.summary.devices[d] : nullptr;
    std::string holdout = "-";
    for (const HoldoutResidual& h : result.holdout) {
      if (h.serial == device.serial && h.pairs > 0)
        holdout = Fixed(h.rms_mm, 1) + " (" + std::to_string(h.pairs) + ")";
    }
    const std::string offset =
        result.summary.depth_offsets_estimated
            ? Fixed(device.depth_offset_mm, 1) + " ± " + Fixed(device.depth_offset_sigma_mm, 1)
            : std::string("-");
    if (device.role == DeviceRole::kMaster || d == 0) {
      std::snprintf(buffer,
                    sizeof(buffer),
                    "%-16s %-11s %7s %8s %8s %8s %9s %10s %12s %14s\n",
                    device.serial.c_str(),
                    std::string(DeviceRoleName(device.role)).c_str(),
                    "(reference)",
                    "",
                    "",
                    "",
                    "",
                    "",
                    "",
                    offset.c_str());
    } else {
      std::snprintf(buffer,
                    sizeof(buffer),
                    "%-16s %-11s %7d %8d %8d %8d %9.1f %10.1f %12s %14s\n",
                    device.serial.c_str(),
                    std::string(DeviceRoleName(device.role)).c_str(),
                    device.frames_used,
                    device.joint_pairs_used,
                    device.joint_pairs_rejected,
                    summary ? summary->frames_mirrored : 0,
                    device.residual_rms_mm,
                    device.residual_median_mm,
                    holdout.c_str(),
                    offset.c_str());
    }
    out += buffer;
  }
  for (const std::string& warning : result.summary.warnings) out += "warning: " + warning + "\n";
  return out;
}

}  // namespace

fs::path CalibrationOptionsPath(const fs::path& calibration) {
  fs::path options_path = calibration;
  options_path.replace_extension(".options.json");
  return options_path;
}

Status RunCalibrateImpl(const CalibrateCommandOptions& command, std::ostream& out) {
  const fs::path options_path = CalibrationOptionsPath(command.out);
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out, options_path}, command.streams));
  KINMOCAP_ASSIGN_OR_RETURN(SessionSources sources, OpenSessionSources(command.streams, {command.strict}));
  KINMOCAP_ASSIGN_OR_RETURN(SessionSyncOptions sync, MakeSyncOptions(command.sync));
  CalibrateSessionOptions options;
  options.sync = sync;
  options.joints.random_seed = command.random_seed;
  const std::optional<DepthOffsetMode> depth_offsets = DepthOffsetModeFromName(command.depth_offsets);
  if (!depth_offsets) {
    return InvalidArgumentError("--depth-offsets: expected auto, on or off, got '" + command.depth_offsets +
                                "'");
  }
  options.joints.depth_offsets = *depth_offsets;
  return Guard("calibrate", [&]() -> Status {
    std::string subsampled;
    KINMOCAP_ASSIGN_OR_RETURN(CalibrateSessionResult result, CalibrateSources(sources, options, &subsampled));
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(FolderOf(command.out), command.streams));
    KINMOCAP_RETURN_IF_ERROR(WriteRigCalibration(outputs.Staged(command.out.filename()), result.rig));
    nlohmann::ordered_json effective = {{"command", "calibrate"},
                                        {"sync", SyncOptionsJson(options.sync)},
                                        {"joints", JointCalibrationOptionsJson(options.joints)},
                                        {"holdout_every_n_sets", options.holdout_every_n_sets}};
    KINMOCAP_RETURN_IF_ERROR(
        WriteFileAtomically(outputs.Staged(options_path.filename()), effective.dump(2) + "\n"));
    KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
    out << FormatCalibrationSummary(result);
    if (!subsampled.empty()) out << "long take: " << subsampled << "\n";
    out << "wrote " << command.out.string() << " and " << options_path.string() << "\n";
    return Status::Ok();
  });
}

}  // namespace kinmocap
