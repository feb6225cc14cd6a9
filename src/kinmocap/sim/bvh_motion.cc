#include "kinmocap/sim/bvh_motion.h"

#include "kinmocap/util/check.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace kinmocap {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
// Stature of the reference body the face/hand offsets below were measured on (k4abt output of a
// ~1.75 m subject, docs/simulator.md §2).
constexpr double kReferenceStatureMm = 1750.0;
// Ankle joint height of the reference body as a fraction of stature (80 mm of 1750 mm).
constexpr double kAnkleFraction = 80.0 / 1750.0;

// BVH axes (Y up, Z forward of the rest pose, X the subject's left) -> world (Z up, X forward, Y left):
// world = (z, x, y) of the BVH vector. A cyclic permutation, so a proper rotation.
Eigen::Vector3d BvhToWorld(const Eigen::Vector3d& v) { return Eigen::Vector3d(v.z(), v.x(), v.y()); }

struct CmuJoints {
  int hips, left_hip, left_knee, left_ankle, left_toe, right_hip, right_knee, right_ankle, right_toe;
  int chest, chest2, neck, head, left_shoulder, left_elbow, left_wrist, right_shoulder, right_elbow,
      right_wrist;
  int left_hand, right_hand;  // optional (lhand / rhand); fall back to the wrists
};

StatusOr<int> Require(const BvhMotion& motion, std::string_view name, std::string_view azure_joint) {
  const int index = motion.FindJoint(name);
  if (index < 0) {
    return InvalidArgumentError("BVH has no joint '" + std::string(name) + "' (needed for " +
                                std::string(azure_joint) + "); expected the CMU joint names");
  }
  return index;
}

