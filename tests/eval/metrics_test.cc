#include "kinmocap/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <gtest/gtest.h>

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
