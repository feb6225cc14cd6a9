#include "kinmocap/sim/board_renderer.h"

#include "kinmocap/camera/calibration.h"
#include "kinmocap/camera/projection.h"

#include <fstream>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace kinmocap {
namespace {

constexpr int kColumns = 9;  // inner corners
constexpr int kRows = 6;
constexpr double kSquareMm = 80.0;
constexpr int kTexelsPerSquare = 32;

// A 9x6-inner-corner chessboard texture drawn here (independent of calib/board.h): squares
// span [-s, 9s] x [-s, 6s], square (0, 0) black, one square of white margin.
BoardTexture ChessboardTexture() {
  const int squares_x = kColumns + 1, squares_y = kRows + 1;
  cv::Mat image(
      (squares_y + 2) * kTexelsPerSquare, (squares_x + 2) * kTexelsPerSquare, CV_8U, cv::Scalar(255));
  for (int b = 0; b < squares_y; ++b) {
    for (int a = 0; a < squares_x; ++a) {
      if ((a + b) % 2 != 0) continue;
      image(cv::Rect(
                (a + 1) * kTexelsPerSquare, (b + 1) * kTexelsPerSquare, kTexelsPerSquare, kTexelsPerSquare))
          .setTo(cv::Scalar(0));
    }
  }
  BoardTexture texture;
  texture.image = image;
  texture.pixels_per_mm = kTexelsPerSquare / kSquareMm;
  texture.origin_px = Eigen::Vector2d(2 * kTexelsPerSquare, 2 * kTexelsPerSquare);
  return texture;
}

std::vector<Eigen::Vector3d> Corners() {
  std::vector<Eigen::Vector3d> corners;
  for (int row = 0; row < kRows; ++row) {
    for (int col = 0; col < kColumns; ++col) corners.emplace_back(col * kSquareMm, row * kSquareMm, 0.0);
  }
  return corners;
}

// The real colour camera of unit 001514394512 at 720P.
CameraIntrinsics RealColorIntrinsics() {
  std::ifstream file(std::string(KINMOCAP_TEST_DATA_DIR) +
                     "/azure-kinect-calibrations/factory_calibration_001514394512.json");
  std::stringstream text;
  text << file.rdbuf();
  const StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(text.str());
  EXPECT_TRUE(calibration.ok()) << calibration.status().ToString();
  return calibration->ColorIntrinsics(ColorResolution::k720p);
}

Rigid3d LookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& target) {
  const Eigen::Vector3d up(0, 0, 1);
  const Eigen::Vector3d z = (target - position).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return Rigid3d::FromRotationMatrix(r, position);
}

