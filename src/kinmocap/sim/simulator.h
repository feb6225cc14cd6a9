// File: simulator.h
// -----------------------------------------------------------------------------
// The rig simulator: people moving in front of a hardware-synced rig of Azure
// Kinects, observed through a k4abt-like observation model, producing exactly
// what real devices give the rest of kinmocap (one DeviceStream of BodyFrames
// per device, joints in that device's depth frame, device timestamps) plus the
// ground truth. Library code: never touches files (io/scenario_reader and
// io/ground_truth_file do). Deterministic: the same options and seed give
// identical streams, bit for bit. Like COLMAP's scene/synthetic.h, it is the
// fixture for calibration, sync, fusion and filter tests.
//
// Documentation of every model and number: docs/simulator.md.
//
// Example:
//   SimulatorOptions options = DefaultPreset();   // 3 devices, 60 s, 4 phases
//   options.seed = 7;
//   SimulationResult result = Simulate(options, [](double f) { ShowProgress(f); });
//   const DeviceStream& master = result.streams[0];
//   std::optional<size_t> k = result.truth.FindSample(master.frames[10].device_timestamp);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/sim/ground_truth.h"
#include "kinmocap/sim/motion.h"
#include "kinmocap/sim/observation.h"
#include "kinmocap/sim/rig.h"
#include "kinmocap/util/status.h"

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// A named interval of the experiment (simulation time, seconds), reported in the ground truth.
struct PhaseOptions {
  std::string name;      // non-empty
  double start_s = 0.0;  // [start_s, end_s), start_s >= 0, end_s > start_s
  double end_s = 0.0;

  void Check() const;
};

struct SimulatorOptions {
  RigOptions rig;
  std::vector<PersonOptions> people = {PersonOptions{}};  // one or more (at most 8)
  double duration_s = 60.0;  // simulated time, s: (0, 3600]; floor(duration_s · fps) captures per device
  std::vector<PhaseOptions> phases;
  EffectsOptions effects;
  SimulatorNoiseOptions noise;
  // Random seed; -1 = nondeterministic (the seed used is reported in GroundTruth::seed).
  std::int64_t seed = 1;

  // THROW_CHECK on every field (nested Check()s included).
  void Check() const;
};

struct SimulationResult {
  std::vector<DeviceStream> streams;  // one per device, device 0 = master; frames in timestamp order
  GroundTruth truth;
};

// Runs the simulation. `progress` (optional) is called with the completed fraction in [0, 1], at most
// ~100 times, from the calling thread. Calls options.Check() first (throws std::invalid_argument).
SimulationResult Simulate(const SimulatorOptions& options,
                          const std::function<void(double fraction)>& progress = {});

// The built-in default rig (the paper's experiment): 3 devices on a 2.5 m ring around one standing
// person who faces the master and turns gently, 60 s in four 15 s phases: "normal", "sub1_occluded" (a
// panel in front of subordinate 1), "sub2_occluded", "master_strong_light".
SimulatorOptions DefaultPreset();

// The calibration take for the default rig (same rig, so the same devices and device errors for the
// same seed): the person walks a circle of 1 m radius around the rig centre at 0.8 m/s for 30 s —
// the rays from every device to the person change direction, which makes the devices' depth offsets
// observable to the joint calibration (calib/depth_offset_refinement.h).
SimulatorOptions CalibrationWalkPreset();

// Named presets: "default", "calibration_walk", "turning", "walk_circle", "squats", "arm_raises",
// "two_people", "t_pose". kNotFound naming the valid names for an unknown name.
StatusOr<SimulatorOptions> PresetByName(std::string_view name);
std::vector<std::string> PresetNames();

// Frames per second -> capture period, µs, rounded to the nearest µs per frame index:
// t_k = round(k · 1e6 / fps).
std::int64_t CaptureTimeUs(std::int64_t frame_index, double fps);

}  // namespace kinmocap
