// File: skeleton_fit.h
// -----------------------------------------------------------------------------
// A rigged skeleton animation fitted to joint positions: the 32-joint SDK tree
// (skeleton/joints.h) rooted at the pelvis, with one rest pose and bone lengths
// fixed for the whole take, and per frame the root position and one local
// rotation per joint — what a BVH file (io/bvh_writer.h) or an FBX armature
// holds. Positions in and out are in any right-handed frame with +Y up (BVH's
// convention); the rest pose faces +Z with the character's left at +X.
//
// Method (docs/formats.md "BVH"):
//   1. Bone lengths: the median of each bone's length over the frames in which
//      both its joints are observed (robust to the tracker's flips and misses).
//   2. Rest pose: a T-pose. A bone whose parent joint has one child points in a
//      fixed T-pose direction (legs down, spine up, arms sideways, feet forward
//      and down). The children of a joint with several children (pelvis:
//      navel and hips; chest: neck and clavicles; wrist: hand and thumb; head:
//      nose, eyes, ears) keep their measured geometry: the median of each
//      child's offset in a segment frame built from those children (pelvis: X
//      from the right to the left hip, Y toward the navel), scaled to the bone
//      length.
//   3. Per frame, parents before children (the SDK index order is topological):
//      a joint with one child turns by the smallest rotation that points its
//      bone from the joint's position (as the fit has placed it) at the child's
//      observed position, so its twist follows its parent's; a joint with
//      several children takes the least-squares rotation of their rest offsets
//      onto the observed offsets (Kabsch / Wahba, Horn 1987); a leaf keeps its
//      parent's rotation. A joint whose children are all unobserved keeps its
//      previous local rotation.
// With constant bone lengths and rigid multi-child segments (the k4abt
// skeleton: its pelvis, hips and navel move as one, pitfall P11) the fitted
// skeleton reproduces every joint exactly; otherwise the per-joint residual is
// reported (SkeletonFitResidual) and is the price of fixed bones.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(SkeletonAnimation animation, FitSkeletonAnimation(frames, {}));
//   const std::vector<JointPositionsMm> back = SkeletonForwardKinematics(animation);
#pragma once

#include "kinmocap/skeleton/joints.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <vector>

namespace kinmocap {

using JointPositionsMm = std::array<Eigen::Vector3d, kNumJoints>;

// One frame of targets: positions (mm, +Y up) and which of them were observed.
struct SkeletonTargets {
  JointPositionsMm position_mm{};
  std::array<bool, kNumJoints> observed{};
};

struct SkeletonFitOptions {
  // Frames needed with a bone observed to measure its length (fewer: the fit fails naming the bone). [1, inf)
  int min_frames_per_bone = 1;
  // Bones shorter than this are lengthened to it (a zero-length bone has no direction), mm. (0, 100].
  double min_bone_length_mm = 1.0;

  void Check() const;
};

// The rigged skeleton: joint j's rest offset from its parent (mm, rest frame), and per frame the root
// position and every joint's rotation relative to its parent (the root's: relative to the frame).
struct SkeletonAnimation {
  std::array<Eigen::Vector3d, kNumJoints> rest_offset_mm{};  // PELVIS: zero
  std::array<double, kNumJoints> bone_length_mm{};           // PELVIS: 0
  struct Pose {
    Eigen::Vector3d root_position_mm = Eigen::Vector3d::Zero();
    std::array<Eigen::Quaterniond, kNumJoints> local_rotation{};
  };
  std::vector<Pose> frames;
};

// Fits the animation to the frames (at least one; the PELVIS of frame 0 must be observed, later frames
// without it keep the previous root position). kInvalidArgument naming the bone when a bone is never
// observed min_frames_per_bone times.
StatusOr<SkeletonAnimation> FitSkeletonAnimation(const std::vector<SkeletonTargets>& frames,
                                                 const SkeletonFitOptions& options);

// The joints' positions the animation places, frame by frame (mm, the targets' frame).
std::vector<JointPositionsMm> SkeletonForwardKinematics(const SkeletonAnimation& animation);

// How far the fitted joints are from the observed targets, per joint over all frames (mm).
struct SkeletonFitResidual {
  std::array<double, kNumJoints> rms_mm{};
  std::array<double, kNumJoints> max_mm{};
  double overall_rms_mm = 0.0;
  double overall_max_mm = 0.0;
  int joints_compared = 0;
};
SkeletonFitResidual MeasureSkeletonFit(const SkeletonAnimation& animation,
                                       const std::vector<SkeletonTargets>& frames);

}  // namespace kinmocap
