#include "kinmocap/io/tables.h"

#include <cstdio>
#include <nlohmann/json.hpp>

namespace kinmocap {
namespace {

void AppendNumber(std::string* out, double value, int decimals) {
  char buffer[64];
  const int n = std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  out->append(buffer, static_cast<std::size_t>(n));
}

}  // namespace

std::string AnglesCsvHeader() {
  std::string out = "timestamp_us,person_id";
  for (const JointAngleDefinition& definition : JointAngleDefinitions()) {
    out += ',';
    out += definition.letter;
    out += '_';
    out += definition.name;
  }
  for (int k = 0; k < kNumClinicalAngles; ++k) {
    out += ',';
    out += ClinicalAngleName(static_cast<ClinicalAngle>(k));
  }
  out += '\n';
  return out;
}

void AppendAngleRow(const AngleRow& row, std::string* out) {
  *out += std::to_string(row.timestamp.count());
  *out += ',';
  *out += std::to_string(row.person_id);
  for (const std::optional<double>& value : row.angles_deg) {
    *out += ',';
    if (value) AppendNumber(out, *value, 3);
  }
  for (const std::optional<double>& value : row.clinical_deg) {
    *out += ',';
    if (value) AppendNumber(out, *value, 3);
  }
  *out += '\n';
}

std::string AnglesToCsv(const std::vector<AngleRow>& rows) {
  std::string out = AnglesCsvHeader();
  for (const AngleRow& row : rows) AppendAngleRow(row, &out);
  return out;
}

std::string ProjectionsCsvHeader(bool zero_distortion) {
  std::string out =
      "# kinmocap projections v1: master colour image pixels (origin = centre of the top-left pixel), ";
  out += zero_distortion ? "zero distortion (paper s = 1)\n" : "factory distortion model\n";
  out += "timestamp_us,person_id";
  for (JointId joint : AllJoints()) {
    out += ',';
    out += JointName(joint);
    out += "_u,";
    out += JointName(joint);
    out += "_v";
  }
  out += '\n';
  return out;
}

void AppendProjectionRow(const ProjectionRow& row, std::string* out) {
  *out += std::to_string(row.timestamp.count());
  *out += ',';
  *out += std::to_string(row.person_id);
  for (const std::optional<Eigen::Vector2d>& pixel : row.pixel) {
    *out += ',';
    if (pixel) AppendNumber(out, pixel->x(), 2);
    *out += ',';
    if (pixel) AppendNumber(out, pixel->y(), 2);
  }
  *out += '\n';
}

std::string ProjectionsToCsv(const std::vector<ProjectionRow>& rows, bool zero_distortion) {
  std::string out = ProjectionsCsvHeader(zero_distortion);
  for (const ProjectionRow& row : rows) AppendProjectionRow(row, &out);
  return out;
}

std::string SyncReportToJson(const SyncReport& report,
                             const std::vector<std::string>& serials,
                             const ClockAlignmentReport& clock) {
  nlohmann::ordered_json j;
  j["format"] = "kinmocap-sync-report";
  j["version"] = 1;
  j["sets_made"] = report.sets_made;
  j["sets_with_all_devices"] = report.sets_with_all_devices;
  j["max_residual_us"] = report.max_residual_us;
  nlohmann::ordered_json devices = nlohmann::ordered_json::array();
  for (std::size_t d = 0; d < serials.size(); ++d) {
    auto at = [&](const std::vector<int>& v) { return d < v.size() ? v[d] : 0; };
    nlohmann::ordered_json device;
    device["serial"] = serials[d];
    device["frames"] = at(report.frames_per_device);
    device["frames_matched"] = at(report.frames_matched_per_device);
    device["frames_dropped"] = at(report.frames_dropped_per_device);
    device["frames_unmatched"] = at(report.frames_unmatched_per_device);
    device["frames_out_of_order"] = at(report.frames_out_of_order_per_device);
    device["clock_offset_us"] = d < clock.clock_offset_us.size() ? clock.clock_offset_us[d] : 0;
    devices.push_back(device);
  }
  j["devices"] = devices;
  j["clock_alignment"] = {{"method", clock.method}, {"lines", clock.lines}};
  j["warnings"] = report.warnings;
  return j.dump(2) + "\n";
}

namespace {

nlohmann::ordered_json StreamQualityJson(const std::string& name, const StreamQuality& quality) {
  nlohmann::ordered_json j;
  j["name"] = name;
  j["frames"] = quality.confidence.frames;
  j["frames_with_body"] = quality.confidence.frames_with_body;
  j["fraction_medium"] = quality.confidence.fraction_medium;
  j["bones_used"] = quality.bones.bones_used;
  j["bone_length_cv_mean"] = quality.bones.mean_cv;
  j["bone_length_cv_median"] = quality.bones.median_cv;
  j["jitter_candidates"] = quality.jitter.candidates;
  j["jitter_samples"] = quality.jitter.samples;
  j["jitter_still_fraction"] = quality.jitter.still_fraction;
  j["jitter_mean_mm_per_frame2"] = quality.jitter.mean_mm_per_frame2;
  j["jitter_median_mm_per_frame2"] = quality.jitter.median_mm_per_frame2;
  return j;
}

}  // namespace

std::string QualityReportToJson(const QualityReport& report) {
  nlohmann::ordered_json j;
  j["format"] = "kinmocap-quality";
  j["version"] = 1;
  nlohmann::ordered_json residuals = nlohmann::ordered_json::array();
  for (std::size_t d = 0; d < report.residual.devices.size(); ++d) {
    if (static_cast<int>(d) == report.residual.reference_device) continue;
    const DeviceResidual& residual = report.residual.devices[d];
    nlohmann::ordered_json device;
    device["device"] = d;
    device["samples"] = residual.overall.samples;
    device["rms_mm"] = residual.overall.rms_mm;
    device["mean_mm"] = residual.overall.mean_mm;
    device["median_mm"] = residual.overall.median_mm;
    device["max_mm"] = residual.overall.max_mm;
    device["sets_used"] = residual.sets_used;
    device["sets_mirror_swapped"] = residual.sets_mirror_swapped;
    nlohmann::ordered_json groups = nlohmann::ordered_json::object();
    for (const auto& [name, median_mm] : JointGroupMedianResidualsMm(residual)) groups[name] = median_mm;
    device["joint_group_median_mm"] = groups;
    nlohmann::ordered_json joints = nlohmann::ordered_json::object();
    for (int joint = 0; joint < kNumJoints; ++joint) {
      const ResidualStats& stats = residual.per_joint[static_cast<std::size_t>(joint)];
      if (stats.samples == 0) continue;
      joints[std::string(JointName(JointFromIndex(joint)))] = {{"samples", stats.samples},
                                                               {"rms_mm", stats.rms_mm},
                                                               {"median_mm", stats.median_mm},
                                                               {"max_mm", stats.max_mm}};
    }
    device["per_joint"] = joints;
    residuals.push_back(device);
  }
  j["calibration_residual"] = {{"reference_device", report.residual.reference_device},
                               {"sets_evaluated", report.residual.sets_evaluated},
                               {"devices", residuals}};
  nlohmann::ordered_json devices = nlohmann::ordered_json::array();
  for (std::size_t d = 0; d < report.devices.size(); ++d) {
    devices.push_back(StreamQualityJson("device " + std::to_string(d), report.devices[d]));
  }
  j["devices"] = devices;
  j["fused"] = report.fused ? StreamQualityJson("fused", *report.fused) : nlohmann::ordered_json();
  return j.dump(2) + "\n";
}

}  // namespace kinmocap
