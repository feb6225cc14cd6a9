#include "kinmocap/kinematics/skeleton_fit.h"

#include "kinmocap/sim/body_model.h"

#include <cmath>
#include <gtest/gtest.h>
#include <random>

namespace kinmocap {
namespace {

// The simulator's world (Z up) -> the fit's frame (Y up): a proper rotation of -90 degrees about X.
Eigen::Vector3d YUpFromZUp(const Eigen::Vector3d& p) { return Eigen::Vector3d(p.x(), p.z(), -p.y()); }

SkeletonTargets TargetsFromBody(const BodyModel& body, const ArticulatedPose& pose) {
  const JointPositions joints = body.Joints(pose);
  SkeletonTargets t;
  for (int j = 0; j < kNumJoints; ++j) {
    t.position_mm[j] = YUpFromZUp(joints[j]);
    t.observed[j] = true;
  }
  return t;
}

// Random poses of the simulator's body: fixed bones, rigid segments, trunk upright unless lean_rad.
std::vector<SkeletonTargets> RandomTake(int frames, double lean_rad, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const BodyModel body(1750.0);
  std::vector<SkeletonTargets> take;
  for (int f = 0; f < frames; ++f) {
    ArticulatedPose pose;
    pose.pelvis_mm = Eigen::Vector3d(3000.0 * u(rng) - 1500.0, 3000.0 * u(rng) - 1500.0, 0.0);
    pose.heading_rad = 6.2 * u(rng) - 3.1;
    pose.trunk_lean_rad = lean_rad * u(rng);
    for (int side = 0; side < 2; ++side) {
      pose.hip_flexion_rad[side] = 1.6 * u(rng) - 0.5;
      pose.hip_abduction_rad[side] = 0.6 * u(rng);
      pose.knee_flexion_rad[side] = 1.8 * u(rng);
      pose.shoulder_flexion_rad[side] = 2.5 * u(rng) - 0.5;
      pose.shoulder_abduction_rad[side] = 1.5 * u(rng);
      pose.elbow_flexion_rad[side] = 2.0 * u(rng);
    }
    take.push_back(TargetsFromBody(body, pose));
  }
  return take;
}

TEST(SkeletonFitTest, FixedBonesAndRigidSegmentsAreReproducedExactly) {
  const std::vector<SkeletonTargets> take = RandomTake(300, 0.0, 1);
  const StatusOr<SkeletonAnimation> animation = FitSkeletonAnimation(take, {});
  ASSERT_TRUE(animation.ok()) << animation.status().ToString();
  ASSERT_EQ(animation->frames.size(), take.size());
  const SkeletonFitResidual residual = MeasureSkeletonFit(*animation, take);
  EXPECT_EQ(residual.joints_compared, 300 * kNumJoints);
  EXPECT_LT(residual.overall_max_mm, 1e-6);
  // The bone lengths are the body's.
  for (const Bone& bone : Bones()) {
    const double truth =
        (take[0].position_mm[Index(bone.child)] - take[0].position_mm[Index(bone.parent)]).norm();
    EXPECT_NEAR(animation->bone_length_mm[Index(bone.child)], truth, 1e-9) << JointName(bone.child);
    EXPECT_NEAR(animation->rest_offset_mm[Index(bone.child)].norm(), truth, 1e-9) << JointName(bone.child);
  }
  for (const SkeletonAnimation::Pose& pose : animation->frames) {
    for (const Eigen::Quaterniond& q : pose.local_rotation) EXPECT_NEAR(q.norm(), 1.0, 1e-12);
  }
}

TEST(SkeletonFitTest, TheRestPoseIsATPoseFacingPlusZ) {
  const StatusOr<SkeletonAnimation> animation = FitSkeletonAnimation(RandomTake(50, 0.0, 2), {});
  ASSERT_TRUE(animation.ok());
  auto direction = [&](JointId j) { return animation->rest_offset_mm[Index(j)].normalized().eval(); };
  EXPECT_GT(direction(JointId::kElbowLeft).x(), 0.999);
  EXPECT_LT(direction(JointId::kElbowRight).x(), -0.999);
  EXPECT_LT(direction(JointId::kKneeLeft).y(), -0.999);
  EXPECT_GT(direction(JointId::kSpineChest).y(), 0.999);
  EXPECT_GT(direction(JointId::kFootRight).z(), 0.8);
  // Measured geometry of the multi-child segments: the left hip at +X, the navel above the pelvis,
  // the nose in front of the head.
  EXPECT_GT(animation->rest_offset_mm[Index(JointId::kHipLeft)].x(), 50.0);
  EXPECT_LT(animation->rest_offset_mm[Index(JointId::kHipRight)].x(), -50.0);
  EXPECT_GT(animation->rest_offset_mm[Index(JointId::kSpineNavel)].y(), 100.0);
  EXPECT_GT(animation->rest_offset_mm[Index(JointId::kNose)].z(), 50.0);
  EXPECT_GT(animation->rest_offset_mm[Index(JointId::kThumbLeft)].z(), 0.0);
}

TEST(SkeletonFitTest, ANonRigidPelvisLeavesAReportedResidual) {
  // The simulator leans the trunk about the pelvis while the hips stay level: the pelvis' three
  // children do not move as one, so fixed offsets cannot follow them all. The hips are only 10 mm
  // below the pelvis there, so the fit turns about the hip line with the navel and the hips take the
  // error: about 10 mm x sin(lean), 2.4 mm at 29 degrees.
  const std::vector<SkeletonTargets> take = RandomTake(200, 0.5, 3);
  const StatusOr<SkeletonAnimation> animation = FitSkeletonAnimation(take, {});
  ASSERT_TRUE(animation.ok());
  const SkeletonFitResidual residual = MeasureSkeletonFit(*animation, take);
  EXPECT_GT(residual.overall_max_mm, 0.5);
  EXPECT_LT(residual.overall_max_mm, 10.0 * std::sin(0.5) + 0.5);
  // The limbs are aimed from where the fit put their first joint, so the error does not grow
  // down a chain: the hand is off by no more than its shoulder.
  EXPECT_LE(residual.max_mm[Index(JointId::kHandLeft)],
            residual.max_mm[Index(JointId::kShoulderLeft)] + 1e-6);
}

TEST(SkeletonFitTest, NoisyJointsGiveMedianBonesAndAResidualAtTheNoiseLevel) {
  std::vector<SkeletonTargets> take = RandomTake(400, 0.0, 4);
  const std::vector<SkeletonTargets> truth = take;
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 5.0);
  for (SkeletonTargets& t : take) {
    for (Eigen::Vector3d& p : t.position_mm) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  }
  const StatusOr<SkeletonAnimation> animation = FitSkeletonAnimation(take, {});
  ASSERT_TRUE(animation.ok());
  const double thigh =
      (truth[0].position_mm[Index(JointId::kKneeLeft)] - truth[0].position_mm[Index(JointId::kHipLeft)])
          .norm();
  EXPECT_NEAR(animation->bone_length_mm[Index(JointId::kKneeLeft)], thigh, 3.0);
  const SkeletonFitResidual against_truth = MeasureSkeletonFit(*animation, truth);
  EXPECT_LT(against_truth.overall_rms_mm, 15.0);  // 5 mm per axis = 8.7 mm per joint in 3-D
}

TEST(SkeletonFitTest, AnUnobservedChildKeepsThePreviousRotation) {
  std::vector<SkeletonTargets> take = RandomTake(3, 0.0, 6);
  take[2].observed[Index(JointId::kWristLeft)] = false;
  const StatusOr<SkeletonAnimation> animation = FitSkeletonAnimation(take, {});
  ASSERT_TRUE(animation.ok());
  const Eigen::Quaterniond before = animation->frames[1].local_rotation[Index(JointId::kElbowLeft)];
  const Eigen::Quaterniond after = animation->frames[2].local_rotation[Index(JointId::kElbowLeft)];
  EXPECT_NEAR(before.angularDistance(after), 0.0, 1e-12);
  // The other joints still follow their targets.
  const SkeletonFitResidual residual = MeasureSkeletonFit(*animation, take);
  EXPECT_LT(residual.max_mm[Index(JointId::kKneeRight)], 1e-6);
}

TEST(SkeletonFitTest, ErrorsNameTheProblem) {
  EXPECT_FALSE(FitSkeletonAnimation({}, {}).ok());
  std::vector<SkeletonTargets> take = RandomTake(2, 0.0, 7);
  for (SkeletonTargets& t : take) t.observed[Index(JointId::kEarLeft)] = false;
  const StatusOr<SkeletonAnimation> animation = FitSkeletonAnimation(take, {});
  ASSERT_FALSE(animation.ok());
  EXPECT_NE(animation.status().message().find("HEAD -> EAR_LEFT"), std::string::npos)
      << animation.status().ToString();
  take = RandomTake(2, 0.0, 7);
  take[0].observed[Index(JointId::kPelvis)] = false;
  EXPECT_FALSE(FitSkeletonAnimation(take, {}).ok());
  SkeletonFitOptions bad;
  bad.min_frames_per_bone = 0;
  EXPECT_ANY_THROW(bad.Check());
}

}  // namespace
}  // namespace kinmocap
