#include "kinmocap/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <gtest/gtest.h>
#include <random>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

using std::chrono::microseconds;

TruthPose MakeTruth(microseconds t) {
  TruthPose truth;
  truth.timestamp = t;
  for (int j = 0; j < kNumJoints; ++j) truth.position_mm[j] = Eigen::Vector3f(10.0f * j, -5.0f * j, 2000.0f);
  return truth;
}

// The truth at time t with every joint MEDIUM and some joints displaced.
PoseSample PredictionFrom(const TruthPose& truth, microseconds t) {
  PoseSample p;
  p.timestamp = t;
  p.position_mm = truth.position_mm;
  p.confidence.fill(Confidence::kMedium);
  return p;
}

// Truth at 0 and 33333 us. Predictions: at 100 us (errors: joint 0 = 5 mm MEDIUM, joint 1 = 10 mm
// LOW, joint 2 = 1000 mm but NONE, the rest 0) and at 35000 us (all joints 7 mm off, 1667 us late).
struct Fixture {
  std::vector<TruthPose> truth = {MakeTruth(microseconds(0)), MakeTruth(microseconds(33333))};
  std::vector<PoseSample> predicted;
  Fixture() {
    PoseSample first = PredictionFrom(truth[0], microseconds(100));
    first.position_mm[0] += Eigen::Vector3f(3, 4, 0);
    first.position_mm[1] += Eigen::Vector3f(0, 0, 10);
    first.confidence[1] = Confidence::kLow;
    first.position_mm[2] += Eigen::Vector3f(1000, 0, 0);
    first.confidence[2] = Confidence::kNone;
    PoseSample second = PredictionFrom(truth[1], microseconds(35000));
    for (auto& p : second.position_mm) p += Eigen::Vector3f(0, 7, 0);
    predicted = {second, first};  // not in time order
  }
};

TEST(Mpjpe, HandComputedFiguresWithConfidenceThresholdAndCoverage) {
  const Fixture f;
  const MpjpeSummary s = ComputeMpjpe(f.predicted, f.truth, MpjpeOptions());
  EXPECT_EQ(s.name, "all");
  EXPECT_EQ(s.num_truth_samples, 2);
  EXPECT_EQ(s.num_matched_samples, 1);  // the second prediction is 1667 us off (> 1000)
  EXPECT_EQ(s.overall.num_truth, 64);
  EXPECT_EQ(s.overall.num_evaluated, 31);  // joint 2 is NONE
  EXPECT_DOUBLE_EQ(s.overall.coverage, 31.0 / 64.0);
  ASSERT_TRUE(s.overall.mean_mm.has_value());
  EXPECT_NEAR(*s.overall.mean_mm, 15.0 / 31.0, 1e-6);
  EXPECT_NEAR(*s.overall.rms_mm, std::sqrt(125.0 / 31.0), 1e-6);
  EXPECT_NEAR(*s.overall.max_mm, 10.0, 1e-6);

  EXPECT_NEAR(*s.per_joint[0].mean_mm, 5.0, 1e-6);
  EXPECT_DOUBLE_EQ(s.per_joint[0].coverage, 0.5);
  EXPECT_NEAR(*s.per_joint[1].mean_mm, 10.0, 1e-6);
  EXPECT_FALSE(s.per_joint[2].mean_mm.has_value());
  EXPECT_EQ(s.per_joint[2].num_evaluated, 0);
  EXPECT_EQ(s.per_joint[2].num_truth, 2);
  EXPECT_DOUBLE_EQ(s.per_joint[2].coverage, 0.0);
  EXPECT_NEAR(*s.per_joint[5].mean_mm, 0.0, 1e-6);
}

TEST(Mpjpe, ThresholdMediumDropsLowJoints) {
  const Fixture f;
  MpjpeOptions options;
  options.min_confidence = Confidence::kMedium;
  const MpjpeSummary s = ComputeMpjpe(f.predicted, f.truth, options);
  EXPECT_EQ(s.overall.num_evaluated, 30);
  EXPECT_NEAR(*s.overall.mean_mm, 5.0 / 30.0, 1e-6);
  EXPECT_FALSE(s.per_joint[1].mean_mm.has_value());
}

TEST(Mpjpe, WiderToleranceMatchesTheLatePrediction) {
  const Fixture f;
  MpjpeOptions options;
  options.match_tolerance = microseconds(2000);
  const MpjpeSummary s = ComputeMpjpe(f.predicted, f.truth, options);
  EXPECT_EQ(s.num_matched_samples, 2);
  EXPECT_EQ(s.overall.num_evaluated, 31 + 32);
  EXPECT_NEAR(*s.overall.mean_mm, (15.0 + 32 * 7.0) / 63.0, 1e-6);
  EXPECT_NEAR(*s.per_joint[2].mean_mm, 7.0, 1e-6);
  EXPECT_DOUBLE_EQ(s.per_joint[2].coverage, 0.5);
}

