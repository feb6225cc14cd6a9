// File: world_frame.h
// -----------------------------------------------------------------------------
// The world frame of a rig: the floor, "up", an origin on the floor and a forward direction, as one
// rigid transform world_from_master_color (the master colour frame is the frame fused data is in).
// Algorithms only: plain vectors in, no files (io/calibration_file.h stores the result in the rig
// calibration, pipeline/session.h feeds it the foot joints of a calibration take).
//
// Method:
//   1. Up hint. Gravity when given (the accelerometer's reading averaged while the device is still,
//      EstimateGravityFromImu below: at rest an accelerometer measures the reaction to gravity, i.e.
//      +9.81 m/s² pointing UP), else the master colour camera's -Y axis (cameras mounted upright).
//   2. Foot contacts. The foot joints (options.joints, default both ANKLEs and FOOTs) are grouped per
//      track (device or person) and joint, smoothed by a centred moving average of smoothing_s (the
//      tracker's frame-to-frame noise would otherwise pull the low percentile below the floor), and cut
//      into windows of contact_window_s; in each window the samples at or below the contact_percentile of
//      the heights along the current up estimate are contacts (the foot on the floor during stance; the
//      swing foot is higher). Joints below min_confidence are left out (inputs without confidences use
//      all samples).
//   3. Robust plane fit. Each contact is moved down along the normal by its joint's height above the
//      floor on contact (ankle_height_mm / foot_height_mm); a plane n·x = d_t is fitted to them by
//      iteratively reweighted least squares (weighted PCA) with Huber weights at inlier_threshold_mm
//      (Huber 1964; Holland & Welsch 1977): contacts farther than the threshold from the plane weigh
//      threshold / residual. Every track has its own offset d_t: a device whose skeleton stands a few
//      millimetres high (k4abt's per-device bone-length and direction errors) and that sees the feet only
//      on part of the floor would otherwise tilt the plane; the floor is the contact-weighted mean of the
//      d_t. Steps 2-3 repeat with the new normal (contact_iterations). With gravity (up_source kAuto or
//      kGravity) the normal is gravity and only the offsets are fitted; the floor's own normal is still
//      fitted, when the contacts span the floor (min_floor_extent_mm in both horizontal directions), for
//      the gravity/floor angle diagnostic. The normal points to the side of the devices.
//   4. Origin: the mean of the device positions projected on the floor (kRigCentre) or the first
//      frames' pelvis projected on the floor (kPelvis). Forward: the horizontal direction from the
//      origin toward the master camera (for one device, or the origin below the master: the master's
//      optical axis projected on the floor, reversed — toward the camera).
//   5. Axes: up_axis kZ: +Z up, +X forward, +Y left (= up × forward; biomechanics, Z up); kY: +Y up,
//      +Z forward, +X = up × forward (animation, Y up: a person facing the master has +X on the left).
//
// Foot-joint height above the floor on contact. The simulator's body model (sim/body_model.cc, stature
// 1750 mm, scaled with stature) puts ANKLE_* 80 mm and FOOT_* (on the toes, 40 mm below the ankle) 40 mm
// above the floor at rest; its walk lowers the stance leg (the pelvis drops 13-37 mm, the hip flexes), so
// the 25th percentile of the true heights per 2 s window of its calibration walk is ankle 74.8 mm, foot
// 34.8 mm: the defaults below (tests/calib/world_frame_test.cc measures them). The real k4abt values are
// unknown (no take with k4abt and a known floor at hand): a real take's floor height is uncertain by the
// difference, likely a few centimetres; the up direction is not affected (a constant offset moves the
// plane, not its normal).
//
// Accuracy (simulator, 20 seeds, 30 s walks, true extrinsics; docs/calibration.md "World frame"): floor
// height within 7 mm and up within 0.2 degrees with the default error model; with the systematic
// (skeleton-model) one the per-device leg-length errors (±2 %) move the feet, up to 15 mm and 0.7 degrees.
//
// Limits: the floor normal needs contacts spread over the floor (a walk, not standing on one spot); a
// take whose feet are never seen (or never confident) gives kFailedPrecondition; a floor that is not
// flat, or feet on stairs or a platform, bend the plane (the Huber weights limit, not remove, that).
//
// Example:
//   WorldFrameInput input;
//   input.device_positions_mm = {rig.MasterColorFromDeviceDepth(0).translation_mm, ...};
//   input.feet.push_back({time_s, JointId::kAnkleLeft, position_in_master_color_mm, Confidence::kMedium, 0});
//   KINMOCAP_ASSIGN_OR_RETURN(WorldFrameResult world, EstimateWorldFrame(input, WorldFrameOptions{}));
//   const Eigen::Vector3d p_world_mm = world.world_from_master_color * p_master_color_mm;
#pragma once

