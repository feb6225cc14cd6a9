// File: standin_rig.h
// -----------------------------------------------------------------------------
// A rig for kinmocap's stand-in SDK libraries (device/standin: libk4a.so.1.4 and
// libk4abt.so.1.1, no hardware): which devices, their cables and firmware,
// their factory calibrations, the frames each delivers (device timestamps and
// the bodies the stand-in tracker returns for each capture), the IMU rate, and
// faults (unplug / replug, a dead sync cable, a stalled tracker, captures never
// delivered). WriteStandinRig writes it to the documented binary file
// (device/standin/standin_rig_format.h); the stand-in libk4a reads the file
// named by $KINMOCAP_K4A_STANDIN_RIG. What the stand-ins do with it: docs/live.md.
//
// Example:
//   StandinRig rig;
//   StandinDevice& master = rig.devices.emplace_back();
//   master.serial = "SIM000000000";  master.sync_out = true;
//   master.stream.frames = ...;                       // e.g. a simulated device's stream
//   StandinDevice& sub = rig.devices.emplace_back();
//   sub.serial = "SIM000000001";  sub.sync_in = true;  sub.unplug_at_s = 0.5;  sub.replug_at_s = 1.2;
//   KINMOCAP_RETURN_IF_ERROR(WriteStandinRig("rig.kmsr", rig));
//   setenv("KINMOCAP_K4A_STANDIN_RIG", "rig.kmsr", 1);
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/util/status.h"

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

inline constexpr char kStandinRigVariable[] = "KINMOCAP_K4A_STANDIN_RIG";
inline constexpr char kStandinLogVariable[] = "KINMOCAP_K4A_STANDIN_LOG";
// The script's name beside a simulated rig's raw recordings (`capture --simulated-rig --record-raw DIR`).
inline constexpr char kStandinRigScriptName[] = "standin-rig.kmsr";

struct StandinDevice {
  std::string serial;
  bool sync_in = false, sync_out = false;  // cables in the jacks
  std::uint32_t firmware_color[3] = {1, 6, 110}, firmware_depth[3] = {1, 6, 79},
                firmware_audio[3] = {1, 6, 14};
  FactoryCalibration calibration;  // returned as the raw calibration JSON (FactoryCalibrationToJson)
  // The frames: device timestamps (µs, device clock, with the device's delays and clock offset already in
  // them) and bodies (the tracker's output for that capture). stream.info is not used.
  DeviceStream stream;
  double imu_rate_hz = 1600.0;  // samples at rest: gravity along the IMU's axes + small noise; 0: none
  // Faults, in seconds of host time from the chain's start (the master's k4a_device_start_cameras):
  std::optional<double> unplug_at_s,
      replug_at_s;                           // unplugged: its handle fails, it leaves the installed list
  std::int64_t replug_clock_jump_us = 0;     // added to its timestamps after a replug
  bool no_sync_signal = false;               // a subordinate that starts but never delivers a capture
  std::optional<double> tracker_stall_at_s;  // its tracker returns no result for tracker_stall_s
  double tracker_stall_s = 0.0;
  double tracker_latency_ms = 15.0;                   // the stand-in tracker's result latency
  std::vector<std::int64_t> dropped_capture_indices;  // captures (index into stream.frames) never delivered
};

struct StandinRig {
  std::vector<StandinDevice> devices;  // in k4a index order
};

// Writes the rig script (kInvalidArgument for more than 9 devices or more than 16 bodies in a frame; an I/O
// error names the path).
Status WriteStandinRig(const std::filesystem::path& path, const StandinRig& rig);

}  // namespace kinmocap
