#include "kinmocap/eval/quality.h"

#include "kinmocap/io/k4abt_csv_reader.h"

#include <cmath>
#include <filesystem>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <random>

namespace kinmocap {
namespace {

using ::testing::HasSubstr;

constexpr std::int64_t kPeriodUs = 33333;

// A left/right-asymmetric skeleton with distinct joints, all MEDIUM (device depth frame, mm).
Body BaseBody() {
  Body body;
  body.id = 1;
  for (int j = 0; j < kNumJoints; ++j) {
    body.joints[j].position_mm = Eigen::Vector3f(static_cast<float>((37 * j) % 200) - 100.0f,
                                                 static_cast<float>((23 * j) % 150) - 75.0f,
                                                 2000.0f + 3.0f * j);
    body.joints[j].confidence = Confidence::kMedium;
  }
  return body;
}

DeviceStream StreamOf(const std::vector<Body>& bodies) {
  DeviceStream stream;
  for (std::size_t k = 0; k < bodies.size(); ++k) {
    BodyFrame& frame = stream.frames.emplace_back();
    frame.device_timestamp = std::chrono::microseconds(1'000'000 + static_cast<std::int64_t>(k) * kPeriodUs);
    frame.bodies.push_back(bodies[k]);
  }
  return stream;
}

std::vector<FusedFrame> FusedOf(const DeviceStream& stream) {
  std::vector<FusedFrame> frames;
  for (const BodyFrame& frame : stream.frames) {
    FusedFrame& fused = frames.emplace_back();
    fused.timestamp = frame.device_timestamp;
    for (const Body& body : frame.bodies) {
      FusedBody& out = fused.bodies.emplace_back();
      for (int j = 0; j < kNumJoints; ++j) {
        out.joints[j].position_mm = body.joints[j].position_mm;
        out.joints[j].confidence = body.joints[j].confidence;
      }
    }
  }
  return frames;
}

// Sets pairing frame k of every stream.
std::vector<SyncedSet> IdentitySets(std::size_t n, int num_devices) {
  std::vector<SyncedSet> sets(n);
  for (std::size_t k = 0; k < n; ++k) {
    sets[k].timestamp = std::chrono::microseconds(static_cast<std::int64_t>(k) * kPeriodUs);
    sets[k].frame_index.assign(num_devices, k);
  }
  return sets;
}

const Rigid3d kCommonFromDevice1(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitY())),
                                 Eigen::Vector3d(-1200.0, 50.0, 900.0));

// Device 1 sees the same body; in the common frame its joints sit `error` away from device 0's.
Body SeenByDevice1(const Body& body_in_common, const Eigen::Vector3d& error) {
  Body out = body_in_common;
  for (Joint& joint : out.joints) {
    joint.position_mm =
        (kCommonFromDevice1.Inverse() * (joint.position_mm.cast<double>() + error)).cast<float>();
  }
  return out;
}

TEST(CalibrationResidual, KnownOffsetOnHeldOutSets) {
  std::vector<Body> bodies0;
  std::vector<Body> bodies1;
  for (int k = 0; k < 50; ++k) {
    Body body = BaseBody();
    for (Joint& joint : body.joints) joint.position_mm += Eigen::Vector3f(2.0f * k, 0.0f, -k);
    bodies0.push_back(body);
    Body seen = SeenByDevice1(body, Eigen::Vector3d(3.0, 4.0, 0.0));  // 5 mm everywhere
    seen.joint(JointId::kElbowLeft).confidence = Confidence::kLow;    // never counted
    bodies1.push_back(seen);
  }
  const std::vector<DeviceStream> streams = {StreamOf(bodies0), StreamOf(bodies1)};
  std::vector<SyncedSet> sets = IdentitySets(50, 2);
  sets[3].frame_index[1].reset();  // device 1 dropped a frame
  std::vector<std::size_t> held_out;
  for (std::size_t s = 1; s < 50; s += 2) held_out.push_back(s);  // 25 sets, set 3 among them
  const CalibrationResidualReport report = CalibrationResidual(
      streams, sets, {Rigid3d::Identity(), kCommonFromDevice1}, held_out, QualityOptions{});
  EXPECT_EQ(report.sets_evaluated, 25);
  const DeviceResidual& residual = report.devices[1];
  EXPECT_EQ(residual.sets_used, 24);
  EXPECT_EQ(residual.overall.samples, 24 * 31);
  EXPECT_NEAR(residual.overall.rms_mm, 5.0, 1e-3);
  EXPECT_NEAR(residual.overall.median_mm, 5.0, 1e-3);
  EXPECT_NEAR(residual.overall.max_mm, 5.0, 1e-3);
  EXPECT_EQ(residual.per_joint[Index(JointId::kElbowLeft)].samples, 0);
  EXPECT_EQ(residual.per_joint[Index(JointId::kHead)].samples, 24);
  EXPECT_NEAR(residual.per_joint[Index(JointId::kHead)].mean_mm, 5.0, 1e-3);
  EXPECT_EQ(report.devices[0].overall.samples, 0);
  // A wrong calibration shows: 10 mm more translation -> residual |(3, 4, 0) + (10, 0, 0)|.
  const Rigid3d wrong(kCommonFromDevice1.rotation,
                      kCommonFromDevice1.translation_mm + Eigen::Vector3d(10, 0, 0));
  const CalibrationResidualReport worse =
      CalibrationResidual(streams, sets, {Rigid3d::Identity(), wrong}, held_out, QualityOptions{});
  EXPECT_NEAR(worse.devices[1].overall.rms_mm, std::hypot(13.0, 4.0), 1e-3);
}

