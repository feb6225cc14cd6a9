#include "kinmocap/sim/rig.h"

#include "kinmocap/sim/random.h"
#include "kinmocap/sim/reference_calibration.h"
#include "kinmocap/util/check.h"

#include <cmath>
#include <cstdio>

namespace kinmocap {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

Eigen::Vector3d NormalVector(internal::SimRandom& rng, double std) {
  const double x = rng.Normal();
  const double y = rng.Normal();
  const double z = rng.Normal();
  return Eigen::Vector3d(x, y, z) * std;
}

void PerturbCamera(RawCameraCalibration& camera,
                   const CalibrationPerturbationOptions& p,
                   internal::SimRandom& rng) {
  camera.fx *= 1.0 + p.focal_relative_std * rng.Normal();
  camera.fy *= 1.0 + p.focal_relative_std * rng.Normal();
  camera.cx += p.principal_point_std_px * rng.Normal() / camera.sensor_width;
  camera.cy += p.principal_point_std_px * rng.Normal() / camera.sensor_height;
}

FactoryCalibration DeviceCalibration(int index, const CalibrationPerturbationOptions& p, std::uint64_t seed) {
  FactoryCalibration calibration = ReferenceFactoryCalibration();
  calibration.serial = SimulatedSerial(index);
  if (!p.enabled) return calibration;
  internal::SimRandom rng(internal::SubstreamSeed(seed, internal::kStreamCalibration, index));
  PerturbCamera(calibration.depth, p, rng);
  PerturbCamera(calibration.color, p, rng);
  const Eigen::Vector3d rotation_noise = NormalVector(rng, p.color_from_depth_rotation_std_deg * kDegToRad);
  const Eigen::Vector3d translation_noise = NormalVector(rng, p.color_from_depth_translation_std_mm);
  const Rigid3d perturbed(RodriguesToRotation(rotation_noise) * calibration.color_from_depth.rotation,
                          calibration.color_from_depth.translation_mm + translation_noise);
  calibration.color_from_depth = perturbed;
  calibration.color.camera_from_depth = perturbed * calibration.depth.camera_from_depth;
  return calibration;
}

}  // namespace

std::string_view PlacementPresetName(PlacementPreset preset) {
  switch (preset) {
    case PlacementPreset::kRing:
      return "ring";
    case PlacementPreset::kArc:
      return "arc";
    case PlacementPreset::kFacingPairs:
      return "facing_pairs";
    case PlacementPreset::kExplicit:
      return "explicit";
  }
  return "ring";
}

std::optional<PlacementPreset> PlacementPresetFromName(std::string_view name) {
  for (PlacementPreset p : {PlacementPreset::kRing,
                            PlacementPreset::kArc,
                            PlacementPreset::kFacingPairs,
                            PlacementPreset::kExplicit}) {
    if (PlacementPresetName(p) == name) return p;
  }
  return std::nullopt;
}

void CalibrationPerturbationOptions::Check() const {
  THROW_CHECK_GE(focal_relative_std, 0.0, "focal_relative_std");
  THROW_CHECK_LE(focal_relative_std, 0.05, "focal_relative_std");
  THROW_CHECK_GE(principal_point_std_px, 0.0, "principal_point_std_px");
  THROW_CHECK_LE(principal_point_std_px, 20.0, "principal_point_std_px");
  THROW_CHECK_GE(color_from_depth_rotation_std_deg, 0.0, "color_from_depth_rotation_std_deg");
  THROW_CHECK_LE(color_from_depth_rotation_std_deg, 5.0, "color_from_depth_rotation_std_deg");
  THROW_CHECK_GE(color_from_depth_translation_std_mm, 0.0, "color_from_depth_translation_std_mm");
  THROW_CHECK_LE(color_from_depth_translation_std_mm, 10.0, "color_from_depth_translation_std_mm");
}

