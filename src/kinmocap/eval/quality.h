// File: quality.h
// -----------------------------------------------------------------------------
// Quality measures that need no ground truth, for real recordings: what
// `kinmocap calibrate` and `kinmocap fuse` report (issue 4 §4).
//
// 1. Calibration residual (CalibrationResidual): for chosen synchronized sets — the caller
//    picks sets NOT used to estimate the calibration — one body per device is selected
//    (fusion/body_selection.h, in the common frame) and every joint >= min_confidence in both
//    the reference device (device 0, the master) and device d is compared in the common frame:
//    |common_from_device[0] * p_0 - common_from_device[d] * p_d| (mm). Reported per device and
//    joint and overall: RMS, mean, median, max. With allow_mirror_swap, a set in which the
//    left/right-swapped body of device d fits better (docs/azure-kinect.md P12) is scored swapped.
// 2. Bone-length variation (MeasureBoneLengthVariation): per bone (the SDK's 31), lengths over the
//    frames where both ends are >= min_confidence; coefficient of variation = population
//    standard deviation / mean. A rigid skeleton has CV 0; the tracker's own noise and any
//    fusion error raise it. Mean and median CV over the bones with >= min_bone_samples.
// 3. Confidence (ConfidenceFractions): joints per level over the frames with a body; the
//    fraction >= MEDIUM (the highest level the SDK emits).
// 4. Jitter (Jitter): mean |p(k+1) - 2 p(k) + p(k-1)| (mm/frame^2) over the joint samples at
//    which the joint is nearly still. Stillness criterion, per joint and frame k: the joint is
//    >= min_confidence in the 2w+1 consecutive frames k-w..k+w (w = still_half_window_frames,
//    no gap > max_frame_gap x the median frame spacing, the same body id), and a least-squares
//    quadratic fitted to them (per coordinate, t = -w..w frames) has, at k, a speed |b| <=
//    still_max_speed_mm_per_frame and an acceleration |2c| <= still_max_acceleration_mm_per_frame2.
//    The quadratic absorbs slow movement (including the turn at the bottom of a squat), so what
//    is left in the raw second difference is measurement noise: for white noise of sigma mm per
//    coordinate the expected value is sqrt(6) * 2 sqrt(2 / pi) * sigma ~= 3.909 sigma. The
//    noise of the fitted speed and acceleration is about sigma / 17 and sigma / 32 for w = 7,
//    so noise does not decide stillness. Per-frame units make the number comparable with the
//    literature's "jitter at 30 fps"; multiply by fps^2 for mm/s^2.
// One body per frame is followed: the body with the most joints >= min_confidence
// (SelectMostConfidentBody; fused frames: FusedBody::person_id for identity).
//
// Example:
//   QualityOptions options;
//   QualityReport report = EvaluateQuality(streams, sets, common_from_device,
//                                          held_out_set_indices, &fused_frames, options);
//   for (const std::string& line : FormatQualityReport(report)) std::cout << line << "\n";
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/skeleton/joints.h"
#include "kinmocap/skeleton/rigid.h"

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace kinmocap {

struct QualityOptions {
  // Joints used by every measure have at least this confidence; LOW..HIGH.
  Confidence min_confidence = Confidence::kMedium;
  // Residual: score a set with device d's body mirror-swapped when that fits the reference better.
  bool allow_mirror_swap = false;
  // Bones with fewer length samples are left out of the mean/median CV; >= 2.
  int min_bone_samples = 10;
  // Stillness window: frames either side of the centre frame; 2..30.
  int still_half_window_frames = 7;
  // Largest fitted speed for "nearly still", mm per frame (3 mm/frame = 90 mm/s at 30 fps); > 0.
  double still_max_speed_mm_per_frame = 3.0;
  // Largest fitted acceleration magnitude, mm per frame^2; > 0.
  double still_max_acceleration_mm_per_frame2 = 1.5;
  // Consecutive frames farther apart than this many median frame spacings break a window; >= 1.
  double max_frame_gap = 1.5;

  void Check() const;
};

struct ResidualStats {
  std::int64_t samples = 0;  // joint pairs; all figures are 0 when there are none
  double rms_mm = 0.0;
  double mean_mm = 0.0;
  double median_mm = 0.0;
  double max_mm = 0.0;
};

struct DeviceResidual {
  ResidualStats overall;
  std::array<ResidualStats, kNumJoints> per_joint{};
  int sets_used = 0;            // sets in which both devices had a body with a common joint
  int sets_mirror_swapped = 0;  // of those, scored with device d mirror-swapped
};

struct CalibrationResidualReport {
  int reference_device = 0;             // device 0 (session order: the master)
  std::vector<DeviceResidual> devices;  // per stream; the reference's entry is empty
  int sets_evaluated = 0;               // sets looked at (set_indices, or all)
};

// Residuals of `common_from_device` (per stream, device depth frame -> common frame, e.g.
// RigCalibration's master_depth_from_device_depth) over sets[i] for i in set_indices (empty: every
// set). Throws std::invalid_argument when options fail Check(), when common_from_device or a set's
// frame_index does not have one entry per stream, or when an index is out of range.
CalibrationResidualReport CalibrationResidual(const std::vector<DeviceStream>& streams,
                                              const std::vector<SyncedSet>& sets,
                                              const std::vector<Rigid3d>& common_from_device,
                                              const std::vector<std::size_t>& set_indices,
                                              const QualityOptions& options);

struct BoneLengthStats {
  Bone bone{};
  std::int64_t samples = 0;
  double mean_mm = 0.0;
  double std_mm = 0.0;  // population standard deviation
  double cv = 0.0;      // std / mean; 0 without samples
};

struct BoneLengthReport {
  std::array<BoneLengthStats, kNumJoints - 1> bones{};  // in Bones() order
  int bones_used = 0;                                   // bones with >= min_bone_samples
  double mean_cv = 0.0;                                 // over those bones
  double median_cv = 0.0;
};

struct ConfidenceStats {
  std::int64_t frames = 0;            // frames looked at
  std::int64_t frames_with_body = 0;  // frames with a body (the followed one is counted)
  std::int64_t joints = 0;            // 32 x frames_with_body
  std::array<std::int64_t, kNumConfidenceLevels> joints_by_confidence{};
  double fraction_medium = 0.0;  // joints >= MEDIUM / joints (0 without joints)
};

struct JitterStats {
  std::int64_t candidates = 0;      // joint samples with a complete window
  std::int64_t samples = 0;         // of those, nearly still
  double still_fraction = 0.0;      // samples / candidates
  double mean_mm_per_frame2 = 0.0;  // 0 without samples
  double median_mm_per_frame2 = 0.0;
};

struct StreamQuality {
  BoneLengthReport bones;
  ConfidenceStats confidence;
  JitterStats jitter;
};

BoneLengthReport MeasureBoneLengthVariation(const DeviceStream& stream, const QualityOptions& options);
BoneLengthReport MeasureBoneLengthVariation(const std::vector<FusedFrame>& frames,
                                            const QualityOptions& options);
ConfidenceStats ConfidenceFractions(const DeviceStream& stream, const QualityOptions& options);
ConfidenceStats ConfidenceFractions(const std::vector<FusedFrame>& frames, const QualityOptions& options);
JitterStats Jitter(const DeviceStream& stream, const QualityOptions& options);
JitterStats Jitter(const std::vector<FusedFrame>& frames, const QualityOptions& options);
// All three for one stream / the fused stream.
StreamQuality EvaluateStreamQuality(const DeviceStream& stream, const QualityOptions& options);
StreamQuality EvaluateStreamQuality(const std::vector<FusedFrame>& frames, const QualityOptions& options);

struct QualityReport {
  CalibrationResidualReport residual;
  std::vector<StreamQuality> devices;  // per stream
  std::optional<StreamQuality> fused;  // when fused frames were given
};

// Everything above; `fused` may be null. Same preconditions as CalibrationResidual.
QualityReport EvaluateQuality(const std::vector<DeviceStream>& streams,
                              const std::vector<SyncedSet>& sets,
                              const std::vector<Rigid3d>& common_from_device,
                              const std::vector<std::size_t>& set_indices,
                              const std::vector<FusedFrame>* fused,
                              const QualityOptions& options);

// The residual of CalibrationResidual, one synchronized set at a time (the streaming fuse): sums,
// maxima and counts are exact; medians are exact up to 2^16 joint pairs per device and 2^12 per joint
// (about a minute of one person at 30 fps), beyond that taken over a uniform subsample of that size
// (util/statistics.h BoundedSample).
class ResidualAccumulator {
 public:
  ResidualAccumulator(int num_devices, const QualityOptions& options);
  ~ResidualAccumulator();
  ResidualAccumulator(ResidualAccumulator&&) noexcept;
  ResidualAccumulator& operator=(ResidualAccumulator&&) noexcept;
  // frames: one per device (nullptr when missing), in the frame of common_from_device's sources.
  void AddSet(const std::vector<const BodyFrame*>& frames, const std::vector<Rigid3d>& common_from_device);
  CalibrationResidualReport Result() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// EvaluateStreamQuality one frame at a time, in time order (the streaming fuse): the same figures, with
// memory bounded by the stillness window and the jitter median's sample (exact up to 2^16 still joint
// samples, then a uniform subsample). `median_spacing_us`: MedianFrameSpacingUs of the track's times
// (the window's gap rule needs it before the first frame); nullopt = no jitter.
class StreamQualityAccumulator {
 public:
  StreamQualityAccumulator(const QualityOptions& options, std::optional<double> median_spacing_us);
  ~StreamQualityAccumulator();
  StreamQualityAccumulator(StreamQualityAccumulator&&) noexcept;
  StreamQualityAccumulator& operator=(StreamQualityAccumulator&&) noexcept;
  void Add(const BodyFrame& frame);
  void Add(const FusedFrame& frame);
  StreamQuality Result() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// The median of the positive spacings of sorted timestamps (µs); nullopt when there is none.
std::optional<double> MedianFrameSpacingUs(const std::vector<std::int64_t>& sorted_times_us);

// Per joint group (eval/people_metrics.h, "torso" .. "feet"), the median over the group's joints of each
// joint's median residual (mm), for the groups with samples, in group order: what the quality lines and
// quality.json report.
std::vector<std::pair<std::string, double>> JointGroupMedianResidualsMm(const DeviceResidual& residual);

// A few human-readable lines (one per device and measure), for logs and `kinmocap` reports.
std::vector<std::string> FormatQualityReport(const QualityReport& report);

}  // namespace kinmocap
