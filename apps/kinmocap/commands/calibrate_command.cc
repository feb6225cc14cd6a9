#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/pipeline/calibration_takes.h"
#include "kinmocap/pipeline/fuse_stages.h"
#include "kinmocap/pipeline/world_frame_estimation.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <cstdio>
#include <nlohmann/json.hpp>

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::ExpandTakeArguments;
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
          {"depth_offset_per_joint_bias_prior_mm", o.depth_offset.per_joint_bias_prior_mm},
          {"depth_offset_prior_mean_mm", o.depth_offset.offset_prior_mean_mm},
          {"depth_offset_prior_sigma_mm", o.depth_offset.offset_prior_sigma_mm},
          {"depth_offset_map_bias_prior_mm", o.depth_offset.map_bias_prior_mm},
          {"depth_offset_persistent_error_fraction", o.depth_offset.persistent_error_fraction}};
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

nlohmann::ordered_json WorldFrameOptionsJson(const std::optional<WorldFrameOptions>& o) {
  if (!o) return nullptr;
  nlohmann::ordered_json joints = nlohmann::ordered_json::array();
  for (JointId j : o->joints) joints.push_back(JointName(j));
  return {{"up_axis", WorldUpAxisName(o->up_axis)},
          {"up_source", UpSourceName(o->up_source)},
          {"origin", WorldOriginName(o->origin)},
          {"joints", joints},
          {"min_confidence", ConfidenceName(o->min_confidence)},
          {"contact_window_s", o->contact_window_s},
          {"contact_percentile", o->contact_percentile},
          {"min_window_samples", o->min_window_samples},
          {"contact_iterations", o->contact_iterations},
          {"inlier_threshold_mm", o->inlier_threshold_mm},
          {"irls_iterations", o->irls_iterations},
          {"ankle_height_mm", o->ankle_height_mm},
          {"foot_height_mm", o->foot_height_mm},
          {"min_floor_extent_mm", o->min_floor_extent_mm},
          {"min_contacts", o->min_contacts}};
}

// "world frame: floor from 1234 foot contacts (RMS 6.1 mm), up from the floor, origin below the rig centre,
// Z up", or why there is none.
std::string FormatWorldFrameLine(const CalibrateSessionResult& result) {
  if (!result.world_frame || !result.rig.world) {
    std::string why = result.world_frame_error;
    if (why.rfind("world frame: ", 0) == 0) why = why.substr(13);
    return "world frame: not estimated: " + why +
           " (the calibration has no world frame; --no-world-frame skips this)";
  }
  const WorldFrameResult& w = *result.world_frame;
  std::string line = "world frame: floor from " + std::to_string(w.inliers) + " foot contacts (RMS " +
                     Fixed(w.floor_rms_mm, 1) + " mm), up from ";
  line += w.up_source == "gravity" ? std::string("gravity (IMU)")
                                   : std::string("the floor (no IMU in the inputs)");
  if (w.floor_gravity_angle_deg)
    line += ", floor " + Fixed(*w.floor_gravity_angle_deg, 2) + " deg off gravity";
  line += w.origin == "pelvis" ? ", origin below the first frames' pelvis" : ", origin below the rig centre";
  line += result.rig.world->up_axis == WorldUpAxis::kY ? ", Y up" : ", Z up";
  for (const std::string& note : w.notes) line += "; " + note;
  return line;
}

// The master's recording for --gravity: its serial must be the take's master's, and its IMU must give a still
// reading (kNotFound without IMU samples, kFailedPrecondition when it never rests).
StatusOr<RecordingGravity> MasterGravity(const fs::path& recording, const SessionSources& take) {
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open(recording));
  const std::string& master = take.sources.front()->info().serial;
  if (reader->info().serial != master) {
    return InvalidArgumentError("--gravity: '" + recording.string() + "' is device " + reader->info().serial +
                                ", not the take's master " + master);
  }
  StatusOr<RecordingGravity> gravity = ReadRecordingGravity(recording, Rigid3d());
  if (!gravity.ok()) return gravity.status().WithPrefix("--gravity '" + recording.string() + "'");
  return gravity;
}

}  // namespace

fs::path CalibrationOptionsPath(const fs::path& calibration) {
  fs::path options_path = calibration;
  options_path.replace_extension(".options.json");
  return options_path;
}

