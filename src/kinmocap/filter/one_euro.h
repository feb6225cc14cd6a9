// File: one_euro.h
// -----------------------------------------------------------------------------
// The One Euro (1€) filter of Casiez, Roussel, Vogel, "1€ Filter: A Simple
// Speed-based Low-pass Filter for Noisy Input in Interactive Systems", CHI 2012,
// pp. 2527-2530, doi:10.1145/2207676.2208639: a first-order low-pass whose cutoff
// rises with speed (little jitter at rest, little lag when moving). Per sample,
// with Te the time since the previous sample (from the timestamps, so dropped
// frames and variable rates are handled):
//
//   alpha(fc)   = 1 / (1 + tau / Te),  tau = 1 / (2 pi fc)
//   v           = (x_i - x_{i-1}) / Te, low-passed with alpha(d_cutoff_hz) -> v^
//   fc          = min_cutoff_hz + beta * max(0, |v^| - dead_band)
//   x^_i        = x^_{i-1} + alpha(fc) * (x_i - x^_{i-1})
//
// The velocity is the raw sample-to-sample difference, as in the authors'
// reference implementation (casiez/OneEuroFilter, cpp/OneEuroFilter.cpp). For
// vectors the cutoff is shared by all axes and driven by the speed |v^| (so the
// filter is rotation invariant).
//
// kinmocap extension, the speed dead band: dead_band = speed_deadband +
// noise_deadband_factor * RMS(v_i - v_{i-1}) (a running estimate, time constant
// noise_time_constant). Without it, the noise-induced speed at rest (~80 mm/s for
// 10 mm of joint noise) keeps the cutoff high and forces the choice between jitter
// and lag; subtracting a speed the noise alone produces, scaled by the measured
// noise, keeps the cutoff at min_cutoff_hz at rest whatever the noise level. Set
// speed_deadband = noise_deadband_factor = 0 for the paper's filter exactly.
//
// Timestamps: a sample later than the previous one by more than reset_gap restarts
// the filter (the output is the sample itself); a sample at the previous sample's
// time is a duplicate and returns the previous output unchanged; a sample earlier
// than the previous one (clock restart) restarts the filter.
//
// Orientations (OneEuroQuaternionFilter): the same speed-adaptive cutoff, driven by
// the angular velocity (rotation vector of q_{i-1}^-1 q_i over Te, rad/s); the
// output is slerp(q^_{i-1}, q_i, alpha) with q_i sign-aligned to q^_{i-1} (q and -q
// are the same rotation), i.e. a first-order low-pass on the rotation manifold.
// Within 36 degrees the slerp is computed as a normalized linear interpolation
// (same result to within 0.06 degrees, no trigonometry).
//
// kinmocap extension, lag compensation (OneEuroOptions::compensate_lag, off by default): a first-order
// low-pass x^_i = x^_{i-1} + alpha (x_i - x^_{i-1}) following a ramp of velocity v settles at a lag
// of v Te (1 - alpha) / alpha behind it. With the option on, the output is the filter state plus that
// lag estimated from the significant velocity (the low-passed velocity shrunk by the dead band):
// y_i = x^_i + v_s Te (1 - alpha) / alpha. The state itself is unchanged (the correction is not fed
// back), so at rest (v_s = 0) the output is the plain filter's and on a ramp the steady-state lag is
// removed. Predict() extrapolates the compensated output. Used for fused streams
// (pipeline/session.h FusedStreamFilterOptions), where it brings the filter's cost on exact input
// within 1 mm of the unfiltered fusion (docs/results.md).
//
// Default parameters (positions in mm at 30 fps, tuned by simulation): a still
// joint with 10 mm per-axis noise that is temporally correlated like real Azure
// Kinect body tracking (lag-1/2/3 autocorrelations ~0.67/0.38/0.03 on the still
// joints of tests/data/pymocapviewer-azure-vicon, i.e. white noise averaged over
// 3 frames), and joints moving at 1.0-1.4 m/s with the same noise. Following the
// authors' recipe (lower min_cutoff until still jitter is acceptable, then raise
// beta until lag is acceptable) over a grid of min_cutoff 0.1-0.3 Hz, beta
// 0.005-0.2, d_cutoff 0.5-5 Hz and dead-band factors 0-0.35: min_cutoff_hz = 0.15
// keeps >= 3.6x less position std at rest for 5-15 mm noise with lag-1 correlation
// 0.5-0.7; beta = 0.05 Hz per mm/s keeps the lag < 5 ms at 1.0-1.4 m/s; d_cutoff_hz
// = 1; noise_deadband_factor = 0.3. Measured by tests/filter/one_euro_test.cc:
// position std 16.9 -> 3.6 mm (4.7x), mean acceleration 18.5 -> 0.41 mm/frame^2
// (44x); lag 2.8 ms at 1.4 m/s on a line, 2.9 ms on a 1.5 m circle, 4.1 ms at
// 1.0 m/s. Without the dead band the same cutoffs give < 3x; in the tuning runs the
// paper's filter reached 3x only with beta <= ~0.004 (min_cutoff 0.1, d_cutoff 0.5),
// lagging ~28 ms at 1.4 m/s and ~39 ms at 1.0 m/s.
// The price of strong smoothing at rest is lag on slow or reversing motion (below
// ~3x the noise speed the filter treats motion as noise): on a 250 mm sinusoid the
// RMS error against the truth rises from 17 (raw) to ~22 mm at 0.3 Hz and ~31 mm at
// 1 Hz; on walking it stays at the raw 17 mm. Lower noise_deadband_factor or raise
// min_cutoff_hz for less of that and less smoothing.
//
// Example:
//   OneEuroVectorFilter filter{OneEuroOptions()};
//   for (const Sample& s : samples)
//     smoothed.push_back(filter.Filter(s.position_mm, s.timestamp));
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <chrono>
#include <cstdint>
#include <optional>

