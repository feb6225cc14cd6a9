#include "kinmocap/pipeline/commands.h"

#include "kinmocap/camera/calibration.h"
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/device_sidecar.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/ground_truth_file.h"
#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/io/overlay_renderer.h"
#include "kinmocap/io/recording_summary.h"
#include "kinmocap/io/scenario_reader.h"
#include "kinmocap/io/tables.h"
#include "kinmocap/kinematics/joint_angles.h"
#include "kinmocap/pipeline/accuracy_suite.h"
#include "kinmocap/pipeline/command_util.h"
#include "kinmocap/pipeline/evaluation.h"
#include "kinmocap/pipeline/fuse_stages.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"

#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
#include <stdexcept>

namespace kinmocap {
namespace {

using internal::Clock;
using internal::Fixed;
using internal::Guard;
using internal::SecondsSince;
namespace fs = std::filesystem;

StatusOr<SessionSyncOptions> MakeSyncOptions(const SyncCommandOptions& command) {
  SessionSyncOptions options;
  options.sync.match_tolerance_us = command.match_tolerance_us;
  const std::optional<ClockMode> mode = ClockModeFromName(command.mode);
  if (!mode)
    return InvalidArgumentError("--sync: unknown mode '" + command.mode + "' (device, auto, motion)");
  options.clock = *mode;
  return options;
}

std::function<void(double)> ProgressLogger(std::string what) {
  auto next = std::make_shared<double>(0.1);
  return [what = std::move(what), next](double fraction) {
    if (fraction + 1e-9 >= *next) {
      spdlog::info("{}: {:.0f}%", what, fraction * 100.0);
      while (*next <= fraction + 1e-9) *next += 0.1;
    }
  };
}

std::string DeviceFileStem(int index, const DeviceStream& stream) {
  return "device" + std::to_string(index) + "_" + stream.info.serial;
}

fs::path FolderOf(const fs::path& file) {
  return file.has_parent_path() ? file.parent_path() : fs::path(".");
}

// Before the work: none of `outputs` may be an input, a link or a special file (output_set.h), so a
// command refuses at once instead of after minutes of work.
Status CheckOutputs(const std::vector<fs::path>& outputs, const std::vector<fs::path>& inputs) {
  for (const fs::path& output : outputs) KINMOCAP_RETURN_IF_ERROR(CheckOutputPath(output, inputs));
  return Status::Ok();
}

// The files of a simulation, relative to its folder: per device the body stream and factory calibration,
// the truth, the options.
std::vector<fs::path> SimulationFiles(const SimulationResult& result) {
  std::vector<fs::path> files;
  for (std::size_t d = 0; d < result.streams.size(); ++d) {
    const DeviceStream& stream = result.streams[d];
    files.emplace_back(DeviceFileStem(static_cast<int>(d), stream) + std::string(kBodyStreamExtension));
    if (stream.info.calibration) {
      files.emplace_back(DeviceFileStem(static_cast<int>(d), stream) + "_factory_calibration.json");
    }
  }
  files.push_back(fs::path("truth") / kGroundTruthJsonName);
  files.push_back(fs::path("truth") / kGroundTruthJointsName);
  files.emplace_back("options.json");
  return files;
}

// Files in `dir` that `simulate` owns (device<N>_*.kmbs, device<N>_*_factory_calibration.json,
// options.json, truth/...) and that a simulation writing `keep` would not replace: another take's.
std::vector<fs::path> OtherSimulationFiles(const fs::path& dir, const std::vector<fs::path>& keep) {
  std::vector<fs::path> other;
  auto owned = [](const std::string& name) {
    if (name == "options.json") return true;
    if (name.rfind("device", 0) != 0) return false;
    std::size_t i = 6;
    while (i < name.size() && std::isdigit(static_cast<unsigned char>(name[i]))) ++i;
    if (i == 6 || i >= name.size() || name[i] != '_') return false;
    auto ends_with = [&name](std::string_view tail) {
      return name.size() >= tail.size() && name.compare(name.size() - tail.size(), tail.size(), tail) == 0;
    };
    return ends_with(kBodyStreamExtension) || ends_with("_factory_calibration.json");
  };
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    const fs::path rel = entry.path().filename();
    if (entry.is_regular_file(error) && owned(rel.string()) &&
        std::find(keep.begin(), keep.end(), rel) == keep.end()) {
      other.push_back(rel);
    }
  }
  for (const std::string_view name : {kGroundTruthJsonName, kGroundTruthJointsName}) {
    const fs::path rel = fs::path("truth") / name;
    if (fs::is_regular_file(dir / rel, error) && std::find(keep.begin(), keep.end(), rel) == keep.end()) {
      other.push_back(rel);
    }
  }
  std::sort(other.begin(), other.end());
  return other;
}

// Refuses (without `force`) a folder holding files of another simulated take that this one would leave
// beside its own; with `force` they are removed at the commit.
Status ClaimSimulationFolder(OutputSet* outputs,
                             const fs::path& sub,
                             const std::vector<fs::path>& files,
                             bool force) {
  const fs::path dir = sub.empty() ? outputs->folder() : outputs->folder() / sub;
  const std::vector<fs::path> other = OtherSimulationFiles(dir, files);
  if (other.empty()) return Status::Ok();
  if (!force) {
    std::string names;
    for (std::size_t i = 0; i < other.size() && i < 3; ++i) names += (i ? ", " : "") + other[i].string();
    if (other.size() > 3) names += ", ...";
    return FailedPreconditionError("output folder '" + dir.string() + "' holds " +
                                   std::to_string(other.size()) + " files of another simulated take (" +
                                   names +
                                   ") that this run would not replace; use --force to remove them, or choose "
                                   "another --out");
  }
  for (const fs::path& rel : other) outputs->RemoveAtCommit(sub / rel);
  return Status::Ok();
}

// Stages a simulation's per-device streams, factory calibrations, truth and options in `sub` of the
// output set; returns their final paths.
StatusOr<std::vector<fs::path>> WriteSimulation(OutputSet* outputs,
                                                const fs::path& sub,
                                                const SimulatorOptions& options,
                                                const SimulationResult& result) {
  std::vector<fs::path> written;
  for (std::size_t d = 0; d < result.streams.size(); ++d) {
    const DeviceStream& stream = result.streams[d];
    const fs::path stream_rel =
        sub / (DeviceFileStem(static_cast<int>(d), stream) + std::string(kBodyStreamExtension));
    KINMOCAP_RETURN_IF_ERROR(WriteBodyStream(outputs->Staged(stream_rel), stream));
    written.push_back(outputs->folder() / stream_rel);
    if (stream.info.calibration) {
      const fs::path calibration_rel =
          sub / (DeviceFileStem(static_cast<int>(d), stream) + "_factory_calibration.json");
      KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(outputs->Staged(calibration_rel),
                                                   FactoryCalibrationToJson(*stream.info.calibration)));
      written.push_back(outputs->folder() / calibration_rel);
    }
  }
  const fs::path truth_dir = outputs->Staged(sub / "truth" / kGroundTruthJsonName).parent_path();
  KINMOCAP_RETURN_IF_ERROR(WriteGroundTruth(truth_dir, result.truth));
  written.push_back(outputs->folder() / sub / "truth" / kGroundTruthJsonName);
  written.push_back(outputs->folder() / sub / "truth" / kGroundTruthJointsName);
  KINMOCAP_RETURN_IF_ERROR(
      WriteFileAtomically(outputs->Staged(sub / "options.json"), SimulatorOptionsToJson(options)));
  written.push_back(outputs->folder() / sub / "options.json");
  return written;
}