void RigOptions::Check() const {
  THROW_CHECK_GE(num_devices, 1, "rig needs at least one device");
  THROW_CHECK_LE(num_devices, 9, "at most 1 master + 8 subordinates");
  THROW_CHECK_GE(radius_mm, 500.0, "radius_mm");
  THROW_CHECK_LE(radius_mm, 10000.0, "radius_mm");
  THROW_CHECK(std::isfinite(center_mm.x()) && std::isfinite(center_mm.y()), "center_mm must be finite");
  THROW_CHECK_GE(height_mm, 100.0, "height_mm");
  THROW_CHECK_LE(height_mm, 5000.0, "height_mm");
  THROW_CHECK_GE(look_at_height_mm, 0.0, "look_at_height_mm");
  THROW_CHECK_LE(look_at_height_mm, 5000.0, "look_at_height_mm");
  THROW_CHECK_GT(arc_deg, 0.0, "arc_deg");
  THROW_CHECK_LE(arc_deg, 360.0, "arc_deg");
  if (placement == PlacementPreset::kExplicit) {
    THROW_CHECK_EQ(static_cast<int>(world_from_device_depth.size()),
                   num_devices,
                   "explicit placement needs one pose per device");
    for (const Rigid3d& pose : world_from_device_depth) {
      THROW_CHECK(pose.translation_mm.allFinite() && pose.rotation.coeffs().allFinite(),
                  "pose must be finite");
      THROW_CHECK(std::abs(pose.rotation.norm() - 1.0) < 1e-6, "pose rotation must be a unit quaternion");
    }
  }
  THROW_CHECK(depth_mode != DepthMode::kOff && depth_mode != DepthMode::kPassiveIr,
              "body tracking needs a depth mode with depth (NFOV/WFOV)");
  THROW_CHECK(fps == 5.0 || fps == 15.0 || fps == 30.0, "fps must be 5, 15 or 30");
  if (depth_mode == DepthMode::kWfovUnbinned) THROW_CHECK_LE(fps, 15.0, "WFOV_UNBINNED runs at most 15 fps");
  if (color_resolution == ColorResolution::k3072p) THROW_CHECK_LE(fps, 15.0, "3072P runs at most 15 fps");
  THROW_CHECK_GE(master_depth_delay_off_color_us, -33333, "master_depth_delay_off_color_us");
  THROW_CHECK_LE(master_depth_delay_off_color_us, 33333, "master_depth_delay_off_color_us");
  THROW_CHECK_GE(subordinate_delay_step_us, 0, "subordinate_delay_step_us");
  THROW_CHECK_LE(subordinate_delay_step_us, 10000, "subordinate_delay_step_us");
  THROW_CHECK_GE(subordinate_depth_delay_off_color_us, -33333, "subordinate_depth_delay_off_color_us");
  THROW_CHECK_LE(subordinate_depth_delay_off_color_us, 33333, "subordinate_depth_delay_off_color_us");
  THROW_CHECK_GE(timestamp_jitter_us, 0.0, "timestamp_jitter_us");
  THROW_CHECK_LE(timestamp_jitter_us, 1000.0, "timestamp_jitter_us");
  THROW_CHECK_GE(device_clock_start_us, 0, "device_clock_start_us");
  THROW_CHECK(clock_offset_us.empty() || static_cast<int>(clock_offset_us.size()) == num_devices,
              "clock_offset_us needs one entry per device (or none)");
  for (std::int64_t offset : clock_offset_us) {
    THROW_CHECK_LE(std::abs(offset), 10'000'000, "clock offset (µs)");
  }
  THROW_CHECK(clock_drift_ppm.empty() || static_cast<int>(clock_drift_ppm.size()) == num_devices,
              "clock_drift_ppm needs one entry per device (or none)");
  for (double drift : clock_drift_ppm) {
    THROW_CHECK(std::isfinite(drift) && std::abs(drift) <= 1000.0, "clock drift must be within ±1000 ppm");
  }
  calibration_perturbation.Check();
}

std::string SimulatedSerial(int index) {
  char buffer[16];
  std::snprintf(buffer, sizeof(buffer), "SIM%09d", index);
  return buffer;
}

