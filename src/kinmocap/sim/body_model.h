// File: body_model.h
// -----------------------------------------------------------------------------
// The simulator's human body: a 32-joint Azure Kinect skeleton with
// proportions scaled by stature, an articulated pose (joint angles ->
// joint positions), a capsule volume model for visibility ray tests, and
// plausible per-joint orientation frames.
//
// Proportions: the relative joint geometry of real k4abt output (median bone
// lengths of tests/data/pymocapviewer-azure-vicon, a ~1.75 m subject) with
// heights checked against Drillis & Contini segment fractions (hip 0.53 H,
// knee 0.285 H, ankle 0.039 H; Winter, "Biomechanics and Motor Control of
// Human Movement", 4th ed., 2009, Fig. 4.1). Capsule radii are assumptions
// (docs/simulator.md §2). World frame: Z up, floor z = 0, mm.
//
// Example:
//   BodyModel body(1800.0);                   // stature, mm
//   ArticulatedPose pose;                     // standing, facing +X at the origin
//   pose.hip_flexion_rad[0] = 0.3;            // left thigh forward
//   std::array<Eigen::Vector3d, kNumJoints> joints = body.Joints(pose);
//   std::vector<Capsule> volume = body.Capsules(joints);
#pragma once

#include "kinmocap/skeleton/joints.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <vector>

namespace kinmocap {

using JointPositions = std::array<Eigen::Vector3d, kNumJoints>;  // mm, one frame's 32 joints

// A body pose by joint angles. Index 0 = left, 1 = right. Angles in radians; zero = upright standing,
// arms hanging, facing heading_rad.
struct ArticulatedPose {
  Eigen::Vector3d pelvis_mm =
      Eigen::Vector3d::Zero();                     // world pelvis position; z = 0 means the standing height
  double heading_rad = 0.0;                        // facing direction, world azimuth (0 = +X, pi/2 = +Y)
  double trunk_lean_rad = 0.0;                     // forward lean of the trunk about the pelvis
  std::array<double, 2> hip_flexion_rad{};         // thigh forward (+) / back (-)
  std::array<double, 2> hip_abduction_rad{};       // thigh outward
  std::array<double, 2> knee_flexion_rad{};        // >= 0
  std::array<double, 2> shoulder_flexion_rad{};    // arm forward/up (+)
  std::array<double, 2> shoulder_abduction_rad{};  // arm sideways/up (+)
  std::array<double, 2> elbow_flexion_rad{};       // >= 0
};

// A capsule: all points within radius_mm of the segment [a_mm, b_mm] (a sphere when a == b).
// owned_joints: joints of the same body this capsule never hides (bit j = joint j): the tracker
// infers them from the surface that includes this segment (e.g. the pelvis is not hidden by the top
// of the near thigh, the HEAD joint not by the skull).
struct Capsule {
  Eigen::Vector3d a_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_mm = Eigen::Vector3d::Zero();
  double radius_mm = 0.0;
  std::uint32_t owned_joints = 0;
};

// Distance from a point to the segment [a, b].
double PointSegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b);
// Smallest distance between the segments [p0, p1] and [q0, q1].
double SegmentSegmentDistance(const Eigen::Vector3d& p0,
                              const Eigen::Vector3d& p1,
                              const Eigen::Vector3d& q0,
                              const Eigen::Vector3d& q1);
bool CapsuleContains(const Capsule& capsule, const Eigen::Vector3d& point_mm);
// True if the segment from `from_mm` to `to_mm` passes through the capsule.
bool SegmentHitsCapsule(const Eigen::Vector3d& from_mm, const Eigen::Vector3d& to_mm, const Capsule& capsule);

// BodyModel::Capsules order: trunk (pelvis-navel, navel-chest, chest-neck, neck-head), head sphere,
// legs (thighs, shins, feet), then the arms (upper arms, forearms, hands).
inline constexpr int kNumBodyCapsules = 17;

class BodyModel {
 public:
  // stature_mm: floor to head top, [500, 2500] (THROW_CHECK).
  explicit BodyModel(double stature_mm);

  double stature_mm() const { return stature_mm_; }
  // Stature / 1750 mm (the reference body).
  double scale() const { return scale_; }
  // Pelvis height of the upright standing pose, mm.
  double standing_pelvis_height_mm() const;
  double thigh_length_mm() const;
  double shin_length_mm() const;
  double ankle_height_mm() const;

  // Joint positions in the world for an articulated pose. pose.pelvis_mm.z() == 0 is replaced by the
  // standing pelvis height.
  JointPositions Joints(const ArticulatedPose& pose) const;

  // The capsule volume of a body given its joint positions (any source: articulated pose or BVH).
  // Radii scale with stature (docs/simulator.md §2).
  std::vector<Capsule> Capsules(const JointPositions& joints) const;

 private:
  double stature_mm_;
  double scale_;
};

// Per-joint orientations (w, x, y, z) for a skeleton in any frame: local X along the bone to the
// joint's child (leaf joints: the bone from the parent), local Z the body's right-to-left axis made
// orthogonal to X, Y = Z x X. A plausible, continuous convention; not the SDK's per-joint axes
// (docs/simulator.md §4).
std::array<Eigen::Quaternionf, kNumJoints> JointOrientations(
    const std::array<Eigen::Vector3f, kNumJoints>& joints);

// Horizontal facing direction (unit, world XY, z = 0) of a skeleton in the world frame (Z up): the
// normal of the body's left-right axis (hips + shoulders).
Eigen::Vector3d FacingDirection(const JointPositions& joints_in_world);

}  // namespace kinmocap
