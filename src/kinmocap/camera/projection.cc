#include "kinmocap/camera/projection.h"

#include "kinmocap/util/check.h"

#include <Eigen/LU>
#include <cmath>

namespace kinmocap {
namespace {

// Newton iterations for Undistort: quadratic convergence needs ~3-6 from the radial-only start.
constexpr int kMaxUndistortIterations = 20;
constexpr int kMaxStepHalvings = 10;
// Stop once the normalized residual is below this (~1e-10 px at f = 1000 px).
constexpr double kConvergedResidual = 1e-13;
// Accept the result only below this normalized residual (~1e-6 px at f = 1000 px).
constexpr double kAcceptedResidual = 1e-9;

// Throws unless the model is one the SDK can project (Brown-Conrady, Rational6KT).
void CheckProjectable(const CameraIntrinsics& intrinsics) {
  THROW_CHECK(
      intrinsics.model == DistortionModel::kBrownConrady || intrinsics.model == DistortionModel::kRational6KT,
      "only Brown-Conrady and Rational6KT intrinsics can be projected");
}

// Throws unless fx and fy are positive.
void CheckFocalLengths(const CameraIntrinsics& intrinsics) {
  THROW_CHECK_GT(intrinsics.fx, 0.0, "fx must be positive");
  THROW_CHECK_GT(intrinsics.fy, 0.0, "fy must be positive");
}

// d(distorted)/d(normalized) of the model from its evaluated terms.
Eigen::Matrix2d DistortionJacobian(const CameraIntrinsics& intrinsics, const DistortionTerms<double>& terms) {
  const auto& k = intrinsics.k;
  const double x = terms.x, y = terms.y, rs = terms.rs, rss = terms.rss;
  const double a = terms.numerator, b = terms.denominator, d = terms.radial;
  const double t = TangentialCrossFactor(intrinsics.model);
  const double p1 = intrinsics.p1;
  const double p2 = intrinsics.p2;
  const double da = k[0] + 2.0 * k[1] * rs + 3.0 * k[2] * rss;
  const double db = k[3] + 2.0 * k[4] * rs + 3.0 * k[5] * rss;
  const double dd = (da * b - a * db) / (b * b);  // d(radial)/d(r^2)
  Eigen::Matrix2d jacobian;
  jacobian(0, 0) = d + 2.0 * terms.x2 * dd + 6.0 * x * p2 + t * y * p1;
  jacobian(0, 1) = 2.0 * terms.xy * dd + 2.0 * y * p2 + t * x * p1;
  jacobian(1, 0) = 2.0 * terms.xy * dd + 2.0 * x * p1 + t * y * p2;
  jacobian(1, 1) = d + 2.0 * terms.y2 * dd + 6.0 * y * p1 + t * x * p2;
  return jacobian;
}

// Distort without the model check (the public entry points check once); the Jacobian is
// analytic, from the same terms as the value.
std::optional<Eigen::Vector2d> DistortUnchecked(const CameraIntrinsics& intrinsics,
                                                const Eigen::Vector2d& normalized,
                                                Eigen::Matrix2d* jacobian) {
  DistortionTerms<double> terms;
  if (!EvaluateDistortionTerms(intrinsics, normalized.x(), normalized.y(), &terms)) return std::nullopt;
  Eigen::Vector2d distorted;
  ApplyDistortion(intrinsics, terms, &distorted.x(), &distorted.y());
  if (jacobian != nullptr) *jacobian = DistortionJacobian(intrinsics, terms);
  return distorted;
}

}  // namespace

std::optional<Eigen::Vector2d> Distort(const CameraIntrinsics& intrinsics,
                                       const Eigen::Vector2d& normalized) {
  CheckProjectable(intrinsics);
  return DistortUnchecked(intrinsics, normalized, nullptr);
}

std::optional<Eigen::Vector2d> DistortWithJacobian(const CameraIntrinsics& intrinsics,
                                                   const Eigen::Vector2d& normalized,
                                                   Eigen::Matrix2d* d_distorted_d_normalized) {
  CheckProjectable(intrinsics);
  return DistortUnchecked(intrinsics, normalized, d_distorted_d_normalized);
}

std::optional<Eigen::Vector2d> Undistort(const CameraIntrinsics& intrinsics,
                                         const Eigen::Vector2d& distorted) {
  CheckProjectable(intrinsics);
  if (!distorted.allFinite()) return std::nullopt;
  const double max_rs = intrinsics.metric_radius * intrinsics.metric_radius;

  // Start from the radial-only inverse evaluated at the distorted radius (as the SDK does),
  // pulled inside the valid radius.
  const Eigen::Vector2d centred = distorted - Eigen::Vector2d(intrinsics.codx, intrinsics.cody);
  const double rs = centred.squaredNorm();
  const auto& k = intrinsics.k;
  const double a = 1.0 + k[0] * rs + k[1] * rs * rs + k[2] * rs * rs * rs;
  const double b = 1.0 + k[3] * rs + k[4] * rs * rs + k[5] * rs * rs * rs;
  Eigen::Vector2d start = centred * (a != 0.0 && b / a > 0.0 ? b / a : 1.0);
  if (start.squaredNorm() > 0.99 * max_rs) start *= std::sqrt(0.99 * max_rs / start.squaredNorm());
  Eigen::Vector2d estimate = start + Eigen::Vector2d(intrinsics.codx, intrinsics.cody);

  Eigen::Matrix2d jacobian;
  std::optional<Eigen::Vector2d> value = DistortUnchecked(intrinsics, estimate, &jacobian);
  if (!value) return std::nullopt;
  Eigen::Vector2d residual = distorted - *value;
  double residual_norm = residual.norm();
  for (int iteration = 0; iteration < kMaxUndistortIterations && residual_norm > kConvergedResidual;
       ++iteration) {
    const double determinant = jacobian.determinant();
    if (!(std::abs(determinant) > 1e-12)) break;
    const Eigen::Vector2d step = jacobian.inverse() * residual;
    // Damped Newton: halve the step until the residual decreases and the point stays valid.
    bool improved = false;
    double scale = 1.0;
    for (int halving = 0; halving <= kMaxStepHalvings; ++halving, scale *= 0.5) {
      const Eigen::Vector2d candidate = estimate + scale * step;
      Eigen::Matrix2d candidate_jacobian;
      const std::optional<Eigen::Vector2d> candidate_value =
          DistortUnchecked(intrinsics, candidate, &candidate_jacobian);
      if (!candidate_value) continue;
      const Eigen::Vector2d candidate_residual = distorted - *candidate_value;
      if (candidate_residual.norm() < residual_norm) {
        estimate = candidate;
        jacobian = candidate_jacobian;
        residual = candidate_residual;
        residual_norm = residual.norm();
        improved = true;
        break;
      }
    }
    if (!improved) break;
  }
  if (!(residual_norm <= kAcceptedResidual)) return std::nullopt;
  // A root where the model folds back (det J <= 0) is not a physical ray of the lens.
  if (!(jacobian.determinant() > 0.0)) return std::nullopt;
  return estimate;
}

std::optional<Eigen::Vector2d> Project(const CameraIntrinsics& intrinsics,
                                       const Eigen::Vector3d& point_in_camera_mm) {
  CheckProjectable(intrinsics);
  CheckFocalLengths(intrinsics);
  const double z = point_in_camera_mm.z();
  if (!(z > 0.0)) return std::nullopt;
  const std::optional<Eigen::Vector2d> distorted = DistortUnchecked(
      intrinsics, Eigen::Vector2d(point_in_camera_mm.x() / z, point_in_camera_mm.y() / z), nullptr);
  if (!distorted) return std::nullopt;
  return Eigen::Vector2d(intrinsics.fx * distorted->x() + intrinsics.cx,
                         intrinsics.fy * distorted->y() + intrinsics.cy);
}

std::optional<Eigen::Vector3d> Unproject(const CameraIntrinsics& intrinsics,
                                         const Eigen::Vector2d& pixel,
                                         double depth_mm) {
  CheckFocalLengths(intrinsics);
  if (!(depth_mm > 0.0) || !std::isfinite(depth_mm)) return std::nullopt;
  const Eigen::Vector2d distorted((pixel.x() - intrinsics.cx) / intrinsics.fx,
                                  (pixel.y() - intrinsics.cy) / intrinsics.fy);
  const std::optional<Eigen::Vector2d> normalized = Undistort(intrinsics, distorted);
  if (!normalized) return std::nullopt;
  return Eigen::Vector3d(normalized->x() * depth_mm, normalized->y() * depth_mm, depth_mm);
}

bool IsInImage(const CameraIntrinsics& intrinsics, const Eigen::Vector2d& pixel) {
  return pixel.x() >= -0.5 && pixel.x() < intrinsics.width - 0.5 && pixel.y() >= -0.5 &&
         pixel.y() < intrinsics.height - 0.5;
}

}  // namespace kinmocap
