// File: target_calibration.h
// -----------------------------------------------------------------------------
// Target-based extrinsic calibration of a rig of N colour cameras from a chessboard
// or ChArUco board seen in synchronized views (issue 5), output as the same
// RigCalibration the joint-based calibration writes (depth space). Intrinsics stay
// fixed (Azure Kinect factory calibration); an intrinsics-estimation mode serves
// non-Kinect cameras.
//
// Steps (CalibrateRigFromDetections):
//  1. Per (view, device): board pose by PnP (cv::solvePnPGeneric IPPE, Collins & Bartoli,
//     IJCV 2014, then Levenberg-Marquardt) with the fixed intrinsics and distortion; single
//     corners off by more than max_corner_error_px are dropped and the pose solved again; a
//     pose whose corner reprojection RMS exceeds max_view_rms_px is rejected and counted.
//  2. Per device pair: relative-pose samples a_from_b = a_from_board * (b_from_board)^-1
//     from simultaneous views; rotation averaged robustly (medoid start, Weiszfeld L1
//     iterations on SO(3), then the chordal L2 mean of the inliers by SVD; Hartley, Aftab &
//     Trumpf, "L1 rotation averaging using the Weiszfeld algorithm", CVPR 2011; Hartley,
//     Trumpf, Dai & Li, "Rotation averaging", IJCV 2013), translation by the inliers' mean
//     around the component-wise median. For a 180°-symmetric chessboard (W + H even) each
//     sample also has its turned alternative and the consensus picks one per sample.
//  3. Device graph (edge = pair with >= min_shared_views inlier views, weight = their
//     number); initial poses along the maximum spanning tree from the master (the paths
//     whose weakest link has the most shared views). A device with no path is an error that
//     names it.
//  4. Joint refinement of all device extrinsics and board poses over all corner
//     observations of views seen by >= 2 devices (Ceres, Huber loss, board poses
//     eliminated by the Schur complement): bundle adjustment with fixed intrinsics (Triggs
//     et al., "Bundle adjustment — a modern synthesis", 1999). Observations whose RMS stays
//     above max_view_rms_px are dropped and the problem solved again.
//  5. Uncertainty: the 6x6 covariance of each device pose from ceres::Covariance at the
//     solution, scaled by the a-posteriori residual variance 2·cost/(m − n), propagated to
//     master_depth_from_device_depth; reported as sqrt(trace) of the rotation block (deg)
//     and of the translation block (mm), i.e. the 1-sigma length of the error vector.
// In target_calibration.cc these are the stages CollectObservations, EstimateBoardPosesByPnp (1),
// EstimatePairwisePoses (2), BuildMaximumSpanningTree and CheckAllDevicesLinked (3),
// ResolveBoardPosesInMaster (turned labelings), RefineRejectingPoorViews (4), EstimateUncertainty (5),
// ComputeReprojectionStatistics and AssembleRig. Corners are projected with the one distortion model
// of camera/projection.h (DistortNormalized, also under Ceres' automatic differentiation); a corner
// beyond the camera's metric radius is invalid there too.
//
// Frames and composition (docs/azure-kinect.md §4.5, pitfall P5): the fit gives
// master_color_from_device_color; the output is
//   master_depth_from_device_depth = (master color_from_depth)^-1
//                                    * master_color_from_device_color * device color_from_depth.
//
// Example:
//   BoardDetector detector(*ParseBoardSpec("charuco:5x7:120mm:90mm:DICT_4X4_50"));
//   KINMOCAP_ASSIGN_OR_RETURN(BoardDetectionTable table,
//                             DetectBoardsInViews(detector, cameras, num_views, loader));
//   KINMOCAP_ASSIGN_OR_RETURN(TargetCalibrationResult result,
//                             CalibrateRigFromDetections(detector.spec(), cameras, table, {}));
//   std::cout << result.summary.Report();
//   WriteRigCalibration(path, result.rig);  // io/calibration_file.h
#pragma once

#include "kinmocap/calib/board.h"
#include "kinmocap/camera/calibration.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

// One device of the rig as the target calibration sees it; cameras[0] is the master.
struct TargetCamera {
  std::string name;                            // serial or label; names the device in messages
  DeviceRole role = DeviceRole::kSubordinate;  // copied to the output (the master gets kMaster)
  CameraIntrinsics intrinsics;                 // colour camera at the images' resolution; fixed
  Rigid3d color_from_depth;                    // factory depth -> colour extrinsic (mm)
  std::optional<FactoryCalibration> factory;   // cameras[0]'s becomes RigCalibration::master_factory
};

// Board detections of synchronized views: table[view][device] (a default BoardDetection,
// found = false, where a device has no frame in that view).
using BoardDetectionTable = std::vector<std::vector<BoardDetection>>;

