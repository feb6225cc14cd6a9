#include "kinmocap/kinematics/joint_angles.h"

#include <cmath>
#include <gtest/gtest.h>
#include <random>
#include <set>
#include <string>

namespace kinmocap {
namespace {

void SetJoint(Body& body,
              JointId j,
              const Eigen::Vector3f& position,
              Confidence confidence = Confidence::kMedium) {
  body.joint(j).position_mm = position;
  body.joint(j).confidence = confidence;
}

// A right arm: shoulder at the origin, elbow 300 mm along +x, wrist placed by `forearm`.
Body RightArm(const Eigen::Vector3f& forearm) {
  Body body;
  SetJoint(body, JointId::kShoulderRight, {1000, 200, 2500});
  SetJoint(body, JointId::kElbowRight, {1300, 200, 2500});
  SetJoint(body, JointId::kWristRight, Eigen::Vector3f(1300, 200, 2500) + forearm);
  return body;
}

TEST(JointAngleDefinitions, MatchThePaperTable) {
  // Table 2 of the paper in k4abt indices (docs/azure-kinect.md §8).
  const int expected[kNumJointAngles][3] = {{12, 13, 14},
                                            {5, 6, 7},
                                            {11, 12, 13},
                                            {4, 5, 6},
                                            {1, 0, 22},
                                            {1, 0, 18},
                                            {0, 22, 23},
                                            {0, 18, 19},
                                            {22, 23, 24},
                                            {18, 19, 20},
                                            {23, 24, 25},
                                            {19, 20, 21}};
  std::set<std::string_view> names;
  for (int a = 0; a < kNumJointAngles; ++a) {
    const JointAngleDefinition& d = JointAngleDefinitions()[a];
    EXPECT_EQ(Index(d.angle), a);
    EXPECT_EQ(d.letter, 'A' + a);
    EXPECT_EQ(Index(d.outer_first), expected[a][0]) << d.letter;
    EXPECT_EQ(Index(d.middle), expected[a][1]) << d.letter;
    EXPECT_EQ(Index(d.outer_second), expected[a][2]) << d.letter;
    EXPECT_EQ(d.constant_for_k4abt, d.letter == 'E' || d.letter == 'F') << d.letter;
    EXPECT_EQ(&Definition(d.angle), &d);
    EXPECT_EQ(JointAngleFromLetter(d.letter), d.angle);
    EXPECT_EQ(JointAngleFromLetter(static_cast<char>(d.letter - 'A' + 'a')), d.angle);
    names.insert(d.name);
  }
  EXPECT_EQ(names.size(), static_cast<std::size_t>(kNumJointAngles));
  EXPECT_EQ(Definition(JointAngle::kRightElbow).name, "right_elbow");
  EXPECT_FALSE(JointAngleFromLetter('M').has_value());
  EXPECT_FALSE(JointAngleFromLetter('1').has_value());
}

TEST(AngleBetweenDeg, HandMadeGeometry) {
  const Eigen::Vector3d x(1, 0, 0);
  EXPECT_NEAR(*AngleBetweenDeg(x, Eigen::Vector3d(5, 0, 0)), 0.0, 1e-12);
  EXPECT_NEAR(*AngleBetweenDeg(x, Eigen::Vector3d(0, 2, 0)), 90.0, 1e-12);
  EXPECT_NEAR(*AngleBetweenDeg(x, Eigen::Vector3d(-3, 0, 0)), 180.0, 1e-12);
  // The quadrant cases: 45 and 135 degrees share |sin| = 0.7071; only atan2 (or acos) tells them
  // apart, asin cannot.
  EXPECT_NEAR(*AngleBetweenDeg(x, Eigen::Vector3d(1, 1, 0)), 45.0, 1e-12);
  EXPECT_NEAR(*AngleBetweenDeg(x, Eigen::Vector3d(-1, 1, 0)), 135.0, 1e-12);
  EXPECT_NEAR(*AngleBetweenDeg(x, Eigen::Vector3d(-1, -1, 0)), 135.0, 1e-12);  // range is 0..180
  EXPECT_NEAR(*AngleBetweenDeg(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, std::sqrt(3.0))), 30.0, 1e-12);
  EXPECT_NEAR(
      *AngleBetweenDeg(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, -std::sqrt(3.0))), 150.0, 1e-12);
}

