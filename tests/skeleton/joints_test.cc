#include "kinmocap/skeleton/joints.h"

#include <gtest/gtest.h>
#include <set>

namespace kinmocap {
namespace {

TEST(Joints, NamesMatchSdkEnumOrder) {
  EXPECT_EQ(JointName(JointId::kPelvis), "PELVIS");
  EXPECT_EQ(JointName(JointId::kSpineNavel), "SPINE_NAVEL");
  EXPECT_EQ(JointName(JointId::kThumbLeft), "THUMB_LEFT");
  EXPECT_EQ(JointName(JointId::kHandtipRight), "HANDTIP_RIGHT");
  EXPECT_EQ(JointName(JointId::kFootRight), "FOOT_RIGHT");
  EXPECT_EQ(JointName(JointId::kEarRight), "EAR_RIGHT");
  EXPECT_EQ(Index(JointId::kEarRight), 31);
  EXPECT_EQ(Index(JointId::kHead), 26);
}

TEST(Joints, NameRoundTripAndDocsSpelling) {
  for (JointId j : AllJoints()) EXPECT_EQ(JointFromName(JointName(j)), j);
  EXPECT_EQ(JointFromName("SPINE_NAVAL"), JointId::kSpineNavel);
  EXPECT_FALSE(JointFromName("pelvis").has_value());
  EXPECT_FALSE(JointFromName("").has_value());
}

TEST(Joints, ParentsFormATreeRootedAtPelvis) {
  EXPECT_FALSE(JointParent(JointId::kPelvis).has_value());
  for (JointId j : AllJoints()) {
    if (j == JointId::kPelvis) continue;
    // Walking up always reaches the pelvis within 32 steps and parents have lower indices.
    JointId current = j;
    int steps = 0;
    while (JointParent(current)) {
      ASSERT_LT(Index(*JointParent(current)), Index(current));
      current = *JointParent(current);
      ASSERT_LT(++steps, kNumJoints);
    }
    EXPECT_EQ(current, JointId::kPelvis);
  }
  EXPECT_EQ(JointParent(JointId::kThumbLeft), JointId::kWristLeft);
  EXPECT_EQ(JointParent(JointId::kThumbRight), JointId::kWristRight);
  EXPECT_EQ(JointParent(JointId::kHead), JointId::kNeck);
  EXPECT_EQ(JointParent(JointId::kEarLeft), JointId::kHead);
  EXPECT_EQ(JointParent(JointId::kClavicleRight), JointId::kSpineChest);
  EXPECT_EQ(Bones().size(), 31u);
}

TEST(Joints, MirrorIsAnInvolutionWithThirteenPairs) {
  int pairs = 0;
  const std::set<int> centre = {0, 1, 2, 3, 26, 27};
  for (JointId j : AllJoints()) {
    EXPECT_EQ(JointMirror(JointMirror(j)), j);
    EXPECT_EQ(IsCentreLine(j), centre.count(Index(j)) == 1) << JointName(j);
    if (Index(JointMirror(j)) > Index(j)) ++pairs;
  }
  EXPECT_EQ(pairs, 13);
  EXPECT_EQ(JointMirror(JointId::kShoulderLeft), JointId::kShoulderRight);
  EXPECT_EQ(JointMirror(JointId::kFootLeft), JointId::kFootRight);
  EXPECT_EQ(JointMirror(JointId::kEyeLeft), JointId::kEyeRight);
  EXPECT_EQ(JointMirror(JointId::kEarLeft), JointId::kEarRight);
}

TEST(Confidence, OrderedLevels) {
  EXPECT_LT(Confidence::kNone, Confidence::kLow);
  EXPECT_LT(Confidence::kLow, Confidence::kMedium);
  EXPECT_LT(Confidence::kMedium, Confidence::kHigh);
  EXPECT_EQ(static_cast<int>(Confidence::kMedium), 2);
  EXPECT_EQ(ConfidenceFromInt(1), Confidence::kLow);
  EXPECT_FALSE(ConfidenceFromInt(4).has_value());
  EXPECT_FALSE(ConfidenceFromInt(-1).has_value());
  EXPECT_EQ(ConfidenceName(Confidence::kHigh), "HIGH");
}

}  // namespace
}  // namespace kinmocap