nlohmann::ordered_json SyncOptionsJson(const SessionSyncOptions& options) {
  return {{"match_tolerance_us", options.sync.match_tolerance_us}, {"clock", ClockModeName(options.clock)}};
}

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

struct FuseOutputs {
  fs::path fused_jsonl, fused_csv, angles_csv, projections_csv, sync_report, options, quality;
};

// The files `fuse` owns in its output folder.
constexpr const char* kFuseOutputNames[] = {"fused.jsonl",
                                            "fused.csv",
                                            "angles.csv",
                                            "projections.csv",
                                            "sync_report.json",
                                            "options.json",
                                            "quality.txt"};

// Where a FileFuseSink writes fuse's four data files in the output set.
FileFuseSink::Paths FuseStagedPaths(OutputSet* outputs) {
  return {outputs->Staged("fused.jsonl"),
          outputs->Staged("fused.csv"),
          outputs->Staged("angles.csv"),
          outputs->Staged("projections.csv")};
}

// Stages fuse's outputs in `sub` of the output set; returns their final paths. `streamed`: the four data
// files (fused.jsonl, fused.csv, angles.csv, projections.csv) were already written by a FileFuseSink on
// FuseStagedPaths, only the reports are written here.
StatusOr<FuseOutputs> WriteFuseOutputs(OutputSet* outputs,
                                       const fs::path& sub,
                                       const FuseSessionResult& result,
                                       const FuseSessionOptions& options,
                                       const nlohmann::ordered_json& extra_options,
                                       bool streamed = false) {
  const fs::path dir = outputs->folder() / sub;
  FuseOutputs out{dir / "fused.jsonl",
                  dir / "fused.csv",
                  dir / "angles.csv",
                  dir / "projections.csv",
                  dir / "sync_report.json",
                  dir / "options.json",
                  dir / "quality.txt"};
  auto staged = [&](const char* name) { return outputs->Staged(sub / name); };
  if (!streamed) {
    KINMOCAP_RETURN_IF_ERROR(WriteFusedStream(staged("fused.jsonl"), result.fused));
    KINMOCAP_RETURN_IF_ERROR(WriteFusedCsv(staged("fused.csv"), result.fused));
    KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(staged("angles.csv"), AnglesToCsv(result.angles)));
    KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(
        staged("projections.csv"), ProjectionsToCsv(result.projections, options.zero_distortion)));
  }
  KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(
      staged("sync_report.json"),
      SyncReportToJson(result.sync.result.report, result.fused.device_serials, result.sync.clock)));
  nlohmann::ordered_json effective = extra_options;
  effective["sync"] = SyncOptionsJson(options.sync);
  effective["fusion"] = {{"method", FusionMethodName(options.fusion.method)},
                         {"min_confidence", ConfidenceName(options.fusion.min_confidence)}};
  if (options.fusion.method == FusionMethod::kKinmocap) {
    const RobustFusionOptions& r = options.robust;
    effective["robust"] = {{"association_gate_mm", r.association_gate_mm},
                           {"max_lost_s", r.max_lost_s},
                           {"flip_hysteresis_mm", r.flip_hysteresis_mm},
                           {"lateral_base_mm", r.lateral_base_mm},
                           {"lateral_per_m_mm", r.lateral_per_m_mm},
                           {"axial_factor", r.axial_factor},
                           {"low_sigma_factor", r.low_sigma_factor},
                           {"outlier_mahalanobis", r.outlier_mahalanobis}};
    const TemporalFilterOptions& f = options.filter;
    effective["filter"] = {{"enabled", f.enabled},
                           {"position_min_cutoff_hz", f.position.min_cutoff_hz},
                           {"position_beta", f.position.beta},
                           {"position_noise_deadband_factor", f.position.noise_deadband_factor},
                           {"filter_orientations", f.filter_orientations},
                           {"max_gap_ms", std::chrono::duration<double, std::milli>(f.gap.max_gap).count()},
                           {"bone_lengths", f.bones.enabled}};
  }
  effective["zero_distortion"] = options.zero_distortion;
  KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(staged("options.json"), effective.dump(2) + "\n"));
  std::string quality;
  for (const std::string& line : result.quality) quality += line + "\n";
  KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(staged("quality.txt"), quality));
  return out;
}

