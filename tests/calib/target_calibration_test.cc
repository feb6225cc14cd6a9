#include "kinmocap/calib/target_calibration.h"

#include "board_rig.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <map>
#include <memory>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

namespace kinmocap {
namespace {

using ::testing::AllOf;
using testing::BoardRig;
using ::testing::HasSubstr;
using testing::MakeBoardRig;

BoardSpec Spec(const std::string& text) {
  const StatusOr<BoardSpec> spec = ParseBoardSpec(text);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return *spec;
}

// Checks every device of the result against the rig's truth, in colour and in depth space.
void ExpectRigNear(const TargetCalibrationResult& result,
                   const BoardRig& rig,
                   double max_mm,
                   double max_deg) {
  ASSERT_EQ(result.rig.devices.size(), rig.cameras.size());
  for (std::size_t d = 1; d < rig.cameras.size(); ++d) {
    const Rigid3d& colour = result.master_color_from_device_color[d];
    EXPECT_LT(TranslationDistanceMm(colour, rig.master_color_from_device_color[d]), max_mm) << "device " << d;
    EXPECT_LT(RotationDistanceDeg(colour, rig.master_color_from_device_color[d]), max_deg) << "device " << d;
    const Rigid3d& depth = result.rig.devices[d].master_depth_from_device_depth;
    EXPECT_LT(TranslationDistanceMm(depth, rig.master_depth_from_device_depth[d]), max_mm) << "device " << d;
    EXPECT_LT(RotationDistanceDeg(depth, rig.master_depth_from_device_depth[d]), max_deg) << "device " << d;
  }
}

std::vector<Rigid3d> Poses(const BoardRig& rig,
                           const BoardSpec& spec,
                           int views,
                           double min_fraction,
                           std::uint64_t seed,
                           double max_obliquity_deg = 65.0) {
  BoardMotionOptions motion;
  motion.min_visible_fraction = min_fraction;
  motion.max_obliquity_deg = max_obliquity_deg;
  motion.random_seed = seed;
  const StatusOr<std::vector<Rigid3d>> poses =
      GenerateBoardPoses(rig.render_cameras, spec.CornerPositions(), views, motion);
  EXPECT_TRUE(poses.ok()) << poses.status().ToString();
  return poses.ok() ? *poses : std::vector<Rigid3d>();
}

TEST(MasterDepthFromDeviceDepthTest, HandCaseComposesInTheP5Order) {
  // Master: colour = depth shifted by (-32, 0, 0). Device: colour = depth shifted by (0, 0, 10),
  // its depth camera turned +90° about y and at (2000, 0, 2000) in the master's depth frame.
  // By hand: master_color_from_device_color(p) = Ry90 (p - (0, 0, 10)) + (2000, 0, 2000) - (32, 0, 0)
  //                                            = Ry90 p + (1958, 0, 2000).
  const Eigen::Quaterniond ry90(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()));
  const Rigid3d master_color_from_depth(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-32, 0, 0));
  const Rigid3d device_color_from_depth(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 10));
  const Rigid3d master_color_from_device_color(ry90, Eigen::Vector3d(1958, 0, 2000));
  const Rigid3d result = MasterDepthFromDeviceDepth(
      master_color_from_depth, master_color_from_device_color, device_color_from_depth);
  EXPECT_LT(RotationDistanceDeg(result, Rigid3d(ry90, Eigen::Vector3d::Zero())), 1e-9);
  EXPECT_LT((result.translation_mm - Eigen::Vector3d(2000, 0, 2000)).norm(), 1e-9);
  // A point 1 m in front of the device's depth camera lands at (3000, 0, 2000) in master depth.
  EXPECT_LT((result * Eigen::Vector3d(0, 0, 1000) - Eigen::Vector3d(3000, 0, 2000)).norm(), 1e-9);
  // The factory transforms on the wrong sides (P5) give something else.
  const Rigid3d wrong =
      device_color_from_depth.Inverse() * master_color_from_device_color * master_color_from_depth;
  EXPECT_GT(TranslationDistanceMm(wrong, result), 30.0);
}

