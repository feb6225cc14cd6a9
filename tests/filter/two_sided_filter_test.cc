#include "kinmocap/filter/two_sided_filter.h"

#include "filter/filter_signals.h"

#include <cmath>
#include <functional>
#include <gtest/gtest.h>
#include <iostream>

namespace kinmocap {
namespace {

using testing::CorrelatedNoise;
using testing::FrameTime;
using testing::MeanAcceleration;
using testing::PositionStd;
using testing::StandingBody;

// The fused-stream settings of the pipeline (pipeline/session.h FusedStreamFilterOptions), restated here:
// filter/ sits below pipeline/.
TemporalFilterOptions FusedSettings() {
  TemporalFilterOptions options;
  options.position.min_cutoff_hz = 1.0;
  options.position.beta = 0.4;
  options.position.d_cutoff_hz = 1.5;
  return options;
}

// One person whose pelvis follows `pelvis(t)`; every joint with correlated noise of sigma_mm.
std::vector<FusedFrame> Take(int n,
                             double sigma_mm,
                             const std::function<Eigen::Vector3d(double)>& pelvis,
                             std::vector<FusedBody>* truth) {
  const std::vector<Eigen::Vector3d> noise = CorrelatedNoise(n * kNumJoints, sigma_mm, 21);
  std::vector<FusedFrame> frames;
  for (int i = 0; i < n; ++i) {
    FusedFrame f;
    f.timestamp = FrameTime(i);
    FusedBody body = StandingBody(pelvis(testing::Seconds(f.timestamp)), Eigen::Matrix3d::Identity(), 1);
    truth->push_back(body);
    for (int j = 0; j < kNumJoints; ++j) {
      body.joints[static_cast<std::size_t>(j)].position_mm +=
          noise[static_cast<std::size_t>(i * kNumJoints + j)].cast<float>();
    }
    f.bodies.push_back(body);
    frames.push_back(f);
  }
  return frames;
}

std::vector<FusedFrame> RunTwoSided(const std::vector<FusedFrame>& frames,
                                    const TwoSidedFilterOptions& options) {
  TwoSidedFilter filter(options);
  std::vector<FusedFrame> out;
  for (const FusedFrame& f : frames) {
    for (FusedFrame& o : filter.Process(f)) out.push_back(std::move(o));
  }
  for (FusedFrame& o : filter.Flush()) out.push_back(std::move(o));
  return out;
}

std::vector<FusedFrame> RunCausal(const std::vector<FusedFrame>& frames,
                                  const TemporalFilterOptions& options) {
  TemporalFilter filter(options);
  std::vector<FusedFrame> out;
  for (const FusedFrame& f : frames) out.push_back(filter.Process(f));
  return out;
}

// Mean joint error against the truth over frames [from, end), mm.
double Mpjpe(const std::vector<FusedFrame>& out, const std::vector<FusedBody>& truth, std::size_t from) {
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t i = from; i < out.size(); ++i) {
    for (int j = 0; j < kNumJoints; ++j) {
      sum += (out[i].bodies[0].joints[static_cast<std::size_t>(j)].position_mm -
              truth[i].joints[static_cast<std::size_t>(j)].position_mm)
                 .norm();
      ++count;
    }
  }
  return sum / static_cast<double>(count);
}

TEST(TwoSidedFilter, RemovesTheLagOfTheCausalFilterOnReversingMotion) {
  // Side-to-side sway of 300 mm amplitude at 0.8 Hz (1.5 m/s at the centre, reversing every 0.6 s),
  // 8 mm correlated joint noise.
  std::vector<FusedBody> truth;
  const auto sway = [](double t) { return Eigen::Vector3d(300.0 * std::sin(2 * M_PI * 0.8 * t), 0, 2500); };
  const std::vector<FusedFrame> frames = Take(600, 8.0, sway, &truth);
  TwoSidedFilterOptions options;
  options.filter = FusedSettings();
  const std::vector<FusedFrame> two_sided = RunTwoSided(frames, options);
  const std::vector<FusedFrame> causal = RunCausal(frames, FusedSettings());
  ASSERT_EQ(two_sided.size(), frames.size());
  const double raw = Mpjpe(frames, truth, 60);
  const double e_causal = Mpjpe(causal, truth, 60);
  const double e_two_sided = Mpjpe(two_sided, truth, 60);
  auto pelvis = [](const std::vector<FusedFrame>& f) {
    std::vector<Eigen::Vector3d> p;
    for (const FusedFrame& frame : f)
      p.push_back(frame.bodies[0].joint(JointId::kPelvis).position_mm.cast<double>());
    return p;
  };
  std::vector<double> times;
  for (const FusedFrame& f : frames) times.push_back(testing::Seconds(f.timestamp));
  const double lag_causal = testing::BestAlignmentLag(pelvis(causal), times, sway, 60);
  const double lag_two_sided = testing::BestAlignmentLag(pelvis(two_sided), times, sway, 60);
  std::cout << "[figures] sway 0.8 Hz, 8 mm noise: MPJPE raw " << raw << ", causal " << e_causal
            << ", two-sided " << e_two_sided << " mm; pelvis lag causal " << 1e3 * lag_causal
            << " ms, two-sided " << 1e3 * lag_two_sided << " ms\n";
  // The speed-adaptive cutoff still rounds the turning points a little (the One Euro filter's nature),
  // so the two-sided output is not below the raw one on this signal; it is well below the causal one.
  EXPECT_LT(e_two_sided, 0.95 * e_causal);
  EXPECT_LT(lag_two_sided, 0.002);
  EXPECT_GT(lag_causal, 0.003);
}

TEST(TwoSidedFilter, SmoothsAStillPersonAtLeastAsMuchAsTheCausalFilter) {
  std::vector<FusedBody> truth;
  const std::vector<FusedFrame> frames = Take(
      600, 10.0, [](double) { return Eigen::Vector3d(0, 0, 2500); }, &truth);
  TwoSidedFilterOptions options;
  options.filter = FusedSettings();
  const std::vector<FusedFrame> two_sided = RunTwoSided(frames, options);
  const std::vector<FusedFrame> causal = RunCausal(frames, FusedSettings());
  auto track = [](const std::vector<FusedFrame>& f) {
    std::vector<Eigen::Vector3d> p;
    for (const FusedFrame& frame : f)
      p.push_back(frame.bodies[0].joint(JointId::kWristLeft).position_mm.cast<double>());
    return p;
  };
  const double raw = MeanAcceleration(track(frames), 60);
  const double a_causal = MeanAcceleration(track(causal), 60);
  const double a_two_sided = MeanAcceleration(track(two_sided), 60);
  std::cout << "[figures] still wrist, 10 mm noise: jitter raw " << raw << ", causal " << a_causal
            << ", two-sided " << a_two_sided << " mm/frame^2; std raw " << PositionStd(track(frames), 60)
            << ", two-sided " << PositionStd(track(two_sided), 60) << " mm\n";
  EXPECT_LT(a_two_sided, raw / 5.0);
  EXPECT_LE(a_two_sided, a_causal);
  EXPECT_LT(PositionStd(track(two_sided), 60), PositionStd(track(frames), 60) / 2.0);
}

TEST(TwoSidedFilter, HoldsBackAtMostABlockPlusOverlapAndEmitsEveryFrameInOrder) {
  std::vector<FusedBody> truth;
  const std::vector<FusedFrame> frames = Take(
      250, 5.0, [](double t) { return Eigen::Vector3d(1000.0 * t, 0, 2500); }, &truth);
  TwoSidedFilterOptions options;
  options.filter = FusedSettings();
  options.block_frames = 90;
  options.overlap_frames = 30;
  TwoSidedFilter filter(options);
  std::vector<FusedFrame> out;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const std::vector<FusedFrame> emitted = filter.Process(frames[i]);
    const bool block_due = (i + 1) >= 120 && (i + 1 - 120) % 90 == 0;
    EXPECT_EQ(emitted.size(), block_due ? 90u : 0u) << "frame " << i;
    out.insert(out.end(), emitted.begin(), emitted.end());
  }
  const std::vector<FusedFrame> rest = filter.Flush();
  EXPECT_EQ(rest.size(), 250u - 180u);
  out.insert(out.end(), rest.begin(), rest.end());
  ASSERT_EQ(out.size(), frames.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].timestamp, frames[i].timestamp);
    ASSERT_EQ(out[i].bodies.size(), 1u);
    EXPECT_EQ(out[i].bodies[0].person_id, 1u);
  }
  EXPECT_TRUE(filter.Flush().empty());
}

