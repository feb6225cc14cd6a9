#include "kinmocap/io/overlay_renderer.h"

#include <filesystem>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

namespace kinmocap {
namespace {

// 1280x720 pinhole, f = 600 px, principal point at the image centre, no distortion.
CameraIntrinsics Intrinsics() {
  CameraIntrinsics intrinsics;
  intrinsics.width = 1280;
  intrinsics.height = 720;
  intrinsics.fx = 600.0;
  intrinsics.fy = 600.0;
  intrinsics.cx = 640.0;
  intrinsics.cy = 360.0;
  return intrinsics;
}

cv::Vec3b Bgr(const cv::Scalar& s) {
  return cv::Vec3b(static_cast<uchar>(s[0]), static_cast<uchar>(s[1]), static_cast<uchar>(s[2]));
}

cv::Vec3b At(const cv::Mat& image, int u, int v) { return image.at<cv::Vec3b>(v, u); }

OverlaySkeleton OneJoint(JointId joint, const Eigen::Vector3f& position_mm, Confidence confidence) {
  OverlaySkeleton skeleton;
  skeleton.label = "test";
  skeleton.position_mm[Index(joint)] = position_mm;
  skeleton.confidence[Index(joint)] = confidence;
  return skeleton;
}

std::filesystem::path TestDir() {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("kinmocap_overlay_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

TEST(RenderOverlay, FusedJointLandsOnItsProjectedPixel) {
  OverlayInput input;
  input.master_color = Intrinsics();
  // (60, 30, 2000) mm -> u = 640 + 600 * 0.03 = 658, v = 360 + 600 * 0.015 = 369.
  input.fused = OneJoint(JointId::kPelvis, Eigen::Vector3f(60, 30, 2000), Confidence::kMedium);
  const OverlayOptions options;
  const cv::Mat image = RenderOverlay(input, options);
  ASSERT_EQ(image.cols, 1280);
  ASSERT_EQ(image.rows, 720);
  ASSERT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(At(image, 658, 369), Bgr(options.fused_color_bgr));
  EXPECT_EQ(At(image, 658 + 3, 369), Bgr(options.fused_color_bgr));  // inside the 7 px disc
  EXPECT_EQ(At(image, 658 + 20, 369), Bgr(options.background_bgr));
  EXPECT_EQ(At(image, 900, 500), Bgr(options.background_bgr));
}

TEST(RenderOverlay, MorePeopleAreDrawnInTheirColoursWithoutLegendEntries) {
  OverlayInput input;
  input.master_color = Intrinsics();
  // Pixel (640 + 0.3 x, 360 + 0.3 y) at z = 2000 mm.
  input.device_skeletons = {std::nullopt,
                            OneJoint(JointId::kPelvis, Eigen::Vector3f(-1000, 0, 2000), Confidence::kHigh)};
  input.more_device_skeletons = {
      {1, OneJoint(JointId::kPelvis, Eigen::Vector3f(-1000, 500, 2000), Confidence::kHigh)}};
  input.fused = OneJoint(JointId::kPelvis, Eigen::Vector3f(1000, 0, 2000), Confidence::kHigh);
  input.more_fused = {OneJoint(JointId::kPelvis, Eigen::Vector3f(1000, 500, 2000), Confidence::kHigh)};
  OverlayOptions options;
  const cv::Mat image = RenderOverlay(input, options);
  EXPECT_EQ(At(image, 340, 360), Bgr(options.device_colors_bgr[1]));
  EXPECT_EQ(At(image, 340, 510), Bgr(options.device_colors_bgr[1]));
  EXPECT_EQ(At(image, 940, 360), Bgr(options.fused_color_bgr));
  EXPECT_EQ(At(image, 940, 510), Bgr(options.fused_color_bgr));
  // The legend holds one entry per kind: without the extra people it is the same image there.
  input.more_device_skeletons.clear();
  input.more_fused.clear();
  const cv::Mat fewer = RenderOverlay(input, options);
  const cv::Rect legend(0, 0, 400, 150);
  EXPECT_EQ(cv::norm(image(legend), fewer(legend), cv::NORM_INF), 0.0);
  input.more_device_skeletons = {
      {-1, OneJoint(JointId::kPelvis, Eigen::Vector3f(0, 0, 2000), Confidence::kHigh)}};
  EXPECT_THROW(RenderOverlay(input, options), std::invalid_argument);
}

TEST(RenderOverlay, DistortionOptionMovesTheJoint) {
  OverlayInput input;
  input.master_color = Intrinsics();
  input.master_color.k[0] = 0.1;  // k1
  // x = 0.6, r^2 = 0.36: distorted x = 0.6 * 1.036 = 0.6216 -> u = 640 + 373 = 1012.96; undistorted u = 1000.
  input.fused = OneJoint(JointId::kHead, Eigen::Vector3f(600, 0, 1000), Confidence::kMedium);
  OverlayOptions options;
  options.fused_joint_radius_px = 3;
  const cv::Mat distorted = RenderOverlay(input, options);
  EXPECT_EQ(At(distorted, 1013, 360), Bgr(options.fused_color_bgr));
  EXPECT_EQ(At(distorted, 1000, 360), Bgr(options.background_bgr));
  options.use_distortion = false;  // the paper's s = 1
  const cv::Mat paper = RenderOverlay(input, options);
  EXPECT_EQ(At(paper, 1000, 360), Bgr(options.fused_color_bgr));
  EXPECT_EQ(At(paper, 1013, 360), Bgr(options.background_bgr));
}

TEST(RenderOverlay, LowIsHollowMediumIsFilledAndBonesNeedBothEnds) {
  OverlayInput input;
  input.master_color = Intrinsics();
  OverlaySkeleton skeleton;
  skeleton.label = "sub 1";
  // Pixel = (640 + 0.3 x, 360 + 0.3 y) at z = 2000 mm.
  const auto set = [&](JointId joint, float u, float v, Confidence confidence) {
    skeleton.position_mm[Index(joint)] = Eigen::Vector3f((u - 640.0f) / 0.3f, (v - 360.0f) / 0.3f, 2000.0f);
    skeleton.confidence[Index(joint)] = confidence;
  };
  set(JointId::kPelvis, 400, 360, Confidence::kMedium);
  set(JointId::kSpineNavel, 400, 260, Confidence::kMedium);  // bone PELVIS -> SPINE_NAVEL drawn
  set(JointId::kHandLeft, 800, 200, Confidence::kNone);
  set(JointId::kHandtipLeft, 900, 200, Confidence::kLow);  // LOW, its parent NONE: a lone ring
  set(JointId::kHipLeft, 600, 360, Confidence::kNone);
  set(JointId::kKneeLeft, 600, 480, Confidence::kMedium);  // bone HIP_LEFT -> KNEE_LEFT not drawn
  input.device_skeletons = {std::nullopt, skeleton};       // device 1: the second palette colour
  OverlayOptions options;
  options.device_joint_radius_px = 6;
  options.draw_legend = false;
  const cv::Mat image = RenderOverlay(input, options);
  const cv::Vec3b color = Bgr(options.device_colors_bgr[1]);
  const cv::Vec3b background = Bgr(options.background_bgr);
  EXPECT_EQ(At(image, 400, 360), color);       // MEDIUM: filled
  EXPECT_EQ(At(image, 400, 310), color);       // on the pelvis-navel bone
  EXPECT_EQ(At(image, 900, 200), background);  // LOW: hollow centre...
  EXPECT_EQ(At(image, 906, 200), color);       // ...and its ring
  EXPECT_EQ(At(image, 850, 200), background);  // no bone to the NONE hand
  EXPECT_EQ(At(image, 600, 480), color);       // MEDIUM knee
  EXPECT_EQ(At(image, 600, 420), background);  // hip-knee bone: the hip is NONE
  EXPECT_EQ(At(image, 600, 360), background);  // the NONE hip itself
}

TEST(RenderOverlay, BoneBetweenDrawnJoints) {
  OverlayInput input;
  input.master_color = Intrinsics();
  OverlaySkeleton skeleton;
  skeleton.label = "master";
  skeleton.position_mm[Index(JointId::kPelvis)] = Eigen::Vector3f(-800, 0, 2000);         // (400, 360)
  skeleton.position_mm[Index(JointId::kHipLeft)] = Eigen::Vector3f(-133.3333f, 0, 2000);  // (600, 360)
  skeleton.confidence[Index(JointId::kPelvis)] = Confidence::kMedium;
  skeleton.confidence[Index(JointId::kHipLeft)] = Confidence::kLow;
  input.device_skeletons = {skeleton};
  const OverlayOptions options;
  const cv::Mat image = RenderOverlay(input, options);
  EXPECT_EQ(At(image, 500, 360), Bgr(options.device_colors_bgr[0]));  // PELVIS -> HIP_LEFT is a bone
}

TEST(RenderOverlay, FloorGridOnPlainBackgroundOnly) {
  OverlayInput input;
  input.master_color = Intrinsics();
  // Floor 1 m below the camera (+Y is down); grid centred 3 m ahead: projects to (640, 560).
  input.floor = FloorPlane{Eigen::Vector3d(0, 1000, 3000), Eigen::Vector3d(0, -1, 0)};
  const OverlayOptions options;
  const cv::Mat grid = RenderOverlay(input, options);
  EXPECT_NE(At(grid, 640, 560), Bgr(options.background_bgr));
  EXPECT_EQ(At(grid, 640, 300), Bgr(options.background_bgr));  // above the horizon: no floor

  input.master_color_image = cv::Mat(720, 1280, CV_8UC3, cv::Scalar(10, 20, 30));
  const cv::Mat on_image = RenderOverlay(input, options);
  EXPECT_EQ(At(on_image, 640, 560), cv::Vec3b(10, 20, 30));  // no grid over a real frame
  EXPECT_EQ(At(on_image, 640, 300), cv::Vec3b(10, 20, 30));
}

TEST(RenderOverlay, FloorPlaneFromRigidUsesTheGivenNormalAxis) {
  const Rigid3d master_color_from_floor(
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX())), Eigen::Vector3d(0, 1000, 0));
  const FloorPlane z_up = FloorPlaneFromRigid(master_color_from_floor);
  EXPECT_LT((z_up.point_mm - Eigen::Vector3d(0, 1000, 0)).norm(), 1e-9);
  EXPECT_LT((z_up.normal - Eigen::Vector3d(0, -1, 0)).norm(), 1e-9);  // Rx(90) maps +Z to -Y
  const FloorPlane y_up = FloorPlaneFromRigid(master_color_from_floor, Eigen::Vector3d::UnitY());
  EXPECT_LT((y_up.normal - Eigen::Vector3d(0, 0, 1)).norm(), 1e-9);
}

TEST(RenderOverlay, ColourImageIsTheBackgroundAndLegendAndCaptionAreDrawn) {
  OverlayInput input;
  input.master_color = Intrinsics();
  input.master_color_image = cv::Mat(720, 1280, CV_8UC4, cv::Scalar(200, 150, 100, 255));
  input.device_skeletons = {OneJoint(JointId::kNeck, Eigen::Vector3f(0, 0, 2000), Confidence::kMedium)};
  input.caption = "phase 1: normal";
  const OverlayOptions options;
  const cv::Mat image = RenderOverlay(input, options);
  EXPECT_EQ(At(image, 900, 200), cv::Vec3b(200, 150, 100));
  EXPECT_EQ(At(image, 640, 360), Bgr(options.device_colors_bgr[0]));
  // Legend box (top left) and caption strip (bottom) darken the frame.
  EXPECT_LT(At(image, 12, 12)[0], 200);
  EXPECT_LT(At(image, 1270, 715)[0], 200);
  // Caption text: light pixels over the darkened strip (the frame there becomes (70, 52, 35)).
  cv::Mat strip_channels[3];
  cv::split(image(cv::Rect(0, 690, 400, 30)), strip_channels);
  EXPECT_GT(cv::countNonZero(strip_channels[2] > 150), 50);
  input.caption.clear();
  cv::split(RenderOverlay(input, options)(cv::Rect(0, 690, 400, 30)), strip_channels);
  EXPECT_EQ(cv::countNonZero(strip_channels[2] > 150), 0);
}

TEST(RenderOverlay, BadInputThrows) {
  OverlayInput input;
  input.master_color = Intrinsics();
  input.master_color_image = cv::Mat(480, 640, CV_8UC3);
  EXPECT_THROW(RenderOverlay(input, OverlayOptions()), std::invalid_argument);
  input.master_color_image = cv::Mat();
  input.master_color.width = 0;
  EXPECT_THROW(RenderOverlay(input, OverlayOptions()), std::invalid_argument);
  input.master_color = Intrinsics();
  OverlayOptions options;
  options.device_colors_bgr.clear();
  EXPECT_THROW(RenderOverlay(input, options), std::invalid_argument);
  input.floor = FloorPlane{Eigen::Vector3d(0, 1000, 0), Eigen::Vector3d::Zero()};
  EXPECT_THROW(RenderOverlay(input, OverlayOptions()), std::invalid_argument);
}

TEST(WriteOverlayPng, WritesADecodablePng) {
  OverlayInput input;
  input.master_color = Intrinsics();
  input.fused = OneJoint(JointId::kPelvis, Eigen::Vector3f(60, 30, 2000), Confidence::kMedium);
  input.floor = FloorPlane{Eigen::Vector3d(0, 1000, 3000), Eigen::Vector3d(0, -1, 0)};
  input.caption = "png";
  const cv::Mat image = RenderOverlay(input, OverlayOptions());
  const std::filesystem::path path = TestDir() / "overlay.png";
  ASSERT_TRUE(WriteOverlayPng(path, image).ok());
  const cv::Mat back = cv::imread(path.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(back.empty());
  ASSERT_EQ(back.size(), image.size());
  EXPECT_EQ(cv::norm(back, image, cv::NORM_INF), 0.0);  // PNG is lossless
  std::filesystem::remove_all(path.parent_path());
}

TEST(WriteOverlayPng, ReportsErrors) {
  const Status empty = WriteOverlayPng(TestDir() / "empty.png", cv::Mat());
  EXPECT_EQ(empty.code(), StatusCode::kInvalidArgument);
  const Status missing_dir =
      WriteOverlayPng(TestDir() / "no" / "such" / "dir.png", cv::Mat(4, 4, CV_8UC3, cv::Scalar(0, 0, 0)));
  EXPECT_FALSE(missing_dir.ok());
  EXPECT_NE(missing_dir.message().find("dir.png"), std::string::npos) << missing_dir.message();
  std::filesystem::remove_all(TestDir());
}

}  // namespace
}  // namespace kinmocap