TEST(TargetCalibrationTest, ProjectedCornersRecoverTheRig) {
  const BoardRig rig = MakeBoardRig({});
  const BoardSpec spec = Spec("chessboard:9x6:80mm");
  const std::vector<Rigid3d> poses = Poses(rig, spec, 24, 1.0, 3);
  const BoardDetectionTable table = testing::ProjectedDetections(rig, spec, poses, 0.1, 5);
  const StatusOr<TargetCalibrationResult> result = CalibrateRigFromDetections(spec, rig.cameras, table);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  // 0.1 px of corner noise on an 80 mm-square board 2.5 m away: about 0.5 mm and 0.01 deg (1 sigma).
  ExpectRigNear(*result, rig, 1.5, 0.03);
  const TargetCalibrationSummary& summary = result->summary;
  EXPECT_TRUE(summary.refined);
  // RMS of the 2-D corner error: sqrt(2) * 0.1 px.
  EXPECT_NEAR(summary.reprojection_rms_px, 0.141, 0.01);
  for (std::size_t d = 0; d < rig.cameras.size(); ++d) {
    EXPECT_EQ(summary.devices[d].views_used, 16) << d;  // each device is in 2 of the 3 pairs
    EXPECT_EQ(summary.devices[d].views_rejected, 0) << d;
    EXPECT_EQ(result->rig.devices[d].views_used, 16);
    EXPECT_NEAR(result->rig.devices[d].reprojection_rms_px, 0.141, 0.01);
  }
  EXPECT_EQ(result->rig.devices[0].method, "identity");
  EXPECT_EQ(result->rig.devices[1].method, "chessboard");
  EXPECT_EQ(result->rig.devices[0].role, DeviceRole::kMaster);
  ASSERT_TRUE(result->rig.master_factory.has_value());
  EXPECT_EQ(result->rig.master_factory->serial, "master");
  // Uncertainty: positive, small, and consistent with the actual error.
  for (std::size_t d = 1; d < rig.cameras.size(); ++d) {
    const DeviceExtrinsics& e = result->rig.devices[d];
    EXPECT_GT(e.rotation_sigma_deg, 0.003);
    EXPECT_LT(e.rotation_sigma_deg, 0.03);
    EXPECT_GT(e.translation_sigma_mm, 0.1);
    EXPECT_LT(e.translation_sigma_mm, 1.5);
    EXPECT_LT(TranslationDistanceMm(e.master_depth_from_device_depth, rig.master_depth_from_device_depth[d]),
              4.0 * e.translation_sigma_mm);
    EXPECT_LT(RotationDistanceDeg(e.master_depth_from_device_depth, rig.master_depth_from_device_depth[d]),
              4.0 * e.rotation_sigma_deg);
  }
  // Board poses are available for previews: reprojection through them matches the detections.
  for (std::size_t v = 0; v < table.size(); ++v) {
    for (std::size_t d = 0; d < rig.cameras.size(); ++d) {
      if (!table[v][d].found) continue;
      const std::optional<Rigid3d> pose =
          result->DeviceColorFromBoard(static_cast<int>(v), static_cast<int>(d));
      ASSERT_TRUE(pose.has_value());
      const auto pixels = ProjectBoardCorners(spec, rig.cameras[d].intrinsics, *pose);
      const int id = table[v][d].corner_ids[0];
      EXPECT_LT((*pixels[id] - table[v][d].corners_px[0]).norm(), 0.6);
    }
  }
  EXPECT_THAT(summary.Report(), AllOf(HasSubstr("device 'sub1'"), HasSubstr("linked to")));
}

