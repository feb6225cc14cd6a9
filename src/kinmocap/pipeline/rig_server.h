// File: rig_server.h
// -----------------------------------------------------------------------------
// `kinmocap serve`: the fusion server of a rig spread over several PCs
// (docs/live.md "A rig over several PCs"). RigServer turns the nodes' DDS topics
// (net/server_link.h) into what the live pipeline takes from a rig on one PC
// (pipeline/live_capture.h LiveInputs: one queue of body frames, IMU samples,
// events, and the devices' health), so `serve` synchronizes by device timestamp,
// fuses, stores and streams exactly as `capture` does.
//
// Start, before any frame:
//   1. wait for the nodes: until every expected device (the rig calibration's) is announced by a live node;
//   2. plan the whole chain from the devices' jacks (device/live_rig.h PlanRig: the master is the device
//      with only its sync-out cable connected; subordinates in node-name order; each device's delay);
//   3. the start barrier (Microsoft's rule across PCs): "start-subordinates" with the plan, wait until every
//      node without the master has started, then "start-master". Nodes that already run (this server was
//      restarted) are not started again: the server goes on with the chain as it runs.
// Then a thread receives: frames (their device index from the plan, their host time the arrival here),
// IMU, health, node states. A node whose DDS instance is no longer alive (its lease, DdsOptions::lease_s,
// ran out: killed, paused, cut off) is a kLost event for each of its devices, its return a kRejoined event;
// bad messages are dropped and counted (a kWarning event for the first ones). Host clocks: each node's
// offset from this host is measured with NTP's exchange (net/host_clock.h) and used only for the transport
// latency figures.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<RigServer> server,
//                             RigServer::Start(std::move(link), serials, RigServerOptions(), stop, say));
//   RunLiveCapture(server->devices(), {&server->frames(), &server->imu(), &server->events(), health}, ...);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/device/live_rig.h"
#include "kinmocap/model/live_frame.h"
#include "kinmocap/net/host_clock.h"
#include "kinmocap/net/server_link.h"
#include "kinmocap/pipeline/live_capture.h"
#include "kinmocap/util/bounded_queue.h"
#include "kinmocap/util/latency_window.h"
#include "kinmocap/util/status.h"

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace kinmocap {

struct RigServerOptions {
  LiveRigOptions chain;                 // what the chain's plan uses: fps, delay_scheme, delay_step_us
  double wait_for_nodes_s = 60.0;       // > 0
  double start_timeout_s = 20.0;        // > 0: each step of the barrier
  double clock_probe_interval_s = 1.0;  // > 0
  std::size_t frame_queue_capacity = 256;
  std::size_t imu_queue_capacity = 16384;
  std::size_t event_queue_capacity = 1024;
  int bad_message_events = 10;  // the first N bad messages are events (all are counted)

  void Check() const;  // throws std::invalid_argument naming the field
};

class RigServer {
 public:
  // `expected_serials`: every device the server waits for (those of the rig calibration); empty: the first
  // `expected_devices` devices announced. `say` (optional) gets one line per step, for the terminal.
  // Errors: nodes missing after wait_for_nodes_s (named), a chain that does not plan (no master, two, a
  // subordinate without a sync-in cable), the frame rates of the nodes differ, a barrier step timed out, a
  // node failed to start (its text), `stop` set while waiting.
  static StatusOr<std::unique_ptr<RigServer>> Start(std::unique_ptr<ServerLink> link,
                                                    const std::vector<std::string>& expected_serials,
                                                    std::size_t expected_devices,
                                                    const RigServerOptions& options,
                                                    const std::atomic<bool>& stop,
                                                    const std::function<void(const std::string&)>& say);
  ~RigServer();
  RigServer(const RigServer&) = delete;
  RigServer& operator=(const RigServer&) = delete;

  const std::vector<DeviceInfo>& devices() const { return devices_; }  // the chain's order (0 = master)
  std::vector<std::string> node_of_device() const;                     // the node holding each device
  bool restarted_chain() const { return chain_was_running_; }  // the nodes were running when it started

  BoundedQueue<LiveBodyFrame>& frames() { return *frames_; }
  BoundedQueue<LiveImuSample>& imu() { return *imu_; }
  BoundedQueue<RigEvent>& events() { return *events_; }
  std::vector<LiveDeviceHealth> health() const;  // thread-safe, chain order

  // Joins the receiving thread and closes the queues (what they hold can still be taken). Idempotent.
  void Stop();

  struct NodeStats {
    std::string node;
    std::int64_t frames = 0;
    int lost = 0, rejoined = 0;
    bool alive = false;
    bool clock_measured = false;
    double clock_offset_ms = 0.0, clock_round_trip_ms = 0.0;  // node minus server; error <= round trip / 2
    double transport_p50_ms = 0.0, transport_p99_ms = 0.0;    // node published -> taken here
  };
  std::vector<NodeStats> node_stats() const;  // thread-safe, by node name
  std::int64_t bad_messages() const;
  std::int64_t unknown_device_frames() const;  // frames of a serial not in the plan (dropped)

 private:
  struct Node {
    NodeState state;
    bool alive = false;
    std::int64_t last_heard_us = 0;
    std::int64_t lost_us = 0;
    HostClockEstimator clock;
    std::shared_ptr<LatencyWindow> transport = std::make_shared<LatencyWindow>(2048);  // recent frames
    std::int64_t frames = 0;
    int lost = 0, rejoined = 0;
    std::map<std::string, DeviceHealthMessage> health;  // by serial
  };
  RigServer() = default;
  void Apply(ServerLink::Received& received, bool running);
  void Receive();
  void Post(int device_index, RigEventKind kind, std::string text);

  RigServerOptions options_;
  std::unique_ptr<ServerLink> link_;
  std::vector<DeviceInfo> devices_;
  std::map<std::string, int> index_of_serial_;
  // Per device (chain order): the capture index last received and the offset that keeps the session's
  // per-device sequence increasing across node restarts (a restarted node counts from 0 again).
  struct Sequence {
    std::int64_t last_in = -1, last_out = -1, offset = 0;
  };
  std::vector<Sequence> sequences_;
  bool chain_was_running_ = false;
  std::unique_ptr<BoundedQueue<LiveBodyFrame>> frames_;
  std::unique_ptr<BoundedQueue<LiveImuSample>> imu_;
  std::unique_ptr<BoundedQueue<RigEvent>> events_;
  mutable std::mutex mutex_;  // nodes_, counters
  std::map<std::string, Node> nodes_;
  std::int64_t bad_messages_ = 0, unknown_frames_ = 0;
  std::atomic<bool> stopping_{false};
  std::thread thread_;
};

}  // namespace kinmocap
