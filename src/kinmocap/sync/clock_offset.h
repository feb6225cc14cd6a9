// File: clock_offset.h
// -----------------------------------------------------------------------------
// Clock offsets between the devices of a session, estimated from the streams
// themselves, for SyncOptions::clock_offset_us (sync/synchronizer.h). Offsets are
// "how far device d's clock reads ahead of the reference's" on the synchronizer's
// aligned times (AlignedTimestampUs with no clock offset: configured subordinate
// and depth delays already removed), so
//   SyncOptions options;  options.clock_offset_us = summary.clock_offset_us;
// makes the synchronizer subtract them. The reference device is the one the
// synchronizer uses: the stream whose role is MASTER, else stream 0 (also when
// several claim MASTER).
//
// 1. Constant sub-frame offset (DetectConstantClockOffsets). Hardware-synced devices share
//    one clock base, but imported body-tracking files usually lack the delay metadata, so a
//    subordinate's timestamps sit a constant few hundred µs to ~1 ms off the master's
//    (docs/azure-kinect.md §2.2-2.3) and a 100 µs tolerance matches nothing. For each
//    subordinate frame inside the reference's time span, d = its aligned time minus the
//    nearest reference frame's, taken modulo the reference frame period P around the
//    circular mean of all d (so an offset near ±P/2 is not split in two). The median is the
//    offset, 1.4826 x MAD its spread, and a least-squares slope of d over time the drift.
//    Outcome per device: kConstantOffset (spread <= max_spread_us and |median| + 3 spread
//    beyond the match tolerance, i.e. some frames would miss it: the median is reported in
//    clock_offset_us), kAligned (spread small, already within tolerance: 0), kNotConstant
//    (spread too large: the clocks do not tick together, use motion), kNoOverlap (too few
//    subordinate frames inside the reference's span: no shared base, use motion).
//    Timestamps alone cannot see whole-frame shifts: a subordinate whose clock is off by an
//    integer number of frames (+ a sub-frame part) looks like a sub-frame offset. When in doubt
//    (clocks reset, devices started separately), use the motion estimate.
//
// 2. Motion-based offset (EstimateMotionClockOffsets / EstimateMotionOffset), when clocks do
//    not share a base or on request. A rotation- and translation-invariant motion signal is
//    computed per device (so the devices' different poses do not matter): by default the
//    distances between 17 pairs of joints across the body (wrist-wrist, pelvis-ankle,
//    hip-ankle, shoulder-wrist, ...), one channel each; or the mean joint speed. Only joints
//    >= min_confidence count. The signal of the subordinate is linearly interpolated at
//    every reference sample time + tau (never across a gap longer than max_gap_frames
//    periods) and compared with a Pearson correlation of the per-channel-centred values
//    stacked over channels (large movements weigh most; a channel is centred over the
//    overlap). The reference is resampled on a grid of 0.618 frame periods (incommensurate
//    with the frame period: sample-to-sample pairs would bias the peak toward half-frame
//    offsets, where interpolation averages two noisy samples). Coarse search: every
//    coarse_step_us over the search range (at most max_coarse_offsets; a longer range takes a
//    larger step, then one-frame steps around the best); refinement: fine_step_us steps within
//    one frame period of the best offset, then a parabola through the best fine sample and its
//    neighbours (sub-sample peak interpolation). This
//    is the classical cross-correlation time-delay estimate (Knapp & Carter 1976, "The
//    generalized correlation method for estimation of time delay", IEEE TASSP 24(4)), on a
//    skeleton-motion signal. Confidence: the peak correlation and its margin over the best
//    correlation outside the main lobe (the lobe = the peak's monotonic flanks, at least
//    +-min_lobe_half_width_us); low peak (too little motion, e.g. a still body) or low
//    margin (periodic motion, several offsets fit) give warnings and confident = false,
//    and such a device keeps clock_offset_us = 0 in the summary (its estimate is still
//    reported).
//
// Example:
//   ConstantOffsetSummary constant = DetectConstantClockOffsets(streams, ConstantOffsetOptions{});
//   SyncOptions sync;
//   sync.clock_offset_us = constant.clock_offset_us;
//   if (constant.motion_sync_recommended) {
//     MotionOffsetSummary motion = EstimateMotionClockOffsets(streams, MotionOffsetOptions{});
//     sync.clock_offset_us = motion.clock_offset_us;
//     for (const std::string& line : motion.report) spdlog::info("{}", line);
//   }
//   SyncResult result = Synchronize(streams, sync);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/skeleton/joints.h"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// ---- 1. constant sub-frame offsets from timestamps --------------------------------------------

struct ConstantOffsetOptions {
  // The synchronizer's match tolerance, µs (SyncOptions::match_tolerance_us); > 0. An offset is
  // corrected when |median| + 3 spread exceeds it.
  std::int64_t match_tolerance_us = kDefaultMatchToleranceUs;
  // Largest robust spread (1.4826 x MAD) of the nearest-frame offsets, µs, for them to count as
  // constant; > 0. Device timestamps of synced units jitter by a few µs.
  double max_spread_us = 30.0;
  // Fewest subordinate frames inside the reference's time span, as a fraction of the
  // subordinate's frames; (0, 1].
  double min_overlap_fraction = 0.5;
  // Fewest such frames in absolute terms; >= 3.
  int min_pairs = 10;

  void Check() const;
};

enum class ConstantOffsetOutcome {
  kReference,       // the reference device itself
  kAligned,         // constant and within tolerance: nothing to correct
  kConstantOffset,  // constant, beyond tolerance: corrected by the median
  kNotConstant,     // spread above max_spread_us: clocks not locked
  kNoOverlap,       // too few frames inside the reference's time span
};
std::string_view ConstantOffsetOutcomeName(ConstantOffsetOutcome outcome);  // "reference", "aligned", ...