namespace kinmocap {

struct OneEuroOptions {
  // Cutoff frequency at rest (speed within the dead band), Hz; > 0. Lower: less jitter, more lag on
  // slow motion.
  double min_cutoff_hz = 0.15;
  // Cutoff increase per unit of speed above the dead band, Hz per (unit/s): per mm/s for positions,
  // per rad/s for orientations; >= 0. Higher: less lag when moving, less smoothing in motion.
  double beta = 0.05;
  // Cutoff of the low-pass on the velocity that drives the cutoff, Hz; > 0.
  double d_cutoff_hz = 1.0;
  // Fixed part of the speed dead band, unit/s (mm/s for positions, rad/s for orientations); >= 0.
  double speed_deadband = 0.0;
  // Adaptive part of the dead band: this factor times the running RMS of the frame-to-frame change of
  // the raw velocity (unit/s, a measure of the noise); >= 0, 0 disables it.
  double noise_deadband_factor = 0.3;
  // Time constant of the running noise estimate; > 0.
  std::chrono::microseconds noise_time_constant{std::chrono::seconds(2)};
  // A sample more than this after the previous one restarts the filter; > 0.
  std::chrono::microseconds reset_gap{std::chrono::milliseconds(500)};
  // Lag compensation (vector filter only): the output is the low-pass state plus the steady-state lag
  // of a first-order low-pass on a ramp, SignificantVelocity() · Te · (1 − alpha) / alpha (see the
  // header comment). Zero at rest (the dead band), so it never adds jitter to a still joint.
  bool compensate_lag = false;

  void Check() const;
};

// Defaults for joint orientations (speeds in rad/s), scaled from the position defaults for ~3 degrees
// of orientation noise: min_cutoff 0.15 Hz, beta 10 Hz per rad/s, d_cutoff 1 Hz, noise factor 0.3.
// Measured (one_euro_test.cc): RMS angle error at rest 5.2 -> 1.3 degrees (3 degrees per axis,
// correlated), lag 10 ms on a 90 deg/s rotation.
OneEuroOptions DefaultOrientationOneEuroOptions();

namespace internal {

// alpha = 1 / (1 + tau / Te), tau = 1 / (2 pi cutoff_hz). cutoff_hz > 0, dt_s > 0.
double SmoothingFactor(double cutoff_hz, double dt_s);

// How a new sample relates to the previous one (see the timestamp rules above).
enum class SampleStep {
  kStart,      // first sample, after Reset(), after a gap > reset_gap or a backwards timestamp
  kDuplicate,  // same timestamp as the previous sample
  kNext,       // a normal step of dt_s seconds
};

// The speed-adaptive cutoff shared by every One Euro variant: the low-passed velocity, the running
// noise estimate and the dead band, for an N-dimensional velocity.
template <int N>
class AdaptiveCutoff {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;

  void Reset();
  // One step: raw velocity (unit/s) over dt_s > 0; returns alpha for the value filter.
  double Update(const OneEuroOptions& options, const Vector& raw_velocity, double dt_s);

  const Vector& velocity() const { return velocity_; }  // low-passed velocity, unit/s
  double dead_band() const { return dead_band_; }       // current dead band, unit/s
  // The low-passed velocity shrunk by the dead band (zero at rest): what constant-velocity
  // prediction should use.
  Vector SignificantVelocity() const;

