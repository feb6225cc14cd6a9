#include "kinmocap/fusion/robust_fusion.h"

#include "kinmocap/fusion/assignment.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <optional>
#include <utility>

namespace kinmocap {
namespace {

using Positions = std::array<Eigen::Vector3f, kNumJoints>;
using internal::PersonTrack;

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr int kMaxExhaustiveFlipDevices = 10;
constexpr double kAmbiguousFlipMm = 10.0;

struct JointTables {
  std::array<int, kNumJoints> mirror{};
  std::uint32_t lateral_mask = 0;  // joints with a distinct mirror partner
};

const JointTables& Tables() {
  static const JointTables tables = [] {
    JointTables t;
    for (int j = 0; j < kNumJoints; ++j) {
      t.mirror[j] = Index(JointMirror(JointFromIndex(j)));
      if (t.mirror[j] != j) t.lateral_mask |= 1u << j;
    }
    return t;
  }();
  return tables;
}

std::uint32_t MirrorMask(std::uint32_t mask) {
  const JointTables& t = Tables();
  std::uint32_t out = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    if ((mask >> j) & 1u) out |= 1u << t.mirror[j];
  }
  return out;
}

double SecondsBetween(std::chrono::microseconds later, std::chrono::microseconds earlier) {
  return 1e-6 * static_cast<double>((later - earlier).count());
}

// One device's body in the master colour frame.
struct Candidate {
  int device = 0;
  int body_index = 0;
  std::uint32_t body_id = kInvalidBodyId;
  Body body;                      // master colour frame, as reported
  Positions positions;            // body's joint positions
  std::uint32_t mask = 0;         // joints >= min_confidence
  std::uint32_t mirror_mask = 0;  // MirrorMask(mask)
};

// Mean distance over joints in both masks (a_j vs b_j), or vs the mirror partner (a_j vs b_m(j)) when
// `mirrored`; nullopt with fewer than min_common joints. `select` restricts the joints of a.
// mirror_mask_b = MirrorMask(mask_b) (precomputed by callers that compare often).
std::optional<double> MeanDistance(const Positions& a,
                                   std::uint32_t mask_a,
                                   const Positions& b,
                                   std::uint32_t mask_b,
                                   std::uint32_t mirror_mask_b,
                                   bool mirrored,
                                   int min_common,
                                   std::uint32_t select = 0xFFFFFFFFu) {
  const JointTables& t = Tables();
  const std::uint32_t common = mask_a & (mirrored ? mirror_mask_b : mask_b) & select;
  const int count = std::popcount(common);
  if (count < min_common || count == 0) return std::nullopt;
  double sum = 0.0;
  for (std::uint32_t bits = common; bits != 0; bits &= bits - 1) {
    const int j = std::countr_zero(bits);
    sum += (a[j] - b[mirrored ? t.mirror[j] : j]).norm();
  }
  return sum / count;
}

// min over the two labellings of b; nullopt when neither has enough common joints.
std::optional<double> MirrorInvariantDistance(const Positions& a,
                                              std::uint32_t mask_a,
                                              const Positions& b,
                                              std::uint32_t mask_b,
                                              std::uint32_t mirror_mask_b,
                                              int min_common) {
  const std::optional<double> straight = MeanDistance(a, mask_a, b, mask_b, mirror_mask_b, false, min_common);
  const std::optional<double> mirrored = MeanDistance(a, mask_a, b, mask_b, mirror_mask_b, true, min_common);
  if (!straight) return mirrored;
  if (!mirrored) return straight;
  return std::min(*straight, *mirrored);
}

Positions PositionsOf(const Body& body) {
  Positions p;
  for (int j = 0; j < kNumJoints; ++j) p[j] = body.joints[j].position_mm;
  return p;
}

std::uint32_t UsableMask(const Body& body, Confidence min_confidence) {
  std::uint32_t mask = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    if (body.joints[j].confidence >= min_confidence) mask |= 1u << j;
  }
  return mask;
}

bool Has(std::uint32_t mask, JointId j) { return (mask >> Index(j)) & 1u; }

// Torso axes of a skeleton: up (pelvis -> neck/chest) and facing = left-right axis x up, both unit, or
// nullopt when the joints are missing.
struct TorsoAxes {
  Eigen::Vector3f up;
  Eigen::Vector3f facing;
};

std::optional<TorsoAxes> TorsoOf(const Positions& p, std::uint32_t mask) {
  Eigen::Vector3f left_right = Eigen::Vector3f::Zero();
  int pairs = 0;
  const std::array<std::pair<JointId, JointId>, 3> lateral = {
      {{JointId::kShoulderLeft, JointId::kShoulderRight},
       {JointId::kHipLeft, JointId::kHipRight},
       {JointId::kClavicleLeft, JointId::kClavicleRight}}};
  for (const auto& [l, r] : lateral) {
    if (Has(mask, l) && Has(mask, r)) {
      left_right += p[Index(l)] - p[Index(r)];
      ++pairs;
    }
  }
  if (pairs == 0 || !Has(mask, JointId::kPelvis)) return std::nullopt;
  const JointId top = Has(mask, JointId::kNeck) ? JointId::kNeck : JointId::kSpineChest;
  if (!Has(mask, top)) return std::nullopt;
  Eigen::Vector3f up = p[Index(top)] - p[Index(JointId::kPelvis)];
  if (up.norm() < 1e-3f) return std::nullopt;
  up.normalize();
  Eigen::Vector3f facing = left_right.cross(up);
  facing -= facing.dot(up) * up;
  if (facing.norm() < 1e-3f) return std::nullopt;
  return TorsoAxes{up, facing.normalized()};
}

// Head direction (ear or eye midpoint -> nose), labelling-invariant, and its evidence weight (1 for
// MEDIUM+ face joints, low_face_weight when any is LOW); nullopt when missing.
std::optional<std::pair<Eigen::Vector3f, double>> HeadDirectionOf(const Body& body,
                                                                  std::uint32_t mask,
                                                                  double low_face_weight) {
  if (!Has(mask, JointId::kNose)) return std::nullopt;
  JointId a = JointId::kEarLeft;
  JointId b = JointId::kEarRight;
  if (!(Has(mask, a) && Has(mask, b))) {
    a = JointId::kEyeLeft;
    b = JointId::kEyeRight;
    if (!(Has(mask, a) && Has(mask, b))) return std::nullopt;
  }
  const Eigen::Vector3f mid = 0.5f * (body.joint(a).position_mm + body.joint(b).position_mm);
  const Eigen::Vector3f dir = body.joint(JointId::kNose).position_mm - mid;
  if (dir.norm() < 1e-3f) return std::nullopt;
  const Confidence lowest =
      std::min({body.joint(JointId::kNose).confidence, body.joint(a).confidence, body.joint(b).confidence});
  const double weight = lowest >= Confidence::kMedium ? 1.0 : low_face_weight;
  return std::make_pair(Eigen::Vector3f(dir.normalized()), weight);
}

