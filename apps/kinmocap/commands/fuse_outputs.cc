#include "commands/fuse_outputs.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/tables.h"

#include "commands/command_util.h"

#include <chrono>

namespace kinmocap::internal {

namespace fs = std::filesystem;

FileFuseSink::Paths FuseStagedPaths(OutputSet* outputs) {
  return {outputs->Staged("fused.jsonl"),
          outputs->Staged("fused.csv"),
          outputs->Staged("angles.csv"),
          outputs->Staged("projections.csv")};
}

StatusOr<FuseOutputs> WriteFuseOutputs(OutputSet* outputs,
                                       const fs::path& sub,
                                       const FuseSessionResult& result,
                                       const FuseSessionOptions& options,
                                       const nlohmann::ordered_json& extra_options,
                                       bool streamed) {
  const fs::path dir = outputs->folder() / sub;
  FuseOutputs out{dir / "fused.jsonl",
                  dir / "fused.csv",
                  dir / "angles.csv",
                  dir / "projections.csv",
                  dir / "sync_report.json",
                  dir / "options.json",
                  dir / "quality.txt",
                  dir / "quality.json"};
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
                           {"outlier_mahalanobis", r.outlier_mahalanobis},
                           {"bone_lengths", r.bones.enabled}};
    const TemporalFilterOptions& f = options.filter;
    effective["filter"] = {{"enabled", f.enabled},
                           {"passes", options.causal_filter ? "causal" : "forward and backward"},
                           {"position_min_cutoff_hz", f.position.min_cutoff_hz},
                           {"position_beta", f.position.beta},
                           {"position_d_cutoff_hz", f.position.d_cutoff_hz},
                           {"position_noise_deadband_factor", f.position.noise_deadband_factor},
                           {"position_compensate_lag", f.position.compensate_lag},
                           {"filter_orientations", f.filter_orientations},
                           {"max_gap_ms", std::chrono::duration<double, std::milli>(f.gap.max_gap).count()},
                           {"bone_lengths", f.bones.enabled}};
  }
  effective["zero_distortion"] = options.zero_distortion;
  KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(staged("options.json"), effective.dump(2) + "\n"));
  std::string quality;
  for (const std::string& line : result.quality) quality += line + "\n";
  KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(staged("quality.txt"), quality));
  KINMOCAP_RETURN_IF_ERROR(
      WriteFileAtomically(staged("quality.json"), QualityReportToJson(result.quality_report)));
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

}  // namespace kinmocap::internal
