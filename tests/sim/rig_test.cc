#include "kinmocap/sim/rig.h"

#include "kinmocap/sim/ground_truth.h"
#include "kinmocap/sim/reference_calibration.h"

#include <cmath>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace kinmocap {
namespace {

TEST(ReferenceCalibrationTest, IsTheRealUnit) {
  const FactoryCalibration& calibration = ReferenceFactoryCalibration();
  EXPECT_EQ(calibration.serial, "001514394512");
  const CameraIntrinsics depth = calibration.DepthIntrinsics(DepthMode::kNfovUnbinned);
  EXPECT_NEAR(depth.fx, 504.61, 0.01);
  EXPECT_NEAR(depth.cy, 348.83, 0.01);
  EXPECT_NEAR(calibration.color_from_depth.translation_mm.x(), -32.08, 0.05);
  EXPECT_THAT(std::string(ReferenceFactoryCalibrationJson()),
              testing::HasSubstr("\"SerialId\": \"001514394512\""));
}

TEST(RigTest, LookAtPoseAimsTheOpticalAxisWithImageYDown) {
  const Eigen::Vector3d position(2500, 300, 1200);
  const Eigen::Vector3d target(0, 0, 1000);
  const Rigid3d world_from_device = LookAtPose(position, target);
  const Eigen::Vector3d target_in_device = world_from_device.Inverse() * target;
  EXPECT_NEAR(target_in_device.x(), 0.0, 1e-9);
  EXPECT_NEAR(target_in_device.y(), 0.0, 1e-9);
  EXPECT_NEAR(target_in_device.z(), (target - position).norm(), 1e-9);
  // +Y of the image points down, +X has no vertical component (no roll).
  const Eigen::Matrix3d r = world_from_device.RotationMatrix();
  EXPECT_LT(r.col(1).z(), -0.9);
  EXPECT_NEAR(r.col(0).z(), 0.0, 1e-12);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  EXPECT_THROW(LookAtPose(position, position), std::invalid_argument);
  EXPECT_THROW(LookAtPose(position, position + Eigen::Vector3d(0, 0, -100)), std::invalid_argument);
}

TEST(RigTest, RingArcAndFacingPairsPlacements) {
  RigOptions rig;
  rig.num_devices = 4;
  rig.radius_mm = 3000;
  auto azimuth_deg = [](const Rigid3d& pose) {
    return std::atan2(pose.translation_mm.y(), pose.translation_mm.x()) * 180.0 / M_PI;
  };
  std::vector<Rigid3d> ring = DevicePoses(rig);
  ASSERT_EQ(ring.size(), 4u);
  const double expected_ring[] = {0, 90, 180, -90};
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(ring[i].translation_mm.head<2>().norm(), 3000.0, 1e-9);
    EXPECT_NEAR(ring[i].translation_mm.z(), rig.height_mm, 1e-9);
    EXPECT_NEAR(std::remainder(azimuth_deg(ring[i]) - expected_ring[i], 360.0), 0.0, 1e-9);
    // Every device looks at the rig centre.
    const Eigen::Vector3d centre_in_device = ring[i].Inverse() * Eigen::Vector3d(0, 0, rig.look_at_height_mm);
    EXPECT_NEAR(centre_in_device.head<2>().norm(), 0.0, 1e-9);
  }
  rig.placement = PlacementPreset::kArc;
  rig.arc_deg = 90;
  rig.num_devices = 3;
  std::vector<Rigid3d> arc = DevicePoses(rig);
  EXPECT_NEAR(azimuth_deg(arc[0]), -45.0, 1e-9);
  EXPECT_NEAR(azimuth_deg(arc[1]), 0.0, 1e-9);
  EXPECT_NEAR(azimuth_deg(arc[2]), 45.0, 1e-9);
  rig.placement = PlacementPreset::kFacingPairs;
  rig.num_devices = 4;
  std::vector<Rigid3d> pairs = DevicePoses(rig);
  // Devices 0/1 and 2/3 face each other across the centre.
  EXPECT_LT((pairs[0].translation_mm.head<2>() + pairs[1].translation_mm.head<2>()).norm(), 1e-9);
  EXPECT_LT((pairs[2].translation_mm.head<2>() + pairs[3].translation_mm.head<2>()).norm(), 1e-9);
  EXPECT_NEAR(std::abs(azimuth_deg(pairs[2])), 90.0, 1e-9);
  rig.placement = PlacementPreset::kExplicit;
  rig.num_devices = 1;
  rig.world_from_device_depth = {LookAtPose({0, -2000, 900}, {0, 0, 900})};
  EXPECT_TRUE(DevicePoses(rig)[0].translation_mm.isApprox(Eigen::Vector3d(0, -2000, 900)));
}