TEST(TargetCalibrationTest, InitialAveragingAloneIsClose) {
  const BoardRig rig = MakeBoardRig({});
  const BoardSpec spec = Spec("chessboard:9x6:80mm");
  const std::vector<Rigid3d> poses = Poses(rig, spec, 24, 1.0, 3);
  const BoardDetectionTable table = testing::ProjectedDetections(rig, spec, poses, 0.1, 5);
  TargetCalibrationOptions options;
  options.refine = false;
  const StatusOr<TargetCalibrationResult> result =
      CalibrateRigFromDetections(spec, rig.cameras, table, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_FALSE(result->summary.refined);
  ExpectRigNear(*result, rig, 5.0, 0.2);
}

TEST(TargetCalibrationTest, SymmetricBoardTurnedLabelingsAreResolved) {
  const BoardRig rig = MakeBoardRig({});
  const BoardSpec spec = Spec("chessboard:8x6:80mm");  // W + H even: 180° symmetric
  ASSERT_TRUE(spec.IsSymmetric());
  const std::vector<Rigid3d> poses = Poses(rig, spec, 24, 1.0, 4);
  BoardDetectionTable table = testing::ProjectedDetections(rig, spec, poses, 0.1, 6);
  // The detector could start from either end: turn every third detection's labels.
  int turned = 0, index = 0;
  for (auto& view : table) {
    for (BoardDetection& det : view) {
      if (!det.found || index++ % 3 != 0) continue;
      for (int& id : det.corner_ids) id = spec.RotatedCornerId(id);
      ++turned;
    }
  }
  ASSERT_GT(turned, 5);
  const StatusOr<TargetCalibrationResult> result = CalibrateRigFromDetections(spec, rig.cameras, table);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ExpectRigNear(*result, rig, 1.5, 0.03);
  EXPECT_GT(result->summary.turned_labelings, 0);
  for (const TargetDeviceSummary& device : result->summary.devices) EXPECT_EQ(device.views_rejected, 0);
}

TEST(TargetCalibrationTest, BadViewsAreRejectedAndCounted) {
  const BoardRig rig = MakeBoardRig({});
  const BoardSpec spec = Spec("chessboard:9x6:80mm");
  const std::vector<Rigid3d> poses = Poses(rig, spec, 24, 1.0, 3);
  BoardDetectionTable table = testing::ProjectedDetections(rig, spec, poses, 0.1, 5);
  std::mt19937 rng(9);
  std::normal_distribution<double> big(0.0, 4.0);
  // View 0, sub1: corners scattered by 4 px (a blurred, badly refined detection).
  ASSERT_TRUE(table[0][1].found);
  for (Eigen::Vector2d& p : table[0][1].corners_px) p += Eigen::Vector2d(big(rng), big(rng));
  // Another view of sub2 gets the corners of a third one (a mismatched frame): a good fit of a
  // wrong pose, caught by the other device of that view.
  std::vector<int> sub2_views;
  for (std::size_t v = 1; v < table.size(); ++v) {
    if (table[v][2].found) sub2_views.push_back(static_cast<int>(v));
  }
  ASSERT_GE(sub2_views.size(), 2u);
  table[sub2_views[0]][2] = table[sub2_views[1]][2];
  const StatusOr<TargetCalibrationResult> result = CalibrateRigFromDetections(spec, rig.cameras, table);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ExpectRigNear(*result, rig, 1.5, 0.03);
  EXPECT_EQ(result->summary.devices[1].views_rejected, 1);
  EXPECT_EQ(result->summary.devices[2].views_rejected, 1);
  EXPECT_EQ(result->rig.devices[1].views_rejected, 1);
}

TEST(TargetCalibrationTest, TooFewViewsIsACleanError) {
  const BoardRig rig = MakeBoardRig({});
  const BoardSpec spec = Spec("chessboard:9x6:80mm");
  // Views 0..2 face the pairs (0, 1), (0, 2), (1, 2): each pair shares one view.
  const std::vector<Rigid3d> poses = Poses(rig, spec, 3, 1.0, 3);
  const BoardDetectionTable table = testing::ProjectedDetections(rig, spec, poses, 0.1, 5);
  const StatusOr<TargetCalibrationResult> result = CalibrateRigFromDetections(spec, rig.cameras, table);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(result.status().message(),
              AllOf(HasSubstr("device 'sub1'"), HasSubstr("at least 3"), HasSubstr("record more views")));
  EXPECT_EQ(CalibrateRigFromDetections(spec, rig.cameras, {}).status().code(),
            StatusCode::kFailedPrecondition);
}

TEST(TargetCalibrationTest, DeviceWithoutPathToTheMasterIsNamed) {
  const BoardRig rig = MakeBoardRig({});
  const BoardSpec spec = Spec("chessboard:9x6:80mm");
  const std::vector<Rigid3d> poses = Poses(rig, spec, 18, 1.0, 3);
  BoardDetectionTable table = testing::ProjectedDetections(rig, spec, poses, 0.1, 5);
  // Whenever sub2 sees the board, nobody else does.
  for (auto& view : table) {
    if (!view[2].found) continue;
    view[0] = BoardDetection();
    view[1] = BoardDetection();
  }
  const StatusOr<TargetCalibrationResult> result = CalibrateRigFromDetections(spec, rig.cameras, table);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(
      result.status().message(),
      AllOf(HasSubstr("device 'sub2' has no path to the master 'master'"), HasSubstr("shares at most 0")));
  EXPECT_THAT(result.status().message(), ::testing::Not(HasSubstr("'sub1' has no path")));
}

TEST(TargetCalibrationTest, NoBoardInAnyViewOfADeviceNamesItAndSuggests) {
  const BoardRig rig = MakeBoardRig({});
  const BoardSpec spec = Spec("chessboard:9x6:80mm");
  const std::vector<Rigid3d> poses = Poses(rig, spec, 12, 1.0, 3);
  BoardDetectionTable table = testing::ProjectedDetections(rig, spec, poses, 0.1, 5);
  for (std::size_t v = 0; v < table.size(); ++v) {
    table[v][1] = BoardDetection();
    table[v][1].source = testing::ImageName("sub1", static_cast<int>(v));
    table[v][1].message = "no 9x6 chessboard (inner corners) found";
  }
  const StatusOr<TargetCalibrationResult> result = CalibrateRigFromDetections(spec, rig.cameras, table);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(result.status().message(),
              AllOf(HasSubstr("in any of the 12 views of device 'sub1'"),
                    HasSubstr("sub1/0000.png"),
                    HasSubstr("INNER corners"),
                    HasSubstr("sector-based detector")));
}

TEST(TargetCalibrationTest, CompareWithAnotherCalibration) {
  const BoardRig rig = MakeBoardRig({});
  RigCalibration a, b;
  for (std::size_t d = 0; d < rig.cameras.size(); ++d) {
    DeviceExtrinsics e;
    e.serial = rig.cameras[d].name;
    e.master_depth_from_device_depth = rig.master_depth_from_device_depth[d];
    a.devices.push_back(e);
    if (d == 2) {
      e.master_depth_from_device_depth =
          Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * M_PI / 180.0, Eigen::Vector3d::UnitZ())),
                  Eigen::Vector3d(3, 4, 0)) *
          e.master_depth_from_device_depth;
    }
    b.devices.push_back(e);
  }
  const StatusOr<RigDisagreement> disagreement = CompareRigCalibrations(a, b);
  ASSERT_TRUE(disagreement.ok());
  ASSERT_EQ(disagreement->devices.size(), 3u);
  EXPECT_NEAR(disagreement->devices[1].rotation_deg, 0.0, 1e-9);
  EXPECT_NEAR(disagreement->devices[2].rotation_deg, 0.5, 1e-6);
  EXPECT_NEAR(disagreement->max_rotation_deg, 0.5, 1e-6);
  EXPECT_GT(disagreement->max_translation_mm, 4.0);  // the 5 mm shift plus the rotation's lever arm
  RigCalibration other;
  other.devices.push_back(DeviceExtrinsics{});
  other.devices[0].serial = "unrelated";
  EXPECT_EQ(CompareRigCalibrations(a, other).status().code(), StatusCode::kNotFound);
}

