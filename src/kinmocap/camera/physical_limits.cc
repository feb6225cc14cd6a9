#include "kinmocap/camera/physical_limits.h"

#include <cmath>
#include <cstdio>
#include <string>

namespace kinmocap {
namespace {

// Shortest text that shows the value (1e+308, 33333.3, -5).
std::string Number(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.6g", value);
  return text;
}

Status FieldError(std::string_view field, const std::string& what) {
  return InvalidArgumentError(std::string(field) + ": " + what);
}

}  // namespace

Status CheckFps(double fps, std::string_view field) {
  if (!(std::isfinite(fps) && fps >= kMinFps && fps <= kMaxFps)) {
    return FieldError(
        field, "must be in [" + Number(kMinFps) + ", " + Number(kMaxFps) + "] frames/s, got " + Number(fps));
  }
  return Status::Ok();
}

Status CheckSubordinateDelay(std::int64_t delay_us, double fps, std::string_view field) {
  const double period_us = FramePeriodUs(fps);
  if (delay_us < 0 || static_cast<double>(delay_us) >= period_us) {
    return FieldError(field,
                      "must be in [0, " + Number(period_us) + ") us (one frame period at " + Number(fps) +
                          " fps), got " + std::to_string(delay_us));
  }
  return Status::Ok();
}

Status CheckDepthDelay(std::int64_t delay_us, double fps, std::string_view field) {
  const double period_us = FramePeriodUs(fps);
  if (std::abs(static_cast<double>(delay_us)) >= period_us) {
    return FieldError(field,
                      "must be within one frame period, (-" + Number(period_us) + ", " + Number(period_us) +
                          ") us at " + Number(fps) + " fps, got " + std::to_string(delay_us));
  }
  return Status::Ok();
}

Status CheckSerial(std::string_view serial, std::string_view field) {
  if (serial.empty()) return FieldError(field, "must not be empty (devices are matched by serial)");
  return Status::Ok();
}

Status CheckTranslation(const Eigen::Vector3d& translation_mm, std::string_view field) {
  const Eigen::Vector3d& t = translation_mm;
  if (!t.allFinite() || t.cwiseAbs().maxCoeff() > kMaxPlausibleDistanceMm) {
    return FieldError(field,
                      "translation (" + Number(t.x()) + ", " + Number(t.y()) + ", " + Number(t.z()) +
                          ") mm is beyond the physical limit of 100 m (1e5 mm) per axis");
  }
  return Status::Ok();
}

Status CheckUnitQuaternion(double w, double x, double y, double z, std::string_view field) {
  const double norm = std::sqrt(w * w + x * x + y * y + z * z);
  if (!(std::abs(norm - 1.0) <= kUnitQuaternionTolerance)) {
    return FieldError(field, "not a unit quaternion (norm " + Number(norm) + ", tolerance 1e-3)");
  }
  return Status::Ok();
}

Status CheckDeviceInfoLimits(const DeviceInfo& info, std::string_view prefix) {
  const auto field = [&](const char* name) { return std::string(prefix) + name; };
  KINMOCAP_RETURN_IF_ERROR(CheckSerial(info.serial, field("serial")));
  KINMOCAP_RETURN_IF_ERROR(CheckFps(info.fps, field("fps")));
  KINMOCAP_RETURN_IF_ERROR(CheckSubordinateDelay(
      info.subordinate_delay_off_master_us, info.fps, field("subordinate_delay_off_master_us")));
  return CheckDepthDelay(info.depth_delay_off_color_us, info.fps, field("depth_delay_off_color_us"));
}

}  // namespace kinmocap