TEST(Mpjpe, JointMaskRestrictsScope) {
  const Fixture f;
  MpjpeOptions options;
  options.joint_mask = 1u << 0;
  const MpjpeSummary s = ComputeMpjpe(f.predicted, f.truth, options);
  EXPECT_EQ(s.overall.num_truth, 2);
  EXPECT_EQ(s.overall.num_evaluated, 1);
  EXPECT_NEAR(*s.overall.mean_mm, 5.0, 1e-6);
  EXPECT_EQ(s.per_joint[1].num_truth, 0);
}

TEST(Mpjpe, NearestPredictionInTimeIsUsed) {
  const std::vector<TruthPose> truth = {MakeTruth(microseconds(1000))};
  PoseSample early = PredictionFrom(truth[0], microseconds(600));  // 400 us off, 20 mm error
  PoseSample late = PredictionFrom(truth[0], microseconds(1300));  // 300 us off, 2 mm error
  for (auto& p : early.position_mm) p += Eigen::Vector3f(20, 0, 0);
  for (auto& p : late.position_mm) p += Eigen::Vector3f(0, 2, 0);
  for (const auto& predicted : {std::vector<PoseSample>{early, late}, std::vector<PoseSample>{late, early}}) {
    const MpjpeSummary s = ComputeMpjpe(predicted, truth, MpjpeOptions());
    EXPECT_NEAR(*s.overall.mean_mm, 2.0, 1e-6);
  }
}

TEST(Mpjpe, PerPhaseWindowsAreHalfOpen) {
  const Fixture f;
  const std::vector<PhaseWindow> phases = {{"normal", microseconds(0), microseconds(33333)},
                                           {"occluded", microseconds(33333), microseconds(66666)},
                                           {"empty", microseconds(90000), microseconds(90000)}};
  const std::vector<MpjpeSummary> s = ComputeMpjpePerPhase(f.predicted, f.truth, phases, MpjpeOptions());
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[0].name, "normal");
  EXPECT_EQ(s[0].num_truth_samples, 1);
  EXPECT_NEAR(*s[0].overall.mean_mm, 15.0 / 31.0, 1e-6);
  EXPECT_EQ(s[1].name, "occluded");
  EXPECT_EQ(s[1].num_truth_samples, 1);
  EXPECT_EQ(s[1].num_matched_samples, 0);
  EXPECT_FALSE(s[1].overall.mean_mm.has_value());
  EXPECT_DOUBLE_EQ(s[1].overall.coverage, 0.0);
  EXPECT_EQ(s[2].num_truth_samples, 0);
  EXPECT_DOUBLE_EQ(s[2].overall.coverage, 0.0);
}

TEST(Mpjpe, InvalidOptionsAndWindowsThrow) {
  const Fixture f;
  MpjpeOptions options;
  options.match_tolerance = microseconds(-1);
  EXPECT_THROW(ComputeMpjpe(f.predicted, f.truth, options), std::invalid_argument);
  options = MpjpeOptions();
  options.joint_mask = 0;
  EXPECT_THROW(ComputeMpjpe(f.predicted, f.truth, options), std::invalid_argument);
  EXPECT_THROW(
      ComputeMpjpe(
          f.predicted, f.truth, MpjpeOptions(), PhaseWindow{"bad", microseconds(5), microseconds(4)}),
      std::invalid_argument);
}

TEST(PoseSample, FromBodyMapsIntoMasterColour) {
  Body body;
  body.joint(JointId::kHead).position_mm = Eigen::Vector3f(100, 0, 2000);
  body.joint(JointId::kHead).confidence = Confidence::kLow;
  // 90 degrees about Y: (x, y, z) -> (z, y, -x); then +(0, 0, 500).
  const Rigid3d master_color_from_device(
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY())), Eigen::Vector3d(0, 0, 500));
  const PoseSample sample = PoseSampleFromBody(body, master_color_from_device, microseconds(42));
  EXPECT_EQ(sample.timestamp, microseconds(42));
  EXPECT_LT((sample.position_mm[Index(JointId::kHead)] - Eigen::Vector3f(2000, 0, 400)).norm(), 1e-3f);
  EXPECT_EQ(sample.confidence[Index(JointId::kHead)], Confidence::kLow);
  EXPECT_EQ(sample.confidence[Index(JointId::kPelvis)], Confidence::kNone);
}

