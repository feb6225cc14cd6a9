// File: joints.h
// -----------------------------------------------------------------------------
// The 32-joint Azure Kinect body model exactly as the Body Tracking SDK
// (k4abttypes.h, k4abt_joint_id_t) defines it: index, SDK name, parent in the
// kinematic tree and left/right mirror partner. Centre-line joints (PELVIS,
// SPINE_*, NECK, HEAD, NOSE) are their own mirror.
//
// Example:
//   for (JointId j : AllJoints()) {
//     std::cout << JointName(j) << " parent " << JointName(JointParent(j)) << "\n";
//   }
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace kinmocap {

inline constexpr int kNumJoints = 32;  // K4ABT_JOINT_COUNT

enum class JointId : std::uint8_t {
  kPelvis = 0,
  kSpineNavel = 1,
  kSpineChest = 2,
  kNeck = 3,
  kClavicleLeft = 4,
  kShoulderLeft = 5,
  kElbowLeft = 6,
  kWristLeft = 7,
  kHandLeft = 8,
  kHandtipLeft = 9,
  kThumbLeft = 10,
  kClavicleRight = 11,
  kShoulderRight = 12,
  kElbowRight = 13,
  kWristRight = 14,
  kHandRight = 15,
  kHandtipRight = 16,
  kThumbRight = 17,
  kHipLeft = 18,
  kKneeLeft = 19,
  kAnkleLeft = 20,
  kFootLeft = 21,
  kHipRight = 22,
  kKneeRight = 23,
  kAnkleRight = 24,
  kFootRight = 25,
  kHead = 26,
  kNose = 27,
  kEyeLeft = 28,
  kEarLeft = 29,
  kEyeRight = 30,
  kEarRight = 31,
};

constexpr int Index(JointId joint) { return static_cast<int>(joint); }
constexpr JointId JointFromIndex(int index) { return static_cast<JointId>(index); }

// All 32 joints in SDK index order.
const std::array<JointId, kNumJoints>& AllJoints();

// SDK name, e.g. "PELVIS", "SPINE_NAVEL", "EAR_RIGHT".
std::string_view JointName(JointId joint);
// Inverse of JointName (exact, upper case); also accepts the Docs' spelling "SPINE_NAVAL".
std::optional<JointId> JointFromName(std::string_view name);

// Parent in the SDK kinematic tree; PELVIS (the root) has no parent.
std::optional<JointId> JointParent(JointId joint);
// Left/right mirror partner (itself for centre-line joints).
JointId JointMirror(JointId joint);
bool IsCentreLine(JointId joint);

// Joint confidence (k4abt_joint_confidence_level_t). Ordered: NONE < LOW < MEDIUM < HIGH.
// The current SDK never emits HIGH: MEDIUM is the top level in practice.
enum class Confidence : std::uint8_t {
  kNone = 0,    // out of range / not tracked
  kLow = 1,     // predicted (occluded)
  kMedium = 2,  // observed
  kHigh = 3,    // placeholder in the SDK, never emitted
};
inline constexpr int kNumConfidenceLevels = 4;

std::string_view ConfidenceName(Confidence confidence);  // "NONE", "LOW", "MEDIUM", "HIGH"
std::optional<Confidence> ConfidenceFromInt(int value);  // 0..3, else nullopt

// The 31 bones (parent, child) of the SDK tree, in child index order.
struct Bone {
  JointId parent;
  JointId child;
};
const std::array<Bone, kNumJoints - 1>& Bones();

}  // namespace kinmocap
