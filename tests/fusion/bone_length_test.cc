#include "kinmocap/fusion/bone_length.h"

#include "filter/filter_signals.h"

#include <cmath>
#include <gtest/gtest.h>
#include <iostream>
#include <random>

namespace kinmocap {
namespace {

using testing::StandingBody;

BoneLengths TrueLengths(const FusedBody& body) {
  BoneLengths lengths{};
  for (int b = 0; b < kNumBones; ++b)
    lengths[static_cast<std::size_t>(b)] = *BoneLengthSample(body, b, Confidence::kLow);
  return lengths;
}

// The standing body with independent Gaussian noise (sigma_mm per axis) on every joint.
FusedBody NoisyBody(const FusedBody& truth, double sigma_mm, std::mt19937& rng) {
  std::normal_distribution<float> gauss(0.0f, static_cast<float>(sigma_mm));
  FusedBody body = truth;
  for (FusedJoint& j : body.joints) j.position_mm += Eigen::Vector3f(gauss(rng), gauss(rng), gauss(rng));
  return body;
}

double MaxLengthError(const FusedBody& body, const BoneLengths& lengths) {
  double worst = 0.0;
  for (int b = 0; b < kNumBones; ++b) {
    if (const std::optional<float> l = BoneLengthSample(body, b, Confidence::kLow)) {
      worst = std::max(worst, std::abs(static_cast<double>(*l) - lengths[static_cast<std::size_t>(b)]));
    }
  }
  return worst;
}

double MeanLengthError(const FusedBody& body, const BoneLengths& lengths) {
  double sum = 0.0;
  for (int b = 0; b < kNumBones; ++b) {
    sum += std::abs(static_cast<double>(*BoneLengthSample(body, b, Confidence::kLow)) -
                    lengths[static_cast<std::size_t>(b)]);
  }
  return sum / kNumBones;
}

double Mpjpe(const FusedBody& body, const FusedBody& truth) {
  double sum = 0.0;
  for (int j = 0; j < kNumJoints; ++j) {
    sum += (body.joints[static_cast<std::size_t>(j)].position_mm -
            truth.joints[static_cast<std::size_t>(j)].position_mm)
               .norm();
  }
  return sum / kNumJoints;
}

TEST(BoneLengthOptions, CheckRejectsInvalidFields) {
  EXPECT_NO_THROW(BoneLengthOptions().Check());
  auto expect_invalid = [](auto mutate) {
    BoneLengthOptions options;
    mutate(options);
    EXPECT_THROW(options.Check(), std::invalid_argument);
  };
  expect_invalid([](BoneLengthOptions& o) { o.min_confidence = Confidence::kNone; });
  expect_invalid([](BoneLengthOptions& o) { o.window_frames = 0; });
  expect_invalid([](BoneLengthOptions& o) { o.min_samples = 0; });
  expect_invalid([](BoneLengthOptions& o) { o.min_samples = o.window_frames + 1; });
  expect_invalid([](BoneLengthOptions& o) { o.update_interval_frames = 0; });
  expect_invalid([](BoneLengthOptions& o) { o.iterations = 0; });
  expect_invalid([](BoneLengthOptions& o) { o.max_relative_correction = 0.0; });
}

TEST(BoneLengthSample, NeedsBothJointsAtTheThreshold) {
  FusedBody body = StandingBody(Eigen::Vector3d(0, 0, 2000));
  const int forearm = Index(JointId::kWristLeft) - 1;  // Bones() is in child index order
  ASSERT_EQ(Bones()[static_cast<std::size_t>(forearm)].child, JointId::kWristLeft);
  ASSERT_TRUE(BoneLengthSample(body, forearm, Confidence::kMedium).has_value());
  EXPECT_NEAR(
      *BoneLengthSample(body, forearm, Confidence::kMedium), std::sqrt(250.0 * 250.0 + 30.0 * 30.0), 1e-3);
  body.joint(JointId::kElbowLeft).confidence = Confidence::kLow;
  EXPECT_FALSE(BoneLengthSample(body, forearm, Confidence::kMedium).has_value());
  EXPECT_TRUE(BoneLengthSample(body, forearm, Confidence::kLow).has_value());
  EXPECT_THROW(BoneLengthSample(body, kNumBones, Confidence::kLow), std::invalid_argument);
}

TEST(MedianBoneLengths, IgnoresOutliersAndLowConfidence) {
  const FusedBody truth = StandingBody(Eigen::Vector3d(100, 0, 2500));
  const BoneLengths expected = TrueLengths(truth);
  std::mt19937 rng(3);
  std::vector<FusedBody> bodies;
  for (int i = 0; i < 200; ++i) {
    FusedBody body = NoisyBody(truth, 3.0, rng);
    if (i % 5 == 0)
      body.joint(JointId::kHandLeft).position_mm += Eigen::Vector3f(300, 0, 0);  // 20 % gross errors
    if (i % 7 == 0) {
      body.joint(JointId::kKneeRight).position_mm += Eigen::Vector3f(0, 500, 0);
      body.joint(JointId::kKneeRight).confidence = Confidence::kLow;  // not sampled at MEDIUM
    }
    bodies.push_back(body);
  }
  std::vector<const FusedBody*> pointers;
  for (const FusedBody& b : bodies) pointers.push_back(&b);
  const BoneLengths lengths = MedianBoneLengths(pointers, BoneLengthOptions());
  for (int b = 0; b < kNumBones; ++b) {
    EXPECT_NEAR(lengths[static_cast<std::size_t>(b)], expected[static_cast<std::size_t>(b)], 3.0)
        << JointName(Bones()[static_cast<std::size_t>(b)].child);
  }
  // Too few samples: unknown.
  BoneLengthOptions strict;
  strict.min_samples = 201;
  strict.window_frames = 300;
  EXPECT_EQ(MedianBoneLengths(pointers, strict)[0], 0.0f);
}

TEST(AdjustBoneLengths, ConsistentSkeletonIsUnchanged) {
  const FusedBody body = StandingBody(Eigen::Vector3d(-200, 50, 3000),
                                      Eigen::AngleAxisd(0.8, Eigen::Vector3d::UnitY()).toRotationMatrix());
  FusedBody adjusted = body;
  const BoneAdjustResult result = AdjustBoneLengths(TrueLengths(body), BoneLengthOptions(), &adjusted);
  EXPECT_EQ(result.num_adjusted, kNumBones);
  EXPECT_EQ(result.num_skipped, 0);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_LT((adjusted.joints[static_cast<std::size_t>(j)].position_mm -
               body.joints[static_cast<std::size_t>(j)].position_mm)
                  .norm(),
              1e-3);
  }
}

TEST(AdjustBoneLengths, MatchesTheTargetLengthsOfANoisySkeleton) {
  const FusedBody truth = StandingBody(Eigen::Vector3d(0, 0, 2500));
  const BoneLengths lengths = TrueLengths(truth);
  std::mt19937 rng(5);
  FusedBody body = NoisyBody(truth, 5.0, rng);
  const FusedBody before = body;
  const BoneAdjustResult result = AdjustBoneLengths(lengths, BoneLengthOptions(), &body);
  EXPECT_EQ(result.num_adjusted, kNumBones);
  EXPECT_LT(MeanLengthError(body, lengths), 0.1 * MeanLengthError(before, lengths));
  EXPECT_LT(Mpjpe(body, truth), Mpjpe(before, truth));
  // More sweeps converge to the exact lengths.
  BoneLengthOptions many;
  many.iterations = 60;
  FusedBody converged = before;
  AdjustBoneLengths(lengths, many, &converged);
  EXPECT_LT(MaxLengthError(converged, lengths), 0.05) << "before: " << MaxLengthError(before, lengths);
  // Confidences, orientations and provenance untouched.
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_EQ(body.joints[static_cast<std::size_t>(j)].confidence,
              before.joints[static_cast<std::size_t>(j)].confidence);
    EXPECT_EQ(body.joints[static_cast<std::size_t>(j)].contributing_devices,
              before.joints[static_cast<std::size_t>(j)].contributing_devices);
    EXPECT_EQ(body.joints[static_cast<std::size_t>(j)].orientation.coeffs(),
              before.joints[static_cast<std::size_t>(j)].orientation.coeffs());
  }
}

