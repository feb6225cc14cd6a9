#include "kinmocap/sync/clock_offset.h"

#include "kinmocap/io/k4abt_csv_reader.h"
#include "kinmocap/sync/synchronizer.h"

#include <cmath>
#include <filesystem>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <random>

namespace kinmocap {
namespace {

using ::testing::HasSubstr;

constexpr std::int64_t kPeriodUs = 33333;

// The real squat recording (1,105 frames, 30 fps), as the master.
const DeviceStream& RealMaster() {
  static const DeviceStream* stream = [] {
    StatusOr<DeviceStream> s = ReadK4abtCsv(std::filesystem::path(KINMOCAP_TEST_DATA_DIR) /
                                            "pymocapviewer-azure-vicon" / "azure_positions.csv");
    if (!s.ok()) throw std::runtime_error(s.status().ToString());
    s->info.role = DeviceRole::kMaster;
    s->info.serial = "master";
    return new DeviceStream(std::move(*s));
  }();
  return *stream;
}

// The master's body at master time t (µs), linearly interpolated between the bracketing frames
// (confidence: the lower of the two); nullopt outside the recording.
std::optional<Body> BodyAt(const DeviceStream& stream, double t_us) {
  const std::vector<BodyFrame>& frames = stream.frames;
  if (frames.empty() || t_us < static_cast<double>(frames.front().device_timestamp.count()) ||
      t_us > static_cast<double>(frames.back().device_timestamp.count())) {
    return std::nullopt;
  }
  std::size_t k = 0;
  while (k + 1 < frames.size() && static_cast<double>(frames[k + 1].device_timestamp.count()) <= t_us) ++k;
  if (k + 1 == frames.size()) return frames[k].bodies[0];
  const double t0 = static_cast<double>(frames[k].device_timestamp.count());
  const double t1 = static_cast<double>(frames[k + 1].device_timestamp.count());
  const float w = static_cast<float>((t_us - t0) / (t1 - t0));
  const Body& a = frames[k].bodies[0];
  const Body& b = frames[k + 1].bodies[0];
  Body out = a;
  for (int j = 0; j < kNumJoints; ++j) {
    out.joints[j].position_mm = (1 - w) * a.joints[j].position_mm + w * b.joints[j].position_mm;
    out.joints[j].confidence = std::min(a.joints[j].confidence, b.joints[j].confidence);
  }
  return out;
}

struct SubordinateSpec {
  std::int64_t clock_offset_us = 0;  // subordinate clock - master clock
  double phase_us = 0;               // capture instants = master instants + phase
  double noise_mm = 8.0;             // per coordinate
  double drop_fraction = 0.05;
  int trim_front = 60;
  int trim_back = 40;
  double timestamp_jitter_us = 0;        // uniform +-
  double clock_rate_ppm = 0;             // clock runs fast by this
  std::int64_t configured_delay_us = 0;  // in the file's timestamps and in DeviceInfo
  std::uint32_t seed = 1;
};

// A "second camera" from the real CSV: rigidly moved into another pose, noised, sampled at shifted
// instants and stamped with a clock that is `clock_offset_us` ahead.
DeviceStream MakeSubordinate(const DeviceStream& master, const SubordinateSpec& spec) {
  std::mt19937 rng(spec.seed);
  std::normal_distribution<float> noise(0.0f, static_cast<float>(spec.noise_mm));
  std::uniform_real_distribution<double> jitter(-spec.timestamp_jitter_us, spec.timestamp_jitter_us);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Rigid3d sub_from_master(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.9, Eigen::Vector3d(0.1, 1.0, 0.2).normalized())),
      Eigen::Vector3d(1500.0, -200.0, 800.0));
  DeviceStream sub;
  sub.info.serial = "sub";
  sub.info.role = DeviceRole::kSubordinate;
  sub.info.subordinate_delay_off_master_us = spec.configured_delay_us;
  sub.info.fps = 30.0;
  const int n = static_cast<int>(master.frames.size());
  const double t_first = static_cast<double>(master.frames.front().device_timestamp.count());
  for (int k = spec.trim_front; k < n - spec.trim_back; ++k) {
    if (unit(rng) < spec.drop_fraction) continue;
    const double instant = static_cast<double>(master.frames[k].device_timestamp.count()) + spec.phase_us;
    const std::optional<Body> body = BodyAt(master, instant);
    if (!body) continue;
    BodyFrame& frame = sub.frames.emplace_back();
    const double clock = instant + (instant - t_first) * spec.clock_rate_ppm * 1e-6;
    frame.device_timestamp = std::chrono::microseconds(std::llround(
        clock + static_cast<double>(spec.clock_offset_us + spec.configured_delay_us) + jitter(rng)));
    Body moved = TransformBody(sub_from_master, *body);
    for (Joint& joint : moved.joints)
      joint.position_mm += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
    frame.bodies.push_back(moved);
  }
  return sub;
}

