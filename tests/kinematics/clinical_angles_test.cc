#include "kinmocap/kinematics/clinical_angles.h"

#include "kinmocap/sim/body_model.h"

#include <cmath>
#include <gtest/gtest.h>
#include <numbers>
#include <random>

namespace kinmocap {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;
// The pelvis frame's Y points at SPINE_CHEST, which the simulator's body puts 25 mm in front of and
// 345 mm above the pelvis: the pelvis reads tilted forward by atan(25 / 345) = 4.14 degrees, which
// adds to every hip flexion (as an anatomical pelvis tilt does in the ISB's frame).
const double kPelvisTiltDeg = std::atan(25.0 / 345.0) / kRad;

ClinicalAngles AnglesOf(const ArticulatedPose& pose,
                        const Eigen::Isometry3d& frame = Eigen::Isometry3d::Identity()) {
  const JointPositions joints = BodyModel(1750.0).Joints(pose);
  std::array<Eigen::Vector3d, kNumJoints> p;
  std::array<bool, kNumJoints> known;
  for (int j = 0; j < kNumJoints; ++j) {
    p[j] = frame * joints[j];
    known[j] = true;
  }
  return ComputeClinicalAngles(p, known);
}

double Get(const ClinicalAngles& angles, ClinicalAngle angle) {
  EXPECT_TRUE(angles[Index(angle)].has_value()) << ClinicalAngleName(angle);
  return angles[Index(angle)].value_or(NAN);
}

// The simulator's body bends each joint about the axes the ISB frames approximate, so its joint
// angles are the truth: hip flexion about the pelvis' lateral axis, then abduction about the floating
// forward axis; the knee about the thigh's lateral axis; the arm forward or sideways from hanging.
TEST(ClinicalAnglesTest, HipAndKneeAnglesAreTheBodysOwn) {
  for (double flexion_deg : {-20.0, 0.0, 30.0, 70.0}) {
    for (double abduction_deg : {0.0, 15.0}) {
      ArticulatedPose pose;
      pose.heading_rad = 0.7;
      for (int side = 0; side < 2; ++side) {
        pose.hip_flexion_rad[side] = flexion_deg * kRad;
        pose.hip_abduction_rad[side] = abduction_deg * kRad;
        pose.knee_flexion_rad[side] = 45.0 * kRad;
      }
      const ClinicalAngles a = AnglesOf(pose);
      for (ClinicalAngle flex : {ClinicalAngle::kHipFlexionLeft, ClinicalAngle::kHipFlexionRight}) {
        EXPECT_NEAR(Get(a, flex), flexion_deg + kPelvisTiltDeg, 0.01) << flexion_deg << " " << abduction_deg;
      }
      for (ClinicalAngle add : {ClinicalAngle::kHipAdductionLeft, ClinicalAngle::kHipAdductionRight}) {
        EXPECT_NEAR(Get(a, add), -abduction_deg, 0.01);
      }
      for (ClinicalAngle rot :
           {ClinicalAngle::kHipInternalRotationLeft, ClinicalAngle::kHipInternalRotationRight}) {
        EXPECT_NEAR(Get(a, rot), 0.0, 0.01);
      }
      EXPECT_NEAR(Get(a, ClinicalAngle::kKneeFlexionLeft), 45.0, 0.01);
      EXPECT_NEAR(Get(a, ClinicalAngle::kKneeFlexionRight), 45.0, 0.01);
    }
  }
}

TEST(ClinicalAnglesTest, AStraightLegStillHasSignedAngles) {
  ArticulatedPose pose;
  pose.hip_flexion_rad = {25.0 * kRad, -10.0 * kRad};
  const ClinicalAngles a = AnglesOf(pose);
  EXPECT_NEAR(Get(a, ClinicalAngle::kHipFlexionLeft), 25.0 + kPelvisTiltDeg, 0.01);
  EXPECT_NEAR(Get(a, ClinicalAngle::kHipFlexionRight), -10.0 + kPelvisTiltDeg, 0.01);
  EXPECT_NEAR(Get(a, ClinicalAngle::kKneeFlexionLeft), 0.0, 0.01);
  // Standing: the simulator's FOOT is 196 mm forward of and 40 mm below the ankle: -atan(40 / 196).
  EXPECT_NEAR(Get(AnglesOf(ArticulatedPose{}), ClinicalAngle::kAnkleDorsiflexionRight),
              -std::atan(40.0 / 196.0) / kRad,
              0.01);
}

TEST(ClinicalAnglesTest, ElbowAndShoulderAnglesAreTheBodysOwn) {
  ArticulatedPose pose;
  pose.shoulder_abduction_rad = {60.0 * kRad, 0.0};  // left arm out to the side
  pose.shoulder_flexion_rad = {0.0, 80.0 * kRad};    // right arm forward
  pose.elbow_flexion_rad = {30.0 * kRad, 90.0 * kRad};
  const ClinicalAngles a = AnglesOf(pose);
  // The thorax's Y (SPINE_NAVEL -> NECK) leans back from the simulator's trunk axis by atan(15 / 380)
  // (the navel is 15 mm forward): a forward arm reads that much less elevated, a sideways arm slightly
  // behind the frontal plane.
  const double tilt = std::atan(15.0 / 380.0);
  const Eigen::Vector3d side_arm(-std::cos(60.0 * kRad) * std::sin(tilt), std::sin(60.0 * kRad), 0.0);
  EXPECT_NEAR(Get(a, ClinicalAngle::kShoulderElevationLeft), 60.0, 0.05);
  EXPECT_NEAR(Get(a, ClinicalAngle::kShoulderPlaneLeft), std::atan2(side_arm.x(), side_arm.y()) / kRad, 0.01);
  EXPECT_NEAR(Get(a, ClinicalAngle::kShoulderElevationRight), 80.0 - tilt / kRad, 0.01);
  EXPECT_NEAR(Get(a, ClinicalAngle::kShoulderPlaneRight), 90.0, 0.01);
  EXPECT_NEAR(Get(a, ClinicalAngle::kElbowFlexionLeft), 30.0, 0.01);
  EXPECT_NEAR(Get(a, ClinicalAngle::kElbowFlexionRight), 90.0, 0.01);
}

TEST(ClinicalAnglesTest, AnglesDoNotDependOnTheFrame) {
  std::mt19937 rng(3);
  ArticulatedPose pose;
  pose.hip_flexion_rad = {0.4, -0.2};
  pose.hip_abduction_rad = {0.1, 0.25};
  pose.knee_flexion_rad = {0.9, 0.1};
  pose.shoulder_flexion_rad = {0.5, 1.2};
  pose.shoulder_abduction_rad = {0.7, 0.2};
  pose.elbow_flexion_rad = {0.3, 1.0};
  const ClinicalAngles reference = AnglesOf(pose);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::Isometry3d frame = Eigen::Isometry3d::Identity();
    frame.linear() = Eigen::Quaterniond::UnitRandom().toRotationMatrix();
    frame.translation() = Eigen::Vector3d(1000.0, -2000.0, 3500.0);
    const ClinicalAngles moved = AnglesOf(pose, frame);
    for (int k = 0; k < kNumClinicalAngles; ++k) {
      ASSERT_TRUE(reference[k] && moved[k]) << ClinicalAngleName(static_cast<ClinicalAngle>(k));
      EXPECT_NEAR(*moved[k], *reference[k], 1e-6) << ClinicalAngleName(static_cast<ClinicalAngle>(k));
    }
  }
}