TEST(TargetCalibrationTest, InvalidOptionsAndInputs) {
  const BoardRig rig = MakeBoardRig({});
  const BoardSpec spec = Spec("chessboard:9x6:80mm");
  TargetCalibrationOptions options;
  options.max_view_rms_px = 0.0;
  EXPECT_THROW((void)CalibrateRigFromDetections(spec, rig.cameras, {}, options), std::invalid_argument);
  BoardDetectionTable ragged(1, std::vector<BoardDetection>(2));
  EXPECT_EQ(CalibrateRigFromDetections(spec, rig.cameras, ragged).status().code(),
            StatusCode::kInvalidArgument);
  std::vector<TargetCamera> no_intrinsics = rig.cameras;
  no_intrinsics[1].intrinsics.fx = 0.0;
  EXPECT_THAT(CalibrateRigFromDetections(spec, no_intrinsics, {}).status().message(),
              HasSubstr("device 'sub1'"));
}

// ---------------------------------------------------------------------------------------------
// Rendered images (720P, real intrinsics and distortion, blur and noise).

struct RenderedRig {
  BoardRig rig;
  BoardSpec spec;
  std::vector<Rigid3d> poses;
  BoardSequence sequence;
};

// One renderer per board spec for the whole test program (its ray tables cost one undistortion
// per pixel corner and camera). ChArUco boards get occluders in 15 % of the images.
const BoardRenderer& RendererFor(const BoardRig& rig, const BoardSpec& spec) {
  static std::map<std::string, std::unique_ptr<BoardRenderer>> renderers;
  std::unique_ptr<BoardRenderer>& renderer = renderers[spec.ToString()];
  if (!renderer) {
    BoardRendererOptions options;
    options.occlusion_probability = spec.type == BoardType::kCharuco ? 0.15 : 0.0;
    renderer = std::make_unique<BoardRenderer>(testing::BoardTextureFor(spec), rig.render_cameras, options);
  }
  return *renderer;
}