TEST(CalibrationResidual, MirrorSwappedViewsAreScoredSwappedOnRequest) {
  std::vector<Body> bodies0;
  std::vector<Body> bodies1;
  for (int k = 0; k < 40; ++k) {
    const Body body = BaseBody();
    bodies0.push_back(body);
    Body seen = SeenByDevice1(body, Eigen::Vector3d(0.0, 0.0, 2.0));
    if (k % 4 == 0) seen = MirrorSwapBody(seen);  // the tracker swapped left and right
    bodies1.push_back(seen);
  }
  const std::vector<DeviceStream> streams = {StreamOf(bodies0), StreamOf(bodies1)};
  const std::vector<SyncedSet> sets = IdentitySets(40, 2);
  QualityOptions options;
  const CalibrationResidualReport plain =
      CalibrationResidual(streams, sets, {Rigid3d(), kCommonFromDevice1}, {}, options);
  EXPECT_GT(plain.devices[1].overall.max_mm, 50.0);
  EXPECT_EQ(plain.devices[1].sets_mirror_swapped, 0);
  options.allow_mirror_swap = true;
  const CalibrationResidualReport swapped =
      CalibrationResidual(streams, sets, {Rigid3d(), kCommonFromDevice1}, {}, options);
  EXPECT_EQ(swapped.devices[1].sets_mirror_swapped, 10);
  EXPECT_NEAR(swapped.devices[1].overall.max_mm, 2.0, 1e-3);
}

TEST(CalibrationResidual, Preconditions) {
  const std::vector<DeviceStream> streams = {StreamOf({BaseBody()}), StreamOf({BaseBody()})};
  const std::vector<SyncedSet> sets = IdentitySets(1, 2);
  EXPECT_THROW(CalibrationResidual(streams, sets, {Rigid3d()}, {}, QualityOptions{}), std::invalid_argument);
  EXPECT_THROW(CalibrationResidual(streams, sets, {Rigid3d(), Rigid3d()}, {5}, QualityOptions{}),
               std::invalid_argument);
  QualityOptions bad;
  bad.min_confidence = Confidence::kNone;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = QualityOptions{};
  bad.still_half_window_frames = 1;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
}

