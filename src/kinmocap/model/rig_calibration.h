// File: rig_calibration.h
// -----------------------------------------------------------------------------
// RigCalibration: the extrinsics of every device of a rig relative to the
// master's depth camera, with quality figures — what `kinmocap calibrate` writes
// (io/calibration_file.h, documented in docs/formats.md) and `kinmocap fuse`
// reads. Produced by the joint-based (calib/joint_calibration.h) and later the
// target-based calibration.
//
// Example:
//   const Rigid3d master_color_from_device_depth = rig.MasterColorFromDeviceDepth(d);
//   KINMOCAP_ASSIGN_OR_RETURN(std::vector<DeviceJointMap> maps, DeviceJointMaps(rig, device_infos));
//   const Eigen::Vector3d p_mm = maps[d].MasterColorFromDeviceJoint(joint.position_mm);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct DeviceExtrinsics {
  std::string serial;
  DeviceRole role = DeviceRole::kSubordinate;
  Rigid3d master_depth_from_device_depth;  // identity for the master
  // Quality over the inlier joint pairs used (mm); 0 for the master.
  double residual_rms_mm = 0.0;
  double residual_median_mm = 0.0;
  int frames_used = 0;           // synchronized sets that contributed at least one pair
  int joint_pairs_used = 0;      // inlier pairs in the final fit
  int joint_pairs_rejected = 0;  // pairs rejected as outliers (incl. left/right-swapped frames)
  std::string method;            // "joints", "chessboard", "charuco", "identity" (master)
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
  // DeviceJointMap (below) removes it before transforming, for every consumer. 0 = none estimated.
  double depth_offset_mm = 0.0;
  double depth_offset_sigma_mm = 0.0;
};

// Which world axis points up (calib/world_frame.h): Z up for biomechanics (+X forward toward the master,
// +Y left), Y up for animation (+Z forward toward the master, +X left); right-handed either way.
enum class WorldUpAxis { kZ, kY };

// The world frame of a rig (calib/world_frame.h): the floor, up, an origin on the floor and forward.
struct WorldFrame {
  Rigid3d world_from_master_color;  // the frame fused data is in -> the world (mm)
  WorldUpAxis up_axis = WorldUpAxis::kZ;
  std::string up_source;      // "gravity" (IMU accelerometer) or "floor" (foot contacts)
  std::string origin;         // "rig_centre" or "pelvis" (below the first frames' pelvis)
  double floor_rms_mm = 0.0;  // robust floor fit RMS over the inlier contacts (mm)
  int floor_contacts = 0;     // inlier foot contacts of the floor fit
};

struct RigCalibration {
  std::vector<DeviceExtrinsics> devices;  // session order, devices[0] is the master
  // The master's factory depth -> colour extrinsic (mm); fused output lives in master colour space.
  Rigid3d master_color_from_master_depth;
  std::optional<FactoryCalibration> master_factory;  // the master's factory calibration, when known
  // The world frame (floor, up, origin, forward) when estimated (`kinmocap calibrate`, unless
  // --no-world-frame); every export and stream maps master colour -> world with it.
  std::optional<WorldFrame> world;

  // Device d's depth frame -> the master colour frame: device depth -> master depth first, then the
  // master's factory depth -> colour (pitfall P5). The one place this composition is written.
  Rigid3d MasterColorFromDeviceDepth(std::size_t d) const {
    return master_color_from_master_depth * devices.at(d).master_depth_from_device_depth;
  }

  // Index of the device with this serial, or nullopt.
  std::optional<int> FindSerial(const std::string& serial) const {
    for (std::size_t i = 0; i < devices.size(); ++i) {
      if (devices[i].serial == serial) return static_cast<int>(i);
    }
    return std::nullopt;
  }
};

// A joint reported `offset_mm` too far along its viewing ray (from the depth camera's origin), moved
// back: p (1 - offset / |p|). Points within 1e-9 mm of the origin are returned unchanged.
inline Eigen::Vector3d RemoveDepthOffset(const Eigen::Vector3d& position_mm, double offset_mm) {
  const double norm = position_mm.norm();
  return norm > 1e-9 ? Eigen::Vector3d(position_mm * (1.0 - offset_mm / norm)) : position_mm;
}

// "Device joint -> master colour" for one device of a rig: the one place where a device's reported
// joints are corrected (its depth offset removed) and placed in the master colour frame. Fusion,
// quality, evaluation, projection and the accuracy suite all go through it.
class DeviceJointMap {
 public:
  DeviceJointMap(const Rigid3d& master_color_from_device_depth, double depth_offset_mm)
      : master_color_from_device_depth_(master_color_from_device_depth), depth_offset_mm_(depth_offset_mm) {}

  // The corrected joint in the device's depth frame (float, as body frames store positions).
  Eigen::Vector3f CorrectedDeviceJoint(const Eigen::Vector3f& device_depth_mm) const {
    if (depth_offset_mm_ == 0.0) return device_depth_mm;
    return RemoveDepthOffset(device_depth_mm.cast<double>(), depth_offset_mm_).cast<float>();
  }
  // Corrects every joint of a frame in place (the positions fusion and quality see).
  void CorrectFrame(BodyFrame* frame) const {
    if (depth_offset_mm_ == 0.0) return;
    for (Body& body : frame->bodies) {
      for (Joint& joint : body.joints) joint.position_mm = CorrectedDeviceJoint(joint.position_mm);
    }
  }
  // The corrected joint in the master colour frame.
  Eigen::Vector3d MasterColorFromDeviceJoint(const Eigen::Vector3f& device_depth_mm) const {
    return master_color_from_device_depth_ * CorrectedDeviceJoint(device_depth_mm).cast<double>();
  }
  // The rigid part alone (for frames already corrected with CorrectFrame).
  const Rigid3d& master_color_from_device_depth() const { return master_color_from_device_depth_; }
  double depth_offset_mm() const { return depth_offset_mm_; }

 private:
  Rigid3d master_color_from_device_depth_;
  double depth_offset_mm_ = 0.0;
};

// The map of every device of a session (in session order), matched to the rig by serial.
// kInvalidArgument when a device is not in the calibration, or the calibration names a device that is
// not in the session.
inline StatusOr<std::vector<DeviceJointMap>> DeviceJointMaps(const RigCalibration& rig,
                                                             const std::vector<const DeviceInfo*>& devices) {
  std::vector<DeviceJointMap> maps;
  for (const DeviceInfo* info : devices) {
    const std::optional<int> index = rig.FindSerial(info->serial);
    if (!index) {
      return InvalidArgumentError("device '" + info->serial + "' (" + info->source +
                                  ") is not in the calibration file; calibrate this rig again");
    }
    maps.emplace_back(rig.MasterColorFromDeviceDepth(static_cast<std::size_t>(*index)),
                      rig.devices[*index].depth_offset_mm);
  }
  for (const DeviceExtrinsics& device : rig.devices) {
    bool present = false;
    for (const DeviceInfo* info : devices) present = present || info->serial == device.serial;
    if (!present) {
      return InvalidArgumentError("the calibration names device '" + device.serial +
                                  "', which is not among the given streams; give its stream or recalibrate");
    }
  }
  return maps;
}

}  // namespace kinmocap