RenderedRig Render(const std::string& spec_text,
                   int views,
                   double min_fraction,
                   std::uint64_t seed,
                   double max_obliquity_deg = 65.0) {
  RenderedRig r;
  r.rig = MakeBoardRig({});
  r.spec = Spec(spec_text);
  r.poses = Poses(r.rig, r.spec, views, min_fraction, seed, max_obliquity_deg);
  BoardSequenceOptions sequence_options;
  sequence_options.noise_seed = seed;
  r.sequence = RenderBoardSequence(RendererFor(r.rig, r.spec), r.poses, sequence_options);
  return r;
}

// The goal: 30 views on the default rig, < 2 mm and < 0.1° per device. A ChArUco board
// (A0 poster: 5x7 squares of 150 mm) may be partly out of view or occluded.
TEST(TargetCalibrationRenderedTest, CharucoThirtyViewsWithin2mmAnd0p1deg) {
  const RenderedRig r = Render("charuco:5x7:150mm:90mm:DICT_4X4_50", 30, 0.6, 21);
  const BoardDetector detector(r.spec);
  const StatusOr<TargetCalibrationResult> result =
      CalibrateRigFromImages(detector, r.rig.cameras, 30, testing::LoaderFor(r.sequence, r.rig));
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ExpectRigNear(*result, r.rig, 2.0, 0.1);
  std::cout << result->summary.Report();
  for (std::size_t d = 1; d < r.rig.cameras.size(); ++d) {
    std::cout << "device " << d << ": error "
              << TranslationDistanceMm(result->rig.devices[d].master_depth_from_device_depth,
                                       r.rig.master_depth_from_device_depth[d])
              << " mm, "
              << RotationDistanceDeg(result->rig.devices[d].master_depth_from_device_depth,
                                     r.rig.master_depth_from_device_depth[d])
              << " deg\n";
  }
  EXPECT_EQ(result->rig.devices[1].method, "charuco");
  EXPECT_LT(result->summary.reprojection_rms_px, 0.3);
  // Previews: the detections come back with the result, and the refined board poses reproject
  // onto them.
  ASSERT_EQ(result->detections.size(), 30u);
  int previewed = 0;
  for (int v = 0; v < 30; ++v) {
    for (int d = 0; d < 3; ++d) {
      const BoardDetection& detection = result->detections[v][d];
      const std::optional<Rigid3d> pose = result->DeviceColorFromBoard(v, d);
      if (!detection.found || !pose) continue;
      const auto reprojected = ProjectBoardCorners(r.spec, r.rig.cameras[d].intrinsics, *pose);
      for (std::size_t i = 0; i < detection.corner_ids.size(); ++i) {
        EXPECT_LT((*reprojected[detection.corner_ids[i]] - detection.corners_px[i]).norm(), 1.0);
      }
      const cv::Mat preview = DrawBoardDetection(r.sequence.images[d][v], detection, reprojected);
      EXPECT_EQ(preview.type(), CV_8UC3);
      ++previewed;
    }
  }
  EXPECT_GT(previewed, 40);
}