StatusOr<CmuJoints> FindCmuJoints(const BvhMotion& motion) {
  CmuJoints j{};
  KINMOCAP_ASSIGN_OR_RETURN(j.hips, Require(motion, "Hips", "PELVIS"));
  KINMOCAP_ASSIGN_OR_RETURN(j.left_hip, Require(motion, "LeftHip", "HIP_LEFT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.left_knee, Require(motion, "LeftKnee", "KNEE_LEFT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.left_ankle, Require(motion, "LeftAnkle", "ANKLE_LEFT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.left_toe, Require(motion, "LeftToe", "FOOT_LEFT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.right_hip, Require(motion, "RightHip", "HIP_RIGHT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.right_knee, Require(motion, "RightKnee", "KNEE_RIGHT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.right_ankle, Require(motion, "RightAnkle", "ANKLE_RIGHT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.right_toe, Require(motion, "RightToe", "FOOT_RIGHT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.chest, Require(motion, "Chest", "SPINE_NAVEL"));
  KINMOCAP_ASSIGN_OR_RETURN(j.chest2, Require(motion, "Chest2", "SPINE_CHEST"));
  KINMOCAP_ASSIGN_OR_RETURN(j.neck, Require(motion, "Neck", "NECK"));
  KINMOCAP_ASSIGN_OR_RETURN(j.head, Require(motion, "Head", "HEAD"));
  KINMOCAP_ASSIGN_OR_RETURN(j.left_shoulder, Require(motion, "LeftShoulder", "SHOULDER_LEFT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.left_elbow, Require(motion, "LeftElbow", "ELBOW_LEFT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.left_wrist, Require(motion, "LeftWrist", "WRIST_LEFT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.right_shoulder, Require(motion, "RightShoulder", "SHOULDER_RIGHT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.right_elbow, Require(motion, "RightElbow", "ELBOW_RIGHT"));
  KINMOCAP_ASSIGN_OR_RETURN(j.right_wrist, Require(motion, "RightWrist", "WRIST_RIGHT"));
  j.left_hand = motion.FindJoint("lhand");
  if (j.left_hand < 0) j.left_hand = j.left_wrist;
  j.right_hand = motion.FindJoint("rhand");
  if (j.right_hand < 0) j.right_hand = j.right_wrist;
  return j;
}

// Toe tip: the End Site of the toe joint when present, else the toe joint itself.
Eigen::Vector3d ToeTip(const BvhMotion& motion, const std::vector<BvhJointPose>& poses, int toe) {
  const BvhJoint& joint = motion.joints[toe];
  if (!joint.end_site) return poses[toe].position;
  return poses[toe].position + poses[toe].rotation * *joint.end_site;
}

// The 32 Azure joints of one BVH pose, in BVH units and BVH axes. `face_scale` converts the
// reference-body offsets (mm) into BVH units for this subject.
std::array<Eigen::Vector3d, kNumJoints> AzureFromCmu(const BvhMotion& motion,
                                                     const CmuJoints& c,
                                                     const std::vector<BvhJointPose>& poses,
                                                     double mm_to_units) {
  std::array<Eigen::Vector3d, kNumJoints> out;
  auto at = [&](int index) { return poses[index].position; };
  auto set = [&](JointId id, const Eigen::Vector3d& p) { out[Index(id)] = p; };
  set(JointId::kPelvis, at(c.hips));
  set(JointId::kSpineNavel, at(c.chest));
  set(JointId::kSpineChest, at(c.chest2));
  set(JointId::kNeck, at(c.neck));
  set(JointId::kHead, at(c.head));
  // Clavicles: a quarter of the way from the neck to the shoulder (k4abt's clavicle joints sit ~50 mm
  // from the neck; CMU has no separate clavicle point: its collar joint coincides with Chest2).
  set(JointId::kClavicleLeft, 0.75 * at(c.neck) + 0.25 * at(c.left_shoulder));
  set(JointId::kClavicleRight, 0.75 * at(c.neck) + 0.25 * at(c.right_shoulder));
  set(JointId::kShoulderLeft, at(c.left_shoulder));
  set(JointId::kElbowLeft, at(c.left_elbow));
  set(JointId::kWristLeft, at(c.left_wrist));
  set(JointId::kShoulderRight, at(c.right_shoulder));
  set(JointId::kElbowRight, at(c.right_elbow));
  set(JointId::kWristRight, at(c.right_wrist));
  set(JointId::kHipLeft, at(c.left_hip));
  set(JointId::kKneeLeft, at(c.left_knee));
  set(JointId::kAnkleLeft, at(c.left_ankle));
  set(JointId::kFootLeft, ToeTip(motion, poses, c.left_toe));
  set(JointId::kHipRight, at(c.right_hip));
  set(JointId::kKneeRight, at(c.right_knee));
  set(JointId::kAnkleRight, at(c.right_ankle));
  set(JointId::kFootRight, ToeTip(motion, poses, c.right_toe));

  // Hands, from the hand orientation. In the CMU rest pose the hand points along its local -Y
  // (LFingers offset (0, -0.66, 0)) with the thumb towards local +Z (LThumb end site (0, -0.54, 0.54)).
  auto hand = [&](int hand_joint, int wrist, JointId hand_id, JointId tip_id, JointId thumb_id) {
    const Eigen::Matrix3d& r = poses[hand_joint].rotation;
    const Eigen::Vector3d along = r * Eigen::Vector3d(0, -1, 0);
    const Eigen::Vector3d thumb_side = r * Eigen::Vector3d(0, 0, 1);
    const Eigen::Vector3d w = at(wrist);
    set(hand_id, w + along * (100.0 * mm_to_units));
    set(tip_id, w + along * (215.0 * mm_to_units));
    set(thumb_id, w + (along * 95.0 + thumb_side * 100.0) * mm_to_units);
  };
  hand(c.left_hand, c.left_wrist, JointId::kHandLeft, JointId::kHandtipLeft, JointId::kThumbLeft);
  hand(c.right_hand, c.right_wrist, JointId::kHandRight, JointId::kHandtipRight, JointId::kThumbRight);

  // Face, from the head orientation: CMU head local axes are +X left, +Y up, +Z forward. Offsets
  // (forward, left, up) in mm of the reference body, measured on real k4abt output (docs/simulator.md).
  const Eigen::Matrix3d& head_rotation = poses[c.head].rotation;
  auto face = [&](JointId id, double forward, double left, double up) {
    set(id, at(c.head) + head_rotation * (Eigen::Vector3d(left, up, forward) * mm_to_units));
  };
  face(JointId::kNose, 170.0, 0.0, 40.0);
  face(JointId::kEyeLeft, 135.0, 30.0, 80.0);
  face(JointId::kEyeRight, 135.0, -30.0, 80.0);
  face(JointId::kEarLeft, 0.0, 90.0, 72.0);
  face(JointId::kEarRight, 0.0, -90.0, 72.0);
  return out;
}

}  // namespace

std::string_view BvhChannelName(BvhChannel channel) {
  switch (channel) {
    case BvhChannel::kXposition:
      return "Xposition";
    case BvhChannel::kYposition:
      return "Yposition";
    case BvhChannel::kZposition:
      return "Zposition";
    case BvhChannel::kXrotation:
      return "Xrotation";
    case BvhChannel::kYrotation:
      return "Yrotation";
    case BvhChannel::kZrotation:
      return "Zrotation";
  }
  return "Xposition";
}

std::optional<BvhChannel> BvhChannelFromName(std::string_view name) {
  for (BvhChannel c : {BvhChannel::kXposition,
                       BvhChannel::kYposition,
                       BvhChannel::kZposition,
                       BvhChannel::kXrotation,
                       BvhChannel::kYrotation,
                       BvhChannel::kZrotation}) {
    if (BvhChannelName(c) == name) return c;
  }
  return std::nullopt;
}

int BvhMotion::FindJoint(std::string_view name) const {
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

double BvhMotion::Value(int frame, int column) const {
  THROW_CHECK_GE(frame, 0);
  THROW_CHECK_LT(frame, num_frames());
  THROW_CHECK_GE(column, 0);
  THROW_CHECK_LT(column, num_channels);
  return values[static_cast<size_t>(frame) * num_channels + column];
}

std::vector<BvhJointPose> BvhForwardKinematics(const BvhMotion& motion, int frame) {
  THROW_CHECK_GE(frame, -1);
  const int frame_limit = motion.num_frames() > 0 ? motion.num_frames() : 1;
  THROW_CHECK_LT(frame, frame_limit);
  std::vector<BvhJointPose> poses(motion.joints.size());
  const double* row = frame >= 0 ? &motion.values[static_cast<size_t>(frame) * motion.num_channels] : nullptr;
  for (size_t i = 0; i < motion.joints.size(); ++i) {
    const BvhJoint& joint = motion.joints[i];
    Eigen::Vector3d translation = joint.offset;
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    for (size_t k = 0; k < joint.channels.size(); ++k) {
      const double value = row ? row[joint.first_channel + k] : 0.0;
      switch (joint.channels[k]) {
        case BvhChannel::kXposition:
          translation.x() += value;
          break;
        case BvhChannel::kYposition:
          translation.y() += value;
          break;
        case BvhChannel::kZposition:
          translation.z() += value;
          break;
        case BvhChannel::kXrotation:
          rotation =
              rotation * Eigen::AngleAxisd(value * kDegToRad, Eigen::Vector3d::UnitX()).toRotationMatrix();
          break;
        case BvhChannel::kYrotation:
          rotation =
              rotation * Eigen::AngleAxisd(value * kDegToRad, Eigen::Vector3d::UnitY()).toRotationMatrix();
          break;
        case BvhChannel::kZrotation:
          rotation =
              rotation * Eigen::AngleAxisd(value * kDegToRad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
          break;
      }
    }
    if (joint.parent < 0) {
      poses[i].position = translation;
      poses[i].rotation = rotation;
    } else {
      const BvhJointPose& parent = poses[joint.parent];
      poses[i].position = parent.position + parent.rotation * translation;
      poses[i].rotation = parent.rotation * rotation;
    }
  }
  return poses;
}

std::string_view BvhLoopModeName(BvhLoopMode mode) {
  switch (mode) {
    case BvhLoopMode::kHold:
      return "hold";
    case BvhLoopMode::kLoop:
      return "loop";
    case BvhLoopMode::kPingPong:
      return "ping_pong";
  }
  return "hold";
}

std::optional<BvhLoopMode> BvhLoopModeFromName(std::string_view name) {
  for (BvhLoopMode m : {BvhLoopMode::kHold, BvhLoopMode::kLoop, BvhLoopMode::kPingPong}) {
    if (BvhLoopModeName(m) == name) return m;
  }
  return std::nullopt;
}

void BvhMappingOptions::Check() const {
  THROW_CHECK_GT(unit_mm, 0.0, "BVH unit must be positive (mm per BVH unit)");
  THROW_CHECK_LE(unit_mm, 1e4, "BVH unit (mm per BVH unit)");
  THROW_CHECK(scale_to_height_mm == 0.0 || (scale_to_height_mm >= 500.0 && scale_to_height_mm <= 2500.0),
              "scale_to_height_mm must be 0 or in [500, 2500]");
  THROW_CHECK_GE(yaw_deg, -360.0);
  THROW_CHECK_LE(yaw_deg, 360.0);
  THROW_CHECK(std::isfinite(position_mm.x()) && std::isfinite(position_mm.y()), "position_mm must be finite");
  THROW_CHECK_GE(ankle_height_mm, 0.0);
  THROW_CHECK_LE(ankle_height_mm, 300.0);
  THROW_CHECK_GE(start_s, 0.0);
}

std::array<Eigen::Vector3d, kNumJoints> AzureJointTrack::JointsAt(double t_s) const {
  THROW_CHECK(!frames.empty(), "empty joint track");
  if (frames.size() == 1 || frame_time_s <= 0.0) return frames.front();
  const double duration = duration_s();
  double clip_t = std::max(0.0, t_s + start_s);
  switch (loop) {
    case BvhLoopMode::kHold:
      clip_t = std::min(clip_t, duration);
      break;
    case BvhLoopMode::kLoop:
      clip_t = std::fmod(clip_t, duration + frame_time_s);
      break;
    case BvhLoopMode::kPingPong: {
      const double period = 2.0 * duration;
      clip_t = std::fmod(clip_t, period);
      if (clip_t > duration) clip_t = period - clip_t;
      break;
    }
  }
  const double position = clip_t / frame_time_s;
  const size_t last = frames.size() - 1;
  size_t i0 = static_cast<size_t>(std::floor(position));
  double fraction = position - static_cast<double>(i0);
  size_t i1 = i0 + 1;
  if (i0 >= last) {
    if (loop == BvhLoopMode::kLoop) {
      i0 = last;
      i1 = 0;  // the loop closes from the last frame back to the first
      fraction = std::min(1.0, position - static_cast<double>(last));
    } else {
      return frames[last];
    }
  }
  std::array<Eigen::Vector3d, kNumJoints> out;
  for (int j = 0; j < kNumJoints; ++j) out[j] = (1.0 - fraction) * frames[i0][j] + fraction * frames[i1][j];
  return out;
}

const std::vector<std::string>& RequiredCmuBvhJoints() {
  static const std::vector<std::string> kNames = {"Hips",
                                                  "LeftHip",
                                                  "LeftKnee",
                                                  "LeftAnkle",
                                                  "LeftToe",
                                                  "RightHip",
                                                  "RightKnee",
                                                  "RightAnkle",
                                                  "RightToe",
                                                  "Chest",
                                                  "Chest2",
                                                  "Neck",
                                                  "Head",
                                                  "LeftShoulder",
                                                  "LeftElbow",
                                                  "LeftWrist",
                                                  "RightShoulder",
                                                  "RightElbow",
                                                  "RightWrist"};
  return kNames;
}

StatusOr<AzureJointTrack> MapBvhToAzure(const BvhMotion& motion, const BvhMappingOptions& options) {
  options.Check();
  if (motion.num_frames() < 1) return InvalidArgumentError("BVH has no frames");
  if (!(motion.frame_time_s > 0.0)) return InvalidArgumentError("BVH frame time must be positive");
  KINMOCAP_ASSIGN_OR_RETURN(const CmuJoints cmu, FindCmuJoints(motion));

  // Rest-pose stature: head top (Head end site, else the head joint) above the ankles, plus the
  // reference body's ankle height (80 mm of 1750 mm) below them.
  const std::vector<BvhJointPose> rest = BvhForwardKinematics(motion, -1);
  const BvhJoint& head_joint = motion.joints[cmu.head];
  const double head_top =
      (head_joint.end_site ? rest[cmu.head].position + rest[cmu.head].rotation * *head_joint.end_site
                           : rest[cmu.head].position)
          .y();
  const double lowest_ankle = std::min(rest[cmu.left_ankle].position.y(), rest[cmu.right_ankle].position.y());
  const double rest_stature_mm = (head_top - lowest_ankle) * options.unit_mm / (1.0 - kAnkleFraction);
  if (!(rest_stature_mm > 300.0)) {
    return InvalidArgumentError("BVH rest pose has no plausible stature (head not above the ankles)");
  }
  const double scale = options.scale_to_height_mm > 0.0 ? options.scale_to_height_mm / rest_stature_mm : 1.0;
  const double mm_per_unit = options.unit_mm * scale;
  const double stature_mm = rest_stature_mm * scale;
  // Face/hand offsets are given for the reference body: scale them to this subject.
  const double mm_to_units = (stature_mm / kReferenceStatureMm) / mm_per_unit;

  AzureJointTrack track;
  track.frame_time_s = motion.frame_time_s;
  track.loop = options.loop;
  track.start_s = options.start_s;
  track.stature_mm = stature_mm;
  track.frames.resize(motion.num_frames());
  for (int f = 0; f < motion.num_frames(); ++f) {
    const std::vector<BvhJointPose> poses = BvhForwardKinematics(motion, f);
    const std::array<Eigen::Vector3d, kNumJoints> joints = AzureFromCmu(motion, cmu, poses, mm_to_units);
    for (int j = 0; j < kNumJoints; ++j) track.frames[f][j] = BvhToWorld(joints[j]) * mm_per_unit;
  }

  // Centre, rotate about Z, place; optionally put the standing ankle (the 10th percentile of the lower
  // ankle per frame, robust to hops and a few bad frames) at ankle_height_mm.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  if (options.center) {
    for (const auto& frame : track.frames) mean += frame[Index(JointId::kPelvis)].head<2>();
    mean /= static_cast<double>(track.frames.size());
  }
  const Eigen::Matrix3d yaw =
      Eigen::AngleAxisd(options.yaw_deg * kDegToRad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::vector<double> lower_ankle;
  lower_ankle.reserve(track.frames.size());
  for (const auto& frame : track.frames) {
    lower_ankle.push_back(
        std::min(frame[Index(JointId::kAnkleLeft)].z(), frame[Index(JointId::kAnkleRight)].z()));
  }
  const size_t percentile = lower_ankle.size() / 10;
  std::nth_element(lower_ankle.begin(), lower_ankle.begin() + percentile, lower_ankle.end());
  const double standing_ankle_mm = lower_ankle[percentile];
  const double lift_mm = options.ankle_height_mm > 0.0 ? options.ankle_height_mm - standing_ankle_mm : 0.0;
  track.ankle_height_mm = standing_ankle_mm + lift_mm;
  const Eigen::Vector3d shift(options.position_mm.x(), options.position_mm.y(), lift_mm);
  for (auto& frame : track.frames) {
    for (Eigen::Vector3d& p : frame) {
      Eigen::Vector3d centred(p.x() - mean.x(), p.y() - mean.y(), p.z());
      p = yaw * centred + shift;
    }
  }
  return track;
}

}  // namespace kinmocap
