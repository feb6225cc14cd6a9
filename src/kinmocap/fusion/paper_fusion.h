// File: paper_fusion.h
// -----------------------------------------------------------------------------
// Fusion by confidence level, the rule of Jeong, Wang, Shah 2020 ("A Low-Cost
// Motion Capture System for Body Tracking using Synchronized Azure Kinect DK",
// Section 3, step 4: "combine streams of the higher confidence level; if equal,
// take the average"), with the original code's mistakes fixed
// (docs/azure-kinect.md P5, P7, P10, P13, P14):
//
//   1. Every device's skeleton goes into the master colour frame with
//      master_color_from_device_depth = master_color_from_master_depth *
//      master_depth_from_device_depth (applied right to left: device depth ->
//      master depth -> master colour; see MasterColorFromDeviceDepth()).
//   2. One body per device (fusion/body_selection.h).
//   3. Per joint, over the selected bodies: L = the highest confidence level
//      present (>= options.min_confidence; HIGH counts when present but is never
//      required). The devices at level L contribute: one -> its joint; several ->
//      the mean position and the mean orientation of the quaternions sign-aligned
//      to the first contributor (dot >= 0), renormalized, reported with w >= 0.
//      Fused confidence = L. Devices that had the joint at a lower usable level
//      are flagged in rejected_devices. No device >= min_confidence -> a NONE joint
//      at the origin with identity orientation and zero provenance.
//   4. Every fused joint records contributing_devices (bit d = device d).
//
// FusionOptions::method selects the rule: kPaper (this file, stateless, per set) or
// kKinmocap, the robust multi-person fusion of fusion/robust_fusion.h (association,
// flip handling, weighting), which keeps tracks across sets and so runs through
// RobustFuser, not Fuse(); pipeline/session.h FuseSession picks the right one.
//
// Example:
//   const std::vector<Rigid3d> transforms = MasterColorFromDeviceDepth(rig);
//   FusionOptions options;
//   FusionStats stats;
//   for (const SyncedSet& set : sets) {
//     const FusedFrame fused =
//         Fuse(FramesOfSet(set, streams), transforms, set.timestamp, options, &stats);
//   }
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/skeleton/body.h"
#include "kinmocap/skeleton/rigid.h"

#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

namespace kinmocap {

enum class FusionMethod {
  kPaper,     // highest confidence level wins, ties averaged (Jeong et al. 2020)
  kKinmocap,  // robust multi-person fusion (fusion/robust_fusion.h) + temporal filter (filter/)
};
std::string_view FusionMethodName(FusionMethod method);  // "paper", "kinmocap"
std::optional<FusionMethod> FusionMethodFromName(std::string_view name);

struct FusionOptions {
  // Fusion rule.
  FusionMethod method = FusionMethod::kPaper;
  // Lowest confidence level a device's joint needs to contribute, and the level counted when
  // choosing bodies. LOW..HIGH; NONE is not allowed (NONE joints are out of range).
  Confidence min_confidence = Confidence::kLow;

  void Check() const;
};

// Running counts over the sets fused; pass the same object to every call.
struct FusionStats {
  std::int64_t num_sets = 0;               // sets fused
  std::int64_t num_sets_without_body = 0;  // sets in which no device held a usable body (no output body)
  // Output joints per fused confidence level (index = Confidence value).
  std::array<std::int64_t, kNumConfidenceLevels> num_joints_by_confidence{};
  // Per device (session order; resized on first use):
  std::vector<std::int64_t> num_sets_present;        // device had a frame in the set
  std::vector<std::int64_t> num_bodies_selected;     // a body of the device was selected
  std::vector<std::int64_t> num_reference;           // the device gave the reference body
  std::vector<std::int64_t> num_joints_contributed;  // joints of the device used in the output
  std::vector<std::int64_t>
      num_joints_outranked;  // usable joints not used: another device was more confident
};

// master_color_from_device_depth for every device of the rig, session order:
// rig.master_color_from_master_depth * rig.devices[d].master_depth_from_device_depth (P5 order).
std::vector<Rigid3d> MasterColorFromDeviceDepth(const RigCalibration& rig);

// The frames of one synchronized set: frames[d] points into streams[d].frames, nullptr when device
// d is missing from the set. Throws std::invalid_argument when the set and the streams disagree in
// device count or an index is out of range. The pointers live as long as `streams`.
std::vector<const BodyFrame*> FramesOfSet(const SyncedSet& set, const std::vector<DeviceStream>& streams);

// The paper's per-joint rule on bodies already in the master colour frame: bodies[d] is device d's
// selected body or nullptr. Throws std::invalid_argument for more than kMaxDevices devices.
FusedBody FuseBodiesPaper(const std::vector<const Body*>& bodies_in_master_color,
                          const FusionOptions& options);

// One synchronized set through the paper's rule (steps 1-4 above). frames[d]: device d's frame or
// nullptr; master_color_from_device_depth[d]: its transform; timestamp: the set's time
// (SyncedSet::timestamp), copied to the output. The output holds one body (person_id 0), or none
// when no device holds a usable body. Throws std::invalid_argument on size mismatch, more than
// kMaxDevices devices, or invalid options.
FusedFrame FusePaper(const std::vector<const BodyFrame*>& frames,
                     const std::vector<Rigid3d>& master_color_from_device_depth,
                     std::chrono::microseconds timestamp,
                     const FusionOptions& options,
                     FusionStats* stats = nullptr);

// Dispatches on options.method; same contract as FusePaper. kKinmocap is stateful and throws
// std::invalid_argument here (use RobustFuser).
FusedFrame Fuse(const std::vector<const BodyFrame*>& frames,
                const std::vector<Rigid3d>& master_color_from_device_depth,
                std::chrono::microseconds timestamp,
                const FusionOptions& options,
                FusionStats* stats = nullptr);

}  // namespace kinmocap
