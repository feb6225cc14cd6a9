#include "kinmocap/kinematics/clinical_angles.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace kinmocap {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
constexpr double kStraightKneeDeg = 10.0;  // below: the thigh's Z is the shank's
constexpr double kBentKneeDeg = 20.0;      // above: the thigh's Z is the hip-knee-ankle plane's normal
constexpr double kMinElevationForPlaneDeg = 10.0;
constexpr double kDegenerate = 1e-6;

struct Joints {
  const std::array<Vector3d, kNumJoints>& p;
  const std::array<bool, kNumJoints>& known;
  bool Have(std::initializer_list<JointId> ids) const {
    return std::all_of(ids.begin(), ids.end(), [&](JointId j) { return known[Index(j)]; });
  }
  const Vector3d& operator[](JointId j) const { return p[Index(j)]; }
};

constexpr int kAxisX = 0;
constexpr int kAxisZ = 2;

// Columns X, Y, Z from a long axis Y and a hint for X or Z (`hint_axis`), made orthogonal to Y; the third
// axis completes the right-handed frame (X = Y x Z, Z = X x Y). nullopt when degenerate.
std::optional<Matrix3d> FrameFromY(const Vector3d& y_axis, const Vector3d& hint, int hint_axis) {
  if (y_axis.norm() < kDegenerate) return std::nullopt;
  const Vector3d y = y_axis.normalized();
  const Vector3d orthogonal = hint - hint.dot(y) * y;
  if (orthogonal.norm() < kDegenerate) return std::nullopt;
  Matrix3d frame;
  frame.col(1) = y;
  frame.col(hint_axis) = orthogonal.normalized();
  if (hint_axis == kAxisZ) {
    frame.col(0) = frame.col(1).cross(frame.col(2));
  } else {
    frame.col(2) = frame.col(0).cross(frame.col(1));
  }
  return frame;
}

double AngleDeg(const Vector3d& a, const Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kDegPerRad;
}

struct Side {
  JointId hip, knee, ankle, foot, shoulder, elbow, wrist;
  double mirror;  // +1 right, -1 left: adduction and rotation signs
  ClinicalAngle first;
};

std::optional<Matrix3d> PelvisFrame(const Joints& j) {
  if (!j.Have({JointId::kPelvis, JointId::kHipLeft, JointId::kHipRight, JointId::kSpineChest}))
    return std::nullopt;
  return FrameFromY(
      j[JointId::kSpineChest] - j[JointId::kPelvis], j[JointId::kHipRight] - j[JointId::kHipLeft], kAxisZ);
}

std::optional<Matrix3d> ThoraxFrame(const Joints& j) {
  if (!j.Have({JointId::kSpineNavel, JointId::kNeck, JointId::kClavicleLeft, JointId::kClavicleRight})) {
    return std::nullopt;
  }
  return FrameFromY(j[JointId::kNeck] - j[JointId::kSpineNavel],
                    j[JointId::kClavicleRight] - j[JointId::kClavicleLeft],
                    kAxisZ);
}

std::optional<Matrix3d> ShankFrame(const Joints& j, const Side& s) {
  if (!j.Have({s.knee, s.ankle, s.foot})) return std::nullopt;
  return FrameFromY(j[s.knee] - j[s.ankle], j[s.foot] - j[s.ankle], kAxisX);
}

std::optional<Matrix3d> ThighFrame(const Joints& j, const Side& s, const std::optional<Matrix3d>& shank) {
  if (!j.Have({s.hip, s.knee, s.ankle})) return std::nullopt;
  const Vector3d up = j[s.hip] - j[s.knee];
  const Vector3d down = j[s.ankle] - j[s.knee];
  const double bend_deg = 180.0 - AngleDeg(up, down);
  const Vector3d plane_normal = up.cross(down);  // points right for a knee bending backward
  const double w = std::clamp((bend_deg - kStraightKneeDeg) / (kBentKneeDeg - kStraightKneeDeg), 0.0, 1.0);
  Vector3d z_hint = Vector3d::Zero();
  if (w > 0.0 && plane_normal.norm() > kDegenerate) z_hint += w * plane_normal.normalized();
  if (w < 1.0) {
    if (!shank) return std::nullopt;
    z_hint += (1.0 - w) * shank->col(2);
  }
  return FrameFromY(up, z_hint, kAxisZ);
}

