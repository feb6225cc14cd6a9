#include "kinmocap/filter/temporal_filter.h"

#include "filter/filter_signals.h"

#include <cmath>
#include <functional>
#include <gtest/gtest.h>
#include <iostream>
#include <random>

namespace kinmocap {
namespace {

using std::chrono::microseconds;
using testing::CorrelatedNoise;
using testing::FrameTime;
using testing::MeanAcceleration;
using testing::PositionStd;
using testing::Seconds;
using testing::StandingBody;

constexpr double kOneFrameS = 1.0 / 30.0;

// Pose of a person at time s (seconds): pelvis position and heading.
using Motion = std::function<FusedBody(double s)>;

// n frames at 30 fps of the given people; every joint gets independent correlated noise (sigma_mm).
std::vector<FusedFrame> Take(int n, const std::vector<Motion>& people, double sigma_mm, std::uint32_t seed) {
  std::vector<FusedFrame> frames(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    frames[static_cast<std::size_t>(i)].timestamp = FrameTime(i);
    frames[static_cast<std::size_t>(i)].devices_present = 0b111;
  }
  for (std::size_t p = 0; p < people.size(); ++p) {
    std::vector<std::vector<Eigen::Vector3d>> noise;
    for (int j = 0; j < kNumJoints; ++j) {
      noise.push_back(CorrelatedNoise(n, sigma_mm, seed + static_cast<std::uint32_t>(100 * p + j)));
    }
    for (int i = 0; i < n; ++i) {
      FusedBody body = people[p](Seconds(FrameTime(i)));
      for (int j = 0; j < kNumJoints; ++j) {
        body.joints[static_cast<std::size_t>(j)].position_mm +=
            noise[static_cast<std::size_t>(j)][static_cast<std::size_t>(i)].cast<float>();
      }
      frames[static_cast<std::size_t>(i)].bodies.push_back(body);
    }
  }
  return frames;
}

Motion Still(std::uint32_t id, const Eigen::Vector3d& where) {
  return [id, where](double) { return StandingBody(where, Eigen::Matrix3d::Identity(), id); };
}
Motion Walking(std::uint32_t id, double speed_mm_s) {
  return [id, speed_mm_s](double s) {
    return StandingBody(
        Eigen::Vector3d(-2000.0 + speed_mm_s * s, 0.0, 2500.0), Eigen::Matrix3d::Identity(), id);
  };
}

std::vector<Eigen::Vector3d> JointSeries(const std::vector<FusedFrame>& frames,
                                         std::uint32_t person,
                                         JointId joint) {
  std::vector<Eigen::Vector3d> out;
  for (const FusedFrame& frame : frames) {
    for (const FusedBody& body : frame.bodies) {
      if (body.person_id == person) out.push_back(body.joint(joint).position_mm.cast<double>());
    }
  }
  return out;
}

std::vector<FusedFrame> ProcessAll(TemporalFilter& filter, const std::vector<FusedFrame>& frames) {
  std::vector<FusedFrame> out;
  for (const FusedFrame& frame : frames) out.push_back(filter.Process(frame));
  return out;
}

void ExpectSameFrame(const FusedFrame& a, const FusedFrame& b) {
  EXPECT_EQ(a.timestamp, b.timestamp);
  EXPECT_EQ(a.devices_present, b.devices_present);
  ASSERT_EQ(a.bodies.size(), b.bodies.size());
  for (std::size_t k = 0; k < a.bodies.size(); ++k) {
    EXPECT_EQ(a.bodies[k].person_id, b.bodies[k].person_id);
    for (int j = 0; j < kNumJoints; ++j) {
      const FusedJoint& x = a.bodies[k].joints[static_cast<std::size_t>(j)];
      const FusedJoint& y = b.bodies[k].joints[static_cast<std::size_t>(j)];
      EXPECT_EQ(x.position_mm, y.position_mm);
      EXPECT_EQ(x.orientation.coeffs(), y.orientation.coeffs());
      EXPECT_EQ(x.confidence, y.confidence);
      EXPECT_EQ(x.contributing_devices, y.contributing_devices);
      EXPECT_EQ(x.rejected_devices, y.rejected_devices);
      EXPECT_EQ(x.sigma_mm, y.sigma_mm);
      EXPECT_EQ(x.predicted, y.predicted);
    }
  }
}

TEST(TemporalFilterOptions, CheckCoversNestedOptions) {
  EXPECT_NO_THROW(TemporalFilterOptions().Check());
  TemporalFilterOptions options;
  options.position.min_cutoff_hz = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  EXPECT_THROW(TemporalFilter{options}, std::invalid_argument);
  options = TemporalFilterOptions();
  options.orientation.beta = -1.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = TemporalFilterOptions();
  options.gap.max_gap_frames = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = TemporalFilterOptions();
  options.bones.iterations = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = TemporalFilterOptions();
  options.drop_person_after = microseconds(0);
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

TEST(TemporalFilter, DisabledIsTheIdentity) {
  std::vector<FusedFrame> frames = Take(60, {Walking(1, 1400.0), Still(2, {800, 0, 3000})}, 10.0, 1);
  frames[10].bodies[0].joint(JointId::kHandLeft) = FusedJoint();
  TemporalFilterOptions options;
  options.enabled = false;
  TemporalFilter filter(options);
  TemporalFilterSummary batch_summary;
  const std::vector<FusedFrame> batch = FilterSequence(frames, options, &batch_summary);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    ExpectSameFrame(filter.Process(frames[i]), frames[i]);
    ExpectSameFrame(batch[i], frames[i]);
  }
  EXPECT_EQ(filter.summary().num_frames, 60);
  EXPECT_EQ(batch_summary.num_frames, 60);
  EXPECT_EQ(batch_summary.gaps.num_joints_filled, 0);
}

TEST(TemporalFilter, ConstantSignalPassesUnchanged) {
  const FusedBody still = StandingBody(Eigen::Vector3d(300, -100, 2800),
                                       Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()).toRotationMatrix(),
                                       3);
  std::vector<FusedFrame> frames(400);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    frames[i].timestamp = FrameTime(static_cast<int>(i));
    frames[i].bodies.push_back(still);
    frames[i].bodies[0].joint(JointId::kElbowLeft).orientation =
        Eigen::Quaternionf(Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitX()));
  }
  TemporalFilter filter;
  const std::vector<FusedFrame> streamed = ProcessAll(filter, frames);
  const std::vector<FusedFrame> batch = FilterSequence(frames, TemporalFilterOptions());
  for (const std::vector<FusedFrame>* out : {&streamed, &batch}) {
    for (std::size_t i = 0; i < frames.size(); ++i) {
      ASSERT_EQ((*out)[i].bodies.size(), 1u);
      for (int j = 0; j < kNumJoints; ++j) {
        const FusedJoint& in = frames[i].bodies[0].joints[static_cast<std::size_t>(j)];
        const FusedJoint& o = (*out)[i].bodies[0].joints[static_cast<std::size_t>(j)];
        EXPECT_LT((o.position_mm - in.position_mm).norm(), 1e-3f) << i << " " << j;
        EXPECT_LT(o.orientation.angularDistance(in.orientation), 1e-4f);
        EXPECT_EQ(o.confidence, in.confidence);
        EXPECT_EQ(o.contributing_devices, in.contributing_devices);
        EXPECT_FALSE(o.predicted);
      }
    }
  }
  EXPECT_GT(filter.summary().bones.num_bones_adjusted, 0);
}

