// File: node_link.h
// -----------------------------------------------------------------------------
// A capture node's side of the rig's DDS topics (docs/live.md "A rig over
// several PCs"; topics and QoS in net/dds_participant.h): it publishes
//   rt/kinmocap/<rig>/nodes        its state and its devices' metadata and factory calibration
//                                  (durable: a server started later gets it; key: the node's name)
//   rt/kinmocap/<rig>/body_frames  every body frame of its devices (device and host times)
//   rt/kinmocap/<rig>/imu          its devices' IMU samples in batches
//   rt/kinmocap/<rig>/health       once a second: per device fps, tracker latency, drops
// and reads rt/kinmocap/<rig>/control, the server's start barrier (net/rig_messages.h ChainControl), and
// rt/kinmocap/<rig>/clock, the server's clock probes, which PublishHealth answers (net/host_clock.h).
//
// Publishing never blocks the caller for long: the writers keep the last N samples (keep-last), so a slow
// reader loses the oldest, not the node. A node that stops cleanly says "stopped" and unregisters; one that
// is killed or paused is seen as gone by its lease (DdsOptions::lease_s).
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<NodeLink> link, NodeLink::Create(dds_options, "pc2"));
//   link->PublishState(state);
//   while (!link->TakeControl()) ...;
//   link->PublishFrame(message);
#pragma once

#include "kinmocap/net/dds_participant.h"
#include "kinmocap/net/rig_messages.h"
#include "kinmocap/util/status.h"

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

class NodeLink {
 public:
  // `node`: the node's name in the rig, 1..64 characters [A-Za-z0-9_.-].
  static StatusOr<std::unique_ptr<NodeLink>> Create(const DdsOptions& options, const std::string& node);
  ~NodeLink();
  NodeLink(const NodeLink&) = delete;
  NodeLink& operator=(const NodeLink&) = delete;

  const std::string& node() const { return node_; }
  // New for every run of a node (host clock and process id): the server tells a restarted node apart.
  std::int64_t boot_id() const { return boot_id_; }

  Status PublishState(const NodeState& state);    // state.node / boot_id are set here
  Status PublishFrame(BodyFrameMessage message);  // by value: the caller moves its frame in
  Status PublishImu(const std::string& serial, const std::vector<LiveImuSample>& samples);
  // With the answer to the newest clock probe (health.echo_* are set here).
  Status PublishHealth(const NodeHealth& health);

  // The newest valid control message since the last call (none: nothing new). Bad ones are counted.
  std::optional<ChainControl> TakeControl();
  // How many servers read this node's body frames now.
  int MatchedServers() const;

  std::int64_t bad_messages() const { return bad_messages_; }

 private:
  NodeLink() = default;
  std::unique_ptr<DdsParticipant> dds_;
  std::string node_;
  std::int64_t boot_id_ = 0;
  static void OnClock(dds_entity_t reader, void* arg);  // Cyclone's receive thread: timestamps the probe
  void TakeClock();
  dds_entity_t state_writer_ = 0, frame_writer_ = 0, imu_writer_ = 0, health_writer_ = 0, control_reader_ = 0,
               clock_reader_ = 0;
  std::mutex probe_mutex_;
  std::int64_t probe_server_us_ = 0, probe_received_us_ = 0;  // guarded by probe_mutex_
  std::atomic<std::int64_t> bad_messages_{0};
};

}  // namespace kinmocap
