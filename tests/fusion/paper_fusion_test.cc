#include "kinmocap/fusion/paper_fusion.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <gtest/gtest.h>
#include <numeric>
#include <random>

namespace kinmocap {
namespace {

constexpr int kElbow = Index(JointId::kElbowLeft);

Eigen::Quaternionf AboutZ(double degrees) {
  return Eigen::Quaternionf(
      Eigen::AngleAxisf(static_cast<float>(degrees * M_PI / 180.0), Eigen::Vector3f::UnitZ()));
}

// Every joint at `offset + (j, 2j, 3j)`, the given confidence, identity orientation.
Body UniformBody(const Eigen::Vector3f& offset, Confidence confidence, std::uint32_t id = 0) {
  Body body;
  body.id = id;
  for (int j = 0; j < kNumJoints; ++j) {
    body.joints[j].position_mm = offset + Eigen::Vector3f(1.0f * j, 2.0f * j, 3.0f * j);
    body.joints[j].confidence = confidence;
  }
  return body;
}

BodyFrame FrameWith(const Body& body, int device_index) {
  BodyFrame frame;
  frame.device_index = device_index;
  frame.bodies.push_back(body);
  return frame;
}

std::vector<const Body*> Pointers(const std::vector<Body>& bodies) {
  std::vector<const Body*> out;
  for (const Body& b : bodies) out.push_back(&b);
  return out;
}

TEST(FusionOptions, CheckRejectsNoneAsMinimum) {
  FusionOptions options;
  EXPECT_NO_THROW(options.Check());
  options.min_confidence = Confidence::kNone;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.min_confidence = Confidence::kHigh;
  EXPECT_NO_THROW(options.Check());
}

TEST(FusionMethod, NameRoundTrip) {
  EXPECT_EQ(FusionMethodName(FusionMethod::kPaper), "paper");
  EXPECT_EQ(FusionMethodFromName("paper"), FusionMethod::kPaper);
  EXPECT_FALSE(FusionMethodFromName("robust").has_value());
}

TEST(MasterColorFromDeviceDepth, ComposesDeviceToMasterDepthFirst) {
  RigCalibration rig;
  // Master colour: rotated 90 degrees about Z from master depth, 32 mm baseline along x.
  rig.master_color_from_master_depth = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(-32, 0, 0));
  rig.devices.resize(2);
  rig.devices[1].master_depth_from_device_depth =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1000, 0, 0));
  const std::vector<Rigid3d> transforms = MasterColorFromDeviceDepth(rig);
  ASSERT_EQ(transforms.size(), 2u);

  // By hand: device depth (0, 0, 2000) -> master depth (1000, 0, 2000) -> rotate (x, y) to (-y, x):
  // (0, 1000, 2000) -> translate: (-32, 1000, 2000). The wrong order would give (968, 0, 2000).
  const Eigen::Vector3d joint_in_device_depth(0, 0, 2000);
  EXPECT_LT((transforms[1] * joint_in_device_depth - Eigen::Vector3d(-32, 1000, 2000)).norm(), 1e-9);
  // Master: (0, 0, 2000) -> (-32, 0, 2000); (100, 0, 0) -> (-32, 100, 0).
  EXPECT_LT((transforms[0] * Eigen::Vector3d(100, 0, 0) - Eigen::Vector3d(-32, 100, 0)).norm(), 1e-9);
}

TEST(FramesOfSet, PointsIntoStreamsAndNullForMissing) {
  std::vector<DeviceStream> streams(3);
  for (int d = 0; d < 3; ++d) streams[d].frames.resize(4);
  SyncedSet set;
  set.frame_index = {2, std::nullopt, 0};
  const std::vector<const BodyFrame*> frames = FramesOfSet(set, streams);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0], &streams[0].frames[2]);
  EXPECT_EQ(frames[1], nullptr);
  EXPECT_EQ(frames[2], &streams[2].frames[0]);
  set.frame_index[2] = 4;
  EXPECT_THROW(FramesOfSet(set, streams), std::invalid_argument);
  set.frame_index.pop_back();
  EXPECT_THROW(FramesOfSet(set, streams), std::invalid_argument);
}