TEST(AdjustBoneLengths, LowConfidenceJointAbsorbsTheCorrection) {
  const FusedBody truth = StandingBody(Eigen::Vector3d(0, 0, 2500));
  const BoneLengths lengths = TrueLengths(truth);
  // The elbow pushed 20 mm along the upper arm: upper arm too long, forearm too short.
  const Eigen::Vector3f along =
      (truth.joint(JointId::kElbowRight).position_mm - truth.joint(JointId::kShoulderRight).position_mm)
          .normalized();
  auto moved = [&](Confidence elbow_confidence) {
    FusedBody body = truth;
    body.joint(JointId::kElbowRight).position_mm += 20.0f * along;
    body.joint(JointId::kElbowRight).confidence = elbow_confidence;
    const FusedBody before = body;
    BoneLengthOptions options;
    options.iterations = 20;
    AdjustBoneLengths(lengths, options, &body);
    EXPECT_LT(MaxLengthError(body, lengths), 0.5);  // of a 20 mm error
    std::array<double, 3> distance{};
    const JointId joints[3] = {JointId::kShoulderRight, JointId::kElbowRight, JointId::kWristRight};
    for (int k = 0; k < 3; ++k)
      distance[static_cast<std::size_t>(k)] =
          (body.joint(joints[k]).position_mm - before.joint(joints[k]).position_mm).norm();
    return distance;
  };
  const std::array<double, 3> low = moved(Confidence::kLow);
  EXPECT_GT(low[1], 15.0);  // the LOW elbow goes most of the way back
  EXPECT_LT(low[0], 3.0);
  EXPECT_LT(low[2], 3.0);
  const std::array<double, 3> medium = moved(Confidence::kMedium);
  EXPECT_LT(medium[1], low[1]);  // equally confident: the neighbours share the correction
  EXPECT_GT(medium[0] + medium[2], 2.0 * (low[0] + low[2]));
}