Status RunCalibrateImpl(const CalibrateCommandOptions& command, std::ostream& out) {
  const fs::path options_path = CalibrationOptionsPath(command.out);
  // One take (its stream files, or one folder), or one folder per take.
  std::vector<std::vector<fs::path>> take_streams;
  KINMOCAP_RETURN_IF_ERROR(ExpandTakeArguments(command.streams, &take_streams));
  std::vector<fs::path> inputs;
  for (const std::vector<fs::path>& streams : take_streams)
    inputs.insert(inputs.end(), streams.begin(), streams.end());
  if (!command.gravity.empty()) inputs.push_back(command.gravity);
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out, options_path}, inputs));
  std::vector<CalibrationTake> takes;
  for (std::size_t k = 0; k < take_streams.size(); ++k) {
    const std::string name = take_streams.size() > 1 ? command.streams[k].string() : std::string("take");
    StatusOr<SessionSources> sources = OpenSessionSources(take_streams[k], {command.strict});
    if (!sources.ok()) {
      if (take_streams.size() == 1) return sources.status();
      return sources.status().WithPrefix("take '" + name + "'");
    }
    takes.push_back({name, std::move(sources).value()});
  }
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
  options.joints.depth_offset.offset_prior_mean_mm = command.depth_offset_prior_mean_mm;
  options.joints.depth_offset.offset_prior_sigma_mm = command.depth_offset_prior_sigma_mm;
  if (command.world_frame) {
    const std::optional<WorldUpAxis> up = WorldUpAxisFromName(command.up);
    if (!up) return InvalidArgumentError("--up: expected z or y, got '" + command.up + "'");
    options.world_frame = WorldFrameOptions{};
    options.world_frame->up_axis = *up;
  }
  std::string gravity_note;
  if (!command.gravity.empty()) {
    if (!command.world_frame)
      return InvalidArgumentError("--gravity needs the world frame (not --no-world-frame)");
    KINMOCAP_ASSIGN_OR_RETURN(const RecordingGravity gravity,
                              MasterGravity(command.gravity, takes.front().sources));
    options.gravity_up_in_master_depth = gravity.up_in_master_depth;
    gravity_note = "gravity: " + std::to_string(gravity.imu.samples_used) + " IMU samples in " +
                   std::to_string(gravity.imu.windows_used) + " still windows of " +
                   command.gravity.string() + " (" + std::to_string(gravity.imu.windows_rejected) +
                   " windows moving), |a| " + Fixed(gravity.imu.magnitude_mps2, 3) + " m/s^2";
  }
  return Guard("calibrate", [&]() -> Status {
    KINMOCAP_ASSIGN_OR_RETURN(const CalibrateTakesResult takes_result, CalibrateTakes(takes, options));
    const CalibrateSessionResult& result = takes_result.calibration;
    const std::string& subsampled = takes_result.note;
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(FolderOf(command.out), inputs));
    KINMOCAP_RETURN_IF_ERROR(WriteRigCalibration(outputs.Staged(command.out.filename()), result.rig));
    nlohmann::ordered_json effective = {{"command", "calibrate"},
                                        {"sync", SyncOptionsJson(options.sync)},
                                        {"joints", JointCalibrationOptionsJson(options.joints)},
                                        {"holdout_every_n_sets", options.holdout_every_n_sets},
                                        {"world_frame", WorldFrameOptionsJson(options.world_frame)}};
    if (takes.size() > 1) {
      nlohmann::ordered_json list = nlohmann::ordered_json::array();
      for (const TakeSetsUsed& take : takes_result.takes) {
        list.push_back({{"take", take.name}, {"sets", take.sets}, {"sets_used", take.sets_used}});
      }
      effective["takes"] = std::move(list);
    }
    KINMOCAP_RETURN_IF_ERROR(
        WriteFileAtomically(outputs.Staged(options_path.filename()), effective.dump(2) + "\n"));
    KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
    if (takes.size() > 1) {
      out << "one rig from " << takes.size() << " takes:";
      for (std::size_t k = 0; k < takes_result.takes.size(); ++k) {
        const TakeSetsUsed& take = takes_result.takes[k];
        out << (k == 0 ? " " : ", ") << "'" << take.name << "' " << take.sets_used << " of " << take.sets
            << " sets";
      }
      out << "\n";
    }
    out << FormatCalibrationSummary(result);
    if (!gravity_note.empty()) out << gravity_note << "\n";
    if (options.world_frame) out << FormatWorldFrameLine(result) << "\n";
    if (!subsampled.empty()) out << "long take: " << subsampled << "\n";
    out << "wrote " << command.out.string() << " and " << options_path.string() << "\n";
    return Status::Ok();
  });
}

}  // namespace kinmocap