#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/skeleton/joints.h"
#include "kinmocap/skeleton/rigid.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

enum class UpSource {
  kAuto,     // gravity when given, else the floor
  kGravity,  // gravity (kInvalidArgument without it)
  kFloor,    // the floor plane's normal (gravity, when given, only for the diagnostic)
};
enum class WorldOrigin {
  kRigCentre,  // below the mean of the device positions
  kPelvis,     // below the first frames' pelvis (WorldFrameInput::pelvis_start_mm)
};
// "z" / "y", "auto" / "gravity" / "floor", "rig_centre" / "pelvis" and back; nullopt for another name.
std::string_view WorldUpAxisName(WorldUpAxis axis);
std::optional<WorldUpAxis> WorldUpAxisFromName(std::string_view name);
std::string_view UpSourceName(UpSource source);
std::string_view WorldOriginName(WorldOrigin origin);

struct WorldFrameOptions {
  WorldUpAxis up_axis = WorldUpAxis::kZ;
  UpSource up_source = UpSource::kAuto;
  WorldOrigin origin = WorldOrigin::kRigCentre;
  // Foot joints used for contacts: any of ANKLE_LEFT/RIGHT and FOOT_LEFT/RIGHT; non-empty.
  std::vector<JointId> joints = {
      JointId::kAnkleLeft, JointId::kAnkleRight, JointId::kFootLeft, JointId::kFootRight};
  // Lowest confidence a foot joint needs (inputs whose samples carry no confidence use all). NONE..HIGH.
  Confidence min_confidence = Confidence::kMedium;
  // Contact selection: per track and joint, windows of this length (s, (0, 600]) and the samples at or
  // below this percentile of the window's heights ((0, 100]). A window needs min_window_samples (>= 1).
  double contact_window_s = 2.0;
  // Centred moving average of each track's joint before the selection, s ([0, 10]; 0 = none).
  double smoothing_s = 0.3;
  double contact_percentile = 25.0;
  int min_window_samples = 5;
  // Contact selection and plane fit alternate this many times (>= 1).
  int contact_iterations = 4;
  // Huber threshold of the robust plane fit, mm ((0, 1000]); contacts within it are the inliers.
  double inlier_threshold_mm = 25.0;
  int irls_iterations = 20;  // >= 1
  // Height of the joint above the floor on contact, mm ([0, 300]); see the header comment.
  double ankle_height_mm = 75.0;
  double foot_height_mm = 35.0;
  // The floor's normal is fitted only when the inlier contacts spread at least this far (2-sigma extent,
  // mm, > 0) in both floor directions.
  double min_floor_extent_mm = 800.0;
  int min_contacts = 20;  // fewer inlier contacts: kFailedPrecondition (>= 3)

  void Check() const;
};

// One foot-joint observation in the master colour frame.
struct FootSample {
  double time_s = 0.0;
  JointId joint = JointId::kAnkleLeft;
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();  // master colour frame
  std::optional<Confidence> confidence;                   // nullopt: the source gives none
  int track = 0;                                          // device (or person): windows are per track
};

struct WorldFrameInput {
  std::vector<FootSample> feet;
  // Every device's position (its depth camera's origin) in the master colour frame, master first;
  // at least one. rig.MasterColorFromDeviceDepth(d).translation_mm.
  std::vector<Eigen::Vector3d> device_positions_mm;
  // The first frames' pelvis in the master colour frame (origin kPelvis).
  std::optional<Eigen::Vector3d> pelvis_start_mm;
  // "Up" measured by gravity in the master colour frame (the still accelerometer reading's direction,
  // mapped with the accelerometer's extrinsics); any length > 0.
  std::optional<Eigen::Vector3d> gravity_up;
};

