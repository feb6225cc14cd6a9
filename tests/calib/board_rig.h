// File: board_rig.h
// -----------------------------------------------------------------------------
// Fixture for the target-calibration tests and benchmark: a rig like the
// simulator's default (devices on a 2.5 m ring, 120° apart, colour cameras 1.2 m
// high aiming at a point 1 m above the centre), each device with the real factory
// calibration of unit 001514394512 (sim/reference_calibration.h), perturbed per
// device, and helpers to render a board through it (sim/board_renderer.h) or to
// project its corners directly (no images).
//
// Example:
//   BoardRig rig = MakeBoardRig({});
//   BoardRenderer renderer(BoardTextureFor(spec), rig.render_cameras, {});
//   // rig.master_color_from_device_color[d] / master_depth_from_device_depth[d] are the truth.
#pragma once

#include "kinmocap/calib/board.h"
#include "kinmocap/calib/target_calibration.h"
#include "kinmocap/camera/projection.h"
#include "kinmocap/sim/board_renderer.h"
#include "kinmocap/sim/reference_calibration.h"

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

namespace kinmocap::testing {

struct BoardRigOptions {
  int num_devices = 3;
  double radius_mm = 2500.0;
  double height_mm = 1200.0;
  double look_at_height_mm = 1000.0;
};

struct BoardRig {
  std::vector<TargetCamera> cameras;                    // [0] = master
  std::vector<BoardRenderCamera> render_cameras;        // same order
  std::vector<Rigid3d> master_color_from_device_color;  // truth
  std::vector<Rigid3d> master_depth_from_device_depth;  // truth
};

inline Rigid3d LookAtFrom(const Eigen::Vector3d& position, const Eigen::Vector3d& target) {
  const Eigen::Vector3d up(0, 0, 1);
  const Eigen::Vector3d z = (target - position).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return Rigid3d::FromRotationMatrix(r, position);
}

inline BoardRig MakeBoardRig(const BoardRigOptions& options) {
  BoardRig rig;
  const FactoryCalibration& real = ReferenceFactoryCalibration();
  std::vector<Rigid3d> world_from_color;
  for (int d = 0; d < options.num_devices; ++d) {
    const double azimuth = d * 2.0 * M_PI / options.num_devices;
    TargetCamera camera;
    camera.name = d == 0 ? "master" : "sub" + std::to_string(d);
    camera.role = d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate;
    camera.intrinsics = real.ColorIntrinsics(ColorResolution::k720p);
    // A different unit of the same model: focal length, principal point, depth->colour.
    camera.intrinsics.fx *= 1.0 + 0.003 * (d - 1);
    camera.intrinsics.fy *= 1.0 + 0.003 * (d - 1);
    camera.intrinsics.cx += 2.0 * (d - 1);
    camera.intrinsics.cy -= 1.5 * (d - 1);
    camera.color_from_depth =
        Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.002 * d, Eigen::Vector3d::UnitY())),
                Eigen::Vector3d(0.3 * d, -0.2 * d, 0.1 * d)) *
        real.color_from_depth;
    FactoryCalibration factory = real;
    factory.serial = camera.name;
    factory.color_from_depth = camera.color_from_depth;
    camera.factory = factory;
    const Eigen::Vector3d position(
        options.radius_mm * std::cos(azimuth), options.radius_mm * std::sin(azimuth), options.height_mm);
    world_from_color.push_back(LookAtFrom(position, Eigen::Vector3d(0, 0, options.look_at_height_mm)));
    BoardRenderCamera render;
    render.name = camera.name;
    render.intrinsics = camera.intrinsics;
    render.world_from_camera = world_from_color.back();
    rig.cameras.push_back(camera);
    rig.render_cameras.push_back(render);
  }
  for (int d = 0; d < options.num_devices; ++d) {
    const Rigid3d master_color_from_device_color = world_from_color[0].Inverse() * world_from_color[d];
    rig.master_color_from_device_color.push_back(master_color_from_device_color);
    rig.master_depth_from_device_depth.push_back(rig.cameras[0].color_from_depth.Inverse() *
                                                 master_color_from_device_color *
                                                 rig.cameras[d].color_from_depth);
  }
  return rig;
}

// Texture of a board spec, `texels_per_square` texels per square, one square of white margin. Pick
// it so that marker bits fall on texel boundaries (60 for charuco:5x7:150mm:90mm:DICT_4X4_50).
inline BoardTexture BoardTextureFor(const BoardSpec& spec, int texels_per_square = 60) {
  const BoardDrawing drawing = DrawBoard(spec, texels_per_square / spec.square_mm, spec.square_mm);
  return BoardTexture{drawing.image, drawing.pixels_per_mm, drawing.origin_px};
}

inline std::string ImageName(const std::string& device, int view) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%04d.png", view);
  return device + "/" + buffer;
}

// Loader over a rendered sequence (names "<device>/<view>.png").
inline ViewImageLoader LoaderFor(const BoardSequence& sequence, const BoardRig& rig) {
  return [&sequence, &rig](int view, int device) -> StatusOr<ViewImage> {
    return ViewImage{sequence.images[device][view], ImageName(rig.cameras[device].name, view)};
  };
}

// Detections made by projecting the true corners (no images): a device "finds" the board when it
// sees at least `min_fraction` of the corners; pixel noise N(0, noise_px) per axis.
inline BoardDetectionTable ProjectedDetections(const BoardRig& rig,
                                               const BoardSpec& spec,
                                               const std::vector<Rigid3d>& world_from_board,
                                               double noise_px,
                                               std::uint32_t seed,
                                               double min_fraction = 1.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px);
  const std::vector<Eigen::Vector3d> corners = spec.CornerPositions();
  BoardDetectionTable table(world_from_board.size(), std::vector<BoardDetection>(rig.cameras.size()));
  for (std::size_t v = 0; v < world_from_board.size(); ++v) {
    for (std::size_t d = 0; d < rig.cameras.size(); ++d) {
      BoardDetection& det = table[v][d];
      det.source = ImageName(rig.cameras[d].name, static_cast<int>(v));
      const Rigid3d camera_from_board =
          rig.render_cameras[d].world_from_camera.Inverse() * world_from_board[v];
      const CameraIntrinsics& in = rig.cameras[d].intrinsics;
      if (CountVisibleCorners(in, camera_from_board, corners) < min_fraction * corners.size()) {
        det.message = "not visible";
        continue;
      }
      for (std::size_t i = 0; i < corners.size(); ++i) {
        const std::optional<Eigen::Vector2d> p = Project(in, camera_from_board * corners[i]);
        if (!p || p->x() < 5 || p->y() < 5 || p->x() > in.width - 6 || p->y() > in.height - 6) continue;
        det.corner_ids.push_back(static_cast<int>(i));
        det.corners_px.push_back(*p + Eigen::Vector2d(noise(rng), noise(rng)));
      }
      det.found = true;
      det.orientation_ambiguous = spec.IsSymmetric();
    }
  }
  return table;
}

}  // namespace kinmocap::testing