double HalfOneMinusCos(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return 0.5 * (1.0 - static_cast<double>(a.dot(b)));
}

// The track's pose predicted at `timestamp`.
Positions PredictPose(const PersonTrack& track,
                      std::chrono::microseconds timestamp,
                      double max_prediction_s) {
  Positions p = track.position_mm;
  if (!track.has_velocity) return p;
  const double dt = std::clamp(SecondsBetween(timestamp, track.last_seen), 0.0, max_prediction_s);
  const Eigen::Vector3f shift = track.velocity_mm_per_s * static_cast<float>(dt);
  for (Eigen::Vector3f& x : p) x += shift;
  return p;
}

// Per joint estimate of one device, with its information matrix.
struct Estimate {
  int device = 0;
  Eigen::Vector3d position;
  Eigen::Matrix3d information;  // inverse covariance, 1/mm^2
  Eigen::Matrix3d covariance;   // mm^2
  Eigen::Vector3d weighted;     // information * position
  Confidence confidence = Confidence::kNone;
  Eigen::Quaternionf orientation;
};

// The cost terms of one person's labellings (robust_fusion.h, step 2), in mm, per member i (n of
// them) and labelling s (0 = as given, 1 = swapped).
struct LabellingCosts {
  int n = 0;
  std::vector<double> pair_same;             // [a * n + b], a < b: cost when both labellings are equal
  std::vector<double> pair_diff;             // ... when they differ
  std::vector<std::array<double, 2>> unary;  // [i][s]

  // The total cost of a labelling (bit i: member i swapped).
  double Total(std::uint32_t bits) const;
};

// The head direction over a person's members, labelling-invariant.
struct HeadCue {
  bool present = false;
  Eigen::Vector3f direction = Eigen::Vector3f::Zero();  // unit when present
  double scale = 0.0;                                   // min(1, summed evidence weight)
};

// Per member of a person: what its joints' covariances depend on besides the joint itself.
struct MemberView {
  double view_factor = 1.0;      // 1 + view_angle_factor (1 - cos(facing angle)) / 2; 1 if unknown
  Eigen::Vector3d optical_axis;  // the depth camera's viewing axis, master colour frame
  DepthRange range;              // the depth mode's operating range
};

// Which estimates of a joint are still in (1) or rejected as outliers (0).
using ActiveEstimates = std::array<char, kMaxDevices>;

// The information-weighted consensus of a joint's estimates.
struct Consensus {
  Eigen::Matrix3d covariance;  // inverse of the summed information, mm^2
  Eigen::Vector3d position;    // mm
};

}  // namespace

BoneLengthOptions RobustFusionOptions::DefaultFusionBoneLengthOptions() {
  BoneLengthOptions bones;
  bones.mobility = BoneMobility::kSigma;
  return bones;
}

void RobustFusionOptions::Check() const {
  bones.Check();
  THROW_CHECK_GE(static_cast<int>(min_confidence),
                 static_cast<int>(Confidence::kLow),
                 "min_confidence must be LOW, MEDIUM or HIGH");
  THROW_CHECK_LE(static_cast<int>(min_confidence),
                 static_cast<int>(Confidence::kHigh),
                 "min_confidence must be LOW, MEDIUM or HIGH");
  THROW_CHECK_GT(association_gate_mm, 0.0, "association_gate_mm");
  THROW_CHECK_LE(association_gate_mm, 5000.0, "association_gate_mm");
  THROW_CHECK_GE(gate_growth_mm_per_s, 0.0, "gate_growth_mm_per_s");
  THROW_CHECK_LE(gate_growth_mm_per_s, 5000.0, "gate_growth_mm_per_s");
  THROW_CHECK_GE(min_common_joints, 1, "min_common_joints");
  THROW_CHECK_LE(min_common_joints, kNumJoints, "min_common_joints");
  THROW_CHECK_GE(id_hint_bonus_mm, 0.0, "id_hint_bonus_mm");
  THROW_CHECK_LE(id_hint_bonus_mm, 1000.0, "id_hint_bonus_mm");
  THROW_CHECK_GE(max_lost_s, 0.0, "max_lost_s");
  THROW_CHECK_LE(max_lost_s, 60.0, "max_lost_s");
  THROW_CHECK_GE(max_prediction_s, 0.0, "max_prediction_s");
  THROW_CHECK_LE(max_prediction_s, 10.0, "max_prediction_s");
  THROW_CHECK_GT(velocity_smoothing, 0.0, "velocity_smoothing");
  THROW_CHECK_LE(velocity_smoothing, 1.0, "velocity_smoothing");
  THROW_CHECK_GE(duplicate_merge_mm, 0.0, "duplicate_merge_mm");
  THROW_CHECK_LE(duplicate_merge_mm, 2000.0, "duplicate_merge_mm");
  THROW_CHECK_GE(facing_weight_mm, 0.0, "facing_weight_mm");
  THROW_CHECK_LE(facing_weight_mm, 5000.0, "facing_weight_mm");
  THROW_CHECK_GE(low_face_weight, 0.0, "low_face_weight");
  THROW_CHECK_LE(low_face_weight, 1.0, "low_face_weight");
  THROW_CHECK_GE(previous_facing_weight_mm, 0.0, "previous_facing_weight_mm");
  THROW_CHECK_LE(previous_facing_weight_mm, 5000.0, "previous_facing_weight_mm");
  THROW_CHECK_GE(previous_facing_max_age_s, 0.0, "previous_facing_max_age_s");
  THROW_CHECK_LE(previous_facing_max_age_s, 10.0, "previous_facing_max_age_s");
  THROW_CHECK_GE(undo_prior_mm, 0.0, "undo_prior_mm");
  THROW_CHECK_LE(undo_prior_mm, 1000.0, "undo_prior_mm");
  THROW_CHECK_GE(flip_hysteresis_mm, 0.0, "flip_hysteresis_mm");
  THROW_CHECK_LE(flip_hysteresis_mm, 5000.0, "flip_hysteresis_mm");
  THROW_CHECK_GT(lateral_base_mm, 0.0, "lateral_base_mm");
  THROW_CHECK_LE(lateral_base_mm, 500.0, "lateral_base_mm");
  THROW_CHECK_GE(lateral_per_m_mm, 0.0, "lateral_per_m_mm");
  THROW_CHECK_LE(lateral_per_m_mm, 500.0, "lateral_per_m_mm");
  THROW_CHECK_GE(axial_factor, 1.0, "axial_factor");
  THROW_CHECK_LE(axial_factor, 10.0, "axial_factor");
  THROW_CHECK_GE(systematic_depth_offset_mm, 0.0, "systematic_depth_offset_mm");
  THROW_CHECK_LE(systematic_depth_offset_mm, 200.0, "systematic_depth_offset_mm");
  THROW_CHECK_GE(systematic_depth_scale, 0.0, "systematic_depth_scale");
  THROW_CHECK_LE(systematic_depth_scale, 0.1, "systematic_depth_scale");
  THROW_CHECK_GE(low_sigma_factor, 1.0, "low_sigma_factor");
  THROW_CHECK_LE(low_sigma_factor, 100.0, "low_sigma_factor");
  THROW_CHECK_GE(view_angle_factor, 0.0, "view_angle_factor");
  THROW_CHECK_LE(view_angle_factor, 10.0, "view_angle_factor");
  THROW_CHECK_GT(range_softness_mm, 0.0, "range_softness_mm");
  THROW_CHECK_LE(range_softness_mm, 1e5, "range_softness_mm");
  THROW_CHECK_GT(outlier_mahalanobis, 0.0, "outlier_mahalanobis");
  THROW_CHECK_LE(outlier_mahalanobis, 100.0, "outlier_mahalanobis");
  THROW_CHECK_GE(outlier_min_distance_mm, 0.0, "outlier_min_distance_mm");
  THROW_CHECK_LE(outlier_min_distance_mm, 5000.0, "outlier_min_distance_mm");
}