double WrappedError(std::int64_t estimate, std::int64_t truth, double period) {
  double e = std::fmod(static_cast<double>(estimate - truth), period);
  if (e > period / 2) e -= period;
  if (e < -period / 2) e += period;
  return e;
}

// ---- 1. constant offsets from timestamps ----

TEST(ConstantClockOffset, DetectsSubFrameOffsetAndTheSynchronizerUsesIt) {
  SubordinateSpec spec;
  spec.clock_offset_us = 517;
  spec.timestamp_jitter_us = 3;
  spec.configured_delay_us = 160;  // a known delay is already removed by the aligned times
  const std::vector<DeviceStream> streams = {RealMaster(), MakeSubordinate(RealMaster(), spec)};
  const ConstantOffsetSummary summary = DetectConstantClockOffsets(streams, ConstantOffsetOptions{});
  EXPECT_EQ(summary.reference_device, 0);
  ASSERT_EQ(summary.devices.size(), 2u);
  EXPECT_EQ(summary.devices[0].outcome, ConstantOffsetOutcome::kReference);
  const DeviceConstantOffset& sub = summary.devices[1];
  EXPECT_EQ(sub.outcome, ConstantOffsetOutcome::kConstantOffset);
  EXPECT_NEAR(static_cast<double>(sub.median_offset_us), 517.0, 2.0);
  EXPECT_LT(sub.spread_us, 5.0);
  EXPECT_NEAR(sub.drift_ppm, 0.0, 1.0);
  EXPECT_EQ(summary.clock_offset_us[1], sub.median_offset_us);
  EXPECT_FALSE(summary.motion_sync_recommended);
  ASSERT_EQ(summary.report.size(), 1u);
  EXPECT_THAT(summary.report[0], HasSubstr("device 1 (sub): constant clock offset +517 us"));

  // Without the offset a 100 µs tolerance pairs nothing; with it, every subordinate frame.
  SyncOptions sync;
  const SyncResult before = Synchronize(streams, sync);
  EXPECT_EQ(before.report.sets_with_all_devices, 0);
  sync.clock_offset_us = summary.clock_offset_us;
  const SyncResult after = Synchronize(streams, sync);
  EXPECT_EQ(after.report.sets_with_all_devices, static_cast<int>(streams[1].frames.size()));
}

TEST(ConstantClockOffset, OffsetNearHalfAFrameIsNotSplit) {
  SubordinateSpec spec;
  spec.clock_offset_us = 16600;  // ~P/2: jitter puts some nearest frames on either side
  spec.timestamp_jitter_us = 80;
  const std::vector<DeviceStream> streams = {RealMaster(), MakeSubordinate(RealMaster(), spec)};
  ConstantOffsetOptions options;
  options.max_spread_us = 80;
  const ConstantOffsetSummary summary = DetectConstantClockOffsets(streams, options);
  EXPECT_EQ(summary.devices[1].outcome, ConstantOffsetOutcome::kConstantOffset);
  EXPECT_LT(std::abs(WrappedError(summary.devices[1].median_offset_us, 16600, kPeriodUs)), 15.0);
  EXPECT_LT(summary.devices[1].spread_us, 70.0);  // uniform +-80 µs: sigma 46 µs; a split would give ~16 ms
}