// One image of one device in one view; an empty image means "no frame".
struct ViewImage {
  cv::Mat image;       // 8-bit grey or BGR at the camera's resolution
  std::string source;  // file name or "recording.mkv frame 12", for messages
};
// Called from worker threads, concurrently for different (view, device): must be thread-safe.
using ViewImageLoader = std::function<StatusOr<ViewImage>(int view, int device)>;

// Detects the board in every (view, device) image on `num_threads` threads (>= 1). Each
// camera's intrinsics give the expected image size; with fx = fy = 0 (unknown, for
// CalibrateRigWithIntrinsics) only the size is used, else they also guide the ChArUco corner
// interpolation. Errors:
// the loader's status (prefixed with the device and view), or InvalidArgument naming the
// device and file when an image's size differs from the device's intrinsics
// ("device 'sub1': image 'sub1/0003.png' is 1920x1080 but the calibration expects 1280x720").
StatusOr<BoardDetectionTable> DetectBoardsInViews(const BoardDetector& detector,
                                                  const std::vector<TargetCamera>& cameras,
                                                  int num_views,
                                                  const ViewImageLoader& load,
                                                  int num_threads = 2);

struct TargetCalibrationOptions {
  // A (view, device) whose board reprojection RMS exceeds this is rejected (px, > 0).
  double max_view_rms_px = 1.0;
  // Detections with fewer corners are ignored (>= 4).
  int min_corners = 6;
  // Single corners farther than this from the view's PnP reprojection are dropped before the
  // view is judged (a corner refinement gone astray; px, > 0).
  double max_corner_error_px = 2.0;
  // Two devices are linked when at least this many of their simultaneous views agree (>= 1);
  // a device needs this many shared views with a linked device.
  int min_shared_views = 3;
  // Relative-pose samples farther than these from the pair's robust mean are outliers
  // (deg, mm; > 0).
  double pair_rotation_outlier_deg = 2.0;
  double pair_translation_outlier_mm = 50.0;
  // Joint Ceres refinement of all extrinsics and board poses (off: the averaged initial poses).
  bool refine = true;
  // Huber loss scale on the corner residuals (px, > 0).
  double huber_loss_px = 1.0;
  // Solver iterations per refinement round (>= 1).
  int max_iterations = 100;
  // Covariance-based uncertainty (costs one sparse QR of the Jacobian).
  bool estimate_uncertainty = true;
  // Ceres threads (>= 1).
  int num_threads = 2;

  void Check() const;
};

struct TargetDeviceSummary {
  std::string name;
  int views_total = 0;               // views in the table
  int views_detected = 0;            // board found with >= min_corners corners
  int views_used = 0;                // observations in the final fit (shared with another device)
  int views_rejected = 0;            // detected but left out: reprojection RMS too high or inconsistent pose
  int corners_rejected = 0;          // single corners dropped (max_corner_error_px) from views that were kept
  double reprojection_rms_px = 0.0;  // over the corners of the used views, after refinement
  double median_pnp_rms_px = 0.0;    // median single-view PnP RMS of the detected views
  int parent = -1;                   // device it was linked through (spanning tree); -1 for the master
  int shared_views_with_parent = 0;
  // 1-sigma uncertainty of master_depth_from_device_depth (see the file comment); NaN when not
  // estimated, 0 for the master.
  double rotation_sigma_deg = 0.0;
  double translation_sigma_mm = 0.0;
};

struct TargetCalibrationSummary {
  std::string board;  // canonical spec string
  std::vector<TargetDeviceSummary> devices;
  int views_total = 0;
  int views_shared = 0;              // views used in the joint fit (seen by >= 2 devices)
  int turned_labelings = 0;          // symmetric boards: detections relabeled by 180°
  double reprojection_rms_px = 0.0;  // all used corners
  bool refined = false;
  std::string solver_report;        // Ceres BriefReport of the last round ("" without refinement)
  std::string uncertainty_message;  // why the uncertainty is NaN, "" when estimated

  // Human-readable lines, one per device ("views detected 28/30, used 25, rejected 1,
  // RMS 0.14 px, sigma 0.01 deg / 0.3 mm, linked to 'master' by 18 views").
  std::string Report() const;
};

struct TargetCalibrationResult {
  RigCalibration rig;                                           // depth space, devices in camera order
  std::vector<Rigid3d> master_color_from_device_color;          // per device (identity for the master)
  std::vector<std::optional<Rigid3d>> master_color_from_board;  // per view; nullopt if unused
  TargetCalibrationSummary summary;
  // CalibrateRigFromImages: the detections it made, table[view][device] (for previews with
  // DrawBoardDetection); empty from CalibrateRigFromDetections.
  BoardDetectionTable detections;

