// File: server_link.h
// -----------------------------------------------------------------------------
// The fusion server's side of the rig's DDS topics (net/node_link.h has the
// node's): it reads every node's state, body frames, IMU batches and health, and
// publishes the start barrier (rt/kinmocap/<rig>/control, durable, so a node
// started later or restarted reads the newest step at once).
//
// A node is lost when its state's DDS instance is no longer alive: its
// participant's lease ran out (killed, paused, cut off) or it stopped. Poll
// reports that once per loss; the node's next state (a restarted node, or a
// paused one resumed) is a new announcement.
//
// Bad messages (wrong version, a field out of range, metadata that does not
// parse: net/rig_messages.h) are dropped, counted and reported as one line each;
// what the DDS deserializer rejects never arrives.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<ServerLink> link, ServerLink::Create(dds_options));
//   ServerLink::Received received;
//   link->Poll(std::chrono::milliseconds(100), &received);
#pragma once

#include "kinmocap/net/dds_participant.h"
#include "kinmocap/net/rig_messages.h"
#include "kinmocap/util/status.h"

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace kinmocap {

class ServerLink {
 public:
  static StatusOr<std::unique_ptr<ServerLink>> Create(const DdsOptions& options);
  ~ServerLink();
  ServerLink(const ServerLink&) = delete;
  ServerLink& operator=(const ServerLink&) = delete;

  std::int64_t boot_id() const { return boot_id_; }
  const std::string& rig() const { return dds_->options().rig; }
  bool secure() const { return dds_->options().secure; }
  Status PublishControl(const ChainControl& control);  // server_boot_id set here
  // A clock probe (rt/kinmocap/<rig>/clock) stamped now; nodes answer it in their health (net/host_clock.h).
  Status PublishClockProbe();

  struct Received {
    std::vector<NodeState> states;        // announcements, in arrival order
    std::vector<std::string> lost_nodes;  // nodes whose state is no longer alive
    std::vector<BodyFrameMessage> frames;
    std::vector<std::pair<std::string, std::vector<LiveImuSample>>> imu;  // serial, samples
    std::vector<NodeHealth> health;
    std::vector<std::int64_t> health_received_us;  // this host's clock when each health message was taken
    std::vector<std::string> bad;                  // one line per dropped message: what was wrong
    void clear();
  };
  // Waits up to `timeout` for anything to arrive, then takes all there is (appended to *out).
  void Poll(std::chrono::milliseconds timeout, Received* out);

  struct Stats {
    std::int64_t frames = 0, states = 0, health = 0, imu_batches = 0, bad = 0;
  };
  Stats stats() const { return stats_; }

 private:
  ServerLink() = default;
  void TakeStates(Received* out);
  void TakeFrames(Received* out);
  void TakeImu(Received* out);
  void TakeHealth(Received* out);

  std::unique_ptr<DdsParticipant> dds_;
  std::int64_t boot_id_ = 0;
  dds_entity_t clock_writer_ = 0;
  dds_entity_t control_writer_ = 0, state_reader_ = 0, frame_reader_ = 0, imu_reader_ = 0, health_reader_ = 0;
  dds_entity_t waitset_ = 0;
  Stats stats_;
};

}  // namespace kinmocap
