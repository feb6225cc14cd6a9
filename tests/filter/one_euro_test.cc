#include "kinmocap/filter/one_euro.h"

#include "filter/filter_signals.h"

#include <cmath>
#include <gtest/gtest.h>
#include <iostream>
#include <vector>

namespace kinmocap {
namespace {

using std::chrono::microseconds;
using testing::CorrelatedNoise;
using testing::FrameTime;
using testing::MeanAcceleration;
using testing::PositionStd;
using testing::Seconds;

constexpr int kFrames = 1800;        // 60 s at 30 fps
constexpr std::size_t kSettle = 60;  // skip the first 2 s in every figure
constexpr double kNoiseMm = 10.0;    // per-axis noise std
constexpr double kWalkingMmPerS = 1400.0;
constexpr double kOneFrameS = 1.0 / 30.0;

std::vector<Eigen::Vector3d> FilterAll(const std::vector<Eigen::Vector3d>& x,
                                       const std::vector<microseconds>& t,
                                       const OneEuroOptions& options) {
  OneEuroVectorFilter filter(options);
  std::vector<Eigen::Vector3d> y;
  for (std::size_t i = 0; i < x.size(); ++i) y.push_back(filter.Filter(x[i], t[i]));
  return y;
}

std::vector<microseconds> Times(int n) {
  std::vector<microseconds> t;
  for (int i = 0; i < n; ++i) t.push_back(FrameTime(i));
  return t;
}

TEST(OneEuroOptions, CheckRejectsInvalidFields) {
  EXPECT_NO_THROW(OneEuroOptions().Check());
  EXPECT_NO_THROW(DefaultOrientationOneEuroOptions().Check());
  auto expect_invalid = [](auto mutate) {
    OneEuroOptions options;
    mutate(options);
    EXPECT_THROW(options.Check(), std::invalid_argument);
  };
  expect_invalid([](OneEuroOptions& o) { o.min_cutoff_hz = 0.0; });
  expect_invalid([](OneEuroOptions& o) { o.beta = -0.1; });
  expect_invalid([](OneEuroOptions& o) { o.d_cutoff_hz = 0.0; });
  expect_invalid([](OneEuroOptions& o) { o.speed_deadband = -1.0; });
  expect_invalid([](OneEuroOptions& o) { o.noise_deadband_factor = -1.0; });
  expect_invalid([](OneEuroOptions& o) { o.noise_time_constant = microseconds(0); });
  expect_invalid([](OneEuroOptions& o) { o.reset_gap = microseconds(0); });
  expect_invalid([](OneEuroOptions& o) { o.beta = NAN; });
  OneEuroOptions bad;
  bad.min_cutoff_hz = -1.0;
  EXPECT_THROW(OneEuroVectorFilter{bad}, std::invalid_argument);
}

TEST(OneEuroFilter, SmoothingFactorIsThePapersFormula) {
  // alpha = 1 / (1 + tau / Te), tau = 1 / (2 pi fc).
  EXPECT_NEAR(internal::SmoothingFactor(1.0, 1.0 / 30.0), 1.0 / (1.0 + 30.0 / (2.0 * M_PI)), 1e-12);
  EXPECT_NEAR(internal::SmoothingFactor(1.0 / (2.0 * M_PI), 1.0), 0.5, 1e-12);
  EXPECT_GT(internal::SmoothingFactor(100.0, 1.0 / 30.0), 0.95);
}

TEST(OneEuroFilter, WithoutDeadBandMatchesTheRecursionStepByStep) {
  OneEuroOptions options;
  options.min_cutoff_hz = 1.0;
  options.beta = 0.007;
  options.d_cutoff_hz = 1.0;
  options.noise_deadband_factor = 0.0;
  OneEuroFilter filter(options);
  // Irregular sample times (µs) and values; the reference recursion written out here.
  const std::vector<std::int64_t> t_us = {0, 33333, 66667, 133333, 150000, 183333, 250000};
  const std::vector<double> x = {10.0, 12.0, 11.0, 20.0, 22.0, 21.0, 15.0};
  double x_hat = x[0];
  double dx_hat = 0.0;
  EXPECT_DOUBLE_EQ(filter.Filter(x[0], microseconds(t_us[0])), x[0]);
  for (std::size_t i = 1; i < x.size(); ++i) {
    const double te = (t_us[i] - t_us[i - 1]) * 1e-6;
    const auto alpha = [te](double fc) { return 1.0 / (1.0 + 1.0 / (2.0 * M_PI * fc * te)); };
    dx_hat += alpha(options.d_cutoff_hz) * ((x[i] - x[i - 1]) / te - dx_hat);
    const double fc = options.min_cutoff_hz + options.beta * std::abs(dx_hat);
    x_hat += alpha(fc) * (x[i] - x_hat);
    EXPECT_NEAR(filter.Filter(x[i], microseconds(t_us[i])), x_hat, 1e-9) << "sample " << i;
    EXPECT_NEAR(filter.velocity(), dx_hat, 1e-9);
  }
}

TEST(OneEuroFilter, ConstantSignalPassesUnchanged) {
  OneEuroFilter scalar;
  OneEuroVectorFilter vector;
  OneEuroQuaternionFilter quaternion;
  const Eigen::Vector3d p(123.25, -456.5, 2789.0);
  const Eigen::Quaterniond q =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  for (int i = 0; i < 300; ++i) {
    const microseconds t = FrameTime(i) + microseconds(i % 3 == 0 ? 5000 : 0);  // uneven steps
    EXPECT_DOUBLE_EQ(scalar.Filter(-42.5, t), -42.5);
    EXPECT_TRUE(vector.Filter(p, t).isApprox(p, 1e-15)) << i;
    EXPECT_NEAR(quaternion.Filter(q, t).angularDistance(q), 0.0, 1e-7) << i;
  }
  EXPECT_EQ(vector.velocity().norm(), 0.0);
}

TEST(OneEuroFilter, JitterAtRestReducedAtLeastThreeTimes) {
  const Eigen::Vector3d still(150.0, -300.0, 2600.0);
  std::vector<Eigen::Vector3d> raw = CorrelatedNoise(kFrames, kNoiseMm, 7);
  for (Eigen::Vector3d& p : raw) p += still;
  const std::vector<Eigen::Vector3d> filtered = FilterAll(raw, Times(kFrames), OneEuroOptions());

  const double std_raw = PositionStd(raw, kSettle);
  const double std_filtered = PositionStd(filtered, kSettle);
  const double acc_raw = MeanAcceleration(raw, kSettle);
  const double acc_filtered = MeanAcceleration(filtered, kSettle);
  std::cout << "[figures] still joint, 10 mm correlated noise: position std " << std_raw << " -> "
            << std_filtered << " mm (x" << std_raw / std_filtered << "), mean acceleration " << acc_raw
            << " -> " << acc_filtered << " mm/frame^2 (x" << acc_raw / acc_filtered << ")\n";
  EXPECT_NEAR(std_raw, kNoiseMm * std::sqrt(3.0), 1.5);  // the signal is what it claims
  EXPECT_GE(std_raw / std_filtered, 3.0);
  EXPECT_GE(acc_raw / acc_filtered, 3.0);

  // The paper's filter with the same cutoffs but no dead band does not reach 3x (why the dead band
  // exists): the noise-induced speed alone raises its cutoff.
  OneEuroOptions paper;
  paper.noise_deadband_factor = 0.0;
  const double std_paper = PositionStd(FilterAll(raw, Times(kFrames), paper), kSettle);
  EXPECT_LT(std_raw / std_paper, 3.0);
}

TEST(OneEuroFilter, LagAtWalkingSpeedUnderOneFrameOnAStraightLine) {
  const Eigen::Vector3d direction = Eigen::Vector3d(1.0, 0.0, 0.3).normalized();
  const Eigen::Vector3d start(-1500.0, 0.0, 2000.0);
  const std::vector<microseconds> t = Times(kFrames);
  std::vector<Eigen::Vector3d> raw = CorrelatedNoise(kFrames, kNoiseMm, 11);
  for (int i = 0; i < kFrames; ++i)
    raw[static_cast<std::size_t>(i)] +=
        start + direction * kWalkingMmPerS * Seconds(t[static_cast<std::size_t>(i)]);
  const std::vector<Eigen::Vector3d> filtered = FilterAll(raw, t, OneEuroOptions());
  double along_mm = 0.0;
  for (std::size_t i = kSettle; i < filtered.size(); ++i) {
    along_mm += (start + direction * kWalkingMmPerS * Seconds(t[i]) - filtered[i]).dot(direction);
  }
  const double lag_s = along_mm / static_cast<double>(filtered.size() - kSettle) / kWalkingMmPerS;
  std::cout << "[figures] 1.4 m/s straight line: lag " << lag_s * 1e3 << " ms (one frame = 33.3 ms)\n";
  EXPECT_LT(lag_s, kOneFrameS);
  EXPECT_GT(lag_s, -0.005);  // a first-order low-pass never leads
}

TEST(OneEuroFilter, LagAtWalkingSpeedUnderOneFrameOnACircle) {
  // Walking a 1.5 m radius circle at 1.4 m/s (the rig scenario), lag as the best-aligning time shift.
  const double radius_mm = 1500.0;
  const double omega = kWalkingMmPerS / radius_mm;
  const auto truth = [&](double s) {
    return Eigen::Vector3d(radius_mm * std::cos(omega * s), 0.0, 3000.0 + radius_mm * std::sin(omega * s));
  };
  const std::vector<microseconds> t = Times(kFrames);
  std::vector<double> t_s;
  std::vector<Eigen::Vector3d> raw = CorrelatedNoise(kFrames, kNoiseMm, 13);
  for (std::size_t i = 0; i < raw.size(); ++i) {
    t_s.push_back(Seconds(t[i]));
    raw[i] += truth(t_s.back());
  }
  const std::vector<Eigen::Vector3d> filtered = FilterAll(raw, t, OneEuroOptions());
  const double lag_s = testing::BestAlignmentLag(filtered, t_s, truth, kSettle);
  std::cout << "[figures] 1.4 m/s circle: best-alignment lag " << lag_s * 1e3 << " ms\n";
  EXPECT_LT(lag_s, kOneFrameS);
  // Same check at the slow end of walking, 1.0 m/s, on a straight line.
  const Eigen::Vector3d direction = Eigen::Vector3d::UnitX();
  std::vector<Eigen::Vector3d> slow = CorrelatedNoise(kFrames, kNoiseMm, 17);
  for (std::size_t i = 0; i < slow.size(); ++i) slow[i] += direction * 1000.0 * t_s[i];
  const std::vector<Eigen::Vector3d> slow_filtered = FilterAll(slow, t, OneEuroOptions());
  const double slow_lag_s = testing::BestAlignmentLag(
      slow_filtered, t_s, [&](double s) { return Eigen::Vector3d(direction * 1000.0 * s); }, kSettle);
  std::cout << "[figures] 1.0 m/s straight line: best-alignment lag " << slow_lag_s * 1e3 << " ms\n";
  EXPECT_LT(slow_lag_s, kOneFrameS);
}

TEST(OneEuroFilter, DroppedFramesGiveTheContinuousResultAtTheSameTimes) {
  // A smooth movement (reach-like sinusoid plus drift), no noise: the filter fed every frame and the
  // filter fed only some frames (every 4th dropped, plus a 5-frame hole) must agree at the kept times.
  const auto truth = [](double s) {
    return Eigen::Vector3d(
        300.0 * std::sin(2.0 * M_PI * 0.5 * s), 200.0 * s, 2500.0 + 100.0 * std::cos(2.0 * M_PI * 0.3 * s));
  };
  const int n = 300;
  std::vector<microseconds> t_all;
  std::vector<Eigen::Vector3d> x_all;
  std::vector<microseconds> t_kept;
  std::vector<Eigen::Vector3d> x_kept;
  for (int i = 0; i < n; ++i) {
    const microseconds t = FrameTime(i);
    t_all.push_back(t);
    x_all.push_back(truth(Seconds(t)));
    const bool dropped = (i % 4 == 3) || (i >= 150 && i < 155);
    if (!dropped) {
      t_kept.push_back(t);
      x_kept.push_back(x_all.back());
    }
  }
  const std::vector<Eigen::Vector3d> y_all = FilterAll(x_all, t_all, OneEuroOptions());
  const std::vector<Eigen::Vector3d> y_kept = FilterAll(x_kept, t_kept, OneEuroOptions());
  // The same kept samples treated as if they were consecutive 30 fps frames (timestamps ignored).
  const std::vector<Eigen::Vector3d> y_naive =
      FilterAll(x_kept, Times(static_cast<int>(x_kept.size())), OneEuroOptions());
  double max_diff = 0.0;
  double max_naive = 0.0;
  std::size_t k = 0;
  for (std::size_t i = 0; i < t_all.size(); ++i) {
    if (k < t_kept.size() && t_kept[k] == t_all[i]) {
      if (i >= kSettle) {
        max_diff = std::max(max_diff, (y_kept[k] - y_all[i]).norm());
        max_naive = std::max(max_naive, (y_naive[k] - y_all[i]).norm());
      }
      ++k;
    }
  }
  std::cout << "[figures] dropped frames: max difference to the continuous path " << max_diff
            << " mm (ignoring timestamps: " << max_naive << " mm)\n";
  EXPECT_LT(max_diff, 3.0);
  EXPECT_GT(max_naive, 5.0 * max_diff);
}

TEST(OneEuroFilter, LongGapRestartsAndDuplicatesAreIgnored) {
  OneEuroOptions options;
  options.reset_gap = std::chrono::milliseconds(500);
  OneEuroVectorFilter filter(options);
  for (int i = 0; i < 30; ++i)
    filter.Filter(Eigen::Vector3d(0.0, 0.0, 1000.0 + (i % 2) * 20.0), FrameTime(i));
  const Eigen::Vector3d before = filter.value();
  // Duplicate timestamp: previous output, state unchanged.
  EXPECT_EQ(filter.Filter(Eigen::Vector3d(500.0, 0.0, 0.0), FrameTime(29)), before);
  // Within reset_gap: filtered, not restarted.
  const Eigen::Vector3d jump(0.0, 0.0, 1400.0);
  EXPECT_NE(filter.Filter(jump, FrameTime(29) + std::chrono::milliseconds(400)), jump);
  EXPECT_EQ(filter.num_restarts(), 0);
  // Beyond reset_gap: restart, output = input.
  const Eigen::Vector3d later(10.0, 20.0, 30.0);
  EXPECT_EQ(filter.Filter(later, FrameTime(29) + std::chrono::milliseconds(1000)), later);
  EXPECT_EQ(filter.num_restarts(), 1);
  // Backwards in time: restart too.
  EXPECT_EQ(filter.Filter(jump, FrameTime(5)), jump);
  EXPECT_EQ(filter.num_restarts(), 2);
  filter.Reset();
  EXPECT_FALSE(filter.initialized());
}

TEST(OneEuroVectorFilter, PredictHoldsAStillJointAndExtrapolatesAMovingOne) {
  OneEuroVectorFilter still;
  std::vector<Eigen::Vector3d> noise = CorrelatedNoise(300, kNoiseMm, 19);
  for (int i = 0; i < 300; ++i)
    still.Filter(Eigen::Vector3d(0, 0, 2000) + noise[static_cast<std::size_t>(i)], FrameTime(i));
  // 150 ms later: the noise-level velocity is inside the dead band, so the joint is held.
  EXPECT_LT((still.Predict(FrameTime(299) + std::chrono::milliseconds(150)) - still.value()).norm(), 2.0);

  OneEuroVectorFilter moving;
  const Eigen::Vector3d velocity(1400.0, 0.0, 0.0);
  for (int i = 0; i < 300; ++i) moving.Filter(velocity * Seconds(FrameTime(i)), FrameTime(i));
  const microseconds later = FrameTime(299) + std::chrono::milliseconds(100);
  EXPECT_LT((moving.Predict(later) - velocity * Seconds(later)).norm(), 20.0);
}

Eigen::Quaterniond FromRotationVector(const Eigen::Vector3d& v) {
  if (v.norm() == 0.0) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(v.norm(), v.normalized()));
}

TEST(OneEuroQuaternionFilter, ReducesOrientationJitterAndIgnoresSign) {
  const Eigen::Quaterniond truth(Eigen::AngleAxisd(1.0, Eigen::Vector3d(0, 1, 1).normalized()));
  // Rotation-vector noise, 3 degrees per axis, correlated like the position noise.
  const std::vector<Eigen::Vector3d> noise = CorrelatedNoise(900, 3.0 * M_PI / 180.0, 23);
  OneEuroQuaternionFilter filter;
  OneEuroQuaternionFilter flipped;  // same input, every other sample negated (same rotation)
  double raw_sq = 0.0;
  double filtered_sq = 0.0;
  int n = 0;
  for (int i = 0; i < 900; ++i) {
    const Eigen::Quaterniond q = truth * FromRotationVector(noise[static_cast<std::size_t>(i)]);
    const Eigen::Quaterniond out = filter.Filter(q, FrameTime(i));
    Eigen::Quaterniond q_neg = q;
    if (i % 2 == 1) q_neg.coeffs() = -q_neg.coeffs();
    const Eigen::Quaterniond out_neg = flipped.Filter(q_neg, FrameTime(i));
    EXPECT_LT(out.angularDistance(out_neg), 1e-9) << i;
    EXPECT_NEAR(out.norm(), 1.0, 1e-12);
    if (i >= 60) {
      raw_sq += std::pow(q.angularDistance(truth), 2);
      filtered_sq += std::pow(out.angularDistance(truth), 2);
      ++n;
    }
  }
  const double raw_deg = std::sqrt(raw_sq / n) * 180.0 / M_PI;
  const double filtered_deg = std::sqrt(filtered_sq / n) * 180.0 / M_PI;
  std::cout << "[figures] still orientation, 3 deg noise: RMS angle error " << raw_deg << " -> "
            << filtered_deg << " deg\n";
  EXPECT_GE(raw_deg / filtered_deg, 3.0);
}

TEST(OneEuroQuaternionFilter, FollowsASteadyRotationWithLessThanOneFrameLag) {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 1.0, 0.1).normalized();
  const double rate_rad_s = M_PI / 2.0;  // 90 deg/s, a brisk turn
  OneEuroQuaternionFilter filter;
  double lag_sum_s = 0.0;
  int n = 0;
  for (int i = 0; i < 300; ++i) {
    const double s = Seconds(FrameTime(i));
    const Eigen::Quaterniond q(Eigen::AngleAxisd(rate_rad_s * s, axis));
    const Eigen::Quaterniond out = filter.Filter(q, FrameTime(i));
    if (i >= 60) {
      lag_sum_s += q.angularDistance(out) / rate_rad_s;
      ++n;
    }
  }
  const double lag_s = lag_sum_s / n;
  std::cout << "[figures] 90 deg/s rotation: orientation lag " << lag_s * 1e3 << " ms\n";
  EXPECT_LT(lag_s, kOneFrameS);
}

}  // namespace
}  // namespace kinmocap