TEST(TwoSidedFilter, BlocksLeaveNoSeamAndMatchOneBackwardPassOverTheTake) {
  // A slow walk (0.3 m/s) with 10 mm noise, where the filter smooths hardest. The adaptive cutoff makes
  // the output depend a little on where a backward run starts, so blocks are compared with one pass over
  // the whole take by their figures, and the block boundaries by their jitter.
  std::vector<FusedBody> truth;
  const std::vector<FusedFrame> frames = Take(
      600, 10.0, [](double t) { return Eigen::Vector3d(300.0 * t, 0, 2500); }, &truth);
  TwoSidedFilterOptions blocked;
  blocked.filter = FusedSettings();
  TwoSidedFilterOptions whole = blocked;
  whole.block_frames = 1000;
  const std::vector<FusedFrame> a = RunTwoSided(frames, blocked);
  const std::vector<FusedFrame> b = RunTwoSided(frames, whole);
  ASSERT_EQ(a.size(), b.size());
  const double mpjpe_blocked = Mpjpe(a, truth, 30);
  const double mpjpe_whole = Mpjpe(b, truth, 30);
  // Mean |second difference| of every joint at frame i.
  auto jitter_at = [](const std::vector<FusedFrame>& f, std::size_t i) {
    double sum = 0.0;
    for (int j = 0; j < kNumJoints; ++j) {
      const auto p = [&](std::size_t k) {
        return f[k].bodies[0].joints[static_cast<std::size_t>(j)].position_mm;
      };
      sum += (p(i + 1) - 2.0f * p(i) + p(i - 1)).norm();
    }
    return sum / kNumJoints;
  };
  double at_seams = 0.0, elsewhere = 0.0;
  int n_seams = 0, n_elsewhere = 0;
  for (std::size_t i = 31; i + 1 < a.size(); ++i) {
    const std::size_t within_block = i % static_cast<std::size_t>(blocked.block_frames);
    if (within_block == 0 || within_block == static_cast<std::size_t>(blocked.block_frames) - 1) {
      at_seams += jitter_at(a, i);
      ++n_seams;
    } else {
      elsewhere += jitter_at(a, i);
      ++n_elsewhere;
    }
  }
  at_seams /= n_seams;
  elsewhere /= n_elsewhere;
  std::cout << "[figures] blocks of 90 + 30 frames vs one pass: MPJPE " << mpjpe_blocked << " vs "
            << mpjpe_whole << " mm; jitter at block boundaries " << at_seams << ", elsewhere " << elsewhere
            << " mm/frame^2\n";
  EXPECT_LT(std::abs(mpjpe_blocked - mpjpe_whole), 0.05 * mpjpe_whole);
  EXPECT_LT(at_seams, 1.5 * elsewhere);
}

