#include "kinmocap/kinematics/joint_angles.h"

#include <cctype>

namespace kinmocap {

const std::array<JointAngleDefinition, kNumJointAngles>& JointAngleDefinitions() {
  using J = JointId;
  static const std::array<JointAngleDefinition, kNumJointAngles> kDefinitions = {{
      {JointAngle::kRightElbow, 'A', "right_elbow", J::kShoulderRight, J::kElbowRight, J::kWristRight, false},
      {JointAngle::kLeftElbow, 'B', "left_elbow", J::kShoulderLeft, J::kElbowLeft, J::kWristLeft, false},
      {JointAngle::kRightShoulder,
       'C',
       "right_shoulder",
       J::kClavicleRight,
       J::kShoulderRight,
       J::kElbowRight,
       false},
      {JointAngle::kLeftShoulder,
       'D',
       "left_shoulder",
       J::kClavicleLeft,
       J::kShoulderLeft,
       J::kElbowLeft,
       false},
      {JointAngle::kPelvisRightHip, 'E', "pelvis_right_hip", J::kSpineNavel, J::kPelvis, J::kHipRight, true},
      {JointAngle::kPelvisLeftHip, 'F', "pelvis_left_hip", J::kSpineNavel, J::kPelvis, J::kHipLeft, true},
      {JointAngle::kRightHip, 'G', "right_hip", J::kPelvis, J::kHipRight, J::kKneeRight, false},
      {JointAngle::kLeftHip, 'H', "left_hip", J::kPelvis, J::kHipLeft, J::kKneeLeft, false},
      {JointAngle::kRightKnee, 'I', "right_knee", J::kHipRight, J::kKneeRight, J::kAnkleRight, false},
      {JointAngle::kLeftKnee, 'J', "left_knee", J::kHipLeft, J::kKneeLeft, J::kAnkleLeft, false},
      {JointAngle::kRightAnkle, 'K', "right_ankle", J::kKneeRight, J::kAnkleRight, J::kFootRight, false},
      {JointAngle::kLeftAnkle, 'L', "left_ankle", J::kKneeLeft, J::kAnkleLeft, J::kFootLeft, false},
  }};
  return kDefinitions;
}

const JointAngleDefinition& Definition(JointAngle angle) { return JointAngleDefinitions()[Index(angle)]; }

std::optional<JointAngle> JointAngleFromLetter(char letter) {
  const char upper = static_cast<char>(std::toupper(static_cast<unsigned char>(letter)));
  if (upper < 'A' || upper >= 'A' + kNumJointAngles) return std::nullopt;
  return static_cast<JointAngle>(upper - 'A');
}

std::optional<double> AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  if (!a.allFinite() || !b.allFinite()) return std::nullopt;
  if (a.squaredNorm() == 0.0 || b.squaredNorm() == 0.0) return std::nullopt;
  return std::atan2(a.cross(b).norm(), a.dot(b)) * (180.0 / M_PI);
}

JointAngles ComputeJointAngles(const Body& body) { return ComputeJointAnglesOf(body); }
JointAngles ComputeJointAngles(const FusedBody& body) { return ComputeJointAnglesOf(body); }

}  // namespace kinmocap
