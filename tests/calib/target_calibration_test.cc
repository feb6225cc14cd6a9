#include "kinmocap/calib/target_calibration.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "board_rig.h"

namespace kinmocap {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using testing::BoardRig;
using testing::MakeBoardRig;

BoardSpec Spec(const std::string& text) {
  const StatusOr<BoardSpec> spec = ParseBoardSpec(text);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return *spec;
}

// Checks every device of the result against the rig's truth, in colour and in depth space.
void ExpectRigNear(const TargetCalibrationResult& result, const BoardRig& rig, double max_mm, double max_deg) {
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

std::vector<Rigid3d> Poses(const BoardRig& rig, const BoardSpec& spec, int views, double min_fraction,
                           std::uint64_t seed) {
  BoardMotionOptions motion;
  motion.min_visible_fraction = min_fraction;
  motion.random_seed = seed;
  const StatusOr<std::vector<Rigid3d>> poses = GenerateBoardPoses(rig.render_cameras, spec.CornerPositions(), views, motion);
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
  const Rigid3d result =
      MasterDepthFromDeviceDepth(master_color_from_depth, master_color_from_device_color, device_color_from_depth);
  EXPECT_LT(RotationDistanceDeg(result, Rigid3d(ry90, Eigen::Vector3d::Zero())), 1e-9);
  EXPECT_LT((result.translation_mm - Eigen::Vector3d(2000, 0, 2000)).norm(), 1e-9);
  // A point 1 m in front of the device's depth camera lands at (3000, 0, 2000) in master depth.
  EXPECT_LT((result * Eigen::Vector3d(0, 0, 1000) - Eigen::Vector3d(3000, 0, 2000)).norm(), 1e-9);
  // The factory transforms on the wrong sides (P5) give something else.
  const Rigid3d wrong = device_color_from_depth.Inverse() * master_color_from_device_color * master_color_from_depth;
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
      const std::optional<Rigid3d> pose = result->DeviceColorFromBoard(static_cast<int>(v), static_cast<int>(d));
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
  const StatusOr<TargetCalibrationResult> result = CalibrateRigFromDetections(spec, rig.cameras, table, options);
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
  EXPECT_THAT(result.status().message(), AllOf(HasSubstr("device 'sub2' has no path to the master 'master'"),
                                               HasSubstr("shares at most 0")));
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
              AllOf(HasSubstr("in any of the 12 views of device 'sub1'"), HasSubstr("sub1/0000.png"),
                    HasSubstr("INNER corners"), HasSubstr("sector-based detector")));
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
  EXPECT_EQ(CalibrateRigFromDetections(spec, rig.cameras, ragged).status().code(), StatusCode::kInvalidArgument);
  std::vector<TargetCamera> no_intrinsics = rig.cameras;
  no_intrinsics[1].intrinsics.fx = 0.0;
  EXPECT_THAT(CalibrateRigFromDetections(spec, no_intrinsics, {}).status().message(), HasSubstr("device 'sub1'"));
}

// ---------------------------------------------------------------------------------------------
// Rendered images (720P, real intrinsics and distortion, blur and noise).

struct RenderedRig {
  BoardRig rig;
  BoardSpec spec;
  std::vector<Rigid3d> poses;
  BoardSequence sequence;
};

RenderedRig Render(const std::string& spec_text, int views, double min_fraction, std::uint64_t seed,
                   double occlusion_probability = 0.0) {
  RenderedRig r;
  r.rig = MakeBoardRig({});
  r.spec = Spec(spec_text);
  r.poses = Poses(r.rig, r.spec, views, min_fraction, seed);
  BoardRendererOptions options;
  options.occlusion_probability = occlusion_probability;
  const BoardRenderer renderer(testing::BoardTextureFor(r.spec), r.rig.render_cameras, options);
  BoardSequenceOptions sequence_options;
  sequence_options.noise_seed = seed;
  r.sequence = RenderBoardSequence(renderer, r.poses, sequence_options);
  return r;
}

// The goal: 30 views on the default rig, < 2 mm and < 0.1° per device. A ChArUco board
// (A0 poster: 5x7 squares of 150 mm) may be partly out of view or occluded.
TEST(TargetCalibrationRenderedTest, CharucoThirtyViewsWithin2mmAnd0p1deg) {
  const RenderedRig r = Render("charuco:5x7:150mm:90mm:DICT_4X4_50", 30, 0.6, 21, 0.15);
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
}

TEST(TargetCalibrationRenderedTest, ChessboardWithin2mmAnd0p1deg) {
  const RenderedRig r = Render("chessboard:9x6:80mm", 30, 1.0, 22);
  const BoardDetector detector(r.spec);
  const StatusOr<TargetCalibrationResult> result =
      CalibrateRigFromImages(detector, r.rig.cameras, 30, testing::LoaderFor(r.sequence, r.rig));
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