namespace {

// Everything one Fuse call needs, so that the steps can be separate functions.
class SetFusion {
 public:
  SetFusion(const std::vector<DeviceGeometry>& devices,
            const std::vector<Eigen::Vector3f>& camera_centers,
            const RobustFusionOptions& options,
            RobustFusionStats& stats)
      : devices_(devices), camera_centers_(camera_centers), options_(options), stats_(stats) {}

  // Flip choice for one person: per member (candidate index), whether to undo its swap. Updates the
  // track's swap states when `track` is given.
  std::vector<bool> ChooseLabelling(const std::vector<int>& members,
                                    const std::vector<Candidate>& candidates,
                                    const PersonTrack* track,
                                    std::chrono::microseconds timestamp) const;

  // Weighted robust fusion of the labelled member bodies.
  FusedBody FuseMembers(const std::vector<const Body*>& labelled,
                        const std::vector<int>& devices,
                        const std::optional<Positions>& prediction,
                        std::uint32_t prediction_mask,
                        const Eigen::Vector3f& facing) const;

 private:
  // The head direction over all members (labelling-invariant).
  HeadCue HeadCueOf(const std::vector<int>& members, const std::vector<Candidate>& candidates) const;
  // The unary terms of the members' labellings: agreement of each labelled torso facing with the
  // head direction and the track's previous facing, the undo prior and the flip hysteresis.
  void UnaryTerms(const std::vector<int>& members,
                  const std::vector<Candidate>& candidates,
                  const HeadCue& head,
                  const PersonTrack* track,
                  std::chrono::microseconds timestamp,
                  LabellingCosts* costs) const;
  // Per member: the viewing-angle factor, the optical axis and operating range of its depth camera.
  std::vector<MemberView> MemberViews(const std::vector<const Body*>& labelled,
                                      const std::vector<int>& devices,
                                      const Eigen::Vector3f& facing) const;
  // Device d's estimate of one joint, with its anisotropic covariance (see robust_fusion.h, step 3).
  Estimate JointEstimate(const Joint& joint, int d, const MemberView& view) const;
  // Rejects the outliers among the estimates (clears their `active` entry, sets the device in
  // out->rejected_devices); returns the consensus of those kept. predicted_mm: the track's
  // prediction of the joint (decides between two), nullptr if none.
  Consensus RejectOutliers(const std::vector<Estimate>& estimates,
                           const Eigen::Vector3f* predicted_mm,
                           ActiveEstimates* active,
                           FusedJoint* out) const;

  const std::vector<DeviceGeometry>& devices_;
  const std::vector<Eigen::Vector3f>& camera_centers_;
  const RobustFusionOptions& options_;
  RobustFusionStats& stats_;
};

double LabellingCosts::Total(std::uint32_t bits) const {
  double cost = 0.0;
  for (int a = 0; a < n; ++a) {
    const int sa = (bits >> a) & 1u;
    cost += unary[a][sa];
    for (int b = a + 1; b < n; ++b) {
      const int sb = (bits >> b) & 1u;
      cost += sa == sb ? pair_same[a * n + b] : pair_diff[a * n + b];
    }
  }
  return cost;
}

// The pairwise terms of the members' labellings: per pair, the mean distance of their lateral joints
// with equal and with different labellings (0 for pairs with too few such joints).
void PairwiseTerms(const std::vector<int>& members,
                   const std::vector<Candidate>& candidates,
                   int min_common_joints,
                   LabellingCosts* costs) {
  const int n = costs->n;
  const JointTables& tables = Tables();
  costs->pair_same.assign(n * n, 0.0);
  costs->pair_diff.assign(n * n, 0.0);
  const int min_lateral = std::min(min_common_joints, 4);
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      const Candidate& ca = candidates[members[a]];
      const Candidate& cb = candidates[members[b]];
      const std::optional<double> same = MeanDistance(ca.positions,
                                                      ca.mask,
                                                      cb.positions,
                                                      cb.mask,
                                                      cb.mirror_mask,
                                                      false,
                                                      min_lateral,
                                                      tables.lateral_mask);
      const std::optional<double> diff = MeanDistance(ca.positions,
                                                      ca.mask,
                                                      cb.positions,
                                                      cb.mask,
                                                      cb.mirror_mask,
                                                      true,
                                                      min_lateral,
                                                      tables.lateral_mask);
      if (!same || !diff) continue;
      costs->pair_same[a * n + b] = *same;
      costs->pair_diff[a * n + b] = *diff;
    }
  }
}

HeadCue SetFusion::HeadCueOf(const std::vector<int>& members,
                             const std::vector<Candidate>& candidates) const {
  HeadCue cue;
  double weight = 0.0;
  for (const int member : members) {
    const Candidate& c = candidates[member];
    const auto h = HeadDirectionOf(c.body, c.mask, options_.low_face_weight);
    if (!h) continue;
    cue.direction += static_cast<float>(h->second) * h->first;
    weight += h->second;
  }
  cue.present = weight > 0.0 && cue.direction.norm() > 1e-6f;
  if (cue.present) cue.direction.normalize();
  cue.scale = std::min(1.0, weight);
  return cue;
}