std::string FormatFuseSummary(const FuseSessionResult& result) {
  std::string out;
  const SyncReport& report = result.sync.result.report;
  out += "synchronized sets: " + std::to_string(report.sets_made) + " (" +
         std::to_string(report.sets_with_all_devices) + " with every device), largest residual " +
         std::to_string(report.max_residual_us) + " us, clock alignment: " + result.sync.clock.method + "\n";
  for (std::size_t d = 0; d < result.fused.device_serials.size(); ++d) {
    auto at = [&](const std::vector<int>& v) { return d < v.size() ? v[d] : 0; };
    auto at64 = [&](const std::vector<std::int64_t>& v) { return d < v.size() ? v[d] : 0; };
    out += "  " + result.fused.device_serials[d] + ": " + std::to_string(at(report.frames_per_device)) +
           " frames, " + std::to_string(at(report.frames_dropped_per_device)) + " dropped" +
           (result.stats.num_sets > 0
                ? ", " + std::to_string(at64(result.stats.num_joints_contributed)) + " joints contributed"
                : std::string()) +
           "\n";
  }
  for (const std::string& line : result.sync.clock.lines) out += "  clock: " + line + "\n";
  const bool robust = result.robust_stats.num_sets > 0;
  if (robust) {
    const RobustFusionStats& r = result.robust_stats;
    out += "people: " + std::to_string(r.num_people_created) + " ids issued, " +
           std::to_string(r.num_output_bodies) + " fused bodies, " + std::to_string(r.num_duplicate_merges) +
           " duplicate tracks merged\n";
    for (std::size_t d = 0; d < result.fused.device_serials.size(); ++d) {
      auto at64 = [&](const std::vector<std::int64_t>& v) { return d < v.size() ? v[d] : 0; };
      out += "  " + result.fused.device_serials[d] + ": " + std::to_string(at64(r.num_bodies)) + " bodies, " +
             std::to_string(at64(r.num_swapped)) + " left/right flips undone, " +
             std::to_string(at64(r.num_joints_contributed)) + " joints contributed, " +
             std::to_string(at64(r.num_joints_rejected)) + " rejected as outliers\n";
    }
    const TemporalFilterSummary& f = result.filter_summary;
    if (f.num_frames > 0) {
      out += "filter: " + std::to_string(f.gaps.num_joints_filled) + " joint samples filled in " +
             std::to_string(f.gaps.num_gaps_filled) + " short gaps (" + std::to_string(f.gaps.num_gaps_left) +
             " longer gaps left empty), bone-length CV " + Fixed(f.bones.mean_cv_before, 4) + " -> " +
             Fixed(f.bones.mean_cv_after, 4) + "\n";
    }
  }
  const auto& by_level =
      robust ? result.robust_stats.num_joints_by_confidence : result.stats.num_joints_by_confidence;
  const std::int64_t total = by_level[0] + by_level[1] + by_level[2] + by_level[3];
  if (total > 0) {
    out += "fused joints: MEDIUM " + Fixed(100.0 * by_level[2] / total, 1) + "%, LOW " +
           Fixed(100.0 * by_level[1] / total, 1) + "%, NONE " + Fixed(100.0 * by_level[0] / total, 1) + "%\n";
  }
  if (!result.quality.empty()) out += "quality without ground truth:\n";
  for (const std::string& line : result.quality) out += "  " + line + "\n";
  for (const std::string& warning : report.warnings) out += "warning: " + warning + "\n";
  for (const std::string& warning : result.warnings) out += "warning: " + warning + "\n";
  return out;
}

// The overlay for one set: every device's selected body and the fused body.
cv::Mat RenderSetOverlay(const std::vector<DeviceStream>& streams,
                         const SyncedSet& set,
                         const FusedFrame& fused,
                         const std::vector<Rigid3d>& transforms,
                         const CameraIntrinsics& intrinsics,
                         const std::optional<FloorPlane>& floor,
                         const std::string& caption) {
  OverlayInput input;
  input.master_color = intrinsics;
  for (std::size_t d = 0; d < streams.size(); ++d) {
    std::optional<OverlaySkeleton> skeleton;
    if (set.Has(static_cast<int>(d))) {
      const BodyFrame& frame = streams[d].frames[*set.frame_index[d]];
      if (!frame.bodies.empty()) {
        skeleton = OverlaySkeletonFromBody(
            d == 0 ? "master" : "sub " + std::to_string(d), frame.bodies.front(), transforms[d]);
      }
    }
    input.device_skeletons.push_back(skeleton);
  }
  if (!fused.bodies.empty()) input.fused = OverlaySkeletonFromFused("fused", fused.bodies.front());
  input.floor = floor;
  input.caption = caption;
  return RenderOverlay(input, OverlayOptions());
}

}  // namespace

std::string VersionString() { return "0.1.0"; }

Status RunSimulateImpl(const SimulateCommandOptions& command, std::ostream& out) {
  if (command.list_presets) {
    for (const std::string& name : PresetNames()) out << name << "\n";
    return Status::Ok();
  }
  SimulatorOptions options;
  if (!command.scenario_path.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(options, ReadScenarioFile(command.scenario_path));
  } else {
    StatusOr<SimulatorOptions> preset = PresetByName(command.preset);
    if (!preset.ok()) return preset.status();
    options = *preset;
  }
  if (command.seed) options.seed = *command.seed;
  if (command.duration_s) {
    const double scale = *command.duration_s / options.duration_s;
    options.duration_s = *command.duration_s;
    for (PhaseOptions& phase : options.phases) {  // keep the phases' proportions
      phase.start_s *= scale;
      phase.end_s *= scale;
    }
  }
  return Guard(
      command.scenario_path.empty() ? "preset " + command.preset : command.scenario_path.string(), [&] {
        options.Check();
        const Clock::time_point start = Clock::now();
        const std::vector<fs::path> inputs = {command.scenario_path};
        KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out_dir / "options.json"}, inputs));
        spdlog::info("simulating {} devices, {} people, {:.1f} s at {:.0f} fps (seed {})",
                     options.rig.num_devices,
                     options.people.size(),
                     options.duration_s,
                     options.rig.fps,
                     options.seed);
        const SimulationResult result = Simulate(options, ProgressLogger("simulate"));
        KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(command.out_dir, inputs));
        KINMOCAP_RETURN_IF_ERROR(ClaimSimulationFolder(&outputs, "", SimulationFiles(result), command.force));
        StatusOr<std::vector<fs::path>> written = WriteSimulation(&outputs, "", options, result);
        if (!written.ok()) return written.status();
        KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
        out << "simulated " << result.streams.size() << " devices, " << result.truth.samples.size()
            << " captures each, in " << Fixed(SecondsSince(start), 2) << " s; wrote:\n";
        for (const fs::path& path : *written) out << "  " << path.string() << "\n";
        return Status::Ok();
      });
}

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