TEST(RigTest, BuildRigSetsRolesDelaysAndPerturbedCalibrations) {
  RigOptions rig;
  rig.num_devices = 4;
  rig.master_depth_delay_off_color_us = -80;
  rig.subordinate_depth_delay_off_color_us = 80;
  rig.clock_offset_us = {0, 10, 20, 30};
  const std::vector<SimulatedDevice> devices = BuildRig(rig, 99);
  ASSERT_EQ(devices.size(), 4u);
  const FactoryCalibration& reference = ReferenceFactoryCalibration();
  for (int i = 0; i < 4; ++i) {
    const SimulatedDevice& d = devices[i];
    EXPECT_EQ(d.info.role, i == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate);
    EXPECT_EQ(d.info.subordinate_delay_off_master_us, 160 * i);
    EXPECT_EQ(d.info.depth_delay_off_color_us, i == 0 ? -80 : 80);
    EXPECT_EQ(d.capture_delay_us, i == 0 ? -80 : 160 * i + 80);
    EXPECT_EQ(d.clock_offset_us, 10 * i);
    EXPECT_EQ(d.info.serial, SimulatedSerial(i));
    ASSERT_TRUE(d.info.calibration);
    const FactoryCalibration& c = *d.info.calibration;
    EXPECT_NE(c.depth.fx, reference.depth.fx);
    EXPECT_NEAR(c.depth.fx / reference.depth.fx, 1.0, 5 * rig.calibration_perturbation.focal_relative_std);
    EXPECT_LT(RotationDistanceDeg(c.color_from_depth, reference.color_from_depth), 1.0);
    // The colour camera's Rt stays consistent with color_from_depth (D0 is the identity).
    EXPECT_LT(RotationDistanceDeg(c.color.camera_from_depth, c.color_from_depth), 1e-9);
    EXPECT_EQ(c.depth.k, reference.depth.k);  // distortion is a property of the lens model, not perturbed
    EXPECT_NEAR(d.depth_intrinsics.fx, c.DepthIntrinsics(DepthMode::kNfovUnbinned).fx, 1e-12);
    EXPECT_DOUBLE_EQ(d.depth_range.max_mm, 3860.0);
  }
  EXPECT_EQ(SimulatedSerial(1), "SIM000000001");
  // Deterministic per seed, different between seeds.
  EXPECT_EQ(BuildRig(rig, 99)[2].info.calibration->depth.fx, devices[2].info.calibration->depth.fx);
  EXPECT_NE(BuildRig(rig, 100)[2].info.calibration->depth.fx, devices[2].info.calibration->depth.fx);
  // Without perturbation every device has the real unit's calibration.
  rig.calibration_perturbation.enabled = false;
  EXPECT_EQ(BuildRig(rig, 99)[3].info.calibration->depth.fx, reference.depth.fx);
}

TEST(RigTest, CheckRejectsImpossibleRigs) {
  RigOptions rig;
  EXPECT_NO_THROW(rig.Check());
  rig.num_devices = 0;
  EXPECT_THROW(rig.Check(), std::invalid_argument);
  rig = RigOptions{};
  rig.num_devices = 10;
  EXPECT_THROW(rig.Check(), std::invalid_argument);
  rig = RigOptions{};
  rig.fps = 25.0;
  EXPECT_THROW(rig.Check(), std::invalid_argument);
  rig = RigOptions{};
  rig.depth_mode = DepthMode::kWfovUnbinned;  // at most 15 fps
  EXPECT_THROW(rig.Check(), std::invalid_argument);
  rig.fps = 15.0;
  EXPECT_NO_THROW(rig.Check());
  rig = RigOptions{};
  rig.placement = PlacementPreset::kExplicit;  // no poses
  EXPECT_THROW(rig.Check(), std::invalid_argument);
  rig = RigOptions{};
  rig.clock_offset_us = {1, 2};  // 3 devices
  EXPECT_THROW(rig.Check(), std::invalid_argument);
}

