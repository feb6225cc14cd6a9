// File: motion.h
// -----------------------------------------------------------------------------
// People and their motion for the simulator: procedural motions (standing,
// T-pose, walking a circle, squats, arm raises, turning on the spot) built on
// the articulated BodyModel, and real motion from a BVH clip (bvh_motion.h).
// A PersonMotion evaluates the 32 true joint positions (world, Z up, mm) at
// any time, so every device can sample its own capture instant.
//
// Example:
//   PersonOptions person;
//   person.motion.type = MotionType::kWalkCircle;
//   person.motion.walk_radius_mm = 1200;
//   PersonMotion motion(person);
//   JointPositions joints = motion.JointsAt(2.5);  // t = 2.5 s
#pragma once

#include "kinmocap/sim/body_model.h"
#include "kinmocap/sim/bvh_motion.h"

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace kinmocap {

enum class MotionType {
  kStanding,    // relaxed standing with slow postural sway
  kTPose,       // arms abducted 90°, with sway
  kWalkCircle,  // walking along a circle around position_mm
  kSquats,      // repeated squats, feet planted, arms forward
  kArmRaises,   // alternating forward and sideways arm raises
  kTurnOnSpot,  // standing, turning about the vertical axis
  kBvh,         // a BVH clip (CMU naming), see bvh
};
std::string_view MotionTypeName(MotionType type);  // "standing", "t_pose", "walk_circle", "squats", ...
std::optional<MotionType> MotionTypeFromName(std::string_view name);

// A BVH clip and how to place it. The clip itself is filled by io/bvh_reader (scenario files name it
// with "file"); the simulator never reads files.
struct BvhMotionOptions {
  std::shared_ptr<const BvhMotion> clip;  // required for MotionType::kBvh
  std::string source_path;                // where the clip came from (informational; written back to JSON)
  BvhMappingOptions mapping;
};

struct MotionOptions {
  MotionType type = MotionType::kStanding;
  // Standing/turning position, circle centre or squat position on the floor: world X, Y, mm.
  Eigen::Vector2d position_mm = Eigen::Vector2d::Zero();
  // Initial facing direction, world azimuth in degrees (0 = +X: facing device 0 of the ring and arc
  // presets). [-360, 360].
  double heading_deg = 0.0;
  // Postural sway amplitude of standing-type motions (standing, T-pose, turning), mm. [0, 200].
  double sway_mm = 8.0;
  // Walk circle radius, mm. (0, 10000].
  double walk_radius_mm = 1000.0;
  // Walking speed along the circle, mm/s. (0, 3000].
  double walk_speed_mm_per_s = 1000.0;
  // Walk counter-clockwise (seen from above) if true, clockwise if false.
  bool walk_counter_clockwise = true;
  // Period of one squat or one forward + sideways arm-raise cycle, s. [0.5, 60].
  double period_s = 4.0;
  // Deepest knee flexion of a squat, degrees. [10, 140].
  double squat_depth_deg = 100.0;
  // Turning rate on the spot, degrees per second (sign = direction). [-720, 720], non-zero.
  double turn_rate_deg_per_s = 45.0;
  BvhMotionOptions bvh;

  void Check() const;
};

struct PersonOptions {
  // Stature, mm: scales the procedural skeleton. BVH motion uses the clip's own size unless
  // motion.bvh.mapping.scale_to_height_mm is set. [500, 2500].
  double height_mm = 1750.0;
  MotionOptions motion;

  void Check() const;
};

// Evaluates one person's true joints over time. Construction maps a BVH clip (THROW_CHECK on a clip
// that cannot be mapped; io/scenario_reader validates it with MapBvhToAzure first).
class PersonMotion {
 public:
  explicit PersonMotion(const PersonOptions& options);

  // True joint positions (world, Z up, mm) at simulation time t_s (seconds, may be < 0 by a few µs).
  JointPositions JointsAt(double t_s) const;
  // The body model (stature) used for capsules: for BVH the clip's (scaled) stature.
  const BodyModel& body() const { return body_; }

 private:
  ArticulatedPose Pose(double t_s) const;

  PersonOptions options_;
  std::shared_ptr<const AzureJointTrack> track_;  // BVH only
  BodyModel body_;
};

}  // namespace kinmocap