Status RunFuseImpl(const FuseCommandOptions& command, std::ostream& out) {
  std::vector<fs::path> inputs = command.streams;
  inputs.push_back(command.calib);
  std::vector<fs::path> outputs_to_write;
  for (const char* name : kFuseOutputNames) outputs_to_write.push_back(command.out_dir / name);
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
  options.filter.enabled = !command.no_filter;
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
                                 files.quality}) {
      out << "  " << path.string() << "\n";
    }
    return Status::Ok();
  });
}

Status RunAnglesImpl(const AnglesCommandOptions& command, std::ostream& out) {
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out}, {command.fused}));
  // Streamed: one fused frame in memory at a time, rows written as they come.
  std::vector<std::string> warnings;
  KINMOCAP_ASSIGN_OR_RETURN(FusedStreamReader reader,
                            FusedStreamReader::Open(command.fused, {command.strict}, &warnings));
  for (const std::string& warning : warnings) spdlog::warn("{}", warning);
  KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(FolderOf(command.out), {command.fused}));
  KINMOCAP_ASSIGN_OR_RETURN(AtomicFileWriter file,
                            AtomicFileWriter::Open(outputs.Staged(command.out.filename())));
  std::string text = AnglesCsvHeader();
  std::size_t rows = 0;
  FusedFrame frame;
  while (true) {
    KINMOCAP_ASSIGN_OR_RETURN(const bool more, reader.Next(&frame));
    if (!more) break;
    for (const FusedBody& body : frame.bodies) {
      AppendAngleRow({frame.timestamp, body.person_id, ComputeJointAngles(body)}, &text);
      ++rows;
    }
    if (text.size() >= (std::size_t{1} << 20)) {
      KINMOCAP_RETURN_IF_ERROR(file.Append(text));
      text.clear();
    }
  }
  KINMOCAP_RETURN_IF_ERROR(file.Append(text));
  KINMOCAP_RETURN_IF_ERROR(file.Commit());
  KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
  out << "wrote " << rows << " rows of angles A-L to " << command.out.string() << "\n";
  return Status::Ok();
}

