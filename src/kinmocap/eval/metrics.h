// File: metrics.h
// -----------------------------------------------------------------------------
// Accuracy figures against ground truth (simulator), as pure functions on
// in-memory data:
//   - MPJPE (mean per-joint position error, mm; Ionescu et al. 2014, Human3.6M,
//     TPAMI 36(7)) per joint and overall, over the joints whose predicted
//     confidence reaches a threshold, with the coverage (fraction of truth joints
//     that were evaluated); for the whole take or per phase window;
//   - joint-angle RMSE (degrees) per named angle, over the samples where both the
//     prediction and the truth define the angle;
//   - extrinsic error (translation mm, rotation degrees) of an estimated transform.
// Predictions and truth are matched by timestamp: each truth sample takes the
// prediction nearest in time within the match tolerance. A truth sample without a
// prediction, or a joint below the threshold, counts against coverage, never
// against the error. Predictions and truth must be in the same frame (the master
// colour camera, mm); PoseSampleFrom*() build predictions from fused output or
// from one device's body (mapped into the master colour frame).
//
// Example:
//   std::vector<PoseSample> fused = PoseSamplesFromFused(fused_frames);
//   const MpjpeSummary all = ComputeMpjpe(fused, truth, MpjpeOptions());
//   const std::vector<MpjpeSummary> phases = ComputeMpjpePerPhase(fused, truth, windows, MpjpeOptions());
//   std::cout << "fused MPJPE " << *all.overall.mean_mm << " mm, coverage " << all.overall.coverage << "\n";
#pragma once

#include "kinmocap/model/fused_body.h"
#include "kinmocap/skeleton/body.h"
#include "kinmocap/skeleton/joints.h"
#include "kinmocap/skeleton/rigid.h"

#include <Eigen/Core>
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

// A predicted skeleton at one time (fused or one device), master colour frame, mm.
struct PoseSample {
  std::chrono::microseconds timestamp{0};  // same clock as the truth (master clock, µs)
  std::array<Eigen::Vector3f, kNumJoints> position_mm{};
  std::array<Confidence, kNumJoints> confidence{};  // value-initialized: all NONE
};

// The true skeleton at one time, master colour frame, mm.
struct TruthPose {
  std::chrono::microseconds timestamp{0};
  std::array<Eigen::Vector3f, kNumJoints> position_mm{};
};

// A named time window [start, end) on the truth's clock (e.g. the demo's phases).
struct PhaseWindow {
  std::string name;
  std::chrono::microseconds start{0};
  std::chrono::microseconds end{0};  // exclusive; >= start
};

// The fused body's joints (already in the master colour frame) with their fused confidence.
PoseSample PoseSampleFromFused(const FusedBody& body, std::chrono::microseconds timestamp);
// The first body of every fused frame at its timestamp; frames without a body are skipped (they
// lower coverage).
std::vector<PoseSample> PoseSamplesFromFused(const std::vector<FusedFrame>& frames);
// One device's body (in its depth frame) mapped into the master colour frame.
PoseSample PoseSampleFromBody(const Body& body_in_device_depth,
                              const Rigid3d& master_color_from_device_depth,
                              std::chrono::microseconds timestamp);
// A Body holding these joint positions and confidences (orientations identity, no id), so the
// kinematics templates (kinematics/joint_angles.h) apply to poses.
Body BodyFromPose(const std::array<Eigen::Vector3f, kNumJoints>& position_mm,
                  const std::array<Confidence, kNumJoints>& confidence);

struct MpjpeOptions {
  // Predicted joints below this confidence are not evaluated (they lower coverage). NONE..HIGH;
  // NONE evaluates every joint, even those the tracker reports out of range.
  Confidence min_confidence = Confidence::kLow;
  // Largest |prediction time - truth time| for a match, µs; >= 0. Keep it below half a frame.
  std::chrono::microseconds match_tolerance{1000};
  // Bit j set: joint j is evaluated and counted in coverage. Non-zero.
  std::uint32_t joint_mask = 0xFFFFFFFFu;

  void Check() const;
};

// Position error figures over a set of (sample, joint) pairs.
struct PositionErrorStats {
  std::int64_t num_truth = 0;      // truth (sample, joint) pairs in scope
  std::int64_t num_evaluated = 0;  // pairs with a matched prediction at or above the threshold
  double coverage = 0.0;           // num_evaluated / num_truth; 0 when num_truth == 0
  std::optional<double> mean_mm;   // MPJPE; nullopt when nothing was evaluated
  std::optional<double> rms_mm;    // root mean square error
  std::optional<double> max_mm;    // largest error
};

