#include "kinmocap/eval/people_metrics.h"

#include <cmath>
#include <gtest/gtest.h>

namespace kinmocap {
namespace {

// A simple upright skeleton: joint j at (j*20, 0, 1000) + offset (not anatomical; only distances matter).
std::array<Eigen::Vector3f, kNumJoints> Skeleton(const Eigen::Vector3f& offset) {
  std::array<Eigen::Vector3f, kNumJoints> p{};
  for (int j = 0; j < kNumJoints; ++j) p[j] = Eigen::Vector3f(20.0f * j, 10.0f * (j % 3), 1000.0f) + offset;
  return p;
}

PredictedBody Body(std::uint32_t id,
                   const std::array<Eigen::Vector3f, kNumJoints>& p,
                   const Eigen::Vector3f& error) {
  PredictedBody b;
  b.id = id;
  for (int j = 0; j < kNumJoints; ++j) {
    b.position_mm[j] = p[j] + error;
    b.confidence[j] = Confidence::kMedium;
  }
  return b;
}

const Eigen::Vector3f kPersonA(0, 0, 0);
const Eigen::Vector3f kPersonB(2000, 0, 0);

std::vector<TruthPeopleSample> TwoPeople(int frames) {
  std::vector<TruthPeopleSample> truth;
  for (int f = 0; f < frames; ++f) {
    TruthPeopleSample s;
    s.timestamp = std::chrono::microseconds(33'333 * f);
    s.position_mm = {Skeleton(kPersonA), Skeleton(kPersonB)};
    s.tracked = {true, true};
    truth.push_back(s);
  }
  return truth;
}

TEST(PeopleMetricsTest, ExactOutputHasZeroErrorAndNoSwitches) {
  const auto truth = TwoPeople(10);
  std::vector<PredictedFrame> predicted;
  for (const auto& s : truth) {
    predicted.push_back(
        {s.timestamp, {Body(7, s.position_mm[1], {0, 0, 0}), Body(3, s.position_mm[0], {0, 0, 0})}});
  }
  const PeopleEvaluation e = EvaluatePeople(predicted, truth, {});
  EXPECT_EQ(e.num_frames, 10);
  ASSERT_TRUE(e.overall.mean_mm);
  EXPECT_NEAR(*e.overall.mean_mm, 0.0, 1e-4);
  EXPECT_DOUBLE_EQ(e.overall.coverage, 1.0);
  EXPECT_EQ(e.id_switches, 0);
  EXPECT_EQ(e.duplicate_frames, 0);
  EXPECT_EQ(e.missed_person_frames, 0);
  ASSERT_TRUE(e.angle_rmse_deg);
  EXPECT_NEAR(*e.angle_rmse_deg, 0.0, 1e-3);
  ASSERT_TRUE(e.jitter_mm_per_frame2);
  EXPECT_NEAR(*e.jitter_mm_per_frame2, 0.0, 1e-4);
}

TEST(PeopleMetricsTest, ConstantOffsetIsErrorNotJitterAlternatingNoiseIsJitter) {
  const auto truth = TwoPeople(6);
  std::vector<PredictedFrame> predicted;
  for (std::size_t f = 0; f < truth.size(); ++f) {
    const float sign = f % 2 == 0 ? 1.0f : -1.0f;
    predicted.push_back(
        {truth[f].timestamp,
         {Body(1, truth[f].position_mm[0], {30, 0, 0}), Body(2, truth[f].position_mm[1], {0, sign * 5, 0})}});
  }
  const PeopleEvaluation e = EvaluatePeople(predicted, truth, {});
  ASSERT_TRUE(e.overall.mean_mm);
  EXPECT_NEAR(*e.overall.mean_mm, (30.0 + 5.0) / 2.0, 1e-3);
  // Person A: constant error, jitter 0; person B: errors +5, -5, +5 -> |5 + 10 + 5| = 20 per sample.
  ASSERT_TRUE(e.jitter_mm_per_frame2);
  EXPECT_NEAR(*e.jitter_mm_per_frame2, (0.0 + 20.0) / 2.0, 1e-3);
  EXPECT_EQ(e.per_group[static_cast<int>(JointGroup::kHead)].num_evaluated, 2 * 6 * 6);
}

TEST(PeopleMetricsTest, CountsIdSwitchesDuplicatesAndMisses) {
  const auto truth = TwoPeople(6);
  std::vector<PredictedFrame> predicted;
  for (std::size_t f = 0; f < truth.size(); ++f) {
    PredictedFrame frame{truth[f].timestamp, {}};
    // Ids swap between frames 2 and 3; frame 4 adds a second body on person A; frame 5 misses B.
    const bool swapped = f >= 3;
    frame.bodies.push_back(Body(swapped ? 2 : 1, truth[f].position_mm[0], {10, 0, 0}));
    if (f != 5) frame.bodies.push_back(Body(swapped ? 1 : 2, truth[f].position_mm[1], {10, 0, 0}));
    if (f == 4) frame.bodies.push_back(Body(9, truth[f].position_mm[0], {0, 120, 0}));
    predicted.push_back(frame);
  }
  const PeopleEvaluation e = EvaluatePeople(predicted, truth, {});
  EXPECT_EQ(e.id_switches, 2);
  EXPECT_EQ(e.duplicate_frames, 1);
  EXPECT_EQ(e.unmatched_bodies, 1);
  EXPECT_EQ(e.missed_person_frames, 1);
  EXPECT_EQ(e.person_frames_tracked, 12);
  EXPECT_NEAR(e.overall.coverage, 11.0 / 12.0, 1e-9);
}

TEST(PeopleMetricsTest, GateKeepsFarBodiesUnmatchedAndUntrackedPeopleOutOfCoverage) {
  auto truth = TwoPeople(3);
  for (auto& s : truth) s.tracked[1] = false;
  std::vector<PredictedFrame> predicted;
  for (const auto& s : truth) predicted.push_back({s.timestamp, {Body(1, s.position_mm[0], {0, 0, 900})}});
  const PeopleEvaluation e = EvaluatePeople(predicted, truth, {});
  EXPECT_FALSE(e.overall.mean_mm.has_value());
  EXPECT_EQ(e.missed_person_frames, 3);
  EXPECT_EQ(e.person_frames_tracked, 3);
  EXPECT_EQ(e.unmatched_bodies, 3);
  PeopleMetricsOptions bad;
  bad.gate_mm = 0.0;
  EXPECT_THROW(EvaluatePeople(predicted, truth, bad), std::invalid_argument);
}

TEST(PeopleMetricsTest, FramesWithoutTruthAreNotCompared) {
  const auto truth = TwoPeople(3);
  std::vector<PredictedFrame> predicted = {{std::chrono::microseconds(15'000), {}}};
  EXPECT_EQ(EvaluatePeople(predicted, truth, {}).num_frames, 0);
}

}  // namespace
}  // namespace kinmocap

namespace kinmocap {
namespace {

TEST(PeopleMetricsLagTest, DelayedOutputOfAMovingPersonGivesItsDelay) {
  // A person moving at 1 m/s along x; the output shows where it was 20 ms earlier.
  std::vector<TruthPeopleSample> truth;
  std::vector<PredictedFrame> predicted;
  for (int f = 0; f < 30; ++f) {
    const double t_s = f / 30.0;
    TruthPeopleSample s;
    s.timestamp = std::chrono::microseconds(static_cast<std::int64_t>(t_s * 1e6));
    s.position_mm = {Skeleton(Eigen::Vector3f(static_cast<float>(1000.0 * t_s), 0, 0))};
    s.tracked = {true};
    truth.push_back(s);
    predicted.push_back(
        {s.timestamp,
         {Body(1, Skeleton(Eigen::Vector3f(static_cast<float>(1000.0 * (t_s - 0.020)), 0, 0)), {0, 0, 0})}});
  }
  const PeopleEvaluation e = EvaluatePeople(predicted, truth, {});
  ASSERT_TRUE(e.lag_ms);
  EXPECT_NEAR(*e.lag_ms, 20.0, 0.05);
  EXPECT_EQ(e.lag_samples, 28);
}

}  // namespace
}  // namespace kinmocap