TEST(AngleBetweenDeg, AccurateNearZeroAndStraight) {
  // 1e-8 rad = 5.7296e-7 deg. acos(p1.p2 / |p1||p2|) returns exactly 0 here (the ratio rounds to 1).
  const double expected_deg = 1e-8 * 180.0 / M_PI;
  const Eigen::Vector3d x(1, 0, 0);
  const double near_zero = *AngleBetweenDeg(x, Eigen::Vector3d(1, 1e-8, 0));
  EXPECT_NEAR(near_zero, expected_deg, expected_deg * 1e-9);
  EXPECT_GT(near_zero, 0.0);
  const double near_straight = *AngleBetweenDeg(x, Eigen::Vector3d(-1, 1e-8, 0));
  EXPECT_NEAR(180.0 - near_straight, expected_deg, 1e-11);
  EXPECT_LT(near_straight, 180.0);
  const Eigen::Vector3d b(1, 1e-8, 0);
  EXPECT_EQ(std::acos(x.dot(b) / (x.norm() * b.norm())), 0.0);  // what the acos form would give
}

TEST(AngleBetweenDeg, IndependentOfLengthAndOrientation) {
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 100; ++trial) {
    const double angle = std::uniform_real_distribution<double>(0.0, M_PI)(rng);
    const Eigen::Quaterniond q = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
    const Eigen::Vector3d a = q * Eigen::Vector3d(1, 0, 0) * 250.0;
    const Eigen::Vector3d b = q * Eigen::Vector3d(std::cos(angle), std::sin(angle), 0) * 40.0;
    EXPECT_NEAR(*AngleBetweenDeg(a, b), angle * 180.0 / M_PI, 1e-9);
    EXPECT_NEAR(*AngleBetweenDeg(b, a), angle * 180.0 / M_PI, 1e-9);  // symmetric
  }
}

TEST(AngleBetweenDeg, ZeroLengthOrNonFiniteIsUndefined) {
  EXPECT_FALSE(AngleBetweenDeg(Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 0, 0)).has_value());
  EXPECT_FALSE(AngleBetweenDeg(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d::Zero()).has_value());
  EXPECT_FALSE(AngleBetweenDeg(Eigen::Vector3d(NAN, 0, 0), Eigen::Vector3d(1, 0, 0)).has_value());
}

TEST(ComputeJointAngleDeg, ElbowFromHandMadeArms) {
  // p1 = shoulder - elbow points to -x.
  EXPECT_NEAR(
      *ComputeJointAngleDeg(RightArm({300, 0, 0}), JointAngle::kRightElbow), 180.0, 1e-9);  // straight
  EXPECT_NEAR(*ComputeJointAngleDeg(RightArm({0, 250, 0}), JointAngle::kRightElbow), 90.0, 1e-9);
  EXPECT_NEAR(
      *ComputeJointAngleDeg(RightArm({-200, 0, 1e-3f}), JointAngle::kRightElbow), 0.0, 1e-3);  // folded
  EXPECT_NEAR(*ComputeJointAngleDeg(RightArm({-200, 0, 200}), JointAngle::kRightElbow), 45.0, 1e-5);
  EXPECT_NEAR(*ComputeJointAngleDeg(RightArm({200, -200, 0}), JointAngle::kRightElbow), 135.0, 1e-5);
  // The other angles have NONE joints (a default Body): undefined.
  const JointAngles all = ComputeJointAngles(RightArm({0, 250, 0}));
  for (int a = 0; a < kNumJointAngles; ++a) {
    EXPECT_EQ(all[a].has_value(), a == Index(JointAngle::kRightElbow)) << JointAngleDefinitions()[a].letter;
  }
}

TEST(ComputeJointAngleDeg, NoneIsUndefinedLowIsDefined) {
  for (JointId j : {JointId::kShoulderRight, JointId::kElbowRight, JointId::kWristRight}) {
    Body body = RightArm({0, 250, 0});
    body.joint(j).confidence = Confidence::kNone;
    EXPECT_FALSE(ComputeJointAngleDeg(body, JointAngle::kRightElbow).has_value()) << JointName(j);
    body.joint(j).confidence = Confidence::kLow;
    EXPECT_NEAR(*ComputeJointAngleDeg(body, JointAngle::kRightElbow), 90.0, 1e-9) << JointName(j);
  }
  // Wrist on top of the elbow: zero-length p2.
  EXPECT_FALSE(ComputeJointAngleDeg(RightArm({0, 0, 0}), JointAngle::kRightElbow).has_value());
}

