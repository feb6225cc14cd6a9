#include "kinmocap/camera/stream_sanitizer.h"

#include "kinmocap/fusion/robust_fusion.h"
#include "kinmocap/sim/motion.h"
#include "kinmocap/sim/rig.h"

#include <cmath>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <limits>
#include <set>

namespace kinmocap {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// `num_frames` frames 33333 us apart from 400011 us, each with bodies 1 and 2, every joint MEDIUM at a
// plausible position.
DeviceStream MakeStream(int num_frames) {
  DeviceStream stream;
  stream.info.serial = "000123";
  for (int f = 0; f < num_frames; ++f) {
    BodyFrame& frame = stream.frames.emplace_back();
    frame.device_timestamp = std::chrono::microseconds(400011 + 33333LL * (f - 12));
    for (std::uint32_t id : {1u, 2u}) {
      Body& body = frame.bodies.emplace_back();
      body.id = id;
      for (int j = 0; j < kNumJoints; ++j) {
        body.joints[j].position_mm = Eigen::Vector3f(10.0f * j, -200.0f + id, 2500.0f + f);
        body.joints[j].confidence = Confidence::kMedium;
      }
    }
  }
  return stream;
}

const Joint& JointOf(const DeviceStream& stream, int frame, int body, JointId joint) {
  return stream.frames[frame].bodies[body].joints[Index(joint)];
}

TEST(StreamSanitizerTest, CleanStreamIsUntouched) {
  DeviceStream stream = MakeStream(30);
  const DeviceStream copy = stream;
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&stream, {});
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->total_dropped(), 0);
  EXPECT_TRUE(report->warnings.empty());
  ASSERT_EQ(stream.frames.size(), copy.frames.size());
  for (std::size_t f = 0; f < stream.frames.size(); ++f) {
    ASSERT_EQ(stream.frames[f].bodies.size(), 2u);
    for (int b = 0; b < 2; ++b) {
      for (int j = 0; j < kNumJoints; ++j) {
        const Joint& a = stream.frames[f].bodies[b].joints[j];
        const Joint& e = copy.frames[f].bodies[b].joints[j];
        EXPECT_EQ(a.position_mm, e.position_mm);
        EXPECT_EQ(a.confidence, e.confidence);
        EXPECT_EQ(a.orientation.coeffs(), e.orientation.coeffs());
      }
    }
  }
}

TEST(StreamSanitizerTest, JointAt3e38BecomesNoneAndIsCounted) {
  DeviceStream stream = MakeStream(30);
  stream.frames[12].bodies[0].joints[Index(JointId::kWristLeft)].position_mm.y() = 3e38f;
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&stream, {});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->positions_dropped, 1);
  EXPECT_EQ(report->total_dropped(), 1);
  EXPECT_THAT(
      report->warnings,
      ElementsAre("positions non-finite or beyond ±100 m: 1 joint sample dropped (first: frame 12 at 400011 "
                  "us, body 1, WRIST_LEFT)"));
  const Joint& joint = JointOf(stream, 12, 0, JointId::kWristLeft);
  EXPECT_EQ(joint.confidence, Confidence::kNone);
  EXPECT_EQ(joint.position_mm, Eigen::Vector3f::Zero());
  // Everything else is kept: the same frames, bodies and the other joints MEDIUM.
  EXPECT_EQ(stream.frames.size(), 30u);
  EXPECT_EQ(stream.frames[12].bodies.size(), 2u);
  EXPECT_EQ(JointOf(stream, 12, 0, JointId::kWristRight).confidence, Confidence::kMedium);
  EXPECT_EQ(JointOf(stream, 12, 1, JointId::kWristLeft).confidence, Confidence::kMedium);
}

