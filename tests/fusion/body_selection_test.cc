#include "kinmocap/fusion/body_selection.h"

#include <gtest/gtest.h>

namespace kinmocap {
namespace {

// A body whose joints sit around `pelvis_mm`; the first `num_confident` joints are MEDIUM, the rest NONE.
Body MakeBody(std::uint32_t id, const Eigen::Vector3f& pelvis_mm, int num_confident = kNumJoints) {
  Body body;
  body.id = id;
  for (int j = 0; j < kNumJoints; ++j) {
    body.joints[j].position_mm = pelvis_mm + Eigen::Vector3f(10.0f * j, -20.0f * j, 5.0f * j);
    body.joints[j].confidence = j < num_confident ? Confidence::kMedium : Confidence::kNone;
  }
  return body;
}

TEST(BodyAnchor, PelvisWhenConfidentElseMeanOfConfidentJoints) {
  Body body = MakeBody(1, Eigen::Vector3f(100, 200, 3000));
  EXPECT_EQ(*BodyAnchor(body, Confidence::kLow), Eigen::Vector3f(100, 200, 3000));

  body.joint(JointId::kPelvis).confidence = Confidence::kNone;
  for (int j = 3; j < kNumJoints; ++j) body.joints[j].confidence = Confidence::kNone;
  // Joints 1 and 2 remain: (110, 180, 3005) and (120, 160, 3010).
  const Eigen::Vector3f anchor = *BodyAnchor(body, Confidence::kLow);
  EXPECT_NEAR(anchor.x(), 115.0f, 1e-3f);
  EXPECT_NEAR(anchor.y(), 170.0f, 1e-3f);
  EXPECT_NEAR(anchor.z(), 3007.5f, 1e-3f);

  body.joints[1].confidence = Confidence::kLow;
  body.joints[2].confidence = Confidence::kLow;
  EXPECT_FALSE(BodyAnchor(body, Confidence::kMedium).has_value());
}

TEST(SelectMostConfidentBody, MostJointsWinsTiesGoToLowestId) {
  std::vector<Body> bodies = {MakeBody(7, Eigen::Vector3f(0, 0, 2000), 20),
                              MakeBody(3, Eigen::Vector3f(500, 0, 2000), 20),
                              MakeBody(1, Eigen::Vector3f(900, 0, 2000), 12)};
  EXPECT_EQ(SelectMostConfidentBody(bodies, Confidence::kLow), 1u);  // id 3 beats id 7 on the tie
  bodies[0] = MakeBody(7, Eigen::Vector3f(0, 0, 2000), 21);
  EXPECT_EQ(SelectMostConfidentBody(bodies, Confidence::kLow), 0u);
  EXPECT_FALSE(SelectMostConfidentBody({}, Confidence::kLow).has_value());
  EXPECT_FALSE(
      SelectMostConfidentBody({MakeBody(1, Eigen::Vector3f::Zero(), 0)}, Confidence::kLow).has_value());
}

TEST(SelectNearestBody, UsesTheTransformedAnchor) {
  // In the device frame body 0 is nearer the reference coordinates; after the transform body 1 is.
  const Rigid3d master_color_from_device(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-1000, 0, 0));
  const std::vector<Body> bodies = {MakeBody(0, Eigen::Vector3f(0, 0, 2000)),
                                    MakeBody(1, Eigen::Vector3f(1000, 0, 2000))};
  const Eigen::Vector3f reference(0, 0, 2000);
  EXPECT_EQ(SelectNearestBody(bodies, master_color_from_device, reference, Confidence::kLow), 1u);
  EXPECT_EQ(SelectNearestBody(bodies, Rigid3d::Identity(), reference, Confidence::kLow), 0u);
}

TEST(SelectNearestBody, EqualDistanceGoesToLowestIdAndBodiesWithoutAnchorAreSkipped) {
  const std::vector<Body> bodies = {MakeBody(9, Eigen::Vector3f(100, 0, 2000)),
                                    MakeBody(4, Eigen::Vector3f(-100, 0, 2000)),
                                    MakeBody(0, Eigen::Vector3f(0, 0, 2000), 0)};
  EXPECT_EQ(SelectNearestBody(bodies, Rigid3d::Identity(), Eigen::Vector3f(0, 0, 2000), Confidence::kLow),
            1u);
}

TEST(SelectOneBodyPerDevice, MasterGivesTheReference) {
  BodyFrame master, sub1, sub2;
  master.bodies = {MakeBody(2, Eigen::Vector3f(0, 0, 2000), 10),
                   MakeBody(5, Eigen::Vector3f(800, 0, 2500), 30)};
  // Sub 1 sees the same two people 1 m further along its x axis.
  sub1.bodies = {MakeBody(0, Eigen::Vector3f(1000, 0, 2000)), MakeBody(1, Eigen::Vector3f(1800, 0, 2500))};
  sub2.bodies = {};
  const std::vector<Rigid3d> transforms = {
      Rigid3d::Identity(),
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-1000, 0, 0)),
      Rigid3d::Identity()};
  const BodySelection selection =
      SelectOneBodyPerDevice({&master, &sub1, &sub2}, transforms, Confidence::kLow);
  EXPECT_EQ(selection.reference_device, 0);
  ASSERT_EQ(selection.num_devices(), 3);
  EXPECT_EQ(selection.body_index[0], 1u);  // 30 confident joints beat 10
  EXPECT_EQ(selection.body_index[1], 1u);  // the same person as seen by sub 1
  EXPECT_FALSE(selection.body_index[2].has_value());
  EXPECT_EQ(selection.NumSelected(), 2);
}

TEST(SelectOneBodyPerDevice, MissingOrEmptyMasterFallsBackToFirstPresentDevice) {
  BodyFrame empty_master, sub1, sub2;
  sub1.bodies = {MakeBody(0, Eigen::Vector3f(0, 0, 2000), 5), MakeBody(1, Eigen::Vector3f(900, 0, 2000), 25)};
  sub2.bodies = {MakeBody(0, Eigen::Vector3f(0, 0, 2000)), MakeBody(1, Eigen::Vector3f(880, 0, 2000), 3)};
  const std::vector<Rigid3d> transforms(3, Rigid3d::Identity());
  for (const BodyFrame* master : std::vector<const BodyFrame*>{nullptr, &empty_master}) {
    const BodySelection selection =
        SelectOneBodyPerDevice({master, &sub1, &sub2}, transforms, Confidence::kLow);
    EXPECT_EQ(selection.reference_device, 1);
    EXPECT_FALSE(selection.body_index[0].has_value());
    EXPECT_EQ(selection.body_index[1], 1u);
    EXPECT_EQ(selection.body_index[2], 1u);  // nearest, although it has fewer joints
  }
}

TEST(SelectOneBodyPerDevice, NoUsableBodyAnywhere) {
  BodyFrame a, b;
  b.bodies = {MakeBody(0, Eigen::Vector3f::Zero(), 0)};
  const BodySelection selection =
      SelectOneBodyPerDevice({&a, &b, nullptr}, std::vector<Rigid3d>(3), Confidence::kLow);
  EXPECT_EQ(selection.reference_device, -1);
  EXPECT_EQ(selection.NumSelected(), 0);
}

TEST(SelectOneBodyPerDevice, SizeMismatchThrows) {
  BodyFrame a;
  EXPECT_THROW(SelectOneBodyPerDevice({&a, &a}, std::vector<Rigid3d>(1), Confidence::kLow),
               std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
