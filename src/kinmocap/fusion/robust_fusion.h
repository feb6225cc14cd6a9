// File: robust_fusion.h
// -----------------------------------------------------------------------------
// Robust multi-person fusion (issue 6 §1-3): per synchronized set,
//
//   1. Association. Every body goes into the master colour frame. Each person
//      track predicts its pose at the set's timestamp (its last fused pose moved
//      by a constant-velocity estimate of its joint centroid, capped at
//      max_prediction_s). For every device, bodies are assigned to tracks by the
//      Hungarian method (fusion/assignment.h; Kuhn 1955) on a mirror-invariant
//      skeleton distance: the mean distance over the joints >= min_confidence in
//      both, min over the body as given and its MirrorSwapBody. Pairs above the
//      gate (association_gate_mm, growing with the time since the track was last
//      seen) are never assigned, and one device gives at most one body to one
//      person. The device's tracker id is only a hint: a body that carries the
//      id the track last had on that device costs id_hint_bonus_mm less.
//      Bodies left over are grouped across devices (again gated Hungarian, in
//      session order) into new people with new global ids (1, 2, ...; never
//      reused). A track not seen for max_lost_s is dropped. Two tracks fused in
//      the same set from disjoint devices whose skeletons lie within
//      duplicate_merge_mm are one person: the younger merges into the older.
//   2. Flip detection. A tracker's skeleton (correct or mirrored) always claims
//      to face its own camera, so a device that sees a person's back reports
//      the left/right-swapped skeleton (docs/azure-kinect.md P12, §5.5), possibly
//      with a face turned towards that camera. Such a skeleton is a consistent
//      person facing the other way, and all devices mirrored at once fits the
//      data as well as the truth; so the choice rests on agreement between
//      devices and on continuity over time. Per person and set, every labelling
//      s (s_d = 1: undo device d's swap) of the n devices that see the person is
//      scored (exhaustively for n <= 10, else by iterated per-device updates),
//      in mm:
//        sum over device pairs of the mean distance of their labelled lateral
//          joints (pairs agree only when both labellings are right, or both are
//          wrong),
//        + previous_facing_weight_mm * (1 - cos(F_d, F_prev)) / 2 per device,
//          F_d the facing of d's labelled torso (left-right axis x spine) and
//          F_prev the track's last fused facing (continuity: a person turns a
//          few degrees per frame, a wrong global labelling by 180 degrees),
//        + facing_weight_mm * w_d * (1 - cos(F_d, N)) / 2, N the head direction
//          (ear/eye midpoint -> nose, labelling-invariant; weak, since the face
//          of a mirrored skeleton may be faked too; w_d lower for LOW faces),
//        + undo_prior_mm per undone device (breaks the all-mirrored symmetry
//          towards fewer back views when a track starts),
//        + flip_hysteresis_mm for every device whose choice changes.
//      A device that sees only the person's back for the whole take is decided
//      against the other devices (its pairwise terms), not its own history.
//      The face joints of an undone device are dropped (NONE): it sees the back
//      of the head. Limitation: a track that starts while most of its devices
//      see the back starts mirrored and continuity keeps it so.
//   3. Weighted fusion per joint in information form (sum of inverse
//      covariances). Device d's joint gets an anisotropic covariance
//        Sigma_d = s_lat^2 (I - r r^T) + s_ax^2 r r^T
//      with r the unit viewing ray from d's depth-camera centre (translation of
//      master_color_from_device_depth), s_lat = k * (lateral_base_mm +
//      lateral_per_m_mm * distance_m), s_ax = sqrt((axial_factor s_lat)^2 +
//      (systematic_depth_offset_mm + systematic_depth_scale * distance)^2), and
//      k the product of the confidence factor (LOW = predicted joints), the
//      viewing-angle factor 1 + view_angle_factor (1 - cos(facing angle)) / 2
//      (0 deg = the person faces the camera, 180 = its back) and the
//      operating-range factor 1 + outside_mm / range_softness_mm for joints
//      outside the depth mode's range. Defaults follow the Azure Kinect
//      figures (random depth error <= 17 mm std, systematic < 11 mm + 0.1 % of
//      distance; docs/accuracy-anchors.md §1.1; body-tracking error several cm
//      beyond that, §1.2). Outliers: while >= 3 estimates remain, among those
//      farther than outlier_min_distance_mm from the consensus of all (a cheap
//      pre-test) and from the consensus of the others, the one with the largest
//      leave-one-out Mahalanobis distance (covariance Sigma_rest + Sigma_d) is
//      rejected when that exceeds outlier_mahalanobis; with two,
//      the one farther from the track's prediction (else the less certain) is
//      rejected when they disagree by the same test. Output per joint: fused
//      position, confidence = the highest contributing level, sigma_mm =
//      sqrt(trace(Sigma_fused) / 3) (the RMS 1-sigma over the three axes),
//      contributing_devices, rejected_devices, orientation = the
//      information-weighted mean of the sign-aligned quaternions; predicted is
//      always false (no gap filling or temporal filtering here: filter/ does).
//   4. Skeleton. Per person, the bone lengths are the medians of the last
//      bones.window_frames fused samples, and every fused body is moved onto them
//      by the sigma-weighted projection of fusion/bone_length.h (BoneLengthKeeper;
//      causal): joint-by-joint fusion mixes devices whose skeletons disagree by a
//      steady few degrees per bone, which step 3 turns into bone-length noise.
//      Measured in bench-accuracy (docs/results.md).
//
// Example:
//   std::vector<DeviceGeometry> devices;
//   for (const Rigid3d& t : MasterColorFromDeviceDepth(rig)) devices.push_back({t,
//   DepthMode::kNfovUnbinned}); RobustFuser fuser(devices); for (const SyncedSet& set : sets) {
//     const FusedFrame fused = fuser.Fuse(FramesOfSet(set, streams), set.timestamp);
//   }
//   std::cout << fuser.stats().num_people_created << " people\n";
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/fusion/bone_length.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/skeleton/body.h"
#include "kinmocap/skeleton/rigid.h"

