// File: tables.h
// -----------------------------------------------------------------------------
// Small tabular outputs of `kinmocap fuse` / `kinmocap angles` (docs/formats.md):
//   angles.csv       timestamp_us, person_id, one column per paper angle A..L, then the 16 signed ISB
//                    angles (kinematics/clinical_angles.h), degrees; empty = undefined
//   projections.csv  timestamp_us, person_id, NAME_u, NAME_v per joint (master colour pixels; empty = not
//                    projected: NONE joint, behind the camera or outside the lens' valid radius)
//   sync_report.json the synchronizer's per-run report with the clock-alignment lines
//
// Example:
//   std::vector<AngleRow> rows = ...;
//   KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(dir / "angles.csv", AnglesToCsv(rows)));
#pragma once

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

}  // namespace kinmocap
