#include "kinmocap/sim/body_model.h"

#include "kinmocap/sim/bvh_motion.h"
#include "kinmocap/sim/motion.h"

#include <cmath>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace kinmocap {
namespace {

Eigen::Vector3d At(const JointPositions& joints, JointId id) { return joints[Index(id)]; }
double BoneLength(const JointPositions& joints, JointId a, JointId b) {
  return (At(joints, a) - At(joints, b)).norm();
}

TEST(BodyModelTest, Nominal) {
  const BodyModel body(1750.0);
  const JointPositions joints = body.Joints(ArticulatedPose{});
  // Facing +X, left = +Y, up = +Z, standing on the floor.
  EXPECT_NEAR(
      At(joints, JointId::kPelvis).z(), 0.53 * 1750.0, 0.03 * 1750.0);  // Drillis & Contini hip height
  EXPECT_GT(At(joints, JointId::kHipLeft).y(), 0.0);
  EXPECT_LT(At(joints, JointId::kHipRight).y(), 0.0);
  EXPECT_GT(At(joints, JointId::kNose).x(), At(joints, JointId::kHead).x());
  for (JointId foot : {JointId::kFootLeft, JointId::kFootRight}) {
    EXPECT_GE(At(joints, foot).z(), 0.0);
    EXPECT_LT(At(joints, foot).z(), 80.0);
  }
  // Eyes and ears near the top: the stature's upper 10 %.
  EXPECT_GT(At(joints, JointId::kEyeLeft).z(), 0.9 * 1750.0);
  EXPECT_LT(At(joints, JointId::kEyeLeft).z(), 1750.0);
  // Bone lengths of real k4abt output (medians): thigh 430, shin 411, upper arm 297, forearm 249.
  EXPECT_NEAR(BoneLength(joints, JointId::kHipLeft, JointId::kKneeLeft), 430.0, 1.0);
  EXPECT_NEAR(BoneLength(joints, JointId::kKneeRight, JointId::kAnkleRight), 411.0, 1.0);
  EXPECT_NEAR(BoneLength(joints, JointId::kShoulderLeft, JointId::kElbowLeft), 297.0, 1.0);
  EXPECT_NEAR(BoneLength(joints, JointId::kElbowRight, JointId::kWristRight), 249.0, 1.0);
  // Mirror symmetry of the neutral pose.
  for (JointId j : AllJoints()) {
    const Eigen::Vector3d p = At(joints, j);
    const Eigen::Vector3d m = At(joints, JointMirror(j));
    EXPECT_NEAR(p.x(), m.x(), 1e-9) << JointName(j);
    EXPECT_NEAR(p.y(), -m.y(), 1e-9) << JointName(j);
    EXPECT_NEAR(p.z(), m.z(), 1e-9) << JointName(j);
  }
}

TEST(BodyModelTest, ProportionsScaleWithStature) {
  const JointPositions tall = BodyModel(2000.0).Joints(ArticulatedPose{});
  const JointPositions short_body = BodyModel(1500.0).Joints(ArticulatedPose{});
  for (const Bone& bone : Bones()) {
    const double a = BoneLength(tall, bone.parent, bone.child);
    const double b = BoneLength(short_body, bone.parent, bone.child);
    EXPECT_NEAR(a / b, 2000.0 / 1500.0, 1e-9) << JointName(bone.child);
  }
  EXPECT_THROW(BodyModel(100.0), std::invalid_argument);
}

TEST(BodyModelTest, JointAnglesMoveTheRightLimbs) {
  const BodyModel body(1750.0);
  ArticulatedPose pose;
  pose.heading_rad = M_PI / 2;  // facing +Y
  const JointPositions neutral = body.Joints(pose);
  pose.shoulder_flexion_rad[0] = M_PI / 2;    // left arm straight forward
  pose.shoulder_abduction_rad[1] = M_PI / 2;  // right arm straight out to the side
  pose.knee_flexion_rad[1] = M_PI / 2;        // right shin horizontal, backwards
  const JointPositions moved = body.Joints(pose);
  const Eigen::Vector3d left_arm = At(moved, JointId::kWristLeft) - At(moved, JointId::kShoulderLeft);
  EXPECT_GT(left_arm.normalized().dot(Eigen::Vector3d::UnitY()), 0.99);
  const Eigen::Vector3d right_arm = At(moved, JointId::kWristRight) - At(moved, JointId::kShoulderRight);
  // Facing +Y, the person's right is +X.
  EXPECT_GT(right_arm.normalized().dot(Eigen::Vector3d::UnitX()), 0.99);
  const Eigen::Vector3d shin = At(moved, JointId::kAnkleRight) - At(moved, JointId::kKneeRight);
  EXPECT_GT(shin.normalized().dot(-Eigen::Vector3d::UnitY()), 0.99);
  // Untouched limbs stay put.
  EXPECT_LT((At(moved, JointId::kAnkleLeft) - At(neutral, JointId::kAnkleLeft)).norm(), 1e-9);
  EXPECT_LT((At(moved, JointId::kKneeRight) - At(neutral, JointId::kKneeRight)).norm(), 1e-9);
  // Bone lengths are preserved.
  for (const Bone& bone : Bones()) {
    EXPECT_NEAR(
        BoneLength(moved, bone.parent, bone.child), BoneLength(neutral, bone.parent, bone.child), 1e-9);
  }
}

TEST(BodyModelTest, SegmentDistances) {
  const Eigen::Vector3d o = Eigen::Vector3d::Zero();
  // Crossing segments 10 apart.
  EXPECT_NEAR(SegmentSegmentDistance({-1, 0, 0}, {1, 0, 0}, {0, -1, 10}, {0, 1, 10}), 10.0, 1e-12);
  // Parallel, offset.
  EXPECT_NEAR(SegmentSegmentDistance({0, 0, 0}, {10, 0, 0}, {5, 3, 0}, {20, 3, 0}), 3.0, 1e-12);
  // Closest points at endpoints.
  EXPECT_NEAR(SegmentSegmentDistance({0, 0, 0}, {1, 0, 0}, {4, 4, 0}, {4, 10, 0}), 5.0, 1e-12);
  // Degenerate (points).
  EXPECT_NEAR(SegmentSegmentDistance(o, o, {3, 4, 0}, {3, 4, 0}), 5.0, 1e-12);
  EXPECT_NEAR(PointSegmentDistance({0, 5, 0}, {-1, 0, 0}, {1, 0, 0}), 5.0, 1e-12);
  EXPECT_NEAR(PointSegmentDistance({4, 3, 0}, {-1, 0, 0}, {1, 0, 0}), std::sqrt(9.0 + 9.0), 1e-12);

  const Capsule capsule{{0, -100, 1000}, {0, 100, 1000}, 50.0, 0};
  EXPECT_TRUE(CapsuleContains(capsule, {0, 0, 1040}));
  EXPECT_FALSE(CapsuleContains(capsule, {0, 0, 1060}));
  // Line of sight from the origin to a point behind the capsule passes through it.
  EXPECT_TRUE(SegmentHitsCapsule(o, {0, 0, 2000}, capsule));
  EXPECT_FALSE(SegmentHitsCapsule(o, {0, 0, 900}, capsule));     // in front of it
  EXPECT_FALSE(SegmentHitsCapsule(o, {200, 0, 2000}, capsule));  // passes beside it (100 mm at z = 1000)
}

TEST(BodyModelTest, CapsulesCoverTheBodyAndFaceJointsLieOutsideTheHead) {
  const BodyModel body(1750.0);
  const JointPositions joints = body.Joints(ArticulatedPose{});
  const std::vector<Capsule> capsules = body.Capsules(joints);
  ASSERT_EQ(static_cast<int>(capsules.size()), kNumBodyCapsules);
  const Capsule& head = capsules[4];
  for (JointId face :
       {JointId::kNose, JointId::kEyeLeft, JointId::kEyeRight, JointId::kEarLeft, JointId::kEarRight}) {
    EXPECT_FALSE(CapsuleContains(head, At(joints, face))) << JointName(face);
  }
  // Seen from straight behind (camera at -X), the nose is hidden by the head, seen from the front not.
  const Eigen::Vector3d nose = At(joints, JointId::kNose);
  EXPECT_TRUE(SegmentHitsCapsule({-2500, 0, 1200}, nose, head));
  EXPECT_FALSE(SegmentHitsCapsule({2500, 0, 1200}, nose, head));
}

TEST(BodyModelTest, OrientationsAreUnitFramesAlongTheBones) {
  const BodyModel body(1750.0);
  ArticulatedPose pose;
  pose.shoulder_flexion_rad = {0.7, 1.2};
  pose.knee_flexion_rad = {0.4, 0.1};
  const JointPositions joints = body.Joints(pose);
  std::array<Eigen::Vector3f, kNumJoints> positions;
  for (int j = 0; j < kNumJoints; ++j) positions[j] = joints[j].cast<float>();
  const std::array<Eigen::Quaternionf, kNumJoints> q = JointOrientations(positions);
  for (int j = 0; j < kNumJoints; ++j) EXPECT_NEAR(q[j].norm(), 1.0f, 1e-5f);
  const Eigen::Vector3f elbow_to_wrist =
      (positions[Index(JointId::kWristLeft)] - positions[Index(JointId::kElbowLeft)]).normalized();
  EXPECT_GT((q[Index(JointId::kElbowLeft)] * Eigen::Vector3f::UnitX()).dot(elbow_to_wrist), 0.9999f);
  const Eigen::Vector3f knee_to_ankle =
      (positions[Index(JointId::kAnkleRight)] - positions[Index(JointId::kKneeRight)]).normalized();
  EXPECT_GT((q[Index(JointId::kKneeRight)] * Eigen::Vector3f::UnitX()).dot(knee_to_ankle), 0.9999f);
}

TEST(BodyModelTest, FacingDirectionFollowsHeading) {
  const BodyModel body(1700.0);
  for (double heading_deg : {0.0, 45.0, 170.0, -100.0}) {
    ArticulatedPose pose;
    pose.heading_rad = heading_deg * M_PI / 180.0;
    const Eigen::Vector3d facing = FacingDirection(body.Joints(pose));
    EXPECT_NEAR(facing.x(), std::cos(pose.heading_rad), 1e-9);
    EXPECT_NEAR(facing.y(), std::sin(pose.heading_rad), 1e-9);
    EXPECT_DOUBLE_EQ(facing.z(), 0.0);
  }
}

TEST(MotionTest, WalkCircleStaysOnTheCircleAtTheSetSpeed) {
  PersonOptions person;
  person.motion.type = MotionType::kWalkCircle;
  person.motion.position_mm = {200.0, -100.0};
  person.motion.walk_radius_mm = 1200.0;
  person.motion.walk_speed_mm_per_s = 900.0;
  const PersonMotion motion(person);
  double path_mm = 0.0;
  Eigen::Vector2d previous = motion.JointsAt(0.0)[Index(JointId::kPelvis)].head<2>();
  for (int i = 1; i <= 100; ++i) {
    const JointPositions joints = motion.JointsAt(i * 0.01);
    const Eigen::Vector2d pelvis = joints[Index(JointId::kPelvis)].head<2>();
    EXPECT_NEAR((pelvis - person.motion.position_mm).norm(), 1200.0, 1e-6);
    path_mm += (pelvis - previous).norm();
    previous = pelvis;
    // Facing along the walking direction (tangent).
    const Eigen::Vector2d radial = (pelvis - person.motion.position_mm).normalized();
    EXPECT_NEAR(FacingDirection(joints).head<2>().dot(radial), 0.0, 0.05);
  }
  EXPECT_NEAR(path_mm, 900.0, 5.0);
}

TEST(MotionTest, SquatsKeepTheFeetPlantedAndLowerThePelvis) {
  PersonOptions person;
  person.motion.type = MotionType::kSquats;
  person.motion.period_s = 4.0;
  const PersonMotion motion(person);
  const JointPositions standing = motion.JointsAt(0.0);
  const JointPositions deep = motion.JointsAt(2.0);  // deepest point of the first squat
  for (JointId ankle : {JointId::kAnkleLeft, JointId::kAnkleRight}) {
    for (double t = 0.0; t < 4.0; t += 0.25) {
      EXPECT_LT((motion.JointsAt(t)[Index(ankle)] - standing[Index(ankle)]).norm(), 1e-6);
    }
  }
  EXPECT_LT(deep[Index(JointId::kPelvis)].z(), standing[Index(JointId::kPelvis)].z() - 250.0);
  // 100° knee flexion at the bottom.
  const Eigen::Vector3d thigh = deep[Index(JointId::kHipLeft)] - deep[Index(JointId::kKneeLeft)];
  const Eigen::Vector3d shin = deep[Index(JointId::kAnkleLeft)] - deep[Index(JointId::kKneeLeft)];
  EXPECT_NEAR(std::acos(thigh.normalized().dot(shin.normalized())) * 180.0 / M_PI, 180.0 - 100.0, 0.5);
}

TEST(MotionTest, TurningRotatesTheFacingDirection) {
  PersonOptions person;
  person.motion.type = MotionType::kTurnOnSpot;
  person.motion.turn_rate_deg_per_s = 45.0;
  const PersonMotion motion(person);
  const Eigen::Vector3d facing = FacingDirection(motion.JointsAt(2.0));
  EXPECT_NEAR(facing.x(), 0.0, 1e-6);  // 90° after 2 s
  EXPECT_NEAR(facing.y(), 1.0, 1e-6);
}

// A tiny hand-written BVH: root with 6 channels, one child with Z/X rotations and an end site.
BvhMotion TwoJointMotion() {
  BvhMotion motion;
  BvhJoint root;
  root.name = "Root";
  root.channels = {BvhChannel::kXposition,
                   BvhChannel::kYposition,
                   BvhChannel::kZposition,
                   BvhChannel::kZrotation,
                   BvhChannel::kYrotation,
                   BvhChannel::kXrotation};
  root.first_channel = 0;
  BvhJoint child;
  child.name = "Child";
  child.parent = 0;
  child.offset = {0, 10, 0};
  child.channels = {BvhChannel::kZrotation, BvhChannel::kXrotation};
  child.first_channel = 6;
  child.end_site = Eigen::Vector3d(0, 5, 0);
  motion.joints = {root, child};
  motion.num_channels = 8;
  motion.frame_time_s = 0.5;
  // Frame 0: rest. Frame 1: root moved by (1, 2, 3) and rotated 90° about Z.
  motion.values = {0,
                   0,
                   0,
                   0,
                   0,
                   0,
                   0,
                   0,  //
                   1,
                   2,
                   3,
                   90,
                   0,
                   0,
                   0,
                   0};
  return motion;
}

TEST(BvhMotionTest, ForwardKinematics) {
  const BvhMotion motion = TwoJointMotion();
  ASSERT_EQ(motion.num_frames(), 2);
  EXPECT_DOUBLE_EQ(motion.duration_s(), 0.5);
  EXPECT_EQ(motion.FindJoint("Child"), 1);
  EXPECT_EQ(motion.FindJoint("Nope"), -1);
  const std::vector<BvhJointPose> rest = BvhForwardKinematics(motion, 0);
  EXPECT_TRUE(rest[1].position.isApprox(Eigen::Vector3d(0, 10, 0)));
  const std::vector<BvhJointPose> moved = BvhForwardKinematics(motion, 1);
  // Rz(90°) maps +Y to -X.
  EXPECT_TRUE(moved[0].position.isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_TRUE(moved[1].position.isApprox(Eigen::Vector3d(1 - 10, 2, 3)));
  EXPECT_THROW(BvhForwardKinematics(motion, 2), std::invalid_argument);
}

TEST(BvhMotionTest, ChannelOrderMatters) {
  BvhMotion zx = TwoJointMotion();
  zx.values = {0, 0, 0, 0, 0, 0, 90, 90};  // child: Z then X
  BvhMotion xz = zx;
  xz.joints[1].channels = {BvhChannel::kXrotation, BvhChannel::kZrotation};
  // Child rotations do not move the child itself but rotate its end site: compare the local frames.
  const Eigen::Matrix3d a = BvhForwardKinematics(zx, 0)[1].rotation;
  const Eigen::Matrix3d b = BvhForwardKinematics(xz, 0)[1].rotation;
  EXPECT_FALSE(a.isApprox(b));
  const Eigen::Matrix3d expected = (Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()))
                                       .toRotationMatrix();
  EXPECT_TRUE(a.isApprox(expected, 1e-12));
}

TEST(BvhMotionTest, MappingNeedsCmuJointNames) {
  const StatusOr<AzureJointTrack> track = MapBvhToAzure(TwoJointMotion(), BvhMappingOptions{});
  ASSERT_FALSE(track.ok());
  EXPECT_EQ(track.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(track.status().message(), testing::HasSubstr("'Hips'"));
}

TEST(BvhMotionTest, TrackInterpolatesAndLoops) {
  AzureJointTrack track;
  track.frame_time_s = 1.0;
  track.frames.resize(3);
  for (int f = 0; f < 3; ++f) {
    for (Eigen::Vector3d& p : track.frames[f]) p = Eigen::Vector3d(10.0 * f, 0, 0);
  }
  EXPECT_NEAR(track.JointsAt(0.5)[0].x(), 5.0, 1e-12);
  EXPECT_NEAR(track.JointsAt(1.75)[0].x(), 17.5, 1e-12);
  EXPECT_NEAR(track.JointsAt(7.0)[0].x(), 20.0, 1e-12);  // hold
  track.loop = BvhLoopMode::kPingPong;
  EXPECT_NEAR(track.JointsAt(3.0)[0].x(), 10.0, 1e-12);  // on the way back
  EXPECT_NEAR(track.JointsAt(4.5)[0].x(), 5.0, 1e-12);
  track.loop = BvhLoopMode::kLoop;
  EXPECT_NEAR(track.JointsAt(3.0)[0].x(), 0.0, 1e-12);  // period = 3 frames
  EXPECT_NEAR(track.JointsAt(3.5)[0].x(), 5.0, 1e-12);
  track.start_s = 1.0;
  EXPECT_NEAR(track.JointsAt(0.5)[0].x(), 15.0, 1e-12);
}

}  // namespace
}  // namespace kinmocap