TEST(StreamSanitizerTest, PositionLimitIsPerAxisAt100Metres) {
  DeviceStream stream = MakeStream(3);
  stream.frames[0].bodies[0].joints[0].position_mm = Eigen::Vector3f(0, 0, 1e5f);  // exactly 100 m: kept
  stream.frames[0].bodies[0].joints[1].position_mm = Eigen::Vector3f(-100001.0f, 0, 0);  // beyond
  stream.frames[1].bodies[1].joints[2].position_mm.z() = kNaN;
  stream.frames[2].bodies[1].joints[3].position_mm.x() = std::numeric_limits<float>::infinity();
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&stream, {});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->positions_dropped, 3);
  EXPECT_THAT(report->warnings.at(0), HasSubstr(": 3 joint samples dropped (first: frame 0 at "));
  EXPECT_THAT(report->warnings.at(0), HasSubstr("body 1, SPINE_NAVEL)"));
  EXPECT_EQ(stream.frames[0].bodies[0].joints[0].confidence, Confidence::kMedium);
  EXPECT_EQ(stream.frames[0].bodies[0].joints[1].confidence, Confidence::kNone);
  EXPECT_EQ(stream.frames[1].bodies[1].joints[2].confidence, Confidence::kNone);
  EXPECT_EQ(stream.frames[2].bodies[1].joints[3].confidence, Confidence::kNone);
  EXPECT_TRUE(stream.frames[1].bodies[1].joints[2].position_mm.allFinite());
}

TEST(StreamSanitizerTest, ZeroOrNonFiniteQuaternionMakesTheJointNone) {
  DeviceStream stream = MakeStream(5);
  stream.frames[2].bodies[1].joints[Index(JointId::kHead)].orientation = Eigen::Quaternionf(0, 0, 0, 0);
  stream.frames[3].bodies[0].joints[0].orientation = Eigen::Quaternionf(kNaN, 0, 0, 0);
  stream.frames[4].bodies[0].joints[1].orientation = Eigen::Quaternionf(0.5f, 0.5f, 0.5f, 0.4f);  // norm 0.95
  // Within 1e-3 of unit norm: normalised, kept.
  stream.frames[4].bodies[0].joints[2].orientation = Eigen::Quaternionf(1.0008f, 0, 0, 0);
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&stream, {});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->orientations_dropped, 3);
  EXPECT_EQ(report->orientations_normalised, 1);
  EXPECT_EQ(report->positions_dropped, 0);
  ASSERT_EQ(report->warnings.size(), 1u);
  EXPECT_THAT(report->warnings[0], HasSubstr("orientations not a unit quaternion"));
  EXPECT_THAT(report->warnings[0], HasSubstr("3 joint samples dropped (first: frame 2 at "));
  EXPECT_THAT(report->warnings[0], HasSubstr("body 2, HEAD)"));
  const Joint& head = JointOf(stream, 2, 1, JointId::kHead);
  EXPECT_EQ(head.confidence, Confidence::kNone);
  EXPECT_EQ(head.orientation.coeffs(), Eigen::Quaternionf::Identity().coeffs());
  EXPECT_EQ(stream.frames[4].bodies[0].joints[1].confidence, Confidence::kNone);
  EXPECT_EQ(stream.frames[4].bodies[0].joints[2].confidence, Confidence::kMedium);
  EXPECT_NEAR(stream.frames[4].bodies[0].joints[2].orientation.norm(), 1.0f, 1e-6f);
}

TEST(StreamSanitizerTest, DuplicateBodyIdSkipsTheLaterBody) {
  DeviceStream stream = MakeStream(20);
  stream.frames[7].bodies[1].id = 1;  // two bodies with id 1
  stream.frames[7].bodies[1].joints[0].position_mm.x() = 777.0f;
  stream.frames[9].bodies[0].id = kInvalidBodyId;  // bodies without an id may repeat
  stream.frames[9].bodies[1].id = kInvalidBodyId;
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&stream, {});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->duplicate_bodies_dropped, 1);
  EXPECT_THAT(report->warnings,
              ElementsAre(HasSubstr("duplicate body ids in a frame: 1 body skipped (first: frame 7 "
                                    "at ")));
  ASSERT_EQ(stream.frames[7].bodies.size(), 1u);
  EXPECT_EQ(stream.frames[7].bodies[0].id, 1u);
  EXPECT_NE(stream.frames[7].bodies[0].joints[0].position_mm.x(), 777.0f);  // the earlier body stays
  EXPECT_EQ(stream.frames[9].bodies.size(), 2u);
}