TEST(TemporalFilter, DroppedFrameGivesTheContinuousResultAtTheSameTimes) {
  // A smoothly moving and turning person, no noise; frames 100, 101, 150 and every 7th dropped.
  const Motion motion = [](double s) {
    return StandingBody(
        Eigen::Vector3d(600.0 * std::sin(0.8 * s), 0.0, 2500.0 + 400.0 * s),
        Eigen::AngleAxisd(0.5 * std::sin(0.6 * s), Eigen::Vector3d::UnitY()).toRotationMatrix(),
        1);
  };
  const std::vector<FusedFrame> all = Take(300, {motion}, 0.0, 1);
  std::vector<FusedFrame> kept;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (i == 100 || i == 101 || i == 150 || i % 7 == 6) continue;
    kept.push_back(all[i]);
  }
  TemporalFilter continuous;
  TemporalFilter dropped;
  const std::vector<FusedFrame> y_all = ProcessAll(continuous, all);
  const std::vector<FusedFrame> y_kept = ProcessAll(dropped, kept);
  double worst = 0.0;
  std::size_t k = 0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (k < kept.size() && kept[k].timestamp == all[i].timestamp) {
      ASSERT_EQ(y_kept[k].bodies.size(), 1u);  // no gap: nothing predicted, the person is present
      if (i >= 60) {
        for (int j = 0; j < kNumJoints; ++j) {
          worst = std::max(
              worst,
              static_cast<double>((y_kept[k].bodies[0].joints[static_cast<std::size_t>(j)].position_mm -
                                   y_all[i].bodies[0].joints[static_cast<std::size_t>(j)].position_mm)
                                      .norm()));
        }
      }
      ++k;
    }
  }
  std::cout << "[figures] skeleton with dropped frames: max joint difference to the continuous path " << worst
            << " mm\n";
  EXPECT_LT(worst, 3.0);
}

