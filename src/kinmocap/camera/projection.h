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
// Undistortion: Newton iterations on the analytic 2x2 Jacobian, as the SDK does, in double.
// Only kBrownConrady and kRational6KT can be projected (the SDK supports no others); the
// functions throw std::invalid_argument for kTheta / kPolynomial3K or fx, fy <= 0.
//
// Example:
//   std::optional<Eigen::Vector2d> pixel = Project(color_intrinsics, joint_in_color_mm);
//   std::optional<Eigen::Vector3d> point = Unproject(depth_intrinsics, *pixel, depth_mm);
#pragma once

#include <Eigen/Core>
#include <optional>

#include "kinmocap/camera/calibration.h"

namespace kinmocap {

// Distorts normalized coordinates; nullopt if r^2 > metric_radius^2.
std::optional<Eigen::Vector2d> Distort(const CameraIntrinsics& intrinsics, const Eigen::Vector2d& normalized);
// Distort plus its 2x2 Jacobian d(distorted)/d(normalized) (written when the result is valid
// and the pointer is not null).
std::optional<Eigen::Vector2d> DistortWithJacobian(const CameraIntrinsics& intrinsics,
                                                   const Eigen::Vector2d& normalized,
                                                   Eigen::Matrix2d* d_distorted_d_normalized);
// Inverse of Distort (iterative); nullopt if it does not converge or is outside the valid radius.
std::optional<Eigen::Vector2d> Undistort(const CameraIntrinsics& intrinsics, const Eigen::Vector2d& distorted);

// Projects a 3-D point in the camera frame (mm) to pixels. nullopt if Z <= 0 or outside
// the metric radius. Does not check the image bounds (see IsInImage).
std::optional<Eigen::Vector2d> Project(const CameraIntrinsics& intrinsics, const Eigen::Vector3d& point_in_camera_mm);
// Pixel + depth along Z (mm) to a 3-D point in the camera frame; nullopt if depth_mm <= 0 or
// the pixel does not undistort to a valid ray.
std::optional<Eigen::Vector3d> Unproject(const CameraIntrinsics& intrinsics,
                                         const Eigen::Vector2d& pixel,
                                         double depth_mm);
// True if the pixel lies on the image: -0.5 <= u < width - 0.5 and -0.5 <= v < height - 0.5
// ((0, 0) is the centre of the top-left pixel).
bool IsInImage(const CameraIntrinsics& intrinsics, const Eigen::Vector2d& pixel);

}  // namespace kinmocap
