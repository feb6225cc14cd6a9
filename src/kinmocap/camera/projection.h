// File: projection.h
// -----------------------------------------------------------------------------
// Pinhole projection with the 8-coefficient rational distortion model (k4a
// Brown-Conrady == OpenCV CALIB_RATIONAL_MODEL) and unprojection (iterative
// undistortion). Paper Equation 1: u = K * distort(X / Z).
//
// Example:
//   std::optional<Eigen::Vector2d> pixel = Project(color_intrinsics, joint_in_color_mm);
//   std::optional<Eigen::Vector3d> point = Unproject(depth_intrinsics, pixel, depth_mm);
#pragma once

#include <Eigen/Core>
#include <optional>

#include "kinmocap/camera/calibration.h"

namespace kinmocap {

// Distorts normalized coordinates; nullopt if r^2 > metric_radius^2.
std::optional<Eigen::Vector2d> Distort(const CameraIntrinsics& intrinsics, const Eigen::Vector2d& normalized);
// Inverse of Distort (iterative); nullopt if it does not converge or is outside the valid radius.
std::optional<Eigen::Vector2d> Undistort(const CameraIntrinsics& intrinsics, const Eigen::Vector2d& distorted);

// Projects a 3-D point in the camera frame (mm) to pixels. nullopt if Z <= 0 or outside
// the metric radius. Does not check the image bounds (see IsInImage).
std::optional<Eigen::Vector2d> Project(const CameraIntrinsics& intrinsics, const Eigen::Vector3d& point_in_camera_mm);
// Pixel + depth along Z (mm) to a 3-D point in the camera frame.
std::optional<Eigen::Vector3d> Unproject(const CameraIntrinsics& intrinsics,
                                         const Eigen::Vector2d& pixel,
                                         double depth_mm);
bool IsInImage(const CameraIntrinsics& intrinsics, const Eigen::Vector2d& pixel);

}  // namespace kinmocap
