// File: rig_takes.h
// -----------------------------------------------------------------------------
// Test fixture: short simulated calibration walks of ONE rig (3 devices on the default 2.5 m ring), each
// take with its own motion (circle radius, centre, direction, speed), and the same rig with one device
// moved (translated or turned about its own centre). The same seed keeps the devices and their tracker
// errors (the simulator draws them from the seed); the motion changes what each take sees. Shared by
// tests/calib/calibration_check_test.cc and tests/pipeline/calibration_takes_test.cc.
//
// Example:
//   const SimulationResult take = Simulate(testing::RigTake(/*seed=*/3, /*variant=*/1));
//   const SimulationResult moved = Simulate(testing::RigTake(3, 2, testing::Move{1, {20, 0, 0}, {}}));
#pragma once

#include "kinmocap/sim/rig.h"
#include "kinmocap/sim/simulator.h"
#include "kinmocap/skeleton/rigid.h"

#include <Eigen/Geometry>
#include <cmath>
#include <optional>

namespace kinmocap::testing {

// A device moved between takes: world translation (mm) and a rotation about its own centre (Rodrigues
// vector in its depth frame, radians).
struct Move {
  int device = 1;
  Eigen::Vector3d world_translation_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rotation_in_device = Eigen::Vector3d::Zero();
};

// Take `variant` of the rig of `seed`: a walk of `duration_s` seconds on a circle whose radius, centre,
// direction and speed depend on the variant.
inline SimulatorOptions RigTake(std::int64_t seed,
                                int variant,
                                const std::optional<Move>& move = std::nullopt,
                                double duration_s = 8.0) {
  SimulatorOptions options = CalibrationWalkPreset();
  options.seed = seed;
  options.duration_s = duration_s;
  options.phases = {{"walk", 0.0, duration_s}};
  MotionOptions& motion = options.people[0].motion;
  motion.walk_radius_mm = 700.0 + 100.0 * (variant % 5);
  motion.walk_counter_clockwise = variant % 2 == 0;
  motion.walk_speed_mm_per_s = 700.0 + 60.0 * (variant % 3);
  const double angle = 2.1 * variant;
  motion.position_mm = Eigen::Vector2d(200.0 * std::cos(angle), 200.0 * std::sin(angle));
  motion.heading_deg = std::fmod(47.0 * variant, 360.0);
  if (move) {
    std::vector<Rigid3d> poses = DevicePoses(options.rig);
    Rigid3d& pose = poses.at(static_cast<std::size_t>(move->device));
    const Rigid3d turn(RodriguesToRotation(move->rotation_in_device), Eigen::Vector3d::Zero());
    pose = Rigid3d(Eigen::Quaterniond::Identity(), move->world_translation_mm) * pose * turn;
    options.rig.placement = PlacementPreset::kExplicit;
    options.rig.world_from_device_depth = poses;
  }
  return options;
}

}  // namespace kinmocap::testing