TEST(PoseSample, FromFusedFramesSkipsFramesWithoutBody) {
  std::vector<FusedFrame> frames(3);
  frames[0].timestamp = microseconds(0);
  frames[0].bodies.emplace_back().joint(JointId::kNeck).confidence = Confidence::kMedium;
  frames[1].timestamp = microseconds(33333);
  frames[2].timestamp = microseconds(66666);
  frames[2].bodies.emplace_back().joint(JointId::kNeck).position_mm = Eigen::Vector3f(1, 2, 3);
  const std::vector<PoseSample> samples = PoseSamplesFromFused(frames);
  ASSERT_EQ(samples.size(), 2u);
  EXPECT_EQ(samples[0].confidence[Index(JointId::kNeck)], Confidence::kMedium);
  EXPECT_EQ(samples[1].timestamp, microseconds(66666));
  EXPECT_EQ(samples[1].position_mm[Index(JointId::kNeck)], Eigen::Vector3f(1, 2, 3));
}

AngleSeries MakeSeries(std::vector<std::string> names,
                       std::vector<std::vector<std::optional<double>>> values) {
  AngleSeries series;
  series.names = std::move(names);
  series.values_deg = std::move(values);
  for (std::size_t i = 0; i < series.values_deg.front().size(); ++i) {
    series.timestamps.push_back(microseconds(33333 * static_cast<std::int64_t>(i)));
  }
  return series;
}

TEST(AngleError, HandComputedRmsePerAngleAndPooled) {
  const AngleSeries truth =
      MakeSeries({"A", "B", "C"}, {{90.0, 100.0, std::nullopt}, {10.0, 20.0, 30.0}, {45.0, 45.0, 45.0}});
  const AngleSeries predicted =
      MakeSeries({"B", "A", "Z"}, {{14.0, 17.0, 30.0}, {93.0, std::nullopt, 50.0}, {1.0, 2.0, 3.0}});
  const AngleErrorSummary s = ComputeAngleError(predicted, truth, AngleErrorOptions());
  ASSERT_EQ(s.per_angle.size(), 3u);
  const AngleErrorStats& a = s.per_angle[0];
  EXPECT_EQ(a.name, "A");
  EXPECT_EQ(a.num_truth, 2);      // the truth leaves sample 2 undefined
  EXPECT_EQ(a.num_evaluated, 1);  // the prediction leaves sample 1 undefined
  EXPECT_DOUBLE_EQ(a.coverage, 0.5);
  EXPECT_NEAR(*a.rmse_deg, 3.0, 1e-9);
  const AngleErrorStats& b = s.per_angle[1];
  EXPECT_EQ(b.num_evaluated, 3);
  EXPECT_NEAR(*b.rmse_deg, std::sqrt(25.0 / 3.0), 1e-9);
  EXPECT_NEAR(*b.mean_abs_deg, 7.0 / 3.0, 1e-9);
  EXPECT_NEAR(*b.max_abs_deg, 4.0, 1e-9);
  const AngleErrorStats& c = s.per_angle[2];  // not predicted at all
  EXPECT_EQ(c.num_truth, 3);
  EXPECT_EQ(c.num_evaluated, 0);
  EXPECT_FALSE(c.rmse_deg.has_value());
  EXPECT_EQ(s.overall.num_truth, 8);
  EXPECT_EQ(s.overall.num_evaluated, 4);
  EXPECT_NEAR(*s.overall.rmse_deg, std::sqrt(34.0 / 4.0), 1e-9);

  const std::vector<AngleErrorSummary> phases = ComputeAngleErrorPerPhase(
      predicted,
      truth,
      {{"first", microseconds(0), microseconds(1)}, {"rest", microseconds(1), microseconds(100000)}},
      AngleErrorOptions());
  ASSERT_EQ(phases.size(), 2u);
  EXPECT_NEAR(*phases[0].per_angle[1].rmse_deg, 4.0, 1e-9);
  EXPECT_NEAR(*phases[1].per_angle[1].rmse_deg, std::sqrt(9.0 / 2.0), 1e-9);
  EXPECT_EQ(phases[1].per_angle[0].num_evaluated, 0);
}

TEST(AngleError, InconsistentSeriesThrow) {
  AngleSeries series = MakeSeries({"A"}, {{1.0, 2.0}});
  EXPECT_NO_THROW(series.Check());
  series.values_deg[0].pop_back();
  EXPECT_THROW(series.Check(), std::invalid_argument);
  AngleSeries duplicate = MakeSeries({"A", "A"}, {{1.0}, {2.0}});
  EXPECT_THROW(ComputeAngleError(duplicate, duplicate, AngleErrorOptions()), std::invalid_argument);
}