// Board (centre at `centre`) facing the camera at `camera_position`, turned by `roll_deg`.
Rigid3d BoardFacing(const Eigen::Vector3d& centre,
                    const Eigen::Vector3d& camera_position,
                    double tilt_deg,
                    double roll_deg) {
  const Rigid3d facing = LookAt(centre, camera_position);  // +z toward the camera
  // The board's z points away from the camera: turn the look-at frame by 180° about its x.
  Eigen::Matrix3d r =
      facing.RotationMatrix() * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  r = r * Eigen::AngleAxisd(tilt_deg * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix() *
      Eigen::AngleAxisd(roll_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d board_centre_in_board(
      0.5 * (kColumns - 1) * kSquareMm, 0.5 * (kRows - 1) * kSquareMm, 0);
  return Rigid3d::FromRotationMatrix(r, centre - r * board_centre_in_board);
}

struct Fixture {
  BoardRenderCamera camera;
  std::vector<BoardRenderCamera> cameras;
};

Fixture OneCamera() {
  Fixture f;
  f.camera.name = "cam0";
  f.camera.intrinsics = RealColorIntrinsics();
  f.camera.world_from_camera = LookAt(Eigen::Vector3d(2500, 0, 1200), Eigen::Vector3d(0, 0, 1000));
  f.cameras = {f.camera};
  return f;
}

// Detected corners vs the true projections: RMS over corners for the better of the two
// OpenCV orderings (the detector may start at either end).
double DetectionRmsPx(const cv::Mat& image,
                      const CameraIntrinsics& intrinsics,
                      const Rigid3d& camera_from_board) {
  std::vector<cv::Point2f> found;
  if (!cv::findChessboardCorners(image,
                                 cv::Size(kColumns, kRows),
                                 found,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    return -1.0;
  }
  cv::cornerSubPix(image,
                   found,
                   cv::Size(5, 5),
                   cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-3));
  const std::vector<Eigen::Vector3d> corners = Corners();
  double best = 1e9;
  for (int order = 0; order < 2; ++order) {
    double sum = 0.0;
    for (std::size_t i = 0; i < corners.size(); ++i) {
      const std::size_t j = order == 0 ? i : corners.size() - 1 - i;
      const std::optional<Eigen::Vector2d> truth = Project(intrinsics, camera_from_board * corners[i]);
      if (!truth) return -1.0;
      sum += (Eigen::Vector2d(found[j].x, found[j].y) - *truth).squaredNorm();
    }
    best = std::min(best, std::sqrt(sum / corners.size()));
  }
  return best;
}

TEST(BoardRendererTest, NominalCornersLandWhereTheLensModelProjectsThem) {
  const Fixture f = OneCamera();
  BoardRendererOptions options;
  options.noise_sigma = 1.0;
  options.blur_sigma_px = 0.6;
  const BoardRenderer renderer(ChessboardTexture(), f.cameras, options);
  // Oblique views near the image centre and towards a corner (strong rational distortion there).
  const std::vector<std::pair<Eigen::Vector3d, double>> placements = {
      {Eigen::Vector3d(300, 0, 1000), 0.0},
      {Eigen::Vector3d(600, 500, 1300), 35.0},
      {Eigen::Vector3d(900, -700, 700), -50.0}};
  for (const auto& [centre, tilt] : placements) {
    const Rigid3d world_from_board =
        BoardFacing(centre, f.camera.world_from_camera.translation_mm, tilt, 20.0);
    const cv::Mat image = renderer.Render(0, world_from_board, 7);
    ASSERT_EQ(image.type(), CV_8UC1);
    ASSERT_EQ(image.cols, f.camera.intrinsics.width);
    ASSERT_EQ(image.rows, f.camera.intrinsics.height);
    const Rigid3d camera_from_board = f.camera.world_from_camera.Inverse() * world_from_board;
    ASSERT_EQ(CountVisibleCorners(f.camera.intrinsics, camera_from_board, Corners()), kColumns * kRows);
    const double rms = DetectionRmsPx(image, f.camera.intrinsics, camera_from_board);
    ASSERT_GE(rms, 0.0) << "board not detected at tilt " << tilt;
    EXPECT_LT(rms, 0.08) << "tilt " << tilt;
  }
}

TEST(BoardRendererTest, BackOfTheBoardIsAPlainPlate) {
  const Fixture f = OneCamera();
  BoardRendererOptions options;
  options.noise_sigma = 0.0;
  options.blur_sigma_px = 0.0;
  const BoardRenderer renderer(ChessboardTexture(), f.cameras, options);
  const Eigen::Vector3d centre(300, 0, 1000);
  Rigid3d world_from_board = BoardFacing(centre, f.camera.world_from_camera.translation_mm, 0.0, 0.0);
  // Turn it around its vertical axis through the centre: the camera now sees the back.
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  world_from_board = Rigid3d::FromRotationMatrix(turn * world_from_board.RotationMatrix(),
                                                 centre + turn * (world_from_board.translation_mm - centre));
  const cv::Mat image = renderer.Render(0, world_from_board, 1);
  const Rigid3d camera_from_board = f.camera.world_from_camera.Inverse() * world_from_board;
  EXPECT_EQ(CountVisibleCorners(f.camera.intrinsics, camera_from_board, Corners()), 0);
  EXPECT_LT(DetectionRmsPx(image, f.camera.intrinsics, camera_from_board), 0.0);  // not found
  const std::optional<Eigen::Vector2d> centre_px =
      Project(f.camera.intrinsics, f.camera.world_from_camera.Inverse() * centre);
  ASSERT_TRUE(centre_px.has_value());
  EXPECT_NEAR(image.at<std::uint8_t>(static_cast<int>(centre_px->y()), static_cast<int>(centre_px->x())),
              options.back_level,
              1.0);
  EXPECT_NEAR(image.at<std::uint8_t>(5, 5), options.background_level, 1.0);
}

TEST(BoardRendererTest, BoardBehindTheCameraLeavesTheBackground) {
  const Fixture f = OneCamera();
  BoardRendererOptions options;
  options.noise_sigma = 0.0;
  const BoardRenderer renderer(ChessboardTexture(), f.cameras, options);
  const Eigen::Vector3d behind(4000, 0, 1200);
  const Rigid3d world_from_board = BoardFacing(behind, Eigen::Vector3d(6000, 0, 1200), 0.0, 0.0);
  const cv::Mat image = renderer.Render(0, world_from_board, 1);
  double min_value = 0, max_value = 0;
  cv::minMaxLoc(image, &min_value, &max_value);
  EXPECT_EQ(min_value, options.background_level);
  EXPECT_EQ(max_value, options.background_level);
}

TEST(BoardRendererTest, PartlyOutOfFrameAndOccluded) {
  const Fixture f = OneCamera();
  BoardRendererOptions options;
  options.occlusion_probability = 1.0;
  options.noise_sigma = 0.0;
  options.blur_sigma_px = 0.0;
  const BoardRenderer renderer(ChessboardTexture(), f.cameras, options);
  // Shifted sideways so that part of the board leaves the image.
  const Rigid3d world_from_board =
      BoardFacing(Eigen::Vector3d(800, 1400, 1000), f.camera.world_from_camera.translation_mm, 0, 0);
  const Rigid3d camera_from_board = f.camera.world_from_camera.Inverse() * world_from_board;
  const int visible = CountVisibleCorners(f.camera.intrinsics, camera_from_board, Corners());
  EXPECT_GT(visible, 0);
  EXPECT_LT(visible, kColumns * kRows);
  const cv::Mat image = renderer.Render(0, world_from_board, 3);
  // The occluder is a full-height bar of occluder_level.
  int occluded_columns = 0;
  for (int col = 0; col < image.cols; ++col) {
    bool all = true;
    for (int row = 0; row < image.rows && all; row += 7)
      all = image.at<std::uint8_t>(row, col) == options.occluder_level;
    occluded_columns += all ? 1 : 0;
  }
  EXPECT_GT(occluded_columns, 10);
}

TEST(BoardRendererTest, DeterministicPerSeed) {
  const Fixture f = OneCamera();
  const BoardRenderer renderer(ChessboardTexture(), f.cameras, {});
  const Rigid3d pose =
      BoardFacing(Eigen::Vector3d(300, 0, 1000), f.camera.world_from_camera.translation_mm, 10, 5);
  const cv::Mat a = renderer.Render(0, pose, 11);
  const cv::Mat b = renderer.Render(0, pose, 11);
  const cv::Mat c = renderer.Render(0, pose, 12);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
}

TEST(BoardRendererTest, GeneratedPosesAreSeenByTheirPairAndSequencesCarryTimestamps) {
  std::vector<BoardRenderCamera> cameras;
  const CameraIntrinsics intrinsics = RealColorIntrinsics();
  for (int i = 0; i < 3; ++i) {
    const double azimuth = i * 2.0 * M_PI / 3.0;
    BoardRenderCamera camera;
    camera.name = "cam" + std::to_string(i);
    camera.intrinsics = intrinsics;
    camera.world_from_camera =
        LookAt(Eigen::Vector3d(2500 * std::cos(azimuth), 2500 * std::sin(azimuth), 1200),
               Eigen::Vector3d(0, 0, 1000));
    cameras.push_back(camera);
  }
  BoardMotionOptions motion;
  motion.position_spread_mm = Eigen::Vector3d(300, 300, 200);
  const StatusOr<std::vector<Rigid3d>> poses = GenerateBoardPoses(cameras, Corners(), 6, motion);
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  ASSERT_EQ(poses->size(), 6u);
  const std::vector<std::pair<int, int>> pairs = {{0, 1}, {0, 2}, {1, 2}};
  for (std::size_t v = 0; v < poses->size(); ++v) {
    for (int camera : {pairs[v % 3].first, pairs[v % 3].second}) {
      const Rigid3d camera_from_board = cameras[camera].world_from_camera.Inverse() * (*poses)[v];
      EXPECT_EQ(CountVisibleCorners(intrinsics, camera_from_board, Corners()), kColumns * kRows)
          << "view " << v << " camera " << camera;
    }
  }
  // An impossible request is a clean error.
  BoardMotionOptions impossible = motion;
  impossible.max_obliquity_deg = 5.0;
  impossible.max_attempts_per_view = 50;
  EXPECT_EQ(GenerateBoardPoses(cameras, Corners(), 1, impossible).status().code(),
            StatusCode::kFailedPrecondition);

  BoardRendererOptions options;
  const BoardRenderer renderer(ChessboardTexture(), cameras, options);
  BoardSequenceOptions sequence_options;
  sequence_options.frame_period = std::chrono::microseconds(33'333);
  const std::vector<Rigid3d> two(poses->begin(), poses->begin() + 2);
  const BoardSequence sequence = RenderBoardSequence(renderer, two, sequence_options);
  ASSERT_EQ(sequence.images.size(), 3u);
  for (int d = 0; d < 3; ++d) {
    ASSERT_EQ(sequence.images[d].size(), 2u);
    for (int v = 0; v < 2; ++v) {
      EXPECT_EQ(sequence.timestamps[d][v].count(), 1'000'000 + v * 33'333 + d * 160);
      EXPECT_EQ(sequence.images[d][v].cols, 1280);
    }
  }
  // View 0 faces cameras 0 and 1: both find the board.
  for (int d = 0; d < 2; ++d) {
    const Rigid3d camera_from_board = cameras[d].world_from_camera.Inverse() * two[0];
    const double rms = DetectionRmsPx(sequence.images[d][0], intrinsics, camera_from_board);
    EXPECT_GE(rms, 0.0) << "camera " << d;
    EXPECT_LT(rms, 0.15) << "camera " << d;
  }
}

TEST(BoardRendererTest, InvalidInputsThrow) {
  const Fixture f = OneCamera();
  EXPECT_THROW(BoardRenderer(BoardTexture{}, f.cameras, {}), std::invalid_argument);
  BoardRendererOptions bad;
  bad.ink_level = 250;
  EXPECT_THROW(BoardRenderer(ChessboardTexture(), f.cameras, bad), std::invalid_argument);
  const BoardRenderer renderer(ChessboardTexture(), f.cameras, {});
  EXPECT_THROW(renderer.Render(1, Rigid3d(), 0), std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