struct WorldFrameResult {
  Rigid3d world_from_master_color;
  Eigen::Vector3d up_in_master_color = Eigen::Vector3d::Zero();  // unit
  double floor_offset_mm = 0.0;  // floor plane: up · x = floor_offset_mm (master colour frame)
  std::string up_source;         // "gravity" or "floor"
  std::string origin;            // "rig_centre" or "pelvis"
  int contacts = 0;              // contacts selected (last iteration)
  int inliers = 0;               // of them, within inlier_threshold_mm of the floor
  double floor_rms_mm = 0.0;     // RMS distance of the inliers from the floor plane
  // The fitted floor normal (unit), when the contacts span the floor; nullopt otherwise.
  std::optional<Eigen::Vector3d> floor_normal_in_master_color;
  // Angle between the floor normal and gravity, degrees, when both exist.
  std::optional<double> floor_gravity_angle_deg;
  double floor_extent_mm[2] = {0.0, 0.0};  // 2-sigma extent of the inliers in the floor's two directions
  std::vector<std::string> notes;          // e.g. "no confidences given: every foot sample used"

  // The RigCalibration's record of it.
  WorldFrame ToWorldFrame(WorldUpAxis up_axis) const;
};

// Steps 1-5 above. kFailedPrecondition when no foot joint passes (feet never seen / never confident),
// fewer than min_contacts inliers, or (up from the floor) the contacts do not span the floor;
// kInvalidArgument for up_source kGravity without gravity, origin kPelvis without pelvis_start_mm, no
// device positions or non-finite input. Throws std::invalid_argument when options fail Check().
StatusOr<WorldFrameResult> EstimateWorldFrame(const WorldFrameInput& input, const WorldFrameOptions& options);

// The world frame from up (unit, master colour), the floor offset (up · x = floor_offset_mm), the origin
// (projected on the floor here) and the master's position and optical axis (forward as step 4).
Rigid3d WorldFromMasterColor(const Eigen::Vector3d& up,
                             double floor_offset_mm,
                             const Eigen::Vector3d& origin_mm,
                             const Eigen::Vector3d& master_position_mm,
                             WorldUpAxis up_axis);

// --- Gravity from the IMU -------------------------------------------------------------------------

// One IMU sample in the accelerometer's / gyroscope's own axes (io/mkv_reader.h ImuSample, as numbers).
struct ImuReading {
  double time_s = 0.0;
  Eigen::Vector3d accel_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();
};

struct GravityOptions {
  // Still periods: windows of window_s ((0, 60]) whose gyro magnitude stays below max_gyro_radps
  // ((0, 10]) and whose accelerometer std per axis is below max_accel_std_mps2 ((0, 10]).
  double window_s = 0.5;
  double max_gyro_radps = 0.05;
  double max_accel_std_mps2 = 0.1;
  int min_window_samples = 3;  // >= 1
  // The mean still reading must be within these bounds (m/s², 0 < min < max).
  double min_magnitude_mps2 = 9.0;
  double max_magnitude_mps2 = 10.6;

  void Check() const;
};

struct GravityEstimate {
  Eigen::Vector3d up_in_accelerometer = Eigen::Vector3d::UnitZ();  // unit: the mean still reading's direction
  double magnitude_mps2 = 0.0;                                     // its length
  int samples_used = 0;
  int windows_used = 0;
  int windows_rejected = 0;  // not still
};

// Mean accelerometer reading over the still windows (windows from the first sample's time). It points UP:
// at rest the accelerometer measures the reaction to gravity. kFailedPrecondition without a still
// window or with a magnitude outside the bounds.
StatusOr<GravityEstimate> EstimateGravityFromImu(const std::vector<ImuReading>& samples,
                                                 const GravityOptions& options);

}  // namespace kinmocap