#include <array>
#include <chrono>
#include <cstdint>
#include <vector>

namespace kinmocap {

// One device of the session (session order, 0 = master).
struct DeviceGeometry {
  Rigid3d master_color_from_device_depth;  // extrinsics (fusion/paper_fusion.h MasterColorFromDeviceDepth)
  DepthMode depth_mode = DepthMode::kNfovUnbinned;  // gives the operating range (camera/calibration.h)
};

struct RobustFusionOptions {
  // Lowest confidence a device's joint needs to be used (association, flips, fusion). LOW..HIGH.
  Confidence min_confidence = Confidence::kLow;

  // --- Association ---
  // Gate on the mirror-invariant mean joint distance between a body and a track's prediction (or
  // between two bodies when grouping new people), mm. (0, 5000].
  double association_gate_mm = 300.0;
  // The gate grows by this much per second since the track was last seen, mm/s. [0, 5000].
  double gate_growth_mm_per_s = 500.0;
  // Fewest joints >= min_confidence in both skeletons for a pair to be compared. [1, 32].
  int min_common_joints = 4;
  // Cost bonus for a body that carries the tracker id the track last had on that device, mm. [0, 1000].
  double id_hint_bonus_mm = 20.0;
  // A track not seen by any device for longer than this is dropped, s. [0, 60].
  double max_lost_s = 1.0;
  // Longest extrapolation of the constant-velocity prediction, s. [0, 10].
  double max_prediction_s = 0.3;
  // Smoothing of the centroid velocity estimate: weight of the newest measurement. (0, 1].
  double velocity_smoothing = 0.5;
  // Two tracks fused from disjoint devices in one set closer than this (mirror-invariant mean joint
  // distance) are merged, mm. [0, 2000]; 0 disables merging.
  double duplicate_merge_mm = 120.0;