// The paper's board type (9x6 inner corners, here with 80 mm squares to be seen from 2.5 m). Fewer
// and less oblique views (<= 55 deg) than the ChArUco test keep it fast: oblique chessboards need
// the slower detector stages (~0.3 s per image; exercised by the benchmark with 100 views).
TEST(TargetCalibrationRenderedTest, ChessboardWithin2mmAnd0p1deg) {
  const RenderedRig r = Render("chessboard:9x6:80mm", 12, 1.0, 22, 55.0);
  const BoardDetector detector(r.spec);
  const StatusOr<TargetCalibrationResult> result =
      CalibrateRigFromImages(detector, r.rig.cameras, 12, testing::LoaderFor(r.sequence, r.rig));
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  std::cout << result->summary.Report();
  for (std::size_t d = 1; d < r.rig.cameras.size(); ++d) {
    std::cout << "device " << d << ": error "
              << TranslationDistanceMm(result->rig.devices[d].master_depth_from_device_depth,
                                       r.rig.master_depth_from_device_depth[d])
              << " mm, "
              << RotationDistanceDeg(result->rig.devices[d].master_depth_from_device_depth,
                                     r.rig.master_depth_from_device_depth[d])
              << " deg\n";
  }
  ExpectRigNear(*result, r.rig, 2.0, 0.1);
}

}  // namespace
}  // namespace kinmocap