TEST(AdjustBoneLengths, LeavesNoneJointsUnknownBonesAndGrossErrorsAlone) {
  const FusedBody truth = StandingBody(Eigen::Vector3d(0, 0, 2500));
  BoneLengths lengths = TrueLengths(truth);
  FusedBody body = truth;
  body.joint(JointId::kHandLeft) = FusedJoint();                              // NONE, at the origin
  body.joint(JointId::kKneeLeft).position_mm += Eigen::Vector3f(0, -300, 0);  // gross error
  lengths[static_cast<std::size_t>(Index(JointId::kNeck) - 1)] = 0.0f;        // unknown neck
  body.joint(JointId::kNeck).position_mm += Eigen::Vector3f(0, 15, 0);
  const FusedBody before = body;
  const BoneAdjustResult result = AdjustBoneLengths(lengths, BoneLengthOptions(), &body);
  EXPECT_EQ(body.joint(JointId::kHandLeft).position_mm, Eigen::Vector3f::Zero());
  EXPECT_EQ(body.joint(JointId::kHandLeft).confidence, Confidence::kNone);
  // Hip-knee (+300 of 420) and knee-ankle (-300 of 400): both > 50 % off, left alone.
  EXPECT_EQ(result.num_skipped, 2);
  EXPECT_EQ(result.num_adjusted, kNumBones - 2 /*hand, handtip*/ - 2 /*knee*/ - 1 /*neck*/);
  EXPECT_LT(
      (body.joint(JointId::kKneeLeft).position_mm - before.joint(JointId::kKneeLeft).position_mm).norm(),
      1e-3);
  EXPECT_THROW(AdjustBoneLengths(lengths, BoneLengthOptions(), nullptr), std::invalid_argument);
}

