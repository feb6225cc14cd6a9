// File: mot_writer.h
// -----------------------------------------------------------------------------
// OpenSim's storage file (.mot) of joint angles over time, tab separated:
//
//   kinmocap clinical joint angles                  (the name line)
//   version=1
//   nRows=300                                       (data rows)
//   nColumns=17                                     (time + one per coordinate)
//   inDegrees=yes
//   endheader
//   time<TAB>hip_flexion_left<TAB>...               (column names)
//   0.000000<TAB>12.345<TAB>...                     (one row per frame: time in s, angles in degrees)
//
// An undefined value is written NaN (OpenSim's storage reader accepts it). Angles with 3 decimals.
// docs/formats.md "MOT".
//
// Example:
//   MotData mot{.name = "kinmocap clinical joint angles", .column_names = names, .time_s = t, .rows =
//   values}; KINMOCAP_RETURN_IF_ERROR(WriteMotFile("walk.mot", mot));
#pragma once

#include "kinmocap/util/status.h"

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct MotData {
  std::string name = "kinmocap";                         // first line; no newline
  std::vector<std::string> column_names;                 // without "time"
  std::vector<double> time_s;                            // one per row, non-decreasing
  std::vector<std::vector<std::optional<double>>> rows;  // rows[r][c], c < column_names.size()
};

// kInvalidArgument for a name or column with a tab or newline, no columns, rows of the wrong size,
// a time count that differs from the rows', or times that decrease or are not finite.
Status ValidateMotData(const MotData& data);

// Precondition: ValidateMotData(data).ok().
std::string MotToText(const MotData& data);

// ValidateMotData + MotToText written atomically (io/file_util.h).
Status WriteMotFile(const std::filesystem::path& path, const MotData& data);

}  // namespace kinmocap