TEST(ConstantClockOffset, AlignedStreamsNeedNoCorrection) {
  SubordinateSpec spec;
  spec.clock_offset_us = 20;
  spec.timestamp_jitter_us = 5;
  const std::vector<DeviceStream> streams = {RealMaster(), MakeSubordinate(RealMaster(), spec)};
  const ConstantOffsetSummary summary = DetectConstantClockOffsets(streams, ConstantOffsetOptions{});
  EXPECT_EQ(summary.devices[1].outcome, ConstantOffsetOutcome::kAligned);
  EXPECT_EQ(summary.clock_offset_us[1], 0);
  EXPECT_NEAR(static_cast<double>(summary.devices[1].median_offset_us), 20.0, 3.0);
}

TEST(ConstantClockOffset, DriftingClocksAreNotConstant) {
  SubordinateSpec spec;
  spec.clock_offset_us = 1000;
  spec.clock_rate_ppm = 200;  // +6.9 ms over the recording
  const std::vector<DeviceStream> streams = {RealMaster(), MakeSubordinate(RealMaster(), spec)};
  const ConstantOffsetSummary summary = DetectConstantClockOffsets(streams, ConstantOffsetOptions{});
  EXPECT_EQ(summary.devices[1].outcome, ConstantOffsetOutcome::kNotConstant);
  EXPECT_NEAR(summary.devices[1].drift_ppm, 200.0, 5.0);
  EXPECT_EQ(summary.clock_offset_us[1], 0);
  EXPECT_TRUE(summary.motion_sync_recommended);
  EXPECT_THAT(summary.report[0], HasSubstr("use motion-based sync"));
}

TEST(ConstantClockOffset, SeparateClockBasesDoNotOverlap) {
  SubordinateSpec spec;
  spec.clock_offset_us = 100'000'000;  // the subordinate was powered on 100 s earlier
  const std::vector<DeviceStream> streams = {MakeSubordinate(RealMaster(), spec), RealMaster()};
  const ConstantOffsetSummary summary = DetectConstantClockOffsets(streams, ConstantOffsetOptions{});
  EXPECT_EQ(summary.reference_device, 1);  // chosen by role, as the synchronizer does
  EXPECT_EQ(summary.devices[0].outcome, ConstantOffsetOutcome::kNoOverlap);
  EXPECT_EQ(summary.devices[0].pairs, 0);
  EXPECT_TRUE(summary.motion_sync_recommended);
}

TEST(ConstantClockOffset, OptionsAndEdgeCases) {
  ConstantOffsetOptions options;
  options.max_spread_us = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = ConstantOffsetOptions{};
  options.min_overlap_fraction = 1.5;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  EXPECT_TRUE(DetectConstantClockOffsets({}, ConstantOffsetOptions{}).devices.empty());
  std::vector<DeviceStream> streams = {RealMaster(), DeviceStream{}};
  const ConstantOffsetSummary summary = DetectConstantClockOffsets(streams, ConstantOffsetOptions{});
  EXPECT_EQ(summary.devices[1].outcome, ConstantOffsetOutcome::kNoOverlap);
  streams[1].info.fps = 0;
  EXPECT_THROW(DetectConstantClockOffsets(streams, ConstantOffsetOptions{}), std::invalid_argument);
}

// ---- 2. offsets from the motion ----

class MotionClockOffset : public ::testing::TestWithParam<MotionSignal> {};

