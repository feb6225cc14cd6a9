// File: observation.h
// -----------------------------------------------------------------------------
// The observation model: how a simulated Azure Kinect body tracker (k4abt)
// turns the true skeleton into what it reports. Every effect can be switched
// off; docs/simulator.md §4 gives each number and its source or marks it an
// assumption. Summary:
//   - confidence: NONE outside the depth FOV (projection with the device's
//     intrinsics onto the depth image) or the mode's range; LOW for joints
//     hidden by a body (capsule ray test) or a scene occluder panel; MEDIUM
//     otherwise; never HIGH (the SDK emits at most MEDIUM, docs/azure-kinect.md §5.2);
//   - skeleton-model errors: per device and person a scale of all bone lengths
//     and, per bone, a constant and a slowly varying rotation of its direction,
//     carried down the kinematic tree (errors correlated along a limb, bone
//     lengths steady per device, as k4abt's; calibrated against real two-device
//     takes, docs/simulator.md §4.5);
//   - noise: Ornstein-Uhlenbeck (first-order Gauss-Markov) processes, lateral
//     and along the viewing ray, std growing linearly with distance, mostly
//     shared by the body's joints; a bias along the ray drawn per device
//     (joints inferred from the visible surface, plus the device's systematic
//     depth error < 11 mm + 0.1 % of distance, docs/accuracy-anchors.md §1.1)
//     and a small per-joint constant bias;
//   - occluded ("predicted") joints: larger, biased, slower error, blended in
//     and out smoothly;
//   - strong light: extra noise for a time window on one device;
//   - left/right swap of the whole skeleton when facing away (hysteresis);
//   - tracker body ids that change after a loss; random frame drops.
//
// Example:
//   SimulatorOptions options = DefaultPreset();
//   options.noise.enabled = false;              // exact positions, effects and confidences unchanged
//   options.effects.frame_drops.probability = 0.01;
#pragma once

#include <Eigen/Core>
#include <vector>

namespace kinmocap {

// The defaults are the independent-joint model (issue 3): independent per-joint noise and biases, one ray
// bias for every device, no skeleton-model errors. SystematicTrackerNoise() below is the model calibrated
// against real two-device k4abt takes (issue 13).
struct SimulatorNoiseOptions {
  bool enabled = true;  // false: reported positions are the truth (confidences and effects unchanged)

  // --- Skeleton-model errors (docs/simulator.md §4.5). The tracker fits a skeleton, so one device's
  // errors move whole limbs and keep that device's bone lengths: the reported skeleton is rebuilt down
  // the kinematic tree from the pelvis, child = parent + scale · R_bias · R_noise(t) · true bone.
  // Per device and person, all bone lengths scaled by 1 + uniform in ±bone_scale_range (fraction), times
  // 1 + an Ornstein-Uhlenbeck process of std bone_scale_noise_std and time constant
  // bone_scale_correlation_time_s (s): k4abt's bone lengths vary over a take, all together.
  // [0, 0.2], [0, 0.2], (0, 60].
  double bone_scale_range = 0.0;
  double bone_scale_noise_std = 0.0;
  double bone_scale_correlation_time_s = 1.0;
  // Per device, person and bone, a constant rotation of the bone's direction (device frame, random axis),
  // angle std in degrees: a systematic error that is carried down the limb. [0, 30].
  double bone_direction_bias_std_deg = 0.0;
  // The trunk's bones (pelvis to spine, chest, neck, clavicles, hips) get that std and the noise's below
  // times this factor: the fitted torso is stiffer than the limbs. [0, 1].
  double trunk_direction_factor = 0.3;
  // Per device, person and bone, a rotation noise (Ornstein-Uhlenbeck rotation vector), std in degrees
  // and time constant in seconds. [0, 30], (0, 10].
  double bone_direction_noise_std_deg = 0.0;
  double bone_direction_correlation_time_s = 0.3;

