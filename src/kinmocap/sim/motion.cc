#include "kinmocap/sim/motion.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>

namespace kinmocap {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

std::shared_ptr<const AzureJointTrack> MakeTrack(const PersonOptions& options) {
  options.Check();
  if (options.motion.type != MotionType::kBvh) return nullptr;
  StatusOr<AzureJointTrack> track = MapBvhToAzure(*options.motion.bvh.clip, options.motion.bvh.mapping);
  THROW_CHECK(track.ok(), track.status().message());
  return std::make_shared<const AzureJointTrack>(std::move(track).value());
}

}  // namespace

std::string_view MotionTypeName(MotionType type) {
  switch (type) {
    case MotionType::kStanding:
      return "standing";
    case MotionType::kTPose:
      return "t_pose";
    case MotionType::kWalkCircle:
      return "walk_circle";
    case MotionType::kSquats:
      return "squats";
    case MotionType::kArmRaises:
      return "arm_raises";
    case MotionType::kTurnOnSpot:
      return "turn_on_spot";
    case MotionType::kBvh:
      return "bvh";
  }
  return "standing";
}

std::optional<MotionType> MotionTypeFromName(std::string_view name) {
  for (MotionType t : {MotionType::kStanding,
                       MotionType::kTPose,
                       MotionType::kWalkCircle,
                       MotionType::kSquats,
                       MotionType::kArmRaises,
                       MotionType::kTurnOnSpot,
                       MotionType::kBvh}) {
    if (MotionTypeName(t) == name) return t;
  }
  return std::nullopt;
}

void MotionOptions::Check() const {
  THROW_CHECK(std::isfinite(position_mm.x()) && std::isfinite(position_mm.y()),
              "motion position_mm must be finite");
  THROW_CHECK_GE(heading_deg, -360.0, "heading_deg");
  THROW_CHECK_LE(heading_deg, 360.0, "heading_deg");
  THROW_CHECK_GE(sway_mm, 0.0, "sway_mm");
  THROW_CHECK_LE(sway_mm, 200.0, "sway_mm");
  THROW_CHECK_GT(walk_radius_mm, 0.0, "walk_radius_mm");
  THROW_CHECK_LE(walk_radius_mm, 10000.0, "walk_radius_mm");
  THROW_CHECK_GT(walk_speed_mm_per_s, 0.0, "walk_speed_mm_per_s");
  THROW_CHECK_LE(walk_speed_mm_per_s, 3000.0, "walk_speed_mm_per_s");
  THROW_CHECK_GE(period_s, 0.5, "period_s");
  THROW_CHECK_LE(period_s, 60.0, "period_s");
  THROW_CHECK_GE(squat_depth_deg, 10.0, "squat_depth_deg");
  THROW_CHECK_LE(squat_depth_deg, 140.0, "squat_depth_deg");
  THROW_CHECK_NE(turn_rate_deg_per_s, 0.0, "turn_rate_deg_per_s");
  THROW_CHECK_GE(turn_rate_deg_per_s, -720.0, "turn_rate_deg_per_s");
  THROW_CHECK_LE(turn_rate_deg_per_s, 720.0, "turn_rate_deg_per_s");
  if (type == MotionType::kBvh) {
    THROW_CHECK(bvh.clip != nullptr, "motion type bvh needs a clip (scenario key \"file\")");
    bvh.mapping.Check();
  }
}

void PersonOptions::Check() const {
  THROW_CHECK_GE(height_mm, 500.0, "person height_mm");
  THROW_CHECK_LE(height_mm, 2500.0, "person height_mm");
  motion.Check();
}

PersonMotion::PersonMotion(const PersonOptions& options)
    : options_(options),
      track_(MakeTrack(options)),
      body_(track_ ? std::clamp(track_->stature_mm, 500.0, 2500.0) : options.height_mm) {}

JointPositions PersonMotion::JointsAt(double t_s) const {
  if (track_) return track_->JointsAt(t_s);
  return body_.Joints(Pose(t_s));
}

