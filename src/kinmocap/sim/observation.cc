#include "kinmocap/sim/observation.h"

#include "kinmocap/util/check.h"

#include <cmath>

namespace kinmocap {

void SimulatorNoiseOptions::Check() const {
  THROW_CHECK_GE(bone_scale_range, 0.0, "noise bone_scale_range");
  THROW_CHECK_LE(bone_scale_range, 0.2, "noise bone_scale_range");
  THROW_CHECK_GE(bone_scale_noise_std, 0.0, "noise bone_scale_noise_std");
  THROW_CHECK_LE(bone_scale_noise_std, 0.2, "noise bone_scale_noise_std");
  THROW_CHECK_GT(bone_scale_correlation_time_s, 0.0, "noise bone_scale_correlation_time_s");
  THROW_CHECK_LE(bone_scale_correlation_time_s, 60.0, "noise bone_scale_correlation_time_s");
  THROW_CHECK_GE(bone_direction_bias_std_deg, 0.0, "noise bone_direction_bias_std_deg");
  THROW_CHECK_LE(bone_direction_bias_std_deg, 30.0, "noise bone_direction_bias_std_deg");
  THROW_CHECK_GE(trunk_direction_factor, 0.0, "noise trunk_direction_factor");
  THROW_CHECK_LE(trunk_direction_factor, 1.0, "noise trunk_direction_factor");
  THROW_CHECK_GE(bone_direction_noise_std_deg, 0.0, "noise bone_direction_noise_std_deg");
  THROW_CHECK_LE(bone_direction_noise_std_deg, 30.0, "noise bone_direction_noise_std_deg");
  THROW_CHECK_GT(bone_direction_correlation_time_s, 0.0, "noise bone_direction_correlation_time_s");
  THROW_CHECK_LE(bone_direction_correlation_time_s, 10.0, "noise bone_direction_correlation_time_s");
  THROW_CHECK_GE(body_noise_fraction, 0.0, "noise body_noise_fraction");
  THROW_CHECK_LE(body_noise_fraction, 1.0, "noise body_noise_fraction");
  THROW_CHECK_GE(surface_bias_spread_mm, 0.0, "noise surface_bias_spread_mm");
  THROW_CHECK_LE(surface_bias_spread_mm, 100.0, "noise surface_bias_spread_mm");
  THROW_CHECK_GE(base_std_mm, 0.0, "noise base_std_mm");
  THROW_CHECK_LE(base_std_mm, 200.0, "noise base_std_mm");
  THROW_CHECK_GE(std_per_m_mm, 0.0, "noise std_per_m_mm");
  THROW_CHECK_LE(std_per_m_mm, 100.0, "noise std_per_m_mm");
  THROW_CHECK_GE(axial_std_factor, 0.0, "noise axial_std_factor");
  THROW_CHECK_LE(axial_std_factor, 10.0, "noise axial_std_factor");
  THROW_CHECK_GT(correlation_time_s, 0.0, "noise correlation_time_s");
  THROW_CHECK_LE(correlation_time_s, 10.0, "noise correlation_time_s");
  THROW_CHECK_GE(surface_bias_mm, -100.0, "noise surface_bias_mm");
  THROW_CHECK_LE(surface_bias_mm, 100.0, "noise surface_bias_mm");
  THROW_CHECK_GE(systematic_depth_offset_mm, 0.0, "noise systematic_depth_offset_mm");
  THROW_CHECK_LE(systematic_depth_offset_mm, 100.0, "noise systematic_depth_offset_mm");
  THROW_CHECK_GE(systematic_depth_scale, 0.0, "noise systematic_depth_scale");
  THROW_CHECK_LE(systematic_depth_scale, 0.05, "noise systematic_depth_scale");
  THROW_CHECK_GE(per_joint_bias_std_mm, 0.0, "noise per_joint_bias_std_mm");
  THROW_CHECK_LE(per_joint_bias_std_mm, 100.0, "noise per_joint_bias_std_mm");
  THROW_CHECK_GE(occluded_std_mm, 0.0, "noise occluded_std_mm");
  THROW_CHECK_LE(occluded_std_mm, 500.0, "noise occluded_std_mm");
  THROW_CHECK_GT(occluded_correlation_time_s, 0.0, "noise occluded_correlation_time_s");
  THROW_CHECK_LE(occluded_correlation_time_s, 10.0, "noise occluded_correlation_time_s");
  THROW_CHECK_GE(occluded_bias_mm, 0.0, "noise occluded_bias_mm");
  THROW_CHECK_LE(occluded_bias_mm, 500.0, "noise occluded_bias_mm");
  THROW_CHECK_GT(occlusion_blend_time_s, 0.0, "noise occlusion_blend_time_s");
  THROW_CHECK_LE(occlusion_blend_time_s, 10.0, "noise occlusion_blend_time_s");
  THROW_CHECK_GE(out_of_view_error_factor, 0.0, "noise out_of_view_error_factor");
  THROW_CHECK_LE(out_of_view_error_factor, 20.0, "noise out_of_view_error_factor");
  THROW_CHECK_GE(strong_light_extra_std_mm, 0.0, "noise strong_light_extra_std_mm");
  THROW_CHECK_LE(strong_light_extra_std_mm, 500.0, "noise strong_light_extra_std_mm");
}

bool SimulatorNoiseOptions::HasSkeletonErrors() const {
  return bone_scale_range > 0.0 || bone_scale_noise_std > 0.0 || bone_direction_bias_std_deg > 0.0 ||
         bone_direction_noise_std_deg > 0.0;
}

SimulatorNoiseOptions SystematicTrackerNoise() {
  SimulatorNoiseOptions n;
  n.bone_scale_range = 0.02;
  n.bone_scale_noise_std = 0.02;
  n.bone_scale_correlation_time_s = 1.0;
  n.bone_direction_bias_std_deg = 6.5;
  n.trunk_direction_factor = 0.3;
  n.bone_direction_noise_std_deg = 2.0;
  n.bone_direction_correlation_time_s = 0.3;
  n.base_std_mm = 1.5;
  n.std_per_m_mm = 1.0;
  n.body_noise_fraction = 0.85;
  n.surface_bias_mm = 20.0;
  n.surface_bias_spread_mm = 15.0;
  n.per_joint_bias_std_mm = 2.0;
  return n;
}

void OccluderOptions::Check(int num_devices) const {
  THROW_CHECK_GE(device, 0, "occluder device index");
  THROW_CHECK_LT(device, num_devices, "occluder device index");
  THROW_CHECK_GE(start_s, 0.0, "occluder start_s");
  THROW_CHECK_GT(end_s, start_s, "occluder end_s must be after start_s");
  THROW_CHECK(center_in_device_mm.allFinite(), "occluder centre must be finite");
  THROW_CHECK_GT(center_in_device_mm.z(), 0.0, "occluder must be in front of the device (z > 0)");
  THROW_CHECK_GT(width_mm, 0.0, "occluder width_mm");
  THROW_CHECK_GT(height_mm, 0.0, "occluder height_mm");
}

void StrongLightOptions::Check(int num_devices) const {
  THROW_CHECK_GE(device, 0, "strong-light device index");
  THROW_CHECK_LT(device, num_devices, "strong-light device index");
  THROW_CHECK_GE(start_s, 0.0, "strong-light start_s");
  THROW_CHECK_GT(end_s, start_s, "strong-light end_s must be after start_s");
}

void FrameDropOptions::Check() const {
  THROW_CHECK_GE(probability, 0.0, "frame drop probability");
  THROW_CHECK_LE(probability, 0.5, "frame drop probability");
}

void LeftRightSwapOptions::Check() const {
  THROW_CHECK_GE(enter_deg, 90.0, "swap enter_deg");
  THROW_CHECK_LE(enter_deg, 180.0, "swap enter_deg");
  THROW_CHECK_GE(exit_deg, 0.0, "swap exit_deg");
  THROW_CHECK_LE(exit_deg, enter_deg, "swap exit_deg must not exceed enter_deg");
}

void IdChangeOptions::Check() const { THROW_CHECK_GE(min_lost_frames, 1, "id change min_lost_frames"); }

void EffectsOptions::Check(int num_devices) const {
  for (const OccluderOptions& o : occluders) o.Check(num_devices);
  for (const StrongLightOptions& s : strong_light) s.Check(num_devices);
  frame_drops.Check();
  left_right_swap.Check();
  id_changes.Check();
  THROW_CHECK_GE(min_visible_joints, 1, "min_visible_joints");
  THROW_CHECK_LE(min_visible_joints, 32, "min_visible_joints");
}

}  // namespace kinmocap
