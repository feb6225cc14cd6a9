// File: projection.h
// -----------------------------------------------------------------------------
// Pinhole projection with the 8-coefficient rational distortion model (k4a
// Brown-Conrady == OpenCV CALIB_RATIONAL_MODEL) and unprojection (iterative
// undistortion). Paper Equation 1: u = K * distort(X / Z).
//
// Model (docs/azure-kinect.md §4.4; D. C. Brown, "Decentering distortion of lenses", Photogrammetric
// Engineering 32(3), 1966, with OpenCV's rational radial term), on normalized (x, y) minus the centre of
// distortion (codx, cody), r^2 = x^2 + y^2:
//   radial = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
//   x_d = x radial + (r^2 + 2x^2) p2 + 2xy p1,   y_d = y radial + (r^2 + 2y^2) p1 + 2xy p2
// Rational6KT drops the factor 2 on the xy terms. r^2 > metric_radius^2 is invalid.
// The model is written once, as templates over the scalar type (DistortNormalized below: double here,
// ceres::Jet in the board calibration's automatic differentiation), so every user distorts alike.
// Undistortion: Newton iterations on the analytic 2x2 Jacobian, as the SDK does, in double.
// Only kBrownConrady and kRational6KT can be projected (the SDK supports no others); the
// functions throw std::invalid_argument for kTheta / kPolynomial3K or fx, fy <= 0.
//
// Example:
//   std::optional<Eigen::Vector2d> pixel = Project(color_intrinsics, joint_in_color_mm);
//   std::optional<Eigen::Vector3d> point = Unproject(depth_intrinsics, *pixel, depth_mm);
#pragma once

#include "kinmocap/camera/calibration.h"

#include <Eigen/Core>
#include <optional>

namespace kinmocap {

// Factor on the tangential xy cross terms: 2 for Brown-Conrady, 1 for the deprecated Rational6KT.
inline double TangentialCrossFactor(DistortionModel model) {
  return model == DistortionModel::kRational6KT ? 1.0 : 2.0;
}

// The terms of the model at one point, shared by the distorted value and its analytic Jacobian.
template <typename T>
struct DistortionTerms {
  T x, y;                    // normalized minus the centre of distortion
  T x2, y2, xy, rs, rss;     // x^2, y^2, xy, r^2, r^4
  T numerator, denominator;  // 1 + k1 r^2 + k2 r^4 + k3 r^6,  1 + k4 r^2 + k5 r^4 + k6 r^6
  T radial;                  // numerator / denominator
};

// Evaluates the terms of the model at normalized (x, y); false if r^2 > metric_radius^2 (or NaN)
// or the radial denominator is 0. T: double or an automatic-differentiation type (ceres::Jet).
template <typename T>
bool EvaluateDistortionTerms(const CameraIntrinsics& intrinsics,
                             const T& x_normalized,
                             const T& y_normalized,
                             DistortionTerms<T>* terms) {
  DistortionTerms<T>& t = *terms;
  t.x = x_normalized - T(intrinsics.codx);
  t.y = y_normalized - T(intrinsics.cody);
  t.x2 = t.x * t.x;
  t.y2 = t.y * t.y;
  t.xy = t.x * t.y;
  t.rs = t.x2 + t.y2;
  // Written so that NaN input is invalid too.
  if (!(t.rs <= T(intrinsics.metric_radius * intrinsics.metric_radius))) return false;
  t.rss = t.rs * t.rs;
  const T rsc = t.rss * t.rs;
  const auto& k = intrinsics.k;
  t.numerator = T(1.0) + T(k[0]) * t.rs + T(k[1]) * t.rss + T(k[2]) * rsc;
  t.denominator = T(1.0) + T(k[3]) * t.rs + T(k[4]) * t.rss + T(k[5]) * rsc;
  if (t.denominator == T(0.0)) return false;
  t.radial = t.numerator / t.denominator;
  return true;
}

// Applies radial and tangential distortion to evaluated terms (the model in the file comment).
template <typename T>
void ApplyDistortion(const CameraIntrinsics& intrinsics,
                     const DistortionTerms<T>& t,
                     T* x_distorted,
                     T* y_distorted) {
  const T cross(TangentialCrossFactor(intrinsics.model));
  const T p1(intrinsics.p1);
  const T p2(intrinsics.p2);
  *x_distorted = t.x * t.radial + (t.rs + T(2.0) * t.x2) * p2 + cross * t.xy * p1 + T(intrinsics.codx);
  *y_distorted = t.y * t.radial + (t.rs + T(2.0) * t.y2) * p1 + cross * t.xy * p2 + T(intrinsics.cody);
}

// The distortion model on normalized coordinates, generic over the scalar T (double or ceres::Jet);
// false (outputs untouched) if r^2 > metric_radius^2, NaN or a zero radial denominator. Does not
// check the model (see Distort).
template <typename T>
bool DistortNormalized(const CameraIntrinsics& intrinsics,
                       const T& x_normalized,
                       const T& y_normalized,
                       T* x_distorted,
                       T* y_distorted) {
  DistortionTerms<T> terms;
  if (!EvaluateDistortionTerms(intrinsics, x_normalized, y_normalized, &terms)) return false;
  ApplyDistortion(intrinsics, terms, x_distorted, y_distorted);
  return true;
}

// Distorts normalized coordinates; nullopt if r^2 > metric_radius^2.
std::optional<Eigen::Vector2d> Distort(const CameraIntrinsics& intrinsics, const Eigen::Vector2d& normalized);
// Distort plus its 2x2 Jacobian d(distorted)/d(normalized) (written when the result is valid
// and the pointer is not null).
std::optional<Eigen::Vector2d> DistortWithJacobian(const CameraIntrinsics& intrinsics,
                                                   const Eigen::Vector2d& normalized,
                                                   Eigen::Matrix2d* d_distorted_d_normalized);
// Inverse of Distort (iterative); nullopt if it does not converge or is outside the valid radius.
std::optional<Eigen::Vector2d> Undistort(const CameraIntrinsics& intrinsics,
                                         const Eigen::Vector2d& distorted);

// Projects a 3-D point in the camera frame (mm) to pixels. nullopt if Z <= 0 or outside
// the metric radius. Does not check the image bounds (see IsInImage).
std::optional<Eigen::Vector2d> Project(const CameraIntrinsics& intrinsics,
                                       const Eigen::Vector3d& point_in_camera_mm);
// Pixel + depth along Z (mm) to a 3-D point in the camera frame; nullopt if depth_mm <= 0 or
// the pixel does not undistort to a valid ray.
std::optional<Eigen::Vector3d> Unproject(const CameraIntrinsics& intrinsics,
                                         const Eigen::Vector2d& pixel,
                                         double depth_mm);
// True if the pixel lies on the image: -0.5 <= u < width - 0.5 and -0.5 <= v < height - 0.5
// ((0, 0) is the centre of the top-left pixel).
bool IsInImage(const CameraIntrinsics& intrinsics, const Eigen::Vector2d& pixel);

}  // namespace kinmocap