TEST_P(MotionClockOffset, RecoversALargeOffsetFromTheRealRecording) {
  SubordinateSpec spec;
  spec.clock_offset_us = 1'234'567;
  spec.phase_us = 11'000;  // the second camera captures 11 ms after the master
  const DeviceStream sub = MakeSubordinate(RealMaster(), spec);
  MotionOffsetOptions options;
  options.signal = GetParam();
  const MotionOffsetEstimate estimate = EstimateMotionOffset(RealMaster(), sub, options);
  SCOPED_TRACE(::testing::PrintToString(estimate.warnings));
  EXPECT_TRUE(estimate.confident);
  EXPECT_LE(std::abs(estimate.coarse_offset_us - spec.clock_offset_us), kPeriodUs);
  EXPECT_LT(std::abs(estimate.offset_us - spec.clock_offset_us), 5000) << estimate.offset_us;
  EXPECT_GT(estimate.peak_correlation, 0.8);
  EXPECT_GE(estimate.margin, options.min_peak_margin);
  EXPECT_GT(estimate.overlap_samples, 500);
  std::printf(
      "[ real CSV, %s ] offset 1234567 us: coarse %lld, refined %lld us (error %+lld us), peak %.3f, "
      "second %.3f at %+lld us, margin %.3f, %d offsets tested\n",
      std::string(MotionSignalName(GetParam())).c_str(),
      static_cast<long long>(estimate.coarse_offset_us),
      static_cast<long long>(estimate.offset_us),
      static_cast<long long>(estimate.offset_us - spec.clock_offset_us),
      estimate.peak_correlation,
      estimate.second_peak_correlation.value_or(-9),
      static_cast<long long>(estimate.second_peak_offset_us),
      estimate.margin,
      estimate.offsets_tested);
}

TEST_P(MotionClockOffset, RecoversASubFrameOffset) {
  SubordinateSpec spec;
  spec.clock_offset_us = 517;
  spec.seed = 2;
  const DeviceStream sub = MakeSubordinate(RealMaster(), spec);
  MotionOffsetOptions options;
  options.signal = GetParam();
  const MotionOffsetEstimate estimate = EstimateMotionOffset(RealMaster(), sub, options);
  EXPECT_TRUE(estimate.confident) << ::testing::PrintToString(estimate.warnings);
  EXPECT_LT(std::abs(estimate.offset_us - 517), 5000) << estimate.offset_us;
  std::printf("[ real CSV, %s ] offset 517 us: refined %lld us, peak %.3f, margin %.3f\n",
              std::string(MotionSignalName(GetParam())).c_str(),
              static_cast<long long>(estimate.offset_us),
              estimate.peak_correlation,
              estimate.margin);
}

INSTANTIATE_TEST_SUITE_P(Signals,
                         MotionClockOffset,
                         ::testing::Values(MotionSignal::kJointDistances, MotionSignal::kJointSpeed),
                         [](const auto& param_info) {
                           return std::string(MotionSignalName(param_info.param));
                         });

TEST(MotionClockOffsetSession, ThreeDevicesThenSynchronize) {
  SubordinateSpec a;
  a.clock_offset_us = 1'234'567;
  a.phase_us = 0;
  SubordinateSpec b;
  b.clock_offset_us = -2'500'000;
  b.phase_us = 4'000;
  b.seed = 3;
  std::vector<DeviceStream> streams = {
      MakeSubordinate(RealMaster(), a), RealMaster(), MakeSubordinate(RealMaster(), b)};
  streams[2].info.serial = "sub2";
  const MotionOffsetSummary summary = EstimateMotionClockOffsets(streams, MotionOffsetOptions{});
  EXPECT_EQ(summary.reference_device, 1);
  EXPECT_TRUE(summary.all_confident) << ::testing::PrintToString(summary.warnings);
  EXPECT_EQ(summary.clock_offset_us[1], 0);
  EXPECT_LT(std::abs(summary.clock_offset_us[0] - a.clock_offset_us), 5000);
  EXPECT_LT(std::abs(summary.clock_offset_us[2] - b.clock_offset_us), 5000);
  ASSERT_EQ(summary.report.size(), 2u);
  EXPECT_THAT(summary.report[0], HasSubstr("device 0 (sub): motion-based clock offset +1.23"));
  EXPECT_THAT(summary.report[1], HasSubstr("device 2 (sub2): motion-based clock offset -2."));
  // Clocks without a shared base also capture at unrelated instants: pair within half a frame.
  SyncOptions sync;
  sync.clock_offset_us = summary.clock_offset_us;
  sync.match_tolerance_us = 16000;
  const SyncResult result = Synchronize(streams, sync);
  const int expected = static_cast<int>(std::min(streams[0].frames.size(), streams[2].frames.size()));
  EXPECT_GT(result.report.sets_with_all_devices, expected * 8 / 10);
}

