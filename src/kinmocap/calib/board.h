// File: board.h
// -----------------------------------------------------------------------------
// Calibration targets: chessboard and ChArUco board specs, their corner positions
// in the board frame, detection in images (sub-pixel corners, explicit orientation
// handling, spec-mismatch hints) and a front-view drawing of the board (printing,
// simulation, previews). Spec strings (docs/formats.md, "Calibration boards"):
//
//   chessboard:<W>x<H>:<square>            e.g. chessboard:9x6:15mm   (W x H INNER corners)
//   charuco:<X>x<Y>:<square>:<marker>[:<dictionary>]
//                                          e.g. charuco:5x7:40mm:30mm:DICT_5X5_100 (X x Y SQUARES)
//   lengths take a unit: mm, cm or m; the dictionary defaults to DICT_5X5_100.
//
// Board frame (both types, OpenCV calib3d convention): x along the first count, y along
// the second, z = x × y pointing INTO the board, away from a camera that sees the printed
// face. A camera squarely in front of the board, upright, has camera_from_board ≈ identity
// rotation, board x to the right and y down in its image.
// - Chessboard: inner corner id = row * W + col at (col·s, row·s, 0); the squares span
//   [-s, W·s] × [-s, H·s] and the square diagonally outside corner 0 ([-s, 0]²) is black.
// - ChArUco (OpenCV 4.6 layout): squares span [0, X·s] × [0, Y·s]; square (0, 0) is black;
//   markers 0, 1, ... sit in the white squares row by row; inner corner id =
//   row * (X − 1) + col at ((col + 1)·s, (row + 1)·s, 0).
//
// Orientation (docs/azure-kinect.md P16; the green_screen sample instead reverses one camera's
// corner list when two first→last vectors disagree, which assumes upright cameras):
// - ChArUco corners carry their ids: no ambiguity.
// - Chessboard corners come back in OpenCV's row order from one of the four board corners.
//   The detector enforces the board's handedness (rows mirrored if needed) and then decides
//   between the remaining two labelings, which differ by a 180° turn about the board normal,
//   from the square colours: for W + H odd (9x6) the turned board has its colours swapped,
//   so the labeling whose even squares are dark is taken. For W + H even the pattern is
//   180°-symmetric; the detection is flagged `orientation_ambiguous` and the rig calibration
//   resolves it across cameras (target_calibration.h). Square boards (W == H) are rejected.
//
// Example:
//   StatusOr<BoardSpec> spec = ParseBoardSpec("chessboard:9x6:15mm");
//   BoardDetector detector(*spec);
//   BoardDetection detection = detector.Detect(grey_image, &color_intrinsics);
//   if (detection.found) UsePoints(detection.corner_ids, detection.corners_px);
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

enum class BoardType {
  kChessboard,
  kCharuco,
};

// "chessboard" / "charuco" (also the DeviceExtrinsics::method of a target calibration).
std::string_view BoardTypeName(BoardType type);

struct BoardSpec {
  BoardType type = BoardType::kChessboard;
  int columns = 9;          // chessboard: inner corners along board x (W); ChArUco: squares along x (>= 3)
  int rows = 6;             // chessboard: inner corners along board y (H); ChArUco: squares along y (>= 3)
  double square_mm = 15.0;  // side of one square, mm (> 0)
  double marker_mm = 0.0;   // ChArUco: marker side, mm (0 < marker < square); 0 for chessboards
  std::string dictionary;   // ChArUco: OpenCV predefined dictionary, e.g. "DICT_5X5_100"; "" for chessboards

  // Throws std::invalid_argument (THROW_CHECK) for an inconsistent spec; ParseBoardSpec never
  // returns one.
  void Check() const;

  // Number of inner corners (chessboard W·H; ChArUco (X−1)·(Y−1)).
  int NumCorners() const;
  // Inner-corner grid size (columns, rows): W x H, or (X−1) x (Y−1).
  int CornerColumns() const;
  int CornerRows() const;
  // Corner positions in the board frame (mm, z = 0), index = corner id.
  std::vector<Eigen::Vector3d> CornerPositions() const;
  // Number of ArUco markers on a ChArUco board (0 for chessboards).
  int NumMarkers() const;

  // True for a chessboard whose pattern maps onto itself under a 180° turn (W + H even):
  // detections of it are only determined up to RotatedCornerId.
  bool IsSymmetric() const;
  // The id a corner gets when the board is turned by 180° about its centre (chessboard:
  // N − 1 − id). Throws for ChArUco boards.
  int RotatedCornerId(int id) const;
  // board_from_turned: maps the board frame of the 180°-turned labeling into the true one
  // (its own inverse). Identity for ChArUco boards.
  Rigid3d BoardFromTurnedBoard() const;

  // Extent of the printed squares in the board frame (mm): min (x, y) and max (x, y).
  Eigen::Vector2d PatternMin() const;
  Eigen::Vector2d PatternMax() const;

  // Canonical spec string, e.g. "chessboard:9x6:15mm", "charuco:5x7:40mm:30mm:DICT_5X5_100".
  std::string ToString() const;
};

// Parses a spec string (syntax above). Errors are InvalidArgument and name the part, e.g.
// "board spec 'chessboard:9x6': missing the square size (expected chessboard:<W>x<H>:<square>,
// e.g. chessboard:9x6:15mm)" or "... square size '15': give a unit (mm, cm or m), e.g. 15mm".
StatusOr<BoardSpec> ParseBoardSpec(std::string_view text);

// OpenCV predefined dictionary names accepted in ChArUco specs ("DICT_4X4_50" ... "DICT_7X7_1000",
// "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_16h5" ... "DICT_APRILTAG_36h11") and their sizes.
std::vector<std::string> ArucoDictionaryNames();
std::optional<int> ArucoDictionarySize(std::string_view name);