void SetFusion::UnaryTerms(const std::vector<int>& members,
                           const std::vector<Candidate>& candidates,
                           const HeadCue& head,
                           const PersonTrack* track,
                           std::chrono::microseconds timestamp,
                           LabellingCosts* costs) const {
  const bool has_previous_facing =
      track != nullptr && track->facing.squaredNorm() > 0.5f &&
      SecondsBetween(timestamp, track->last_seen) <= options_.previous_facing_max_age_s;
  costs->unary.assign(costs->n, {0.0, 0.0});
  for (int i = 0; i < costs->n; ++i) {
    const Candidate& c = candidates[members[i]];
    const std::optional<TorsoAxes> torso = TorsoOf(c.positions, c.mask);
    for (int s = 0; s < 2; ++s) {
      double cost = 0.0;
      if (torso) {
        const Eigen::Vector3f facing = s == 0 ? torso->facing : Eigen::Vector3f(-torso->facing);
        if (head.present) {
          Eigen::Vector3f h = head.direction - head.direction.dot(torso->up) * torso->up;
          if (h.norm() > 1e-3f)
            cost += options_.facing_weight_mm * head.scale * HalfOneMinusCos(facing, h.normalized());
        }
        if (has_previous_facing)
          cost += options_.previous_facing_weight_mm * HalfOneMinusCos(facing, track->facing);
      }
      if (s == 1) cost += options_.undo_prior_mm;
      if (track != nullptr) {
        const int state = track->swap_state[c.device];
        if (state >= 0 && state != s) cost += options_.flip_hysteresis_mm;
      }
      costs->unary[i][s] = cost;
    }
  }
}

// The cheapest labelling (bit i: member i swapped): exhaustive for up to kMaxExhaustiveFlipDevices
// members, else iterated conditional modes from "as given". *ambiguous: the second best is within
// kAmbiguousFlipMm.
std::uint32_t BestLabelling(const LabellingCosts& costs, bool* ambiguous) {
  const int n = costs.n;
  std::uint32_t best_bits = 0;
  double best = kInfinity;
  double second = kInfinity;
  if (n <= kMaxExhaustiveFlipDevices) {
    for (std::uint32_t bits = 0; bits < (1u << n); ++bits) {
      const double cost = costs.Total(bits);
      if (cost < best) {
        second = best;
        best = cost;
        best_bits = bits;
      } else if (cost < second) {
        second = cost;
      }
    }
  } else {
    best = costs.Total(0);
    for (int sweep = 0; sweep < 10; ++sweep) {
      bool changed = false;
      for (int i = 0; i < n; ++i) {
        const std::uint32_t trial = best_bits ^ (1u << i);
        const double cost = costs.Total(trial);
        if (cost < best) {
          second = best;
          best = cost;
          best_bits = trial;
          changed = true;
        }
      }
      if (!changed) break;
    }
  }
  *ambiguous = n > 0 && second - best < kAmbiguousFlipMm;
  return best_bits;
}

std::vector<bool> SetFusion::ChooseLabelling(const std::vector<int>& members,
                                             const std::vector<Candidate>& candidates,
                                             const PersonTrack* track,
                                             std::chrono::microseconds timestamp) const {
  LabellingCosts costs;
  costs.n = static_cast<int>(members.size());
  PairwiseTerms(members, candidates, options_.min_common_joints, &costs);
  UnaryTerms(members, candidates, HeadCueOf(members, candidates), track, timestamp, &costs);
  bool ambiguous = false;
  const std::uint32_t best_bits = BestLabelling(costs, &ambiguous);
  if (ambiguous) ++stats_.num_flip_combinations_ambiguous;
  std::vector<bool> swapped(costs.n);
  for (int i = 0; i < costs.n; ++i) swapped[i] = (best_bits >> i) & 1u;
  return swapped;
}

std::vector<MemberView> SetFusion::MemberViews(const std::vector<const Body*>& labelled,
                                               const std::vector<int>& devices,
                                               const Eigen::Vector3f& facing) const {
  const int n = static_cast<int>(labelled.size());
  std::vector<MemberView> views(n);
  for (int i = 0; i < n; ++i) {
    const int d = devices[i];
    views[i].optical_axis = devices_[d].master_color_from_device_depth.rotation * Eigen::Vector3d::UnitZ();
    views[i].range = DepthModeRange(devices_[d].depth_mode);
    if (facing.squaredNorm() > 0.5f &&
        labelled[i]->joint(JointId::kPelvis).confidence >= options_.min_confidence) {
      Eigen::Vector3f to_camera = camera_centers_[d] - labelled[i]->joint(JointId::kPelvis).position_mm;
      if (to_camera.norm() > 1e-3f) {
        const double cos_angle = facing.dot(to_camera.normalized());
        views[i].view_factor = 1.0 + options_.view_angle_factor * 0.5 * (1.0 - cos_angle);
      }
    }
  }
  return views;
}

Estimate SetFusion::JointEstimate(const Joint& joint, int d, const MemberView& view) const {
  Estimate e;
  e.device = d;
  e.position = joint.position_mm.cast<double>();
  e.confidence = joint.confidence;
  e.orientation = joint.orientation;
  const Eigen::Vector3d ray_mm = e.position - camera_centers_[d].cast<double>();
  const double distance_mm = std::max(ray_mm.norm(), 1.0);
  const Eigen::Vector3d ray = ray_mm / distance_mm;
  double factor = view.view_factor;
  if (joint.confidence < Confidence::kMedium) factor *= options_.low_sigma_factor;
  if (view.range.max_mm > 0.0) {
    const double depth_mm = ray_mm.dot(view.optical_axis);
    const double outside_mm = std::max({0.0, view.range.min_mm - depth_mm, depth_mm - view.range.max_mm});
    factor *= 1.0 + outside_mm / options_.range_softness_mm;
  }
  const double lateral = factor * (options_.lateral_base_mm + options_.lateral_per_m_mm * distance_mm * 1e-3);
  const double depth_error =
      options_.systematic_depth_offset_mm + options_.systematic_depth_scale * distance_mm;
  const double lateral_sq = lateral * lateral;
  const double axial_sq =
      options_.axial_factor * options_.axial_factor * lateral_sq + depth_error * depth_error;
  const Eigen::Matrix3d along = ray * ray.transpose();
  // Sigma = lateral^2 (I - r r^T) + axial^2 r r^T and its inverse in closed form.
  e.information = Eigen::Matrix3d::Identity() / lateral_sq + (1.0 / axial_sq - 1.0 / lateral_sq) * along;
  e.covariance = lateral_sq * Eigen::Matrix3d::Identity() + (axial_sq - lateral_sq) * along;
  e.weighted = e.information * e.position;
  return e;
}