TEST(MotionClockOffsetSession, SearchWindowAroundAGuess) {
  SubordinateSpec spec;
  spec.clock_offset_us = 1'234'567;
  const DeviceStream sub = MakeSubordinate(RealMaster(), spec);
  MotionOffsetOptions options;
  options.search_center_us = 1'200'000;
  options.search_half_range_us = 500'000;
  const MotionOffsetEstimate estimate = EstimateMotionOffset(RealMaster(), sub, options);
  EXPECT_TRUE(estimate.confident) << ::testing::PrintToString(estimate.warnings);
  EXPECT_LT(std::abs(estimate.offset_us - spec.clock_offset_us), 5000);
  EXPECT_LT(estimate.offsets_tested, 31 + 300);
  // A window that excludes the truth puts the best offset on its edge: reported, not confident.
  options.search_center_us = -3'000'000;
  const MotionOffsetEstimate wrong = EstimateMotionOffset(RealMaster(), sub, options);
  EXPECT_FALSE(wrong.confident);
  EXPECT_THAT(wrong.warnings, ::testing::Contains(HasSubstr("edge of the search range")));
}

TEST(MotionClockOffsetSession, LongSearchesUseALargerCoarseStep) {
  SubordinateSpec spec;
  spec.clock_offset_us = -3'456'789;
  spec.phase_us = 20'000;
  spec.seed = 4;
  const DeviceStream sub = MakeSubordinate(RealMaster(), spec);
  MotionOffsetOptions options;
  options.max_coarse_offsets = 100;  // ~1,100 one-frame offsets would be needed: step ~11 frames
  const MotionOffsetEstimate estimate = EstimateMotionOffset(RealMaster(), sub, options);
  EXPECT_TRUE(estimate.confident) << ::testing::PrintToString(estimate.warnings);
  EXPECT_LT(std::abs(estimate.offset_us - spec.clock_offset_us), 5000) << estimate.offset_us;
  EXPECT_LT(estimate.offsets_tested, 450);  // vs ~1,370 with one-frame coarse steps
  EXPECT_THROW(
      [] {
        MotionOffsetOptions bad;
        bad.max_coarse_offsets = 10;
        bad.Check();
      }(),
      std::invalid_argument);
}