 private:
  Vector velocity_ = Vector::Zero();
  Vector last_raw_velocity_ = Vector::Zero();
  bool has_raw_velocity_ = false;
  double noise_sq_ = 0.0;
  std::int64_t noise_samples_ = 0;
  double dead_band_ = 0.0;
  // Per-step constants cached for the last step length (most steps are one frame).
  double cached_dt_s_ = -1.0;
  double cached_velocity_alpha_ = 0.0;
  double cached_noise_weight_ = 0.0;
};

}  // namespace internal

// Scalar One Euro filter. Construction checks the options (throws std::invalid_argument).
class OneEuroFilter {
 public:
  explicit OneEuroFilter(const OneEuroOptions& options = OneEuroOptions());

  // Filters one sample taken at `timestamp`; returns the filtered value.
  double Filter(double value, std::chrono::microseconds timestamp);
  void Reset();

  bool initialized() const { return last_time_.has_value(); }
  double value() const { return value_; }                    // last output; 0 before the first sample
  double velocity() const { return cutoff_.velocity()(0); }  // low-passed derivative, unit/s
  const OneEuroOptions& options() const { return options_; }
  std::int64_t num_restarts() const { return num_restarts_; }  // kStart steps after the first

 private:
  OneEuroOptions options_;
  internal::AdaptiveCutoff<1> cutoff_;
  std::optional<std::chrono::microseconds> last_time_;
  double value_ = 0.0;
  double last_raw_ = 0.0;
  std::int64_t num_restarts_ = 0;
};

// 3-D One Euro filter (e.g. a joint position in mm): one cutoff for all axes, driven by the speed.
class OneEuroVectorFilter {
 public:
  explicit OneEuroVectorFilter(const OneEuroOptions& options = OneEuroOptions());

  Eigen::Vector3d Filter(const Eigen::Vector3d& value, std::chrono::microseconds timestamp);
  void Reset();

  // Constant-velocity extrapolation of the last output to `timestamp` with SignificantVelocity()
  // (so a joint at rest is held still). Requires initialized().
  Eigen::Vector3d Predict(std::chrono::microseconds timestamp) const;

  bool initialized() const { return last_time_.has_value(); }
  const Eigen::Vector3d& value() const { return value_; }                 // last output
  const Eigen::Vector3d& velocity() const { return cutoff_.velocity(); }  // unit/s
  Eigen::Vector3d SignificantVelocity() const { return cutoff_.SignificantVelocity(); }
  double dead_band() const { return cutoff_.dead_band(); }
  std::optional<std::chrono::microseconds> last_time() const { return last_time_; }
  const OneEuroOptions& options() const { return options_; }
  std::int64_t num_restarts() const { return num_restarts_; }

 private:
  OneEuroOptions options_;
  internal::AdaptiveCutoff<3> cutoff_;
  std::optional<std::chrono::microseconds> last_time_;
  Eigen::Vector3d state_ = Eigen::Vector3d::Zero();  // the low-pass state
  Eigen::Vector3d value_ = Eigen::Vector3d::Zero();  // the output: state_ (+ the lag compensation)
  Eigen::Vector3d last_raw_ = Eigen::Vector3d::Zero();
  std::int64_t num_restarts_ = 0;
};

// One Euro low-pass for unit quaternions (speeds in rad/s; use DefaultOrientationOneEuroOptions()).
// Inputs need not be normalized (they are normalized first); the output is a unit quaternion with the
// sign of the previous output (not canonicalized).
class OneEuroQuaternionFilter {
 public:
  explicit OneEuroQuaternionFilter(const OneEuroOptions& options = DefaultOrientationOneEuroOptions());

  Eigen::Quaterniond Filter(const Eigen::Quaterniond& value, std::chrono::microseconds timestamp);
  void Reset();

  bool initialized() const { return last_time_.has_value(); }
  const Eigen::Quaterniond& value() const { return value_; }
  const Eigen::Vector3d& angular_velocity() const { return cutoff_.velocity(); }  // rad/s, local axes
  const OneEuroOptions& options() const { return options_; }

 private:
  OneEuroOptions options_;
  internal::AdaptiveCutoff<3> cutoff_;
  std::optional<std::chrono::microseconds> last_time_;
  Eigen::Quaterniond value_ = Eigen::Quaterniond::Identity();
  Eigen::Quaterniond last_raw_ = Eigen::Quaterniond::Identity();
};

}  // namespace kinmocap