  // device_from_board for previews (nullopt where the view was not used).
  std::optional<Rigid3d> DeviceColorFromBoard(int view, int device) const;
};

// Calibrates the rig from detections (table[view][device], device order = cameras).
// Errors (never exceptions for data problems):
// - InvalidArgument: table shape, invalid intrinsics, a board spec that does not match what is
//   seen (chessboard pattern larger than the spec; every detected view of a device with a high
//   reprojection error);
// - NotFound: no board in any view of a device (names the device, suggests what to try);
// - FailedPrecondition: too few usable views, or a device with no path to the master (names it).
// Throws std::invalid_argument for invalid options.
StatusOr<TargetCalibrationResult> CalibrateRigFromDetections(const BoardSpec& board,
                                                             const std::vector<TargetCamera>& cameras,
                                                             const BoardDetectionTable& detections,
                                                             const TargetCalibrationOptions& options = {});

// DetectBoardsInViews + CalibrateRigFromDetections; when a device has no detection at all and
// the board is a chessboard, a few of its images are searched for nearby corner counts so the
// error can say "found a 9x6 chessboard in 'sub1/0000.png' — the spec says 8x6".
StatusOr<TargetCalibrationResult> CalibrateRigFromImages(const BoardDetector& detector,
                                                         const std::vector<TargetCamera>& cameras,
                                                         int num_views,
                                                         const ViewImageLoader& load,
                                                         const TargetCalibrationOptions& options = {},
                                                         int detection_threads = 2);

// The P5-correct composition: (master color_from_depth)^-1 * master_color_from_device_color *
// device color_from_depth.
Rigid3d MasterDepthFromDeviceDepth(const Rigid3d& master_color_from_master_depth,
                                   const Rigid3d& master_color_from_device_color,
                                   const Rigid3d& device_color_from_device_depth);

// Disagreement between two calibrations of the same rig (e.g. target vs joint-based), per
// device matched by serial, of master_depth_from_device_depth.
struct RigDisagreement {
  struct Device {
    std::string serial;
    double rotation_deg = 0.0;
    double translation_mm = 0.0;
  };
  std::vector<Device> devices;  // devices present in both (in the first calibration's order)
  double max_rotation_deg = 0.0;
  double max_translation_mm = 0.0;
};
// NotFound when the two share no serial.
StatusOr<RigDisagreement> CompareRigCalibrations(const RigCalibration& a, const RigCalibration& b);

// ---------------------------------------------------------------------------------------------
// Intrinsics-estimation mode (non-Kinect cameras): cv::calibrateCamera per camera (Zhang,
// "A flexible new technique for camera calibration", PAMI 2000), then the rig as above.

struct IntrinsicsCalibrationOptions {
  bool rational_model = false;    // k1..k6 (CALIB_RATIONAL_MODEL) instead of k1, k2, p1, p2, k3
  bool fix_k3 = false;            // CALIB_FIX_K3
  bool zero_tangential = false;   // CALIB_ZERO_TANGENT_DIST
  bool fix_aspect_ratio = false;  // CALIB_FIX_ASPECT_RATIO (fx / fy from the first estimate)
  // Views whose RMS after the first calibration exceeds this are dropped and it is rerun (px, > 0).
  double max_view_rms_px = 2.0;
  int min_views = 3;  // views needed per camera (>= 2)

  void Check() const;
};

struct IntrinsicsCalibrationResult {
  CameraIntrinsics intrinsics;  // width/height from the images; codx = cody = 0
  double rms_px = 0.0;          // cv::calibrateCamera RMS of the final run
  int views_used = 0;
  int views_rejected = 0;
};

// `detections` are one camera's views (found = false entries are skipped). FailedPrecondition
// naming `camera_name` with fewer than min_views usable views.
StatusOr<IntrinsicsCalibrationResult> EstimateIntrinsics(const BoardSpec& board,
                                                         const std::string& camera_name,
                                                         ImageSize image_size,
                                                         const std::vector<BoardDetection>& detections,
                                                         const IntrinsicsCalibrationOptions& options = {});

// Estimates every camera's intrinsics from its column of `detections`, then calibrates the rig
// with them (color_from_depth = identity, so the rig's depth frames are the cameras).
// `intrinsics_out` (optional) receives the per-camera results.
StatusOr<TargetCalibrationResult> CalibrateRigWithIntrinsics(
    const BoardSpec& board,
    const std::vector<std::string>& camera_names,
    const std::vector<ImageSize>& image_sizes,
    const BoardDetectionTable& detections,
    const IntrinsicsCalibrationOptions& intrinsics_options = {},
    const TargetCalibrationOptions& options = {},
    std::vector<IntrinsicsCalibrationResult>* intrinsics_out = nullptr);

}  // namespace kinmocap
