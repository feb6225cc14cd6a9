#include "kinmocap/camera/calibration.h"

#include "kinmocap/camera/imu_calibration.h"
#include "kinmocap/camera/physical_limits.h"
#include "kinmocap/util/check.h"

#include <Eigen/Core>
#include <Eigen/LU>
#include <array>
#include <cctype>
#include <cmath>
#include <exception>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace kinmocap {
namespace {

using Json = nlohmann::json;

constexpr std::string_view kDepthLocation = "CALIBRATION_CameraLocationD0";
constexpr std::string_view kColorLocation = "CALIBRATION_CameraLocationPV0";
constexpr std::string_view kUtf8Bom = "\xEF\xBB\xBF";
constexpr std::string_view kAccelerometerType = "CALIBRATION_InertialSensorType_Accelerometer";
constexpr std::string_view kGyroType = "CALIBRATION_InertialSensorType_Gyro";
// SDK calibration.c: a radius <= 0.0001 means "not estimated"; 1.7 corresponds to ~120 deg FoV.
constexpr double kMinValidMetricRadius = 0.0001;
constexpr double kDefaultMetricRadius = 1.7;
constexpr int kDepthSensorSize = 1024;
// ModelParameters indices (docs/azure-kinect.md §4.2).
constexpr int kParamCx = 0, kParamCy = 1, kParamFx = 2, kParamFy = 3, kParamK1 = 4, kParamCodx = 10,
              kParamCody = 11, kParamP2 = 12, kParamP1 = 13, kParamMetricRadius = 14;
constexpr int kRetailParameterCount = 14;

bool EqualsIgnoreCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

// --- JSON access with path-naming errors -------------------------------------------------------

std::string Child(const std::string& path, std::string_view key) {
  return path.empty() ? std::string(key) : path + "." + std::string(key);
}
std::string Element(const std::string& path, size_t index) {
  return path + "[" + std::to_string(index) + "]";
}
std::string Shown(const std::string& path) { return path.empty() ? "(root)" : path; }

Status TypeError(const std::string& path, std::string_view expected, const Json& value) {
  return InvalidArgumentError(Shown(path) + ": expected " + std::string(expected) + ", got " +
                              value.type_name());
}

// `object` (at `path`) must be an object holding `key`.
StatusOr<const Json*> Member(const Json& object, const std::string& path, std::string_view key) {
  if (!object.is_object()) return TypeError(path, "an object", object);
  const auto it = object.find(key);
  if (it == object.end()) return InvalidArgumentError(Child(path, key) + ": missing");
  return &*it;
}

// nullptr when absent (object type is checked by the caller).
const Json* OptionalMember(const Json& object, std::string_view key) {
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

StatusOr<double> Number(const Json& value, const std::string& path) {
  if (!value.is_number()) return TypeError(path, "a number", value);
  const double number = value.get<double>();
  if (!std::isfinite(number)) return InvalidArgumentError(path + ": not a finite number");
  return number;
}

StatusOr<std::string> String(const Json& value, const std::string& path) {
  if (!value.is_string()) return TypeError(path, "a string", value);
  return value.get<std::string>();
}

StatusOr<int> PositiveInteger(const Json& value, const std::string& path) {
  KINMOCAP_ASSIGN_OR_RETURN(const double number, Number(value, path));
  if (number != std::floor(number) || number < 1 || number > 1e6) {
    return InvalidArgumentError(path + ": expected a positive integer, got " + value.dump());
  }
  return static_cast<int>(number);
}

// An array of numbers whose size is one of `allowed_sizes` (described as `expected`).
StatusOr<std::vector<double>> Numbers(const Json& value,
                                      const std::string& path,
                                      std::initializer_list<size_t> allowed_sizes,
                                      std::string_view expected) {
  if (!value.is_array()) return TypeError(path, "an array of " + std::string(expected) + " numbers", value);
  bool size_ok = false;
  for (const size_t size : allowed_sizes) size_ok = size_ok || value.size() == size;
  if (!size_ok) {
    return InvalidArgumentError(path + ": expected " + std::string(expected) + " numbers, got " +
                                std::to_string(value.size()));
  }
  std::vector<double> numbers;
  numbers.reserve(value.size());
  for (size_t i = 0; i < value.size(); ++i) {
    KINMOCAP_ASSIGN_OR_RETURN(const double number, Number(value[i], Element(path, i)));
    numbers.push_back(number);
  }
  return numbers;
}

// --- Raw blob pieces --------------------------------------------------------------------------

// Rt: Rotation (row-major, 9) and Translation (metres, 3) -> Rigid3d in mm.
StatusOr<Rigid3d> ParseRt(const Json& rt, const std::string& path) {
  KINMOCAP_ASSIGN_OR_RETURN(const Json* rotation_json, Member(rt, path, "Rotation"));
  KINMOCAP_ASSIGN_OR_RETURN(const Json* translation_json, Member(rt, path, "Translation"));
  const std::string rotation_path = Child(path, "Rotation");
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<double> r, Numbers(*rotation_json, rotation_path, {9}, "9"));
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<double> t,
                            Numbers(*translation_json, Child(path, "Translation"), {3}, "3"));
  Eigen::Matrix3d rotation;
  rotation << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
  // The file stores float-precision matrices; anything far from orthonormal is corrupt.
  const double orthonormality_error = (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).norm();
  const double determinant = rotation.determinant();
  if (orthonormality_error > 1e-3 || determinant <= 0) {
    return InvalidArgumentError(
        rotation_path + ": not a rotation matrix (|R^T R - I| = " + std::to_string(orthonormality_error) +
        ", det = " + std::to_string(determinant) + ")");
  }
  const Eigen::Vector3d translation_mm = Eigen::Vector3d(t[0], t[1], t[2]) * 1000.0;
  KINMOCAP_RETURN_IF_ERROR(CheckTranslation(translation_mm, Child(path, "Translation")));
  return Rigid3d::FromRotationMatrix(rotation, translation_mm);
}

