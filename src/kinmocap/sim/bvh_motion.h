// File: bvh_motion.h
// -----------------------------------------------------------------------------
// In-memory BVH motion (Biovision Hierarchy: a joint tree with offsets and
// channels, plus one row of channel values per frame), its forward kinematics,
// and the mapping of a CMU-style skeleton (the "3dsMax-friendly" CMU
// conversion: Hips, LeftHip, LeftKnee, ..., LThumb) onto the 32 Azure Kinect
// joints. Filled by io/bvh_reader; the simulator never reads files.
//
// BVH conventions used (as in the CMU/cgspeed files): a joint's global
// transform is parent_global * Translate(offset [+ position channels]) *
// R_1 * R_2 * R_3 with the rotation channels in the order they are listed
// (e.g. "Zrotation Yrotation Xrotation" -> Rz * Ry * Rx), angles in degrees.
//
// The CMU -> Azure mapping, the derived face/hand joints and the world frame
// (Z up, floor z = 0, mm) are documented in docs/simulator.md §3.
//
// Example:
//   StatusOr<BvhMotion> motion = ReadBvhFile("131_02.bvh");       // io/bvh_reader.h
//   StatusOr<AzureJointTrack> track = MapBvhToAzure(*motion, BvhMappingOptions{});
//   std::array<Eigen::Vector3d, kNumJoints> joints = track->JointsAt(1.25);  // world mm, t = 1.25 s
#pragma once

#include "kinmocap/skeleton/joints.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

enum class BvhChannel : std::uint8_t {
  kXposition,
  kYposition,
  kZposition,
  kXrotation,
  kYrotation,
  kZrotation,
};
std::string_view BvhChannelName(BvhChannel channel);  // "Xposition" ...
std::optional<BvhChannel> BvhChannelFromName(std::string_view name);

struct BvhJoint {
  std::string name;
  int parent = -1;                                   // index into BvhMotion::joints; -1 for the root
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // from the parent, BVH length units
  std::vector<BvhChannel> channels;                  // in file order
  int first_channel = 0;                             // column of channels[0] in a frame row
  std::optional<Eigen::Vector3d> end_site;           // "End Site" offset (BVH units), if the joint has one
};

struct BvhMotion {
  std::vector<BvhJoint> joints;  // depth-first file order: a parent always precedes its children
  double frame_time_s = 0.0;     // "Frame Time:", seconds
  int num_channels = 0;          // values per frame row
  std::vector<double> values;    // num_frames() x num_channels, row-major

  int num_frames() const { return num_channels > 0 ? static_cast<int>(values.size()) / num_channels : 0; }
  double duration_s() const { return num_frames() > 1 ? (num_frames() - 1) * frame_time_s : 0.0; }
  // Index of the joint with exactly this name, or -1.
  int FindJoint(std::string_view name) const;
  // Channel value of a frame (no bounds checks beyond THROW_CHECK).
  double Value(int frame, int column) const;
};

// Global pose of one BVH joint: position (BVH units, BVH axes) and rotation (joint axes -> BVH axes).
struct BvhJointPose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
};

// Forward kinematics of frame `frame` (0-based; THROW_CHECK in range). frame = -1 gives the rest
// pose (all channel values zero).
std::vector<BvhJointPose> BvhForwardKinematics(const BvhMotion& motion, int frame);

// What to do after the clip's last frame.
enum class BvhLoopMode {
  kHold,      // stay in the last frame
  kLoop,      // start again (the root jumps back; fine for motions on the spot)
  kPingPong,  // play backwards, then forwards again (continuous, but walks turn into backward walks)
};
std::string_view BvhLoopModeName(BvhLoopMode mode);  // "hold", "loop", "ping_pong"
std::optional<BvhLoopMode> BvhLoopModeFromName(std::string_view name);

struct BvhMappingOptions {
  // Millimetres per BVH length unit. CMU ASF units: 1 unit = 0.0254 / 0.45 m = 56.444 mm (checked on
  // 131_01.bvh: thigh 7.29 units = 411 mm). (0, 1e4].
  double unit_mm = 56.444;
  // Uniform scale so that the clip's rest-pose stature becomes this height, mm; 0 = keep the recorded
  // size. 0 or [500, 2500].
  double scale_to_height_mm = 0.0;
  // Subtract the mean horizontal pelvis position of the clip, so the motion is centred on position_mm.
  bool center = true;
  // Rotation of the clip about the world up axis (Z), degrees, applied after centring. [-360, 360].
  double yaw_deg = 0.0;
  // Where the (centred) clip is placed on the floor, world X, Y in mm.
  Eigen::Vector2d position_mm = Eigen::Vector2d::Zero();
  // Floor placement. 0: keep the clip's recorded heights (CMU takes are recorded with the floor at
  // BVH y = 0: standing ankles ~95 mm, toe tips ~20 mm). > 0: shift the clip vertically so that the
  // standing ankle (10th percentile over the clip of the lower ankle per frame) is this high above
  // the floor z = 0, mm. [0, 300].
  double ankle_height_mm = 0.0;
  // Time in the clip at simulation time 0, seconds. >= 0.
  double start_s = 0.0;
  BvhLoopMode loop = BvhLoopMode::kHold;

  void Check() const;
};

// The 32 Azure joint trajectories of a mapped clip, in the simulator's world frame (Z up, mm),
// sampled at the BVH frame rate; JointsAt() resamples at any time by linear interpolation between the
// two neighbouring BVH frames (120 Hz -> the rig's 30 fps or any capture instant).
struct AzureJointTrack {
  double frame_time_s = 0.0;
  BvhLoopMode loop = BvhLoopMode::kHold;
  double start_s = 0.0;
  double stature_mm = 0.0;       // rest-pose stature after scaling (floor to head top), mm
  double ankle_height_mm = 0.0;  // standing ankle height (10th percentile of the lower ankle), mm
  std::vector<std::array<Eigen::Vector3d, kNumJoints>> frames;

  double duration_s() const { return frames.size() > 1 ? (frames.size() - 1) * frame_time_s : 0.0; }
  // Joints at simulation time t (seconds; loop mode and start_s applied).
  std::array<Eigen::Vector3d, kNumJoints> JointsAt(double t_s) const;
};

// Names of the CMU joints the mapping needs (3dsMax-friendly CMU BVH naming).
const std::vector<std::string>& RequiredCmuBvhJoints();

// Maps a CMU-named BVH onto the 32 Azure joints (docs/simulator.md §3). kInvalidArgument naming the
// missing joint when the skeleton is not CMU-style ("BVH has no joint 'LeftKnee' (needed for
// KNEE_LEFT)"), or when it has no frames.
StatusOr<AzureJointTrack> MapBvhToAzure(const BvhMotion& motion, const BvhMappingOptions& options);

}  // namespace kinmocap
