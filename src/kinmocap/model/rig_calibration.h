// File: rig_calibration.h
// -----------------------------------------------------------------------------
// RigCalibration: the extrinsics of every device of a rig relative to the
// master's depth camera, with quality figures — what `kinmocap calibrate` writes
// (io/calibration_file.h, documented in docs/formats.md) and `kinmocap fuse`
// reads. Produced by the joint-based (calib/joint_calibration.h) and later the
// target-based calibration.
//
// Example:
//   const Rigid3d master_color_from_device_depth =
//       rig.master_color_from_master_depth * rig.devices[d].master_depth_from_device_depth;
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "kinmocap/camera/device.h"
#include "kinmocap/skeleton/rigid.h"

namespace kinmocap {

struct DeviceExtrinsics {
  std::string serial;
  DeviceRole role = DeviceRole::kSubordinate;
  Rigid3d master_depth_from_device_depth;  // identity for the master
  // Quality over the inlier joint pairs used (mm); 0 for the master.
  double residual_rms_mm = 0.0;
  double residual_median_mm = 0.0;
  int frames_used = 0;        // synchronized sets that contributed at least one pair
  int joint_pairs_used = 0;   // inlier pairs in the final fit
  int joint_pairs_rejected = 0;  // pairs rejected as outliers (incl. left/right-swapped frames)
  std::string method;         // "joints", "chessboard", "charuco", "identity" (master)
  // Target-based calibration ("chessboard"/"charuco", calib/target_calibration.h); 0 otherwise.
  double reprojection_rms_px = 0.0;  // board-corner reprojection RMS over the views used (px)
  int views_used = 0;                // board views of this device in the final fit
  int views_rejected = 0;            // detected views left out (high reprojection error, inconsistent)
  // 1-sigma uncertainty of master_depth_from_device_depth from the fit's covariance
  // (sqrt of the trace of the 3x3 rotation / translation block); 0 for the master or when
  // not estimated.
  double rotation_sigma_deg = 0.0;
  double translation_sigma_mm = 0.0;
  // Joint-based calibration with depth offsets (calib/depth_offset_refinement.h): this device
  // reports joints displaced by depth_offset_mm along its viewing rays (positive = farther away);
  // fusion removes it (RemoveDepthOffset) before transforming. 0 = none estimated.
  double depth_offset_mm = 0.0;
  double depth_offset_sigma_mm = 0.0;
};

struct RigCalibration {
  std::vector<DeviceExtrinsics> devices;  // session order, devices[0] is the master
  // The master's factory depth -> colour extrinsic (mm); fused output lives in master colour space.
  Rigid3d master_color_from_master_depth;
  std::optional<FactoryCalibration> master_factory;  // the master's factory calibration, when known

  // Index of the device with this serial, or nullopt.
  std::optional<int> FindSerial(const std::string& serial) const {
    for (std::size_t i = 0; i < devices.size(); ++i) {
      if (devices[i].serial == serial) return static_cast<int>(i);
    }
    return std::nullopt;
  }
};

}  // namespace kinmocap
