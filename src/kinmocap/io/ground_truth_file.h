// File: ground_truth_file.h
// -----------------------------------------------------------------------------
// The simulator's ground truth on disk, two files in one folder (format in
// docs/formats.md, "Ground truth"):
//   ground_truth.json        metadata (seed, fps, world frame), every device's
//                            world_from_device_depth and master_depth_from_
//                            device_depth, the master's color_from_depth, the
//                            phases (master clock µs), the people, and the
//                            per-capture effect labels as a compact table
//                            (one JSON array per device, person and capture);
//   ground_truth_joints.csv  one row per capture and person: frame index,
//                            master timestamp (µs), person, then the 32 true
//                            joints x, y, z in world mm (3 decimals).
// Both are written atomically (temporary file + rename), the CSV first.
// Reading validates everything and names the file and field or line, e.g.
// "truth/ground_truth.json: devices[1].world_from_device_depth.rotation_wxyz:
// expected 4 numbers" or "truth/ground_truth_joints.csv:17: expected 99 fields, got 98".
//
// Example:
//   KINMOCAP_RETURN_IF_ERROR(WriteGroundTruth(out_dir / "truth", result.truth));
//   KINMOCAP_ASSIGN_OR_RETURN(GroundTruth truth, ReadGroundTruth(out_dir / "truth"));
#pragma once

#include "kinmocap/sim/ground_truth.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <string>
#include <string_view>

namespace kinmocap {

inline constexpr std::string_view kGroundTruthJsonName = "ground_truth.json";
inline constexpr std::string_view kGroundTruthJointsName = "ground_truth_joints.csv";
inline constexpr int kGroundTruthFormatVersion = 1;

// The two file contents.
std::string GroundTruthToJson(const GroundTruth& truth);
std::string GroundTruthJointsToCsv(const GroundTruth& truth);

// Parses the two contents back; names start error messages.
StatusOr<GroundTruth> ParseGroundTruth(std::string_view json_text,
                                       std::string_view joints_csv,
                                       std::string_view json_name = kGroundTruthJsonName,
                                       std::string_view csv_name = kGroundTruthJointsName);

// Writes both files into `directory` (which must exist; see EnsureDirectory in io/file_util.h).
Status WriteGroundTruth(const std::filesystem::path& directory, const GroundTruth& truth);
// Reads both files from `directory`.
StatusOr<GroundTruth> ReadGroundTruth(const std::filesystem::path& directory);

}  // namespace kinmocap
