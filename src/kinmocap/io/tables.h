// File: tables.h
// -----------------------------------------------------------------------------
// Small tabular outputs of `kinmocap fuse` / `kinmocap angles` (docs/formats.md):
//   angles.csv       timestamp_us, person_id, one column per paper angle A..L, then the 16 signed ISB
//                    angles (kinematics/clinical_angles.h), degrees; empty = undefined
//   projections.csv  timestamp_us, person_id, NAME_u, NAME_v per joint (master colour pixels; empty = not
//                    projected: NONE joint, behind the camera or outside the lens' valid radius)
//   sync_report.json the synchronizer's per-run report with the clock-alignment lines
//   quality.json     the figures of quality.txt (eval/quality.h QualityReport): calibration residual per
//                    device (overall, per joint group and per joint), confidence, bone-length variation and
//                    jitter per device and fused
//
// Example:
//   std::vector<AngleRow> rows = ...;
//   KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(dir / "angles.csv", AnglesToCsv(rows)));
#pragma once

#include "kinmocap/eval/quality.h"
#include "kinmocap/kinematics/clinical_angles.h"
#include "kinmocap/kinematics/joint_angles.h"
#include "kinmocap/skeleton/joints.h"
#include "kinmocap/sync/synchronizer.h"

#include <Eigen/Core>
#include <array>
#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct AngleRow {
  std::chrono::microseconds timestamp{0};
  std::uint32_t person_id = 0;
  JointAngles angles_deg{};
  ClinicalAngles clinical_deg{};
};
// Header: "timestamp_us,person_id,A_right_elbow,...,L_left_ankle,hip_flexion_left,...,
// shoulder_plane_of_elevation_right"; values with 3 decimals.
std::string AnglesToCsv(const std::vector<AngleRow>& rows);
// The same, row by row (streaming writers): AnglesToCsv = AnglesCsvHeader + AppendAngleRow per row.
std::string AnglesCsvHeader();
void AppendAngleRow(const AngleRow& row, std::string* out);

struct ProjectionRow {
  std::chrono::microseconds timestamp{0};
  std::uint32_t person_id = 0;
  std::array<std::optional<Eigen::Vector2d>, kNumJoints> pixel{};
};
std::string ProjectionsToCsv(const std::vector<ProjectionRow>& rows, bool zero_distortion);
std::string ProjectionsCsvHeader(bool zero_distortion);
void AppendProjectionRow(const ProjectionRow& row, std::string* out);

struct ClockAlignmentReport {
  std::string method;                         // "device", "constant_offset", "motion"
  std::vector<std::int64_t> clock_offset_us;  // per device (empty: none applied)
  std::vector<std::string> lines;             // one line per device, human-readable
};
std::string SyncReportToJson(const SyncReport& report,
                             const std::vector<std::string>& serials,
                             const ClockAlignmentReport& clock);

// quality.json: {"format":"kinmocap-quality","version":1,"calibration_residual":{"reference_device":0,
// "sets_evaluated":N,"devices":[{"device":1,"samples","rms_mm","mean_mm","median_mm","max_mm","sets_used",
// "sets_mirror_swapped","joint_group_median_mm":{"torso":30.4,...},"per_joint":{"PELVIS":{"samples","rms_mm",
// "median_mm","max_mm"},...}}]},"devices":[{"name":"device 0","frames","frames_with_body","fraction_medium",
// "bones_used","bone_length_cv_mean","bone_length_cv_median","jitter_candidates","jitter_samples",
// "jitter_still_fraction","jitter_mean_mm_per_frame2","jitter_median_mm_per_frame2"}],"fused":{same keys}}
// (docs/formats.md); the numbers of FormatQualityReport, unrounded.
std::string QualityReportToJson(const QualityReport& report);

}  // namespace kinmocap
