// File: calibration.h
// -----------------------------------------------------------------------------
// Azure Kinect factory calibration: the raw device blob (calibration.json, also
// the k4arecorder attachment) parsed into normalized intrinsics, converted to
// pixel intrinsics per depth mode / colour resolution exactly as the SDK's
// k4a_calibration_get_from_raw() does (azure-kinect.md §4.3), and the
// color_from_depth extrinsic in mm.
//
// Example:
//   StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(text);
//   CameraIntrinsics depth = calibration->DepthIntrinsics(DepthMode::kNfovUnbinned);
//   CameraIntrinsics color = calibration->ColorIntrinsics(ColorResolution::k720p);
//   Eigen::Vector3d joint_in_color = calibration->color_from_depth * joint_in_depth;
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>

#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

namespace kinmocap {

enum class DepthMode {
  kOff,
  kNfov2x2Binned,
  kNfovUnbinned,
  kWfov2x2Binned,
  kWfovUnbinned,
  kPassiveIr,
};

enum class ColorResolution {
  kOff,
  k720p,
  k1080p,
  k1440p,
  k1536p,
  k2160p,
  k3072p,
};

// "NFOV_UNBINNED" etc. (K4A_DEPTH_MODE_* without prefix); parse also accepts the legacy
// "NFOV_2x2BINNED"/"WFOV_2x2BINNED" spellings.
std::string_view DepthModeName(DepthMode mode);
std::optional<DepthMode> DepthModeFromName(std::string_view name);
// "720P" ... "3072P", "OFF".
std::string_view ColorResolutionName(ColorResolution resolution);
std::optional<ColorResolution> ColorResolutionFromName(std::string_view name);

struct ImageSize {
  int width = 0;
  int height = 0;
};
ImageSize DepthModeSize(DepthMode mode);              // e.g. 640x576 for NFOV unbinned
ImageSize ColorResolutionSize(ColorResolution res);    // e.g. 1280x720 for 720P

// Operating range of a depth mode, mm (azure-kinect.md §1.1); PASSIVE_IR/OFF: {0, 0}.
struct DepthRange {
  double min_mm = 0.0;
  double max_mm = 0.0;
};
DepthRange DepthModeRange(DepthMode mode);
// Nominal field of view, degrees (horizontal, vertical): NFOV 75x65, WFOV 120x120.
struct FieldOfView {
  double horizontal_deg = 0.0;
  double vertical_deg = 0.0;
};
FieldOfView DepthModeFov(DepthMode mode);

// Lens distortion model types of the raw calibration.
enum class DistortionModel {
  kBrownConrady,  // CALIBRATION_LensDistortionModelBrownConrady (retail devices)
  kRational6KT,   // deprecated early devices: as Brown-Conrady without the factor 2 on xy terms
  kTheta,
  kPolynomial3K,
};

// Pixel intrinsics for one mode, origin at the centre of the top-left pixel.
// Distortion: the k4a Brown-Conrady / OpenCV rational model (k1..k6, p1, p2) on
// normalized coordinates; points with r^2 > metric_radius^2 are invalid.
struct CameraIntrinsics {
  int width = 0;    // pixels
  int height = 0;   // pixels
  double fx = 0.0;  // pixels
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  std::array<double, 6> k{};  // k1..k6 radial (k4..k6 in the denominator)
  double p1 = 0.0;            // tangential, OpenCV order (the raw file stores p2 first)
  double p2 = 0.0;
  double metric_radius = 1.7; // normalized radius validity limit
  DistortionModel model = DistortionModel::kBrownConrady;

  // OpenCV distCoeffs {k1, k2, p1, p2, k3, k4, k5, k6} (CALIB_RATIONAL_MODEL).
  std::array<double, 8> OpenCvDistortion() const;
  // Same intrinsics with every distortion coefficient zero (the paper's s = 1 projection).
  CameraIntrinsics WithoutDistortion() const;
};

// One camera of the raw blob, still normalized (0-cornered, divided by sensor size).
struct RawCameraCalibration {
  int sensor_width = 0;     // pixels of the full sensor (depth 1024, colour 4096)
  int sensor_height = 0;
  double cx = 0, cy = 0, fx = 0, fy = 0;  // normalized
  std::array<double, 6> k{};
  double codx = 0, cody = 0;
  double p1 = 0, p2 = 0;     // OpenCV order (already swapped from the file's p2, p1)
  double metric_radius = 1.7;
  DistortionModel model = DistortionModel::kBrownConrady;
  Rigid3d camera_from_depth;  // the camera's Rt (world = depth camera), translation in mm
};

struct FactoryCalibration {
  std::string serial;  // Metadata.SerialId ("" if absent)
  RawCameraCalibration depth;
  RawCameraCalibration color;
  Rigid3d color_from_depth;  // extrinsics[DEPTH][COLOR], mm

  // Pixel intrinsics for a mode; throws std::invalid_argument for kOff.
  CameraIntrinsics DepthIntrinsics(DepthMode mode) const;
  CameraIntrinsics ColorIntrinsics(ColorResolution resolution) const;
};

// Parses the raw calibration blob (UTF-8 BOM allowed, 14 or 15 model parameters,
// metres in Rt, trailing NUL allowed). Errors name the JSON field, e.g.
// "CalibrationInformation.Cameras[1].Intrinsics.ModelParameters: expected 14 or 15 numbers, got 9".
StatusOr<FactoryCalibration> ParseFactoryCalibrationJson(std::string_view text);

// Serializes to the same raw-blob schema (so the simulator can write per-device
// factory files that ParseFactoryCalibrationJson reads back exactly).
std::string FactoryCalibrationToJson(const FactoryCalibration& calibration);

}  // namespace kinmocap