// --- one-pass evaluation: StreamingMatcher and the accumulators ---

// The same figures, bit for bit.
void ExpectSameStats(const PositionErrorStats& a, const PositionErrorStats& b, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.num_truth, b.num_truth);
  EXPECT_EQ(a.num_evaluated, b.num_evaluated);
  EXPECT_EQ(a.coverage, b.coverage);
  EXPECT_EQ(a.mean_mm, b.mean_mm);
  EXPECT_EQ(a.rms_mm, b.rms_mm);
  EXPECT_EQ(a.max_mm, b.max_mm);
}

void ExpectSameSummary(const MpjpeSummary& a, const MpjpeSummary& b) {
  SCOPED_TRACE(a.name);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.num_truth_samples, b.num_truth_samples);
  EXPECT_EQ(a.num_matched_samples, b.num_matched_samples);
  ExpectSameStats(a.overall, b.overall, "overall");
  for (int j = 0; j < kNumJoints; ++j)
    ExpectSameStats(a.per_joint[j], b.per_joint[j], "joint " + std::to_string(j));
}

void ExpectSameStats(const AngleErrorStats& a, const AngleErrorStats& b) {
  SCOPED_TRACE(a.name);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.num_truth, b.num_truth);
  EXPECT_EQ(a.num_evaluated, b.num_evaluated);
  EXPECT_EQ(a.coverage, b.coverage);
  EXPECT_EQ(a.rmse_deg, b.rmse_deg);
  EXPECT_EQ(a.mean_abs_deg, b.mean_abs_deg);
  EXPECT_EQ(a.max_abs_deg, b.max_abs_deg);
}

void ExpectSameSummary(const AngleErrorSummary& a, const AngleErrorSummary& b) {
  SCOPED_TRACE(a.name);
  EXPECT_EQ(a.name, b.name);
  ASSERT_EQ(a.per_angle.size(), b.per_angle.size());
  for (std::size_t i = 0; i < a.per_angle.size(); ++i) ExpectSameStats(a.per_angle[i], b.per_angle[i]);
  ExpectSameStats(a.overall, b.overall);
}

// A take of `n` truth samples at ~30 fps (jittered, some repeated times) and predictions sorted by
// time: jittered (some beyond the tolerance), with runs missing (gaps longer than the tolerance), pairs
// equally far before and after a truth time (ties), and repeated timestamps with other content.
struct RandomTake {
  std::vector<TruthPose> truth;
  std::vector<PoseSample> predicted;
  int ties = 0;      // truth times with two predictions equally far (within tolerance)
  int repeated = 0;  // predictions at the time of the previous one
  static constexpr microseconds kTolerance{3000};

  explicit RandomTake(int n, std::uint32_t seed) {
    std::mt19937 random(seed);
    std::uniform_int_distribution<int> jitter(-300, 300);
    std::uniform_int_distribution<int> offset(-4000, 4000);
    std::uniform_int_distribution<int> percent(0, 99);
    std::uniform_int_distribution<int> confidence(0, 3);
    std::normal_distribution<float> position(0.0f, 500.0f);
    std::normal_distribution<float> error(0.0f, 30.0f);
    for (int k = 0; k < n; ++k) {
      TruthPose t;
      t.timestamp = k % 47 == 46 ? truth.back().timestamp : microseconds(33333 * k + jitter(random));
      for (auto& p : t.position_mm) p = Eigen::Vector3f(position(random), position(random), position(random));
      truth.push_back(t);
    }
    const auto prediction_near = [&](const TruthPose& t, microseconds time) {
      PoseSample p;
      p.timestamp = time;
      for (int j = 0; j < kNumJoints; ++j) {
        p.position_mm[j] = t.position_mm[j] + Eigen::Vector3f(error(random), error(random), error(random));
        p.confidence[j] = static_cast<Confidence>(confidence(random));
      }
      return p;
    };
    for (int k = 0; k < n; ++k) {
      if ((k >= 100 && k < 110) || (k >= 200 && k < 203)) continue;  // gaps
      const TruthPose& t = truth[k];
      const int kind = percent(random);
      if (kind < 15) {  // a tie: 1500 us before and after
        predicted.push_back(prediction_near(t, t.timestamp - microseconds(1500)));
        predicted.push_back(prediction_near(t, t.timestamp + microseconds(1500)));
        ++ties;
      } else if (kind < 25) {  // repeated timestamp
        const microseconds time = t.timestamp + microseconds(offset(random));
        predicted.push_back(prediction_near(t, time));
        predicted.push_back(prediction_near(t, time));
        ++repeated;
      } else {
        predicted.push_back(prediction_near(t, t.timestamp + microseconds(offset(random))));
      }
    }
    std::stable_sort(predicted.begin(), predicted.end(), [](const PoseSample& a, const PoseSample& b) {
      return a.timestamp < b.timestamp;
    });
  }
};