TEST(FuseBodiesPaper, HighestLevelWinsAndTiesAreAveraged) {
  std::vector<Body> bodies = {UniformBody(Eigen::Vector3f(0, 0, 2000), Confidence::kMedium),
                              UniformBody(Eigen::Vector3f(500, 0, 2000), Confidence::kLow),
                              UniformBody(Eigen::Vector3f(100, 40, 2200), Confidence::kMedium)};
  const FusedBody fused = FuseBodiesPaper(Pointers(bodies), FusionOptions());
  for (int j = 0; j < kNumJoints; ++j) {
    const FusedJoint& joint = fused.joints[j];
    EXPECT_EQ(joint.confidence, Confidence::kMedium);
    const Eigen::Vector3f expected =
        Eigen::Vector3f(50, 20, 2100) + Eigen::Vector3f(1.0f * j, 2.0f * j, 3.0f * j);
    EXPECT_LT((joint.position_mm - expected).norm(), 1e-3f) << "joint " << j;
    EXPECT_EQ(joint.contributing_devices, 0b101u);
    EXPECT_EQ(joint.rejected_devices, 0b010u);
  }
}

TEST(FuseBodiesPaper, AllLowIsAveragedAtLow) {
  std::vector<Body> bodies = {UniformBody(Eigen::Vector3f(0, 0, 2000), Confidence::kLow),
                              UniformBody(Eigen::Vector3f(300, 0, 2000), Confidence::kLow),
                              UniformBody(Eigen::Vector3f(0, 600, 2300), Confidence::kLow)};
  const FusedJoint pelvis = FuseBodiesPaper(Pointers(bodies), FusionOptions()).joint(JointId::kPelvis);
  EXPECT_EQ(pelvis.confidence, Confidence::kLow);
  EXPECT_LT((pelvis.position_mm - Eigen::Vector3f(100, 200, 2100)).norm(), 1e-3f);
  EXPECT_EQ(pelvis.contributing_devices, 0b111u);
  EXPECT_EQ(pelvis.rejected_devices, 0u);
}

TEST(FuseBodiesPaper, SingleMostConfidentDeviceIsCopiedEvenWhenItIsASubordinate) {
  // P10: the original used the master's joint whenever exactly one device was selected.
  std::vector<Body> bodies = {UniformBody(Eigen::Vector3f(0, 0, 2000), Confidence::kLow),
                              UniformBody(Eigen::Vector3f(900, 0, 2000), Confidence::kNone),
                              UniformBody(Eigen::Vector3f(-400, 70, 2500), Confidence::kMedium)};
  const Eigen::Quaternionf q = AboutZ(-130.0);
  bodies[2].joints[kElbow].orientation = Eigen::Quaternionf(-q.w(), -q.x(), -q.y(), -q.z());  // w < 0
  const FusedJoint elbow = FuseBodiesPaper(Pointers(bodies), FusionOptions()).joints[kElbow];
  EXPECT_EQ(elbow.confidence, Confidence::kMedium);
  EXPECT_EQ(elbow.position_mm, bodies[2].joints[kElbow].position_mm);
  EXPECT_NEAR(elbow.orientation.angularDistance(q), 0.0f, 1e-5f);
  EXPECT_GE(elbow.orientation.w(), 0.0f);  // reported in the w >= 0 hemisphere
  EXPECT_EQ(elbow.contributing_devices, 0b100u);
  EXPECT_EQ(elbow.rejected_devices, 0b001u);
}

TEST(FuseBodiesPaper, NoDeviceAboveNoneGivesExplicitNoneJointWithoutShiftingOthers) {
  std::vector<Body> bodies = {UniformBody(Eigen::Vector3f(0, 0, 2000), Confidence::kMedium),
                              UniformBody(Eigen::Vector3f(200, 0, 2000), Confidence::kLow)};
  bodies[0].joints[kElbow].confidence = Confidence::kNone;
  bodies[1].joints[kElbow].confidence = Confidence::kNone;
  const FusedBody fused = FuseBodiesPaper(Pointers(bodies), FusionOptions());
  const FusedJoint& elbow = fused.joints[kElbow];
  EXPECT_EQ(elbow.confidence, Confidence::kNone);
  EXPECT_EQ(elbow.contributing_devices, 0u);
  EXPECT_EQ(elbow.rejected_devices, 0u);
  EXPECT_EQ(elbow.position_mm, Eigen::Vector3f::Zero());
  // P10: the next joint is still its own joint (no drifting counter).
  const FusedJoint& wrist = fused.joint(JointId::kWristLeft);
  EXPECT_EQ(wrist.confidence, Confidence::kMedium);
  EXPECT_EQ(wrist.position_mm, bodies[0].joint(JointId::kWristLeft).position_mm);
  EXPECT_EQ(wrist.contributing_devices, 0b01u);
}

