#include "kinmocap/filter/gap_filler.h"

#include "filter/filter_signals.h"

#include <cmath>
#include <functional>
#include <gtest/gtest.h>
#include <set>

namespace kinmocap {
namespace {

using std::chrono::microseconds;
using testing::FrameTime;
using testing::Seconds;

constexpr JointId kWrist = JointId::kWristLeft;

// n frames at `fps` with one person whose every joint sits at trajectory(t) + (j, 0, 0) mm.
std::vector<FusedFrame> Track(int n,
                              const std::function<Eigen::Vector3d(double)>& trajectory,
                              std::uint32_t person_id = 1,
                              double fps = 30.0) {
  std::vector<FusedFrame> frames(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    FusedFrame& frame = frames[static_cast<std::size_t>(i)];
    frame.timestamp = microseconds(std::llround(i * 1e6 / fps));
    FusedBody& body = frame.bodies.emplace_back();
    body.person_id = person_id;
    for (int j = 0; j < kNumJoints; ++j) {
      FusedJoint& joint = body.joints[static_cast<std::size_t>(j)];
      joint.position_mm = (trajectory(Seconds(frame.timestamp)) + Eigen::Vector3d(j, 0, 0)).cast<float>();
      joint.confidence = Confidence::kMedium;
      joint.contributing_devices = 0b101;
      joint.sigma_mm = 5.0f + static_cast<float>(i % 3);
    }
  }
  return frames;
}

void Erase(std::vector<FusedFrame>* frames, int from, int to, JointId joint = kWrist) {
  for (int i = from; i < to; ++i) {
    FusedJoint& j = (*frames)[static_cast<std::size_t>(i)].bodies[0].joint(joint);
    j = FusedJoint();
  }
}

Eigen::Vector3d Line(double s) { return Eigen::Vector3d(1400.0 * s, 20.0, 2500.0 - 300.0 * s); }
Eigen::Vector3d Curve(double s) {
  return Eigen::Vector3d(250.0 * std::sin(2.0 * M_PI * s), 150.0 * std::cos(2.0 * M_PI * s), 2500.0);
}

TEST(GapFillOptions, CheckRejectsInvalidFields) {
  EXPECT_NO_THROW(GapFillOptions().Check());
  GapFillOptions options;
  options.max_gap = microseconds(-1);
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = GapFillOptions();
  options.max_gap_frames = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  EXPECT_EQ(GapInterpolationName(GapInterpolation::kLinear), "linear");
  EXPECT_EQ(GapInterpolationName(GapInterpolation::kCubic), "cubic");
}

TEST(FillGaps, ShortGapOnAStraightLineIsFilledExactlyAndMarked) {
  for (GapInterpolation interpolation : {GapInterpolation::kLinear, GapInterpolation::kCubic}) {
    std::vector<FusedFrame> frames = Track(30, Line);
    Erase(&frames, 10, 14);  // 4 missing frames: 133 ms after the last observation
    GapFillOptions options;
    options.interpolation = interpolation;
    const GapFillSummary summary = FillGaps(options, &frames);
    EXPECT_EQ(summary.num_gaps_filled, 1);
    EXPECT_EQ(summary.num_joints_filled, 4);
    EXPECT_EQ(summary.num_gaps_left, 0);
    EXPECT_EQ(summary.num_bodies_added, 0);
    for (int i = 10; i < 14; ++i) {
      const FusedJoint& j = frames[static_cast<std::size_t>(i)].bodies[0].joint(kWrist);
      const Eigen::Vector3d truth = Line(Seconds(FrameTime(i))) + Eigen::Vector3d(Index(kWrist), 0, 0);
      EXPECT_LT((j.position_mm.cast<double>() - truth).norm(), 0.05)
          << GapInterpolationName(interpolation) << " " << i;
      EXPECT_TRUE(j.predicted);
      EXPECT_EQ(j.confidence, Confidence::kLow);
      EXPECT_EQ(j.contributing_devices, 0u);
      EXPECT_EQ(j.rejected_devices, 0u);
      EXPECT_GE(j.sigma_mm, 5.0f);
    }
    // Neighbours untouched.
    EXPECT_FALSE(frames[9].bodies[0].joint(kWrist).predicted);
    EXPECT_FALSE(frames[14].bodies[0].joint(kWrist).predicted);
    EXPECT_EQ(frames[9].bodies[0].joint(kWrist).confidence, Confidence::kMedium);
  }
}

TEST(FillGaps, CubicInterpolationBeatsLinearOnACurve) {
  double error[2] = {0.0, 0.0};
  for (GapInterpolation interpolation : {GapInterpolation::kLinear, GapInterpolation::kCubic}) {
    std::vector<FusedFrame> frames = Track(60, Curve);
    Erase(&frames, 20, 24);
    GapFillOptions options;
    options.interpolation = interpolation;
    FillGaps(options, &frames);
    for (int i = 20; i < 24; ++i) {
      const Eigen::Vector3d truth = Curve(Seconds(FrameTime(i))) + Eigen::Vector3d(Index(kWrist), 0, 0);
      error[static_cast<int>(interpolation)] = std::max(
          error[static_cast<int>(interpolation)],
          (frames[static_cast<std::size_t>(i)].bodies[0].joint(kWrist).position_mm.cast<double>() - truth)
              .norm());
    }
  }
  EXPECT_LT(error[1], 0.5 * error[0]) << "linear " << error[0] << " cubic " << error[1];
  EXPECT_LT(error[1], 10.0);
}

TEST(FillGaps, LongGapsAreLeftEmptyByFramesAndByTime) {
  {
    std::vector<FusedFrame> frames = Track(40, Line);
    Erase(&frames, 10, 16);  // 6 frames > max_gap_frames = 5
    GapFillOptions options;
    options.max_gap = std::chrono::seconds(1);
    const GapFillSummary summary = FillGaps(options, &frames);
    EXPECT_EQ(summary.num_gaps_filled, 0);
    EXPECT_EQ(summary.num_gaps_left, 1);
    EXPECT_EQ(summary.num_joints_left, 6);
    for (int i = 10; i < 16; ++i)
      EXPECT_EQ(frames[static_cast<std::size_t>(i)].bodies[0].joint(kWrist).confidence, Confidence::kNone);
  }
  {
    // 15 fps: 3 missing frames end 200 ms after the last observation > 150 ms.
    std::vector<FusedFrame> frames = Track(40, Line, 1, 15.0);
    Erase(&frames, 10, 13);
    const GapFillSummary summary = FillGaps(GapFillOptions(), &frames);
    EXPECT_EQ(summary.num_gaps_filled, 0);
    EXPECT_EQ(summary.num_gaps_left, 1);
    // Two missing frames (133 ms) are filled.
    std::vector<FusedFrame> shorter = Track(40, Line, 1, 15.0);
    Erase(&shorter, 10, 12);
    EXPECT_EQ(FillGaps(GapFillOptions(), &shorter).num_joints_filled, 2);
  }
}

TEST(FillGaps, GapsAtTheEdgesOfATrackAreLeftEmpty) {
  std::vector<FusedFrame> frames = Track(30, Line);
  Erase(&frames, 0, 2);
  Erase(&frames, 28, 30);
  const GapFillSummary summary = FillGaps(GapFillOptions(), &frames);
  EXPECT_EQ(summary.num_joints_filled, 0);
  EXPECT_EQ(summary.num_gaps_left, 2);
  EXPECT_EQ(summary.num_joints_left, 4);
}

TEST(FillGaps, FramesWithoutThePersonGetAPredictedBody) {
  std::vector<FusedFrame> frames = Track(30, Line, 4);
  // Another person present throughout, so the frames are not empty.
  const std::vector<FusedFrame> other = Track(30, Curve, 9);
  for (std::size_t i = 0; i < frames.size(); ++i) frames[i].bodies.push_back(other[i].bodies[0]);
  // Person 4 missing from frames 12 and 13.
  for (int i : {12, 13})
    frames[static_cast<std::size_t>(i)].bodies.erase(frames[static_cast<std::size_t>(i)].bodies.begin());
  std::vector<FusedFrame> without = frames;

  const GapFillSummary summary = FillGaps(GapFillOptions(), &frames);
  EXPECT_EQ(summary.num_bodies_added, 2);
  EXPECT_EQ(summary.num_gaps_filled, kNumJoints);
  EXPECT_EQ(summary.num_joints_filled, 2 * kNumJoints);
  for (int i : {12, 13}) {
    const FusedFrame& frame = frames[static_cast<std::size_t>(i)];
    ASSERT_EQ(frame.bodies.size(), 2u);
    EXPECT_EQ(frame.bodies[0].person_id, 9u);
    const FusedBody& added = frame.bodies[1];
    EXPECT_EQ(added.person_id, 4u);
    for (JointId j : AllJoints()) {
      EXPECT_TRUE(added.joint(j).predicted);
      const Eigen::Vector3d truth = Line(Seconds(FrameTime(i))) + Eigen::Vector3d(Index(j), 0, 0);
      EXPECT_LT((added.joint(j).position_mm.cast<double>() - truth).norm(), 0.05);
    }
  }
  GapFillOptions no_bodies;
  no_bodies.fill_missing_bodies = false;
  const GapFillSummary none = FillGaps(no_bodies, &without);
  EXPECT_EQ(none.num_bodies_added, 0);
  EXPECT_EQ(none.num_joints_filled, 0);
  EXPECT_EQ(without[12].bodies.size(), 1u);
}

TEST(FillGaps, OrientationsAreSlerped) {
  std::vector<FusedFrame> frames = Track(10, Line);
  const Eigen::Quaternionf start(Eigen::AngleAxisf(0.0f, Eigen::Vector3f::UnitZ()));
  const Eigen::Quaternionf end(Eigen::AngleAxisf(0.6f, Eigen::Vector3f::UnitZ()));
  frames[3].bodies[0].joint(kWrist).orientation = start;
  frames[5].bodies[0].joint(kWrist).orientation = end;
  Erase(&frames, 4, 5);
  FillGaps(GapFillOptions(), &frames);
  const Eigen::Quaternionf mid(Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitZ()));
  EXPECT_LT(frames[4].bodies[0].joint(kWrist).orientation.angularDistance(mid), 1e-3f);
}

TEST(FillGaps, DisabledChangesNothingAndInvalidInputThrows) {
  std::vector<FusedFrame> frames = Track(20, Line);
  Erase(&frames, 5, 7);
  const std::vector<FusedFrame> before = frames;
  GapFillOptions off;
  off.enabled = false;
  const GapFillSummary summary = FillGaps(off, &frames);
  EXPECT_EQ(summary.num_joints_filled, 0);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].bodies[0].joint(kWrist).confidence, before[i].bodies[0].joint(kWrist).confidence);
  }
  std::vector<FusedFrame> unsorted = Track(5, Line);
  std::swap(unsorted[1], unsorted[3]);
  EXPECT_THROW(FillGaps(GapFillOptions(), &unsorted), std::invalid_argument);
  std::vector<FusedFrame> duplicate = Track(5, Line);
  duplicate[2].bodies.push_back(duplicate[2].bodies[0]);
  EXPECT_THROW(FillGaps(GapFillOptions(), &duplicate), std::invalid_argument);
  EXPECT_THROW(FillGaps(GapFillOptions(), nullptr), std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