Consensus SetFusion::RejectOutliers(const std::vector<Estimate>& estimates,
                                    const Eigen::Vector3f* predicted_mm,
                                    ActiveEstimates* active,
                                    FusedJoint* out) const {
  int num_active = static_cast<int>(estimates.size());
  const double threshold_sq = options_.outlier_mahalanobis * options_.outlier_mahalanobis;
  Eigen::Matrix3d information;
  Eigen::Vector3d weighted;
  Consensus consensus;
  while (true) {
    information.setZero();
    weighted.setZero();
    for (std::size_t k = 0; k < estimates.size(); ++k) {
      if (!(*active)[k]) continue;
      information += estimates[k].information;
      weighted += estimates[k].weighted;
    }
    consensus.covariance = information.inverse();
    consensus.position = consensus.covariance * weighted;
    if (num_active < 2) break;
    int worst = -1;
    double worst_sq = threshold_sq;
    if (num_active >= 3) {
      for (std::size_t k = 0; k < estimates.size(); ++k) {
        if (!(*active)[k] ||
            (estimates[k].position - consensus.position).norm() <= options_.outlier_min_distance_mm)
          continue;
        const Eigen::Matrix3d rest_covariance = (information - estimates[k].information).inverse();
        const Eigen::Vector3d rest = rest_covariance * (weighted - estimates[k].weighted);
        const Eigen::Vector3d residual = estimates[k].position - rest;
        if (residual.norm() <= options_.outlier_min_distance_mm) continue;
        const double m_sq = residual.dot((rest_covariance + estimates[k].covariance).inverse() * residual);
        if (m_sq > worst_sq) {
          worst_sq = m_sq;
          worst = static_cast<int>(k);
        }
      }
    } else {
      int a = -1;
      int b = -1;
      for (std::size_t k = 0; k < estimates.size(); ++k) {
        if (!(*active)[k]) continue;
        (a < 0 ? a : b) = static_cast<int>(k);
      }
      const Eigen::Vector3d residual = estimates[a].position - estimates[b].position;
      if (residual.norm() > options_.outlier_min_distance_mm &&
          residual.dot((estimates[a].covariance + estimates[b].covariance).inverse() * residual) >
              threshold_sq) {
        if (predicted_mm != nullptr) {
          const Eigen::Vector3d p = predicted_mm->cast<double>();
          worst = (estimates[a].position - p).norm() > (estimates[b].position - p).norm() ? a : b;
        } else {
          worst = estimates[a].covariance.trace() > estimates[b].covariance.trace() ? a : b;
        }
      }
    }
    if (worst < 0) break;
    (*active)[worst] = 0;
    --num_active;
    out->rejected_devices |= 1u << estimates[worst].device;
  }
  return consensus;
}

// The fused joint from the estimates kept: consensus position and sigma, highest confidence,
// contributing devices, information-weighted mean of the sign-aligned orientations.
void CombineEstimates(const std::vector<Estimate>& estimates,
                      const ActiveEstimates& active,
                      const Consensus& consensus,
                      FusedJoint* out) {
  Eigen::Vector4d orientation_sum = Eigen::Vector4d::Zero();
  Eigen::Vector4d orientation_reference = Eigen::Vector4d::Zero();
  bool has_reference = false;
  for (std::size_t k = 0; k < estimates.size(); ++k) {
    if (!active[k]) continue;
    const Estimate& e = estimates[k];
    out->contributing_devices |= 1u << e.device;
    out->confidence = std::max(out->confidence, e.confidence);
    Eigen::Vector4d q = e.orientation.coeffs().cast<double>();
    if (!has_reference) {
      orientation_reference = q;
      has_reference = true;
    } else if (q.dot(orientation_reference) < 0.0) {
      q = -q;  // q and -q are the same rotation
    }
    orientation_sum += e.information.trace() * q;
  }
  out->position_mm = consensus.position.cast<float>();
  out->sigma_mm = static_cast<float>(std::sqrt(consensus.covariance.trace() / 3.0));
  if (orientation_sum.norm() > 1e-12) {
    orientation_sum.normalize();
    if (orientation_sum.w() < 0.0) orientation_sum = -orientation_sum;  // coeffs are (x, y, z, w)
    out->orientation = Eigen::Quaternionf(orientation_sum.cast<float>());
  }
}

FusedBody SetFusion::FuseMembers(const std::vector<const Body*>& labelled,
                                 const std::vector<int>& devices,
                                 const std::optional<Positions>& prediction,
                                 std::uint32_t prediction_mask,
                                 const Eigen::Vector3f& facing) const {
  const int n = static_cast<int>(labelled.size());
  FusedBody fused;
  const std::vector<MemberView> views = MemberViews(labelled, devices, facing);
  std::vector<Estimate> estimates;
  estimates.reserve(n);
  for (int j = 0; j < kNumJoints; ++j) {
    estimates.clear();
    for (int i = 0; i < n; ++i) {
      const Joint& joint = labelled[i]->joints[j];
      if (joint.confidence < options_.min_confidence) continue;
      estimates.push_back(JointEstimate(joint, devices[i], views[i]));
    }
    FusedJoint& out = fused.joints[j];
    if (estimates.empty()) continue;
    // Outlier rejection against the weighted consensus. Only estimates farther than
    // outlier_min_distance_mm from the consensus of all get the (costlier) leave-one-out test.
    ActiveEstimates active;  // estimates.size() <= number of devices <= kMaxDevices
    active.fill(1);
    const bool predicted = prediction && ((prediction_mask >> j) & 1u);
    const Consensus consensus =
        RejectOutliers(estimates, predicted ? &(*prediction)[j] : nullptr, &active, &out);
    CombineEstimates(estimates, active, consensus, &out);
  }
  return fused;
}

// One person's result of a set: the fused body and what the track update and the report need.
struct TrackOutput {
  int track = 0;  // index into the tracks
  FusedBody body;
  std::vector<bool> swapped;  // per device
  std::vector<Body> labelled;
  Eigen::Vector3f facing = Eigen::Vector3f::Zero();
  std::uint32_t devices = 0;     // bit d: device d gave a body
  std::uint32_t fused_mask = 0;  // bit j: joint j was fused
};

// The stages of one Fuse call over the fuser's tracks, with the set's working data (candidates and
// the member body of every track per device); RobustFuser::Fuse runs them in order.
class SetPass {
 public:
  SetPass(const std::vector<DeviceGeometry>& devices,
          const std::vector<Eigen::Vector3f>& camera_centers,
          const RobustFusionOptions& options,
          std::vector<PersonTrack>& tracks,
          RobustFusionStats& stats,
          std::chrono::microseconds timestamp)
      : devices_(devices),
        options_(options),
        tracks_(tracks),
        stats_(stats),
        timestamp_(timestamp),
        num_devices_(static_cast<int>(devices.size())),
        fusion_(devices, camera_centers, options, stats) {}

