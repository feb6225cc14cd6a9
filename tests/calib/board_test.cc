#include "kinmocap/calib/board.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace kinmocap {
namespace {

using ::testing::HasSubstr;

BoardSpec Parse(const std::string& text) {
  const StatusOr<BoardSpec> spec = ParseBoardSpec(text);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return spec.ok() ? *spec : BoardSpec();
}

std::string ParseError(const std::string& text) {
  const StatusOr<BoardSpec> spec = ParseBoardSpec(text);
  EXPECT_FALSE(spec.ok()) << text;
  EXPECT_EQ(spec.status().code(), StatusCode::kInvalidArgument);
  return spec.status().message();
}

TEST(BoardSpecTest, ParsesChessboardSpecs) {
  const BoardSpec spec = Parse("chessboard:9x6:15mm");
  EXPECT_EQ(spec.type, BoardType::kChessboard);
  EXPECT_EQ(spec.columns, 9);
  EXPECT_EQ(spec.rows, 6);
  EXPECT_DOUBLE_EQ(spec.square_mm, 15.0);
  EXPECT_EQ(spec.NumCorners(), 54);
  EXPECT_EQ(spec.ToString(), "chessboard:9x6:15mm");
  EXPECT_DOUBLE_EQ(Parse("chessboard:9X6:2.2cm").square_mm, 22.0);
  EXPECT_DOUBLE_EQ(Parse("chessboard:7x5:0.1m").square_mm, 100.0);
  EXPECT_EQ(Parse(Parse("chessboard:9x6:22.5mm").ToString()).ToString(), "chessboard:9x6:22.5mm");
}

TEST(BoardSpecTest, ParsesCharucoSpecs) {
  const BoardSpec spec = Parse("charuco:5x7:40mm:30mm:DICT_4X4_50");
  EXPECT_EQ(spec.type, BoardType::kCharuco);
  EXPECT_EQ(spec.columns, 5);
  EXPECT_EQ(spec.rows, 7);
  EXPECT_DOUBLE_EQ(spec.marker_mm, 30.0);
  EXPECT_EQ(spec.dictionary, "DICT_4X4_50");
  EXPECT_EQ(spec.NumCorners(), 24);
  EXPECT_EQ(spec.NumMarkers(), 17);
  EXPECT_EQ(spec.ToString(), "charuco:5x7:40mm:30mm:DICT_4X4_50");
  EXPECT_EQ(Parse("charuco:5x7:4cm:3cm").dictionary, "DICT_5X5_100");  // default
  EXPECT_EQ(Parse("charuco:5x7:40mm:30mm:dict_6x6_250").dictionary, "DICT_6X6_250");
}

TEST(BoardSpecTest, ErrorsNameTheProblem) {
  EXPECT_THAT(ParseError("chessboard:9x6"), HasSubstr("missing the square size"));
  EXPECT_THAT(ParseError("chessboard:9x6:15"), HasSubstr("give a unit"));
  EXPECT_THAT(ParseError("chessboard:9x6:15in"), HasSubstr("unknown unit 'in'"));
  EXPECT_THAT(ParseError("chessboard:9by6:15mm"), HasSubstr("expected <columns>x<rows>"));
  EXPECT_THAT(ParseError("chessboard:6x6:15mm"), HasSubstr("square chessboard"));
  EXPECT_THAT(ParseError("chessboard:2x6:15mm"), HasSubstr("must be 3..100"));
  EXPECT_THAT(ParseError("chessboard:9x6:-5mm"), HasSubstr("must be positive"));
  EXPECT_THAT(ParseError("charuco:5x7:40mm"), HasSubstr("missing the marker size"));
  EXPECT_THAT(ParseError("charuco:5x7:40mm:40mm"), HasSubstr("must be smaller than the square size"));
  EXPECT_THAT(ParseError("charuco:5x7:40mm:30mm:DICT_9X9_1"), HasSubstr("unknown dictionary 'DICT_9X9_1'"));
  EXPECT_THAT(ParseError("charuco:12x12:40mm:30mm:DICT_4X4_50"),
              HasSubstr("needs 72 markers but DICT_4X4_50 has 50"));
  EXPECT_THAT(ParseError("circles:4x11:20mm"), HasSubstr("unknown board type 'circles'"));
}

TEST(BoardSpecTest, CornerLayoutAndTurnedLabeling) {
  const BoardSpec chess = Parse("chessboard:9x6:15mm");
  const std::vector<Eigen::Vector3d> corners = chess.CornerPositions();
  ASSERT_EQ(corners.size(), 54u);
  EXPECT_TRUE(corners[0].isApprox(Eigen::Vector3d(0, 0, 0)));
  EXPECT_TRUE(corners[1].isApprox(Eigen::Vector3d(15, 0, 0)));
  EXPECT_TRUE(corners[9].isApprox(Eigen::Vector3d(0, 15, 0)));
  EXPECT_FALSE(chess.IsSymmetric());
  EXPECT_TRUE(Parse("chessboard:8x6:15mm").IsSymmetric());
  // board_from_turned maps corner k of the turned labeling onto physical corner N-1-k.
  const Rigid3d turned = chess.BoardFromTurnedBoard();
  for (int k = 0; k < chess.NumCorners(); ++k) {
    EXPECT_LT((turned * corners[k] - corners[chess.RotatedCornerId(k)]).norm(), 1e-9);
  }
  const BoardSpec charuco = Parse("charuco:5x7:40mm:30mm:DICT_4X4_50");
  const std::vector<Eigen::Vector3d> charuco_corners = charuco.CornerPositions();
  EXPECT_TRUE(charuco_corners[0].isApprox(Eigen::Vector3d(40, 40, 0)));
  EXPECT_TRUE(charuco_corners[4].isApprox(Eigen::Vector3d(40, 80, 0)));
  EXPECT_FALSE(charuco.IsSymmetric());
}

// A drawing placed on a larger white canvas; returns the canvas and the offset.
cv::Mat OnCanvas(const BoardDrawing& drawing, int border) {
  cv::Mat canvas(drawing.image.rows + 2 * border, drawing.image.cols + 2 * border, CV_8U, cv::Scalar(255));
  drawing.image.copyTo(canvas(cv::Rect(border, border, drawing.image.cols, drawing.image.rows)));
  return canvas;
}

// Pixel (pixel-centre coordinates) of a board point in a canvas holding `drawing` at `border`.
Eigen::Vector2d PixelOf(const BoardDrawing& drawing, int border, const Eigen::Vector3d& p) {
  return drawing.origin_px + drawing.pixels_per_mm * p.head<2>() +
         Eigen::Vector2d(border - 0.5, border - 0.5);
}

TEST(BoardDetectorTest, ChessboardFrontalAndTurnedKeepsPhysicalLabels) {
  const BoardSpec spec = Parse("chessboard:9x6:20mm");
  const BoardDrawing drawing = DrawBoard(spec, 2.0, 20.0);  // 40 px squares
  const int border = 30;
  cv::Mat canvas = OnCanvas(drawing, border);
  cv::GaussianBlur(canvas, canvas, cv::Size(0, 0), 0.8);
  const BoardDetector detector(spec);
  const std::vector<Eigen::Vector3d> corners = spec.CornerPositions();
  const BoardDetection upright = detector.Detect(canvas);
  ASSERT_TRUE(upright.found) << upright.message;
  EXPECT_FALSE(upright.orientation_ambiguous);
  EXPECT_FALSE(upright.board_larger_than_spec);
  ASSERT_EQ(upright.corner_ids.size(), 54u);
  for (std::size_t i = 0; i < corners.size(); ++i) {
    EXPECT_EQ(upright.corner_ids[i], static_cast<int>(i));
    EXPECT_LT((upright.corners_px[i] - PixelOf(drawing, border, corners[i])).norm(), 0.1) << i;
  }
  // Turned by 90, 180 and 270 degrees in the image: corner id k must stay on the same physical
  // corner (OpenCV alone may start from either end).
  const std::vector<std::pair<cv::RotateFlags, int>> turns = {
      {cv::ROTATE_90_CLOCKWISE, 90}, {cv::ROTATE_180, 180}, {cv::ROTATE_90_COUNTERCLOCKWISE, 270}};
  for (const auto& [flag, degrees] : turns) {
    cv::Mat turned;
    cv::rotate(canvas, turned, flag);
    const BoardDetection detection = detector.Detect(turned);
    ASSERT_TRUE(detection.found) << degrees;
    for (std::size_t i = 0; i < corners.size(); ++i) {
      const Eigen::Vector2d p = PixelOf(drawing, border, corners[detection.corner_ids[i]]);
      Eigen::Vector2d expected;
      const double w = canvas.cols, h = canvas.rows;
      if (degrees == 90) expected = {h - 1 - p.y(), p.x()};
      if (degrees == 180) expected = {w - 1 - p.x(), h - 1 - p.y()};
      if (degrees == 270) expected = {p.y(), w - 1 - p.x()};
      EXPECT_LT((detection.corners_px[i] - expected).norm(), 0.1) << degrees << " corner " << i;
    }
  }
}

TEST(BoardDetectorTest, SymmetricChessboardIsFlaggedAmbiguous) {
  const BoardSpec spec = Parse("chessboard:8x6:20mm");
  const BoardDrawing drawing = DrawBoard(spec, 2.0, 20.0);
  const BoardDetection detection = BoardDetector(spec).Detect(OnCanvas(drawing, 30));
  ASSERT_TRUE(detection.found);
  EXPECT_TRUE(detection.orientation_ambiguous);
}

TEST(BoardDetectorTest, WrongSizeSpecIsNoticed) {
  const BoardSpec printed = Parse("chessboard:9x6:20mm");
  const cv::Mat canvas = OnCanvas(DrawBoard(printed, 2.0, 20.0), 30);
  // When a smaller spec is found inside a larger board (here a white line, a fold or a glare
  // stripe, splits the board), the squares beyond the found grid continue the checker pattern
  // and the detection says so.
  const BoardDrawing drawing = DrawBoard(printed, 2.0, 20.0);
  cv::Mat split = canvas.clone();
  const int x = 30 + static_cast<int>(drawing.origin_px.x()) + 7 * 40;  // between square columns 7 and 8
  split(cv::Rect(x - 3, 0, 6, split.rows)).setTo(cv::Scalar(255));
  cv::GaussianBlur(split, split, cv::Size(0, 0), 0.8);
  const BoardDetection smaller = BoardDetector(Parse("chessboard:7x6:20mm")).Detect(split);
  ASSERT_TRUE(smaller.found);
  EXPECT_TRUE(smaller.board_larger_than_spec);
  // The full 9x6 board with its white margin is not flagged.
  EXPECT_FALSE(BoardDetector(printed).Detect(canvas).board_larger_than_spec);
  // A larger spec is not found; GuessChessboardSize finds the printed one.
  const BoardSpec larger = Parse("chessboard:10x6:20mm");
  const BoardDetection none = BoardDetector(larger).Detect(canvas);
  EXPECT_FALSE(none.found);
  EXPECT_THAT(none.message, HasSubstr("no 10x6 chessboard"));
  const std::optional<BoardSpec> guess = GuessChessboardSize(canvas, larger);
  ASSERT_TRUE(guess.has_value());
  EXPECT_EQ(guess->columns, 9);
  EXPECT_EQ(guess->rows, 6);
}

TEST(BoardDetectorTest, CharucoWholeAndPartial) {
  const BoardSpec spec = Parse("charuco:5x7:30mm:22mm:DICT_4X4_50");
  const BoardDrawing drawing = DrawBoard(spec, 2.0, 15.0);  // 60 px squares
  const int border = 20;
  cv::Mat canvas = OnCanvas(drawing, border);
  cv::GaussianBlur(canvas, canvas, cv::Size(0, 0), 0.7);
  const BoardDetector detector(spec);
  const std::vector<Eigen::Vector3d> corners = spec.CornerPositions();
  const BoardDetection whole = detector.Detect(canvas);
  ASSERT_TRUE(whole.found) << whole.message;
  EXPECT_EQ(whole.corner_ids.size(), 24u);
  EXPECT_EQ(whole.markers_detected, 17);
  for (std::size_t i = 0; i < whole.corner_ids.size(); ++i) {
    EXPECT_LT((whole.corners_px[i] - PixelOf(drawing, border, corners[whole.corner_ids[i]])).norm(), 0.1);
  }
  // Hide the lower half: the upper corners are still found with their ids.
  cv::Mat partial = canvas.clone();
  partial(cv::Rect(0, partial.rows / 2, partial.cols, partial.rows / 2)).setTo(cv::Scalar(128));
  const BoardDetection half = detector.Detect(partial);
  ASSERT_TRUE(half.found) << half.message;
  EXPECT_LT(half.corner_ids.size(), 24u);
  EXPECT_GE(half.corner_ids.size(), 8u);
  for (std::size_t i = 0; i < half.corner_ids.size(); ++i) {
    EXPECT_LT((half.corners_px[i] - PixelOf(drawing, border, corners[half.corner_ids[i]])).norm(), 0.1);
  }
  // Turned by 180 degrees: ids follow the markers.
  cv::Mat turned;
  cv::rotate(canvas, turned, cv::ROTATE_180);
  const BoardDetection upside_down = detector.Detect(turned);
  ASSERT_TRUE(upside_down.found);
  for (std::size_t i = 0; i < upside_down.corner_ids.size(); ++i) {
    const Eigen::Vector2d p = PixelOf(drawing, border, corners[upside_down.corner_ids[i]]);
    const Eigen::Vector2d expected(canvas.cols - 1 - p.x(), canvas.rows - 1 - p.y());
    EXPECT_LT((upside_down.corners_px[i] - expected).norm(), 0.1);
  }
  // Another dictionary finds nothing.
  const BoardDetection wrong = BoardDetector(Parse("charuco:5x7:30mm:22mm:DICT_6X6_250")).Detect(canvas);
  EXPECT_FALSE(wrong.found);
  EXPECT_FALSE(wrong.message.empty());
}

TEST(BoardDetectorTest, RealStereoImage) {
  const cv::Mat image = cv::imread(
      std::string(KINMOCAP_TEST_DATA_DIR) + "/opencv-stereo-chessboard/left01.jpg", cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(image.empty());
  const BoardDetection detection = BoardDetector(Parse("chessboard:9x6:25mm")).Detect(image);
  ASSERT_TRUE(detection.found) << detection.message;
  EXPECT_EQ(detection.corner_ids.size(), 54u);
  EXPECT_FALSE(detection.board_larger_than_spec);
  // Handedness: board x × board y points into the image (positive in y-down image coordinates).
  const Eigen::Vector2d along_x = detection.corners_px[8] - detection.corners_px[0];
  const Eigen::Vector2d along_y = detection.corners_px[45] - detection.corners_px[0];
  EXPECT_GT(along_x.x() * along_y.y() - along_x.y() * along_y.x(), 0.0);
  const cv::Mat preview = DrawBoardDetection(image, detection);
  EXPECT_EQ(preview.type(), CV_8UC3);
  EXPECT_EQ(preview.size(), image.size());
}

TEST(BoardDetectorTest, SectorBasedDetector) {
  const BoardSpec spec = Parse("chessboard:9x6:20mm");
  const BoardDrawing drawing = DrawBoard(spec, 2.0, 20.0);
  cv::Mat canvas = OnCanvas(drawing, 30);
  cv::GaussianBlur(canvas, canvas, cv::Size(0, 0), 0.8);
  BoardDetectorOptions options;
  options.chessboard_detector = ChessboardDetectorKind::kSectorBased;
  const BoardDetection detection = BoardDetector(spec, options).Detect(canvas);
  ASSERT_TRUE(detection.found) << detection.message;
  const std::vector<Eigen::Vector3d> corners = spec.CornerPositions();
  for (std::size_t i = 0; i < corners.size(); ++i) {
    EXPECT_LT((detection.corners_px[i] - PixelOf(drawing, 30, corners[detection.corner_ids[i]])).norm(),
              0.15);
  }
}

TEST(BoardDetectorTest, InvalidInputThrows) {
  EXPECT_THROW(BoardDetector(BoardSpec{BoardType::kChessboard, 6, 6, 10.0, 0.0, ""}), std::invalid_argument);
  const BoardDetector detector(Parse("chessboard:9x6:15mm"));
  EXPECT_THROW(detector.Detect(cv::Mat()), std::invalid_argument);
  EXPECT_THROW(detector.Detect(cv::Mat(10, 10, CV_32F)), std::invalid_argument);
  EXPECT_FALSE(detector.Detect(cv::Mat(100, 100, CV_8U, cv::Scalar(128))).found);
}

}  // namespace
}  // namespace kinmocap
