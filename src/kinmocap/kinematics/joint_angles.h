// File: joint_angles.h
// -----------------------------------------------------------------------------
// The joint angles A-L of Table 2 of the source paper (Jeong, Wang, Shah, "A
// Low-Cost Motion Capture System for Body Tracking using Synchronized Azure
// Kinect DK", 2020), each measured at the middle joint of a k4abt joint triplet
// (docs/azure-kinect.md §8):
//
//   theta = atan2(|p1 x p2|, p1 . p2)  in degrees, 0..180,
//
// with p1, p2 the vectors from the middle joint to the two outer joints. atan2 of the cross and
// dot products is accurate over the whole range; acos(p1.p2 / |p1||p2|) loses about half the
// significant digits near 0 and 180 degrees and needs clamping, and asin(|p1 x p2| / ...) cannot
// tell an obtuse angle from its acute supplement (45 vs 135 degrees) — the quadrant issue the
// paper discusses.
//
// An angle is undefined (std::nullopt; an empty CSV cell) when any of its three joints has
// confidence NONE, or when p1 or p2 has zero length. LOW (predicted) joints still give an angle.
//
// Angles E (1-0-22) and F (1-0-18) are constant for k4abt skeletons: the tracker's pelvis-hip-
// spine geometry is rigid, so both are always the same value (90.0 degrees in the authors' data,
// pitfall P11). They are kept for compatibility with the paper's table and flagged
// `constant_for_k4abt`; do not read them as hip motion.
//
// Example:
//   const JointAngles angles = ComputeJointAngles(body);
//   if (angles[Index(JointAngle::kRightElbow)]) std::cout << *angles[Index(JointAngle::kRightElbow)] << "
//   deg\n"; for (const JointAngleDefinition& d : JointAngleDefinitions()) std::cout << d.letter << " " <<
//   d.name << "\n";
#pragma once

#include "kinmocap/model/fused_body.h"
#include "kinmocap/skeleton/body.h"
#include "kinmocap/skeleton/joints.h"

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <optional>
#include <string_view>

namespace kinmocap {

// The paper's angles in table order (A..L).
enum class JointAngle : std::uint8_t {
  kRightElbow = 0,      // A: 12-13-14
  kLeftElbow = 1,       // B: 5-6-7
  kRightShoulder = 2,   // C: 11-12-13
  kLeftShoulder = 3,    // D: 4-5-6
  kPelvisRightHip = 4,  // E: 1-0-22 (constant for k4abt, P11)
  kPelvisLeftHip = 5,   // F: 1-0-18 (constant for k4abt, P11)
  kRightHip = 6,        // G: 0-22-23
  kLeftHip = 7,         // H: 0-18-19
  kRightKnee = 8,       // I: 22-23-24
  kLeftKnee = 9,        // J: 18-19-20
  kRightAnkle = 10,     // K: 23-24-25
  kLeftAnkle = 11,      // L: 19-20-21
};
inline constexpr int kNumJointAngles = 12;
constexpr int Index(JointAngle angle) { return static_cast<int>(angle); }

struct JointAngleDefinition {
  JointAngle angle;
  char letter;              // 'A'..'L' as in the paper's Table 2
  std::string_view name;    // snake_case, e.g. "right_elbow" (CSV column names)
  JointId outer_first;      // p1 = outer_first - middle
  JointId middle;           // where the angle is measured
  JointId outer_second;     // p2 = outer_second - middle
  bool constant_for_k4abt;  // E and F: fixed by the skeleton model (P11)
};

// The 12 definitions in table order (index = Index(JointAngle)).
const std::array<JointAngleDefinition, kNumJointAngles>& JointAngleDefinitions();
const JointAngleDefinition& Definition(JointAngle angle);
// 'A'..'L' (upper or lower case) -> the angle; nullopt otherwise.
std::optional<JointAngle> JointAngleFromLetter(char letter);

// Angle between two vectors, degrees in [0, 180], by atan2(|a x b|, a . b); nullopt when either
// has zero length (or is not finite).
std::optional<double> AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

// Angles of one skeleton, index = Index(JointAngle); nullopt = undefined.
using JointAngles = std::array<std::optional<double>, kNumJointAngles>;

// BodyT: anything with joint(JointId) returning a joint with position_mm (Eigen 3-vector) and
// confidence (Body, FusedBody).
template <typename BodyT>
std::optional<double> ComputeJointAngleDeg(const BodyT& body, JointAngle angle) {
  const JointAngleDefinition& definition = Definition(angle);
  const auto& first = body.joint(definition.outer_first);
  const auto& middle = body.joint(definition.middle);
  const auto& second = body.joint(definition.outer_second);
  if (first.confidence == Confidence::kNone || middle.confidence == Confidence::kNone ||
      second.confidence == Confidence::kNone) {
    return std::nullopt;
  }
  const Eigen::Vector3d m = middle.position_mm.template cast<double>();
  return AngleBetweenDeg(first.position_mm.template cast<double>() - m,
                         second.position_mm.template cast<double>() - m);
}

template <typename BodyT>
JointAngles ComputeJointAnglesOf(const BodyT& body) {
  JointAngles angles;
  for (int a = 0; a < kNumJointAngles; ++a)
    angles[a] = ComputeJointAngleDeg(body, static_cast<JointAngle>(a));
  return angles;
}

// All 12 angles of a tracker body (device frame) or a fused body (master colour frame); the
// angles do not depend on the frame.
JointAngles ComputeJointAngles(const Body& body);
JointAngles ComputeJointAngles(const FusedBody& body);

}  // namespace kinmocap