TEST(ComputeJointAngles, KneeHipAndTheConstantPelvisAngles) {
  // Standing straight, legs straight down (+y is down in the camera frame), thighs vertical.
  Body body;
  SetJoint(body, JointId::kPelvis, {0, 0, 2000});
  SetJoint(body, JointId::kSpineNavel, {0, -200, 2000});
  for (const float side : {-1.0f, 1.0f}) {
    const bool left = side < 0;
    SetJoint(body, left ? JointId::kHipLeft : JointId::kHipRight, {side * 100, 0, 2000});
    SetJoint(body, left ? JointId::kKneeLeft : JointId::kKneeRight, {side * 100, 450, 2000});
    SetJoint(body, left ? JointId::kAnkleLeft : JointId::kAnkleRight, {side * 100, 900, 2000});
    SetJoint(body, left ? JointId::kFootLeft : JointId::kFootRight, {side * 100, 950, 1880});
  }
  JointAngles angles = ComputeJointAngles(body);
  EXPECT_NEAR(*angles[Index(JointAngle::kLeftKnee)], 180.0, 1e-9);
  EXPECT_NEAR(*angles[Index(JointAngle::kRightKnee)], 180.0, 1e-9);
  EXPECT_NEAR(*angles[Index(JointAngle::kLeftHip)], 90.0, 1e-9);        // pelvis-hip horizontal, thigh down
  EXPECT_NEAR(*angles[Index(JointAngle::kPelvisLeftHip)], 90.0, 1e-9);  // E/F: 90 as in the authors' data
  EXPECT_NEAR(*angles[Index(JointAngle::kPelvisRightHip)], 90.0, 1e-9);
  const double ankle = 180.0 - std::atan2(120.0, 50.0) * 180.0 / M_PI;  // shin down, foot forward-down
  EXPECT_NEAR(*angles[Index(JointAngle::kLeftAnkle)], ankle, 1e-4);
  EXPECT_FALSE(angles[Index(JointAngle::kLeftElbow)].has_value());

  // Knee flexed 90 degrees: the shin goes forward (-z) instead of down.
  SetJoint(body, JointId::kAnkleLeft, {-100, 450, 1550});
  angles = ComputeJointAngles(body);
  EXPECT_NEAR(*angles[Index(JointAngle::kLeftKnee)], 90.0, 1e-9);
  // The angles do not depend on the camera frame.
  const Rigid3d elsewhere(Eigen::Quaterniond(Eigen::AngleAxisd(1.1, Eigen::Vector3d(1, 2, 3).normalized())),
                          Eigen::Vector3d(500, -300, 1200));
  const JointAngles moved = ComputeJointAngles(TransformBody(elsewhere, body));
  for (int a = 0; a < kNumJointAngles; ++a) {
    ASSERT_EQ(moved[a].has_value(), angles[a].has_value());
    if (angles[a]) {
      EXPECT_NEAR(*moved[a], *angles[a], 1e-3);
    }
  }
}

TEST(ComputeJointAngles, FusedBodyMatchesBody) {
  const Body body = RightArm({200, -200, 0});
  FusedBody fused;
  for (JointId j : AllJoints()) {
    fused.joint(j).position_mm = body.joint(j).position_mm;
    fused.joint(j).confidence = body.joint(j).confidence;
  }
  const JointAngles from_body = ComputeJointAngles(body);
  const JointAngles from_fused = ComputeJointAngles(fused);
  for (int a = 0; a < kNumJointAngles; ++a) EXPECT_EQ(from_body[a], from_fused[a]);
  fused.joint(JointId::kElbowRight).confidence = Confidence::kNone;
  EXPECT_FALSE(ComputeJointAngles(fused)[Index(JointAngle::kRightElbow)].has_value());
}

}  // namespace
}  // namespace kinmocap