  // Every usable body of the set in the master colour frame; returns the devices present (bit d).
  std::uint32_t GatherCandidates(const std::vector<const BodyFrame*>& frames);
  // 1. Assigns every device's bodies to the tracks' predicted poses (gated Hungarian per device).
  void AssociateToTracks();
  // Groups the bodies left over across devices into new people, each with a new track and id.
  void OpenNewPeople(std::uint32_t* next_person_id);
  // 2 + 3. Flips and weighted fusion of every track with bodies in this set, in track order.
  std::vector<TrackOutput> FuseTracksSeen();
  // Merges people fused from disjoint devices at the same place into the older track; returns, per
  // track, whether it was merged away.
  std::vector<char> MergeDuplicates(std::vector<TrackOutput>* outputs);
  // Moves the track to the fused pose: velocity, fused joints, joints not fused moved along.
  void UpdateTrack(const TrackOutput& out);
  // The output's report; the track remembers each device's tracker id and swap decision.
  RobustFusionBodyReport ReportAndRemember(const TrackOutput& out);
  // Counts the output body's joints per confidence, contributing and rejected device.
  void CountJoints(const FusedBody& body);

 private:
  // The bodies of the set not assigned to a track, grouped across devices (session order): per
  // group, its candidate per device (-1).
  std::vector<std::vector<int>> GroupLeftovers() const;
  // Flips and weighted fusion of track t's member bodies.
  TrackOutput FuseTrack(int t);

  const std::vector<DeviceGeometry>& devices_;
  const RobustFusionOptions& options_;
  std::vector<PersonTrack>& tracks_;
  RobustFusionStats& stats_;
  const std::chrono::microseconds timestamp_;
  const int num_devices_;
  const SetFusion fusion_;

  std::vector<Candidate> candidates_;
  std::vector<std::vector<int>> candidates_of_device_;
  std::vector<Positions> predicted_;       // per track: pose predicted at the set's time
  std::vector<std::vector<int>> members_;  // [track][device]: candidate index or -1
  std::vector<char> assigned_;             // per candidate: assigned to an existing track
};

std::uint32_t SetPass::GatherCandidates(const std::vector<const BodyFrame*>& frames) {
  std::uint32_t devices_present = 0;
  std::size_t num_bodies = 0;
  for (const BodyFrame* frame : frames) num_bodies += frame != nullptr ? frame->bodies.size() : 0;
  candidates_.reserve(num_bodies);
  candidates_of_device_.assign(num_devices_, {});
  for (int d = 0; d < num_devices_; ++d) {
    if (frames[d] == nullptr) continue;
    devices_present |= 1u << d;
    ++stats_.num_sets_present[d];
    const std::vector<Body>& bodies = frames[d]->bodies;
    for (std::size_t b = 0; b < bodies.size(); ++b) {
      const std::uint32_t mask = UsableMask(bodies[b], options_.min_confidence);
      if (std::popcount(mask) < options_.min_common_joints) continue;
      Candidate& c = candidates_.emplace_back();
      c.device = d;
      c.body_index = static_cast<int>(b);
      c.body_id = bodies[b].id;
      c.body = TransformBody(devices_[d].master_color_from_device_depth, bodies[b]);
      c.positions = PositionsOf(c.body);
      c.mask = mask;
      c.mirror_mask = MirrorMask(mask);
      candidates_of_device_[d].push_back(static_cast<int>(candidates_.size()) - 1);
      ++stats_.num_bodies[d];
    }
  }
  return devices_present;
}

void SetPass::AssociateToTracks() {
  const int num_tracks = static_cast<int>(tracks_.size());
  predicted_.resize(num_tracks);
  for (int t = 0; t < num_tracks; ++t)
    predicted_[t] = PredictPose(tracks_[t], timestamp_, options_.max_prediction_s);
  members_.assign(num_tracks, std::vector<int>(num_devices_, -1));
  assigned_.assign(candidates_.size(), 0);
  for (int d = 0; d < num_devices_ && num_tracks > 0; ++d) {
    const std::vector<int>& cols = candidates_of_device_[d];
    if (cols.empty()) continue;
    Eigen::MatrixXd cost(num_tracks, static_cast<int>(cols.size()));
    for (int t = 0; t < num_tracks; ++t) {
      const PersonTrack& track = tracks_[t];
      const double gate =
          options_.association_gate_mm +
          options_.gate_growth_mm_per_s * std::max(0.0, SecondsBetween(timestamp_, track.last_seen));
      for (int k = 0; k < static_cast<int>(cols.size()); ++k) {
        const Candidate& c = candidates_[cols[k]];
        const std::optional<double> distance = MirrorInvariantDistance(
            predicted_[t], track.known_mask, c.positions, c.mask, c.mirror_mask, options_.min_common_joints);
        if (!distance || *distance > gate) {
          cost(t, k) = kInfinity;
          continue;
        }
        const bool hint = c.body_id != kInvalidBodyId && track.last_body_id[d] == c.body_id;
        cost(t, k) = std::max(0.0, *distance - (hint ? options_.id_hint_bonus_mm : 0.0));
      }
    }
    const Assignment assignment = SolveAssignment(cost, kInfinity);
    for (int t = 0; t < num_tracks; ++t) {
      const int k = assignment.col_of_row[t];
      if (k < 0) continue;
      members_[t][d] = cols[k];
      assigned_[cols[k]] = 1;
      const std::uint32_t last = tracks_[t].last_body_id[d];
      if (last != kInvalidBodyId && last != candidates_[cols[k]].body_id) ++stats_.num_id_hint_changes;
    }
  }
}

