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
// Long takes are evaluated in one pass without holding them: StreamingMatcher
// matches truth and predictions as they are read (both in time order) with the
// same nearest-in-time rule, and MpjpeAccumulator / AngleErrorAccumulator take one
// truth sample at a time for the whole take and every phase window at once. The
// Compute*() functions below are built on the same accumulators, so both ways
// give bit-for-bit the same figures.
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
#include "kinmocap/util/check.h"

#include <Eigen/Core>
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

// Matches a stream of truth times to a stream of predictions, both in non-decreasing time, holding only
// the predictions within `tolerance` of the current truth time: each truth time takes the prediction
// nearest in time within tolerance, with exactly the tie rule of the whole-series matching used by
// ComputeMpjpe/ComputeAngleError (equally far: the earlier prediction; equal times: the first added),
// so both give the same matches. Predictions at the time of an earlier one can never be matched and are
// not held.
//
//   StreamingMatcher<PoseSample> matcher(options.match_tolerance);
//   for (const TruthPose& truth : ...) {
//     while (next prediction p && p.timestamp <= matcher.NeedsPredictionsUntil(truth.timestamp))
//       matcher.AddPrediction(std::move(p));
//     mpjpe.Add(truth, matcher.Match(truth.timestamp));
//   }
template <typename T>  // T: anything with a `std::chrono::microseconds timestamp` member
class StreamingMatcher {
 public:
  // `tolerance`: the largest |prediction time - truth time| for a match, >= 0 (std::invalid_argument
  // otherwise).
  explicit StreamingMatcher(std::chrono::microseconds tolerance) : tolerance_(tolerance) {
    THROW_CHECK_GE(tolerance.count(), 0, "match_tolerance must not be negative");
  }

  // Predictions must come in non-decreasing timestamp; throws std::invalid_argument otherwise.
  void AddPrediction(T prediction) {
    const std::chrono::microseconds t = prediction.timestamp;
    if (last_prediction_) {
      THROW_CHECK_GE(t.count(),
                     last_prediction_->count(),
                     "StreamingMatcher: predictions must come in non-decreasing timestamp");
      if (t == *last_prediction_) return;  // the first at this time wins every tie
    }
    last_prediction_ = t;
    held_.push_back(std::move(prediction));
  }

  // The caller must have added every prediction with timestamp <= truth_time + tolerance first
  // (NeedsPredictionsUntil tells up to when). Truth times must be non-decreasing (std::invalid_argument
  // otherwise). Returns the match or nullptr; the pointer is valid until the next call. Drops the
  // predictions that can no longer match.
  const T* Match(std::chrono::microseconds truth_time) {
    if (last_truth_) {
      THROW_CHECK_GE(
          truth_time.count(), last_truth_->count(), "StreamingMatcher: truth times must be non-decreasing");
    }
    last_truth_ = truth_time;
    // Out of tolerance now, so for every later truth time too.
    while (!held_.empty() && held_.front().timestamp < truth_time - tolerance_) held_.pop_front();
    // Of the predictions before truth_time only the latest can be the nearest, now and later.
    while (held_.size() >= 2 && held_[1].timestamp < truth_time) held_.pop_front();
    // Candidates: the latest prediction before truth_time, then the first at or after it; the
    // earlier wins a tie (MatchNearest in metrics.cc).
    const T* best = nullptr;
    std::chrono::microseconds best_dt{0};
    const auto consider = [&](const T& p) {
      const std::chrono::microseconds dt =
          p.timestamp > truth_time ? p.timestamp - truth_time : truth_time - p.timestamp;
      if (dt > tolerance_) return;
      if (best == nullptr || dt < best_dt) {
        best = &p;
        best_dt = dt;
      }
    };
    if (!held_.empty()) {
      if (held_.front().timestamp < truth_time) {
        consider(held_.front());
        if (held_.size() >= 2) consider(held_[1]);
      } else {
        consider(held_.front());
      }
    }
    return best;
  }

  std::chrono::microseconds NeedsPredictionsUntil(std::chrono::microseconds truth_time) const {
    return truth_time + tolerance_;
  }
  std::size_t held() const { return held_.size(); }  // predictions held now (for tests: bounded)

 private:
  std::chrono::microseconds tolerance_;
  std::deque<T> held_;  // non-decreasing, one per timestamp
  std::optional<std::chrono::microseconds> last_prediction_;
  std::optional<std::chrono::microseconds> last_truth_;
};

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

