// File: two_sided_filter.h
// -----------------------------------------------------------------------------
// The offline form of the temporal stage: the filter run forward and backward in
// time and the two outputs averaged, so their lags cancel (the zero-phase idea of
// forward-backward filtering, as MATLAB's / SciPy's filtfilt do for the low-pass
// filters biomechanics uses on marker data; Winter, "Biomechanics and Motor
// Control of Human Movement", 4th ed. 2009, §3.4.4). A causal low-pass must choose
// between jitter at rest and lag on fast or reversing motion; once fusion holds
// each person's bone lengths (fusion/bone_length.h) the unfiltered stream is good
// enough that the lag of the causal filter costs more on fast motion than its
// smoothing gains (docs/results.md). Averaging a forward and a backward pass keeps
// the smoothing and removes most of the lag.
//
// Bounded memory: the stream is cut into blocks of block_frames; the backward pass
// for a block starts a fresh TemporalFilter overlap_frames after the block's end
// and runs back to its start (the first overlap_frames of it are its warm-up, not
// used), so the output of a frame is final block_frames + overlap_frames frames
// later and at most that many frames are held. The forward pass is one
// TemporalFilter over the whole stream, as in the causal form.
//
// Per output body (the forward pass's bodies, in its order): a joint present in
// both passes gets the mean position and the normalized mean orientation (sign
// aligned); a joint only one pass has (a gap one of them filled) is taken from that
// pass; confidence, provenance and sigma_mm come from the forward pass (from the
// backward one where only it has the joint). Both passes run without their own
// bone-length stage; the averaged bodies then go through a BoneLengthKeeper with
// options.bones, so the output holds each person's bone lengths as the causal
// filter's does.
//
// Example:
//   TwoSidedFilterOptions options;
//   options.filter = FusedStreamFilterOptions();  // pipeline/session.h
//   TwoSidedFilter filter(options);
//   for (const FusedFrame& f : fused) for (FusedFrame& out : filter.Process(f)) sink.Write(out);
//   for (FusedFrame& out : filter.Flush()) sink.Write(out);
#pragma once

#include "kinmocap/filter/temporal_filter.h"
#include "kinmocap/fusion/bone_length.h"
#include "kinmocap/model/fused_body.h"

#include <deque>
#include <vector>

namespace kinmocap {

struct TwoSidedFilterOptions {
  // The filter run in each direction (its bones stage is applied once, after averaging).
  TemporalFilterOptions filter;
  // Frames output per backward run; >= 1.
  int block_frames = 90;
  // Warm-up frames of each backward run beyond its block; >= 0. At 30 fps, 1 s is > 6 time constants of
  // a 1 Hz low-pass, but the adaptive cutoff keeps a little memory of where a run started: on a slow
  // walk with 10 mm noise the blocked output's MPJPE is 1.5 % above one backward pass over the whole take
  // (tests/filter/two_sided_filter_test.cc).
  int overlap_frames = 30;

  void Check() const;
};

// Not thread-safe. Frames must come in non-decreasing timestamp order (as for TemporalFilter).
class TwoSidedFilter {
 public:
  // Throws std::invalid_argument for invalid options.
  explicit TwoSidedFilter(const TwoSidedFilterOptions& options);

  // Takes one fused frame; returns the frames whose output is now final (none, or a block), in order.
  std::vector<FusedFrame> Process(const FusedFrame& frame);
  // Returns every frame still held (call once at the end of the stream).
  std::vector<FusedFrame> Flush();

  // The forward pass's counts, with the bone-length variation of the final stage.
  TemporalFilterSummary summary() const;
  const TwoSidedFilterOptions& options() const { return options_; }

 private:
  // Runs the backward pass over held_[0, end) and returns the first `count` frames, merged.
  std::vector<FusedFrame> Emit(std::size_t count, std::size_t end);

  TwoSidedFilterOptions options_;
  TemporalFilterOptions pass_options_;  // options_.filter without its bones stage
  TemporalFilter forward_;
  BoneLengthKeeper bones_;
  struct Held {
    FusedFrame input;
    FusedFrame forward;
  };
  std::deque<Held> held_;
};

// The mean of two passes' outputs of one body (see the file comment); exposed for tests.
FusedBody MergePasses(const FusedBody& forward, const FusedBody& backward);

}  // namespace kinmocap
