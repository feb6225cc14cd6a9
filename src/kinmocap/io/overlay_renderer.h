// File: overlay_renderer.h
// -----------------------------------------------------------------------------
// Overlay images like Figure 9 of Jeong, Wang, Shah 2020: every device's
// skeleton (one colour per device) and the fused skeleton (thicker, its own
// colour) projected into the master colour camera with its intrinsics (paper
// Equation 1; camera/projection.h), drawn on the master colour frame when one
// is given, else on a plain dark background with a floor grid; a legend
// (top left) and a caption line (bottom). Written as PNG.
//
// Drawing rules:
//   - Skeleton joints are in the master colour frame (mm). A joint is drawn when
//     its confidence >= OverlayOptions::min_confidence: LOW as a hollow ring,
//     MEDIUM and HIGH filled; a bone (skeleton Bones()) when both ends are drawn.
//   - Projection uses the factory distortion by default; use_distortion = false is
//     the paper's zero-distortion projection (CameraIntrinsics::WithoutDistortion()).
//   - Floor grid: square cells of grid_spacing_mm in the plane through
//     FloorPlane::point_mm with normal FloorPlane::normal (master colour frame),
//     centred on point_mm, out to grid_half_extent_mm. Grid axes: u = the colour
//     camera's +X projected into the plane (its +Z when +X is nearly normal to
//     the floor), v = normal x u. Lines are drawn in short pieces so that they
//     bend with the lens distortion; pieces closer than 100 mm to the camera
//     plane or off the valid lens radius are skipped.
//   - Colours (BGR) and sizes come from OverlayOptions; device d uses
//     device_colors_bgr[d % size]: by default master red, as in the paper,
//     fused green.
//   - Several people: OverlayInput::more_device_skeletons / more_fused are drawn like the
//     first ones (same colours and sizes) without legend entries of their own.
// `kinmocap overlay` renders every colour frame of a recording with it (io/video_writer.h).
//
// Example:
//   OverlayInput input;
//   input.master_color = factory.ColorIntrinsics(ColorResolution::k720p);
//   input.device_skeletons = {OverlaySkeletonFromBody("master", body0, transforms[0]), std::nullopt,
//                             OverlaySkeletonFromBody("sub 2", body2, transforms[2])};
//   input.fused = OverlaySkeletonFromFused("fused", fused_frame.bodies[0]);
//   input.floor = FloorPlane{{0, 1000, 0}, {0, -1, 0}};
//   input.caption = "phase 2: subordinate 1 occluded";
//   KINMOCAP_RETURN_IF_ERROR(WriteOverlayPng(out_dir / "overlay_phase2.png",
//                                            RenderOverlay(input, OverlayOptions())));
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/skeleton/body.h"
#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace kinmocap {

// One skeleton to draw, in the master colour frame (mm).
struct OverlaySkeleton {
  std::string label;  // legend text, e.g. "master", "sub 1", "fused"
  std::array<Eigen::Vector3f, kNumJoints> position_mm{};
  std::array<Confidence, kNumJoints> confidence{};  // value-initialized: all NONE (not drawn)
};
// A device's body (in its depth frame) mapped into the master colour frame.
OverlaySkeleton OverlaySkeletonFromBody(std::string label,
                                        const Body& body_in_device_depth,
                                        const Rigid3d& master_color_from_device_depth);
// A fused body (already in the master colour frame).
OverlaySkeleton OverlaySkeletonFromFused(std::string label, const FusedBody& body);

// The floor as a plane in the master colour frame.
struct FloorPlane {
  Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();  // a point on the floor; the grid is centred here
  Eigen::Vector3d normal = -Eigen::Vector3d::UnitY();  // floor normal, any non-zero length, either sign
};
// The floor of a frame given as master_color_from_floor: the plane through the floor frame's origin
// with normal normal_in_floor (floor frame axes; UnitZ for a Z-up world, UnitY for a Y-up one).
FloorPlane FloorPlaneFromRigid(const Rigid3d& master_color_from_floor,
                               const Eigen::Vector3d& normal_in_floor = Eigen::Vector3d::UnitZ());

struct OverlayInput {
  // The master colour camera: image size, intrinsics, distortion.
  CameraIntrinsics master_color;
  // The master colour frame, CV_8UC3 BGR (CV_8UC4 BGRA accepted), master_color's size; empty: a
  // plain background with the floor grid.
  cv::Mat master_color_image;
  // device_skeletons[d]: device d's skeleton, or nullopt (not drawn, colour slot kept).
  std::vector<std::optional<OverlaySkeleton>> device_skeletons;
  std::optional<OverlaySkeleton> fused;  // drawn last, on top
  // More people (several bodies in a frame), without legend entries of their own: each drawn like
  // device_skeletons[first] (its colour) right after the device skeletons, and like `fused` after it.
  std::vector<std::pair<int, OverlaySkeleton>> more_device_skeletons;
  std::vector<OverlaySkeleton> more_fused;
  std::optional<FloorPlane> floor;  // grid drawn on the plain background (see draw_grid_on_image)
  std::string caption;              // one line at the bottom; empty: none
};

struct OverlayOptions {
  // true: factory distortion; false: the paper's zero-distortion projection (s = 1).
  bool use_distortion = true;
  // Joints below this are not drawn, LOW..HIGH.
  Confidence min_confidence = Confidence::kLow;
  int device_bone_thickness_px = 2;  // >= 1
  int fused_bone_thickness_px = 5;   // >= 1
  int device_joint_radius_px = 4;    // >= 2 (a LOW ring must have a hollow centre)
  int fused_joint_radius_px = 7;     // >= 2
  // Floor grid cell size, mm, > 0, and half side of the grid square, mm, >= grid_spacing_mm.
  double grid_spacing_mm = 500.0;
  double grid_half_extent_mm = 3000.0;
  // Also draw the grid on a real colour image.
  bool draw_grid_on_image = false;
  bool draw_legend = true;
  // Text size as an OpenCV font scale for a 720-pixel-high image (scaled with the height), > 0.
  double text_scale = 0.6;
  // BGR colours: per device (index d % size; non-empty), fused, background, grid, text.
  std::vector<cv::Scalar> device_colors_bgr = {cv::Scalar(0, 0, 255),     // red: master
                                               cv::Scalar(255, 144, 30),  // blue
                                               cv::Scalar(255, 0, 255),   // magenta
                                               cv::Scalar(0, 200, 255),   // orange
                                               cv::Scalar(255, 255, 0)};  // cyan
  cv::Scalar fused_color_bgr = cv::Scalar(0, 255, 0);                     // green
  cv::Scalar background_bgr = cv::Scalar(32, 32, 32);
  cv::Scalar grid_color_bgr = cv::Scalar(90, 90, 90);
  cv::Scalar text_color_bgr = cv::Scalar(235, 235, 235);

  void Check() const;
};

// The overlay image, CV_8UC3 BGR, master_color.width x master_color.height. Throws
// std::invalid_argument for invalid options, intrinsics without a positive image size, an image of
// another size or type, or a floor normal of zero length.
cv::Mat RenderOverlay(const OverlayInput& input, const OverlayOptions& options);

// Encodes `image` as PNG and writes it atomically (io/file_util.h). InvalidArgument for an empty
// image or one PNG cannot hold; kUnavailable when the file cannot be written.
Status WriteOverlayPng(const std::filesystem::path& path, const cv::Mat& image);

}  // namespace kinmocap