StatusOr<RawCameraCalibration> ParseCamera(const Json& camera, const std::string& path) {
  RawCameraCalibration raw;

  KINMOCAP_ASSIGN_OR_RETURN(const Json* intrinsics, Member(camera, path, "Intrinsics"));
  const std::string intrinsics_path = Child(path, "Intrinsics");
  KINMOCAP_ASSIGN_OR_RETURN(const Json* type_json, Member(*intrinsics, intrinsics_path, "ModelType"));
  const std::string type_path = Child(intrinsics_path, "ModelType");
  KINMOCAP_ASSIGN_OR_RETURN(const std::string type_name, String(*type_json, type_path));
  const std::optional<DistortionModel> model = DistortionModelFromName(type_name);
  if (!model) {
    return InvalidArgumentError(
        type_path + ": unknown lens distortion model \"" + type_name +
        "\" (expected CALIBRATION_LensDistortionModel BrownConrady, Rational6KT, Theta "
        "or Polynomial3K)");
  }
  raw.model = *model;

  KINMOCAP_ASSIGN_OR_RETURN(const Json* parameters_json,
                            Member(*intrinsics, intrinsics_path, "ModelParameters"));
  const std::string parameters_path = Child(intrinsics_path, "ModelParameters");
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<double> p,
                            Numbers(*parameters_json, parameters_path, {14, 15}, "14 or 15"));
  if (const Json* count_json = OptionalMember(*intrinsics, "ModelParameterCount")) {
    const std::string count_path = Child(intrinsics_path, "ModelParameterCount");
    KINMOCAP_ASSIGN_OR_RETURN(const int count, PositiveInteger(*count_json, count_path));
    if (static_cast<size_t>(count) != p.size()) {
      return InvalidArgumentError(count_path + ": " + std::to_string(count) + " does not match the " +
                                  std::to_string(p.size()) + " entries of ModelParameters");
    }
  }
  raw.cx = p[kParamCx];
  raw.cy = p[kParamCy];
  raw.fx = p[kParamFx];
  raw.fy = p[kParamFy];
  for (int i = 0; i < 6; ++i) raw.k[i] = p[kParamK1 + i];
  raw.codx = p[kParamCodx];
  raw.cody = p[kParamCody];
  raw.p2 = p[kParamP2];  // file order: p2 before p1
  raw.p1 = p[kParamP1];
  if (raw.fx <= 0 || raw.fy <= 0) {
    return InvalidArgumentError(Element(parameters_path, raw.fx <= 0 ? kParamFx : kParamFy) +
                                ": focal length must be positive, got " +
                                std::to_string(raw.fx <= 0 ? raw.fx : raw.fy));
  }

  KINMOCAP_ASSIGN_OR_RETURN(const Json* width_json, Member(camera, path, "SensorWidth"));
  KINMOCAP_ASSIGN_OR_RETURN(raw.sensor_width, PositiveInteger(*width_json, Child(path, "SensorWidth")));
  KINMOCAP_ASSIGN_OR_RETURN(const Json* height_json, Member(camera, path, "SensorHeight"));
  KINMOCAP_ASSIGN_OR_RETURN(raw.sensor_height, PositiveInteger(*height_json, Child(path, "SensorHeight")));

  // The SDK takes the radius from the MetricRadius field; the 15th parameter only stands in when
  // the field is absent.
  if (const Json* radius_json = OptionalMember(camera, "MetricRadius")) {
    KINMOCAP_ASSIGN_OR_RETURN(raw.metric_radius, Number(*radius_json, Child(path, "MetricRadius")));
  } else if (p.size() > static_cast<size_t>(kParamMetricRadius)) {
    raw.metric_radius = p[kParamMetricRadius];
  } else {
    return InvalidArgumentError(Child(path, "MetricRadius") + ": missing (and no 15th model parameter)");
  }
  if (raw.metric_radius <= kMinValidMetricRadius) raw.metric_radius = kDefaultMetricRadius;

  KINMOCAP_ASSIGN_OR_RETURN(const Json* rt, Member(camera, path, "Rt"));
  KINMOCAP_ASSIGN_OR_RETURN(raw.camera_from_depth, ParseRt(*rt, Child(path, "Rt")));
  return raw;
}

