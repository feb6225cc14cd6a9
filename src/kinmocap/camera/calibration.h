// File: calibration.h
// -----------------------------------------------------------------------------
// Azure Kinect factory calibration: the raw device blob (calibration.json, also
// the k4arecorder attachment) parsed into normalized intrinsics, converted to
// pixel intrinsics per depth mode / colour resolution exactly as the SDK's
// k4a_calibration_get_from_raw() does (docs/azure-kinect.md §4.3), and the
// color_from_depth extrinsic in mm.
//
// Conventions (all checked against the SDK sources cited in docs/azure-kinect.md §4):
// - The raw file stores ModelParameters as cx, cy, fx, fy, k1..k6, codx, cody, p2, p1
//   [, metric_radius]; RawCameraCalibration/CameraIntrinsics hold p1, p2 in OpenCV order.
// - Validity radius: the camera's MetricRadius field, as the SDK's parser uses it (a value
//   <= 0.0001 becomes 1.7). A 15th model parameter is used only when the MetricRadius field
//   is absent (the SDK ignores it; the SDK's own 15-parameter test file has colour
//   15th = 1.4 but MetricRadius = 0 -> 1.7).
// - Each camera's Rt maps world -> camera with world = the depth camera;
//   color_from_depth = Rt_PV0 * Rt_D0^-1 (= Rt_PV0, D0 is the identity), translation in mm.
// - Pixel intrinsics are computed in double (the SDK uses float; differences ~1e-5 px).
//
// Example:
//   StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(text);
//   CameraIntrinsics depth = calibration->DepthIntrinsics(DepthMode::kNfovUnbinned);
//   CameraIntrinsics color = calibration->ColorIntrinsics(ColorResolution::k720p);
//   Eigen::Vector3d joint_in_color = calibration->color_from_depth * joint_in_depth;
#pragma once

#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <array>
#include <optional>
#include <string>
#include <string_view>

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
ImageSize DepthModeSize(DepthMode mode);             // e.g. 640x576 for NFOV unbinned
ImageSize ColorResolutionSize(ColorResolution res);  // e.g. 1280x720 for 720P

// Operating range of a depth mode, mm (docs/azure-kinect.md §1.1); PASSIVE_IR/OFF: {0, 0}.
struct DepthRange {
  double min_mm = 0.0;
  double max_mm = 0.0;
};
DepthRange DepthModeRange(DepthMode mode);
// Nominal field of view, degrees (horizontal, vertical): NFOV 75x65, WFOV 120x120;
// PASSIVE_IR/OFF (no depth): {0, 0}.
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
  double metric_radius = 1.7;  // normalized radius validity limit
  DistortionModel model = DistortionModel::kBrownConrady;
  // Centre of distortion on the Z = 1 plane (normalized; 0 on retail Brown-Conrady devices,
  // used by early Rational6KT units). Not representable in OpenCV's model.
  double codx = 0.0;
  double cody = 0.0;

  // OpenCV distCoeffs {k1, k2, p1, p2, k3, k4, k5, k6} (CALIB_RATIONAL_MODEL).
  std::array<double, 8> OpenCvDistortion() const;
  // Same intrinsics with every distortion coefficient zero (the paper's s = 1 projection).
  CameraIntrinsics WithoutDistortion() const;
};

// One camera of the raw blob, still normalized (0-cornered, divided by sensor size).
struct RawCameraCalibration {
  int sensor_width = 0;  // pixels of the full sensor (depth 1024, colour 4096)
  int sensor_height = 0;
  double cx = 0, cy = 0, fx = 0, fy = 0;  // normalized
  std::array<double, 6> k{};
  double codx = 0, cody = 0;
  double p1 = 0, p2 = 0;  // OpenCV order (already swapped from the file's p2, p1)
  double metric_radius = 1.7;
  DistortionModel model = DistortionModel::kBrownConrady;
  Rigid3d camera_from_depth;  // the camera's Rt (world = depth camera), translation in mm
};

struct FactoryCalibration {
  std::string serial;  // Metadata.SerialId ("" if absent)
  RawCameraCalibration depth;
  RawCameraCalibration color;
  Rigid3d color_from_depth;  // extrinsics[DEPTH][COLOR], mm

  // Pixel intrinsics for a mode (the SDK's mode table: binned size, crop, -0.5 shift to the
  // pixel-centre origin). Legacy 16:9 colour calibrations (sensor 4096x2304) are first remapped
  // to 4:3 as the SDK does (cy' = 0.75 cy + 0.125, fy' = 0.75 fy). Throws std::invalid_argument
  // for kOff or for raw sensor sizes the SDK rejects (depth not 1024x1024; colour neither 4:3
  // nor 16:9).
  CameraIntrinsics DepthIntrinsics(DepthMode mode) const;
  CameraIntrinsics ColorIntrinsics(ColorResolution resolution) const;
};

// Model type names of the raw blob, e.g. "CALIBRATION_LensDistortionModelBrownConrady".
std::string_view DistortionModelName(DistortionModel model);
std::optional<DistortionModel> DistortionModelFromName(std::string_view name);

// Parses the raw calibration blob (UTF-8 BOM allowed, 14 or 15 model parameters,
// metres in Rt, trailing NUL allowed). Cameras are found by Location
// (CALIBRATION_CameraLocationD0 / PV0); InertialSensors are ignored. All failures are
// InvalidArgument statuses (never exceptions) whose message names the JSON field, e.g.
// "CalibrationInformation.Cameras[1].Intrinsics.ModelParameters: expected 14 or 15 numbers, got 9",
// or the byte position of a JSON syntax error.
StatusOr<FactoryCalibration> ParseFactoryCalibrationJson(std::string_view text);

// Serializes to the same raw-blob schema (so the simulator can write per-device
// factory files that ParseFactoryCalibrationJson reads back exactly): ModelParameters in
// file order (p2 before p1), ModelParameterCount 14 + MetricRadius, Rt translation in metres,
// Metadata.SerialId. color_from_depth is authoritative: the PV0 Rt is written as
// color_from_depth * depth.camera_from_depth, so Parse(ToJson(c)).color_from_depth ==
// c.color_from_depth even if c.color.camera_from_depth was not kept consistent.
std::string FactoryCalibrationToJson(const FactoryCalibration& calibration);

}  // namespace kinmocap