  // --- Flip detection ---
  // Weight of the head-direction (nose) cue per device, mm. [0, 5000]. Weak on purpose: a tracker
  // that believes a person faces it may put the face on its side of the head (the face is faked
  // with the rest), so the cue mostly breaks ties when a track has no recent facing.
  double facing_weight_mm = 50.0;
  // Weight of the face joints' evidence from LOW (hidden) face joints relative to MEDIUM ones. [0, 1].
  double low_face_weight = 0.2;
  // Weight of agreement with the track's previous fused facing per device, mm. [0, 5000]. Strong: a
  // person's facing turns a few degrees per frame, while a wrong global labelling flips it by 180°.
  double previous_facing_weight_mm = 400.0;
  // Cost of undoing one device's labelling, mm. [0, 1000]. Breaks the one symmetry nothing else can
  // (every device's labelling undone at once gives an equally consistent skeleton facing the other
  // way) in favour of fewer devices seeing the back, as on a ring around the capture area, when a
  // track starts or has no recent facing; far below the cross-device disagreement of a wrongly
  // labelled device (hundreds of mm).
  double undo_prior_mm = 20.0;
  // The previous facing counts only if the track was fused within this time, s. [0, 10].
  double previous_facing_max_age_s = 0.5;
  // Cost of changing a device's swap decision from the previous set (hysteresis), mm. [0, 5000].
  double flip_hysteresis_mm = 40.0;

  // --- Weighted fusion ---
  // Lateral (across the viewing ray) 1-sigma of a MEDIUM joint = base + per_m * distance (m), mm.
  double lateral_base_mm = 10.0;  // (0, 500]
  double lateral_per_m_mm = 4.0;  // [0, 500]
  // Along-ray sigma = sqrt((axial_factor * lateral)^2 + (offset + scale * distance)^2): time-of-flight
  // depth error on top of the lateral error (systematic < 11 mm + 0.1 % of distance, MS spec).
  double axial_factor = 1.5;                 // [1, 10]
  double systematic_depth_offset_mm = 11.0;  // [0, 200]
  double systematic_depth_scale = 0.001;     // [0, 0.1]
  // Sigma multiplier of LOW (predicted, occluded) joints; MEDIUM and HIGH use 1. [1, 100].
  double low_sigma_factor = 3.0;
  // Sigma multiplier from the viewing angle: 1 + this * (1 - cos(facing angle)) / 2, i.e. a back view
  // counts 1 + this times the sigma of a front view. No published figure exists; the default is a
  // mild assumption (the simulator does not degrade side or back views, where larger values cost
  // accuracy). [0, 10].
  double view_angle_factor = 0.25;
  // Outside the depth mode's operating range the sigma grows by 1 + outside_mm / this, mm. (0, 1e5].
  double range_softness_mm = 250.0;
  // Outlier test: leave-one-out Mahalanobis distance (sigmas) above which an estimate is rejected.
  // (0, 100].
  double outlier_mahalanobis = 4.0;
  // ... and only if it is also farther than this from the consensus of all and of the others, mm.
  // [0, 5000].
  double outlier_min_distance_mm = 80.0;

  // --- Skeleton ---
  // Each person's bone lengths held over the stream (step 4); enabled = false leaves the fused joints
  // as step 3 gives them.
  BoneLengthOptions bones = DefaultFusionBoneLengthOptions();