// Overlapping windows, an empty one and one past the end.
std::vector<PhaseWindow> TestWindows() {
  return {{"first", microseconds(0), microseconds(3'000'000)},
          {"overlap", microseconds(2'000'000), microseconds(6'000'000)},
          {"empty", microseconds(5'000'000), microseconds(5'000'000)},
          {"late", microseconds(8'000'000), microseconds(20'000'000)}};
}

// Runs `predicted` through a StreamingMatcher for every truth time in order, calling
// add(truth index, match); returns the most predictions it held.
template <typename T, typename Add>
std::size_t StreamMatches(const std::vector<microseconds>& truth_times,
                          const std::vector<T>& predicted,
                          microseconds tolerance,
                          Add add) {
  StreamingMatcher<T> matcher(tolerance);
  std::size_t next = 0;
  std::size_t most_held = 0;
  for (std::size_t i = 0; i < truth_times.size(); ++i) {
    while (next < predicted.size() &&
           predicted[next].timestamp <= matcher.NeedsPredictionsUntil(truth_times[i])) {
      matcher.AddPrediction(predicted[next++]);
    }
    most_held = std::max(most_held, matcher.held());
    add(i, matcher.Match(truth_times[i]));
    most_held = std::max(most_held, matcher.held());
  }
  return most_held;
}

TEST(StreamingMpjpe, SameFiguresBitForBitAsTheWholeSeries) {
  const RandomTake take(300, 7);
  ASSERT_GT(take.ties, 10);
  ASSERT_GT(take.repeated, 5);
  MpjpeOptions options;
  options.match_tolerance = RandomTake::kTolerance;
  const std::vector<PhaseWindow> windows = TestWindows();

  MpjpeAccumulator accumulator(options, windows);
  std::vector<microseconds> truth_times;
  for (const TruthPose& t : take.truth) truth_times.push_back(t.timestamp);
  const std::size_t most_held = StreamMatches(
      truth_times, take.predicted, options.match_tolerance, [&](std::size_t i, const PoseSample* p) {
        accumulator.Add(take.truth[i], p);
      });
  EXPECT_LE(most_held, 4u);

  const MpjpeSummary whole = ComputeMpjpe(take.predicted, take.truth, options);
  ASSERT_GT(whole.num_matched_samples, 200);
  ASSERT_LT(whole.num_matched_samples, 300);  // jitter beyond the tolerance and gaps
  ExpectSameSummary(accumulator.All(), whole);
  const std::vector<MpjpeSummary> phases = accumulator.Phases();
  const std::vector<MpjpeSummary> whole_phases =
      ComputeMpjpePerPhase(take.predicted, take.truth, windows, options);
  ASSERT_EQ(phases.size(), windows.size());
  ASSERT_EQ(whole_phases.size(), windows.size());
  for (std::size_t w = 0; w < windows.size(); ++w) {
    ExpectSameSummary(phases[w], whole_phases[w]);
    ExpectSameSummary(phases[w], ComputeMpjpe(take.predicted, take.truth, options, windows[w]));
  }
  EXPECT_EQ(phases[2].num_truth_samples, 0);
  EXPECT_GT(phases[0].num_truth_samples, 0);
  EXPECT_GT(phases[1].num_truth_samples, 0);

  // A higher threshold and a joint mask take the same path.
  options.min_confidence = Confidence::kMedium;
  options.joint_mask = 0x00FF00F0u;
  MpjpeAccumulator masked(options, windows);
  StreamMatches(
      truth_times, take.predicted, options.match_tolerance, [&](std::size_t i, const PoseSample* p) {
        masked.Add(take.truth[i], p);
      });
  ExpectSameSummary(masked.All(), ComputeMpjpe(take.predicted, take.truth, options));
  const std::vector<MpjpeSummary> masked_phases =
      ComputeMpjpePerPhase(take.predicted, take.truth, windows, options);
  for (std::size_t w = 0; w < windows.size(); ++w) ExpectSameSummary(masked.Phases()[w], masked_phases[w]);
}

