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
// Evaluation of a long take reads the truth without holding it: ReadGroundTruthHeader
// (everything but the per-capture samples) and GroundTruthJointsReader (the joints CSV
// row by row), in memory that does not grow with the take.
//
// Example:
//   KINMOCAP_RETURN_IF_ERROR(WriteGroundTruth(out_dir / "truth", result.truth));
//   KINMOCAP_ASSIGN_OR_RETURN(GroundTruth truth, ReadGroundTruth(out_dir / "truth"));
//
//   KINMOCAP_ASSIGN_OR_RETURN(GroundTruth header, ReadGroundTruthHeader(dir));
//   KINMOCAP_ASSIGN_OR_RETURN(GroundTruthJointsReader joints,
//                             GroundTruthJointsReader::Open(dir, static_cast<int>(header.people.size())));
//   TruthJointsRow row;
//   for (;;) {
//     KINMOCAP_ASSIGN_OR_RETURN(const bool more, joints.Next(&row));
//     if (!more) break;
//     ...
//   }
#pragma once

#include "kinmocap/sim/ground_truth.h"
#include "kinmocap/util/status.h"

#include <chrono>
#include <filesystem>
#include <memory>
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

// Everything of a GroundTruth except `samples` (the per-capture joints and labels): seed, fps, devices,
// master_color_from_master_depth, phases, people. Read from ground_truth.json with the label table skipped
// while parsing (the file is mapped and released as the parser passes it, the table's values are never
// built), so memory does not grow with the take; the same validation and error messages as ReadGroundTruth
// for every field it keeps (num_samples included). A file that is not valid JSON is rejected as
// ReadGroundTruth rejects it, but the label table is NOT validated: a damaged table that ReadGroundTruth
// refuses passes here as long as the file is valid JSON (evaluation does not use the labels).
StatusOr<GroundTruth> ReadGroundTruthHeader(const std::filesystem::path& directory);

// One row of ground_truth_joints.csv.
struct TruthJointsRow {
  int frame_index = 0;
  std::chrono::microseconds master_timestamp{0};
  int person = 0;
  JointPositions joints_in_world_mm{};  // the type TruthSample::joints_in_world_mm holds per person
};

// Reads ground_truth_joints.csv row by row: the file is mapped and the pages read are released as the
// reader goes (memory: a few MB of file pages and one bit per person of the current frame for the duplicate
// check, whatever num_samples the file claims). Every line is checked by the same code, with the same
// messages, as ParseGroundTruth checks it (file name and line number): the header line, the field count, the
// numbers, frame and person in range (the frame against ground_truth.json's num_samples, which Open reads
// from the top of that file), no duplicate (frame, person) row, and at the end the row count (samples x
// people) and "empty file". A reader cannot sort, so it also needs what WriteGroundTruth always writes and
// ParseGroundTruth does not require: rows in frame order, one master timestamp per frame, timestamps that
// never go back (else an error naming the line). Rows come in file order, so the rows of one frame come
// together.
class GroundTruthJointsReader {
 public:
  // `num_people`: the header's people.size() (>= 0).
  static StatusOr<GroundTruthJointsReader> Open(const std::filesystem::path& directory, int num_people);
  // The next row; false at the end of the file (and at every call after it). An error names the file and
  // line.
  StatusOr<bool> Next(TruthJointsRow* row);

  GroundTruthJointsReader(GroundTruthJointsReader&& other) noexcept;
  GroundTruthJointsReader& operator=(GroundTruthJointsReader&& other) noexcept;
  GroundTruthJointsReader(const GroundTruthJointsReader&) = delete;
  GroundTruthJointsReader& operator=(const GroundTruthJointsReader&) = delete;
  ~GroundTruthJointsReader();

 private:
  struct Impl;
  GroundTruthJointsReader();
  std::unique_ptr<Impl> impl_;
};

}  // namespace kinmocap