Status RunEvalImpl(const EvalCommandOptions& command, std::ostream& out) {
  fs::path fused_path = command.fused;
  if (fs::is_directory(fused_path)) fused_path /= "fused.jsonl";
  std::vector<fs::path> input_paths = command.streams;
  for (const fs::path& path : {command.truth_dir, fused_path, command.calib}) input_paths.push_back(path);
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.report}, input_paths));
  KINMOCAP_ASSIGN_OR_RETURN(GroundTruth truth, ReadGroundTruth(command.truth_dir));
  std::vector<std::string> warnings;
  KINMOCAP_ASSIGN_OR_RETURN(FusedSession session, ReadFusedStream(fused_path, {command.strict}, &warnings));
  for (const std::string& warning : warnings) spdlog::warn("{}", warning);
  EvaluationInputs inputs;
  inputs.truth = &truth;
  if (!command.streams.empty()) {
    if (command.calib.empty())
      return InvalidArgumentError("--streams needs --calib to place each device in the master frame");
    KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceStream> loaded,
                              LoadDeviceStreams(command.streams, {command.strict}));
    KINMOCAP_ASSIGN_OR_RETURN(RigCalibration rig, ReadRigCalibration(command.calib));
    KINMOCAP_ASSIGN_OR_RETURN(const RigStreams placed, ApplyRig(loaded, rig));
    const std::vector<DeviceStream>& streams = placed.streams;
    const std::vector<Rigid3d>& transforms = placed.master_color_from_device_depth;
    inputs.master_depth_delay_us = streams[0].info.depth_delay_off_color_us;
    KINMOCAP_ASSIGN_OR_RETURN(SessionSync sync, SynchronizeSession(streams, SessionSyncOptions()));
    for (std::size_t d = 0; d < streams.size(); ++d) {
      inputs.sources.push_back(DevicePoses(d == 0 ? "master" : "sub" + std::to_string(d),
                                           streams[d],
                                           static_cast<int>(d),
                                           sync.result.sets,
                                           transforms[d]));
    }
    inputs.calibration = rig;
  } else if (!command.calib.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(RigCalibration rig, ReadRigCalibration(command.calib));
    inputs.calibration = rig;
  }
  inputs.sources.push_back(FusedPoses("fused", session.frames));
  return Guard("eval", [&]() -> Status {
    const SessionEvaluation evaluation = EvaluateSession(inputs, EvaluationOptions());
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

Status RunDemoImpl(const DemoCommandOptions& command, std::ostream& out) {
  return Guard("demo", [&]() -> Status {
    const Clock::time_point start = Clock::now();
    SimulatorOptions sim_options = DefaultPreset();
    if (command.seed) sim_options.seed = *command.seed;
    sim_options.Check();
    out << "kinmocap demo: " << sim_options.rig.num_devices << " simulated Azure Kinects, "
        << Fixed(sim_options.duration_s, 0) << " s, phases:";
    for (const PhaseOptions& phase : sim_options.phases) out << " " << phase.name;
    out << std::endl;
    // The demo owns its whole folder: every file is staged and replaced together at the end.
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(command.out_dir, {}));
    spdlog::info("simulating (seed {})", sim_options.seed);
    const SimulationResult sim = Simulate(sim_options, ProgressLogger("simulate"));
    KINMOCAP_RETURN_IF_ERROR(ClaimSimulationFolder(&outputs, "sim", SimulationFiles(sim), /*force=*/true));
    KINMOCAP_ASSIGN_OR_RETURN(std::vector<fs::path> sim_files,
                              WriteSimulation(&outputs, "sim", sim_options, sim));
    const std::vector<DeviceStream>& streams = sim.streams;

    // The calibration take: the same rig (same devices, same seed) with the person walking through the
    // capture volume, which makes the devices' depth offsets observable.
    SimulatorOptions walk_options = CalibrationWalkPreset();
    walk_options.seed = sim_options.seed;
    spdlog::info("simulating the calibration walk (seed {})", walk_options.seed);
    const SimulationResult walk = Simulate(walk_options, ProgressLogger("simulate calibration walk"));
    KINMOCAP_RETURN_IF_ERROR(
        ClaimSimulationFolder(&outputs, "sim_calibration_walk", SimulationFiles(walk), /*force=*/true));
    KINMOCAP_ASSIGN_OR_RETURN(std::vector<fs::path> walk_files,
                              WriteSimulation(&outputs, "sim_calibration_walk", walk_options, walk));

    spdlog::info("calibrating from body joints (calibration walk)");
    CalibrateSessionOptions calibrate_options;
    KINMOCAP_ASSIGN_OR_RETURN(CalibrateSessionResult calibration,
                              CalibrateSession(walk.streams, calibrate_options));
    const fs::path calibration_path = command.out_dir / "calibration.json";
    KINMOCAP_RETURN_IF_ERROR(WriteRigCalibration(outputs.Staged("calibration.json"), calibration.rig));
    // For comparison: calibrating from the experiment take itself (the person stays near the centre, so
    // the depth offsets are not observable and the rigid fit is kept).
    spdlog::info("calibrating from body joints (experiment take, for comparison)");
    KINMOCAP_ASSIGN_OR_RETURN(CalibrateSessionResult standing, CalibrateSession(streams, calibrate_options));

    spdlog::info("fusing (kinmocap, and the paper's rule for comparison)");
    FuseSessionOptions fuse_options;
    fuse_options.fusion.method = FusionMethod::kKinmocap;
    KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult fused, FuseSession(streams, calibration.rig, fuse_options));
    KINMOCAP_ASSIGN_OR_RETURN(
        FuseOutputs fuse_files,
        WriteFuseOutputs(&outputs, "fused", fused, fuse_options, {{"command", "demo"}}));
    FuseSessionOptions paper_options;
    paper_options.fusion.method = FusionMethod::kPaper;
    KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult paper, FuseSession(streams, calibration.rig, paper_options));
    KINMOCAP_ASSIGN_OR_RETURN(
        FuseOutputs paper_files,
        WriteFuseOutputs(&outputs, "fused_paper", paper, paper_options, {{"command", "demo"}}));

    spdlog::info("evaluating against ground truth");
    // Each device alone as fusion sees it: through its DeviceJointMap.
    KINMOCAP_ASSIGN_OR_RETURN(const RigStreams placed, ApplyRig(streams, calibration.rig));
    const std::vector<DeviceStream>& corrected_streams = placed.streams;
    const std::vector<Rigid3d>& transforms = placed.master_color_from_device_depth;
    EvaluationInputs inputs;
    inputs.truth = &sim.truth;
    inputs.master_depth_delay_us = streams[0].info.depth_delay_off_color_us;
    inputs.calibration = calibration.rig;
    for (std::size_t d = 0; d < streams.size(); ++d) {
      inputs.sources.push_back(DevicePoses(d == 0 ? "master" : "sub" + std::to_string(d),
                                           corrected_streams[d],
                                           static_cast<int>(d),
                                           fused.sync.result.sets,
                                           transforms[d]));
    }
    inputs.sources.push_back(FusedPoses("fused(paper)", paper.fused.frames));
    inputs.sources.push_back(FusedPoses("fused(kinmocap)", fused.fused.frames));
    const SessionEvaluation evaluation = EvaluateSession(inputs, EvaluationOptions());

    // One overlay per phase, at the phase's middle.
    std::vector<fs::path> overlays;
    const std::optional<CameraIntrinsics> intrinsics = MasterColorIntrinsics(streams, calibration.rig);
    if (intrinsics) {
      const Rigid3d master_color_from_world =
          sim.truth.master_color_from_master_depth * sim.truth.devices[0].world_from_device_depth.Inverse();
      const FloorPlane floor = FloorPlaneFromRigid(master_color_from_world);
      for (const PhaseWindow& phase : evaluation.phases) {
        const std::chrono::microseconds middle = (phase.start + phase.end) / 2;
        std::size_t best = 0;
        for (std::size_t i = 0; i < fused.sync.result.sets.size(); ++i) {
          if (std::abs((fused.sync.result.sets[i].timestamp - middle).count()) <
              std::abs((fused.sync.result.sets[best].timestamp - middle).count())) {
            best = i;
          }
        }
        if (fused.sync.result.sets.empty()) break;
        const cv::Mat image =
            RenderSetOverlay(corrected_streams,
                             fused.sync.result.sets[best],
                             fused.fused.frames[best],
                             transforms,
                             *intrinsics,
                             floor,
                             "phase " + phase.name +
                                 ", t = " + Fixed(fused.sync.result.sets[best].timestamp.count() * 1e-6, 2) +
                                 " s, master colour camera");
        const std::string name = "overlay_" + phase.name + ".png";
        const fs::path path = command.out_dir / name;
        KINMOCAP_RETURN_IF_ERROR(WriteOverlayPng(outputs.Staged(name), image));
        overlays.push_back(path);
      }
    }

    nlohmann::ordered_json report = {{"format", "kinmocap-report"}, {"version", 1}, {"command", "demo"}};
    report["seed"] = sim_options.seed;
    report["evaluation"] = EvaluationToJson(evaluation);
    nlohmann::ordered_json holdout = nlohmann::ordered_json::array();
    for (const HoldoutResidual& h : calibration.holdout) {
      holdout.push_back(
          {{"serial", h.serial}, {"pairs", h.pairs}, {"rms_mm", h.rms_mm}, {"median_mm", h.median_mm}});
    }
    report["calibration_holdout_residual"] = holdout;
    report["sync"] = {{"sets_made", fused.sync.result.report.sets_made},
                      {"sets_with_all_devices", fused.sync.result.report.sets_with_all_devices},
                      {"max_residual_us", fused.sync.result.report.max_residual_us}};
    const fs::path report_path = command.out_dir / "report.json";
    report["elapsed_s"] = SecondsSince(start);

    out << "\ncalibration from joints on the " << Fixed(walk_options.duration_s, 0) << " s calibration walk ("
        << calibration.rig.devices.size() - 1 << " subordinates";
    out << (calibration.summary.depth_offsets_estimated ? ", depth offsets estimated" : ", rigid fit")
        << "), error vs truth:\n"
        << FormatCalibrationTable(evaluation);
    // The simulated displacement along the ray is offset + scale · distance; at the rig radius.
    auto TrueOffsetAtRadius = [&](std::size_t d) {
      return sim.truth.devices[d].depth_offset_mm +
             sim.truth.devices[d].depth_scale * sim_options.rig.radius_mm;
    };
    if (calibration.summary.depth_offsets_estimated) {
      out << "  depth offsets, mm along the rays (estimated / true at the rig radius):";
      for (std::size_t d = 0; d < calibration.rig.devices.size() && d < sim.truth.devices.size(); ++d) {
        out << "  " << calibration.rig.devices[d].serial << " "
            << Fixed(calibration.rig.devices[d].depth_offset_mm, 1) << " / "
            << Fixed(TrueOffsetAtRadius(d), 1);
      }
      out << "\n";
    }
    nlohmann::ordered_json standing_json = nlohmann::ordered_json::array();
    out << "  for comparison, calibrated from the experiment take itself (person near the centre, "
        << (standing.summary.depth_offsets_estimated ? "depth offsets estimated"
                                                     : "depth offsets not observable")
        << "):";
    for (const CalibrationEvaluation& device : EvaluateCalibration(standing.rig, sim.truth)) {
      out << "  " << device.serial << " " << Fixed(device.error.translation_mm, 2) << " mm "
          << Fixed(device.error.rotation_deg, 3) << " deg";
      standing_json.push_back({{"serial", device.serial},
                               {"translation_error_mm", device.error.translation_mm},
                               {"rotation_error_deg", device.error.rotation_deg}});
    }
    out << "\n";
    report["calibration_take"] = {{"preset", "calibration_walk"},
                                  {"duration_s", walk_options.duration_s},
                                  {"depth_offsets_estimated", calibration.summary.depth_offsets_estimated},
                                  {"depth_offset_report", calibration.summary.depth_offset_report}};
    nlohmann::ordered_json offsets = nlohmann::ordered_json::array();
    for (std::size_t d = 0; d < calibration.rig.devices.size() && d < sim.truth.devices.size(); ++d) {
      offsets.push_back({{"serial", calibration.rig.devices[d].serial},
                         {"estimated_mm", calibration.rig.devices[d].depth_offset_mm},
                         {"sigma_mm", calibration.rig.devices[d].depth_offset_sigma_mm},
                         {"true_at_rig_radius_mm", TrueOffsetAtRadius(d)}});
    }
    report["calibration_take"]["depth_offsets"] = offsets;
    report["calibration_from_experiment_take"] = standing_json;
    out << "\naccuracy per phase (master colour frame):\n" << FormatEvaluationTable(evaluation);
    out << "\nsynchronized sets: " << fused.sync.result.report.sets_made << ", largest residual "
        << fused.sync.result.report.max_residual_us << " us\n";
    report["outputs"] = {{"simulation", (command.out_dir / "sim").string()},
                         {"calibration_walk", (command.out_dir / "sim_calibration_walk").string()},
                         {"calibration", calibration_path.string()},
                         {"fused", fuse_files.fused_jsonl.string()},
                         {"fused_paper", paper_files.fused_jsonl.string()},
                         {"fused_csv", fuse_files.fused_csv.string()},
                         {"angles", fuse_files.angles_csv.string()},
                         {"projections", fuse_files.projections_csv.string()},
                         {"sync_report", fuse_files.sync_report.string()}};
    nlohmann::ordered_json overlay_list = nlohmann::ordered_json::array();
    for (const fs::path& path : overlays) overlay_list.push_back(path.string());
    report["outputs"]["overlays"] = overlay_list;
    KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(outputs.Staged("report.json"), report.dump(2) + "\n"));
    KINMOCAP_RETURN_IF_ERROR(outputs.Commit());

    out << "\noutputs:\n";
    out << "  simulation   " << (command.out_dir / "sim").string() << "/ (" << sim_files.size()
        << " files)\n";
    out << "  calib. walk  " << (command.out_dir / "sim_calibration_walk").string() << "/ ("
        << walk_files.size() << " files)\n";
    out << "  calibration  " << calibration_path.string() << "\n";
    out << "  fused        " << fuse_files.fused_jsonl.string() << ", " << fuse_files.fused_csv.string()
        << "\n";
    out << "  paper's rule " << paper_files.fused_jsonl.string() << ", " << paper_files.fused_csv.string()
        << "\n";
    out << "  angles       " << fuse_files.angles_csv.string() << "\n";
    out << "  projections  " << fuse_files.projections_csv.string() << "\n";
    out << "  sync report  " << fuse_files.sync_report.string() << "\n";
    for (const fs::path& path : overlays) out << "  overlay      " << path.string() << "\n";
    out << "  report       " << report_path.string() << "\n";
    out << "done in " << Fixed(SecondsSince(start), 1) << " s\n";
    return Status::Ok();
  });
}