namespace kinmocap {
namespace {

using ::testing::HasSubstr;

TEST(TargetCalibrationRenderedTest, WrongCornerCountIsAClearError) {
  // A printed 9x6 board, calibrated as 8x6. Small frontal images keep the failed searches cheap
  // (~1 s per 720P image with a board in view).
  const BoardSpec printed = Spec("chessboard:9x6:80mm");
  const BoardDrawing drawing = DrawBoard(printed, 0.3, 80.0);  // 24 px squares
  cv::Mat image(480, 640, CV_8U, cv::Scalar(120));
  drawing.image.copyTo(image(cv::Rect(100, 80, drawing.image.cols, drawing.image.rows)));
  std::vector<TargetCamera> cameras = MakeBoardRig({}).cameras;
  for (TargetCamera& camera : cameras) {
    camera.intrinsics = CameraIntrinsics();
    camera.intrinsics.width = 640;
    camera.intrinsics.height = 480;
    camera.intrinsics.fx = camera.intrinsics.fy = 500.0;
    camera.intrinsics.cx = 319.5;
    camera.intrinsics.cy = 239.5;
  }
  const cv::Mat blank(480, 640, CV_8U, cv::Scalar(120));
  const ViewImageLoader loader = [&](int view, int device) -> StatusOr<ViewImage> {
    return ViewImage{device == 0 ? image : blank, testing::ImageName(cameras[device].name, view)};
  };
  const StatusOr<TargetCalibrationResult> result =
      CalibrateRigFromImages(BoardDetector(Spec("chessboard:8x6:80mm")), cameras, 1, loader);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(result.status().message(),
              AllOf(HasSubstr("does not match"),
                    HasSubstr("device 'master'"),
                    HasSubstr("a 9x6 chessboard"),
                    HasSubstr("master/0000.png"),
                    HasSubstr("chessboard:9x6:80mm")));
}

TEST(TargetCalibrationRenderedTest, NoBoardInAnyImageOfADeviceNamesIt) {
  const RenderedRig r = Render("charuco:5x7:150mm:90mm:DICT_4X4_50", 4, 0.6, 24);
  const cv::Mat blank(720, 1280, CV_8U, cv::Scalar(120));
  const ViewImageLoader loader = [&](int view, int device) -> StatusOr<ViewImage> {
    if (device == 2) return ViewImage{blank, testing::ImageName("sub2", view)};
    return ViewImage{r.sequence.images[device][view], testing::ImageName(r.rig.cameras[device].name, view)};
  };
  const StatusOr<TargetCalibrationResult> result =
      CalibrateRigFromImages(BoardDetector(r.spec), r.rig.cameras, 4, loader);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(result.status().message(),
              AllOf(HasSubstr("device 'sub2'"),
                    HasSubstr("sub2/0000.png"),
                    HasSubstr("DICT_4X4_50"),
                    HasSubstr("X x Y counts SQUARES")));
}

TEST(TargetCalibrationRenderedTest, ImageOfAnotherSizeNamesTheFile) {
  const RenderedRig r = Render("charuco:5x7:150mm:90mm:DICT_4X4_50", 3, 0.6, 25);
  const cv::Mat small(1080, 1920, CV_8U, cv::Scalar(120));
  const ViewImageLoader loader = [&](int view, int device) -> StatusOr<ViewImage> {
    if (device == 1 && view == 2) return ViewImage{small, "sub1/0002.png"};
    return ViewImage{r.sequence.images[device][view], testing::ImageName(r.rig.cameras[device].name, view)};
  };
  const StatusOr<BoardDetectionTable> table =
      DetectBoardsInViews(BoardDetector(r.spec), r.rig.cameras, 3, loader);
  ASSERT_FALSE(table.ok());
  EXPECT_EQ(table.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(table.status().message(),
              AllOf(HasSubstr("device 'sub1'"),
                    HasSubstr("'sub1/0002.png' is 1920x1080"),
                    HasSubstr("expects 1280x720")));
  // A loader failure (an unreadable file) is passed on with the device and view.
  const ViewImageLoader failing = [&](int view, int device) -> StatusOr<ViewImage> {
    if (device == 2 && view == 1) return DataLossError("cannot decode 'sub2/0001.png'");
    return ViewImage{r.sequence.images[device][view], ""};
  };
  const StatusOr<BoardDetectionTable> failed =
      DetectBoardsInViews(BoardDetector(r.spec), r.rig.cameras, 3, failing);
  ASSERT_FALSE(failed.ok());
  EXPECT_EQ(failed.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(failed.status().message(),
              AllOf(HasSubstr("device 'sub2', view 1"), HasSubstr("sub2/0001.png")));
}

// ---------------------------------------------------------------------------------------------
// Real images: OpenCV's stereo sample pairs (640x480, 9x6 corners, unknown square size).

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

TEST(TargetCalibrationRealTest, StereoPairAgreesWithOpenCvStereoCalibrate) {
  const BoardSpec spec = Spec("chessboard:9x6:25mm");  // square size unknown: translation up to scale
  const BoardDetector detector(spec);
  const std::vector<std::string> numbers = {
      "01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14"};
  BoardDetectionTable table;
  const std::string folder = std::string(KINMOCAP_TEST_DATA_DIR) + "/opencv-stereo-chessboard/";
  for (const std::string& n : numbers) {
    std::vector<BoardDetection> view;
    for (const std::string side : {"left", "right"}) {
      const cv::Mat image = cv::imread(folder + side + n + ".jpg", cv::IMREAD_GRAYSCALE);
      ASSERT_FALSE(image.empty()) << side << n;
      ASSERT_EQ(image.size(), cv::Size(640, 480));
      view.push_back(detector.Detect(image));
      view.back().source = side + n + ".jpg";
    }
    table.push_back(view);
  }
  std::vector<IntrinsicsCalibrationResult> intrinsics;
  const StatusOr<TargetCalibrationResult> result = CalibrateRigWithIntrinsics(
      spec, {"left", "right"}, {ImageSize{640, 480}, ImageSize{640, 480}}, table, {}, {}, &intrinsics);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ASSERT_EQ(intrinsics.size(), 2u);
  std::cout << result->summary.Report();
  for (const IntrinsicsCalibrationResult& in : intrinsics) {
    std::cout << "intrinsics fx " << in.intrinsics.fx << " fy " << in.intrinsics.fy << " cx "
              << in.intrinsics.cx << " cy " << in.intrinsics.cy << " k1 " << in.intrinsics.k[0] << " rms "
              << in.rms_px << " px, views " << in.views_used << "\n";
    EXPECT_LT(in.rms_px, 0.5);
    EXPECT_GE(in.views_used, 10);
    EXPECT_GT(in.intrinsics.fx, 400.0);
    EXPECT_LT(in.intrinsics.fx, 700.0);
  }
  EXPECT_LT(result->summary.reprojection_rms_px, 0.5);

  // OpenCV on the same corners: views where both cameras found the board.
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> left, right;
  const std::vector<Eigen::Vector3d> corners = spec.CornerPositions();
  for (const auto& view : table) {
    if (!view[0].found || !view[1].found) continue;
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> l, r;
    for (int i = 0; i < spec.NumCorners(); ++i) {
      o.emplace_back(static_cast<float>(corners[i].x()), static_cast<float>(corners[i].y()), 0.f);
      l.emplace_back(static_cast<float>(view[0].corners_px[i].x()),
                     static_cast<float>(view[0].corners_px[i].y()));
      r.emplace_back(static_cast<float>(view[1].corners_px[i].x()),
                     static_cast<float>(view[1].corners_px[i].y()));
    }
    object.push_back(o);
    left.push_back(l);
    right.push_back(r);
  }
  ASSERT_GE(object.size(), 10u);
  auto matrices = [](const CameraIntrinsics& in) {
    cv::Mat k = (cv::Mat_<double>(3, 3) << in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
    cv::Mat d = (cv::Mat_<double>(1, 5) << in.k[0], in.k[1], in.p1, in.p2, in.k[2]);
    return std::make_pair(k, d);
  };
  // right_from_left from our calibration (master = left).
  const Rigid3d right_from_left = result->master_color_from_device_color[1].Inverse();
  for (const bool fix_intrinsics : {true, false}) {
    auto [k1, d1] = matrices(intrinsics[0].intrinsics);
    auto [k2, d2] = matrices(intrinsics[1].intrinsics);
    cv::Mat r, t, e, f;
    const double rms =
        cv::stereoCalibrate(object,
                            left,
                            right,
                            k1,
                            d1,
                            k2,
                            d2,
                            cv::Size(640, 480),
                            r,
                            t,
                            e,
                            f,
                            fix_intrinsics ? cv::CALIB_FIX_INTRINSIC : cv::CALIB_USE_INTRINSIC_GUESS,
                            cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-12));
    Eigen::Matrix3d rotation;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) rotation(i, j) = r.at<double>(i, j);
    }
    const Eigen::Vector3d translation(t.at<double>(0), t.at<double>(1), t.at<double>(2));
    const Rigid3d opencv = Rigid3d::FromRotationMatrix(rotation, translation);
    const double rotation_deg = RotationDistanceDeg(opencv, right_from_left);
    const double direction_deg = AngleBetweenDeg(opencv.translation_mm, right_from_left.translation_mm);
    std::cout << (fix_intrinsics ? "stereoCalibrate (fixed intrinsics)"
                                 : "stereoCalibrate (intrinsics refined)")
              << ": RMS " << rms << " px, rotation differs by " << rotation_deg
              << " deg, translation direction by " << direction_deg << " deg, baseline " << translation.norm()
              << " vs " << right_from_left.translation_mm.norm() << " (25 mm squares)\n";
    EXPECT_LT(rotation_deg, 0.1) << fix_intrinsics;
    EXPECT_LT(direction_deg, 0.5) << fix_intrinsics;
  }
}

TEST(TargetCalibrationRealTest, TooFewViewsForIntrinsicsNamesTheCamera) {
  const BoardSpec spec = Spec("chessboard:9x6:25mm");
  std::vector<BoardDetection> detections(5);  // nothing found
  const StatusOr<IntrinsicsCalibrationResult> result =
      EstimateIntrinsics(spec, "left", ImageSize{640, 480}, detections);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(result.status().message(), AllOf(HasSubstr("camera 'left'"), HasSubstr("at least 3")));
}

}  // namespace
}  // namespace kinmocap
