// File: board_renderer.h
// -----------------------------------------------------------------------------
// Renders a printed calibration board (chessboard or ChArUco texture) moved through a
// rig into every virtual colour camera's image, through the camera's real intrinsics
// and distortion, with blur, noise, occlusion and the board leaving the frame — the
// ground-truth fixture of the target calibration (calib/target_calibration.h).
//
// Rendering is an inverse map per pixel: the four corners of each pixel are undistorted
// (camera/projection.h model; Newton steps from an interpolated start, once per camera),
// turned into rays, intersected with the board plane and mapped into the texture; the pixel value is the
// exact mean of the (piecewise-constant) texture over the axis-aligned box around those four points, read
// from a summed-area table (Crow, "Summed-area tables for texture mapping", SIGGRAPH 1984) — so edges are
// anti-aliased without supersampling and the box is centred on the pixel, which keeps the
// corners' saddle points unbiased. Pixels partly off the board mix with the background.
// Then optional occluder, Gaussian blur (optics) and Gaussian noise. The back of the board
// renders as a plain grey plate. The inputs are plain (no dependency on calib or the main
// simulator): a texture with its mm mapping (calib/board.h DrawBoard gives one) and a list
// of cameras with world_from_camera.
//
// Example:
//   BoardDrawing drawing = DrawBoard(spec, 64 / spec.square_mm, spec.square_mm);  // calib
//   BoardRenderer renderer({drawing.image, drawing.pixels_per_mm, drawing.origin_px}, cameras, {});
//   std::vector<Rigid3d> poses = *GenerateBoardPoses(cameras, spec.CornerPositions(), 30, motion);
//   BoardSequence sequence = RenderBoardSequence(renderer, poses, {});
//   cv::Mat image = sequence.images[device][view];
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/sim/rig.h"
#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace kinmocap {

// The printed face of the board as a front view (board x to the right, y down). Pixel-corner
// coordinates (u, v) of the image (top-left corner of the top-left texel = (0, 0)) map to board
// mm as X = (u − origin_px.x) / pixels_per_mm, Y = (v − origin_px.y) / pixels_per_mm.
struct BoardTexture {
  cv::Mat image;               // CV_8U: 0 = ink, 255 = paper
  double pixels_per_mm = 0.0;  // texels per mm (> 0)
  Eigen::Vector2d origin_px = Eigen::Vector2d::Zero();
};

// One virtual colour camera.
struct BoardRenderCamera {
  std::string name;
  CameraIntrinsics intrinsics;  // width x height of the rendered images; Brown-Conrady/Rational6KT
  Rigid3d world_from_camera;    // colour camera pose (+X right, +Y down, +Z forward), mm
};

// The colour cameras of a built rig (sim/rig.h), named by serial: each device's factory colour
// intrinsics at `resolution` and its colour pose world_from_device_depth * color_from_depth^-1.
// Every device needs a factory calibration (THROW_CHECK).
std::vector<BoardRenderCamera> ColorCamerasOfRig(const std::vector<SimulatedDevice>& devices,
                                                 ColorResolution resolution);

struct BoardRendererOptions {
  double ink_level = 25.0;          // grey level of the board's black (0..255)
  double paper_level = 215.0;       // grey level of the board's white (0..255, > ink)
  double background_level = 110.0;  // grey level around the board (0..255)
  double back_level = 150.0;        // the back of the board (0..255)
  double occluder_level = 60.0;     // grey level of occluders (0..255)
  // Per image, probability of a vertical bar covering 25-50 % of the board's image extent. [0, 1].
  double occlusion_probability = 0.0;
  double blur_sigma_px = 0.7;  // Gaussian blur after rendering (px, >= 0; 0 = none)
  double noise_sigma = 2.0;    // additive Gaussian noise (grey levels, >= 0)
  int num_threads = 2;         // threads for the per-camera ray tables (>= 1)

  void Check() const;
};