Status RunImportImpl(const ImportCommandOptions& command, std::ostream& out) {
  std::vector<fs::path> inputs = {
      command.input, command.recording, command.sidecar, DeviceSidecarPathFor(command.input)};
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out}, inputs));
  KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, LoadDeviceStream(command.input, {command.strict}));
  if (!command.recording.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open(command.recording));
    const DeviceInfo recorded = ToDeviceInfo(reader->info());
    stream.info.serial = recorded.serial.empty() ? stream.info.serial : recorded.serial;
    stream.info.role = recorded.role;
    stream.info.subordinate_delay_off_master_us = recorded.subordinate_delay_off_master_us;
    stream.info.depth_delay_off_color_us = recorded.depth_delay_off_color_us;
    stream.info.depth_mode = recorded.depth_mode;
    stream.info.color_resolution = recorded.color_resolution;
    if (recorded.calibration) stream.info.calibration = recorded.calibration;
    stream.info.notes.push_back("device metadata from " + command.recording.string());
    if (!reader->info().calibration_error.empty()) {
      stream.info.notes.push_back(
          "warning: " + command.recording.string() + ": " + reader->info().calibration_error +
          "; the stream has no factory calibration from the recording (give --sidecar "
          "with factory_calibration_file)");
    }
  }
  if (!command.sidecar.empty()) KINMOCAP_RETURN_IF_ERROR(ApplySidecar(command.sidecar, &stream.info));
  for (BodyFrame& frame : stream.frames) frame.device_index = 0;
  KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(FolderOf(command.out), inputs));
  KINMOCAP_RETURN_IF_ERROR(WriteBodyStream(outputs.Staged(command.out.filename()), stream));
  KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
  out << "imported " << stream.frames.size() << " frames of device " << stream.info.serial << " ("
      << DeviceRoleName(stream.info.role) << ") from " << command.input.string() << " to "
      << command.out.string() << "\n";
  for (const std::string& note : stream.info.notes) {
    out << (note.rfind("warning: ", 0) == 0 ? "  " : "  note: ") << note << "\n";
  }
  return Status::Ok();
}