  // --- Position noise of every joint (Ornstein-Uhlenbeck), lateral (perpendicular to the viewing ray)
  // std = base_std_mm + std_per_m_mm · distance (m), mm. [0, 200].
  double base_std_mm = 3.0;
  double std_per_m_mm = 2.5;  // [0, 100]
  // Along-ray std = lateral std · this factor (time-of-flight depth error is along the ray). [0, 10].
  double axial_std_factor = 1.5;
  // Time constant of the Ornstein-Uhlenbeck noise (correlation exp(-dt/tau)), s. (0, 10].
  double correlation_time_s = 0.15;
  // Fraction of that noise's variance shared by all joints of a body (one process per device and person:
  // the whole fitted skeleton moves); the rest is independent per joint. [0, 1].
  double body_noise_fraction = 0.0;
  // Joints are estimated from the visible surface: bias along the ray TOWARDS the camera, mm, per device
  // uniform in surface_bias_mm ± surface_bias_spread_mm. [-100, 100] and [0, 100].
  double surface_bias_mm = 15.0;
  double surface_bias_spread_mm = 0.0;
  // Per-device systematic depth error along the ray: offset uniform in ±this (mm) plus a scale error
  // uniform in ±systematic_depth_scale (fraction of distance). MS spec: < 11 mm + 0.1 %.
  // [0, 100] and [0, 0.05].
  double systematic_depth_offset_mm = 11.0;
  double systematic_depth_scale = 0.001;
  // Per device and joint constant bias (tracker model error not carried by the limb), std per axis, mm.
  // [0, 100].
  double per_joint_bias_std_mm = 6.0;
  // Occluded (LOW, predicted) joints: extra isotropic OU error std (mm), its time constant (s), a
  // constant per device/joint bias of this magnitude (mm, random direction), blended in/out with
  // time constant occlusion_blend_time_s.
  double occluded_std_mm = 30.0;             // [0, 500]
  double occluded_correlation_time_s = 0.5;  // (0, 10]
  double occluded_bias_mm = 40.0;            // [0, 500]
  double occlusion_blend_time_s = 0.15;      // (0, 10]
  // Out-of-view (NONE) joints get the occluded error scaled by this factor. [0, 20].
  double out_of_view_error_factor = 2.0;
  // Strong light: extra lateral std (mm; added in quadrature, scaled by the axial factor along the
  // ray). [0, 500].
  double strong_light_extra_std_mm = 25.0;

  void Check() const;
  // Any skeleton-model error is on (else the reported skeleton is the true one plus per-joint errors).
  bool HasSkeletonErrors() const;
};

// The "systematic" error model (docs/simulator.md §4.5): k4abt's errors as real two-device takes show
// them, errors carried down the limbs, bone lengths steady per device, most noise shared by the body,
// ray bias 20 ± 15 mm per device. Calibrated so that a 2-device take of slow squats gives after
// calibration a median inter-device disagreement of 15-19 mm on the trunk, 40-55 mm on the hands and
// 56-67 mm on the feet, and a bone-length CV of 0.023-0.027 per device (real: 11-19, 41-67, up to 80
// mm; 0.026-0.034). `kinmocap bench-accuracy --error-model systematic`.
SimulatorNoiseOptions SystematicTrackerNoise();

// A flat rectangular panel in front of one device for a time window: joints whose line of sight from
// that device passes through it are occluded (LOW). The panel is perpendicular to the device's optical
// axis, given in the device's depth-camera frame.
struct OccluderOptions {
  int device = 1;        // device index
  double start_s = 0.0;  // simulation time window [start_s, end_s)
  double end_s = 1e9;
  // Panel centre in the device depth frame (+X right, +Y down, +Z forward), mm. z > 0.
  // Default: a waist-high panel 1 m in front hiding everything below the optical axis.
  Eigen::Vector3d center_in_device_mm = Eigen::Vector3d(0.0, 350.0, 1000.0);
  double width_mm = 1400.0;  // along device X, > 0
  double height_mm = 700.0;  // along device Y, > 0

  void Check(int num_devices) const;
};

struct StrongLightOptions {
  int device = 0;
  double start_s = 0.0;  // [start_s, end_s)
  double end_s = 1e9;

  void Check(int num_devices) const;
};

struct FrameDropOptions {
  bool enabled = true;
  // Independent probability that a device loses a capture (USB/host hiccup; assumption). [0, 0.5].
  double probability = 0.002;

  void Check() const;
};

struct LeftRightSwapOptions {
  bool enabled = true;
  // Facing angle = angle between the person's facing direction and the direction to the device
  // (0° = facing it, 180° = back to it). Swap starts above enter_deg, ends below exit_deg. [90, 180].
  double enter_deg = 130.0;
  double exit_deg = 110.0;  // [0, enter_deg]
  // A swapped skeleton also has its face turned to the camera, as a tracker that believes the person
  // faces it would report: nose, eyes and ears are reflected through the head's coronal plane (the
  // vertical plane through the ears' midpoint normal to the facing direction) before the relabelling.
  // false: a pure left/right relabelling (the face stays where it truly is).
  bool face_towards_camera = true;

  void Check() const;
};

struct IdChangeOptions {
  bool enabled = true;  // false: a person keeps its first id on a device even after losses
  // A person not tracked for at least this many consecutive captures gets a new id when found again. >= 1.
  int min_lost_frames = 1;

  void Check() const;
};

struct EffectsOptions {
  bool field_of_view = true;   // NONE outside the depth FOV / range (false: every joint in view)
  bool self_occlusion = true;  // LOW for joints hidden by bodies (capsule ray test)
  std::vector<OccluderOptions> occluders;
  std::vector<StrongLightOptions> strong_light;
  FrameDropOptions frame_drops;
  LeftRightSwapOptions left_right_swap;
  IdChangeOptions id_changes;
  // A body is reported only while its pelvis is in view and at least this many joints are MEDIUM. [1, 32].
  int min_visible_joints = 8;

  void Check(int num_devices) const;
};

}  // namespace kinmocap