TEST(TemporalFilter, JitterLagAndBoneVariationOnSimulatedPeople) {
  // Person 1 stands still, person 2 walks at 1.4 m/s; 10 mm correlated noise on every joint.
  const int n = 1200;
  const std::vector<FusedFrame> frames = Take(n, {Still(1, {800, 0, 3000}), Walking(2, 1400.0)}, 10.0, 21);
  TemporalFilter filter;
  const std::vector<FusedFrame> out = ProcessAll(filter, frames);
  const std::size_t settle = 60;

  double worst_std_ratio = INFINITY;
  double worst_acc_ratio = INFINITY;
  double mean_std_raw = 0.0, mean_std_out = 0.0, mean_acc_raw = 0.0, mean_acc_out = 0.0;
  for (JointId j : AllJoints()) {
    const std::vector<Eigen::Vector3d> raw = JointSeries(frames, 1, j);
    const std::vector<Eigen::Vector3d> filtered = JointSeries(out, 1, j);
    const double std_raw = PositionStd(raw, settle), std_out = PositionStd(filtered, settle);
    const double acc_raw = MeanAcceleration(raw, settle), acc_out = MeanAcceleration(filtered, settle);
    worst_std_ratio = std::min(worst_std_ratio, std_raw / std_out);
    worst_acc_ratio = std::min(worst_acc_ratio, acc_raw / acc_out);
    mean_std_raw += std_raw / kNumJoints;
    mean_std_out += std_out / kNumJoints;
    mean_acc_raw += acc_raw / kNumJoints;
    mean_acc_out += acc_out / kNumJoints;
  }
  // Lag of the walking person's pelvis along the walking direction (+X).
  const std::vector<Eigen::Vector3d> pelvis = JointSeries(out, 2, JointId::kPelvis);
  double along_mm = 0.0;
  for (std::size_t i = settle; i < pelvis.size(); ++i) {
    along_mm += (-2000.0 + 1400.0 * Seconds(FrameTime(static_cast<int>(i)))) - pelvis[i].x();
  }
  const double lag_s = along_mm / static_cast<double>(pelvis.size() - settle) / 1400.0;
  const TemporalFilterSummary& summary = filter.summary();
  std::cout << "[figures] skeleton at rest, mean over 32 joints: position std " << mean_std_raw << " -> "
            << mean_std_out << " mm, acceleration " << mean_acc_raw << " -> " << mean_acc_out
            << " mm/frame^2 (worst joint x" << worst_std_ratio << " std, x" << worst_acc_ratio
            << " acc); walking pelvis lag " << lag_s * 1e3 << " ms; bone CV " << summary.bones.mean_cv_before
            << " -> " << summary.bones.mean_cv_after << "\n";
  EXPECT_GE(worst_std_ratio, 3.0);
  EXPECT_GE(worst_acc_ratio, 3.0);
  EXPECT_LT(lag_s, kOneFrameS);
  EXPECT_LT(summary.bones.mean_cv_after, 0.5 * summary.bones.mean_cv_before);
  EXPECT_EQ(summary.num_persons_started, 2);
  EXPECT_EQ(summary.num_bodies, 2 * n);
  EXPECT_EQ(summary.num_joints_filtered, 2 * n * kNumJoints);
  EXPECT_EQ(summary.gaps.num_joints_filled, 0);
}

TEST(TemporalFilter, PeopleAreFilteredIndependently) {
  const std::vector<FusedFrame> both = Take(200, {Walking(5, 1000.0), Still(8, {0, 0, 2000})}, 10.0, 31);
  std::vector<FusedFrame> only_eight = both;
  for (FusedFrame& frame : only_eight) frame.bodies.erase(frame.bodies.begin());
  TemporalFilter a;
  TemporalFilter b;
  const std::vector<FusedFrame> out_both = ProcessAll(a, both);
  const std::vector<FusedFrame> out_eight = ProcessAll(b, only_eight);
  for (std::size_t i = 0; i < both.size(); ++i) {
    ASSERT_EQ(out_both[i].bodies.size(), 2u);
    EXPECT_EQ(out_both[i].bodies[1].person_id, 8u);
    for (int j = 0; j < kNumJoints; ++j) {
      EXPECT_EQ(out_both[i].bodies[1].joints[static_cast<std::size_t>(j)].position_mm,
                out_eight[i].bodies[0].joints[static_cast<std::size_t>(j)].position_mm);
    }
  }
}

