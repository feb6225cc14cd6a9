// File: body.h
// -----------------------------------------------------------------------------
// Body and BodyFrame: what one device's body tracker gives per capture, in that
// device's depth-camera frame (+X right, +Y down, +Z forward, mm), exactly the
// k4abt_body_t / k4abt_frame_t content. Every device source (simulator,
// recording, import, live device) produces std::vector<BodyFrame> per device.
//
// Example:
//   BodyFrame frame;
//   frame.device_index = 1;
//   frame.device_timestamp = std::chrono::microseconds(800222);
//   Body& body = frame.bodies.emplace_back();
//   body.joint(JointId::kPelvis).position_mm = {0, 200, 2500};
//   body.joint(JointId::kPelvis).confidence = Confidence::kMedium;
#pragma once

#include "kinmocap/skeleton/joints.h"
#include "kinmocap/skeleton/rigid.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <chrono>
#include <cstdint>
#include <vector>

namespace kinmocap {

inline constexpr std::uint32_t kInvalidBodyId = 0xFFFFFFFFu;  // K4ABT_INVALID_BODY_ID

struct Joint {
  Eigen::Vector3f position_mm = Eigen::Vector3f::Zero();
  // Normalized, (w, x, y, z) as k4a_quaternion_t. Eigen stores it x,y,z,w internally; use .w() etc.
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
  Confidence confidence = Confidence::kNone;
};

struct Body {
  std::uint32_t id = kInvalidBodyId;  // tracker body id: per device, frame-to-frame only
  std::array<Joint, kNumJoints> joints{};

  Joint& joint(JointId j) { return joints[Index(j)]; }
  const Joint& joint(JointId j) const { return joints[Index(j)]; }

  // Number of joints with confidence >= min_confidence.
  int CountAtLeast(Confidence min_confidence) const;
};

// The body as seen in the target frame: positions and orientations transformed.
Body TransformBody(const Rigid3d& target_from_source, const Body& body_in_source);

// The same skeleton with every left joint relabelled right and vice versa (positions,
// orientations and confidences exchanged between mirror partners). Undoes (or causes)
// the tracker's left/right swap when the person faces away (docs/azure-kinect.md P12).
Body MirrorSwapBody(const Body& body);

struct BodyFrame {
  int device_index = 0;                           // index of the device in the session (0 = master)
  std::chrono::microseconds device_timestamp{0};  // device clock, µs (k4abt_frame_get_device_timestamp_usec)
  std::vector<Body> bodies;
};

}  // namespace kinmocap
