// File: world_frame_estimation.h
// -----------------------------------------------------------------------------
// Wiring for the world frame (calib/world_frame.h): the foot joints of a calibration take's synchronized
// sets, every device's through the fitted rig's DeviceJointMap (depth offset removed, then into the
// master colour frame), and the master recording's gravity: its IMU samples (io/mkv_reader.h) averaged
// while still (EstimateGravityFromImu) and turned into the master colour frame with the accelerometer's
// factory extrinsics (camera/imu_calibration.h: Rt = accelerometer_from_depth) and the master's
// depth -> colour rotation (≈ 5° on retail units). `kinmocap calibrate` reads body streams, which carry
// no IMU: there "up" comes from the floor; a recording (.mkv) gives gravity.
//
// Example:
//   WorldFrameInput input = WorldFrameInputFromStreams(streams, sync.sets, rig);
//   StatusOr<RecordingGravity> gravity = ReadRecordingGravity("master.mkv",
//   rig.master_color_from_master_depth); if (gravity.ok()) input.gravity_up = gravity->up_in_master_color;
//   KINMOCAP_ASSIGN_OR_RETURN(WorldFrameResult world, EstimateWorldFrame(input, WorldFrameOptions{}));
#pragma once

#include "kinmocap/calib/world_frame.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <vector>

namespace kinmocap {

// Every foot joint (ANKLE_*, FOOT_*) of every body of every device in `sets` (device d = rig.devices[d],
// session order), in the master colour frame, time = the set's master timestamp, track = device index;
// the device positions; the first master (else any device's) pelvis at MEDIUM or better.
WorldFrameInput WorldFrameInputFromStreams(const std::vector<DeviceStream>& streams,
                                           const std::vector<SyncedSet>& sets,
                                           const RigCalibration& rig);

struct RecordingGravity {
  GravityEstimate imu;                                           // in the accelerometer's axes
  Eigen::Vector3d up_in_master_depth = Eigen::Vector3d::Zero();  // unit
  Eigen::Vector3d up_in_master_color = Eigen::Vector3d::Zero();  // unit
};

// IMU samples -> up in the master's depth and colour frames. kFailedPrecondition from the gravity estimate.
StatusOr<RecordingGravity> GravityInMasterColor(const std::vector<ImuSample>& samples,
                                                const Rigid3d& accelerometer_from_depth,
                                                const Rigid3d& master_color_from_master_depth,
                                                const GravityOptions& options = {});

// A recording's IMU track and calibration attachment -> RecordingGravity. kNotFound without an IMU track
// or samples, kFailedPrecondition without the accelerometer's extrinsics in the attachment; the reader's
// errors otherwise.
StatusOr<RecordingGravity> ReadRecordingGravity(const std::filesystem::path& recording,
                                                const Rigid3d& master_color_from_master_depth,
                                                const GravityOptions& options = {});

}  // namespace kinmocap
