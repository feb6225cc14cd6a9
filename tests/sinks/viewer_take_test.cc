#include "kinmocap/sinks/viewer_take.h"

#include "kinmocap/skeleton/joints.h"

#include <cmath>
#include <gtest/gtest.h>
#include <limits>
#include <nlohmann/json.hpp>

namespace kinmocap {
namespace {

TEST(ViewerTakeTest, JsonIsInThreeJsAxesWithTheCamerasAndSkeletons) {
  ViewerTake take;
  take.title = "t";
  take.device_serials = {"A", "B"};
  // Camera B 2 m forward (world +X), 1 m up (+Z), looking back along -X with image +Y down (world -Z).
  Eigen::Matrix3d world_from_camera;
  world_from_camera.col(0) = Eigen::Vector3d(0, 1, 0);   // camera +X right = Y x Z = world +Y
  world_from_camera.col(1) = Eigen::Vector3d(0, 0, -1);  // camera +Y down
  world_from_camera.col(2) = Eigen::Vector3d(-1, 0, 0);  // camera +Z forward = world -X
  const Rigid3d pose = Rigid3d::FromRotationMatrix(world_from_camera, Eigen::Vector3d(2000, 0, 1000));
  CameraIntrinsics depth;
  depth.width = 640;
  depth.height = 576;
  depth.fx = 320.0;  // 90 deg horizontal
  depth.fy = 288.0;  // 90 deg vertical
  take.cameras.push_back(
      MakeViewerCamera("B", DeviceRole::kSubordinate, pose, DepthMode::kNfovUnbinned, depth));
  take.cameras.push_back(
      MakeViewerCamera("C", DeviceRole::kSubordinate, pose, DepthMode::kWfovUnbinned, std::nullopt));
  ViewerFrame frame;
  frame.timestamp_us = 123456;
  ViewerSkeleton fused;
  fused.device = -1;
  fused.id = 7;
  for (int j = 0; j < kNumJoints; ++j) {
    fused.position_mm[j] = Eigen::Vector3f(100.0f * static_cast<float>(j), 10.0f, 900.4f);  // world (Z up)
    fused.confidence[j] = Confidence::kMedium;
  }
  fused.position_mm[3] = Eigen::Vector3f(std::numeric_limits<float>::quiet_NaN(), 0, 0);
  frame.skeletons.push_back(fused);
  take.frames.push_back(frame);

  const nlohmann::json json = nlohmann::json::parse(ViewerTakeToJson(take));
  EXPECT_EQ(json["format"], "kinmocap viewer take");
  EXPECT_EQ(json["frame_count"], 1);
  EXPECT_EQ(json["joint_names"].size(), 32u);
  EXPECT_EQ(json["bones"].size(), 31u);
  EXPECT_EQ(json["bones"][0][1], Index(Bones()[0].child));
  ASSERT_EQ(json["cameras"].size(), 2u);
  const nlohmann::json& camera = json["cameras"][0];
  EXPECT_NEAR(camera["fov_x_deg"].get<double>(), 90.0, 1e-9);
  EXPECT_NEAR(camera["fov_y_deg"].get<double>(), 90.0, 1e-9);
  EXPECT_TRUE(camera["fov_from_calibration"].get<bool>());
  EXPECT_EQ(json["cameras"][1]["fov_x_deg"], 120.0);  // WFOV nominal
  EXPECT_FALSE(json["cameras"][1]["fov_from_calibration"].get<bool>());
  // JSON axes: x = world y, y = world z (up), z = world x. Translation (2000, 0, 1000) -> (0, 1000, 2000).
  const auto& m = camera["world_from_camera"];
  ASSERT_EQ(m.size(), 16u);
  EXPECT_NEAR(m[3].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(m[7].get<double>(), 1000.0, 1e-9);
  EXPECT_NEAR(m[11].get<double>(), 2000.0, 1e-9);
  // The camera's +Z (forward, world -X) is the JSON's -Z: column 2 of the rotation = (0, 0, -1).
  EXPECT_NEAR(m[2].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(m[6].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(m[10].get<double>(), -1.0, 1e-9);
  // Its +Y (down, world -Z) is the JSON's -Y.
  EXPECT_NEAR(m[5].get<double>(), -1.0, 1e-9);

  const nlohmann::json& skeleton = json["frames"][0]["s"][0];
  EXPECT_EQ(json["frames"][0]["t"], 123456);
  EXPECT_EQ(skeleton["d"], -1);
  EXPECT_EQ(skeleton["id"], 7);
  ASSERT_EQ(skeleton["p"].size(), 96u);
  // Joint 2: world (200, 10, 900.4) -> JSON (10, 900, 200), rounded to mm.
  EXPECT_EQ(skeleton["p"][6], 10);
  EXPECT_EQ(skeleton["p"][7], 900);
  EXPECT_EQ(skeleton["p"][8], 200);
  EXPECT_EQ(skeleton["c"][2], 2);
  // A non-finite joint is not drawn: confidence 0 at the origin.
  EXPECT_EQ(skeleton["c"][3], 0);
  EXPECT_EQ(skeleton["p"][9], 0);
}

}  // namespace
}  // namespace kinmocap
