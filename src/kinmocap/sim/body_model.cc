#include "kinmocap/sim/body_model.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>

namespace kinmocap {
namespace {

constexpr double kReferenceStatureMm = 1750.0;

// Reference body (stature 1750 mm), mm. Body frame: forward, left, up; relative to the pelvis unless
// said otherwise. Bone lengths are medians of real k4abt output (docs/simulator.md §2).
constexpr double kAnkleHeight = 80.0;  // ankle joint above the floor (Drillis & Contini 0.039 H = 68)
constexpr double kShin = 411.0;        // KNEE -> ANKLE
constexpr double kThigh = 430.0;       // HIP -> KNEE
constexpr double kHipBelowPelvis = 10.0;
constexpr double kHipHalfWidth = 93.0;  // HIP_LEFT <-> HIP_RIGHT 186
constexpr double kFootForward = 196.0;  // ANKLE -> FOOT 200 (FOOT is on the toes)
constexpr double kFootDown = 40.0;
constexpr double kUpperArm = 297.0;        // SHOULDER -> ELBOW
constexpr double kForearm = 249.0;         // ELBOW -> WRIST
constexpr double kWristToHand = 100.0;     // WRIST -> HAND 103
constexpr double kWristToHandtip = 215.0;  // HAND -> HANDTIP 116
constexpr double kThumbAlong = 95.0;       // WRIST -> THUMB 142
constexpr double kThumbSide = 100.0;

struct Offset {
  double forward, left, up;
};
constexpr Offset kSpineNavel{15.0, 0.0, 190.0};
constexpr Offset kSpineChest{25.0, 0.0, 345.0};
constexpr Offset kNeck{0.0, 0.0, 570.0};
constexpr Offset kClavicle{10.0, 38.0, 535.0};  // left; mirrored for the right
constexpr Offset kShoulder{0.0, 165.0, 520.0};  // left
constexpr Offset kHead{-10.0, 0.0, 658.0};      // NECK -> HEAD 88
// Face, relative to HEAD (k4abt HEAD sits low, near the skull base).
constexpr Offset kNose{170.0, 0.0, 40.0};
constexpr Offset kEye{135.0, 30.0, 80.0};
constexpr Offset kEar{0.0, 90.0, 72.0};

// Capsule radii (reference body), mm. Assumptions: roughly half the segment's mean breadth.
constexpr double kPelvisRadius = 130.0;
constexpr double kAbdomenRadius = 125.0;
constexpr double kChestRadius = 115.0;
constexpr double kNeckRadius = 55.0;
constexpr double kHeadRadius = 75.0;
constexpr double kUpperArmRadius = 45.0;
constexpr double kForearmRadius = 38.0;
constexpr double kHandRadius = 30.0;
constexpr double kThighRadius = 70.0;
constexpr double kShinRadius = 50.0;
constexpr double kFootRadius = 40.0;

Eigen::Vector3d Clamp01Mix(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double t) {
  return a + std::clamp(t, 0.0, 1.0) * (b - a);
}

// Primary bone of each joint for its orientation: (from, to).
struct BoneRef {
  JointId from, to;
};
constexpr std::array<BoneRef, kNumJoints> kOrientationBones = {{
    {JointId::kPelvis, JointId::kSpineNavel},      // PELVIS
    {JointId::kSpineNavel, JointId::kSpineChest},  // SPINE_NAVEL
    {JointId::kSpineChest, JointId::kNeck},        // SPINE_CHEST
    {JointId::kNeck, JointId::kHead},              // NECK
    {JointId::kClavicleLeft, JointId::kShoulderLeft},
    {JointId::kShoulderLeft, JointId::kElbowLeft},
    {JointId::kElbowLeft, JointId::kWristLeft},
    {JointId::kWristLeft, JointId::kHandLeft},
    {JointId::kHandLeft, JointId::kHandtipLeft},
    {JointId::kHandLeft, JointId::kHandtipLeft},  // HANDTIP (leaf)
    {JointId::kWristLeft, JointId::kThumbLeft},   // THUMB (leaf)
    {JointId::kClavicleRight, JointId::kShoulderRight},
    {JointId::kShoulderRight, JointId::kElbowRight},
    {JointId::kElbowRight, JointId::kWristRight},
    {JointId::kWristRight, JointId::kHandRight},
    {JointId::kHandRight, JointId::kHandtipRight},
    {JointId::kHandRight, JointId::kHandtipRight},
    {JointId::kWristRight, JointId::kThumbRight},
    {JointId::kHipLeft, JointId::kKneeLeft},
    {JointId::kKneeLeft, JointId::kAnkleLeft},
    {JointId::kAnkleLeft, JointId::kFootLeft},
    {JointId::kAnkleLeft, JointId::kFootLeft},  // FOOT (leaf)
    {JointId::kHipRight, JointId::kKneeRight},
    {JointId::kKneeRight, JointId::kAnkleRight},
    {JointId::kAnkleRight, JointId::kFootRight},
    {JointId::kAnkleRight, JointId::kFootRight},
    {JointId::kNeck, JointId::kHead},  // HEAD (leaf of the spine)
    {JointId::kHead, JointId::kNose},
    {JointId::kHead, JointId::kEyeLeft},
    {JointId::kHead, JointId::kEarLeft},
    {JointId::kHead, JointId::kEyeRight},
    {JointId::kHead, JointId::kEarRight},
}};

}  // namespace

double PointSegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double length2 = ab.squaredNorm();
  const double t = length2 > 0.0 ? (p - a).dot(ab) / length2 : 0.0;
  return (p - Clamp01Mix(a, b, t)).norm();
}