namespace {

// `kinmocap info calib.json`: per device the pose, method, quality figures and depth offset.
Status DescribeRigCalibration(const fs::path& path, const RigCalibration& rig, bool json, std::ostream& out) {
  if (json) {
    nlohmann::ordered_json devices = nlohmann::ordered_json::array();
    for (const DeviceExtrinsics& d : rig.devices) {
      const Rigid3d& t = d.master_depth_from_device_depth;
      devices.push_back(
          {{"serial", d.serial},
           {"role", DeviceRoleName(d.role)},
           {"method", d.method},
           {"translation_mm", {t.translation_mm.x(), t.translation_mm.y(), t.translation_mm.z()}},
           {"rotation_deg", RotationDistanceDeg(t, Rigid3d::Identity())},
           {"residual_rms_mm", d.residual_rms_mm},
           {"reprojection_rms_px", d.reprojection_rms_px},
           {"translation_sigma_mm", d.translation_sigma_mm},
           {"rotation_sigma_deg", d.rotation_sigma_deg},
           {"depth_offset_mm", d.depth_offset_mm},
           {"depth_offset_sigma_mm", d.depth_offset_sigma_mm}});
    }
    out << nlohmann::ordered_json{{"file", path.string()},
                                  {"kind", "rig calibration"},
                                  {"devices", devices},
                                  {"has_master_factory_calibration", rig.master_factory.has_value()}}
               .dump(2)
        << "\n";
    return Status::Ok();
  }
  out << path.string() << " (rig calibration, " << rig.devices.size() << " devices)\n";
  for (const DeviceExtrinsics& d : rig.devices) {
    const Rigid3d& t = d.master_depth_from_device_depth;
    out << "  " << d.serial << " (" << DeviceRoleName(d.role) << ", " << (d.method.empty() ? "?" : d.method)
        << "): translation (" << Fixed(t.translation_mm.x(), 1) << ", " << Fixed(t.translation_mm.y(), 1)
        << ", " << Fixed(t.translation_mm.z(), 1) << ") mm, rotation "
        << Fixed(RotationDistanceDeg(t, Rigid3d::Identity()), 2) << " deg";
    if (d.residual_rms_mm > 0.0) out << ", joint residual RMS " << Fixed(d.residual_rms_mm, 1) << " mm";
    if (d.reprojection_rms_px > 0.0) out << ", reprojection RMS " << Fixed(d.reprojection_rms_px, 2) << " px";
    if (d.translation_sigma_mm > 0.0) {
      out << ", 1-sigma " << Fixed(d.translation_sigma_mm, 2) << " mm / " << Fixed(d.rotation_sigma_deg, 3)
          << " deg";
    }
    if (d.depth_offset_mm != 0.0) {
      out << ", depth offset " << Fixed(d.depth_offset_mm, 1) << " +- " << Fixed(d.depth_offset_sigma_mm, 1)
          << " mm";
    }
    out << "\n";
  }
  out << "  master colour from depth: factory calibration " << (rig.master_factory ? "included" : "absent")
      << "\n";
  return Status::Ok();
}

}  // namespace