// Running sums of one error population (mm or degrees), for building the stats above.
struct ErrorSums {
  std::int64_t num_truth = 0;      // truth items in scope (set by the caller)
  std::int64_t num_evaluated = 0;  // errors added
  double sum = 0.0;
  double sum_sq = 0.0;
  double max = 0.0;

  void Add(double error);
  PositionErrorStats PositionStats() const;  // coverage, mean, RMS, max (nullopt without errors)
};

struct MpjpeSummary {
  std::string name;                      // phase name; "all" for the whole take
  std::int64_t num_truth_samples = 0;    // truth samples in the window
  std::int64_t num_matched_samples = 0;  // of those, with a prediction within tolerance
  PositionErrorStats overall;            // pooled over every evaluated (sample, joint) pair
  std::array<PositionErrorStats, kNumJoints> per_joint{};
};

// MPJPE of `predicted` against `truth` (any order; timestamps need not be sorted). With a window,
// only truth samples with start <= timestamp < end count (summary named after the window), else
// all (named "all"). Throws std::invalid_argument for invalid options or a window with end < start.
MpjpeSummary ComputeMpjpe(const std::vector<PoseSample>& predicted,
                          const std::vector<TruthPose>& truth,
                          const MpjpeOptions& options,
                          const std::optional<PhaseWindow>& window = std::nullopt);
// One summary per window, in the given order.
std::vector<MpjpeSummary> ComputeMpjpePerPhase(const std::vector<PoseSample>& predicted,
                                               const std::vector<TruthPose>& truth,
                                               const std::vector<PhaseWindow>& windows,
                                               const MpjpeOptions& options);

// Time series of named angles (degrees); an undefined angle (a joint was NONE) is nullopt.
struct AngleSeries {
  std::vector<std::chrono::microseconds> timestamps;           // one per sample
  std::vector<std::string> names;                              // one per angle, unique
  std::vector<std::vector<std::optional<double>>> values_deg;  // values_deg[angle][sample]

  // Throws std::invalid_argument unless values_deg has one row per name and every row one value per
  // timestamp, and names are unique.
  void Check() const;
};

struct AngleErrorOptions {
  // Largest |prediction time - truth time| for a match, µs; >= 0.
  std::chrono::microseconds match_tolerance{1000};

  void Check() const;
};

struct AngleErrorStats {
  std::string name;                    // the angle's name
  std::int64_t num_truth = 0;          // truth samples in scope where the truth defines the angle
  std::int64_t num_evaluated = 0;      // of those, with a matched prediction that defines it too
  double coverage = 0.0;               // num_evaluated / num_truth; 0 when num_truth == 0
  std::optional<double> rmse_deg;      // nullopt when nothing was evaluated
  std::optional<double> mean_abs_deg;  // mean |error|
  std::optional<double> max_abs_deg;   // largest |error|
};

struct AngleErrorSummary {
  std::string name;                        // phase name; "all" for the whole take
  std::vector<AngleErrorStats> per_angle;  // in the truth's angle order
  AngleErrorStats overall;                 // pooled over every angle (name "all")
};

// Joint-angle error of `predicted` against `truth`, per angle of the truth matched by name (a
// truth angle missing from the prediction is reported with num_evaluated 0; prediction-only
// angles are ignored). Window semantics as ComputeMpjpe. Throws std::invalid_argument for
// inconsistent series, invalid options or a window with end < start.
AngleErrorSummary ComputeAngleError(const AngleSeries& predicted,
                                    const AngleSeries& truth,
                                    const AngleErrorOptions& options,
                                    const std::optional<PhaseWindow>& window = std::nullopt);
std::vector<AngleErrorSummary> ComputeAngleErrorPerPhase(const AngleSeries& predicted,
                                                         const AngleSeries& truth,
                                                         const std::vector<PhaseWindow>& windows,
                                                         const AngleErrorOptions& options);

// Error of an estimated rigid transform against the true one (same direction, e.g. both
// master_depth_from_device_depth): the distance between the translations (mm) and the angle of
// the relative rotation estimated.rotation * truth.rotation^-1 (degrees, 0..180).
struct ExtrinsicError {
  double translation_mm = 0.0;
  double rotation_deg = 0.0;
};
ExtrinsicError ComputeExtrinsicError(const Rigid3d& estimated, const Rigid3d& truth);

}  // namespace kinmocap