enum class ChessboardDetectorKind {
  // cv::findChessboardCorners with a global threshold (ms), then cv::findChessboardCornersSB
  // (~0.2 s at 720P; oblique, blurred boards), then findChessboardCorners with the adaptive
  // threshold (~0.5-1 s; uneven light); cv::cornerSubPix on the result.
  kAuto,
  kClassic,      // the findChessboardCorners stages only (global, adaptive threshold) + cv::cornerSubPix
  kSectorBased,  // cv::findChessboardCornersSB exhaustive + accuracy only (Duda & Frese, BMVC 2018)
};

struct BoardDetectorOptions {
  ChessboardDetectorKind chessboard_detector = ChessboardDetectorKind::kAuto;
  // kAuto / kClassic: also try with histogram equalization (CALIB_CB_NORMALIZE_IMAGE) when the
  // thresholds fail; helps dim images, can take seconds per image on flat noisy backgrounds.
  bool normalize_image = false;
  // cornerSubPix half window (px, >= 0); 0 = automatic: 0.4 × the smallest corner spacing,
  // clamped to [2, 10].
  int subpixel_half_window_px = 0;
  // A ChArUco detection needs at least this many non-collinear corners (>= 4).
  int min_charuco_corners = 6;
  // Adjacent markers needed to interpolate a ChArUco corner (OpenCV minMarkers, 1 or 2).
  int charuco_min_markers = 2;
  // Recover missed markers from the board layout (cv::aruco::refineDetectedMarkers).
  bool refine_charuco_markers = true;
  // Chessboards: sample the squares just outside the detected grid to flag a board with more
  // corners than the spec (BoardDetection::board_larger_than_spec).
  bool check_board_extent = true;

  void Check() const;
};

// Corners of one board found in one image.
struct BoardDetection {
  bool found = false;
  std::vector<int> corner_ids;              // ids into BoardSpec::CornerPositions(), ascending
  std::vector<Eigen::Vector2d> corners_px;  // pixels, (0, 0) = centre of the top-left pixel
  // Chessboard of a symmetric spec (W + H even): the ids may belong to the 180°-turned board.
  bool orientation_ambiguous = false;
  // Chessboard: the checker pattern continues beyond the spec's corners on some side.
  bool board_larger_than_spec = false;
  int markers_detected = 0;    // ChArUco: markers of the board's dictionary found
  int unknown_marker_ids = 0;  // ChArUco: markers found whose id is not on the board
  std::string source;          // where the image came from (file, frame), for messages
  std::string message;         // why nothing was found, e.g. "no 9x6 chessboard found"
};

// Detects one board spec in images. Thread-safe: Detect may be called concurrently.
class BoardDetector {
 public:
  // Throws std::invalid_argument for an invalid spec or options.
  explicit BoardDetector(BoardSpec spec, BoardDetectorOptions options = {});

  const BoardSpec& spec() const { return spec_; }
  const BoardDetectorOptions& options() const { return options_; }

  // Detects the board in an 8-bit grey or BGR image. `intrinsics` (optional, the image's
  // camera) improves ChArUco corner interpolation. Never throws for image content; throws
  // std::invalid_argument for an empty or non-8-bit image.
  BoardDetection Detect(const cv::Mat& image, const CameraIntrinsics* intrinsics = nullptr) const;

 private:
  struct Impl;
  BoardSpec spec_;
  BoardDetectorOptions options_;
  std::shared_ptr<const Impl> impl_;
};

// For an image in which the spec's chessboard was not found: the inner-corner counts of the
// largest chessboard in the image (cv::findChessboardCornersSB with CALIB_CB_LARGER, grown from a
// small seed pattern; ~0.5 s at 720P) as a spec with the same square size, or nullopt. Meant for
// error messages ("found 9x6, the spec says 8x6"). Chessboards only (nullopt for ChArUco specs).
std::optional<BoardSpec> GuessChessboardSize(const cv::Mat& image, const BoardSpec& spec);

// A front view of the board: board x to the right, y down, as a camera facing the printed
// face sees it. Pixel-corner coordinates (u, v) (the top-left corner of the top-left pixel is
// (0, 0)) map to board coordinates X = (u − origin_px.x) / pixels_per_mm,
// Y = (v − origin_px.y) / pixels_per_mm.
struct BoardDrawing {
  cv::Mat image;  // CV_8U, black 0 and white 255, white margin around the squares
  double pixels_per_mm = 0.0;
  Eigen::Vector2d origin_px = Eigen::Vector2d::Zero();
};
// Draws the board with `margin_mm` of white around the squares. Square edges fall on pixel
// boundaries when square_mm·pixels_per_mm and margin_mm·pixels_per_mm are integers.
// Throws std::invalid_argument for pixels_per_mm <= 0, margin_mm < 0 or an image larger than
// 16384 px on a side.
BoardDrawing DrawBoard(const BoardSpec& spec, double pixels_per_mm, double margin_mm);

// Pixels of the board's corners seen by a camera at camera_from_board (nullopt where not
// projectable); for previews and residual checks.
std::vector<std::optional<Eigen::Vector2d>> ProjectBoardCorners(const BoardSpec& spec,
                                                                const CameraIntrinsics& intrinsics,
                                                                const Rigid3d& camera_from_board);

// Draws a detection (green corner marks, id 0 in red) and optionally reprojected corners
// (blue crosses) onto a copy of `image` (grey or BGR); returns a BGR image.
cv::Mat DrawBoardDetection(const cv::Mat& image,
                           const BoardDetection& detection,
                           const std::vector<std::optional<Eigen::Vector2d>>& reprojected = {});

}  // namespace kinmocap
