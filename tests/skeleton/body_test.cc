#include "kinmocap/skeleton/body.h"

#include <gtest/gtest.h>

namespace kinmocap {
namespace {

Body MakeBody() {
  Body body;
  body.id = 3;
  for (JointId j : AllJoints()) {
    body.joint(j).position_mm = Eigen::Vector3f(float(Index(j)), 10.0f * Index(j), 2000.0f);
    body.joint(j).confidence = (Index(j) % 3 == 0) ? Confidence::kLow : Confidence::kMedium;
  }
  return body;
}

TEST(Body, MirrorSwapExchangesPartnersAndIsAnInvolution) {
  const Body body = MakeBody();
  const Body swapped = MirrorSwapBody(body);
  EXPECT_EQ(swapped.joint(JointId::kHandLeft).position_mm, body.joint(JointId::kHandRight).position_mm);
  EXPECT_EQ(swapped.joint(JointId::kHandLeft).confidence, body.joint(JointId::kHandRight).confidence);
  EXPECT_EQ(swapped.joint(JointId::kPelvis).position_mm, body.joint(JointId::kPelvis).position_mm);
  const Body back = MirrorSwapBody(swapped);
  for (JointId j : AllJoints()) EXPECT_EQ(back.joint(j).position_mm, body.joint(j).position_mm);
}

TEST(Body, TransformMovesPositionsAndRotatesOrientations) {
  const Body body = MakeBody();
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()));
  const Rigid3d target_from_source(rotation, Eigen::Vector3d(0, 0, 1000));
  const Body moved = TransformBody(target_from_source, body);
  for (JointId j : AllJoints()) {
    const Eigen::Vector3d expected = target_from_source * body.joint(j).position_mm.cast<double>();
    EXPECT_LT((moved.joint(j).position_mm.cast<double>() - expected).norm(), 1e-3);
    EXPECT_NEAR(moved.joint(j).orientation.angularDistance(rotation.cast<float>()), 0.0, 1e-5);
    EXPECT_EQ(moved.joint(j).confidence, body.joint(j).confidence);
  }
  EXPECT_EQ(moved.id, 3u);
}

TEST(Body, CountAtLeast) {
  const Body body = MakeBody();
  EXPECT_EQ(body.CountAtLeast(Confidence::kNone), 32);
  EXPECT_EQ(body.CountAtLeast(Confidence::kMedium), 32 - 11);
  EXPECT_EQ(body.CountAtLeast(Confidence::kHigh), 0);
}

}  // namespace
}  // namespace kinmocap