TEST(AdjustBoneLengths, SigmaMobilityWeighsTheJointsByTheirUncertainty) {
  // Every joint's noise drawn with its own sigma (5 or 25 mm per axis) and that sigma reported:
  // the sigma-weighted projection moves the uncertain joints most, so it lands nearer the truth than
  // the confidence rule (all joints MEDIUM: even split).
  const FusedBody truth = StandingBody(Eigen::Vector3d(0, 0, 2500));
  const BoneLengths lengths = TrueLengths(truth);
  std::mt19937 rng(11);
  std::bernoulli_distribution uncertain(0.3);
  BoneLengthOptions by_confidence;
  by_confidence.iterations = 8;
  BoneLengthOptions by_sigma = by_confidence;
  by_sigma.mobility = BoneMobility::kSigma;
  double raw = 0.0, confidence = 0.0, sigma = 0.0;
  const int kTrials = 200;
  for (int t = 0; t < kTrials; ++t) {
    FusedBody body = truth;
    for (FusedJoint& j : body.joints) {
      j.sigma_mm = uncertain(rng) ? 25.0f : 5.0f;
      std::normal_distribution<float> gauss(0.0f, j.sigma_mm);
      j.position_mm += Eigen::Vector3f(gauss(rng), gauss(rng), gauss(rng));
    }
    FusedBody a = body;
    FusedBody b = body;
    AdjustBoneLengths(lengths, by_confidence, &a);
    AdjustBoneLengths(lengths, by_sigma, &b);
    raw += Mpjpe(body, truth) / kTrials;
    confidence += Mpjpe(a, truth) / kTrials;
    sigma += Mpjpe(b, truth) / kTrials;
  }
  std::cout << "[figures] MPJPE with 30 % of joints at 25 mm, the rest 5 mm: raw " << raw
            << ", confidence rule " << confidence << ", sigma-weighted " << sigma << " mm\n";
  EXPECT_LT(confidence, raw);
  EXPECT_LT(sigma, 0.9 * confidence);
  // Without a sigma on a joint the bone falls back to the confidence rule.
  FusedBody no_sigma = NoisyBody(truth, 5.0, rng);
  FusedBody c = no_sigma;
  AdjustBoneLengths(lengths, by_confidence, &no_sigma);
  AdjustBoneLengths(lengths, by_sigma, &c);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_EQ(c.joints[static_cast<std::size_t>(j)].position_mm,
              no_sigma.joints[static_cast<std::size_t>(j)].position_mm);
  }
}

TEST(BoneLengthKeeper, HoldsEachPersonsOwnLengthsAndForgetsAbsentPeople) {
  BoneLengthOptions options;
  options.window_frames = 90;
  options.min_samples = 30;
  options.update_interval_frames = 10;
  const std::chrono::microseconds forget_after = std::chrono::seconds(1);
  BoneLengthKeeper keeper(options, forget_after);
  // Person 1 of the standard size, person 2 with 8 % longer bones, both with 8 mm joint noise.
  const FusedBody base = StandingBody(Eigen::Vector3d::Zero());
  auto person = [&](std::uint32_t id, float scale, double x_mm) {
    FusedBody body = base;
    body.person_id = id;
    for (FusedJoint& j : body.joints) j.position_mm = scale * j.position_mm + Eigen::Vector3f(x_mm, 0, 2500);
    return body;
  };
  const FusedBody truth1 = person(1, 1.0f, -600.0);
  const FusedBody truth2 = person(2, 1.08f, 600.0);
  std::mt19937 rng(3);
  std::chrono::microseconds t{0};
  const std::chrono::microseconds frame{33333};
  double before1 = 0.0, after1 = 0.0, before2 = 0.0, after2 = 0.0;
  for (int i = 0; i < 150; ++i, t += frame) {
    FusedFrame f;
    f.timestamp = t;
    f.bodies = {NoisyBody(truth1, 8.0, rng), NoisyBody(truth2, 8.0, rng)};
    const FusedFrame in = f;
    keeper.Process(&f);
    if (i < 40) {  // first estimates at min_samples, all bones by min_samples + interval
      if (i < options.min_samples - 1) {
        EXPECT_EQ(f.bodies[0].joints[3].position_mm, in.bodies[0].joints[3].position_mm);
      }
      continue;
    }
    before1 += MeanLengthError(in.bodies[0], TrueLengths(truth1));
    after1 += MeanLengthError(f.bodies[0], TrueLengths(truth1));
    before2 += MeanLengthError(in.bodies[1], TrueLengths(truth2));
    after2 += MeanLengthError(f.bodies[1], TrueLengths(truth2));
  }
  EXPECT_EQ(keeper.num_persons(), 2);
  EXPECT_LT(after1, 0.3 * before1);  // each person is held to its own lengths, not to a mix
  EXPECT_LT(after2, 0.3 * before2);
  // Person 2 leaves; after forget_after it is forgotten, and its return starts a new window (no
  // adjustment before min_samples).
  for (int i = 0; i < 40; ++i, t += frame) {
    FusedFrame f;
    f.timestamp = t;
    f.bodies = {NoisyBody(truth1, 8.0, rng)};
    keeper.Process(&f);
  }
  EXPECT_EQ(keeper.num_persons(), 1);
  FusedFrame back;
  back.timestamp = t;
  back.bodies = {NoisyBody(truth2, 8.0, rng)};
  const FusedFrame back_in = back;
  keeper.Process(&back);
  EXPECT_EQ(back.bodies[0].joints[5].position_mm, back_in.bodies[0].joints[5].position_mm);
  // A frame earlier than the last (a clock restart) forgets everybody.
  FusedFrame restart;
  restart.timestamp = std::chrono::microseconds(0);
  restart.bodies = {NoisyBody(truth1, 8.0, rng)};
  const FusedFrame restart_in = restart;
  keeper.Process(&restart);
  EXPECT_EQ(keeper.num_persons(), 1);
  EXPECT_EQ(restart.bodies[0].joints[5].position_mm, restart_in.bodies[0].joints[5].position_mm);
  EXPECT_THROW(BoneLengthKeeper(options, std::chrono::microseconds(0)), std::invalid_argument);
  EXPECT_THROW(keeper.Process(nullptr), std::invalid_argument);
}