// SDK mode_specific_calibration.c accepts 16:9 (legacy) or 4:3 colour sensors (integer arithmetic).
bool IsLegacyColorSensor(int width, int height) { return width * 9 / 16 == height; }
bool IsColorSensor43(int width, int height) { return width * 3 / 4 == height; }

// --- Mode tables (docs/azure-kinect.md §4.3) ---------------------------------------------------------

struct ModeInfo {
  int binned_width;
  int binned_height;
  int crop_x;
  int crop_y;
  int output_width;
  int output_height;
};

ModeInfo DepthModeInfo(DepthMode mode) {
  switch (mode) {
    case DepthMode::kNfov2x2Binned:
      return {512, 512, 96, 90, 320, 288};
    case DepthMode::kNfovUnbinned:
      return {1024, 1024, 192, 180, 640, 576};
    case DepthMode::kWfov2x2Binned:
      return {512, 512, 0, 0, 512, 512};
    case DepthMode::kWfovUnbinned:
    case DepthMode::kPassiveIr:
      return {1024, 1024, 0, 0, 1024, 1024};
    case DepthMode::kOff:
      break;
  }
  return {0, 0, 0, 0, 0, 0};
}

ModeInfo ColorModeInfo(ColorResolution resolution) {
  switch (resolution) {
    case ColorResolution::k720p:
      return {1280, 960, 0, 120, 1280, 720};
    case ColorResolution::k1080p:
      return {1920, 1440, 0, 180, 1920, 1080};
    case ColorResolution::k1440p:
      return {2560, 1920, 0, 240, 2560, 1440};
    case ColorResolution::k1536p:
      return {2048, 1536, 0, 0, 2048, 1536};
    case ColorResolution::k2160p:
      return {3840, 2880, 0, 360, 3840, 2160};
    case ColorResolution::k3072p:
      return {4096, 3072, 0, 0, 4096, 3072};
    case ColorResolution::kOff:
      break;
  }
  return {0, 0, 0, 0, 0, 0};
}

// Normalized, 0-cornered raw intrinsics -> pixel intrinsics with the origin at the centre of the
// top-left pixel; distortion copied unchanged (dimensionless).
CameraIntrinsics ToPixelIntrinsics(const RawCameraCalibration& raw, const ModeInfo& info) {
  CameraIntrinsics intrinsics;
  intrinsics.width = info.output_width;
  intrinsics.height = info.output_height;
  intrinsics.cx = raw.cx * info.binned_width - info.crop_x - 0.5;
  intrinsics.cy = raw.cy * info.binned_height - info.crop_y - 0.5;
  intrinsics.fx = raw.fx * info.binned_width;
  intrinsics.fy = raw.fy * info.binned_height;
  intrinsics.k = raw.k;
  intrinsics.p1 = raw.p1;
  intrinsics.p2 = raw.p2;
  intrinsics.codx = raw.codx;
  intrinsics.cody = raw.cody;
  intrinsics.metric_radius = raw.metric_radius;
  intrinsics.model = raw.model;
  return intrinsics;
}

