// File: gap_filler.h
// -----------------------------------------------------------------------------
// Filling short gaps in fused output: a joint of a person that no device saw
// (fused confidence NONE, or the person's whole body missing from a frame) is
// filled when the gap is short, and left NONE when it is long. A gap is short when
// it spans at most max_gap_frames frames and its last missing frame is at most
// max_gap after the joint's last observation (at 30 fps the 150 ms default fills
// up to 4 missing frames). A filled joint is marked predicted = true, confidence
// LOW, with no contributing or rejected devices and sigma_mm = the larger of the
// two observations' sigmas.
//
// Two modes:
//   - batch (FillGaps, here): interpolation between the last observation before
//     and the first after the gap, linear or cubic Hermite with tangents from the
//     neighbouring observations (non-uniform times); orientations by slerp. A gap
//     at the start or the end of a person's track (no observation on one side)
//     is left NONE.
//   - streaming (TemporalFilter, temporal_filter.h): constant-velocity prediction
//     from the filtered state; it cannot know whether the gap will end in time, so
//     the first frames of a long gap are filled and the rest left NONE.
// Joints already non-NONE (including fusion's own predicted joints) are never
// changed.
//
// Example:
//   GapFillOptions options;
//   const GapFillSummary summary = FillGaps(options, &frames);
//   std::cout << summary.num_joints_filled << " joints filled in " << summary.num_gaps_filled << " gaps\n";
#pragma once

#include "kinmocap/model/fused_body.h"

#include <chrono>
#include <cstdint>
#include <string_view>
#include <vector>

namespace kinmocap {

enum class GapInterpolation {
  kLinear,  // straight line between the two observations
  kCubic,   // cubic Hermite, tangents from each observation's neighbour (secant when it has none)
};
std::string_view GapInterpolationName(GapInterpolation interpolation);  // "linear", "cubic"

struct GapFillOptions {
  // Fill short gaps at all (false: NONE joints stay NONE).
  bool enabled = true;
  // Longest time from a joint's last observation to the last missing frame of a filled gap; >= 0.
  std::chrono::microseconds max_gap{std::chrono::milliseconds(150)};
  // Most consecutive missing frames of a filled gap; >= 1.
  int max_gap_frames = 5;
  // Batch interpolation; the streaming filter always predicts at constant velocity.
  GapInterpolation interpolation = GapInterpolation::kCubic;
  // Also fill frames in which the person's whole body is missing (adds a body with only the filled
  // joints); false fills only NONE joints of bodies that are present.
  bool fill_missing_bodies = true;

  void Check() const;
};

struct GapFillSummary {
  std::int64_t num_gaps_filled = 0;    // (person, joint) gaps that were filled
  std::int64_t num_joints_filled = 0;  // joint samples filled (predicted = true, LOW)
  std::int64_t num_gaps_left = 0;      // gaps left NONE: too long, or no observation on one side
  std::int64_t num_joints_left = 0;    // joint samples in those gaps (inside present bodies only)
  std::int64_t num_bodies_added = 0;   // bodies added to frames where the person was missing
};

// Fills the short gaps of every (person_id, joint) track in place (batch mode). Frames must be in
// non-decreasing timestamp order and hold each person_id at most once per frame (throws
// std::invalid_argument otherwise, and for invalid options). Added bodies go after the frame's
// existing bodies, in person_id order.
GapFillSummary FillGaps(const GapFillOptions& options, std::vector<FusedFrame>* frames);

}  // namespace kinmocap
