// File: body_selection.h
// -----------------------------------------------------------------------------
// One body per device for the single-person fusion of the paper (Jeong, Wang,
// Shah 2020, "A Low-Cost Motion Capture System for Body Tracking using
// Synchronized Azure Kinect DK"). The original system always took body index 0
// of every device (docs/azure-kinect.md pitfall P13); here the choice is explicit and
// deterministic:
//   - reference device: the master (device 0), or, when it is missing or holds no
//     usable body, the first device in session order that does;
//   - reference body: in the reference device, the body with the most joints at or
//     above min_confidence; ties -> lowest tracker id (then lowest index);
//   - every other device: the body whose anchor (below), mapped into the master
//     colour frame, is nearest the reference body's anchor; ties -> lowest id.
// Anchor of a body: its pelvis when the pelvis is >= min_confidence, else the mean
// of its joints >= min_confidence; a body with no such joint is never selected.
// Multi-person association (a global assignment with gating) is issue 6's work.
//
// Example:
//   const BodySelection selection =
//       SelectOneBodyPerDevice(frames, master_color_from_device_depth, Confidence::kLow);
//   for (int d = 0; d < selection.num_devices(); ++d)
//     if (selection.body_index[d]) Use(frames[d]->bodies[*selection.body_index[d]]);
#pragma once

#include "kinmocap/skeleton/body.h"
#include "kinmocap/skeleton/rigid.h"

#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <vector>

namespace kinmocap {

// The body's anchor in its own frame (mm): the pelvis when >= min_confidence, else the mean of
// the joints >= min_confidence; nullopt when no joint reaches min_confidence.
std::optional<Eigen::Vector3f> BodyAnchor(const Body& body, Confidence min_confidence);

// Index into `bodies` of the body with the most joints >= min_confidence (ties: lowest tracker
// id, then lowest index); nullopt when no body has any such joint.
std::optional<std::size_t> SelectMostConfidentBody(const std::vector<Body>& bodies,
                                                   Confidence min_confidence);

// Index into `bodies` (in device depth frame) of the body whose anchor, mapped by
// master_color_from_device_depth, is nearest reference_anchor_in_master_color (mm); ties: lowest
// tracker id, then lowest index. Bodies without an anchor are skipped; nullopt when none is left.
std::optional<std::size_t> SelectNearestBody(const std::vector<Body>& bodies,
                                             const Rigid3d& master_color_from_device_depth,
                                             const Eigen::Vector3f& reference_anchor_in_master_color,
                                             Confidence min_confidence);

struct BodySelection {
  int reference_device = -1;                           // -1: no device holds a usable body
  std::vector<std::optional<std::size_t>> body_index;  // per device (session order): chosen body

  int num_devices() const { return static_cast<int>(body_index.size()); }
  int NumSelected() const {
    int n = 0;
    for (const auto& b : body_index) n += b.has_value() ? 1 : 0;
    return n;
  }
};

// The rule of this file over one synchronized set. frames[d] is device d's body frame or nullptr
// when the device is missing from the set; master_color_from_device_depth[d] maps device d's depth
// frame into the master colour frame. Throws std::invalid_argument if the two sizes differ.
BodySelection SelectOneBodyPerDevice(const std::vector<const BodyFrame*>& frames,
                                     const std::vector<Rigid3d>& master_color_from_device_depth,
                                     Confidence min_confidence);

}  // namespace kinmocap