TEST(BoneLengthVariation, RigidMotionHasNoVariationAndScalingIsMeasured) {
  std::vector<Body> rigid;
  std::vector<Body> scaled;
  for (int k = 0; k < 60; ++k) {
    const Rigid3d pose(Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * k, Eigen::Vector3d(1, 2, 3).normalized())),
                       Eigen::Vector3d(5.0 * k, -3.0 * k, 10.0));
    rigid.push_back(TransformBody(pose, BaseBody()));
    // Every bone alternately 0.9 and 1.1 times its length: CV exactly 0.1.
    Body body = BaseBody();
    const Eigen::Vector3f pelvis = body.joint(JointId::kPelvis).position_mm;
    const float s = k % 2 == 0 ? 0.9f : 1.1f;
    for (Joint& joint : body.joints) joint.position_mm = pelvis + s * (joint.position_mm - pelvis);
    scaled.push_back(body);
  }
  rigid[7].joint(JointId::kKneeLeft).confidence = Confidence::kLow;  // drops two bones' samples
  const BoneLengthReport r = MeasureBoneLengthVariation(StreamOf(rigid), QualityOptions{});
  EXPECT_EQ(r.bones_used, 31);
  EXPECT_LT(r.mean_cv, 1e-5);
  for (const BoneLengthStats& bone : r.bones) {
    const bool touches_knee = bone.bone.parent == JointId::kKneeLeft || bone.bone.child == JointId::kKneeLeft;
    EXPECT_EQ(bone.samples, touches_knee ? 59 : 60);
    const double expected =
        (BaseBody().joint(bone.bone.parent).position_mm - BaseBody().joint(bone.bone.child).position_mm)
            .norm();
    EXPECT_NEAR(bone.mean_mm, expected, 1e-3);
  }
  const BoneLengthReport s = MeasureBoneLengthVariation(StreamOf(scaled), QualityOptions{});
  EXPECT_NEAR(s.mean_cv, 0.1, 1e-5);
  EXPECT_NEAR(s.median_cv, 0.1, 1e-5);
  // The fused-stream overload gives the same answer.
  EXPECT_NEAR(MeasureBoneLengthVariation(FusedOf(StreamOf(scaled)), QualityOptions{}).mean_cv, 0.1, 1e-5);
  // Too few samples: bones not counted.
  QualityOptions options;
  options.min_bone_samples = 61;
  EXPECT_EQ(MeasureBoneLengthVariation(StreamOf(scaled), options).bones_used, 0);
}

TEST(ConfidenceFractions, CountsLevelsOverFramesWithABody) {
  std::vector<Body> bodies(10, BaseBody());
  for (int k = 0; k < 10; ++k) {
    for (int j = 0; j < k; ++j)
      bodies[k].joints[j].confidence = (j % 2) ? Confidence::kLow : Confidence::kNone;
  }
  DeviceStream stream = StreamOf(bodies);
  stream.frames[9].bodies.clear();  // a frame without a body
  const ConfidenceStats stats = ConfidenceFractions(stream, QualityOptions{});
  EXPECT_EQ(stats.frames, 10);
  EXPECT_EQ(stats.frames_with_body, 9);
  EXPECT_EQ(stats.joints, 9 * 32);
  // Frames 0..8 demote k joints each: 36 in all, 20 NONE (even j) and 16 LOW.
  EXPECT_EQ(stats.joints_by_confidence[static_cast<int>(Confidence::kNone)], 20);
  EXPECT_EQ(stats.joints_by_confidence[static_cast<int>(Confidence::kLow)], 16);
  EXPECT_EQ(stats.joints_by_confidence[static_cast<int>(Confidence::kMedium)], 9 * 32 - 36);
  EXPECT_DOUBLE_EQ(stats.fraction_medium, (9.0 * 32 - 36) / (9.0 * 32));
  const ConfidenceStats fused = ConfidenceFractions(FusedOf(stream), QualityOptions{});
  EXPECT_EQ(fused.joints_by_confidence, stats.joints_by_confidence);
}

TEST(Jitter, WhiteNoiseOnAStillBody) {
  constexpr double kSigma = 2.0;
  std::mt19937 rng(11);
  std::normal_distribution<float> noise(0.0f, static_cast<float>(kSigma));
  std::vector<Body> bodies;
  for (int k = 0; k < 1500; ++k) {
    Body body = BaseBody();
    for (Joint& joint : body.joints) joint.position_mm += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
    bodies.push_back(body);
  }
  const JitterStats stats = Jitter(StreamOf(bodies), QualityOptions{});
  // E|second difference| = sqrt(6) sigma E[chi_3] = sqrt(6) * 2 sqrt(2 / pi) sigma.
  const double expected = std::sqrt(6.0) * 2.0 * std::sqrt(2.0 / M_PI) * kSigma;
  EXPECT_EQ(stats.candidates, (1500 - 14) * 32);
  EXPECT_GT(stats.still_fraction, 0.999);
  EXPECT_NEAR(stats.mean_mm_per_frame2, expected, 0.01 * expected);
  EXPECT_NEAR(
      Jitter(FusedOf(StreamOf(bodies)), QualityOptions{}).mean_mm_per_frame2, stats.mean_mm_per_frame2, 1e-9);
}