TEST(StreamSanitizerTest, BackwardsAndEqualTimestampsSkipFrames) {
  DeviceStream stream = MakeStream(10);
  const auto t = [&](int f) { return stream.frames[f].device_timestamp; };
  std::swap(stream.frames[3].device_timestamp, stream.frames[4].device_timestamp);  // 4 goes backwards
  stream.frames[7].device_timestamp = t(6);                                         // 7 repeats 6
  const auto kept_first = t(3), repeated = t(6);
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&stream, {});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->frames_dropped, 2);
  ASSERT_EQ(report->warnings.size(), 1u);
  EXPECT_THAT(report->warnings[0],
              HasSubstr("device timestamps not increasing: 2 frames skipped (first: frame 4 at "));
  ASSERT_EQ(stream.frames.size(), 8u);
  for (std::size_t f = 1; f < stream.frames.size(); ++f) {
    EXPECT_GT(stream.frames[f].device_timestamp, stream.frames[f - 1].device_timestamp) << f;
  }
  EXPECT_EQ(stream.frames[3].device_timestamp, kept_first);  // the frame that jumped ahead is kept
  EXPECT_EQ(stream.frames[5].device_timestamp, repeated);    // the first of two equal ones is kept
}

TEST(StreamSanitizerTest, OneFarFutureTimestampCostsOneFrame) {
  DeviceStream stream = MakeStream(100);
  stream.frames[10].device_timestamp = std::chrono::microseconds(4'000'000'000'000);
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&stream, {});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->frames_dropped, 1);
  EXPECT_EQ(stream.frames.size(), 99u);
  EXPECT_THAT(report->warnings.at(0), HasSubstr("(first: frame 10 at 4000000000000 us, after "));
}

TEST(StreamSanitizerTest, KeepStrictlyIncreasing) {
  EXPECT_TRUE(KeepStrictlyIncreasing({}).empty());
  EXPECT_EQ(KeepStrictlyIncreasing({5}), std::vector<bool>({true}));
  EXPECT_EQ(KeepStrictlyIncreasing({0, 2, 1, 3}), std::vector<bool>({true, true, false, true}));
  EXPECT_EQ(KeepStrictlyIncreasing({0, 5, 5, 6}), std::vector<bool>({true, true, false, true}));
  EXPECT_EQ(KeepStrictlyIncreasing({0, 1, 100, 3, 4}), std::vector<bool>({true, true, false, true, true}));
  EXPECT_EQ(KeepStrictlyIncreasing({3, 3, 3}), std::vector<bool>({true, false, false}));
  // A clock reset: the longer run survives.
  EXPECT_EQ(KeepStrictlyIncreasing({10, 11, 1, 2, 3}), std::vector<bool>({false, false, true, true, true}));
}

TEST(StreamSanitizerTest, StrictIsAnErrorAndLeavesTheStreamUnchanged) {
  DeviceStream stream = MakeStream(20);
  stream.frames[12].bodies[0].joints[Index(JointId::kWristLeft)].position_mm.x() = 3e38f;
  stream.frames[15].bodies[1].joints[0].orientation = Eigen::Quaternionf(0, 0, 0, 0);
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&stream, SanitizeOptions{.strict = true});
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(
      report.status().message(),
      HasSubstr("impossible samples (strict): positions non-finite or beyond ±100 m: 1 joint sample dropped "
                "(first: frame 12 at 400011 us, body 1, WRIST_LEFT); orientations not a unit quaternion"));
  EXPECT_EQ(JointOf(stream, 12, 0, JointId::kWristLeft).position_mm.x(), 3e38f);
  EXPECT_EQ(JointOf(stream, 12, 0, JointId::kWristLeft).confidence, Confidence::kMedium);
  // A clean stream passes strict.
  DeviceStream clean = MakeStream(5);
  EXPECT_TRUE(SanitizeDeviceStream(&clean, SanitizeOptions{.strict = true}).ok());
}

