#include "kinmocap/calib/kabsch.h"

#include "kinmocap/util/check.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <string>

namespace kinmocap {
namespace {

// Relative size of the second principal variance below which a point set counts as collinear.
constexpr double kCollinearVarianceRatio = 1e-10;

// Empty when the weighted scatter of `points` spans at least a plane; otherwise why not.
std::string SpreadProblem(std::span<const Eigen::Vector3d> points,
                          std::span<const double> weights,
                          const Eigen::Vector3d& centroid) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    const Eigen::Vector3d d = points[i] - centroid;
    scatter.noalias() += w * d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d values = eigen.eigenvalues();  // ascending
  if (!(values(2) > 0.0)) return "coincident";
  if (values(1) <= kCollinearVarianceRatio * values(2)) return "collinear";
  return "";
}

}  // namespace

StatusOr<RigidFit> FitRigidTransform(std::span<const Eigen::Vector3d> source_points,
                                     std::span<const Eigen::Vector3d> target_points,
                                     std::span<const double> weights) {
  THROW_CHECK_EQ(source_points.size(), target_points.size(), "source and target need one point each");
  THROW_CHECK(weights.empty() || weights.size() == source_points.size(),
              "weights must be empty or one per point");
  const std::size_t n = source_points.size();
  int positive = 0;
  double weight_sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    THROW_CHECK(std::isfinite(w) && w >= 0.0, "weights must be finite and non-negative");
    positive += w > 0.0 ? 1 : 0;
    weight_sum += w;
  }
  if (positive < 3) {
    return FailedPreconditionError("rigid fit needs at least 3 point pairs with positive weight, got " +
                                   std::to_string(positive));
  }

  Eigen::Vector3d source_centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d target_centroid = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    source_centroid += w * source_points[i];
    target_centroid += w * target_points[i];
  }
  source_centroid /= weight_sum;
  target_centroid /= weight_sum;

  const std::string source_problem = SpreadProblem(source_points, weights, source_centroid);
  const std::string target_problem = SpreadProblem(target_points, weights, target_centroid);
  if (!source_problem.empty() || !target_problem.empty()) {
    const bool source = !source_problem.empty();
    return FailedPreconditionError(
        std::string("rigid fit is degenerate: the ") + (source ? "source" : "target") + " points are " +
        (source ? source_problem : target_problem) + " (" + std::to_string(positive) + " pairs)");
  }

  // Cross-covariance H = sum w (s - s0)(t - t0)^T; R = V D U^T with H = U S V^T.
  Eigen::Matrix3d cross = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    cross.noalias() +=
        w * (source_points[i] - source_centroid) * (target_points[i] - target_centroid).transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cross, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& u = svd.matrixU();
  const Eigen::Matrix3d& v = svd.matrixV();
  Eigen::Vector3d d(1.0, 1.0, 1.0);
  RigidFit fit;
  if ((v * u.transpose()).determinant() < 0.0) {
    d(2) = -1.0;  // singular values are sorted descending: flip the smallest one's vector
    fit.reflection_fixed = true;
  }
  const Eigen::Matrix3d rotation = v * d.asDiagonal() * u.transpose();
  const Eigen::Vector3d translation = target_centroid - rotation * source_centroid;
  fit.target_from_source = Rigid3d(Eigen::Quaterniond(rotation), translation);

  const Eigen::Matrix3d r = fit.target_from_source.RotationMatrix();
  double squared_sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    squared_sum += w * (r * source_points[i] + translation - target_points[i]).squaredNorm();
  }
  fit.rms_mm = std::sqrt(squared_sum / weight_sum);
  return fit;
}

}  // namespace kinmocap