// --- Writing -----------------------------------------------------------------------------------

Json RtToJson(const Rigid3d& camera_from_depth) {
  const Eigen::Matrix3d r = camera_from_depth.RotationMatrix();
  Json rotation = Json::array();
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) rotation.push_back(r(row, col));
  }
  Json translation = Json::array();
  for (int i = 0; i < 3; ++i) translation.push_back(camera_from_depth.translation_mm[i] / 1000.0);
  return Json{{"Rotation", rotation}, {"Translation", translation}};
}

Json CameraToJson(const RawCameraCalibration& raw,
                  const Rigid3d& camera_from_depth,
                  std::string_view location,
                  std::string_view purpose) {
  Json parameters = Json::array({raw.cx, raw.cy, raw.fx, raw.fy});
  for (const double k : raw.k) parameters.push_back(k);
  parameters.push_back(raw.codx);
  parameters.push_back(raw.cody);
  parameters.push_back(raw.p2);  // file order: p2 before p1
  parameters.push_back(raw.p1);
  Json camera;
  camera["Intrinsics"] = Json{{"ModelParameterCount", kRetailParameterCount},
                              {"ModelParameters", parameters},
                              {"ModelType", std::string(DistortionModelName(raw.model))}};
  camera["Location"] = std::string(location);
  camera["Purpose"] = std::string(purpose);
  camera["MetricRadius"] = raw.metric_radius;
  camera["Rt"] = RtToJson(camera_from_depth);
  camera["SensorHeight"] = raw.sensor_height;
  camera["SensorWidth"] = raw.sensor_width;
  camera["Shutter"] = "CALIBRATION_ShutterTypeUndefined";
  camera["ThermalAdjustmentParams"] = Json{{"Params", Json(std::vector<double>(12, 0.0))}};
  return camera;
}

}  // namespace

// --- Names, sizes, ranges ------------------------------------------------------------------------

std::string_view DepthModeName(DepthMode mode) {
  switch (mode) {
    case DepthMode::kOff:
      return "OFF";
    case DepthMode::kNfov2x2Binned:
      return "NFOV_2X2BINNED";
    case DepthMode::kNfovUnbinned:
      return "NFOV_UNBINNED";
    case DepthMode::kWfov2x2Binned:
      return "WFOV_2X2BINNED";
    case DepthMode::kWfovUnbinned:
      return "WFOV_UNBINNED";
    case DepthMode::kPassiveIr:
      return "PASSIVE_IR";
  }
  return "UNKNOWN";
}

std::optional<DepthMode> DepthModeFromName(std::string_view name) {
  // Case-insensitive, which also covers the legacy "NFOV_2x2BINNED" / "WFOV_2x2BINNED" tags.
  for (const DepthMode mode : {DepthMode::kOff,
                               DepthMode::kNfov2x2Binned,
                               DepthMode::kNfovUnbinned,
                               DepthMode::kWfov2x2Binned,
                               DepthMode::kWfovUnbinned,
                               DepthMode::kPassiveIr}) {
    if (EqualsIgnoreCase(name, DepthModeName(mode))) return mode;
  }
  return std::nullopt;
}

std::string_view ColorResolutionName(ColorResolution resolution) {
  switch (resolution) {
    case ColorResolution::kOff:
      return "OFF";
    case ColorResolution::k720p:
      return "720P";
    case ColorResolution::k1080p:
      return "1080P";
    case ColorResolution::k1440p:
      return "1440P";
    case ColorResolution::k1536p:
      return "1536P";
    case ColorResolution::k2160p:
      return "2160P";
    case ColorResolution::k3072p:
      return "3072P";
  }
  return "UNKNOWN";
}

std::optional<ColorResolution> ColorResolutionFromName(std::string_view name) {
  for (const ColorResolution resolution : {ColorResolution::kOff,
                                           ColorResolution::k720p,
                                           ColorResolution::k1080p,
                                           ColorResolution::k1440p,
                                           ColorResolution::k1536p,
                                           ColorResolution::k2160p,
                                           ColorResolution::k3072p}) {
    if (EqualsIgnoreCase(name, ColorResolutionName(resolution))) return resolution;
  }
  return std::nullopt;
}

