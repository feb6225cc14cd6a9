// File: temporal_filter.h
// -----------------------------------------------------------------------------
// The temporal stage after fusion (issue 6, §4): per person (FusedBody::person_id)
// and joint,
//   1. a One Euro filter on the position and one on the orientation
//      (filter/one_euro.h; Casiez, Roussel, Vogel, CHI 2012), driven by the frame
//      timestamps, so dropped frames and variable rates do not distort it;
//   2. short gaps (joint NONE: no device saw it) filled and marked predicted with
//      confidence LOW (filter/gap_filler.h), long gaps left NONE;
//   3. bone lengths estimated over a window and the segment lengths held to them
//      (fusion/bone_length.h).
// Offline, `kinmocap fuse` runs this filter forward and backward and averages the two
// (filter/two_sided_filter.h), which removes its lag; the causal form below is for live streams.
// Streaming (TemporalFilter::Process, causal): gaps are predicted at constant
// velocity from the filter state (the velocity shrunk by the filter's dead band, so
// a still joint is held still; orientation and sigma_mm of the last observation),
// and a person absent for at most gap.max_gap is emitted as a predicted body (when
// gap.fill_missing_bodies); bone lengths are the medians of the last
// bones.window_frames samples. Predicted joints are not fed to the filters: when
// the joint is seen again the filter continues over the whole gap (Te = gap).
// Batch (FilterSequence, non-causal): gaps are interpolated between the
// observations around them first (FillGaps), then the frames are filtered forward,
// then bone lengths are the medians of a centred window and every frame is
// adjusted.
//
// Every joint that is not NONE is filtered (LOW joints too); the output keeps each
// joint's confidence, provenance and sigma_mm, and only positions and orientations
// change. A person id seen for the first time starts fresh filters; a person absent
// for longer than drop_person_after is forgotten (a later return starts fresh). A
// joint unobserved for longer than position.reset_gap restarts its filter. A frame
// with a timestamp before the previous frame's (a clock restart) resets every
// person. enabled = false makes the stage the identity.
//
// Measured (tests/filter/temporal_filter_test.cc, 10 mm correlated joint noise):
// still skeleton position std 17.3 -> 3.5 mm (worst joint 3.5x), acceleration
// 18.5 -> 0.39 mm/frame^2; walking pelvis lag 2.8 ms at 1.4 m/s; bone-length CV
// (mean of 31 bones) 0.106 -> 0.023 streaming, 0.015 batch. Cost
// (benchmarks/filter_benchmark.cc): ~71k instructions per frame of 2 people x 32
// joints with the defaults (callgrind), of which orientations ~20k and bone lengths
// ~34k (projection 19k, median window 9k, CV statistics 6k).
//
// Example:
//   TemporalFilter filter(TemporalFilterOptions{});
//   for (const FusedFrame& fused : fused_frames) sink.Write(filter.Process(fused));
//   const TemporalFilterSummary& s = filter.summary();
//   std::cout << s.gaps.num_joints_filled << " joints filled, bone CV " << s.bones.mean_cv_before
//             << " -> " << s.bones.mean_cv_after << "\n";
#pragma once

#include "kinmocap/filter/gap_filler.h"
#include "kinmocap/filter/one_euro.h"
#include "kinmocap/fusion/bone_length.h"
#include "kinmocap/model/fused_body.h"

#include <chrono>
#include <cstdint>
#include <memory>
#include <vector>

namespace kinmocap {

struct TemporalFilterOptions {
  // false: Process / FilterSequence return their input unchanged.
  bool enabled = true;
  // One Euro filter on joint positions (mm, speeds in mm/s).
  OneEuroOptions position;
  // Filter joint orientations too (false: orientations pass through).
  bool filter_orientations = true;
  // One Euro filter on joint orientations (speeds in rad/s).
  OneEuroOptions orientation = DefaultOrientationOneEuroOptions();
  // Gap filling (streaming: constant-velocity prediction; batch: interpolation).
  GapFillOptions gap;
  // Bone-length estimation and adjustment.
  BoneLengthOptions bones;
  // A person not seen for longer than this is forgotten; > 0.
  std::chrono::microseconds drop_person_after{std::chrono::seconds(2)};

  void Check() const;
};

struct TemporalFilterSummary {
  std::int64_t num_frames = 0;            // frames processed
  std::int64_t num_bodies = 0;            // input bodies
  std::int64_t num_joints_filtered = 0;   // non-NONE input joints passed through the filters
  std::int64_t num_filter_restarts = 0;   // position filters restarted after a gap > reset_gap
  std::int64_t num_persons_started = 0;   // person tracks created
  std::int64_t num_persons_dropped = 0;   // person tracks forgotten (absent > drop_person_after)
  std::int64_t num_duplicate_bodies = 0;  // bodies passed through unfiltered: person_id repeated in a frame
  std::int64_t num_timestamp_resets = 0;  // frames earlier than the previous frame (all tracks reset)
  GapFillSummary gaps;                    // filled / left gaps (streaming: counted as they happen)
  BoneLengthSummary bones;                // CV of the input (before) and the output (after)
};

// Streaming filter; one instance per fused stream. Not thread-safe.
class TemporalFilter {
 public:
  // Throws std::invalid_argument for invalid options.
  explicit TemporalFilter(const TemporalFilterOptions& options = TemporalFilterOptions());
  ~TemporalFilter();
  TemporalFilter(TemporalFilter&&) noexcept;
  TemporalFilter& operator=(TemporalFilter&&) noexcept;

  // Filters one fused frame (timestamps normally increasing). Output: the frame's bodies in input
  // order, then predicted bodies of briefly absent persons in person_id order.
  FusedFrame Process(const FusedFrame& frame);
  // Forgets every person (the summary is kept).
  void Reset();

  // Counts so far (bones is brought up to date by this call).
  const TemporalFilterSummary& summary() const;
  const TemporalFilterOptions& options() const { return options_; }
  int num_tracked_persons() const;

 private:
  struct State;
  TemporalFilterOptions options_;
  std::unique_ptr<State> state_;
};

// Batch: the whole take at once (see the file comment). Frames must be in non-decreasing timestamp
// order with each person_id at most once per frame (throws std::invalid_argument otherwise, and for
// invalid options). summary may be null.
std::vector<FusedFrame> FilterSequence(const std::vector<FusedFrame>& frames,
                                       const TemporalFilterOptions& options,
                                       TemporalFilterSummary* summary = nullptr);

}  // namespace kinmocap
