#include "kinmocap/io/bvh_writer.h"

#include "kinmocap/io/bvh_reader.h"
#include "kinmocap/sim/body_model.h"
#include "kinmocap/sim/bvh_motion.h"

#include <cmath>
#include <gtest/gtest.h>
#include <numbers>
#include <random>

namespace kinmocap {
namespace {

// A take of the simulator's body in a Y-up frame (fixed bones, rigid segments).
std::vector<SkeletonTargets> Take(int frames) {
  const BodyModel body(1680.0);
  std::vector<SkeletonTargets> take;
  for (int f = 0; f < frames; ++f) {
    const double t = f / 30.0;
    ArticulatedPose pose;
    pose.pelvis_mm = Eigen::Vector3d(400.0 * t, 100.0 * std::sin(t), 0.0);
    pose.heading_rad = 2.0 * std::sin(0.7 * t) + 3.0;  // crosses +-180 degrees: the unwrap is exercised
    for (int side = 0; side < 2; ++side) {
      const double phase = 2.0 * t + side * std::numbers::pi;
      pose.hip_flexion_rad[side] = 0.5 * std::sin(phase);
      pose.knee_flexion_rad[side] = 0.6 * (1.0 + std::sin(phase + 0.5));
      pose.shoulder_flexion_rad[side] = 0.6 * std::sin(phase + std::numbers::pi);
      pose.shoulder_abduction_rad[side] = 1.5 + 0.1 * std::sin(t);  // near a T: exercises the Euler range
      pose.elbow_flexion_rad[side] = 0.3 + 0.3 * std::sin(phase);
    }
    const JointPositions joints = body.Joints(pose);
    SkeletonTargets target;
    for (int j = 0; j < kNumJoints; ++j) {
      target.position_mm[j] = Eigen::Vector3d(joints[j].x(), joints[j].z(), -joints[j].y());
      target.observed[j] = true;
    }
    take.push_back(target);
  }
  return take;
}

TEST(BvhWriterTest, ZyxEulerAnglesRebuildTheRotation) {
  std::mt19937 rng(1);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond::UnitRandom();
    const Eigen::Vector3d zyx = ZyxEulerDegrees(q) * std::numbers::pi / 180.0;
    const Eigen::Quaterniond back = Eigen::AngleAxisd(zyx[0], Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(zyx[1], Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(zyx[2], Eigen::Vector3d::UnitX());
    EXPECT_LT(back.angularDistance(q), 1e-9);
  }
  // Gimbal lock (y = +-90 degrees) still rebuilds the rotation.
  const Eigen::Quaterniond locked(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()));
  const Eigen::Vector3d zyx = ZyxEulerDegrees(locked) * std::numbers::pi / 180.0;
  const Eigen::Quaterniond back = Eigen::AngleAxisd(zyx[0], Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(zyx[1], Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(zyx[2], Eigen::Vector3d::UnitX());
  EXPECT_LT(back.angularDistance(locked), 1e-6);
}

// Written, read back by kinmocap's BVH reader and posed by its forward kinematics, every joint is where
// the fit put it, in every unit.
TEST(BvhWriterTest, TheFileReproducesTheJointsThroughTheReader) {
  const std::vector<SkeletonTargets> take = Take(240);
  const StatusOr<SkeletonAnimation> animation = FitSkeletonAnimation(take, {});
  ASSERT_TRUE(animation.ok());
  for (BvhLengthUnit unit : {BvhLengthUnit::kMillimetre, BvhLengthUnit::kCentimetre, BvhLengthUnit::kMetre}) {
    const std::string text = BvhToText(*animation, {.frame_time_s = 1.0 / 30.0, .length_unit = unit});
    const StatusOr<BvhMotion> motion = ParseBvh(text, "written.bvh");
    ASSERT_TRUE(motion.ok()) << motion.status().ToString();
    ASSERT_EQ(motion->num_frames(), 240);
    EXPECT_NEAR(motion->frame_time_s, 1.0 / 30.0, 1e-6);
    ASSERT_EQ(motion->joints.size(), static_cast<std::size_t>(kNumJoints));
    const double mm_per_unit = MillimetresPerUnit(unit);
    double worst_mm = 0.0;
    for (int f = 0; f < motion->num_frames(); ++f) {
      const std::vector<BvhJointPose> poses = BvhForwardKinematics(*motion, f);
      for (JointId joint : AllJoints()) {
        const int index = motion->FindJoint(JointName(joint));
        ASSERT_GE(index, 0) << JointName(joint);
        worst_mm = std::max(worst_mm,
                            (poses[index].position * mm_per_unit - take[f].position_mm[Index(joint)]).norm());
      }
    }
    // 6 decimals: 1e-6 units and 1e-6 degrees (1.7e-5 mm at 1 m); metres lose the most.
    EXPECT_LT(worst_mm, unit == BvhLengthUnit::kMetre ? 0.01 : 1e-3) << BvhLengthUnitName(unit);
  }
}

TEST(BvhWriterTest, TheHierarchyIsTheSdkTreeWithNamedLeavesAndContinuousAngles) {
  const StatusOr<SkeletonAnimation> animation = FitSkeletonAnimation(Take(300), {});
  ASSERT_TRUE(animation.ok());
  const std::string text = BvhToText(*animation, {});
  const StatusOr<BvhMotion> motion = ParseBvh(text, "written.bvh");
  ASSERT_TRUE(motion.ok());
  EXPECT_EQ(motion->joints[0].name, "PELVIS");
  EXPECT_EQ(motion->joints[0].channels.size(), 6u);
  EXPECT_EQ(motion->num_channels, 6 + 3 * (kNumJoints - 1));
  for (const BvhJoint& joint : motion->joints) {
    const std::optional<JointId> id = JointFromName(joint.name);
    ASSERT_TRUE(id) << joint.name;
    const std::optional<JointId> parent = JointParent(*id);
    if (parent) {
      EXPECT_EQ(motion->joints[joint.parent].name, JointName(*parent));
    }
  }
  EXPECT_TRUE(motion->joints[motion->FindJoint("HANDTIP_LEFT")].end_site.has_value());
  EXPECT_TRUE(motion->joints[motion->FindJoint("EAR_RIGHT")].end_site.has_value());
  // Every rotation channel moves by less than 90 degrees between frames (no 360-degree jumps) even
  // though the heading crosses +-180.
  double largest_step = 0.0;
  for (int f = 1; f < motion->num_frames(); ++f) {
    for (int c = 3; c < motion->num_channels; ++c) {
      largest_step = std::max(largest_step, std::abs(motion->Value(f, c) - motion->Value(f - 1, c)));
    }
  }
  EXPECT_LT(largest_step, 90.0);
  // Default unit: centimetres (the thigh of a 1.68 m body is about 40 cm).
  const double thigh_units = motion->joints[motion->FindJoint("KNEE_LEFT")].offset.norm();
  EXPECT_GT(thigh_units, 30.0);
  EXPECT_LT(thigh_units, 50.0);
}

TEST(BvhWriterTest, OptionsAreChecked) {
  BvhWriteOptions options;
  options.frame_time_s = 0.0;
  EXPECT_ANY_THROW(options.Check());
  EXPECT_EQ(BvhLengthUnitFromName("cm"), BvhLengthUnit::kCentimetre);
  EXPECT_FALSE(BvhLengthUnitFromName("inch"));
}

}  // namespace
}  // namespace kinmocap