std::vector<std::vector<int>> SetPass::GroupLeftovers() const {
  std::vector<std::vector<int>> groups;  // per group: candidate per device (-1)
  std::vector<int> group_reference;      // candidate whose skeleton represents the group
  for (int d = 0; d < num_devices_; ++d) {
    std::vector<int> cols;
    for (int c : candidates_of_device_[d]) {
      if (!assigned_[c]) cols.push_back(c);
    }
    if (cols.empty()) continue;
    const int num_groups = static_cast<int>(groups.size());
    Eigen::MatrixXd cost = Eigen::MatrixXd::Constant(num_groups, static_cast<int>(cols.size()), kInfinity);
    for (int g = 0; g < num_groups; ++g) {
      const Candidate& reference = candidates_[group_reference[g]];
      for (int k = 0; k < static_cast<int>(cols.size()); ++k) {
        const Candidate& c = candidates_[cols[k]];
        const std::optional<double> distance = MirrorInvariantDistance(reference.positions,
                                                                       reference.mask,
                                                                       c.positions,
                                                                       c.mask,
                                                                       c.mirror_mask,
                                                                       options_.min_common_joints);
        if (distance && *distance <= options_.association_gate_mm) cost(g, k) = *distance;
      }
    }
    const Assignment assignment = SolveAssignment(cost, kInfinity);
    for (int k = 0; k < static_cast<int>(cols.size()); ++k) {
      const int g = assignment.row_of_col[k];
      if (g >= 0) {
        groups[g][d] = cols[k];
        // The member with the most usable joints represents the group.
        if (std::popcount(candidates_[cols[k]].mask) > std::popcount(candidates_[group_reference[g]].mask)) {
          group_reference[g] = cols[k];
        }
      } else {
        groups.emplace_back(num_devices_, -1)[d] = cols[k];
        group_reference.push_back(cols[k]);
      }
    }
  }
  return groups;
}

void SetPass::OpenNewPeople(std::uint32_t* next_person_id) {
  for (const std::vector<int>& group : GroupLeftovers()) {
    PersonTrack& track = tracks_.emplace_back();
    track.person_id = (*next_person_id)++;
    track.created = timestamp_;
    track.last_seen = timestamp_;
    track.last_body_id.assign(num_devices_, kInvalidBodyId);
    track.swap_state.assign(num_devices_, -1);
    members_.push_back(group);
    predicted_.emplace_back();
    ++stats_.num_people_created;
    for (int d = 0; d < num_devices_; ++d) {
      if (group[d] >= 0) ++stats_.num_bodies_new_person[d];
    }
  }
}

TrackOutput SetPass::FuseTrack(int t) {
  TrackOutput out;
  out.track = t;
  std::vector<int> member_list;
  std::vector<int> member_devices;
  for (int d = 0; d < num_devices_; ++d) {
    if (members_[t][d] < 0) continue;
    member_list.push_back(members_[t][d]);
    member_devices.push_back(d);
    out.devices |= 1u << d;
  }
  const bool is_new = tracks_[t].known_mask == 0;
  const PersonTrack* track = is_new ? nullptr : &tracks_[t];
  const std::vector<bool> swapped = fusion_.ChooseLabelling(member_list, candidates_, track, timestamp_);
  out.swapped.assign(num_devices_, false);
  out.labelled.reserve(member_list.size());
  for (std::size_t i = 0; i < member_list.size(); ++i) {
    const Body& body = candidates_[member_list[i]].body;
    out.labelled.push_back(swapped[i] ? MirrorSwapBody(body) : body);
    if (swapped[i]) {
      // The device sees the back of the head: its face joints are the tracker's guess (often a face
      // turned towards the camera), at most LOW.
      for (JointId j :
           {JointId::kNose, JointId::kEyeLeft, JointId::kEyeRight, JointId::kEarLeft, JointId::kEarRight}) {
        Confidence& c = out.labelled.back().joint(j).confidence;
        c = Confidence::kNone;
      }
    }
    out.swapped[member_devices[i]] = swapped[i];
  }
  // Facing of the labelled consensus.
  Eigen::Vector3f facing_sum = Eigen::Vector3f::Zero();
  for (const Body& body : out.labelled) {
    const std::optional<TorsoAxes> torso =
        TorsoOf(PositionsOf(body), UsableMask(body, options_.min_confidence));
    if (torso) facing_sum += torso->facing;
  }
  if (facing_sum.norm() > 1e-3f) out.facing = facing_sum.normalized();
  std::vector<const Body*> labelled_pointers;
  for (const Body& body : out.labelled) labelled_pointers.push_back(&body);
  std::optional<Positions> prediction;
  if (!is_new) prediction = predicted_[t];
  out.body =
      fusion_.FuseMembers(labelled_pointers, member_devices, prediction, tracks_[t].known_mask, out.facing);
  out.body.person_id = tracks_[t].person_id;
  for (int j = 0; j < kNumJoints; ++j) {
    if (out.body.joints[j].confidence != Confidence::kNone) out.fused_mask |= 1u << j;
  }
  return out;
}

std::vector<TrackOutput> SetPass::FuseTracksSeen() {
  std::vector<TrackOutput> outputs;
  for (int t = 0; t < static_cast<int>(tracks_.size()); ++t) {
    bool any = false;
    for (int d = 0; d < num_devices_; ++d) any = any || members_[t][d] >= 0;
    if (any) outputs.push_back(FuseTrack(t));
  }
  return outputs;
}

std::vector<char> SetPass::MergeDuplicates(std::vector<TrackOutput>* outputs_ptr) {
  std::vector<TrackOutput>& outputs = *outputs_ptr;
  std::vector<char> removed(tracks_.size(), 0);
  if (options_.duplicate_merge_mm <= 0.0) return removed;
  bool merged = true;
  while (merged) {
    merged = false;
    for (std::size_t a = 0; a < outputs.size() && !merged; ++a) {
      for (std::size_t b = a + 1; b < outputs.size() && !merged; ++b) {
        if ((outputs[a].devices & outputs[b].devices) != 0) continue;
        Positions pa;
        Positions pb;
        for (int j = 0; j < kNumJoints; ++j) {
          pa[j] = outputs[a].body.joints[j].position_mm;
          pb[j] = outputs[b].body.joints[j].position_mm;
        }
        const std::optional<double> distance = MirrorInvariantDistance(pa,
                                                                       outputs[a].fused_mask,
                                                                       pb,
                                                                       outputs[b].fused_mask,
                                                                       MirrorMask(outputs[b].fused_mask),
                                                                       options_.min_common_joints);
        if (!distance || *distance > options_.duplicate_merge_mm) continue;
        // The older track (lower id) keeps its id.
        const bool a_older = tracks_[outputs[a].track].person_id < tracks_[outputs[b].track].person_id;
        const int keep = a_older ? outputs[a].track : outputs[b].track;
        const int drop = a_older ? outputs[b].track : outputs[a].track;
        for (int d = 0; d < num_devices_; ++d) {
          if (members_[drop][d] >= 0) members_[keep][d] = members_[drop][d];
          members_[drop][d] = -1;
        }
        removed[drop] = 1;
        ++stats_.num_duplicate_merges;
        outputs.erase(outputs.begin() + static_cast<std::ptrdiff_t>(std::max(a, b)));
        outputs.erase(outputs.begin() + static_cast<std::ptrdiff_t>(std::min(a, b)));
        outputs.push_back(FuseTrack(keep));
        merged = true;
      }
    }
  }
  return removed;
}