// A body that does not move: the offset is not determined and the estimate says so.
TEST(MotionClockOffsetSession, StillBodyIsReportedAsAmbiguous) {
  // Both cameras see the same still body, each with its own noise.
  DeviceStream frozen;
  frozen.info.role = DeviceRole::kMaster;
  const Body still = RealMaster().frames[0].bodies[0];
  for (int k = 0; k < 600; ++k) {
    BodyFrame& frame = frozen.frames.emplace_back();
    frame.device_timestamp = std::chrono::microseconds(1'000'000 + k * kPeriodUs);
    frame.bodies.push_back(still);
  }
  DeviceStream master = frozen;
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 5.0f);
  for (BodyFrame& frame : master.frames) {
    for (Joint& joint : frame.bodies[0].joints)
      joint.position_mm += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
  }
  SubordinateSpec spec;
  spec.clock_offset_us = 500'000;
  spec.noise_mm = 5.0;
  const std::vector<DeviceStream> streams = {master, MakeSubordinate(frozen, spec)};
  const MotionOffsetSummary summary = EstimateMotionClockOffsets(streams, MotionOffsetOptions{});
  EXPECT_FALSE(summary.devices[1].confident);
  EXPECT_FALSE(summary.all_confident);
  EXPECT_EQ(summary.clock_offset_us[1], 0);  // not applied
  EXPECT_LT(summary.devices[1].peak_correlation, 0.5);
  EXPECT_THAT(summary.warnings, ::testing::Contains(HasSubstr("does not determine the offset")));
  EXPECT_THAT(summary.report[0], HasSubstr("NOT confident, not applied"));

  // Exactly still (no noise): no signal at all, still no crash and no confident answer.
  const MotionOffsetEstimate none = EstimateMotionOffset(frozen, frozen, MotionOffsetOptions{});
  EXPECT_FALSE(none.confident);
  EXPECT_FALSE(none.warnings.empty());
}

// A strictly periodic movement fits every whole period equally well: ambiguity is reported.
TEST(MotionClockOffsetSession, PeriodicMotionIsReportedAsAmbiguous) {
  DeviceStream master;
  master.info.role = DeviceRole::kMaster;
  const Body base = RealMaster().frames[0].bodies[0];
  for (int k = 0; k < 900; ++k) {
    BodyFrame& frame = master.frames.emplace_back();
    frame.device_timestamp = std::chrono::microseconds(k * kPeriodUs);
    Body body = base;
    const float swing =
        250.0f * static_cast<float>(std::sin(2 * M_PI * k * kPeriodUs * 1e-6 / 1.0));  // 1 s period
    for (const JointId j : {JointId::kElbowRight, JointId::kWristRight, JointId::kHandRight}) {
      body.joint(j).position_mm.y() += swing;
    }
    frame.bodies.push_back(body);
  }
  SubordinateSpec spec;
  spec.clock_offset_us = 300'000;
  spec.noise_mm = 2.0;
  spec.trim_front = 0;
  spec.trim_back = 0;
  spec.drop_fraction = 0;
  const MotionOffsetEstimate estimate =
      EstimateMotionOffset(master, MakeSubordinate(master, spec), MotionOffsetOptions{});
  EXPECT_FALSE(estimate.confident);
  ASSERT_TRUE(estimate.second_peak_correlation.has_value());
  EXPECT_LT(estimate.margin, 0.1);
  EXPECT_THAT(estimate.warnings, ::testing::Contains(HasSubstr("ambiguous")));
  // The best offset is still one of the equivalent ones: truth + a whole number of periods.
  EXPECT_LT(std::abs(WrappedError(estimate.offset_us, spec.clock_offset_us, 1e6)), 5000);
}

TEST(MotionClockOffsetSession, OptionsAndDegenerateInput) {
  MotionOffsetOptions options;
  options.fine_step_us = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = MotionOffsetOptions{};
  options.min_confidence = Confidence::kNone;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  EXPECT_EQ(MotionSignalFromName("joint_speed"), MotionSignal::kJointSpeed);
  EXPECT_EQ(MotionSignalFromName("pelvis"), std::nullopt);
  const MotionOffsetEstimate empty =
      EstimateMotionOffset(DeviceStream{}, RealMaster(), MotionOffsetOptions{});
  EXPECT_FALSE(empty.confident);
  EXPECT_FALSE(empty.warnings.empty());
  // Frames without bodies only.
  DeviceStream bodiless = RealMaster();
  for (BodyFrame& frame : bodiless.frames) frame.bodies.clear();
  EXPECT_FALSE(EstimateMotionOffset(RealMaster(), bodiless, MotionOffsetOptions{}).confident);
}

}  // namespace
}  // namespace kinmocap