ImageSize DepthModeSize(DepthMode mode) {
  const ModeInfo info = DepthModeInfo(mode);
  return {info.output_width, info.output_height};
}

ImageSize ColorResolutionSize(ColorResolution res) {
  const ModeInfo info = ColorModeInfo(res);
  return {info.output_width, info.output_height};
}

DepthRange DepthModeRange(DepthMode mode) {
  switch (mode) {
    case DepthMode::kNfov2x2Binned:
      return {500.0, 5460.0};
    case DepthMode::kNfovUnbinned:
      return {500.0, 3860.0};
    case DepthMode::kWfov2x2Binned:
      return {250.0, 2880.0};
    case DepthMode::kWfovUnbinned:
      return {250.0, 2210.0};
    case DepthMode::kPassiveIr:
    case DepthMode::kOff:
      break;
  }
  return {0.0, 0.0};
}

FieldOfView DepthModeFov(DepthMode mode) {
  switch (mode) {
    case DepthMode::kNfov2x2Binned:
    case DepthMode::kNfovUnbinned:
      return {75.0, 65.0};
    case DepthMode::kWfov2x2Binned:
    case DepthMode::kWfovUnbinned:
      return {120.0, 120.0};
    case DepthMode::kPassiveIr:
    case DepthMode::kOff:
      break;
  }
  return {0.0, 0.0};
}

std::string_view DistortionModelName(DistortionModel model) {
  switch (model) {
    case DistortionModel::kBrownConrady:
      return "CALIBRATION_LensDistortionModelBrownConrady";
    case DistortionModel::kRational6KT:
      return "CALIBRATION_LensDistortionModelRational6KT";
    case DistortionModel::kTheta:
      return "CALIBRATION_LensDistortionModelTheta";
    case DistortionModel::kPolynomial3K:
      return "CALIBRATION_LensDistortionModelPolynomial3K";
  }
  return "CALIBRATION_LensDistortionModelUnknown";
}

std::optional<DistortionModel> DistortionModelFromName(std::string_view name) {
  for (const DistortionModel model : {DistortionModel::kBrownConrady,
                                      DistortionModel::kRational6KT,
                                      DistortionModel::kTheta,
                                      DistortionModel::kPolynomial3K}) {
    if (name == DistortionModelName(model)) return model;
  }
  return std::nullopt;
}

// --- Intrinsics ----------------------------------------------------------------------------------

std::array<double, 8> CameraIntrinsics::OpenCvDistortion() const {
  return {k[0], k[1], p1, p2, k[2], k[3], k[4], k[5]};
}

CameraIntrinsics CameraIntrinsics::WithoutDistortion() const {
  CameraIntrinsics undistorted = *this;
  undistorted.k = {};
  undistorted.p1 = 0.0;
  undistorted.p2 = 0.0;
  undistorted.codx = 0.0;
  undistorted.cody = 0.0;
  undistorted.model = DistortionModel::kBrownConrady;
  return undistorted;
}

CameraIntrinsics FactoryCalibration::DepthIntrinsics(DepthMode mode) const {
  THROW_CHECK(mode != DepthMode::kOff, "no depth intrinsics for DepthMode::kOff");
  THROW_CHECK_EQ(depth.sensor_width, kDepthSensorSize, "the SDK supports only 1024x1024 depth calibrations");
  THROW_CHECK_EQ(depth.sensor_height, kDepthSensorSize, "the SDK supports only 1024x1024 depth calibrations");
  return ToPixelIntrinsics(depth, DepthModeInfo(mode));
}