double SegmentSegmentDistance(const Eigen::Vector3d& p0,
                              const Eigen::Vector3d& p1,
                              const Eigen::Vector3d& q0,
                              const Eigen::Vector3d& q1) {
  // Closest points of two segments (Ericson, "Real-Time Collision Detection", 2005, §5.1.9).
  const Eigen::Vector3d d1 = p1 - p0;
  const Eigen::Vector3d d2 = q1 - q0;
  const Eigen::Vector3d r = p0 - q0;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  constexpr double kEpsilon = 1e-12;
  double s = 0.0;
  double t = 0.0;
  if (a <= kEpsilon && e <= kEpsilon) return r.norm();
  if (a <= kEpsilon) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kEpsilon) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denominator = a * e - b * b;
      s = denominator > kEpsilon ? std::clamp((b * f - c * e) / denominator, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((p0 + d1 * s) - (q0 + d2 * t)).norm();
}

bool CapsuleContains(const Capsule& capsule, const Eigen::Vector3d& point_mm) {
  return PointSegmentDistance(point_mm, capsule.a_mm, capsule.b_mm) < capsule.radius_mm;
}

bool SegmentHitsCapsule(const Eigen::Vector3d& from_mm,
                        const Eigen::Vector3d& to_mm,
                        const Capsule& capsule) {
  return SegmentSegmentDistance(from_mm, to_mm, capsule.a_mm, capsule.b_mm) < capsule.radius_mm;
}

BodyModel::BodyModel(double stature_mm) : stature_mm_(stature_mm), scale_(stature_mm / kReferenceStatureMm) {
  THROW_CHECK_GE(stature_mm, 500.0, "stature (mm)");
  THROW_CHECK_LE(stature_mm, 2500.0, "stature (mm)");
}

double BodyModel::standing_pelvis_height_mm() const {
  return (kAnkleHeight + kShin + kThigh + kHipBelowPelvis) * scale_;
}
double BodyModel::thigh_length_mm() const { return kThigh * scale_; }
double BodyModel::shin_length_mm() const { return kShin * scale_; }
double BodyModel::ankle_height_mm() const { return kAnkleHeight * scale_; }