// The Z-X-Y Cardan angles (degrees) of `distal` in `proximal`: R = Rz(a) Rx(b) Ry(c), returned (a, b, c).
Vector3d CardanZxy(const Matrix3d& proximal, const Matrix3d& distal) {
  const Matrix3d r = proximal.transpose() * distal;
  const double b = std::asin(std::clamp(r(2, 1), -1.0, 1.0));
  const double a = std::atan2(-r(0, 1), r(1, 1));
  const double c = std::atan2(-r(2, 0), r(2, 2));
  return Vector3d(a, b, c) * kDegPerRad;
}

void ComputeSide(const Joints& j,
                 const Side& s,
                 const std::optional<Matrix3d>& pelvis,
                 const std::optional<Matrix3d>& thorax,
                 ClinicalAngles* out) {
  auto set = [&](int k, double value) { (*out)[Index(s.first) + k] = value; };
  const std::optional<Matrix3d> shank = ShankFrame(j, s);
  const std::optional<Matrix3d> thigh = ThighFrame(j, s, shank);
  if (pelvis && thigh) {
    const Vector3d hip = CardanZxy(*pelvis, *thigh);
    set(0, hip[0]);
    set(1, s.mirror * hip[1]);
    set(2, s.mirror * hip[2]);
  }
  if (thigh && shank) {
    set(3, -CardanZxy(*thigh, *shank)[0]);  // the shank turning backward about the thigh's Z is flexion
  } else if (j.Have({s.hip, s.knee, s.ankle})) {
    set(3, 180.0 - AngleDeg(j[s.hip] - j[s.knee], j[s.ankle] - j[s.knee]));  // unsigned without a foot
  }
  if (j.Have({s.knee, s.ankle, s.foot}))
    set(4, 90.0 - AngleDeg(j[s.knee] - j[s.ankle], j[s.foot] - j[s.ankle]));
  if (j.Have({s.shoulder, s.elbow, s.wrist})) {
    set(5, 180.0 - AngleDeg(j[s.shoulder] - j[s.elbow], j[s.wrist] - j[s.elbow]));
  }
  if (thorax && j.Have({s.shoulder, s.elbow})) {
    const Vector3d humerus = thorax->transpose() * (j[s.elbow] - j[s.shoulder]);
    if (humerus.norm() > kDegenerate) {
      const double elevation = AngleDeg(humerus, Vector3d(0.0, -1.0, 0.0));
      set(6, elevation);
      if (elevation >= kMinElevationForPlaneDeg)
        set(7, std::atan2(humerus.x(), s.mirror * humerus.z()) * kDegPerRad);
    }
  }
}

}  // namespace

std::string_view ClinicalAngleName(ClinicalAngle angle) {
  static constexpr std::array<std::string_view, kNumClinicalAngles> kNames = {
      "hip_flexion_left",
      "hip_adduction_left",
      "hip_internal_rotation_left",
      "knee_flexion_left",
      "ankle_dorsiflexion_left",
      "elbow_flexion_left",
      "shoulder_elevation_left",
      "shoulder_plane_of_elevation_left",
      "hip_flexion_right",
      "hip_adduction_right",
      "hip_internal_rotation_right",
      "knee_flexion_right",
      "ankle_dorsiflexion_right",
      "elbow_flexion_right",
      "shoulder_elevation_right",
      "shoulder_plane_of_elevation_right"};
  return kNames[Index(angle)];
}

ClinicalAngles ComputeClinicalAngles(const std::array<Eigen::Vector3d, kNumJoints>& position_mm,
                                     const std::array<bool, kNumJoints>& known) {
  const Joints j{position_mm, known};
  ClinicalAngles out{};
  const std::optional<Matrix3d> pelvis = PelvisFrame(j);
  const std::optional<Matrix3d> thorax = ThoraxFrame(j);
  ComputeSide(j,
              {JointId::kHipLeft,
               JointId::kKneeLeft,
               JointId::kAnkleLeft,
               JointId::kFootLeft,
               JointId::kShoulderLeft,
               JointId::kElbowLeft,
               JointId::kWristLeft,
               -1.0,
               ClinicalAngle::kHipFlexionLeft},
              pelvis,
              thorax,
              &out);
  ComputeSide(j,
              {JointId::kHipRight,
               JointId::kKneeRight,
               JointId::kAnkleRight,
               JointId::kFootRight,
               JointId::kShoulderRight,
               JointId::kElbowRight,
               JointId::kWristRight,
               1.0,
               ClinicalAngle::kHipFlexionRight},
              pelvis,
              thorax,
              &out);
  return out;
}

}  // namespace kinmocap