// Thread-safe after construction: Render may run concurrently.
class BoardRenderer {
 public:
  // Precomputes each camera's ray table (one undistortion per pixel corner). Throws
  // std::invalid_argument for an empty texture, non-projectable intrinsics or bad options.
  BoardRenderer(BoardTexture texture,
                std::vector<BoardRenderCamera> cameras,
                BoardRendererOptions options = {});
  ~BoardRenderer();
  BoardRenderer(const BoardRenderer&) = delete;
  BoardRenderer& operator=(const BoardRenderer&) = delete;

  int num_cameras() const { return static_cast<int>(cameras_.size()); }
  const BoardRenderCamera& camera(int index) const { return cameras_.at(index); }
  const BoardRendererOptions& options() const { return options_; }

  // Renders the board at world_from_board into camera `camera_index` (8-bit grey,
  // intrinsics.width x height). `noise_seed` drives the noise and occluder.
  cv::Mat Render(int camera_index, const Rigid3d& world_from_board, std::uint64_t noise_seed) const;

 private:
  struct RayTable;
  BoardTexture texture_;
  cv::Mat summed_area_;  // CV_64F (rows + 1) x (cols + 1), of the texture mapped to grey levels
  std::vector<BoardRenderCamera> cameras_;
  BoardRendererOptions options_;
  std::vector<std::unique_ptr<RayTable>> rays_;
};

struct BoardSequenceOptions {
  std::chrono::microseconds start{1'000'000};        // master timestamp of view 0
  std::chrono::microseconds frame_period{500'000};   // between views (the board is held still)
  std::chrono::microseconds subordinate_delay{160};  // camera i's timestamps are + i · this
  std::uint64_t noise_seed = 1;                      // per-image seeds derive from it
  int num_threads = 2;                               // images rendered in parallel (>= 1)

  void Check() const;
};

// Per-device image sequences with their device timestamps and the true board poses.
struct BoardSequence {
  std::vector<Rigid3d> world_from_board;                           // per view (truth)
  std::vector<std::vector<cv::Mat>> images;                        // [camera][view]
  std::vector<std::vector<std::chrono::microseconds>> timestamps;  // [camera][view]
};

BoardSequence RenderBoardSequence(const BoardRenderer& renderer,
                                  const std::vector<Rigid3d>& world_from_board,
                                  const BoardSequenceOptions& options = {});

struct BoardMotionOptions {
  Eigen::Vector3d centre_in_world = Eigen::Vector3d(0, 0, 1000);        // the board moves around it (mm)
  Eigen::Vector3d position_spread_mm = Eigen::Vector3d(500, 500, 300);  // uniform ± offset per axis (>= 0)
  double max_tilt_deg = 15.0;  // random tilt of the normal away from the aimed direction [0, 60]
  double max_roll_deg = 30.0;  // random turn about the normal [0, 180]
  int min_cameras = 2;         // cameras that must see each pose (>= 1)
  // A camera sees a pose when it faces the printed side within max_obliquity_deg and at least this
  // fraction of the corners project into its image (5 px inside the border). (0, 1].
  double min_visible_fraction = 1.0;
  double max_obliquity_deg = 65.0;  // (0, 89]
  int max_attempts_per_view = 2000;
  std::uint64_t random_seed = 1;

  void Check() const;
};

// Board poses (world_from_board) that each face a pair of cameras (cycling through all pairs
// in turn, aiming the board normal between them) and are seen by >= min_cameras cameras.
// `corners_in_board` are the board's corner positions (mm). FailedPrecondition when no pose
// passes after max_attempts_per_view tries (the rig cannot see the board at once).
StatusOr<std::vector<Rigid3d>> GenerateBoardPoses(const std::vector<BoardRenderCamera>& cameras,
                                                  const std::vector<Eigen::Vector3d>& corners_in_board,
                                                  int num_views,
                                                  const BoardMotionOptions& options = {});

// Number of the corners that a camera sees at camera_from_board: in front, printed side
// facing it, projected at least `border_px` inside the image.
int CountVisibleCorners(const CameraIntrinsics& intrinsics,
                        const Rigid3d& camera_from_board,
                        const std::vector<Eigen::Vector3d>& corners_in_board,
                        double border_px = 5.0);

}  // namespace kinmocap
