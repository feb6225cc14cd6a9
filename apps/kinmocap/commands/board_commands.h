// File: board_commands.h
// -----------------------------------------------------------------------------
// The board-calibration subcommands (issue 5), typed like commands.h:
// - `kinmocap calibrate --board SPEC --images DIR... | RECORDING.mkv...`: target-based
//   extrinsics of every device (calib/target_calibration.h) from folders of colour images
//   (io/image_folder.h, one folder per device, master first) or k4arecorder recordings
//   (io/mkv_reader.h, colour frames matched by device timestamp), with the factory intrinsics
//   held fixed, or estimated too for non-Kinect cameras; writes the rig calibration file
//   (io/calibration_file.h), optional previews of the detected and reprojected corners, and
//   the disagreement with another calibration (--compare).
// - `kinmocap simulate-board`: the board moved through a simulated rig (sim/rig.h presets,
//   sim/board_renderer.h), written as one image folder per device, each device's factory
//   calibration and the true rig calibration, for `calibrate --board ... --compare`.
// Both write results to `out`, progress to spdlog, files atomically, and return a Status whose
// message is the one error line the CLI prints (naming the device and file).
//
// Example:
//   SimulateBoardCommandOptions simulate;
//   simulate.out_dir = "boards";
//   KINMOCAP_RETURN_IF_ERROR(RunSimulateBoardImpl(simulate, std::cout));
//   CalibrateBoardCommandOptions calibrate;
//   calibrate.board = simulate.board;
//   calibrate.image_folders = {"boards/master", "boards/sub1", "boards/sub2"};  // master first
//   calibrate.out = "boards/calibration.json";
//   calibrate.compare = "boards/truth_calibration.json";
//   KINMOCAP_RETURN_IF_ERROR(RunCalibrateBoardImpl(calibrate, std::cout));
#pragma once

#include "kinmocap/util/status.h"

#include <cstdint>
#include <filesystem>
#include <ostream>
#include <string>
#include <vector>

namespace kinmocap {

struct CalibrateBoardCommandOptions {
  // Board spec (calib/board.h, docs/formats.md), e.g. "chessboard:9x6:80mm".
  std::string board;
  // One folder of colour images per device, master first (exclusive with `recordings`).
  std::vector<std::filesystem::path> image_folders;
  // One k4arecorder .mkv per device (any order: the MASTER file comes first).
  std::vector<std::filesystem::path> recordings;
  // Factory calibration.json per device, in input order. Empty: a recording uses its attachment,
  // an image folder DIR uses DIR.calibration.json or DIR/calibration.json when present.
  std::vector<std::filesystem::path> device_calibrations;
  // Non-Kinect cameras: estimate every camera's intrinsics from its own views (cv::calibrateCamera)
  // instead of using a factory calibration; the output's depth frames are then the cameras.
  bool estimate_intrinsics = false;
  std::filesystem::path out;          // rig calibration file to write (JSON)
  std::filesystem::path preview_dir;  // empty: none; else PNGs of detected + reprojected corners per device
  std::filesystem::path compare;      // empty: none; else a calibration to report the disagreement with
  int num_threads = 2;                // detection and solver threads (>= 1)
  // Chessboard detector (calib/board.h ChessboardDetectorKind): "auto" (fast stages first), "classic"
  // (findChessboardCorners only) or "sector" (findChessboardCornersSB exhaustive: slow, finds oblique or
  // blurred boards the others miss).
  std::string chessboard_detector = "auto";
  // Recordings: at most this many master frames are used, evenly spaced (>= 1); bounds memory.
  int max_recording_views = 100;
};
Status RunCalibrateBoardImpl(const CalibrateBoardCommandOptions& options, std::ostream& out);

struct SimulateBoardCommandOptions {
  std::string board = "charuco:5x7:150mm:90mm:DICT_4X4_50";  // board spec (calib/board.h)
  int views = 30;                                            // board poses (>= 1)
  std::filesystem::path out_dir = "kinmocap-board-sim";      // output folder
  std::uint64_t seed = 1;                                    // rig perturbation, poses, noise
  std::string preset = "default";                            // simulator preset whose rig is used
  int num_threads = 2;                                       // rendering threads (>= 1)
};
Status RunSimulateBoardImpl(const SimulateBoardCommandOptions& options, std::ostream& out);

}  // namespace kinmocap