struct DeviceConstantOffset {
  ConstantOffsetOutcome outcome = ConstantOffsetOutcome::kNoOverlap;
  std::int64_t median_offset_us = 0;  // median nearest-frame offset, in (-P/2, P/2]; 0 if not computed
  double spread_us = 0.0;             // 1.4826 x MAD of the offsets, µs
  double drift_ppm = 0.0;             // slope of the offsets over time (µs per s), inliers only
  int pairs = 0;                      // subordinate frames used
  double overlap_fraction = 0.0;      // pairs / subordinate frames
  std::string message;                // one line, naming the device
};

struct ConstantOffsetSummary {
  int reference_device = 0;
  std::vector<DeviceConstantOffset> devices;  // per stream
  // Per stream: median_offset_us for kConstantOffset, else 0. Ready for SyncOptions::clock_offset_us.
  std::vector<std::int64_t> clock_offset_us;
  // Some device is kNotConstant or kNoOverlap: its clock may not share the reference's base.
  bool motion_sync_recommended = false;
  std::vector<std::string> report;  // one line per non-reference device, for the sync report
};

// See 1. at the top of this file. Throws std::invalid_argument when options fail Check() or a
// stream's fps is not positive. Empty streams give kNoOverlap.
ConstantOffsetSummary DetectConstantClockOffsets(const std::vector<DeviceStream>& streams,
                                                 const ConstantOffsetOptions& options);

// ---- 2. offsets from the motion ----------------------------------------------------------------

enum class MotionSignal {
  kJointDistances,  // distances of 17 joint pairs across the body (mm), one channel each
  kJointSpeed,      // mean speed of 15 body joints (mm/s), central differences, one channel
};
std::string_view MotionSignalName(MotionSignal signal);  // "joint_distances", "joint_speed"
std::optional<MotionSignal> MotionSignalFromName(std::string_view name);

struct MotionOffsetOptions {
  MotionSignal signal = MotionSignal::kJointDistances;
  // Lowest joint confidence used; LOW..HIGH.
  Confidence min_confidence = Confidence::kMedium;
  // Centre of the coarse search (expected subordinate - reference offset), µs.
  std::int64_t search_center_us = 0;
  // Half width of the coarse search, µs; >= 0. 0 = every offset that keeps min_overlap_fraction.
  std::int64_t search_half_range_us = 0;
  // Minimum overlap of the two streams at a tested offset, as a fraction of the shorter stream's
  // duration; (0, 1].
  double min_overlap_fraction = 0.5;
  // Coarse search step, µs; >= 0. 0 = one reference frame period.
  std::int64_t coarse_step_us = 0;
  // Most coarse offsets evaluated; >= 100. A longer search (long recordings) takes a larger coarse
  // step on a decimated reference, followed by a frame-period search around the best one, so the
  // cost stays about max_coarse_offsets x reference samples.
  int max_coarse_offsets = 2000;
  // Refinement step, µs; > 0.
  std::int64_t fine_step_us = 250;
  // The subordinate signal is not interpolated across gaps longer than this many reference
  // frame periods (dropped frames); >= 1.
  double max_gap_frames = 2.5;
  // The main lobe of the correlation extends at least this far either side of the peak, µs; >= 0.
  std::int64_t min_lobe_half_width_us = 200000;
  // An estimate is confident when its peak correlation >= min_peak_correlation (0..1) and the
  // peak exceeds the best correlation outside the main lobe by >= min_peak_margin (0..2).
  double min_peak_correlation = 0.5;
  double min_peak_margin = 0.1;
  // Fewest reference samples with a valid pair at the best offset; >= 10.
  int min_samples = 30;

  void Check() const;
};

struct MotionOffsetEstimate {
  bool confident = false;
  std::int64_t offset_us = 0;         // refined: subordinate clock - reference clock (aligned)
  std::int64_t coarse_offset_us = 0;  // best coarse-grid offset
  double peak_correlation = 0.0;      // correlation at the refined offset (-1..1)
  // Best correlation outside the main lobe, and where; nullopt when the lobe covers the range.
  std::optional<double> second_peak_correlation;
  std::int64_t second_peak_offset_us = 0;
  double margin = 0.0;      // peak - second peak (peak when there is none)
  int overlap_samples = 0;  // reference samples paired at the refined offset
  int offsets_tested = 0;   // coarse + fine evaluations
  std::vector<std::string> warnings;
};

// The offset of `subordinate`'s clock relative to `reference`'s (see 2. above). Never throws for
// bad data: too little overlap or signal gives confident = false and a warning. Throws
// std::invalid_argument when options fail Check() or an fps is not positive.
MotionOffsetEstimate EstimateMotionOffset(const DeviceStream& reference,
                                          const DeviceStream& subordinate,
                                          const MotionOffsetOptions& options);

struct MotionOffsetSummary {
  int reference_device = 0;
  std::vector<MotionOffsetEstimate> devices;  // per stream; the reference: confident, offset 0
  // Per stream: the refined offset of confident devices, 0 otherwise.
  std::vector<std::int64_t> clock_offset_us;
  bool all_confident = true;
  std::vector<std::string> report;    // one line per non-reference device
  std::vector<std::string> warnings;  // every device's warnings, prefixed with the device
};

// EstimateMotionOffset of every non-reference stream against the reference.
MotionOffsetSummary EstimateMotionClockOffsets(const std::vector<DeviceStream>& streams,
                                               const MotionOffsetOptions& options);

// The reference device of a session, as the synchronizer picks it: the stream whose role is
// MASTER if exactly one is, else 0. Throws std::invalid_argument for an empty vector.
int ReferenceDeviceIndex(const std::vector<DeviceStream>& streams);

}  // namespace kinmocap