Status RunInfoImpl(const InfoCommandOptions& command, std::ostream& out) {
  std::string extension = command.file.extension().string();
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (extension == ".mkv") {
    KINMOCAP_ASSIGN_OR_RETURN(RecordingSummary summary, SummarizeRecording(command.file));
    out << (command.json ? RecordingSummaryToJson(summary) + "\n" : FormatRecordingSummary(summary));
    return Status::Ok();
  }
  if (extension == ".json") {
    // A rig calibration (kinmocap calibrate), else an offline_processor body-tracking export.
    KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(command.file));
    if (text.find("\"kinmocap rig calibration\"") != std::string::npos) {
      KINMOCAP_ASSIGN_OR_RETURN(const RigCalibration rig,
                                ParseRigCalibrationJson(text, command.file.string()));
      return DescribeRigCalibration(command.file, rig, command.json, out);
    }
  }
  KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, LoadDeviceStream(command.file, {command.strict}));
  std::int64_t bodies = 0;
  std::array<std::int64_t, kNumConfidenceLevels> by_level{};
  for (const BodyFrame& frame : stream.frames) {
    bodies += static_cast<std::int64_t>(frame.bodies.size());
    for (const Body& body : frame.bodies) {
      for (const Joint& joint : body.joints) ++by_level[static_cast<int>(joint.confidence)];
    }
  }
  const std::int64_t first = stream.frames.empty() ? 0 : stream.frames.front().device_timestamp.count();
  const std::int64_t last = stream.frames.empty() ? 0 : stream.frames.back().device_timestamp.count();
  if (command.json) {
    nlohmann::ordered_json j = {
        {"file", command.file.string()},
        {"serial", stream.info.serial},
        {"role", DeviceRoleName(stream.info.role)},
        {"subordinate_delay_off_master_us", stream.info.subordinate_delay_off_master_us},
        {"depth_delay_off_color_us", stream.info.depth_delay_off_color_us},
        {"depth_mode", DepthModeName(stream.info.depth_mode)},
        {"color_resolution", ColorResolutionName(stream.info.color_resolution)},
        {"fps", stream.info.fps},
        {"frames", stream.frames.size()},
        {"bodies", bodies},
        {"first_timestamp_us", first},
        {"last_timestamp_us", last},
        {"joints_by_confidence",
         {{"NONE", by_level[0]}, {"LOW", by_level[1]}, {"MEDIUM", by_level[2]}, {"HIGH", by_level[3]}}},
        {"has_factory_calibration", stream.info.calibration.has_value()},
        {"notes", stream.info.notes}};
    out << j.dump(2) << "\n";
    return Status::Ok();
  }
  out << command.file.string() << "\n";
  out << "  device       " << stream.info.serial << " (" << DeviceRoleName(stream.info.role) << ")\n";
  out << "  delays       subordinate " << stream.info.subordinate_delay_off_master_us
      << " us, depth off colour " << stream.info.depth_delay_off_color_us << " us\n";
  out << "  modes        depth " << DepthModeName(stream.info.depth_mode) << ", colour "
      << ColorResolutionName(stream.info.color_resolution) << ", " << Fixed(stream.info.fps, 1) << " fps\n";
  out << "  frames       " << stream.frames.size() << " (" << bodies << " bodies), " << first << " .. "
      << last << " us (" << Fixed((last - first) * 1e-6, 2) << " s)\n";
  out << "  joints       MEDIUM " << by_level[2] << ", LOW " << by_level[1] << ", NONE " << by_level[0]
      << ", HIGH " << by_level[3] << "\n";
  if (stream.info.calibration) {
    const CameraIntrinsics depth = stream.info.calibration->DepthIntrinsics(
        stream.info.depth_mode == DepthMode::kOff ? DepthMode::kNfovUnbinned : stream.info.depth_mode);
    out << "  depth intr.  fx " << Fixed(depth.fx, 2) << " fy " << Fixed(depth.fy, 2) << " cx "
        << Fixed(depth.cx, 2) << " cy " << Fixed(depth.cy, 2) << " (" << depth.width << "x" << depth.height
        << ")\n";
  } else {
    out << "  calibration  none\n";
  }
  for (const std::string& note : stream.info.notes) out << "  note         " << note << "\n";
  return Status::Ok();
}

Status RunBenchAccuracyImpl(const BenchAccuracyCommandOptions& command, std::ostream& out) {
  AccuracySuiteOptions options;
  options.small = command.small;
  options.only = command.scenarios;
  options.seed = command.seed;
  std::filesystem::path cmu_path = command.cmu_scenario;
  if (cmu_path.empty() && fs::exists("scenarios/cmu_walk.json")) cmu_path = "scenarios/cmu_walk.json";
  if (!cmu_path.empty()) {
    StatusOr<SimulatorOptions> cmu = ReadScenarioFile(cmu_path);
    if (!cmu.ok()) return cmu.status().WithPrefix("--cmu-scenario " + cmu_path.string());
    options.cmu = *cmu;
  }
  if (!command.json.empty()) KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.json}, {cmu_path}));
  if (command.list) {
    for (const AccuracyScenario& s : AccuracyScenarios(command.small, options.cmu, command.seed)) {
      out << s.name << ": " << s.description << " (" << Fixed(s.simulation.duration_s, 0) << " s)\n";
    }
    return Status::Ok();
  }
  return Guard("bench-accuracy", [&]() -> Status {
    const Clock::time_point start = Clock::now();
    KINMOCAP_ASSIGN_OR_RETURN(AccuracySuiteResult result,
                              RunAccuracySuite(options, [](const std::string& name, int index, int count) {
                                spdlog::info("scenario {}/{}: {}", index + 1, count, name);
                              }));
    out << FormatAccuracySuite(result);
    out << "ran " << result.scenarios.size() << " scenarios in " << Fixed(SecondsSince(start), 1) << " s\n";
    if (!command.json.empty()) {
      KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(FolderOf(command.json), {cmu_path}));
      KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(outputs.Staged(command.json.filename()),
                                                   AccuracySuiteToJson(result).dump(2) + "\n"));
      KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
      out << "wrote " << command.json.string() << "\n";
    }
    if (!result.AllGoalsMet()) {
      int failed = 0, total = 0;
      for (const ScenarioAccuracy& s : result.scenarios) {
        for (const GoalCheck& g : s.goals) {
          ++total;
          if (!g.passed) ++failed;
        }
      }
      return FailedPreconditionError(std::to_string(failed) + " of " + std::to_string(total) +
                                     " accuracy goals not met (see the [FAIL] lines)");
    }
    return Status::Ok();
  });
}

}  // namespace kinmocap