TEST(ClinicalAnglesTest, UnknownJointsLeaveOnlyTheirAnglesUndefined) {
  const JointPositions joints = BodyModel(1750.0).Joints(ArticulatedPose{});
  std::array<Eigen::Vector3d, kNumJoints> p(joints);
  std::array<bool, kNumJoints> known;
  known.fill(true);
  known[Index(JointId::kKneeLeft)] = false;
  known[Index(JointId::kClavicleRight)] = false;
  const ClinicalAngles a = ComputeClinicalAngles(p, known);
  EXPECT_FALSE(a[Index(ClinicalAngle::kHipFlexionLeft)]);
  EXPECT_FALSE(a[Index(ClinicalAngle::kKneeFlexionLeft)]);
  EXPECT_FALSE(a[Index(ClinicalAngle::kShoulderElevationLeft)]);  // no thorax frame without a clavicle
  EXPECT_TRUE(a[Index(ClinicalAngle::kHipFlexionRight)]);
  EXPECT_TRUE(a[Index(ClinicalAngle::kElbowFlexionLeft)]);
  // A hanging arm has no plane of elevation.
  known.fill(true);
  EXPECT_FALSE(ComputeClinicalAngles(p, known)[Index(ClinicalAngle::kShoulderPlaneRight)]);
  EXPECT_EQ(ClinicalAngleName(ClinicalAngle::kShoulderPlaneRight), "shoulder_plane_of_elevation_right");
}

}  // namespace
}  // namespace kinmocap