JointPositions BodyModel::Joints(const ArticulatedPose& pose) const {
  const double s = scale_;
  Eigen::Vector3d pelvis = pose.pelvis_mm;
  if (pelvis.z() == 0.0) pelvis.z() = standing_pelvis_height_mm();

  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d forward(std::cos(pose.heading_rad), std::sin(pose.heading_rad), 0.0);
  const Eigen::Vector3d left = up.cross(forward);
  // Trunk frame: leaned forward about the left axis.
  const double cl = std::cos(pose.trunk_lean_rad);
  const double sl = std::sin(pose.trunk_lean_rad);
  const Eigen::Vector3d trunk_up = cl * up + sl * forward;
  const Eigen::Vector3d trunk_forward = cl * forward - sl * up;

  auto trunk = [&](const Offset& o, double side) {
    return pelvis + s * (o.forward * trunk_forward + side * o.left * left + o.up * trunk_up);
  };

  JointPositions j;
  auto set = [&](JointId id, const Eigen::Vector3d& p) { j[Index(id)] = p; };
  set(JointId::kPelvis, pelvis);
  set(JointId::kSpineNavel, trunk(kSpineNavel, 1.0));
  set(JointId::kSpineChest, trunk(kSpineChest, 1.0));
  set(JointId::kNeck, trunk(kNeck, 1.0));
  const Eigen::Vector3d head = trunk(kHead, 1.0);
  set(JointId::kHead, head);
  auto face = [&](const Offset& o, double side) {
    return head + s * (o.forward * trunk_forward + side * o.left * left + o.up * trunk_up);
  };
  set(JointId::kNose, face(kNose, 1.0));
  set(JointId::kEyeLeft, face(kEye, 1.0));
  set(JointId::kEyeRight, face(kEye, -1.0));
  set(JointId::kEarLeft, face(kEar, 1.0));
  set(JointId::kEarRight, face(kEar, -1.0));

  // Arms (side 0 = left: +left axis).
  const JointId clavicle_ids[2] = {JointId::kClavicleLeft, JointId::kClavicleRight};
  const JointId shoulder_ids[2] = {JointId::kShoulderLeft, JointId::kShoulderRight};
  const JointId elbow_ids[2] = {JointId::kElbowLeft, JointId::kElbowRight};
  const JointId wrist_ids[2] = {JointId::kWristLeft, JointId::kWristRight};
  const JointId hand_ids[2] = {JointId::kHandLeft, JointId::kHandRight};
  const JointId tip_ids[2] = {JointId::kHandtipLeft, JointId::kHandtipRight};
  const JointId thumb_ids[2] = {JointId::kThumbLeft, JointId::kThumbRight};
  for (int side = 0; side < 2; ++side) {
    const double sign = side == 0 ? 1.0 : -1.0;
    set(clavicle_ids[side], trunk(kClavicle, sign));
    const Eigen::Vector3d shoulder = trunk(kShoulder, sign);
    set(shoulder_ids[side], shoulder);
    // Abduction about the trunk's forward axis (away from the body), then flexion about the left axis.
    const Eigen::Matrix3d abduction =
        Eigen::AngleAxisd(sign * pose.shoulder_abduction_rad[side], trunk_forward).toRotationMatrix();
    const Eigen::Matrix3d flexion =
        Eigen::AngleAxisd(-pose.shoulder_flexion_rad[side], left).toRotationMatrix();
    const Eigen::Matrix3d arm = flexion * abduction;
    const Eigen::Vector3d upper_dir = arm * (-trunk_up);
    const Eigen::Vector3d elbow = shoulder + s * kUpperArm * upper_dir;
    const Eigen::Matrix3d elbow_rotation =
        Eigen::AngleAxisd(-pose.elbow_flexion_rad[side], arm * left).toRotationMatrix();
    const Eigen::Vector3d fore_dir = elbow_rotation * upper_dir;
    const Eigen::Vector3d thumb_side = elbow_rotation * arm * trunk_forward;
    const Eigen::Vector3d wrist = elbow + s * kForearm * fore_dir;
    set(elbow_ids[side], elbow);
    set(wrist_ids[side], wrist);
    set(hand_ids[side], wrist + s * kWristToHand * fore_dir);
    set(tip_ids[side], wrist + s * kWristToHandtip * fore_dir);
    set(thumb_ids[side], wrist + s * (kThumbAlong * fore_dir + kThumbSide * thumb_side));
  }

  // Legs, from the (unleaned) pelvis.
  const JointId hip_ids[2] = {JointId::kHipLeft, JointId::kHipRight};
  const JointId knee_ids[2] = {JointId::kKneeLeft, JointId::kKneeRight};
  const JointId ankle_ids[2] = {JointId::kAnkleLeft, JointId::kAnkleRight};
  const JointId foot_ids[2] = {JointId::kFootLeft, JointId::kFootRight};
  for (int side = 0; side < 2; ++side) {
    const double sign = side == 0 ? 1.0 : -1.0;
    const Eigen::Vector3d hip = pelvis + s * (sign * kHipHalfWidth * left - kHipBelowPelvis * up);
    const Eigen::Matrix3d abduction =
        Eigen::AngleAxisd(sign * pose.hip_abduction_rad[side], forward).toRotationMatrix();
    const Eigen::Matrix3d flexion = Eigen::AngleAxisd(-pose.hip_flexion_rad[side], left).toRotationMatrix();
    const Eigen::Matrix3d leg = flexion * abduction;
    const Eigen::Vector3d thigh_dir = leg * (-up);
    const Eigen::Vector3d knee = hip + s * kThigh * thigh_dir;
    const Eigen::Vector3d shin_dir =
        Eigen::AngleAxisd(pose.knee_flexion_rad[side], leg * left).toRotationMatrix() * thigh_dir;
    const Eigen::Vector3d ankle = knee + s * kShin * shin_dir;
    set(hip_ids[side], hip);
    set(knee_ids[side], knee);
    set(ankle_ids[side], ankle);
    set(foot_ids[side], ankle + s * (kFootForward * forward - kFootDown * up));
  }
  return j;
}

