// File: kabsch.h
// -----------------------------------------------------------------------------
// Weighted least-squares rigid fit of two corresponding 3-D point sets:
//
//   target_from_source = argmin_{R in SO(3), t}  sum_i w_i |R s_i + t - t_i|^2
//
// by the SVD of the weighted cross-covariance (K. S. Arun, T. S. Huang, S. D. Blostein, "Least-
// Squares Fitting of Two 3-D Point Sets", IEEE TPAMI 9(5), 1987), with the reflection fix of
// S. Umeyama ("Least-Squares Estimation of Transformation Parameters Between Two Point Patterns",
// IEEE TPAMI 13(4), 1991): when det(V U^T) < 0 the singular vector of the smallest singular value
// is negated, so the result is always a proper rotation (det R = +1). The original system neither
// fixed the sign nor returned a valid translation in that case (docs/azure-kinect.md P3).
//
// Example:
//   StatusOr<RigidFit> fit = FitRigidTransform(joints_in_sub, joints_in_master);
//   if (!fit.ok()) return fit.status();
//   const Rigid3d master_from_sub = fit->target_from_source;  // fit->rms_mm: residual
#pragma once

#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <span>
#include <vector>

namespace kinmocap {

struct RigidFit {
  Rigid3d target_from_source;  // maps source points onto target points (mm)
  double rms_mm = 0.0;         // weighted RMS of |target_from_source * s_i - t_i| (mm)
  // True when the unconstrained SVD solution was a reflection and the Umeyama sign fix was applied
  // (always for exactly coplanar input whose SVD came out with det -1, and for mirrored data).
  bool reflection_fixed = false;
};

// Fits target_from_source to corresponding points (source_points[i] <-> target_points[i], mm).
// weights: empty = all 1, else one non-negative weight per point.
// Throws std::invalid_argument when the spans differ in size, a weight is negative or not finite,
// or weights has the wrong size. Returns FailedPrecondition when the problem has no unique
// solution: fewer than 3 points with positive weight, all weights zero, or the points (of either
// set) coincident or collinear.
StatusOr<RigidFit> FitRigidTransform(std::span<const Eigen::Vector3d> source_points,
                                     std::span<const Eigen::Vector3d> target_points,
                                     std::span<const double> weights = {});

}  // namespace kinmocap
