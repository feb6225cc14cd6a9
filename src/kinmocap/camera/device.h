// File: device.h
// -----------------------------------------------------------------------------
// DeviceInfo and DeviceStream: the per-device body stream every source produces
// (simulator, k4arecorder recording, imported CSV/JSON, later live devices). One
// stream = one device's metadata (serial, role, delays, modes, factory
// calibration) + its body frames in device-timestamp order, positions in that
// device's depth-camera frame.
//
// Example:
//   DeviceStream stream;
//   stream.info.serial = "000123";
//   stream.info.role = DeviceRole::kSubordinate;
//   stream.info.subordinate_delay_off_master_us = 160;
//   stream.frames.push_back(frame);
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/skeleton/body.h"

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

enum class DeviceRole {
  kStandalone,   // K4A_WIRED_SYNC_MODE_STANDALONE
  kMaster,       // K4A_WIRED_SYNC_MODE_MASTER
  kSubordinate,  // K4A_WIRED_SYNC_MODE_SUBORDINATE
};
std::string_view DeviceRoleName(DeviceRole role);                     // "STANDALONE", "MASTER", "SUBORDINATE"
std::optional<DeviceRole> DeviceRoleFromName(std::string_view name);  // case-insensitive

struct DeviceInfo {
  std::string serial;  // K4A_DEVICE_SERIAL_NUMBER
  DeviceRole role = DeviceRole::kStandalone;
  std::int64_t subordinate_delay_off_master_us = 0;  // subordinate only; 0 on the master
  std::int64_t depth_delay_off_color_us = 0;         // depth capture relative to own colour
  DepthMode depth_mode = DepthMode::kNfovUnbinned;
  ColorResolution color_resolution = ColorResolution::k720p;
  double fps = 30.0;
  std::optional<FactoryCalibration> calibration;  // when known
  std::string source;                             // where the stream came from ("simulator", file path...)
  // Free-form notes that travel with the stream, e.g. "confidence not in source: all joints MEDIUM".
  std::vector<std::string> notes;
};

struct DeviceStream {
  DeviceInfo info;
  std::vector<BodyFrame> frames;  // device-timestamp order
};

}  // namespace kinmocap
