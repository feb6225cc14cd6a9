// File: clinical_angles.h
// -----------------------------------------------------------------------------
// Signed clinical joint angles of a 32-joint skeleton in the ISB conventions:
// Wu et al., "ISB recommendation on definitions of joint coordinate system of
// various joints ... Part I: ankle, hip, and spine", J Biomech 35 (2002) 543-548,
// and "Part II: shoulder, elbow, wrist and hand", J Biomech 38 (2005) 981-992;
// joint coordinate systems after Grood & Suntay (1983). Segment frames are built
// from the skeleton's joints alone (no anatomical landmarks exist in a k4abt
// skeleton), so each is an approximation of the ISB frame, documented here and in
// docs/formats.md "Clinical angles":
//
//   pelvis  origin PELVIS; Z = HIP_LEFT -> HIP_RIGHT (right); Y = toward SPINE_CHEST, orthogonal
//           to Z (superior); X = Y x Z (anterior). The chest, 345 mm up, rather than the navel
//           (190 mm, rigid with the k4abt pelvis): its noise tilts the frame half as much (simulator
//           suite: hip flexion RMSE 2.0-3.0 against 2.4-5.2 degrees), at the price of reading lumbar
//           flexion as pelvic tilt (a back bent forward over still hips lowers the hip flexion).
//   thigh   Y = KNEE -> HIP; Z = the knee's flexion axis, the normal of the hip-knee-ankle plane
//           when the knee is bent by 20 degrees or more, the shank's Z below 10 degrees, blended
//           between (a straight leg has no plane); X = Y x Z.
//   shank   Y = ANKLE -> KNEE; X = toward FOOT, orthogonal to Y (the foot points forward); Z = X x Y.
//   thorax  Y = SPINE_NAVEL -> NECK; Z = CLAVICLE_LEFT -> CLAVICLE_RIGHT orthogonal to Y; X = Y x Z.
//
// Hip (pelvis -> thigh) and knee (thigh -> shank): the Z-X-Y Cardan sequence of the distal frame in
// the proximal one = flexion about the proximal Z, ab/adduction about the floating X, rotation about
// the distal Y. Signs, both sides: hip flexion +, adduction +, internal rotation +; knee flexion +
// (0 = straight, hyperextension -; without a FOOT joint the unsigned 180 - HIP-KNEE-ANKLE angle). The left
// side uses the same frames with adduction and rotation negated (the ISB's mirror rule), so a symmetric pose
// gives equal angles left and right. Ankle: dorsiflexion = 90 - the angle between ANKLE -> KNEE and ANKLE ->
// FOOT (+ = toes up). The k4abt FOOT joint is below the ankle, so a neutral stance reads negative (the
// simulator's body: -11.5 degrees); only changes are clinical. Elbow: flexion = 180 - the angle
// SHOULDER-ELBOW-WRIST (0 = straight). Shoulder (thorax -> humerus, the ISB's Y-X-Y "globe"): elevation = the
// angle between the humerus (SHOULDER -> ELBOW) and the thorax's -Y (0 = hanging, 90 = horizontal); plane of
// elevation = its azimuth about the thorax Y, 0 = out to the side (abduction), +90 = forward (flexion);
// undefined below 10 degrees of elevation, where it is noise. An angle is undefined (nullopt, an empty CSV
// cell) when a joint it needs has confidence NONE or a frame is degenerate (e.g. coincident joints).
//
// Example:
//   const ClinicalAngles angles = ComputeClinicalAngles(fused_body);
//   if (angles[Index(ClinicalAngle::kKneeFlexionLeft)])
//   Plot(*angles[Index(ClinicalAngle::kKneeFlexionLeft)]);
#pragma once

#include "kinmocap/model/fused_body.h"
#include "kinmocap/skeleton/body.h"
#include "kinmocap/skeleton/joints.h"

#include <Eigen/Core>
#include <array>
#include <optional>
#include <string_view>

namespace kinmocap {

enum class ClinicalAngle : std::uint8_t {
  kHipFlexionLeft,
  kHipAdductionLeft,
  kHipInternalRotationLeft,
  kKneeFlexionLeft,
  kAnkleDorsiflexionLeft,
  kElbowFlexionLeft,
  kShoulderElevationLeft,
  kShoulderPlaneLeft,
  kHipFlexionRight,
  kHipAdductionRight,
  kHipInternalRotationRight,
  kKneeFlexionRight,
  kAnkleDorsiflexionRight,
  kElbowFlexionRight,
  kShoulderElevationRight,
  kShoulderPlaneRight,
};
inline constexpr int kNumClinicalAngles = 16;
constexpr int Index(ClinicalAngle angle) { return static_cast<int>(angle); }

// snake_case CSV / MOT column name, e.g. "hip_flexion_left", "shoulder_plane_of_elevation_right".
std::string_view ClinicalAngleName(ClinicalAngle angle);

using ClinicalAngles = std::array<std::optional<double>, kNumClinicalAngles>;  // degrees

// From joint positions (any right-handed frame, mm) and which of them are known.
ClinicalAngles ComputeClinicalAngles(const std::array<Eigen::Vector3d, kNumJoints>& position_mm,
                                     const std::array<bool, kNumJoints>& known);

// BodyT: anything with joint(JointId) returning a joint with position_mm and confidence (Body, FusedBody).
template <typename BodyT>
ClinicalAngles ComputeClinicalAnglesOf(const BodyT& body) {
  std::array<Eigen::Vector3d, kNumJoints> position;
  std::array<bool, kNumJoints> known{};
  for (JointId j : AllJoints()) {
    position[Index(j)] = body.joint(j).position_mm.template cast<double>();
    known[Index(j)] = body.joint(j).confidence != Confidence::kNone && position[Index(j)].allFinite();
  }
  return ComputeClinicalAngles(position, known);
}

}  // namespace kinmocap