TEST(TemporalFilter, StreamingFillsShortGapsAndLeavesLongOnesEmpty) {
  std::vector<FusedFrame> frames = Take(120, {Walking(1, 1400.0)}, 0.0, 1);
  auto erase = [&](int from, int to, JointId joint) {
    for (int i = from; i < to; ++i) frames[static_cast<std::size_t>(i)].bodies[0].joint(joint) = FusedJoint();
  };
  erase(60, 63, JointId::kWristLeft);  // 3 frames: filled
  erase(80, 90, JointId::kKneeLeft);   // 10 frames: 4 filled (<= 150 ms), 6 left
  TemporalFilter filter;
  const std::vector<FusedFrame> out = ProcessAll(filter, frames);
  for (int i = 60; i < 63; ++i) {
    const FusedJoint& j = out[static_cast<std::size_t>(i)].bodies[0].joint(JointId::kWristLeft);
    EXPECT_TRUE(j.predicted);
    EXPECT_EQ(j.confidence, Confidence::kLow);
    EXPECT_EQ(j.contributing_devices, 0u);
    // Constant-velocity prediction of a joint walking at constant velocity: close to the truth.
    const Eigen::Vector3d truth =
        StandingBody(Eigen::Vector3d(-2000.0 + 1400.0 * Seconds(FrameTime(i)), 0, 2500))
            .joint(JointId::kWristLeft)
            .position_mm.cast<double>();
    EXPECT_LT((j.position_mm.cast<double>() - truth).norm(), 15.0) << i;
  }
  for (int i = 80; i < 90; ++i) {
    const FusedJoint& j = out[static_cast<std::size_t>(i)].bodies[0].joint(JointId::kKneeLeft);
    EXPECT_EQ(j.predicted, i < 84) << i;
    EXPECT_EQ(j.confidence, i < 84 ? Confidence::kLow : Confidence::kNone) << i;
  }
  const GapFillSummary& gaps = filter.summary().gaps;
  EXPECT_EQ(gaps.num_gaps_filled, 2);
  EXPECT_EQ(gaps.num_joints_filled, 3 + 4);
  EXPECT_EQ(gaps.num_gaps_left, 1);
  EXPECT_EQ(gaps.num_joints_left, 6);
}

TEST(TemporalFilter, AbsentPersonIsPredictedBrieflyThenDroppedAndRestartsFresh) {
  std::vector<FusedFrame> frames = Take(200, {Walking(1, 1000.0), Still(2, {0, 0, 2000})}, 5.0, 41);
  // Person 1 absent in frames 50-51 (short) and from 100 to 179 (long: > drop_person_after = 2 s? no,
  // 80 frames = 2.67 s > 2 s).
  for (int i = 50; i < 52; ++i)
    frames[static_cast<std::size_t>(i)].bodies.erase(frames[static_cast<std::size_t>(i)].bodies.begin());
  for (int i = 100; i < 180; ++i)
    frames[static_cast<std::size_t>(i)].bodies.erase(frames[static_cast<std::size_t>(i)].bodies.begin());
  TemporalFilter filter;
  const std::vector<FusedFrame> out = ProcessAll(filter, frames);
  for (int i : {50, 51}) {
    ASSERT_EQ(out[static_cast<std::size_t>(i)].bodies.size(), 2u) << i;
    EXPECT_EQ(out[static_cast<std::size_t>(i)].bodies[1].person_id, 1u);
    EXPECT_TRUE(out[static_cast<std::size_t>(i)].bodies[1].joint(JointId::kPelvis).predicted);
  }
  for (int i = 100; i < 104; ++i)
    EXPECT_EQ(out[static_cast<std::size_t>(i)].bodies.size(), 2u) << i;  // <= 150 ms
  for (int i = 105; i < 180; ++i) EXPECT_EQ(out[static_cast<std::size_t>(i)].bodies.size(), 1u) << i;
  EXPECT_EQ(filter.summary().num_persons_dropped, 1);
  EXPECT_EQ(filter.summary().num_persons_started, 3);
  // Back at frame 180 with fresh filters: the first output is the input itself.
  EXPECT_EQ(out[180].bodies[0].joint(JointId::kPelvis).position_mm,
            frames[180].bodies[0].joint(JointId::kPelvis).position_mm);
  EXPECT_EQ(filter.num_tracked_persons(), 2);
}