TEST(Jitter, ConstantAccelerationNearRestIsMeasuredExactly) {
  // x = 0.5 t^2 (t in frames, -30..30): acceleration 1 mm/frame^2, speed |t| mm/frame.
  std::vector<Body> bodies;
  for (int t = -30; t <= 30; ++t) {
    Body body = BaseBody();
    for (Joint& joint : body.joints) joint.position_mm.x() += 0.5f * static_cast<float>(t * t);
    bodies.push_back(body);
  }
  QualityOptions options;
  options.still_max_speed_mm_per_frame = 3.5;  // frames t = -3..3 count as nearly still
  const JitterStats stats = Jitter(StreamOf(bodies), options);
  EXPECT_EQ(stats.candidates, (61 - 14) * 32);
  EXPECT_EQ(stats.samples, 7 * 32);
  EXPECT_NEAR(stats.mean_mm_per_frame2, 1.0, 1e-3);
  // A stricter acceleration limit excludes them all.
  options.still_max_acceleration_mm_per_frame2 = 0.5;
  EXPECT_EQ(Jitter(StreamOf(bodies), options).samples, 0);
}

TEST(Jitter, FastMovementAndGapsAreExcluded) {
  std::vector<Body> bodies;
  for (int k = 0; k < 300; ++k) {
    Body body = BaseBody();
    const float swing = 200.0f * static_cast<float>(std::sin(2 * M_PI * k / 30.0));
    for (Joint& joint : body.joints) joint.position_mm.y() += swing;
    bodies.push_back(body);
  }
  const JitterStats moving = Jitter(StreamOf(bodies), QualityOptions{});
  EXPECT_GT(moving.candidates, 0);
  EXPECT_EQ(moving.samples, 0);
  EXPECT_EQ(moving.mean_mm_per_frame2, 0.0);
  // A still stream with a 5-frame hole: windows across the hole are skipped.
  DeviceStream still = StreamOf(std::vector<Body>(100, BaseBody()));
  still.frames.erase(still.frames.begin() + 50, still.frames.begin() + 55);
  const JitterStats gapped = Jitter(still, QualityOptions{});
  EXPECT_EQ(gapped.candidates, ((50 - 14) + (45 - 14)) * 32);
  EXPECT_EQ(gapped.mean_mm_per_frame2, 0.0);
  EXPECT_EQ(gapped.samples, gapped.candidates);
}

// ---- the real recording ----

const DeviceStream& RealStream() {
  static const DeviceStream* stream = [] {
    StatusOr<DeviceStream> s = ReadK4abtCsv(std::filesystem::path(KINMOCAP_TEST_DATA_DIR) /
                                            "pymocapviewer-azure-vicon" / "azure_positions.csv");
    if (!s.ok()) throw std::runtime_error(s.status().ToString());
    return new DeviceStream(std::move(*s));
  }();
  return *stream;
}

TEST(QualityOnRealCsv, SingleDeviceFigures) {
  const StreamQuality quality = EvaluateStreamQuality(RealStream(), QualityOptions{});
  EXPECT_EQ(quality.confidence.frames_with_body, 1105);
  EXPECT_EQ(quality.confidence.joints_by_confidence[2], 33530);
  EXPECT_EQ(quality.confidence.joints_by_confidence[1], 1298);
  EXPECT_EQ(quality.confidence.joints_by_confidence[0], 532);
  EXPECT_DOUBLE_EQ(quality.confidence.fraction_medium, 33530.0 / 35360.0);
  EXPECT_EQ(quality.bones.bones_used, 31);
  EXPECT_GT(quality.bones.mean_cv, 0.0);
  EXPECT_LT(quality.bones.median_cv, 0.1);
  EXPECT_GT(quality.jitter.samples, 1000);
  EXPECT_GT(quality.jitter.mean_mm_per_frame2, 0.1);
  EXPECT_LT(quality.jitter.mean_mm_per_frame2, 20.0);
  std::printf(
      "[ real CSV ] MEDIUM fraction %.4f; bone CV mean %.4f median %.4f (%d bones); jitter mean %.3f "
      "median %.3f mm/frame^2 over %lld still joint samples (%.1f %% of %lld)\n",
      quality.confidence.fraction_medium,
      quality.bones.mean_cv,
      quality.bones.median_cv,
      quality.bones.bones_used,
      quality.jitter.mean_mm_per_frame2,
      quality.jitter.median_mm_per_frame2,
      static_cast<long long>(quality.jitter.samples),
      100.0 * quality.jitter.still_fraction,
      static_cast<long long>(quality.jitter.candidates));
  for (const BoneLengthStats& bone : quality.bones.bones) {
    std::printf("[ real CSV ] bone %s-%s: %lld samples, mean %.1f mm, std %.2f mm, CV %.4f\n",
                std::string(JointName(bone.bone.parent)).c_str(),
                std::string(JointName(bone.bone.child)).c_str(),
                static_cast<long long>(bone.samples),
                bone.mean_mm,
                bone.std_mm,
                bone.cv);
  }
}

