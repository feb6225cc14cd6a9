// File: physical_limits.h
// -----------------------------------------------------------------------------
// The physical limits every reader checks, in one place, each with its unit and
// where it comes from. A finite but impossible value (a translation of 1e308 mm,
// a calibration written in metres, fps 1e308, a delay of 10^12 µs) is rejected
// by the readers of headers, calibrations and options with one line naming the
// file, the field and the limit; inside body streams, impossible samples are
// dropped instead (camera/stream_sanitizer.h). docs/formats.md, "Limits and
// impossible values", lists them.
//
// The Check* functions return kInvalidArgument "<field>: <what>, got <value>";
// the caller puts the file name in front (Status::WithPrefix).
//
// Example:
//   KINMOCAP_RETURN_IF_ERROR(CheckFps(fps, "fps").WithPrefix(path.string()));
//   // "cam2.device.json: fps: must be in [1, 240] frames/s, got 1e+308"
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <cstdint>
#include <string_view>

namespace kinmocap {

// Largest plausible distance from a camera or between cameras, mm (100 m). The Azure Kinect
// depth range ends at 5.46 m (NFOV 2x2 binned, docs/azure-kinect.md §1.1) and a multi-camera rig spans
// a room; 100 m leaves a factor of ~20 for other sensors and still catches metres-as-mm slips
// of 1e3 and overflow garbage (1e30, 1e308). Used for calibration translations and joint positions
// (per axis).
inline constexpr double kMaxPlausibleDistanceMm = 1e5;

// Frame rate, frames/s. The Azure Kinect SDK offers 5, 15 and 30 (K4A_FRAMES_PER_SECOND_*),
// the Orbbec Femto up to a few tens; 240 is a generous upper bound, 1 a lower one (body tracking
// at less than one frame per second is not motion capture).
inline constexpr double kMinFps = 1.0;
inline constexpr double kMaxFps = 240.0;

// Two Azure Kinects cannot be closer than ~40 mm (the housing is 103 x 39 x 126 mm), so a
// subordinate whose translation off the master is below this is a calibration written in
// metres (or not calibrated at all), mm.
inline constexpr double kMinDeviceSeparationMm = 10.0;

// A stored unit quaternion may be off unit norm by this much (rounding of written decimals);
// it is then normalised. Beyond it the value is not a rotation.
inline constexpr double kUnitQuaternionTolerance = 1e-3;

// One frame period at `fps`, µs (fps must be > 0).
inline double FramePeriodUs(double fps) { return 1e6 / fps; }

// fps finite and in [kMinFps, kMaxFps].
Status CheckFps(double fps, std::string_view field);
// 0 <= delay < one frame period at `fps` (the SDK's subordinate_delay_off_master_usec is a
// fraction of a frame). Precondition for a meaningful message: CheckFps(fps) ok.
Status CheckSubordinateDelay(std::int64_t delay_us, double fps, std::string_view field);
// -period < delay < period (K4A depth_delay_off_color_usec: the depth capture within a frame of
// the colour capture).
Status CheckDepthDelay(std::int64_t delay_us, double fps, std::string_view field);
// Not empty (a device needs a name: rig calibrations and sessions match devices by serial).
Status CheckSerial(std::string_view serial, std::string_view field);
// Every component finite and |t_i| <= kMaxPlausibleDistanceMm.
Status CheckTranslation(const Eigen::Vector3d& translation_mm, std::string_view field);
// |norm - 1| <= kUnitQuaternionTolerance (so not zero, not non-finite).
Status CheckUnitQuaternion(double w, double x, double y, double z, std::string_view field);

// The device metadata of a body stream: CheckSerial, CheckFps, CheckSubordinateDelay and
// CheckDepthDelay on the DeviceInfo fields, named by their body-stream header / sidecar keys
// ("serial", "fps", "subordinate_delay_off_master_us", "depth_delay_off_color_us") with `prefix`
// in front.
Status CheckDeviceInfoLimits(const DeviceInfo& info, std::string_view prefix = "");

}  // namespace kinmocap