CameraIntrinsics FactoryCalibration::ColorIntrinsics(ColorResolution resolution) const {
  THROW_CHECK(resolution != ColorResolution::kOff, "no colour intrinsics for ColorResolution::kOff");
  THROW_CHECK_GT(color.sensor_width, 0, "colour sensor size not set");
  RawCameraCalibration raw = color;
  if (IsLegacyColorSensor(color.sensor_width, color.sensor_height)) {
    // Legacy 16:9 calibration: the SDK maps it onto the 4:3 sensor (binned 4096x2304, crop (0, -384),
    // output 4096x3072), staying normalized and 0-cornered.
    constexpr double kLegacyHeight = 2304.0, kLegacyCropY = -384.0, kFullHeight = 3072.0;
    raw.cy = (color.cy * kLegacyHeight - kLegacyCropY) / kFullHeight;
    raw.fy = color.fy * kLegacyHeight / kFullHeight;
  } else {
    THROW_CHECK(IsColorSensor43(color.sensor_width, color.sensor_height),
                "the SDK supports only 4:3 or legacy 16:9 colour calibrations");
  }
  return ToPixelIntrinsics(raw, ColorModeInfo(resolution));
}

// --- Parse / write -------------------------------------------------------------------------------

namespace {

// The raw blob's JSON (UTF-8 BOM and trailing NULs allowed); errors give the byte offset.
StatusOr<Json> ParseBlob(std::string_view text) {
  size_t skipped = 0;
  if (text.substr(0, kUtf8Bom.size()) == kUtf8Bom) {
    text.remove_prefix(kUtf8Bom.size());
    skipped = kUtf8Bom.size();
  }
  // The device blob is NUL-terminated (k4arecorder strips it, but raw dumps keep it).
  while (!text.empty() && text.back() == '\0') text.remove_suffix(1);
  if (text.find_first_not_of(" \t\r\n") == std::string_view::npos) {
    return InvalidArgumentError("calibration JSON: empty input");
  }
  try {
    return Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& error) {
    std::string what = error.what();
    const size_t bracket = what.find("] ");
    if (bracket != std::string::npos) what = what.substr(bracket + 2);
    return InvalidArgumentError("calibration JSON: not valid JSON at byte " +
                                std::to_string(error.byte + skipped) + ": " + what);
  }
}

}  // namespace

StatusOr<FactoryCalibration> ParseFactoryCalibrationJson(std::string_view text) {
  try {
    KINMOCAP_ASSIGN_OR_RETURN(const Json root, ParseBlob(text));
    KINMOCAP_ASSIGN_OR_RETURN(const Json* info, Member(root, "", "CalibrationInformation"));
    const std::string info_path = "CalibrationInformation";
    KINMOCAP_ASSIGN_OR_RETURN(const Json* cameras, Member(*info, info_path, "Cameras"));
    const std::string cameras_path = Child(info_path, "Cameras");
    if (!cameras->is_array()) return TypeError(cameras_path, "an array", *cameras);

    FactoryCalibration calibration;
    std::optional<size_t> depth_index;
    std::optional<size_t> color_index;
    for (size_t i = 0; i < cameras->size(); ++i) {
      const Json& camera = (*cameras)[i];
      const std::string camera_path = Element(cameras_path, i);
      KINMOCAP_ASSIGN_OR_RETURN(const Json* location_json, Member(camera, camera_path, "Location"));
      KINMOCAP_ASSIGN_OR_RETURN(const std::string location,
                                String(*location_json, Child(camera_path, "Location")));
      // First camera per location wins, as in the SDK.
      if (location == kDepthLocation && !depth_index) {
        KINMOCAP_ASSIGN_OR_RETURN(calibration.depth, ParseCamera(camera, camera_path));
        depth_index = i;
      } else if (location == kColorLocation && !color_index) {
        KINMOCAP_ASSIGN_OR_RETURN(calibration.color, ParseCamera(camera, camera_path));
        color_index = i;
      }
    }
    if (!depth_index) {
      return InvalidArgumentError(cameras_path + ": no camera with Location " + std::string(kDepthLocation) +
                                  " (depth camera)");
    }
    if (!color_index) {
      return InvalidArgumentError(cameras_path + ": no camera with Location " + std::string(kColorLocation) +
                                  " (colour camera)");
    }

    // Sensor sizes the SDK's mode conversion accepts.
    const RawCameraCalibration& depth = calibration.depth;
    if (depth.sensor_width != kDepthSensorSize || depth.sensor_height != kDepthSensorSize) {
      return InvalidArgumentError(
          Element(cameras_path, *depth_index) + ".SensorWidth: depth sensor must be 1024x1024, got " +
          std::to_string(depth.sensor_width) + "x" + std::to_string(depth.sensor_height));
    }
    const RawCameraCalibration& color = calibration.color;
    if (!IsLegacyColorSensor(color.sensor_width, color.sensor_height) &&
        !IsColorSensor43(color.sensor_width, color.sensor_height)) {
      return InvalidArgumentError(Element(cameras_path, *color_index) +
                                  ".SensorWidth: colour sensor must be 4:3 (or legacy 16:9), got " +
                                  std::to_string(color.sensor_width) + "x" +
                                  std::to_string(color.sensor_height));
    }

    // extrinsics[DEPTH][COLOR] = Rt_color * Rt_depth^-1 (world = depth camera).
    calibration.color_from_depth = color.camera_from_depth * depth.camera_from_depth.Inverse();

    if (const Json* metadata = OptionalMember(*info, "Metadata")) {
      const std::string metadata_path = Child(info_path, "Metadata");
      if (!metadata->is_object()) return TypeError(metadata_path, "an object", *metadata);
      if (const Json* serial = OptionalMember(*metadata, "SerialId")) {
        KINMOCAP_ASSIGN_OR_RETURN(calibration.serial, String(*serial, Child(metadata_path, "SerialId")));
      }
    }
    return calibration;
  } catch (const std::exception& error) {
    // Defensive: nothing above is expected to throw once the text parsed.
    return InvalidArgumentError(std::string("calibration JSON: ") + error.what());
  }
}

