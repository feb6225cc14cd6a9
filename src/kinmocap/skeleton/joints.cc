#include "kinmocap/skeleton/joints.h"

namespace kinmocap {
namespace {

struct JointInfo {
  std::string_view name;
  int parent;  // -1 for the root
  int mirror;
};

// k4abttypes.h / Docs body-joints.md.
constexpr std::array<JointInfo, kNumJoints> kJointTable = {{
    {"PELVIS", -1, 0},         {"SPINE_NAVEL", 0, 1},    {"SPINE_CHEST", 1, 2},  {"NECK", 2, 3},
    {"CLAVICLE_LEFT", 2, 11},  {"SHOULDER_LEFT", 4, 12}, {"ELBOW_LEFT", 5, 13},  {"WRIST_LEFT", 6, 14},
    {"HAND_LEFT", 7, 15},      {"HANDTIP_LEFT", 8, 16},  {"THUMB_LEFT", 7, 17},  {"CLAVICLE_RIGHT", 2, 4},
    {"SHOULDER_RIGHT", 11, 5}, {"ELBOW_RIGHT", 12, 6},   {"WRIST_RIGHT", 13, 7}, {"HAND_RIGHT", 14, 8},
    {"HANDTIP_RIGHT", 15, 9},  {"THUMB_RIGHT", 14, 10},  {"HIP_LEFT", 0, 22},    {"KNEE_LEFT", 18, 23},
    {"ANKLE_LEFT", 19, 24},    {"FOOT_LEFT", 20, 25},    {"HIP_RIGHT", 0, 18},   {"KNEE_RIGHT", 22, 19},
    {"ANKLE_RIGHT", 23, 20},   {"FOOT_RIGHT", 24, 21},   {"HEAD", 3, 26},        {"NOSE", 26, 27},
    {"EYE_LEFT", 26, 30},      {"EAR_LEFT", 26, 31},     {"EYE_RIGHT", 26, 28},  {"EAR_RIGHT", 26, 29},
}};

constexpr std::array<JointId, kNumJoints> MakeAllJoints() {
  std::array<JointId, kNumJoints> out{};
  for (int i = 0; i < kNumJoints; ++i) out[i] = JointFromIndex(i);
  return out;
}

constexpr std::array<Bone, kNumJoints - 1> MakeBones() {
  std::array<Bone, kNumJoints - 1> out{};
  for (int i = 1; i < kNumJoints; ++i)
    out[i - 1] = {JointFromIndex(kJointTable[i].parent), JointFromIndex(i)};
  return out;
}

}  // namespace

const std::array<JointId, kNumJoints>& AllJoints() {
  static constexpr std::array<JointId, kNumJoints> kAll = MakeAllJoints();
  return kAll;
}

std::string_view JointName(JointId joint) { return kJointTable[Index(joint)].name; }

std::optional<JointId> JointFromName(std::string_view name) {
  if (name == "SPINE_NAVAL") return JointId::kSpineNavel;
  for (int i = 0; i < kNumJoints; ++i) {
    if (kJointTable[i].name == name) return JointFromIndex(i);
  }
  return std::nullopt;
}

std::optional<JointId> JointParent(JointId joint) {
  const int parent = kJointTable[Index(joint)].parent;
  if (parent < 0) return std::nullopt;
  return JointFromIndex(parent);
}

JointId JointMirror(JointId joint) { return JointFromIndex(kJointTable[Index(joint)].mirror); }

bool IsCentreLine(JointId joint) { return JointMirror(joint) == joint; }

std::string_view ConfidenceName(Confidence confidence) {
  switch (confidence) {
    case Confidence::kNone:
      return "NONE";
    case Confidence::kLow:
      return "LOW";
    case Confidence::kMedium:
      return "MEDIUM";
    case Confidence::kHigh:
      return "HIGH";
  }
  return "INVALID";
}

std::optional<Confidence> ConfidenceFromInt(int value) {
  if (value < 0 || value > 3) return std::nullopt;
  return static_cast<Confidence>(value);
}

const std::array<Bone, kNumJoints - 1>& Bones() {
  static constexpr std::array<Bone, kNumJoints - 1> kBones = MakeBones();
  return kBones;
}

}  // namespace kinmocap
