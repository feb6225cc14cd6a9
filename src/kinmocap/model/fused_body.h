// File: fused_body.h
// -----------------------------------------------------------------------------
// The fused output: per synchronized set, one skeleton per person in the
// master colour-camera frame (mm), every joint with a fused confidence and its
// provenance (which devices contributed); a FusedSession is the whole take's
// frames with the devices' serials. Written by io/fused_stream (JSON, CSV).
//
// Example:
//   for (const FusedBody& body : frame.bodies)
//     for (JointId j : AllJoints())
//       if (body.joint(j).confidence >= Confidence::kMedium) Plot(body.joint(j).position_mm);
#pragma once

#include "kinmocap/skeleton/body.h"

#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace kinmocap {

inline constexpr int kMaxDevices = 32;  // provenance masks are 32-bit

struct FusedJoint {
  Eigen::Vector3f position_mm = Eigen::Vector3f::Zero();  // master colour frame
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
  Confidence confidence = Confidence::kNone;
  std::uint32_t contributing_devices = 0;  // bit d set: device d's joint was used
  std::uint32_t rejected_devices = 0;      // bit d set: device d had the joint but it was rejected
  float sigma_mm = 0.0f;                   // 1-sigma position uncertainty, 0 if unknown
  bool predicted = false;                  // filled by a gap filler / prediction, not observed

  bool Contributed(int device) const { return (contributing_devices >> device) & 1u; }
};

struct FusedBody {
  std::uint32_t person_id = 0;  // global person id (0 for the single person of the paper's rule)
  std::array<FusedJoint, kNumJoints> joints{};
  FusedJoint& joint(JointId j) { return joints[Index(j)]; }
  const FusedJoint& joint(JointId j) const { return joints[Index(j)]; }
};

struct FusedFrame {
  std::chrono::microseconds timestamp{0};  // SyncedSet::timestamp (master clock, µs)
  std::uint32_t devices_present = 0;       // bit d set: device d had a frame in this set
  std::vector<FusedBody> bodies;
};

struct FusedSession {
  // Serial of every device of the session in session order (0 = master); bit d of the
  // frames' device masks refers to device_serials[d]. At most kMaxDevices.
  std::vector<std::string> device_serials;
  std::vector<FusedFrame> frames;  // synchronized-set order
};

}  // namespace kinmocap