TEST(BoneLengthWindow, EstimatesAfterMinSamplesAndFollowsTheWindow) {
  BoneLengthOptions options;
  options.window_frames = 60;
  options.min_samples = 20;
  options.update_interval_frames = 10;
  BoneLengthWindow window(options);
  const FusedBody small = StandingBody(Eigen::Vector3d(0, 0, 2000));
  for (int i = 0; i < 19; ++i) window.Add(small);
  EXPECT_EQ(window.lengths()[0], 0.0f);  // not yet
  window.Add(small);
  EXPECT_NEAR(window.lengths()[0], TrueLengths(small)[0], 1e-3);
  // A person with 10 % longer bones: after a full window the estimate has moved to them.
  FusedBody large = small;
  for (FusedJoint& j : large.joints) j.position_mm *= 1.1f;
  for (int i = 0; i < 60; ++i) window.Add(large);
  EXPECT_NEAR(window.lengths()[0], 1.1f * TrueLengths(small)[0], 1e-2);
  EXPECT_EQ(window.num_bodies(), 80);
}

TEST(BoneLengthVariation, AdjustmentReducesTheCoefficientOfVariation) {
  // A moving, turning person with 10 mm joint noise; lengths estimated by the window, then adjusted.
  const FusedBody reference = StandingBody(Eigen::Vector3d::Zero());
  const BoneLengths truth_lengths = TrueLengths(reference);
  std::mt19937 rng(9);
  BoneLengthOptions options;
  BoneLengthWindow window(options);
  BoneLengthVariation variation(options.min_confidence);
  double mpjpe_before = 0.0;
  double mpjpe_after = 0.0;
  const int n = 600;
  const int kWarmUp = options.min_samples + options.update_interval_frames;
  for (int i = 0; i < n; ++i) {
    const double s = i / 30.0;
    const FusedBody truth =
        StandingBody(Eigen::Vector3d(1000.0 * s, 0.0, 2500.0),
                     Eigen::AngleAxisd(0.5 * s, Eigen::Vector3d::UnitY()).toRotationMatrix());
    FusedBody body = NoisyBody(truth, 10.0, rng);
    window.Add(body);
    const FusedBody before = body;
    variation.AddAdjustment(AdjustBoneLengths(window.lengths(), options, &body));
    if (i < kWarmUp) continue;  // every bone has its first estimate by frame min_samples + interval
    variation.Add(before, body);
    mpjpe_before += Mpjpe(before, truth) / (n - kWarmUp);
    mpjpe_after += Mpjpe(body, truth) / (n - kWarmUp);
  }
  const BoneLengthSummary summary = variation.Summary();
  std::cout << "[figures] bone-length CV (mean over 31 bones, 10 mm joint noise): " << summary.mean_cv_before
            << " -> " << summary.mean_cv_after << "; forearm " << summary.cv_before[6] << " -> "
            << summary.cv_after[6] << "; MPJPE " << mpjpe_before << " -> " << mpjpe_after << " mm\n";
  EXPECT_EQ(summary.num_samples[0], n - kWarmUp);
  EXPECT_LT(summary.mean_cv_after, 0.2 * summary.mean_cv_before);
  EXPECT_NEAR(summary.mean_mm[6], truth_lengths[6], 5.0);
  for (int b = 0; b < kNumBones; ++b)
    EXPECT_LT(summary.cv_after[static_cast<std::size_t>(b)], summary.cv_before[static_cast<std::size_t>(b)]);
  EXPECT_GT(summary.num_bones_adjusted, 0);
  // Holding lengths to the (correct) estimates also removes part of the noise.
  EXPECT_LT(mpjpe_after, mpjpe_before);
}

}  // namespace
}  // namespace kinmocap