std::vector<Capsule> BodyModel::Capsules(const JointPositions& joints) const {
  const double s = scale_;
  auto p = [&](JointId id) { return joints[Index(id)]; };
  auto bit = [](JointId id) { return std::uint32_t{1} << Index(id); };
  // Joints inside the trunk: the person's own limbs do not hide them (a forearm in front of the belly
  // or the top of the near thigh does not hide the pelvis from the tracker).
  const std::uint32_t trunk = bit(JointId::kPelvis) | bit(JointId::kSpineNavel) | bit(JointId::kSpineChest) |
                              bit(JointId::kNeck) | bit(JointId::kClavicleLeft) |
                              bit(JointId::kClavicleRight);
  const std::uint32_t hips = bit(JointId::kHipLeft) | bit(JointId::kHipRight);
  std::vector<Capsule> out;
  out.reserve(kNumBodyCapsules);
  auto add = [&](JointId a, JointId b, double radius, std::uint32_t owned) {
    out.push_back({p(a), p(b), radius * s, owned});
  };
  add(JointId::kPelvis, JointId::kSpineNavel, kPelvisRadius, trunk | hips);
  add(JointId::kSpineNavel, JointId::kSpineChest, kAbdomenRadius, trunk | hips);
  add(JointId::kSpineChest, JointId::kNeck, kChestRadius, trunk | hips);
  add(JointId::kNeck, JointId::kHead, kNeckRadius, trunk | bit(JointId::kHead));
  // Head sphere: between the ears, moved towards the nose. The face joints lie outside it (so the
  // back of the head hides them); the HEAD joint is inferred from the skull.
  const Eigen::Vector3d mid_ears = 0.5 * (p(JointId::kEarLeft) + p(JointId::kEarRight));
  const Eigen::Vector3d head_centre = mid_ears + 0.3 * (p(JointId::kNose) - mid_ears);
  out.push_back({head_centre, head_centre, kHeadRadius * s, bit(JointId::kHead) | bit(JointId::kNeck)});
  add(JointId::kHipLeft, JointId::kKneeLeft, kThighRadius, trunk);
  add(JointId::kHipRight, JointId::kKneeRight, kThighRadius, trunk);
  add(JointId::kKneeLeft, JointId::kAnkleLeft, kShinRadius, trunk);
  add(JointId::kKneeRight, JointId::kAnkleRight, kShinRadius, trunk);
  add(JointId::kAnkleLeft, JointId::kFootLeft, kFootRadius, trunk);
  add(JointId::kAnkleRight, JointId::kFootRight, kFootRadius, trunk);
  add(JointId::kShoulderLeft, JointId::kElbowLeft, kUpperArmRadius, trunk | hips);
  add(JointId::kShoulderRight, JointId::kElbowRight, kUpperArmRadius, trunk | hips);
  add(JointId::kElbowLeft, JointId::kWristLeft, kForearmRadius, trunk | hips);
  add(JointId::kElbowRight, JointId::kWristRight, kForearmRadius, trunk | hips);
  add(JointId::kWristLeft, JointId::kHandtipLeft, kHandRadius, trunk | hips);
  add(JointId::kWristRight, JointId::kHandtipRight, kHandRadius, trunk | hips);
  return out;
}

std::array<Eigen::Quaternionf, kNumJoints> JointOrientations(
    const std::array<Eigen::Vector3f, kNumJoints>& joints) {
  auto p = [&](JointId id) { return joints[Index(id)]; };
  Eigen::Vector3f lateral = (p(JointId::kHipLeft) - p(JointId::kHipRight)) +
                            (p(JointId::kShoulderLeft) - p(JointId::kShoulderRight));
  if (lateral.squaredNorm() < 1e-6f) lateral = Eigen::Vector3f::UnitX();
  lateral.normalize();
  std::array<Eigen::Quaternionf, kNumJoints> out;
  for (int i = 0; i < kNumJoints; ++i) {
    const BoneRef bone = kOrientationBones[i];
    Eigen::Vector3f x = p(bone.to) - p(bone.from);
    if (x.squaredNorm() < 1e-6f) {
      out[i] = Eigen::Quaternionf::Identity();
      continue;
    }
    x.normalize();
    Eigen::Vector3f z = lateral - lateral.dot(x) * x;
    if (z.squaredNorm() < 1e-6f) {
      // Bone along the lateral axis: any perpendicular.
      z = x.unitOrthogonal();
    }
    z.normalize();
    const Eigen::Vector3f y = z.cross(x);
    Eigen::Matrix3f r;
    r.col(0) = x;
    r.col(1) = y;
    r.col(2) = z;
    out[i] = Eigen::Quaternionf(r).normalized();
  }
  return out;
}

Eigen::Vector3d FacingDirection(const JointPositions& joints) {
  auto p = [&](JointId id) { return joints[Index(id)]; };
  Eigen::Vector3d lateral = (p(JointId::kHipLeft) - p(JointId::kHipRight)) +
                            (p(JointId::kShoulderLeft) - p(JointId::kShoulderRight));
  lateral.z() = 0.0;
  if (lateral.squaredNorm() < 1e-9) return Eigen::Vector3d::UnitX();
  lateral.normalize();
  // forward = left x up.
  return lateral.cross(Eigen::Vector3d::UnitZ()).normalized();
}

}  // namespace kinmocap