TEST(TemporalFilter, BackwardsTimestampResetsAndDuplicatePersonPassesThrough) {
  std::vector<FusedFrame> frames = Take(40, {Walking(1, 1000.0)}, 10.0, 51);
  TemporalFilter filter;
  ProcessAll(filter, frames);
  const FusedFrame again = filter.Process(frames[0]);  // clock restarted
  EXPECT_EQ(filter.summary().num_timestamp_resets, 1);
  EXPECT_EQ(again.bodies[0].joint(JointId::kPelvis).position_mm,
            frames[0].bodies[0].joint(JointId::kPelvis).position_mm);
  FusedFrame twice = frames[1];
  twice.bodies.push_back(twice.bodies[0]);
  twice.bodies[1].joint(JointId::kPelvis).position_mm += Eigen::Vector3f(50, 0, 0);
  const FusedFrame out = filter.Process(twice);
  ASSERT_EQ(out.bodies.size(), 2u);
  EXPECT_EQ(filter.summary().num_duplicate_bodies, 1);
  EXPECT_EQ(out.bodies[1].joint(JointId::kPelvis).position_mm,
            twice.bodies[1].joint(JointId::kPelvis).position_mm);
}

TEST(FilterSequence, InterpolatesGapsFiltersAndHoldsBoneLengths) {
  std::vector<FusedFrame> frames = Take(600, {Walking(1, 1000.0), Still(2, {500, 0, 3000})}, 10.0, 61);
  for (int i = 200; i < 203; ++i)
    frames[static_cast<std::size_t>(i)].bodies[0].joint(JointId::kAnkleRight) = FusedJoint();
  for (int i = 300; i < 320; ++i)
    frames[static_cast<std::size_t>(i)].bodies[1].joint(JointId::kHead) = FusedJoint();
  TemporalFilterSummary summary;
  const std::vector<FusedFrame> out = FilterSequence(frames, TemporalFilterOptions(), &summary);
  ASSERT_EQ(out.size(), frames.size());
  EXPECT_EQ(summary.gaps.num_gaps_filled, 1);
  EXPECT_EQ(summary.gaps.num_joints_filled, 3);
  EXPECT_EQ(summary.gaps.num_gaps_left, 1);
  EXPECT_EQ(summary.gaps.num_joints_left, 20);
  for (int i = 200; i < 203; ++i) {
    const FusedJoint& j = out[static_cast<std::size_t>(i)].bodies[0].joint(JointId::kAnkleRight);
    EXPECT_TRUE(j.predicted);
    EXPECT_EQ(j.confidence, Confidence::kLow);
    const Eigen::Vector3d truth =
        StandingBody(Eigen::Vector3d(-2000.0 + 1000.0 * Seconds(FrameTime(i)), 0, 2500))
            .joint(JointId::kAnkleRight)
            .position_mm.cast<double>();
    EXPECT_LT((j.position_mm.cast<double>() - truth).norm(), 25.0);
  }
  EXPECT_EQ(out[310].bodies[1].joint(JointId::kHead).confidence, Confidence::kNone);
  std::cout << "[figures] batch bone CV " << summary.bones.mean_cv_before << " -> "
            << summary.bones.mean_cv_after << "\n";
  EXPECT_LT(summary.bones.mean_cv_after, 0.5 * summary.bones.mean_cv_before);
  EXPECT_GT(summary.bones.num_bones_adjusted, 0);

  // Without gaps and bone adjustment, batch and streaming give the same frames.
  TemporalFilterOptions plain;
  plain.bones.enabled = false;
  const std::vector<FusedFrame> clean = Take(100, {Walking(1, 1000.0)}, 10.0, 71);
  const std::vector<FusedFrame> batch = FilterSequence(clean, plain);
  TemporalFilter streaming(plain);
  for (std::size_t i = 0; i < clean.size(); ++i) ExpectSameFrame(batch[i], streaming.Process(clean[i]));
}

}  // namespace
}  // namespace kinmocap