TEST(FuseBodiesPaper, MinConfidenceMediumIgnoresLowJoints) {
  std::vector<Body> bodies = {UniformBody(Eigen::Vector3f(0, 0, 2000), Confidence::kLow)};
  FusionOptions options;
  options.min_confidence = Confidence::kMedium;
  const FusedJoint pelvis = FuseBodiesPaper(Pointers(bodies), options).joint(JointId::kPelvis);
  EXPECT_EQ(pelvis.confidence, Confidence::kNone);
  EXPECT_EQ(pelvis.contributing_devices, 0u);
  EXPECT_EQ(pelvis.rejected_devices, 0u);
}

TEST(FuseBodiesPaper, HighIsUsedWhenPresentButNeverRequired) {
  // P14: with only MEDIUM joints (the real SDK) the output is MEDIUM, not NONE.
  std::vector<Body> medium_only = {UniformBody(Eigen::Vector3f(0, 0, 2000), Confidence::kMedium),
                                   UniformBody(Eigen::Vector3f(10, 0, 2000), Confidence::kMedium)};
  EXPECT_EQ(FuseBodiesPaper(Pointers(medium_only), FusionOptions()).joint(JointId::kHead).confidence,
            Confidence::kMedium);
  std::vector<Body> with_high = medium_only;
  with_high[1].joint(JointId::kHead).confidence = Confidence::kHigh;
  const FusedJoint head = FuseBodiesPaper(Pointers(with_high), FusionOptions()).joint(JointId::kHead);
  EXPECT_EQ(head.confidence, Confidence::kHigh);
  EXPECT_EQ(head.position_mm, with_high[1].joint(JointId::kHead).position_mm);
  EXPECT_EQ(head.contributing_devices, 0b10u);
}

TEST(FuseBodiesPaper, OppositeSignQuaternionsAverageToTheRotationNotZero) {
  // P7: q and -q are the same rotation; raw component averaging cancels them.
  const Eigen::Quaternionf q =
      AboutZ(40.0) * Eigen::Quaternionf(Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitX()));
  std::vector<Body> bodies = {UniformBody(Eigen::Vector3f(0, 0, 2000), Confidence::kMedium),
                              UniformBody(Eigen::Vector3f(0, 0, 2000), Confidence::kMedium)};
  bodies[0].joints[kElbow].orientation = q;
  bodies[1].joints[kElbow].orientation = Eigen::Quaternionf(-q.w(), -q.x(), -q.y(), -q.z());
  const Eigen::Quaternionf fused =
      FuseBodiesPaper(Pointers(bodies), FusionOptions()).joints[kElbow].orientation;
  ASSERT_GT(q.w(), 0.0f);
  EXPECT_NEAR(fused.norm(), 1.0f, 1e-6f);
  EXPECT_LT((fused.coeffs() - q.coeffs()).norm(), 1e-6f);

  // Sign alignment is not a no-op: 0 deg and 60 deg (given as its negative) average to 30 deg.
  bodies[0].joints[kElbow].orientation = AboutZ(0.0);
  const Eigen::Quaternionf q60 = AboutZ(60.0);
  bodies[1].joints[kElbow].orientation = Eigen::Quaternionf(-q60.w(), -q60.x(), -q60.y(), -q60.z());
  const Eigen::Quaternionf mean =
      FuseBodiesPaper(Pointers(bodies), FusionOptions()).joints[kElbow].orientation;
  EXPECT_NEAR(mean.angularDistance(AboutZ(30.0)), 0.0f, 1e-5f);
  EXPECT_GE(mean.w(), 0.0f);
}

