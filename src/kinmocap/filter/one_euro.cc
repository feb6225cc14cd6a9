#include "kinmocap/filter/one_euro.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>

namespace kinmocap {
namespace {

using std::chrono::microseconds;

double Seconds(microseconds duration) { return static_cast<double>(duration.count()) * 1e-6; }

// Classifies a new sample against the previous sample time (see the header's timestamp rules).
internal::SampleStep Classify(const std::optional<microseconds>& last_time,
                              microseconds timestamp,
                              microseconds reset_gap,
                              double* dt_s) {
  if (!last_time.has_value()) return internal::SampleStep::kStart;
  const microseconds dt = timestamp - *last_time;
  if (dt.count() == 0) return internal::SampleStep::kDuplicate;
  if (dt.count() < 0 || dt > reset_gap) return internal::SampleStep::kStart;
  *dt_s = Seconds(dt);
  return internal::SampleStep::kNext;
}

// Rotation vector (axis * angle, rad) of a unit quaternion, angle in [0, pi].
Eigen::Vector3d RotationVector(Eigen::Quaterniond q) {
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const double sin_half = q.vec().norm();
  if (sin_half < 0.1 && q.w() > 0.99) {
    // angle / sin_half = (2 / w) atan(z) / z, z = sin_half / w <= 0.102: series to z^4 (error < 2e-7).
    const double z2 = (sin_half * sin_half) / (q.w() * q.w());
    return q.vec() * ((2.0 / q.w()) * (1.0 - z2 / 3.0 + z2 * z2 / 5.0));
  }
  const double angle = 2.0 * std::atan2(sin_half, q.w());
  return q.vec() * (angle / sin_half);
}

}  // namespace

void OneEuroOptions::Check() const {
  THROW_CHECK_GT(min_cutoff_hz, 0.0, "OneEuroOptions.min_cutoff_hz must be positive");
  THROW_CHECK_GE(beta, 0.0, "OneEuroOptions.beta must be >= 0");
  THROW_CHECK_GT(d_cutoff_hz, 0.0, "OneEuroOptions.d_cutoff_hz must be positive");
  THROW_CHECK_GE(speed_deadband, 0.0, "OneEuroOptions.speed_deadband must be >= 0");
  THROW_CHECK_GE(noise_deadband_factor, 0.0, "OneEuroOptions.noise_deadband_factor must be >= 0");
  THROW_CHECK_GT(noise_time_constant.count(), 0, "OneEuroOptions.noise_time_constant must be positive");
  THROW_CHECK_GT(reset_gap.count(), 0, "OneEuroOptions.reset_gap must be positive");
  THROW_CHECK(std::isfinite(min_cutoff_hz) && std::isfinite(beta) && std::isfinite(d_cutoff_hz) &&
                  std::isfinite(speed_deadband) && std::isfinite(noise_deadband_factor),
              "OneEuroOptions fields must be finite");
}

OneEuroOptions DefaultOrientationOneEuroOptions() {
  OneEuroOptions options;
  options.min_cutoff_hz = 0.15;
  options.beta = 10.0;
  options.d_cutoff_hz = 1.0;
  options.noise_deadband_factor = 0.3;
  return options;
}

namespace internal {

double SmoothingFactor(double cutoff_hz, double dt_s) {
  // 1 / (1 + tau / Te) with tau = 1 / (2 pi fc), written with one division.
  const double r = 2.0 * M_PI * cutoff_hz * dt_s;
  return r / (1.0 + r);
}

template <int N>
void AdaptiveCutoff<N>::Reset() {
  *this = AdaptiveCutoff<N>();
}

template <int N>
double AdaptiveCutoff<N>::Update(const OneEuroOptions& options, const Vector& raw_velocity, double dt_s) {
  if (dt_s != cached_dt_s_) {
    cached_dt_s_ = dt_s;
    cached_velocity_alpha_ = SmoothingFactor(options.d_cutoff_hz, dt_s);
    const double tau_s = Seconds(options.noise_time_constant);
    cached_noise_weight_ = dt_s / (tau_s + dt_s);
  }
  if (options.noise_deadband_factor > 0.0) {
    if (has_raw_velocity_) {
      const double change_sq = (raw_velocity - last_raw_velocity_).squaredNorm();
      // Running mean until the window fills, then an exponential average.
      ++noise_samples_;
      double weight = cached_noise_weight_;
      if (static_cast<double>(noise_samples_) * cached_noise_weight_ < 1.0) {
        weight = 1.0 / static_cast<double>(noise_samples_);
      }
      noise_sq_ += weight * (change_sq - noise_sq_);
    }
    last_raw_velocity_ = raw_velocity;
    has_raw_velocity_ = true;
  }
  velocity_ += cached_velocity_alpha_ * (raw_velocity - velocity_);
  dead_band_ = options.speed_deadband + options.noise_deadband_factor * std::sqrt(noise_sq_);
  const double speed = std::max(0.0, velocity_.norm() - dead_band_);
  return SmoothingFactor(options.min_cutoff_hz + options.beta * speed, dt_s);
}

template <int N>
typename AdaptiveCutoff<N>::Vector AdaptiveCutoff<N>::SignificantVelocity() const {
  const double speed = velocity_.norm();
  if (speed <= dead_band_ || speed <= 0.0) return Vector::Zero();
  return velocity_ * ((speed - dead_band_) / speed);
}

template class AdaptiveCutoff<1>;
template class AdaptiveCutoff<3>;

}  // namespace internal

// ---------------------------------------------------------------------------------------------
// Scalar.

OneEuroFilter::OneEuroFilter(const OneEuroOptions& options) : options_(options) { options_.Check(); }

void OneEuroFilter::Reset() {
  cutoff_.Reset();
  last_time_.reset();
  value_ = 0.0;
  last_raw_ = 0.0;
}

double OneEuroFilter::Filter(double value, microseconds timestamp) {
  double dt_s = 0.0;
  switch (Classify(last_time_, timestamp, options_.reset_gap, &dt_s)) {
    case internal::SampleStep::kDuplicate:
      return value_;
    case internal::SampleStep::kStart:
      if (last_time_.has_value()) ++num_restarts_;
      cutoff_.Reset();
      value_ = value;
      break;
    case internal::SampleStep::kNext: {
      const double alpha =
          cutoff_.Update(options_, Eigen::Matrix<double, 1, 1>((value - last_raw_) / dt_s), dt_s);
      value_ += alpha * (value - value_);
      break;
    }
  }
  last_raw_ = value;
  last_time_ = timestamp;
  return value_;
}

// ---------------------------------------------------------------------------------------------
// 3-D vector.

OneEuroVectorFilter::OneEuroVectorFilter(const OneEuroOptions& options) : options_(options) {
  options_.Check();
}

void OneEuroVectorFilter::Reset() {
  cutoff_.Reset();
  last_time_.reset();
  state_.setZero();
  value_.setZero();
  last_raw_.setZero();
}

Eigen::Vector3d OneEuroVectorFilter::Filter(const Eigen::Vector3d& value, microseconds timestamp) {
  double dt_s = 0.0;
  switch (Classify(last_time_, timestamp, options_.reset_gap, &dt_s)) {
    case internal::SampleStep::kDuplicate:
      return value_;
    case internal::SampleStep::kStart:
      if (last_time_.has_value()) ++num_restarts_;
      cutoff_.Reset();
      state_ = value;
      value_ = value;
      break;
    case internal::SampleStep::kNext: {
      const double alpha = cutoff_.Update(options_, (value - last_raw_) / dt_s, dt_s);
      state_ += alpha * (value - state_);
      value_ = state_;
      if (options_.compensate_lag) value_ += cutoff_.SignificantVelocity() * (dt_s * (1.0 - alpha) / alpha);
      break;
    }
  }
  last_raw_ = value;
  last_time_ = timestamp;
  return value_;
}

Eigen::Vector3d OneEuroVectorFilter::Predict(microseconds timestamp) const {
  THROW_CHECK(initialized(), "OneEuroVectorFilter::Predict needs at least one sample");
  return value_ + cutoff_.SignificantVelocity() * Seconds(timestamp - *last_time_);
}

// ---------------------------------------------------------------------------------------------
// Quaternion.

OneEuroQuaternionFilter::OneEuroQuaternionFilter(const OneEuroOptions& options) : options_(options) {
  options_.Check();
}

void OneEuroQuaternionFilter::Reset() {
  cutoff_.Reset();
  last_time_.reset();
  value_.setIdentity();
  last_raw_.setIdentity();
}

Eigen::Quaterniond OneEuroQuaternionFilter::Filter(const Eigen::Quaterniond& value, microseconds timestamp) {
  const double norm_sq = value.squaredNorm();
  THROW_CHECK(norm_sq > 0.0 && std::isfinite(norm_sq),
              "OneEuroQuaternionFilter: zero or non-finite quaternion");
  Eigen::Quaterniond q = value;
  if (std::abs(norm_sq - 1.0) > 1e-6) q.coeffs() /= std::sqrt(norm_sq);
  double dt_s = 0.0;
  switch (Classify(last_time_, timestamp, options_.reset_gap, &dt_s)) {
    case internal::SampleStep::kDuplicate:
      return value_;
    case internal::SampleStep::kStart:
      cutoff_.Reset();
      value_ = q;
      break;
    case internal::SampleStep::kNext: {
      const Eigen::Vector3d angular_velocity = RotationVector(last_raw_.conjugate() * q) / dt_s;
      const double alpha = cutoff_.Update(options_, angular_velocity, dt_s);
      Eigen::Quaterniond aligned = q;
      double dot = value_.dot(aligned);
      if (dot < 0.0) {
        aligned.coeffs() = -aligned.coeffs();
        dot = -dot;
      }
      if (dot > 0.95) {
        // Within ~36 degrees normalized linear interpolation equals slerp to within 0.06 degrees
        // and costs no trigonometry.
        value_.coeffs() = (1.0 - alpha) * value_.coeffs() + alpha * aligned.coeffs();
        value_.normalize();
      } else {
        value_ = value_.slerp(alpha, aligned).normalized();
      }
      break;
    }
  }
  last_raw_ = q;
  last_time_ = timestamp;
  return value_;
}

}  // namespace kinmocap