TEST(StreamingMpjpe, PooledSumsFollowTruthThenJointOrder) {
  // Errors 1 and 2^53 (joint 1 of sample 0), then 1 and 1: summed sample by sample, joint by joint,
  // 2^53 + 1 rounds to 2^53 (ties to even) every time: the sum stays 2^53. Summed joint by joint it would be
  // 2^53 + 4. The mean tells them apart.
  const float big = std::ldexp(1.0f, 53);
  std::vector<TruthPose> truth(2);
  truth[1].timestamp = microseconds(33333);
  std::vector<PoseSample> predicted(2);
  for (int k = 0; k < 2; ++k) {
    predicted[k].timestamp = truth[k].timestamp;
    predicted[k].confidence.fill(Confidence::kHigh);
    predicted[k].position_mm[0] = Eigen::Vector3f(1, 0, 0);
    predicted[k].position_mm[1] = Eigen::Vector3f(k == 0 ? big : 1.0f, 0, 0);
  }
  MpjpeOptions options;
  options.joint_mask = 0x3u;
  const MpjpeSummary s = ComputeMpjpe(predicted, truth, options);
  ASSERT_EQ(s.overall.num_evaluated, 4);
  EXPECT_EQ(*s.overall.mean_mm, std::ldexp(1.0, 51));
  EXPECT_EQ(*s.overall.max_mm, std::ldexp(1.0, 53));
  EXPECT_EQ(*s.per_joint[1].mean_mm, (std::ldexp(1.0, 53) + 1.0) / 2.0);
}

struct AngleSample {
  microseconds timestamp{0};
  std::vector<std::optional<double>> values;  // in the predicted series' name order
};

TEST(StreamingAngleError, SameFiguresBitForBitAsTheWholeSeries) {
  const RandomTake take(300, 11);
  std::mt19937 random(5);
  std::uniform_real_distribution<double> angle(0.0, 180.0);
  std::uniform_int_distribution<int> percent(0, 99);
  const auto maybe = [&](int undefined_percent) -> std::optional<double> {
    if (percent(random) < undefined_percent) return std::nullopt;
    return angle(random);
  };
  AngleSeries truth;
  truth.names = {"A", "B", "C", "D", "E"};
  truth.values_deg.resize(truth.names.size());
  for (const TruthPose& t : take.truth) {
    truth.timestamps.push_back(t.timestamp);
    for (auto& row : truth.values_deg) row.push_back(maybe(10));
  }
  AngleSeries predicted;
  predicted.names = {"D", "B", "X", "A"};  // C and E are not predicted, X is not in the truth
  predicted.values_deg.resize(predicted.names.size());
  std::vector<AngleSample> stream;
  for (const PoseSample& p : take.predicted) {
    predicted.timestamps.push_back(p.timestamp);
    AngleSample& sample = stream.emplace_back();
    sample.timestamp = p.timestamp;
    for (auto& row : predicted.values_deg) {
      row.push_back(maybe(20));
      sample.values.push_back(row.back());
    }
  }
  AngleErrorOptions options;
  options.match_tolerance = RandomTake::kTolerance;
  const std::vector<PhaseWindow> windows = TestWindows();

  AngleErrorAccumulator accumulator(truth.names, predicted.names, options, windows);
  std::vector<std::optional<double>> values(truth.names.size());
  const std::size_t most_held = StreamMatches(
      truth.timestamps, stream, options.match_tolerance, [&](std::size_t i, const AngleSample* p) {
        for (std::size_t a = 0; a < truth.names.size(); ++a) values[a] = truth.values_deg[a][i];
        accumulator.Add(truth.timestamps[i], values, p ? &p->values : nullptr);
      });
  EXPECT_LE(most_held, 4u);

  const AngleErrorSummary whole = ComputeAngleError(predicted, truth, options);
  ASSERT_GT(whole.overall.num_evaluated, 500);
  EXPECT_EQ(whole.per_angle[2].num_evaluated, 0);
  EXPECT_GT(whole.per_angle[2].num_truth, 0);
  ExpectSameSummary(accumulator.All(), whole);
  const std::vector<AngleErrorSummary> phases = accumulator.Phases();
  const std::vector<AngleErrorSummary> whole_phases =
      ComputeAngleErrorPerPhase(predicted, truth, windows, options);
  ASSERT_EQ(phases.size(), windows.size());
  ASSERT_EQ(whole_phases.size(), windows.size());
  for (std::size_t w = 0; w < windows.size(); ++w) {
    ExpectSameSummary(phases[w], whole_phases[w]);
    ExpectSameSummary(phases[w], ComputeAngleError(predicted, truth, options, windows[w]));
  }
  EXPECT_EQ(phases[2].overall.num_truth, 0);
  EXPECT_GT(phases[1].overall.num_evaluated, 0);
}