Rigid3d LookAtPose(const Eigen::Vector3d& position_mm, const Eigen::Vector3d& target_mm) {
  const Eigen::Vector3d forward = target_mm - position_mm;
  THROW_CHECK_GT(forward.norm(), 1e-6, "look-at target equals the position");
  const Eigen::Vector3d z = forward.normalized();
  const Eigen::Vector3d x_raw = z.cross(Eigen::Vector3d::UnitZ());
  THROW_CHECK_GT(x_raw.norm(), 1e-6, "a device cannot look straight up or down");
  const Eigen::Vector3d x = x_raw.normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_device;
  world_from_device.col(0) = x;
  world_from_device.col(1) = y;
  world_from_device.col(2) = z;
  return Rigid3d(Eigen::Quaterniond(world_from_device), position_mm);
}

std::vector<Rigid3d> DevicePoses(const RigOptions& rig) {
  if (rig.placement == PlacementPreset::kExplicit) return rig.world_from_device_depth;
  const int n = rig.num_devices;
  std::vector<double> azimuths_deg(n);
  switch (rig.placement) {
    case PlacementPreset::kRing:
      for (int i = 0; i < n; ++i) azimuths_deg[i] = 360.0 * i / n;
      break;
    case PlacementPreset::kArc:
      for (int i = 0; i < n; ++i) {
        azimuths_deg[i] = n == 1 ? 0.0 : -0.5 * rig.arc_deg + rig.arc_deg * i / (n - 1);
      }
      break;
    case PlacementPreset::kFacingPairs: {
      const int pairs = (n + 1) / 2;
      for (int i = 0; i < n; ++i) azimuths_deg[i] = 180.0 * (i / 2) / pairs + (i % 2 == 1 ? 180.0 : 0.0);
      break;
    }
    case PlacementPreset::kExplicit:
      break;
  }
  const Eigen::Vector3d target(rig.center_mm.x(), rig.center_mm.y(), rig.look_at_height_mm);
  std::vector<Rigid3d> poses;
  poses.reserve(n);
  for (double azimuth_deg : azimuths_deg) {
    const double a = azimuth_deg * kDegToRad;
    const Eigen::Vector3d position(rig.center_mm.x() + rig.radius_mm * std::cos(a),
                                   rig.center_mm.y() + rig.radius_mm * std::sin(a),
                                   rig.height_mm);
    poses.push_back(LookAtPose(position, target));
  }
  return poses;
}

std::vector<SimulatedDevice> BuildRig(const RigOptions& rig, std::uint64_t seed) {
  rig.Check();
  const std::vector<Rigid3d> poses = DevicePoses(rig);
  std::vector<SimulatedDevice> devices(rig.num_devices);
  for (int i = 0; i < rig.num_devices; ++i) {
    SimulatedDevice& d = devices[i];
    DeviceInfo& info = d.info;
    info.serial = SimulatedSerial(i);
    info.role = i == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate;
    info.subordinate_delay_off_master_us = i == 0 ? 0 : rig.subordinate_delay_step_us * i;
    info.depth_delay_off_color_us =
        i == 0 ? rig.master_depth_delay_off_color_us : rig.subordinate_depth_delay_off_color_us;
    info.depth_mode = rig.depth_mode;
    info.color_resolution = rig.color_resolution;
    info.fps = rig.fps;
    info.calibration = DeviceCalibration(i, rig.calibration_perturbation, seed);
    info.source = "simulator";
    d.world_from_device_depth = poses[i];
    d.depth_intrinsics = info.calibration->DepthIntrinsics(rig.depth_mode);
    d.depth_range = DepthModeRange(rig.depth_mode);
    d.capture_delay_us = info.subordinate_delay_off_master_us + info.depth_delay_off_color_us;
    d.clock_offset_us = rig.clock_offset_us.empty() ? 0 : rig.clock_offset_us[i];
    d.clock_drift_ppm = rig.clock_drift_ppm.empty() ? 0.0 : rig.clock_drift_ppm[i];
  }
  return devices;
}

}  // namespace kinmocap