void SetPass::UpdateTrack(const TrackOutput& out) {
  PersonTrack& track = tracks_[out.track];
  const double dt = SecondsBetween(timestamp_, track.last_seen);
  if (track.known_mask != 0 && dt > 0.0) {
    const std::uint32_t common = track.known_mask & out.fused_mask;
    if (common != 0 && dt <= options_.max_lost_s) {
      Eigen::Vector3f displacement = Eigen::Vector3f::Zero();
      for (int j = 0; j < kNumJoints; ++j) {
        if ((common >> j) & 1u) displacement += out.body.joints[j].position_mm - track.position_mm[j];
      }
      const Eigen::Vector3f velocity =
          displacement / (static_cast<float>(std::popcount(common)) * static_cast<float>(dt));
      const float alpha = track.has_velocity ? static_cast<float>(options_.velocity_smoothing) : 1.0f;
      track.velocity_mm_per_s = alpha * velocity + (1.0f - alpha) * track.velocity_mm_per_s;
      track.has_velocity = true;
    }
    // Joints not fused now move with the body.
    const Eigen::Vector3f shift =
        track.velocity_mm_per_s * static_cast<float>(std::min(dt, options_.max_prediction_s));
    for (int j = 0; j < kNumJoints; ++j) {
      if (!((out.fused_mask >> j) & 1u)) track.position_mm[j] += shift;
    }
  }
  for (int j = 0; j < kNumJoints; ++j) {
    if ((out.fused_mask >> j) & 1u) track.position_mm[j] = out.body.joints[j].position_mm;
  }
  track.known_mask |= out.fused_mask;
  track.last_seen = timestamp_;
  if (out.facing.squaredNorm() > 0.5f) track.facing = out.facing;
}

RobustFusionBodyReport SetPass::ReportAndRemember(const TrackOutput& out) {
  PersonTrack& track = tracks_[out.track];
  RobustFusionBodyReport report;
  report.person_id = track.person_id;
  report.body_index.assign(num_devices_, -1);
  report.swapped.assign(num_devices_, false);
  report.facing = out.facing;
  for (int d = 0; d < num_devices_; ++d) {
    const int c = members_[out.track][d];
    if (c < 0) continue;
    report.body_index[d] = candidates_[c].body_index;
    report.swapped[d] = out.swapped[d];
    track.last_body_id[d] = candidates_[c].body_id;
    const std::int8_t state = out.swapped[d] ? 1 : 0;
    if (track.swap_state[d] >= 0 && track.swap_state[d] != state) ++stats_.num_swap_changes[d];
    track.swap_state[d] = state;
    if (out.swapped[d]) ++stats_.num_swapped[d];
  }
  return report;
}

void SetPass::CountJoints(const FusedBody& body) {
  for (const FusedJoint& joint : body.joints) {
    ++stats_.num_joints_by_confidence[static_cast<int>(joint.confidence)];
    for (int d = 0; d < num_devices_; ++d) {
      if (joint.Contributed(d)) ++stats_.num_joints_contributed[d];
      if ((joint.rejected_devices >> d) & 1u) ++stats_.num_joints_rejected[d];
    }
  }
}

// Drops the tracks merged away and those lost for longer than max_lost_s (ids are never reused).
void DropTracks(const std::vector<char>& removed,
                std::chrono::microseconds timestamp,
                double max_lost_s,
                std::vector<PersonTrack>* tracks,
                RobustFusionStats* stats) {
  std::vector<PersonTrack> kept;
  kept.reserve(tracks->size());
  for (std::size_t t = 0; t < tracks->size(); ++t) {
    if (removed[t]) continue;
    if (SecondsBetween(timestamp, (*tracks)[t].last_seen) > max_lost_s) {
      ++stats->num_people_dropped;
      continue;
    }
    kept.push_back(std::move((*tracks)[t]));
  }
  *tracks = std::move(kept);
}

}  // namespace

RobustFuser::RobustFuser(std::vector<DeviceGeometry> devices, RobustFusionOptions options)
    : devices_(std::move(devices)),
      options_(options),
      bones_(options.bones,
             std::chrono::microseconds(static_cast<std::int64_t>(options.max_lost_s * 1e6) + 1)) {
  options_.Check();
  THROW_CHECK_GE(devices_.size(), std::size_t{1}, "at least one device");
  THROW_CHECK_LE(
      devices_.size(), static_cast<std::size_t>(kMaxDevices), "too many devices for provenance masks");
  for (const DeviceGeometry& device : devices_) {
    camera_centers_.push_back(device.master_color_from_device_depth.translation_mm.cast<float>());
  }
  const std::size_t n = devices_.size();
  stats_.num_sets_present.assign(n, 0);
  stats_.num_bodies.assign(n, 0);
  stats_.num_bodies_new_person.assign(n, 0);
  stats_.num_swapped.assign(n, 0);
  stats_.num_swap_changes.assign(n, 0);
  stats_.num_joints_contributed.assign(n, 0);
  stats_.num_joints_rejected.assign(n, 0);
}

FusedFrame RobustFuser::Fuse(const std::vector<const BodyFrame*>& frames,
                             std::chrono::microseconds timestamp) {
  THROW_CHECK_EQ(frames.size(), devices_.size(), "one frame pointer per device");
  if (has_timestamp_) {
    THROW_CHECK_GE(timestamp.count(), last_timestamp_.count(), "sets must come in time order");
  }
  has_timestamp_ = true;
  last_timestamp_ = timestamp;
  ++stats_.num_sets;
  last_report_.clear();

  FusedFrame fused_frame;
  fused_frame.timestamp = timestamp;
  SetPass pass(devices_, camera_centers_, options_, tracks_, stats_, timestamp);
  fused_frame.devices_present = pass.GatherCandidates(frames);
  pass.AssociateToTracks();
  pass.OpenNewPeople(&next_person_id_);
  std::vector<TrackOutput> outputs = pass.FuseTracksSeen();
  const std::vector<char> removed = pass.MergeDuplicates(&outputs);
  std::sort(outputs.begin(), outputs.end(), [&](const TrackOutput& x, const TrackOutput& y) {
    return tracks_[x.track].person_id < tracks_[y.track].person_id;
  });

  for (TrackOutput& out : outputs) {
    pass.UpdateTrack(out);
    last_report_.push_back(pass.ReportAndRemember(out));
    pass.CountJoints(out.body);
    fused_frame.bodies.push_back(std::move(out.body));
  }
  stats_.num_output_bodies += static_cast<std::int64_t>(fused_frame.bodies.size());
  if (fused_frame.bodies.empty()) ++stats_.num_sets_without_body;
  bones_.Process(&fused_frame);

  DropTracks(removed, timestamp, options_.max_lost_s, &tracks_, &stats_);
  return fused_frame;
}

}  // namespace kinmocap