TEST(QualityOnRealCsv, ResidualOfANoisedRigidCopy) {
  // A "second camera": the real stream moved rigidly and noised with sigma = 5 mm per coordinate.
  // With the exact transform the residual RMS is sqrt(3) sigma.
  constexpr double kSigma = 5.0;
  std::mt19937 rng(21);
  std::normal_distribution<float> noise(0.0f, static_cast<float>(kSigma));
  DeviceStream copy = RealStream();
  for (BodyFrame& frame : copy.frames) {
    for (Body& body : frame.bodies) {
      body = TransformBody(kCommonFromDevice1.Inverse(), body);
      for (Joint& joint : body.joints)
        joint.position_mm += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
    }
  }
  const std::vector<DeviceStream> streams = {RealStream(), copy};
  const std::vector<SyncedSet> sets = IdentitySets(RealStream().frames.size(), 2);
  std::vector<std::size_t> held_out;
  for (std::size_t s = 0; s < sets.size(); s += 3) held_out.push_back(s);
  const std::vector<FusedFrame> fused = FusedOf(RealStream());
  const QualityReport report = EvaluateQuality(
      streams, sets, {Rigid3d::Identity(), kCommonFromDevice1}, held_out, &fused, QualityOptions{});
  const DeviceResidual& residual = report.residual.devices[1];
  EXPECT_EQ(residual.sets_used, static_cast<int>(held_out.size()));
  EXPECT_NEAR(residual.overall.rms_mm, std::sqrt(3.0) * kSigma, 0.03 * std::sqrt(3.0) * kSigma);
  ASSERT_TRUE(report.fused.has_value());
  EXPECT_DOUBLE_EQ(report.fused->confidence.fraction_medium, report.devices[0].confidence.fraction_medium);
  EXPECT_NEAR(report.fused->jitter.mean_mm_per_frame2, report.devices[0].jitter.mean_mm_per_frame2, 1e-9);
  // The noise shows in the copy's bone lengths and jitter.
  EXPECT_GT(report.devices[1].bones.mean_cv, report.devices[0].bones.mean_cv);
  EXPECT_GT(report.devices[1].jitter.mean_mm_per_frame2, report.devices[0].jitter.mean_mm_per_frame2);
  const std::vector<std::string> lines = FormatQualityReport(report);
  ASSERT_EQ(lines.size(), 5u);
  EXPECT_THAT(lines[0], HasSubstr("calibration residual device 1 vs device 0: RMS 8."));
  // Isotropic noise of kSigma per axis: every joint's median distance is that of a chi(3) variable,
  // 1.538 kSigma, so every group's median of those is too (within the sampling error of ~1000 sets).
  const std::string prefix = "  median residual by joint group (mm): torso ";
  ASSERT_THAT(lines[1], ::testing::StartsWith(prefix));
  EXPECT_NEAR(std::stod(lines[1].substr(prefix.size())), 1.538 * kSigma, 0.1 * kSigma);
  EXPECT_THAT(lines[1], HasSubstr(", feet "));
  EXPECT_THAT(lines[4], ::testing::StartsWith("fused: MEDIUM 94.8 %"));
  for (const std::string& line : lines) std::printf("[ real CSV ] %s\n", line.c_str());
}

}  // namespace
}  // namespace kinmocap
