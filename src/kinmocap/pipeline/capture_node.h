// File: capture_node.h
// -----------------------------------------------------------------------------
// `kinmocap node`: one PC's part of a rig spread over several PCs (docs/live.md
// "A rig over several PCs"). The node's live rig (device/live_rig.h, opened with
// LiveRigOptions::chain_part) is announced on DDS (net/node_link.h) with each
// device's metadata and factory calibration, and waits for the server's start
// barrier:
//
//   server: "start-subordinates" + the chain's plan  -> a node without the master applies the plan's
//                                                        roles and delays, starts its devices, says "started"
//   server: "start-master" (every other node started) -> the node holding the master starts it (and its own
//                                                        subordinates first, as LiveRig always does)
//
// A node started (or restarted) after the chain runs reads the newest step at once (the control topic is
// durable) and starts. Then every body frame, IMU sample and, once a second, the devices' health go out
// until `stop`, the duration, or the rig stopping; the node never waits for the server (keep-last writers).
// A node without a server keeps capturing and publishing: a server started later catches up.
//
// Example:
//   RunCaptureNode(rig.get(), jacks, link.get(), CaptureNodeOptions(), stop, print);
#pragma once

#include "kinmocap/device/connected_devices.h"
#include "kinmocap/device/live_rig.h"
#include "kinmocap/net/node_link.h"
#include "kinmocap/util/status.h"

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace kinmocap {

struct CaptureNodeOptions {
  double duration_s = 0.0;           // >= 0; 0: until stopped. Counted from the devices' start.
  double health_interval_s = 1.0;    // > 0
  double progress_interval_s = 1.0;  // > 0
  double imu_batch_s = 0.02;         // > 0: IMU samples go out in batches this long

  void Check() const;  // throws std::invalid_argument naming the field
};

struct CaptureNodeProgress {
  double elapsed_s = 0.0;  // since the node started
  std::string state;       // "waiting for the server's start", "capturing"
  int servers = 0;         // servers reading the body frames now
  struct Device {
    std::string serial;
    std::string role;
    bool connected = true;
    double fps = 0.0;
    std::int64_t published = 0;
  };
  std::vector<Device> devices;
  std::int64_t publish_errors = 0;
};
std::string FormatCaptureNodeProgress(const CaptureNodeProgress& progress);

struct CaptureNodeResult {
  std::int64_t frames = 0, imu_samples = 0, events = 0, publish_errors = 0;
  bool started = false;
  std::string stop_reason;
  std::vector<std::string> events_text;  // the rig's events, in order
};

// `jacks`: the connected devices as listed before the rig was opened (their sync cables). Returns when
// stopped; errors: the rig's start failing (also announced as state "failed"), the plan not fitting.
StatusOr<CaptureNodeResult> RunCaptureNode(LiveRig* rig,
                                           const std::vector<ConnectedDevice>& jacks,
                                           NodeLink* link,
                                           const CaptureNodeOptions& options,
                                           const std::atomic<bool>& stop,
                                           const std::function<void(const CaptureNodeProgress&)>& progress);

}  // namespace kinmocap
