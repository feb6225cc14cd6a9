// File: ground_truth.h
// -----------------------------------------------------------------------------
// What the simulator knows and a real rig does not: every device's true pose,
// the true master_depth_from_device_depth extrinsics, the master's factory
// colour_from_depth, the experiment phases, and per master frame time the
// true 32 joints of every person (world, mm) plus per device the labels of
// the observation effects that were active (occluded joints, strong light,
// left/right swap, dropped frame, tracker body id).
//
// Time base: truth timestamps and phase bounds are on the MASTER's device
// clock (µs), the same base as the master stream's BodyFrame::device_timestamp,
// so fused output stamped with master timestamps matches truth samples exactly
// (FindSample). Sample k belongs to capture k of every device (labels[k]).
//
// Example:
//   const GroundTruth& truth = result.truth;
//   std::optional<size_t> k = truth.FindSample(fused.timestamp);
//   JointPositions in_sub1 = TrueJointsInDeviceDepth(truth, *k, /*person=*/0, /*device=*/1);
//   JointPositions in_color = TrueJointsInMasterColor(truth, *k, 0);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/sim/body_model.h"
#include "kinmocap/skeleton/rigid.h"

#include <array>
#include <bit>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct DeviceGroundTruth {
  std::string serial;
  DeviceRole role = DeviceRole::kStandalone;
  Rigid3d world_from_device_depth;         // true pose (world: Z up, floor z = 0, mm)
  Rigid3d master_depth_from_device_depth;  // what extrinsic calibration should recover
  // The device's joint displacement along its viewing rays at distance d: depth_offset_mm +
  // depth_scale · d (positive = reported farther away): −surface bias + systematic depth offset, and
  // the systematic scale error (docs/simulator.md §4.5); 0 with noise off. What the joint
  // calibration's depth offsets estimate (calib/depth_offset_refinement.h).
  double depth_offset_mm = 0.0;
  double depth_scale = 0.0;
};

struct PhaseGroundTruth {
  std::string name;                    // e.g. "normal", "sub1_occluded"
  std::chrono::microseconds start{0};  // master device clock, inclusive
  std::chrono::microseconds end{0};    // master device clock, exclusive
};

struct PersonGroundTruth {
  std::string motion;      // motion type name ("walk_circle", "bvh", ...)
  double height_mm = 0.0;  // stature of the simulated body
};

// One person as seen by one device in one capture. Joint masks: bit j = joint j (SDK index).
struct PersonFrameLabel {
  bool tracked = false;                   // a body was reported for this person
  std::uint32_t body_id = 0xFFFFFFFFu;    // tracker id when tracked (kInvalidBodyId otherwise)
  bool swapped = false;                   // reported left/right mirror-swapped (facing away)
  std::uint32_t out_of_view_mask = 0;     // outside the depth FOV or range -> NONE
  std::uint32_t self_occluded_mask = 0;   // hidden by a body (own or another person's) -> LOW
  std::uint32_t scene_occluded_mask = 0;  // hidden by a scene occluder panel -> LOW
  double facing_angle_deg = 0.0;          // person's facing vs the direction to the device (0 = facing it)

  // Joints reported LOW (occluded and in view).
  std::uint32_t low_mask() const { return (self_occluded_mask | scene_occluded_mask) & ~out_of_view_mask; }
  int occluded_joint_count() const { return std::popcount(low_mask()); }
  int out_of_view_joint_count() const { return std::popcount(out_of_view_mask); }
};

struct DeviceFrameLabel {
  std::chrono::microseconds device_timestamp{0};  // that device's timestamp for this capture
  bool dropped = false;                           // the frame is missing from the stream
  bool strong_light = false;                      // strong-light impairment active
  bool scene_occluder = false;                    // an occluder panel window is active
  std::vector<PersonFrameLabel> people;           // per person (same order as GroundTruth::people)
};

struct TruthSample {
  int frame_index = 0;                             // capture index k (0-based)
  std::chrono::microseconds master_timestamp{0};   // master device clock
  std::vector<JointPositions> joints_in_world_mm;  // per person, true joints at the master's capture
  std::vector<DeviceFrameLabel> devices;           // per device labels of capture k
};

struct GroundTruth {
  std::uint64_t seed = 0;  // the seed actually used
  double fps = 30.0;
  std::vector<DeviceGroundTruth> devices;  // device 0 = master
  Rigid3d master_color_from_master_depth;  // the master's factory color_from_depth (mm)
  std::vector<PhaseGroundTruth> phases;
  std::vector<PersonGroundTruth> people;
  std::vector<TruthSample> samples;  // one per capture index, in time order

  // The sample whose master timestamp is within tolerance of `master_timestamp` (nearest), if any.
  std::optional<size_t> FindSample(
      std::chrono::microseconds master_timestamp,
      std::chrono::microseconds tolerance = std::chrono::microseconds(1000)) const;
  // The phase containing the master timestamp, or nullptr.
  const PhaseGroundTruth* PhaseAt(std::chrono::microseconds master_timestamp) const;
};

// True joints of `person` at sample `sample_index` in device `device`'s depth-camera frame (mm).
// THROW_CHECK on out-of-range indices.
JointPositions TrueJointsInDeviceDepth(const GroundTruth& truth, size_t sample_index, int person, int device);
// ... and in the master's colour-camera frame (mm): master_color_from_master_depth * master_depth_from_world.
JointPositions TrueJointsInMasterColor(const GroundTruth& truth, size_t sample_index, int person);
// ... the same for joints given in the world frame (a row of the truth read on its own); only the truth's
// devices and master_color_from_master_depth are used.
JointPositions TrueJointsInMasterColor(const GroundTruth& truth, const JointPositions& joints_in_world_mm);

// The rig as it truly is: every device's true master_depth_from_device_depth and the master's factory
// depth -> colour, no depth offsets (the trackers' ray biases stay in the joints) — what a perfect extrinsic
// calibration gives.
RigCalibration TrueRigCalibration(const GroundTruth& truth);
// ... and in the world frame (as stored).
const JointPositions& TrueJointsInWorld(const GroundTruth& truth, size_t sample_index, int person);

}  // namespace kinmocap