TEST(TwoSidedFilter, DisabledIsTheIdentityAndOptionsAreChecked) {
  std::vector<FusedBody> truth;
  const std::vector<FusedFrame> frames = Take(
      10, 5.0, [](double) { return Eigen::Vector3d(0, 0, 2500); }, &truth);
  TwoSidedFilterOptions options;
  options.filter.enabled = false;
  TwoSidedFilter filter(options);
  for (const FusedFrame& f : frames) {
    const std::vector<FusedFrame> out = filter.Process(f);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].bodies[0].joints[3].position_mm, f.bodies[0].joints[3].position_mm);
  }
  TwoSidedFilterOptions bad;
  bad.block_frames = 0;
  EXPECT_THROW(TwoSidedFilter{bad}, std::invalid_argument);
  bad = TwoSidedFilterOptions();
  bad.overlap_frames = -1;
  EXPECT_THROW(TwoSidedFilter{bad}, std::invalid_argument);
}

TEST(MergePasses, AveragesJointsBothPassesHaveAndFillsFromEither) {
  FusedBody forward = StandingBody(Eigen::Vector3d(0, 0, 2000), Eigen::Matrix3d::Identity(), 4);
  FusedBody backward = forward;
  backward.joint(JointId::kPelvis).position_mm += Eigen::Vector3f(10, 0, 0);
  backward.joint(JointId::kPelvis).orientation =
      Eigen::Quaternionf(Eigen::AngleAxisf(0.2f, Eigen::Vector3f::UnitZ()));
  forward.joint(JointId::kHandLeft) = FusedJoint();  // forward lost the hand, backward filled it
  backward.joint(JointId::kFootLeft) = FusedJoint();
  const FusedBody merged = MergePasses(forward, backward);
  EXPECT_NEAR(merged.joint(JointId::kPelvis).position_mm.x(),
              forward.joint(JointId::kPelvis).position_mm.x() + 5.0f,
              1e-4);
  EXPECT_NEAR(
      merged.joint(JointId::kPelvis).orientation.angularDistance(Eigen::Quaternionf::Identity()), 0.1f, 1e-4);
  EXPECT_EQ(merged.joint(JointId::kHandLeft).position_mm, backward.joint(JointId::kHandLeft).position_mm);
  EXPECT_EQ(merged.joint(JointId::kHandLeft).confidence, backward.joint(JointId::kHandLeft).confidence);
  EXPECT_EQ(merged.joint(JointId::kFootLeft).position_mm, forward.joint(JointId::kFootLeft).position_mm);
  EXPECT_EQ(merged.person_id, 4u);
  // q and -q are the same rotation: the mean is taken sign-aligned.
  FusedBody flipped = forward;
  flipped.joint(JointId::kNeck).orientation.coeffs() *= -1.0f;
  EXPECT_NEAR(MergePasses(forward, flipped)
                  .joint(JointId::kNeck)
                  .orientation.angularDistance(forward.joint(JointId::kNeck).orientation),
              0.0f,
              1e-4);
}

}  // namespace
}  // namespace kinmocap