TEST(StreamingAngleError, PooledSumsGoSampleBySample) {
  // Errors: angle A 1, 1; angle B 2^53, 1. Sample by sample, each sample's angles in order (what a
  // one-pass accumulator can do in bounded memory): 1 + 2^53 + 1 + 1 = 2^53 (ties to even); angle by
  // angle (kinmocap before the streaming evaluation) it was 1 + 1 + 2^53 + 1 = 2^53 + 4.
  const double big = std::ldexp(1.0, 53);
  const AngleSeries truth = MakeSeries({"A", "B"}, {{0.0, 0.0}, {0.0, 0.0}});
  const AngleSeries predicted = MakeSeries({"A", "B"}, {{1.0, 1.0}, {big, 1.0}});
  const AngleErrorSummary s = ComputeAngleError(predicted, truth, AngleErrorOptions());
  ASSERT_EQ(s.overall.num_evaluated, 4);
  EXPECT_EQ(*s.overall.mean_abs_deg, std::ldexp(1.0, 51));
  AngleErrorAccumulator accumulator(truth.names, predicted.names, AngleErrorOptions(), {});
  for (std::size_t i = 0; i < 2; ++i) {
    const std::vector<std::optional<double>> t = {truth.values_deg[0][i], truth.values_deg[1][i]};
    const std::vector<std::optional<double>> p = {predicted.values_deg[0][i], predicted.values_deg[1][i]};
    accumulator.Add(truth.timestamps[i], t, &p);
  }
  ExpectSameSummary(accumulator.All(), s);
}

TEST(StreamingMatcher, TiesGoToTheEarlierPredictionThenTheFirstAdded) {
  struct Item {
    microseconds timestamp{0};
    int id = 0;
  };
  StreamingMatcher<Item> matcher(microseconds(500));
  EXPECT_EQ(matcher.NeedsPredictionsUntil(microseconds(1000)), microseconds(1500));
  matcher.AddPrediction({microseconds(600), 1});
  matcher.AddPrediction({microseconds(1400), 2});
  matcher.AddPrediction({microseconds(1400), 3});  // never matched: 2 is first at this time
  ASSERT_NE(matcher.Match(microseconds(1000)), nullptr);
  EXPECT_EQ(matcher.Match(microseconds(1000))->id, 1);  // equally far: the earlier
  EXPECT_EQ(matcher.Match(microseconds(1100))->id, 2);
  EXPECT_EQ(matcher.Match(microseconds(1400))->id, 2);
  EXPECT_EQ(matcher.Match(microseconds(1900))->id, 2);    // exactly at the tolerance
  EXPECT_EQ(matcher.Match(microseconds(1901)), nullptr);  // beyond it
  EXPECT_EQ(matcher.held(), 0u);
  matcher.AddPrediction({microseconds(2000), 4});
  matcher.AddPrediction({microseconds(2000), 5});
  matcher.AddPrediction({microseconds(2100), 6});
  EXPECT_EQ(matcher.Match(microseconds(2000))->id, 4);
  EXPECT_EQ(matcher.Match(microseconds(2049))->id, 4);
  EXPECT_EQ(matcher.Match(microseconds(2050))->id, 4);  // a tie
  EXPECT_EQ(matcher.Match(microseconds(2051))->id, 6);

  // The whole-series matching picks the same.
  const std::vector<TruthPose> truth = {MakeTruth(microseconds(1000))};
  PoseSample early = PredictionFrom(truth[0], microseconds(600));
  PoseSample late = PredictionFrom(truth[0], microseconds(1400));
  for (auto& p : early.position_mm) p += Eigen::Vector3f(3, 0, 0);
  MpjpeOptions options;
  options.match_tolerance = microseconds(400);
  EXPECT_NEAR(*ComputeMpjpe({early, late}, truth, options).overall.mean_mm, 3.0, 1e-6);
}