  static BoneLengthOptions DefaultFusionBoneLengthOptions();
  void Check() const;
};

// Running counts over the whole session (every Fuse call).
struct RobustFusionStats {
  std::int64_t num_sets = 0;               // sets fused
  std::int64_t num_sets_without_body = 0;  // sets with no output body
  std::int64_t num_output_bodies = 0;      // fused bodies output (person x set)
  std::int64_t num_people_created = 0;     // global ids issued
  std::int64_t num_people_dropped = 0;     // tracks dropped after max_lost_s
  std::int64_t num_duplicate_merges = 0;   // tracks merged into an older one (duplicates)
  // Bodies assigned to a track whose last tracker id on that device differed (tracker id changes
  // absorbed).
  std::int64_t num_id_hint_changes = 0;
  // Flip choices (person x set) whose best and second-best labelling cost differ by < 10 mm.
  std::int64_t num_flip_combinations_ambiguous = 0;
  // Output joints per fused confidence level (index = Confidence value).
  std::array<std::int64_t, kNumConfidenceLevels> num_joints_by_confidence{};
  // Per device (session order):
  std::vector<std::int64_t> num_sets_present;       // device had a frame in the set
  std::vector<std::int64_t> num_bodies;             // bodies reported with >= min_common_joints usable joints
  std::vector<std::int64_t> num_bodies_new_person;  // of those, bodies that started a new person
  std::vector<std::int64_t> num_swapped;            // bodies whose left/right labelling was undone
  std::vector<std::int64_t> num_swap_changes;       // times the device's swap decision changed for a person
  std::vector<std::int64_t> num_joints_contributed;  // joints used in a fused output joint
  std::vector<std::int64_t> num_joints_rejected;     // joints rejected as outliers
};

// What the last Fuse call did, per output body (same order as FusedFrame::bodies); for diagnostics
// and tests.
struct RobustFusionBodyReport {
  std::uint32_t person_id = 0;
  std::vector<int> body_index;  // per device: index into frames[d]->bodies, -1 when none was assigned
  std::vector<bool> swapped;    // per device: the body's labelling was undone (MirrorSwapBody)
  // Fused facing direction (unit, master colour frame), 0 if unknown.
  Eigen::Vector3f facing = Eigen::Vector3f::Zero();
};

namespace internal {

// One person track: its last fused pose and what the flip and association steps remember.
struct PersonTrack {
  std::uint32_t person_id = 0;
  std::chrono::microseconds created{0};
  std::chrono::microseconds last_seen{0};  // last set the person was fused in
  // Last fused pose (master colour frame, mm); joints not fused since move on with the velocity.
  std::array<Eigen::Vector3f, kNumJoints> position_mm{};
  std::uint32_t known_mask = 0;                                 // bit j: position_mm[j] holds a value
  Eigen::Vector3f velocity_mm_per_s = Eigen::Vector3f::Zero();  // smoothed joint-centroid velocity
  bool has_velocity = false;
  Eigen::Vector3f facing = Eigen::Vector3f::Zero();  // last fused facing direction (unit), 0 if unknown
  std::vector<std::uint32_t> last_body_id;           // per device: tracker id last assigned (kInvalidBodyId)
  std::vector<std::int8_t> swap_state;               // per device: -1 unknown, 0 as given, 1 swapped
};

}  // namespace internal

class RobustFuser {
 public:
  // devices: one per device of the session (at most kMaxDevices). Throws std::invalid_argument for
  // no devices, too many, or invalid options.
  explicit RobustFuser(std::vector<DeviceGeometry> devices, RobustFusionOptions options = {});

  // One synchronized set: frames[d] = device d's frame or nullptr (frames.size() == number of
  // devices, else std::invalid_argument). timestamp: the set's time (master clock); sets must come
  // in non-decreasing time (an earlier one throws). Returns one FusedBody per person seen in the
  // set, person_id = its stable global id (1, 2, ...), in ascending id order, joints in the master
  // colour frame in the true left/right labelling.
  FusedFrame Fuse(const std::vector<const BodyFrame*>& frames, std::chrono::microseconds timestamp);

  const RobustFusionStats& stats() const { return stats_; }
  // Bone-length variation of the fused bodies before and after step 4.
  BoneLengthSummary bone_lengths() const { return bones_.Summary(); }
  const std::vector<RobustFusionBodyReport>& last_report() const { return last_report_; }
  const RobustFusionOptions& options() const { return options_; }
  int num_devices() const { return static_cast<int>(devices_.size()); }

 private:
  std::vector<DeviceGeometry> devices_;
  RobustFusionOptions options_;
  std::vector<Eigen::Vector3f> camera_centers_;  // per device, master colour frame, mm
  std::vector<internal::PersonTrack> tracks_;
  std::uint32_t next_person_id_ = 1;
  std::chrono::microseconds last_timestamp_{0};
  bool has_timestamp_ = false;
  RobustFusionStats stats_;
  std::vector<RobustFusionBodyReport> last_report_;
  BoneLengthKeeper bones_;
};

}  // namespace kinmocap