ArticulatedPose PersonMotion::Pose(double t) const {
  const MotionOptions& m = options_.motion;
  const double s = body_.scale();
  ArticulatedPose pose;
  pose.heading_rad = m.heading_deg * kDegToRad;
  pose.pelvis_mm = Eigen::Vector3d(m.position_mm.x(), m.position_mm.y(), body_.standing_pelvis_height_mm());

  auto sway = [&]() {
    // Two incommensurate slow sinusoids (0.23 Hz, 0.17 Hz): quiet-standing postural sway.
    pose.pelvis_mm.x() += m.sway_mm * std::sin(2.0 * M_PI * 0.23 * t);
    pose.pelvis_mm.y() += 0.7 * m.sway_mm * std::sin(2.0 * M_PI * 0.17 * t + 1.0);
  };
  auto relaxed_arms = [&]() {
    for (int side = 0; side < 2; ++side) {
      pose.shoulder_abduction_rad[side] = 0.10;
      pose.elbow_flexion_rad[side] = 0.20 + 0.05 * std::sin(2.0 * M_PI * 0.11 * t + side);
    }
  };

  switch (m.type) {
    case MotionType::kStanding:
      sway();
      relaxed_arms();
      break;
    case MotionType::kTPose:
      sway();
      for (int side = 0; side < 2; ++side) pose.shoulder_abduction_rad[side] = M_PI / 2.0;
      break;
    case MotionType::kTurnOnSpot:
      sway();
      relaxed_arms();
      pose.heading_rad += m.turn_rate_deg_per_s * kDegToRad * t;
      break;
    case MotionType::kWalkCircle: {
      const double direction = m.walk_counter_clockwise ? 1.0 : -1.0;
      const double omega = m.walk_speed_mm_per_s / m.walk_radius_mm;  // rad/s along the circle
      const double theta0 = pose.heading_rad - direction * M_PI / 2.0;
      const double theta = theta0 + direction * omega * t;
      pose.heading_rad = theta + direction * M_PI / 2.0;
      // Stride (two steps) ~ 0.8 x stature at normal walking speed (assumption).
      const double stride_mm = 0.8 * body_.stature_mm();
      const double phase = 2.0 * M_PI * m.walk_speed_mm_per_s * t / stride_mm;
      pose.pelvis_mm.x() = m.position_mm.x() + m.walk_radius_mm * std::cos(theta);
      pose.pelvis_mm.y() = m.position_mm.y() + m.walk_radius_mm * std::sin(theta);
      pose.pelvis_mm.z() = body_.standing_pelvis_height_mm() - 25.0 * s + 12.0 * s * std::cos(2.0 * phase);
      for (int side = 0; side < 2; ++side) {
        const double leg_phase = phase + side * M_PI;
        pose.hip_flexion_rad[side] = 0.35 * std::sin(leg_phase);
        const double swing = std::max(0.0, std::cos(leg_phase));
        pose.knee_flexion_rad[side] = 0.09 + 0.95 * swing * swing;
        pose.shoulder_flexion_rad[side] = -0.30 * std::sin(leg_phase);
        pose.shoulder_abduction_rad[side] = 0.08;
        pose.elbow_flexion_rad[side] = 0.30 + 0.15 * std::max(0.0, -std::sin(leg_phase));
      }
      pose.trunk_lean_rad = 0.05;
      break;
    }
    case MotionType::kSquats: {
      const double depth = m.squat_depth_deg * kDegToRad;
      const double phase = std::sin(M_PI * t / m.period_s);
      const double knee = depth * phase * phase;
      const double thigh = 0.6 * knee;        // thigh forward from vertical
      const double shin_back = knee - thigh;  // shin tilt: knee ahead of the ankle
      const Eigen::Vector2d forward(std::cos(pose.heading_rad), std::sin(pose.heading_rad));
      // Feet planted under position_mm: move the pelvis back and down (legs in the sagittal plane).
      const double back =
          body_.thigh_length_mm() * std::sin(thigh) - body_.shin_length_mm() * std::sin(shin_back);
      const Eigen::Vector2d pelvis_xy = m.position_mm - back * forward;
      pose.pelvis_mm = Eigen::Vector3d(pelvis_xy.x(),
                                       pelvis_xy.y(),
                                       body_.ankle_height_mm() + body_.thigh_length_mm() * std::cos(thigh) +
                                           body_.shin_length_mm() * std::cos(shin_back) + 10.0 * s);
      pose.trunk_lean_rad = 0.6 * thigh;
      for (int side = 0; side < 2; ++side) {
        pose.hip_flexion_rad[side] = thigh;
        pose.knee_flexion_rad[side] = knee;
        pose.shoulder_flexion_rad[side] = (M_PI / 2.0) * knee / depth;
        pose.elbow_flexion_rad[side] = 0.1;
      }
      break;
    }
    case MotionType::kArmRaises: {
      sway();
      const double cycle = t / m.period_s - std::floor(t / m.period_s);
      const double lift = std::sin(2.0 * M_PI * cycle);
      for (int side = 0; side < 2; ++side) {
        pose.elbow_flexion_rad[side] = 0.1;
        if (cycle < 0.5) {
          pose.shoulder_flexion_rad[side] = 2.6 * lift * lift;  // forward up to ~150°
          pose.shoulder_abduction_rad[side] = 0.05;
        } else {
          pose.shoulder_abduction_rad[side] = 1.6 * lift * lift;  // sideways up to ~90°
        }
      }
      break;
    }
    case MotionType::kBvh:
      break;  // handled by the track
  }
  return pose;
}

}  // namespace kinmocap