TEST(FuseBodiesPaper, MissingDevicesAreSkipped) {
  const Body body = UniformBody(Eigen::Vector3f(0, 0, 2000), Confidence::kLow);
  const FusedBody fused = FuseBodiesPaper({nullptr, &body, nullptr}, FusionOptions());
  EXPECT_EQ(fused.joint(JointId::kNeck).contributing_devices, 0b010u);
  EXPECT_EQ(fused.joint(JointId::kNeck).position_mm, body.joint(JointId::kNeck).position_mm);
}

TEST(FusePaper, TransformsIntoMasterColourAndRecordsPresence) {
  // The same person seen by two devices; sub 1's depth frame is 1 m to the left of the master's.
  const Rigid3d master_color_from_master_depth(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-32, 0, 0));
  const Rigid3d master_depth_from_sub_depth(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY())), Eigen::Vector3d(-1000, 0, 0));
  const std::vector<Rigid3d> transforms = {master_color_from_master_depth,
                                           master_color_from_master_depth * master_depth_from_sub_depth};
  const Body in_master_depth = UniformBody(Eigen::Vector3f(0, 0, 2500), Confidence::kMedium, 4);
  const Body in_sub_depth = TransformBody(master_depth_from_sub_depth.Inverse(), in_master_depth);
  const BodyFrame master = FrameWith(in_master_depth, 0);
  const BodyFrame sub = FrameWith(in_sub_depth, 1);

  FusionStats stats;
  const FusedFrame fused = FusePaper({&master, &sub, nullptr},
                                     {transforms[0], transforms[1], Rigid3d()},
                                     std::chrono::microseconds(33366),
                                     FusionOptions(),
                                     &stats);
  EXPECT_EQ(fused.timestamp, std::chrono::microseconds(33366));
  EXPECT_EQ(fused.devices_present, 0b011u);
  ASSERT_EQ(fused.bodies.size(), 1u);
  EXPECT_EQ(fused.bodies[0].person_id, 0u);
  for (JointId j : AllJoints()) {
    const Eigen::Vector3f expected = master_color_from_master_depth * in_master_depth.joint(j).position_mm;
    EXPECT_LT((fused.bodies[0].joint(j).position_mm - expected).norm(), 1e-2f) << JointName(j);
    EXPECT_EQ(fused.bodies[0].joint(j).contributing_devices, 0b011u);
  }
  EXPECT_EQ(stats.num_sets, 1);
  EXPECT_EQ(stats.num_sets_without_body, 0);
  EXPECT_EQ(stats.num_joints_by_confidence[static_cast<int>(Confidence::kMedium)], kNumJoints);
  EXPECT_EQ(stats.num_sets_present, (std::vector<std::int64_t>{1, 1, 0}));
  EXPECT_EQ(stats.num_reference, (std::vector<std::int64_t>{1, 0, 0}));
  EXPECT_EQ(stats.num_joints_contributed, (std::vector<std::int64_t>{kNumJoints, kNumJoints, 0}));
}

TEST(FusePaper, NoBodyGivesNoOutputBody) {
  BodyFrame empty;
  FusionStats stats;
  const FusedFrame fused =
      Fuse({&empty, nullptr}, std::vector<Rigid3d>(2), std::chrono::microseconds(5), FusionOptions(), &stats);
  EXPECT_TRUE(fused.bodies.empty());
  EXPECT_EQ(fused.devices_present, 0b01u);
  EXPECT_EQ(stats.num_sets_without_body, 1);
}

TEST(FusePaper, BadInputThrows) {
  BodyFrame frame;
  EXPECT_THROW(FusePaper({&frame}, std::vector<Rigid3d>(2), std::chrono::microseconds(0), FusionOptions()),
               std::invalid_argument);
  FusionOptions bad;
  bad.min_confidence = Confidence::kNone;
  EXPECT_THROW(FusePaper({&frame}, std::vector<Rigid3d>(1), std::chrono::microseconds(0), bad),
               std::invalid_argument);
  std::vector<const BodyFrame*> too_many(kMaxDevices + 1, &frame);
  EXPECT_THROW(
      FusePaper(
          too_many, std::vector<Rigid3d>(too_many.size()), std::chrono::microseconds(0), FusionOptions()),
      std::invalid_argument);
}

