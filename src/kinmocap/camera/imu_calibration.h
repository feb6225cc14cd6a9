// File: imu_calibration.h
// -----------------------------------------------------------------------------
// The IMU's extrinsics from the raw factory calibration blob (calibration.json, docs/azure-kinect.md §4.1):
// the "InertialSensors" array holds, per sensor (CALIBRATION_InertialSensorType_Accelerometer, _Gyro),
// an Rt with the same convention as the cameras' (§4.5): it maps the depth camera ("world" of the blob)
// into the sensor's axes, so Rt = sensor_from_depth (translation in metres in the blob, mm here), and the
// SDK's extrinsics[ACCEL][DEPTH] (k4a_calibration_3d_to_3d from the accelerometer) is its inverse. On unit
// 001514394512 the accelerometer's Rt says: the accelerometer's -X is the depth camera's +Z (forward),
// its +Z is close to the depth camera's +Y (down) tilted 6.2 degrees (the depth camera is tilted against
// the housing, §1.3), its origin 51 mm from the depth camera. At rest an accelerometer measures the
// reaction to gravity: +9.81 m/s² pointing UP (calib/world_frame.h EstimateGravityFromImu).
// Implemented in calibration.cc with the blob's other parts.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(InertialExtrinsics imu, ParseInertialExtrinsicsJson(blob));
//   if (imu.accelerometer_from_depth) {
//     const Eigen::Vector3d up_in_depth = imu.accelerometer_from_depth->Inverse().rotation *
//     up_in_accelerometer;
//   }
#pragma once

#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <optional>
#include <string_view>

namespace kinmocap {

struct InertialExtrinsics {
  std::optional<Rigid3d> accelerometer_from_depth;  // the first accelerometer's Rt (mm); nullopt if absent
  std::optional<Rigid3d> gyroscope_from_depth;      // the first gyroscope's Rt (mm); nullopt if absent
};

// Parses the blob's InertialSensors (absent or empty: both nullopt; simulated blobs have none). The same
// BOM / NUL / JSON handling and Rt checks (a rotation, translation within limits) as
// ParseFactoryCalibrationJson; kInvalidArgument naming the path, e.g.
// "CalibrationInformation.InertialSensors[1].Rt.Rotation: not a rotation matrix".
StatusOr<InertialExtrinsics> ParseInertialExtrinsicsJson(std::string_view raw_blob);

}  // namespace kinmocap
