#include "kinmocap/io/bvh_reader.h"

#include "kinmocap/sim/body_model.h"
#include "kinmocap/sim/motion.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <string>

namespace kinmocap {
namespace {

using testing::HasSubstr;

const std::filesystem::path kBvhDir = std::filesystem::path(KINMOCAP_TEST_DATA_DIR) / "cmu-bvh-131";

constexpr const char* kSmallBvh = R"(HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 2 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: .5
1 2 3 0 0 0 0 0 0
1.5 2 3 90 0 0 0 +10 0
)";

TEST(BvhReaderTest, Nominal) {
  const StatusOr<BvhMotion> motion = ParseBvh(kSmallBvh, "small.bvh");
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  ASSERT_EQ(motion->joints.size(), 2u);
  EXPECT_EQ(motion->joints[1].name, "Spine");
  EXPECT_EQ(motion->joints[1].parent, 0);
  EXPECT_EQ(motion->joints[1].first_channel, 6);
  EXPECT_EQ(
      motion->joints[1].channels,
      (std::vector<BvhChannel>{BvhChannel::kZrotation, BvhChannel::kXrotation, BvhChannel::kYrotation}));
  ASSERT_TRUE(motion->joints[1].end_site.has_value());
  EXPECT_TRUE(motion->joints[1].end_site->isApprox(Eigen::Vector3d(0, 1, 0)));
  EXPECT_EQ(motion->num_channels, 9);
  EXPECT_EQ(motion->num_frames(), 2);
  EXPECT_DOUBLE_EQ(motion->frame_time_s, 0.5);
  EXPECT_DOUBLE_EQ(motion->Value(1, 0), 1.5);
  EXPECT_DOUBLE_EQ(motion->Value(1, 7), 10.0);
  const std::vector<BvhJointPose> poses = BvhForwardKinematics(*motion, 1);
  EXPECT_TRUE(poses[1].position.isApprox(Eigen::Vector3d(1.5 - 2, 2, 3)));  // Rz(90°)·(0, 2, 0) = (-2, 0, 0)
}

TEST(BvhReaderTest, ReadsTheThreeCmuTakes) {
  const std::pair<const char*, int> takes[] = {
      {"131_01.bvh", 994}, {"131_02.bvh", 1247}, {"131_03.bvh", 1102}};
  for (const auto& [name, frames] : takes) {
    const StatusOr<BvhMotion> motion = ReadBvhFile(kBvhDir / name);
    ASSERT_TRUE(motion.ok()) << motion.status().ToString();
    EXPECT_EQ(motion->num_frames(), frames) << name;
    EXPECT_EQ(motion->joints.size(), 31u) << name;
    EXPECT_EQ(motion->num_channels, 6 + 30 * 3) << name;
    EXPECT_NEAR(motion->frame_time_s, 1.0 / 120.0, 1e-6) << name;
    EXPECT_EQ(motion->joints[0].name, "Hips");
    for (const std::string& required : RequiredCmuBvhJoints()) {
      EXPECT_GE(motion->FindJoint(required), 0) << name << " " << required;
    }
    // Arms use Z X Y rotation order, the rest Z Y X.
    const BvhJoint& shoulder = motion->joints[motion->FindJoint("LeftShoulder")];
    EXPECT_EQ(shoulder.channels[1], BvhChannel::kXrotation);
    const BvhJoint& knee = motion->joints[motion->FindJoint("LeftKnee")];
    EXPECT_EQ(knee.channels[1], BvhChannel::kYrotation);
    EXPECT_TRUE(knee.offset.isApprox(Eigen::Vector3d(2.49329, -6.85026, 0.0), 1e-9) ||
                name != std::string("131_01.bvh"));
  }
  const StatusOr<BvhMotion> first = ReadBvhFile(kBvhDir / "131_01.bvh");
  ASSERT_TRUE(first.ok());
  EXPECT_DOUBLE_EQ(first->Value(0, 0), 5.2300);
  EXPECT_DOUBLE_EQ(first->Value(0, 1), 16.9002);
}

TEST(BvhReaderTest, CmuWalkMapsToAPlausibleAzureSkeleton) {
  const StatusOr<BvhMotion> motion = ReadBvhFile(kBvhDir / "131_02.bvh");
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  BvhMappingOptions mapping;
  const StatusOr<AzureJointTrack> track = MapBvhToAzure(*motion, mapping);
  ASSERT_TRUE(track.ok()) << track.status().ToString();
  ASSERT_EQ(track->frames.size(), 1247u);
  // CMU units: thigh 7.29 units x 56.444 mm.
  const JointPositions& f0 = track->frames[0];
  auto bone = [&](const JointPositions& j, JointId a, JointId b) {
    return (j[Index(a)] - j[Index(b)]).norm();
  };
  EXPECT_NEAR(bone(f0, JointId::kHipLeft, JointId::kKneeLeft), 7.2898 * 56.444, 1.0);
  EXPECT_GT(track->stature_mm, 1300.0);
  EXPECT_LT(track->stature_mm, 1900.0);
  // Z up: the head is above the pelvis, the pelvis above the knees, the standing ankle on the floor.
  std::vector<double> lower_ankle;
  for (const JointPositions& j : track->frames) {
    EXPECT_GT(j[Index(JointId::kHead)].z(), j[Index(JointId::kPelvis)].z() + 300.0);
    EXPECT_GT(j[Index(JointId::kPelvis)].z(), j[Index(JointId::kKneeLeft)].z());
    lower_ankle.push_back(std::min(j[Index(JointId::kAnkleLeft)].z(), j[Index(JointId::kAnkleRight)].z()));
    EXPECT_GT(std::min(j[Index(JointId::kFootLeft)].z(), j[Index(JointId::kFootRight)].z()), -100.0);
    // Derived joints sit at plausible distances (k4abt medians: wrist-hand 103, hand-tip 116, thumb 142).
    EXPECT_NEAR(bone(j, JointId::kWristLeft, JointId::kHandLeft), 100.0 * track->stature_mm / 1750.0, 1.0);
    EXPECT_GT(bone(j, JointId::kWristRight, JointId::kThumbRight), 80.0);
    EXPECT_LT(bone(j, JointId::kHead, JointId::kNose), 250.0);
  }
  // The recorded floor (CMU: BVH y = 0) is kept: standing ankles ~95 mm, toe tips near the floor.
  std::sort(lower_ankle.begin(), lower_ankle.end());
  EXPECT_NEAR(lower_ankle[lower_ankle.size() / 10], track->ankle_height_mm, 1e-6);
  EXPECT_NEAR(track->ankle_height_mm, 90.0, 20.0);
  EXPECT_NEAR(track->frames[600][Index(JointId::kPelvis)].z(), 954.0, 100.0);
  // Re-placing the floor moves the whole clip vertically.
  BvhMappingOptions lowered = mapping;
  lowered.ankle_height_mm = 60.0;
  const StatusOr<AzureJointTrack> moved = MapBvhToAzure(*motion, lowered);
  ASSERT_TRUE(moved.ok());
  EXPECT_NEAR(moved->ankle_height_mm, 60.0, 1e-9);
  EXPECT_NEAR(moved->frames[5][Index(JointId::kHead)].z() - track->frames[5][Index(JointId::kHead)].z(),
              60.0 - track->ankle_height_mm,
              1e-6);
  // A (slow) walk: the pelvis travels, and the subject faces where it walks (left/right not mirrored).
  const Eigen::Vector3d start = track->frames[300][Index(JointId::kPelvis)];
  const Eigen::Vector3d end = track->frames[900][Index(JointId::kPelvis)];
  Eigen::Vector3d travel = end - start;
  travel.z() = 0.0;
  EXPECT_GT(travel.norm(), 1000.0);
  const Eigen::Vector3d facing = FacingDirection(track->frames[600]);
  EXPECT_GT(facing.dot(travel.normalized()), 0.8);
  // The nose is in front of the head, in the facing direction.
  const Eigen::Vector3d nose =
      track->frames[600][Index(JointId::kNose)] - track->frames[600][Index(JointId::kHead)];
  EXPECT_GT(nose.dot(facing), 50.0);
}

TEST(BvhReaderTest, ResamplesTo30FpsByInterpolation) {
  const StatusOr<BvhMotion> motion = ReadBvhFile(kBvhDir / "131_03.bvh");
  ASSERT_TRUE(motion.ok());
  const StatusOr<AzureJointTrack> track = MapBvhToAzure(*motion, BvhMappingOptions{});
  ASSERT_TRUE(track.ok());
  // 30 fps sample k = BVH frame 4k exactly; between frames the mean of the neighbours.
  // ("Frame Time: .0083333": the file's rate, ~1/120 s, is used as written.)
  const double frame_time = track->frame_time_s;
  for (int k : {0, 10, 100, 250}) {
    const JointPositions joints = track->JointsAt(4 * k * frame_time);
    EXPECT_LT((joints[Index(JointId::kWristLeft)] - track->frames[4 * k][Index(JointId::kWristLeft)]).norm(),
              1e-6);
  }
  const JointPositions half = track->JointsAt(100.5 * frame_time);
  const Eigen::Vector3d mean = 0.5 * (track->frames[100][Index(JointId::kAnkleRight)] +
                                      track->frames[101][Index(JointId::kAnkleRight)]);
  EXPECT_LT((half[Index(JointId::kAnkleRight)] - mean).norm(), 1e-6);
  // Scaling to a stature.
  BvhMappingOptions scaled;
  scaled.scale_to_height_mm = 1800.0;
  const StatusOr<AzureJointTrack> tall = MapBvhToAzure(*motion, scaled);
  ASSERT_TRUE(tall.ok());
  EXPECT_NEAR(tall->stature_mm, 1800.0, 1e-6);
  // A person driven by the clip.
  PersonOptions person;
  person.motion.type = MotionType::kBvh;
  person.motion.bvh.clip = std::make_shared<const BvhMotion>(*motion);
  const PersonMotion moving(person);
  EXPECT_NEAR(moving.body().stature_mm(), track->stature_mm, 1e-6);
  EXPECT_LT((moving.JointsAt(1.0)[0] - track->JointsAt(1.0)[0]).norm(), 1e-9);
}

struct BadBvh {
  const char* text;
  const char* expected;  // substring of the error
};

TEST(BvhReaderTest, ErrorsNameTheLine) {
  const BadBvh cases[] = {
      {"HIERARCHY\nROOT Hips\n{\n  CHANNELS 3 Xrotation Yrotation Zrotation\n}\n",
       "bad.bvh:4: expected OFFSET, got 'CHANNELS'"},
      {"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 2 Xrotation Wrotation\n}\n",
       "bad.bvh:5: unknown channel 'Wrotation'"},
      {"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 x 0\n}\n", "bad.bvh:4: OFFSET: expected a number, got 'x'"},
      {"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 7 Xrotation\n}\n",
       "bad.bvh:5: CHANNELS: expected a count 0..6"},
      {"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 2\nFrame Time: "
       "0.1\n1\n",
       "bad.bvh:8: Frames: 2 declared but 1 frame lines found"},
      {"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 2 Xrotation Yrotation\n}\nMOTION\nFrames: "
       "2\nFrame "
       "Time: 0.1\n1 2\n3\n",
       "bad.bvh:11: frame 2 has 1 values, expected 2"},
      {"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: "
       "0.1\nnan\n",
       "bad.bvh:10: frame 1: expected a number, got 'nan'"},
      {"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n}\nMOTION\nFrames: 1\nFrame Time: 0\n\n",
       "bad.bvh:8: Frame Time"},
      {"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n", "bad.bvh:5: unexpected end of file, expected '}'"},
      {"MOTION\n", "bad.bvh:1: expected HIERARCHY, got 'MOTION'"},
      {"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  FOO\n}\n",
       "bad.bvh:5: expected CHANNELS, JOINT, End Site or '}'"},
  };
  for (const BadBvh& c : cases) {
    const StatusOr<BvhMotion> motion = ParseBvh(c.text, "bad.bvh");
    ASSERT_FALSE(motion.ok()) << c.text;
    EXPECT_EQ(motion.status().code(), StatusCode::kInvalidArgument);
    EXPECT_THAT(motion.status().message(), HasSubstr(c.expected)) << c.text;
  }
  // Without a name the message starts with the line.
  EXPECT_THAT(ParseBvh("MOTION").status().message(), testing::StartsWith("line 1: "));
}

TEST(BvhReaderTest, TruncatedRealFileFails) {
  const std::filesystem::path path = kBvhDir / "131_01.bvh";
  const StatusOr<BvhMotion> whole = ReadBvhFile(path);
  ASSERT_TRUE(whole.ok());
  std::ifstream in(path, std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  text.resize(text.size() - 1000);  // cuts into the last frame lines
  const StatusOr<BvhMotion> cut = ParseBvh(text, "cut.bvh");
  ASSERT_FALSE(cut.ok());
  EXPECT_THAT(cut.status().message(), testing::MatchesRegex("cut\\.bvh:[0-9]+: .*"));
  const StatusOr<BvhMotion> missing = ReadBvhFile(kBvhDir / "no_such.bvh");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace kinmocap