// A random rig of 3 devices looking at one person (plus a far-away, less visible bystander), random
// confidences per device and joint; fusing with the devices in any order gives the same skeleton.
TEST(FusePaper, InvariantToDeviceOrder) {
  const unsigned seed = 20240611;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::uniform_int_distribution<int> level(0, 2);
  SCOPED_TRACE("seed " + std::to_string(seed));

  Body person_in_master_color;
  Body bystander_in_master_color;
  for (int j = 0; j < kNumJoints; ++j) {
    person_in_master_color.joints[j].position_mm =
        Eigen::Vector3f(300 * uniform(rng), 800 * uniform(rng), 2500 + 300 * uniform(rng));
    person_in_master_color.joints[j].orientation =
        Eigen::Quaternionf(Eigen::AngleAxisf(0.4f * uniform(rng), Eigen::Vector3f::UnitY()));
    bystander_in_master_color.joints[j].position_mm =
        person_in_master_color.joints[j].position_mm + Eigen::Vector3f(2500, 0, 1500);
  }
  const int num_devices = 3;
  std::vector<Rigid3d> transforms(num_devices);
  std::vector<BodyFrame> frames(num_devices);
  for (int d = 0; d < num_devices; ++d) {
    transforms[d] = Rigid3d(Eigen::Quaterniond(uniform(rng), uniform(rng), uniform(rng), uniform(rng)),
                            Eigen::Vector3d(1000 * uniform(rng), 200 * uniform(rng), 1000 * uniform(rng)));
    Body person = TransformBody(transforms[d].Inverse(), person_in_master_color);
    Body bystander = TransformBody(transforms[d].Inverse(), bystander_in_master_color);
    for (int j = 0; j < kNumJoints; ++j) {
      person.joints[j].confidence = static_cast<Confidence>(level(rng));
      // Per-device noise so that averaging is visible.
      person.joints[j].position_mm +=
          Eigen::Vector3f(20 * uniform(rng), 20 * uniform(rng), 20 * uniform(rng));
      bystander.joints[j].confidence = j < 3 ? Confidence::kMedium : Confidence::kNone;
    }
    person.joint(JointId::kPelvis).confidence = Confidence::kMedium;
    person.id = 10;
    bystander.id = 1;  // lower id, fewer joints: never the reference
    frames[d].bodies = {bystander, person};
  }

  const auto fuse = [&](const std::vector<int>& order) {
    std::vector<const BodyFrame*> f;
    std::vector<Rigid3d> t;
    for (int d : order) {
      f.push_back(&frames[d]);
      t.push_back(transforms[d]);
    }
    return FusePaper(f, t, std::chrono::microseconds(0), FusionOptions());
  };
  std::vector<int> order(num_devices);
  std::iota(order.begin(), order.end(), 0);
  const FusedFrame reference = fuse(order);
  ASSERT_EQ(reference.bodies.size(), 1u);
  int num_averaged = 0;
  for (const FusedJoint& joint : reference.bodies[0].joints)
    num_averaged += std::popcount(joint.contributing_devices) > 1;
  EXPECT_GT(num_averaged, 0);

  while (std::next_permutation(order.begin(), order.end())) {
    const FusedFrame permuted = fuse(order);
    ASSERT_EQ(permuted.bodies.size(), 1u);
    for (int j = 0; j < kNumJoints; ++j) {
      const FusedJoint& a = reference.bodies[0].joints[j];
      const FusedJoint& b = permuted.bodies[0].joints[j];
      EXPECT_EQ(a.confidence, b.confidence);
      EXPECT_LT((a.position_mm - b.position_mm).norm(), 1e-3f) << "joint " << j;
      EXPECT_LT((a.orientation.coeffs() - b.orientation.coeffs()).norm(), 1e-5f) << "joint " << j;
      // Provenance follows the devices: bit i of the permuted mask is device order[i].
      for (int i = 0; i < num_devices; ++i) EXPECT_EQ(b.Contributed(i), a.Contributed(order[i]));
    }
  }
}

}  // namespace
}  // namespace kinmocap