GroundTruth HandMadeTruth() {
  GroundTruth truth;
  DeviceGroundTruth& master = truth.devices.emplace_back();
  master.world_from_device_depth = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(100, 200, 300));
  DeviceGroundTruth& sub = truth.devices.emplace_back();
  sub.world_from_device_depth = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(-1.0, Eigen::Vector3d::UnitY())),
                                        Eigen::Vector3d(-50, 0, 10));
  truth.master_color_from_master_depth = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-32, -2, 4));
  truth.phases = {{"a", std::chrono::microseconds(0), std::chrono::microseconds(1000)},
                  {"b", std::chrono::microseconds(1000), std::chrono::microseconds(5000)}};
  for (int k = 0; k < 3; ++k) {
    TruthSample& sample = truth.samples.emplace_back();
    sample.frame_index = k;
    sample.master_timestamp = std::chrono::microseconds(1000 + 33333 * k);
    JointPositions joints;
    for (int j = 0; j < kNumJoints; ++j) joints[j] = Eigen::Vector3d(j, 10.0 * k, 1000.0);
    sample.joints_in_world_mm = {joints};
  }
  return truth;
}

TEST(GroundTruthTest, FindsSamplesAndPhasesByMasterTimestamp) {
  const GroundTruth truth = HandMadeTruth();
  EXPECT_EQ(truth.FindSample(std::chrono::microseconds(1000)), 0u);
  EXPECT_EQ(truth.FindSample(std::chrono::microseconds(34333 + 400)), 1u);
  EXPECT_EQ(truth.FindSample(std::chrono::microseconds(67666 - 900)), 2u);
  EXPECT_FALSE(truth.FindSample(std::chrono::microseconds(50000)).has_value());
  EXPECT_FALSE(truth.FindSample(std::chrono::microseconds(200000)).has_value());
  EXPECT_EQ(truth.PhaseAt(std::chrono::microseconds(999))->name, "a");
  EXPECT_EQ(truth.PhaseAt(std::chrono::microseconds(1000))->name, "b");
  EXPECT_EQ(truth.PhaseAt(std::chrono::microseconds(5000)), nullptr);
}

TEST(GroundTruthTest, TransformsTrueJointsIntoDeviceAndColourFrames) {
  const GroundTruth truth = HandMadeTruth();
  const JointPositions& world = TrueJointsInWorld(truth, 1, 0);
  const JointPositions in_sub = TrueJointsInDeviceDepth(truth, 1, 0, 1);
  const JointPositions in_color = TrueJointsInMasterColor(truth, 1, 0);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_LT((truth.devices[1].world_from_device_depth * in_sub[j] - world[j]).norm(), 1e-9);
    const Eigen::Vector3d in_master = truth.devices[0].world_from_device_depth.Inverse() * world[j];
    EXPECT_LT((in_color[j] - (in_master + Eigen::Vector3d(-32, -2, 4))).norm(), 1e-9);
  }
  EXPECT_THROW(TrueJointsInDeviceDepth(truth, 3, 0, 0), std::invalid_argument);
  EXPECT_THROW(TrueJointsInDeviceDepth(truth, 0, 1, 0), std::invalid_argument);
  EXPECT_THROW(TrueJointsInDeviceDepth(truth, 0, 0, 2), std::invalid_argument);
}

TEST(GroundTruthTest, LabelMasksCountJoints) {
  PersonFrameLabel label;
  label.self_occluded_mask = 0b1011;
  label.scene_occluded_mask = 0b0110;
  label.out_of_view_mask = 0b0001;
  EXPECT_EQ(label.low_mask(), 0b1110u);
  EXPECT_EQ(label.occluded_joint_count(), 3);
  EXPECT_EQ(label.out_of_view_joint_count(), 1);
}

}  // namespace
}  // namespace kinmocap
