// File: trc_writer.h
// -----------------------------------------------------------------------------
// OpenSim's marker file (.trc, "PathFileType 4 (X/Y/Z)"), tab separated, in the
// layout of OpenSim's own test data (opensim-core
// Applications/Scale/test/subject01_static.trc):
//
//   PathFileType<TAB>4<TAB>(X/Y/Z)<TAB>walk.trc
//   DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
//   30.00     30.00       1800       32          mm     30.00         1                   1800
//   Frame#  Time  PELVIS<TAB><TAB>  SPINE_NAVEL<TAB><TAB> ...      (each name spans its 3 columns)
//           <TAB> X1  Y1  Z1  X2  Y2  Z2 ...
//   (an empty line)
//   1  0.000000  x  y  z ...                                       (one row per frame, 1-based)
//
// Coordinates in mm with 3 decimals; a marker missing in a frame has three empty
// cells (OpenSim reads them as NaN and skips them in its marker fit). Rows are
// frames at the constant DataRate: Time = (Frame# - 1) / DataRate. docs/formats.md "TRC".
//
// Example:
//   TrcData trc{.rate_hz = 30, .marker_names = names, .frames = frames};
//   KINMOCAP_RETURN_IF_ERROR(WriteTrcFile("walk.trc", trc));
#pragma once

#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct TrcData {
  double rate_hz = 30.0;  // (0, 10000]
  std::vector<std::string> marker_names;
  // frames[f][m]: marker m in frame f (mm), nullopt = missing. Every frame has marker_names.size().
  std::vector<std::vector<std::optional<Eigen::Vector3d>>> frames;
};

// kInvalidArgument for a bad rate, no markers, a name with a tab or newline, or a frame of the wrong size.
Status ValidateTrcData(const TrcData& data);

// The file as text; `file_name` is written on the first line (OpenSim shows it). Precondition:
// ValidateTrcData(data).ok().
std::string TrcToText(const TrcData& data, std::string_view file_name);

// ValidateTrcData + TrcToText written atomically (io/file_util.h).
Status WriteTrcFile(const std::filesystem::path& path, const TrcData& data);

// The same markers as a plain CSV (`kinmocap export --format csv`, docs/formats.md "CSV (export)"): a header
// "frame,time_s,PELVIS_x,PELVIS_y,PELVIS_z,...", then one row per frame (1-based frame, time in s with 6
// decimals, mm with 3 decimals; a missing marker has three empty cells). Precondition: ValidateTrcData.
std::string MarkersToCsv(const TrcData& data);
// ValidateTrcData (and no comma or quote in a name) + MarkersToCsv written atomically.
Status WriteMarkersCsvFile(const std::filesystem::path& path, const TrcData& data);

}  // namespace kinmocap