TEST(StreamingMatcher, HoldsOnlyAFewPredictionsOverALongTake) {
  StreamingMatcher<PoseSample> matcher(microseconds(1000));
  std::int64_t next = 0;
  std::size_t most_held = 0;
  int matched = 0;
  for (std::int64_t k = 0; k < 100'000; ++k) {  // almost an hour at 30 fps
    const microseconds t(33333 * k);
    while (microseconds(33333 * next + 200) <= matcher.NeedsPredictionsUntil(t)) {
      PoseSample p;
      p.timestamp = microseconds(33333 * next++ + 200);
      matcher.AddPrediction(p);
    }
    if (matcher.Match(t) != nullptr) ++matched;
    most_held = std::max(most_held, matcher.held());
  }
  EXPECT_EQ(matched, 100'000);
  EXPECT_LE(most_held, 2u);
}

TEST(StreamingMatcher, OutOfOrderInputThrows) {
  StreamingMatcher<PoseSample> matcher(microseconds(1000));
  PoseSample p;
  p.timestamp = microseconds(5000);
  matcher.AddPrediction(p);
  p.timestamp = microseconds(4999);
  EXPECT_THROW(matcher.AddPrediction(p), std::invalid_argument);
  EXPECT_NE(matcher.Match(microseconds(5000)), nullptr);
  EXPECT_THROW(matcher.Match(microseconds(4000)), std::invalid_argument);
  EXPECT_THROW(StreamingMatcher<PoseSample>(microseconds(-1)), std::invalid_argument);
}

TEST(Accumulators, InvalidOptionsWindowsAndSizesThrow) {
  MpjpeOptions options;
  options.joint_mask = 0;
  EXPECT_THROW(MpjpeAccumulator(options, {}), std::invalid_argument);
  const std::vector<PhaseWindow> bad = {{"bad", microseconds(5), microseconds(4)}};
  EXPECT_THROW(MpjpeAccumulator(MpjpeOptions(), bad), std::invalid_argument);
  EXPECT_THROW(ComputeMpjpePerPhase({}, {}, bad, MpjpeOptions()), std::invalid_argument);
  AngleErrorOptions angle_options;
  angle_options.match_tolerance = microseconds(-1);
  EXPECT_THROW(AngleErrorAccumulator({"A"}, {"A"}, angle_options, {}), std::invalid_argument);
  EXPECT_THROW(AngleErrorAccumulator({"A", "A"}, {"A"}, AngleErrorOptions(), {}), std::invalid_argument);
  EXPECT_THROW(AngleErrorAccumulator({"A"}, {"B", "B"}, AngleErrorOptions(), {}), std::invalid_argument);
  EXPECT_THROW(AngleErrorAccumulator({"A"}, {"A"}, AngleErrorOptions(), bad), std::invalid_argument);
  AngleErrorAccumulator accumulator({"A", "B"}, {"A"}, AngleErrorOptions(), {});
  const std::vector<std::optional<double>> one = {1.0};
  const std::vector<std::optional<double>> two = {1.0, 2.0};
  EXPECT_THROW(accumulator.Add(microseconds(0), one, &one), std::invalid_argument);
  EXPECT_THROW(accumulator.Add(microseconds(0), two, &two), std::invalid_argument);
  EXPECT_NO_THROW(accumulator.Add(microseconds(0), two, &one));
  EXPECT_NO_THROW(accumulator.Add(microseconds(0), two, nullptr));
  const AngleErrorSummary s = accumulator.All();
  EXPECT_EQ(s.per_angle[0].num_evaluated, 1);
  EXPECT_EQ(s.per_angle[1].num_truth, 2);
  EXPECT_EQ(s.per_angle[1].num_evaluated, 0);
  EXPECT_EQ(s.overall.num_truth, 4);
}

TEST(ExtrinsicError, TranslationAndRotationDistances) {
  const Rigid3d truth(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())),
                      Eigen::Vector3d(1500, -200, 300));
  const Eigen::Quaterniond off(Eigen::AngleAxisd(2.0 * M_PI / 180.0, Eigen::Vector3d(0, 1, 1).normalized()));
  const Rigid3d estimated(off * truth.rotation, truth.translation_mm + Eigen::Vector3d(3, 0, -4));
  const ExtrinsicError error = ComputeExtrinsicError(estimated, truth);
  EXPECT_NEAR(error.translation_mm, 5.0, 1e-9);
  EXPECT_NEAR(error.rotation_deg, 2.0, 1e-9);

  const Eigen::Quaterniond tiny(Eigen::AngleAxisd(1e-3 * M_PI / 180.0, Eigen::Vector3d::UnitX()));
  EXPECT_NEAR(ComputeExtrinsicError(Rigid3d(tiny * truth.rotation, truth.translation_mm), truth).rotation_deg,
              1e-3,
              1e-9);
  // The sign of the quaternion does not matter.
  const Rigid3d negated(Eigen::Quaterniond(-truth.rotation.coeffs()), truth.translation_mm);
  EXPECT_NEAR(ComputeExtrinsicError(negated, truth).rotation_deg, 0.0, 1e-9);
}

}  // namespace
}  // namespace kinmocap