// MPJPE in one pass: one truth sample at a time (any order), for the whole take ("all") and every
// window at once; what ComputeMpjpe and ComputeMpjpePerPhase are built on. Memory does not grow
// with the number of samples.
//
//   MpjpeAccumulator mpjpe(options, windows);
//   for (each truth pose) mpjpe.Add(truth, matcher.Match(truth.timestamp));
//   const MpjpeSummary all = mpjpe.All();
class MpjpeAccumulator {
 public:
  // "all" and one summary per window, in one pass. Throws std::invalid_argument for invalid options or a
  // window with end < start (same messages as ComputeMpjpe).
  MpjpeAccumulator(const MpjpeOptions& options, std::vector<PhaseWindow> windows);
  // One truth sample and its matched prediction (nullptr: none within tolerance).
  void Add(const TruthPose& truth, const PoseSample* matched);
  MpjpeSummary All() const;                  // named "all"
  std::vector<MpjpeSummary> Phases() const;  // one per window, in the given order, named after it

 private:
  struct Scope {
    std::int64_t num_truth_samples = 0;
    std::int64_t num_matched_samples = 0;
    ErrorSums overall;
    std::array<ErrorSums, kNumJoints> per_joint{};
  };
  MpjpeSummary Summary(const Scope& scope, std::string name) const;

  MpjpeOptions options_;
  std::vector<PhaseWindow> windows_;
  std::vector<Scope> scopes_;        // [0]: the whole take, then one per window
  std::vector<std::size_t> active_;  // scratch: the scopes of the sample being added
};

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

// Joint-angle error in one pass: one truth sample at a time (in the order the figures should be
// summed; ComputeAngleError feeds the truth series in its order), for the whole take ("all") and
// every window at once; what ComputeAngleError and ComputeAngleErrorPerPhase are built on.
// Memory: the per-angle figures are running sums, but the pooled figure ("overall") is summed angle by
// angle (every sample of the first angle, then of the second, ...), as ComputeAngleError always did,
// which a single pass can only reproduce bit for bit by keeping the errors of the second and later
// angles until the end: 8 bytes per sample and angle (about 10 MB per hour at 30 fps with the 12
// paper angles) — far less than the angle series themselves, but it grows with the take.
//
//   AngleErrorAccumulator angles(truth_names, predicted_names, options, windows);
//   for (each truth sample) angles.Add(t, truth_values, matched ? &matched->values : nullptr);
//   const AngleErrorSummary all = angles.All();
class AngleErrorAccumulator {
 public:
  // `truth_names`: the truth series' angle names (the order of per_angle); `predicted_names`: the
  // prediction's (matched by name; truth angles missing from the prediction are reported with
  // num_evaluated 0). Same validation and messages as ComputeAngleError.
  AngleErrorAccumulator(std::vector<std::string> truth_names,
                        const std::vector<std::string>& predicted_names,
                        const AngleErrorOptions& options,
                        std::vector<PhaseWindow> windows);
  // One truth sample's angle values (truth_names order) and the matched prediction's values
  // (predicted_names order), or nullptr when nothing matched. Throws std::invalid_argument when a
  // vector has the wrong size.
  void Add(std::chrono::microseconds truth_time,
           const std::vector<std::optional<double>>& truth_values,
           const std::vector<std::optional<double>>* matched_values);
  AngleErrorSummary All() const;
  std::vector<AngleErrorSummary> Phases() const;

 private:
  AngleErrorSummary Summary(std::size_t scope, std::string name) const;

  std::vector<std::string> truth_names_;
  std::vector<std::ptrdiff_t> predicted_index_;  // per truth angle: its index in the prediction, or -1
  std::size_t num_predicted_ = 0;
  std::vector<PhaseWindow> windows_;
  std::vector<std::vector<ErrorSums>> scopes_;  // [scope][truth angle]; scope 0: the whole take
  std::vector<std::size_t> active_;             // scratch: the scopes of the sample being added
  std::vector<ErrorSums> pooled_;               // [scope]: every angle, sample by sample
};

// Error of an estimated rigid transform against the true one (same direction, e.g. both
// master_depth_from_device_depth): the distance between the translations (mm) and the angle of
// the relative rotation estimated.rotation * truth.rotation^-1 (degrees, 0..180).
struct ExtrinsicError {
  double translation_mm = 0.0;
  double rotation_deg = 0.0;
};
ExtrinsicError ComputeExtrinsicError(const Rigid3d& estimated, const Rigid3d& truth);

}  // namespace kinmocap