std::string FactoryCalibrationToJson(const FactoryCalibration& calibration) {
  const Rigid3d color_rt = calibration.color_from_depth * calibration.depth.camera_from_depth;
  Json cameras = Json::array();
  cameras.push_back(CameraToJson(calibration.depth,
                                 calibration.depth.camera_from_depth,
                                 kDepthLocation,
                                 "CALIBRATION_CameraPurposeDepth"));
  cameras.push_back(
      CameraToJson(calibration.color, color_rt, kColorLocation, "CALIBRATION_CameraPurposePhotoVideo"));
  Json metadata;
  metadata["SerialId"] = calibration.serial;
  metadata["Notes"] = "written by kinmocap";
  Json root;
  root["CalibrationInformation"] =
      Json{{"Cameras", cameras}, {"InertialSensors", Json::array()}, {"Metadata", metadata}};
  // Serial strings come from files or code; replace invalid UTF-8 instead of throwing.
  return root.dump(2, ' ', false, Json::error_handler_t::replace);
}

}  // namespace kinmocap

namespace kinmocap {

StatusOr<InertialExtrinsics> ParseInertialExtrinsicsJson(std::string_view text) {
  try {
    KINMOCAP_ASSIGN_OR_RETURN(const Json root, ParseBlob(text));
    KINMOCAP_ASSIGN_OR_RETURN(const Json* info, Member(root, "", "CalibrationInformation"));
    const std::string info_path = "CalibrationInformation";
    InertialExtrinsics extrinsics;
    const Json* sensors = OptionalMember(*info, "InertialSensors");
    if (sensors == nullptr) return extrinsics;
    const std::string sensors_path = Child(info_path, "InertialSensors");
    if (!sensors->is_array()) return TypeError(sensors_path, "an array", *sensors);
    for (size_t i = 0; i < sensors->size(); ++i) {
      const Json& sensor = (*sensors)[i];
      const std::string sensor_path = Element(sensors_path, i);
      KINMOCAP_ASSIGN_OR_RETURN(const Json* type_json, Member(sensor, sensor_path, "SensorType"));
      KINMOCAP_ASSIGN_OR_RETURN(const std::string type, String(*type_json, Child(sensor_path, "SensorType")));
      std::optional<Rigid3d>* target = type == kAccelerometerType ? &extrinsics.accelerometer_from_depth
                                       : type == kGyroType        ? &extrinsics.gyroscope_from_depth
                                                                  : nullptr;
      if (target == nullptr || target->has_value()) continue;  // another sensor, or not the first of its type
      KINMOCAP_ASSIGN_OR_RETURN(const Json* rt, Member(sensor, sensor_path, "Rt"));
      KINMOCAP_ASSIGN_OR_RETURN(*target, ParseRt(*rt, Child(sensor_path, "Rt")));
    }
    return extrinsics;
  } catch (const std::exception& error) {
    return InvalidArgumentError(std::string("calibration JSON: ") + error.what());
  }
}

}  // namespace kinmocap
