// File: rig.h
// -----------------------------------------------------------------------------
// The simulated camera rig: 1 master + N subordinate Azure Kinects, placed by
// preset (ring, arc, facing pairs) or explicit poses, each with its own
// factory calibration (the real unit 001514394512's, perturbed per device),
// depth mode (FOV/range) and hardware-sync timing: a common device clock, the
// master's depth delay, subordinate i's delay 160·i µs (docs/azure-kinect.md §2.2,
// §2.4: MIN_TIME_BETWEEN_DEPTH_CAMERA_PICTURES_USEC = 160; #862, #1530), a few
// µs of jitter, and an optional clock offset / drift per device.
//
// World frame: Z up, floor z = 0, mm. Device poses are world_from_device_depth
// (the depth camera: +X right, +Y down, +Z forward).
//
// Example:
//   RigOptions rig;                      // 3 devices on a 2.5 m ring, NFOV unbinned, 30 fps
//   std::vector<SimulatedDevice> devices = BuildRig(rig, /*seed=*/7);
//   Rigid3d world_from_sub1 = devices[1].world_from_device_depth;
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/skeleton/rigid.h"

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

enum class PlacementPreset {
  kRing,         // evenly on a circle around the rig centre, device 0 at azimuth 0 (+X)
  kArc,          // evenly on an arc of arc_deg centred on azimuth 0
  kFacingPairs,  // pairs facing each other across the centre (pair k at azimuth k·180°/pairs)
  kExplicit,     // world_from_device_depth given per device
};
std::string_view PlacementPresetName(PlacementPreset preset);  // "ring", "arc", "facing_pairs", "explicit"
std::optional<PlacementPreset> PlacementPresetFromName(std::string_view name);

// How much each device's factory calibration differs from the real reference unit (a different unit
// of the same model). Defaults are assumptions of unit-to-unit spread (docs/simulator.md §5).
struct CalibrationPerturbationOptions {
  bool enabled = true;
  // Relative std of fx, fy (depth and colour), dimensionless. [0, 0.05].
  double focal_relative_std = 0.003;
  // Std of the principal point, pixels of the full sensor (depth 1024 px, colour 4096 px). [0, 20].
  double principal_point_std_px = 1.0;
  // Std of the depth->colour rotation per axis, degrees. [0, 5].
  double color_from_depth_rotation_std_deg = 0.15;
  // Std of the depth->colour translation per axis, mm. [0, 10].
  double color_from_depth_translation_std_mm = 0.5;

  void Check() const;
};

struct RigOptions {
  // Number of devices: device 0 is the master, 1.. are subordinates. [1, 9] (daisy chain: 1 master +
  // up to 8 subordinates, docs/azure-kinect.md §2.1).
  int num_devices = 3;
  PlacementPreset placement = PlacementPreset::kRing;
  // Horizontal distance of the devices from the rig centre (ring, arc, facing pairs), mm. [500, 10000].
  double radius_mm = 2500.0;
  // Rig centre on the floor (world X, Y), mm; the preset devices look at it.
  Eigen::Vector2d center_mm = Eigen::Vector2d::Zero();
  // Height of the depth cameras above the floor, mm. [100, 5000].
  double height_mm = 1200.0;
  // Height of the point above the rig centre the devices aim at, mm. [0, 5000].
  double look_at_height_mm = 1000.0;
  // Angular span of the arc preset, degrees. (0, 360].
  double arc_deg = 120.0;
  // kExplicit: one world_from_device_depth per device (num_devices entries).
  std::vector<Rigid3d> world_from_device_depth;

  // Every device runs the same modes (docs/azure-kinect.md §2.1).
  DepthMode depth_mode = DepthMode::kNfovUnbinned;
  ColorResolution color_resolution = ColorResolution::k720p;
  // Frames per second: 5, 15 or 30 (WFOV unbinned and 3072P at most 15).
  double fps = 30.0;

  // Master: depth capture relative to its colour, µs (green_screen uses -80 with one subordinate at +80).
  // [-33333, 33333].
  std::int64_t master_depth_delay_off_color_us = 0;
  // Subordinate i: subordinate_delay_off_master_us = i · this step, µs (160 = the minimum spacing of
  // depth captures). [0, 10000].
  std::int64_t subordinate_delay_step_us = 160;
  // Subordinates: depth capture relative to their own colour, µs. [-33333, 33333].
  std::int64_t subordinate_depth_delay_off_color_us = 0;
  // Std of the Gaussian capture-time jitter per device and frame, µs ("a few µs"; colour images are
  // aligned within 100 µs, docs/azure-kinect.md §2.3). [0, 1000].
  double timestamp_jitter_us = 3.0;
  // Device clock at simulation time 0 (the common device-clock base all devices share), µs. >= 0.
  std::int64_t device_clock_start_us = 1'000'000;
  // Optional per-device clock offset added to that device's timestamps, µs (empty = all 0; else
  // num_devices entries). Each |offset| <= 1e7.
  std::vector<std::int64_t> clock_offset_us;
  // Optional per-device clock drift, ppm of elapsed time (empty = all 0; else num_devices entries;
  // #1384 reports ~390 ppm against wall time). Each |drift| <= 1000.
  std::vector<double> clock_drift_ppm;
  CalibrationPerturbationOptions calibration_perturbation;

  void Check() const;
};

// One device of a built rig.
struct SimulatedDevice {
  DeviceInfo info;                    // serial, role, delays, modes, fps, factory calibration
  Rigid3d world_from_device_depth;    // true pose
  CameraIntrinsics depth_intrinsics;  // of its calibration and the depth mode
  DepthRange depth_range;
  // Physical capture time of its depth camera relative to the master's colour, µs.
  std::int64_t capture_delay_us = 0;
  std::int64_t clock_offset_us = 0;
  double clock_drift_ppm = 0.0;
};

// Serial number of simulated device `index`: "SIM0000000" + two digits, e.g. "SIM000000001".
std::string SimulatedSerial(int index);

// Pose of a depth camera at `position_mm` (world) aimed at `target_mm`, with the image's +Y pointing
// down (towards -Z world). THROW_CHECK: target != position and not straight up/down.
Rigid3d LookAtPose(const Eigen::Vector3d& position_mm, const Eigen::Vector3d& target_mm);

// The devices' poses for a preset (or the explicit ones).
std::vector<Rigid3d> DevicePoses(const RigOptions& rig);

// Builds the rig: poses, per-device calibrations (perturbed with a sub-stream of `seed`), delays.
std::vector<SimulatedDevice> BuildRig(const RigOptions& rig, std::uint64_t seed);

}  // namespace kinmocap