// The reproduction of issue 11: one joint at 3e38 in a device's stream made a phantom person (a
// second fused body whose PELVIS was MEDIUM with a non-finite position). Sanitized, the take fuses
// into exactly one person and nothing confident is non-finite.
struct FusionOutcome {
  std::set<std::uint32_t> person_ids;
  int confident_non_finite = 0;
};

// Two devices 2.5 m from a standing person, at azimuths 0 and 90 degrees (world = master colour frame).
Rigid3d WorldFromDevice(int d) {
  const double a = d * M_PI / 2.0;
  return LookAtPose(Eigen::Vector3d(2500 * std::cos(a), 2500 * std::sin(a), 1200.0),
                    Eigen::Vector3d(0, 0, 1000));
}

std::vector<DeviceStream> StandingPersonTake(int num_frames) {
  PersonOptions person;
  person.motion.sway_mm = 0.0;
  const JointPositions truth = PersonMotion(person).JointsAt(0.0);
  Body in_world;
  in_world.id = 1;
  for (int j = 0; j < kNumJoints; ++j) {
    in_world.joints[j].position_mm = truth[j].cast<float>();
    in_world.joints[j].confidence = Confidence::kMedium;
  }
  std::vector<DeviceStream> streams(2);
  for (int d = 0; d < 2; ++d) {
    streams[d].info.serial = "D" + std::to_string(d);
    for (int f = 0; f < num_frames; ++f) {
      BodyFrame& frame = streams[d].frames.emplace_back();
      frame.device_index = d;
      frame.device_timestamp = std::chrono::microseconds(1'000'000 + 33333LL * f);
      frame.bodies.push_back(TransformBody(WorldFromDevice(d).Inverse(), in_world));
    }
  }
  return streams;
}

FusionOutcome FuseTake(const std::vector<DeviceStream>& streams) {
  std::vector<DeviceGeometry> devices(2);
  for (int d = 0; d < 2; ++d) devices[d].master_color_from_device_depth = WorldFromDevice(d);
  RobustFuser fuser(devices);
  FusionOutcome outcome;
  for (std::size_t f = 0; f < streams[0].frames.size(); ++f) {
    const FusedFrame fused =
        fuser.Fuse({&streams[0].frames[f], &streams[1].frames[f]}, streams[0].frames[f].device_timestamp);
    for (const FusedBody& body : fused.bodies) {
      outcome.person_ids.insert(body.person_id);
      for (const FusedJoint& joint : body.joints) {
        if (joint.confidence != Confidence::kNone && !joint.position_mm.allFinite())
          ++outcome.confident_non_finite;
      }
    }
  }
  return outcome;
}

TEST(StreamSanitizerTest, JointAt3e38MakesNoPhantomPerson) {
  std::vector<DeviceStream> clean = StandingPersonTake(30);
  ASSERT_EQ(FuseTake(clean).person_ids.size(), 1u);  // the set-up fuses into one person

  std::vector<DeviceStream> take = clean;
  take[1].frames[12].bodies[0].joints[Index(JointId::kPelvis)].position_mm.y() = 3e38f;
  const FusionOutcome raw = FuseTake(take);
  // Unsanitized the bad joint poisons the fusion (what issue 11 measured): a phantom or a confident NaN.
  EXPECT_TRUE(raw.person_ids.size() > 1 || raw.confident_non_finite > 0)
      << raw.person_ids.size() << " persons, " << raw.confident_non_finite << " confident non-finite joints";

  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&take[1], {});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->positions_dropped, 1);
  EXPECT_THAT(report->warnings.at(0), HasSubstr("(first: frame 12 at 1399996 us, body 1, PELVIS)"));
  const FusionOutcome sanitized = FuseTake(take);
  EXPECT_EQ(sanitized.person_ids.size(), 1u);
  EXPECT_EQ(sanitized.confident_non_finite, 0);
}

}  // namespace
}  // namespace kinmocap
