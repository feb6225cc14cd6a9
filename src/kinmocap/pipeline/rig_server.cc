#include "kinmocap/pipeline/rig_server.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <set>

namespace kinmocap {
namespace {

std::string SecondsText(double s) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.2f", s);
  return text;
}

bool HoldsMaster(const NodeState& state) {
  for (const NodeDevice& d : state.devices) {
    if (d.sync_out && !d.sync_in) return true;
  }
  return false;
}

}  // namespace

void RigServerOptions::Check() const {
  chain.Check();
  THROW_CHECK(wait_for_nodes_s > 0 && start_timeout_s > 0 && clock_probe_interval_s > 0,
              "wait_for_nodes_s, start_timeout_s and clock_probe_interval_s must be positive");
  THROW_CHECK(frame_queue_capacity >= 1 && imu_queue_capacity >= 1 && event_queue_capacity >= 1,
              "queue capacities must be at least 1");
  THROW_CHECK_GE(bad_message_events, 0, "bad_message_events must not be negative");
}

StatusOr<std::unique_ptr<RigServer>> RigServer::Start(std::unique_ptr<ServerLink> link,
                                                      const std::vector<std::string>& expected_serials,
                                                      std::size_t expected_devices,
                                                      const RigServerOptions& options,
                                                      const std::atomic<bool>& stop,
                                                      const std::function<void(const std::string&)>& say) {
  options.Check();
  THROW_CHECK(link != nullptr, "RigServer::Start needs a ServerLink");
  std::unique_ptr<RigServer> server(new RigServer());
  server->options_ = options;
  server->link_ = std::move(link);
  server->frames_ = std::make_unique<BoundedQueue<LiveBodyFrame>>(options.frame_queue_capacity);
  server->imu_ = std::make_unique<BoundedQueue<LiveImuSample>>(options.imu_queue_capacity);
  server->events_ = std::make_unique<BoundedQueue<RigEvent>>(options.event_queue_capacity);
  const auto tell = [&](const std::string& line) {
    if (say) say(line);
  };
  ServerLink::Received received;
  const auto poll = [&](int ms) {
    received.clear();
    server->link_->Poll(std::chrono::milliseconds(ms), &received);
    server->Apply(received, false);
  };
  // The announced devices of the live nodes, by serial -> node.
  const auto announced = [&] {
    std::map<std::string, std::string> node_of;
    std::lock_guard<std::mutex> lock(server->mutex_);
    for (const auto& [name, node] : server->nodes_) {
      if (!node.alive || node.state.state == "stopped" || node.state.state == "failed") continue;
      for (const NodeDevice& d : node.state.devices) node_of[d.serial] = name;
    }
    return node_of;
  };

  // 1. Wait for the nodes.
  tell("waiting for the nodes of rig '" + server->link_->rig() + "'");
  const std::int64_t wait_until =
      HostNowUs() + static_cast<std::int64_t>(std::llround(options.wait_for_nodes_s * 1e6));
  std::int64_t next_say = HostNowUs();
  std::map<std::string, std::string> node_of;
  for (;;) {
    if (stop.load()) return UnavailableError("stopped while waiting for the nodes");
    poll(100);
    node_of = announced();
    std::vector<std::string> missing;
    if (!expected_serials.empty()) {
      for (const std::string& serial : expected_serials) {
        if (!node_of.count(serial)) missing.push_back(serial);
      }
    }
    const bool complete = expected_serials.empty()
                              ? node_of.size() >= expected_devices && expected_devices > 0
                              : missing.empty();
    if (complete) break;
    const std::int64_t now = HostNowUs();
    std::string have;
    {
      std::lock_guard<std::mutex> lock(server->mutex_);
      for (const auto& [name, node] : server->nodes_) {
        if (!node.alive) continue;
        have += (have.empty() ? "" : ", ") + name + " (" + std::to_string(node.state.devices.size()) +
                (node.state.devices.size() == 1 ? " device)" : " devices)");
      }
    }
    std::string missing_text;
    for (const std::string& s : missing) missing_text += (missing_text.empty() ? "" : ", ") + s;
    if (expected_serials.empty()) {
      missing_text =
          std::to_string(expected_devices - std::min(expected_devices, node_of.size())) + " more devices";
    }
    if (now >= wait_until) {
      return UnavailableError(
          "nodes missing after " + SecondsText(options.wait_for_nodes_s) + " s: waiting for " + missing_text +
          " (nodes here: " + (have.empty() ? "none" : have) + "; is `kinmocap node --rig " +
          server->link_->rig() + "` running on each PC, in the same DDS domain" +
          (server->link_->secure() ? ", with --keys of this rig's keys (a node whose certificate is not of "
                                     "the rig's CA is refused)?)"
                                   : "?)"));
    }
    if (now >= next_say) {
      tell("waiting for " + missing_text + " (nodes here: " + (have.empty() ? "none" : have) + ")");
      next_say = now + 2'000'000;
    }
  }

  // 2. The chain's plan, over every expected device of every node (nodes in name order).
  std::vector<ConnectedDevice> chain;
  std::map<std::string, DeviceInfo> info_of;
  std::set<std::string> chain_nodes;
  {
    std::lock_guard<std::mutex> lock(server->mutex_);
    for (const auto& [name, node] : server->nodes_) {
      if (!node.alive) continue;
      for (const NodeDevice& d : node.state.devices) {
        if (!expected_serials.empty() &&
            std::find(expected_serials.begin(), expected_serials.end(), d.serial) == expected_serials.end()) {
          continue;
        }
        if (expected_serials.empty() && chain.size() >= expected_devices) continue;
        if (node_of[d.serial] != name) {
          return FailedPreconditionError("device " + d.serial + " is announced by two nodes, " + name +
                                         " and " + node_of[d.serial] +
                                         " (one device, one node; are two nodes running "
                                         "with the same devices?)");
        }
        ConnectedDevice& c = chain.emplace_back();
        c.index = static_cast<std::uint32_t>(chain.size() - 1);
        c.serial = d.serial;
        c.sync_in = d.sync_in;
        c.sync_out = d.sync_out;
        info_of[d.serial] = d.info;
        chain_nodes.insert(name);
      }
    }
  }
  StatusOr<std::vector<RigDevicePlan>> plan = PlanRig(chain, options.chain);
  if (!plan.ok()) return plan.status().WithPrefix("the rig's chain over its nodes");
  for (const RigDevicePlan& p : *plan) {
    DeviceInfo info = info_of[p.serial];
    if (info.fps != info_of[plan->front().serial].fps) {
      return FailedPreconditionError("device " + p.serial + " of node " + node_of[p.serial] + " runs at " +
                                     std::to_string(info.fps) + " fps, the master at " +
                                     std::to_string(info_of[plan->front().serial].fps) +
                                     ": every device of a chain needs the same frame rate (--fps)");
    }
    info.role = p.role;
    info.depth_delay_off_color_us = p.depth_delay_off_color_us;
    info.subordinate_delay_off_master_us = p.subordinate_delay_off_master_us;
    server->index_of_serial_[p.serial] = static_cast<int>(server->devices_.size());
    server->devices_.push_back(std::move(info));
  }
  std::string plan_text;
  for (const RigDevicePlan& p : *plan) {
    plan_text += (plan_text.empty() ? "" : ", ") + p.serial + " " + std::string(DeviceRoleName(p.role)) +
                 " on " + node_of[p.serial];
  }
  tell("chain: " + plan_text);
  server->sequences_.assign(server->devices_.size(), Sequence());

  // 3. The start barrier.
  const auto node_started = [&](const std::string& name) {
    std::lock_guard<std::mutex> lock(server->mutex_);
    auto it = server->nodes_.find(name);
    return it != server->nodes_.end() && it->second.alive && it->second.state.state == "started";
  };
  const auto node_failed = [&]() -> std::optional<std::string> {
    std::lock_guard<std::mutex> lock(server->mutex_);
    for (const std::string& name : chain_nodes) {
      auto it = server->nodes_.find(name);
      if (it != server->nodes_.end() && it->second.state.state == "failed") {
        return "node " + name + " could not start: " + it->second.state.text;
      }
    }
    return std::nullopt;
  };
  const auto wait_started = [&](const std::vector<std::string>& names, const std::string& step) -> Status {
    const std::int64_t until =
        HostNowUs() + static_cast<std::int64_t>(std::llround(options.start_timeout_s * 1e6));
    for (;;) {
      if (stop.load()) return UnavailableError("stopped while starting the chain");
      if (std::optional<std::string> failed = node_failed()) return FailedPreconditionError(*failed);
      bool all = true;
      std::string waiting;
      for (const std::string& name : names) {
        if (!node_started(name)) {
          all = false;
          waiting += (waiting.empty() ? "" : ", ") + name;
        }
      }
      if (all) return Status::Ok();
      if (HostNowUs() >= until) {
        return UnavailableError(step + ": " + waiting + " did not start within " +
                                SecondsText(options.start_timeout_s) + " s");
      }
      poll(50);
    }
  };
  std::vector<std::string> master_nodes, other_nodes;
  for (const std::string& name : chain_nodes) {
    bool master = false;
    {
      std::lock_guard<std::mutex> lock(server->mutex_);
      master = HoldsMaster(server->nodes_[name].state);
    }
    (master ? master_nodes : other_nodes).push_back(name);
  }
  bool all_running = true;
  for (const std::string& name : chain_nodes) all_running = all_running && node_started(name);
  server->chain_was_running_ = all_running;
  ChainControl control;
  control.chain = *plan;
  if (all_running) {
    tell("the chain is already running (this server joined it)");
  } else {
    control.command = "start-subordinates";
    KINMOCAP_RETURN_IF_ERROR(server->link_->PublishControl(control));
    if (!other_nodes.empty()) tell("starting the subordinates' nodes first");
    KINMOCAP_RETURN_IF_ERROR(wait_started(other_nodes, "starting the subordinates"));
  }
  control.command = "start-master";
  KINMOCAP_RETURN_IF_ERROR(server->link_->PublishControl(control));
  KINMOCAP_RETURN_IF_ERROR(wait_started(master_nodes, "starting the master"));
  tell("chain started: " + std::to_string(server->devices_.size()) + " devices on " +
       std::to_string(chain_nodes.size()) + " nodes");
  (void)server->link_->PublishClockProbe();
  server->thread_ = std::thread([s = server.get()] { s->Receive(); });
  return server;
}

RigServer::~RigServer() { Stop(); }

void RigServer::Stop() {
  stopping_ = true;
  if (thread_.joinable()) thread_.join();
  frames_->Close();
  imu_->Close();
  events_->Close();
}

void RigServer::Post(int device_index, RigEventKind kind, std::string text) {
  RigEvent event;
  event.host_timestamp_us = HostNowUs();
  event.device_index = device_index;
  event.kind = kind;
  event.text = std::move(text);
  events_->Push(std::move(event));
}

void RigServer::Receive() {
  ServerLink::Received received;
  std::int64_t next_probe = HostNowUs();
  while (!stopping_.load()) {
    received.clear();
    link_->Poll(std::chrono::milliseconds(20), &received);
    Apply(received, true);
    const std::int64_t now = HostNowUs();
    if (now >= next_probe) {
      (void)link_->PublishClockProbe();
      next_probe = now + static_cast<std::int64_t>(options_.clock_probe_interval_s * 1e6);
    }
  }
}

void RigServer::Apply(ServerLink::Received& received, bool running) {
  const std::int64_t now = HostNowUs();
  // Events, posted after the lock.
  struct Pending {
    int device_index;
    RigEventKind kind;
    std::string text;
  };
  std::vector<Pending> posts;
  const auto later = [&posts](int d, RigEventKind kind, std::string text) {
    posts.push_back({d, kind, std::move(text)});
  };
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto devices_of = [&](const NodeState& state) {
      std::vector<int> out;
      for (const NodeDevice& d : state.devices) {
        auto it = index_of_serial_.find(d.serial);
        if (it != index_of_serial_.end()) out.push_back(it->second);
      }
      return out;
    };
    for (const std::string& name : received.lost_nodes) {
      auto it = nodes_.find(name);
      if (it == nodes_.end() || !it->second.alive) continue;
      Node& node = it->second;
      node.alive = false;
      node.lost_us = now;
      ++node.lost;
      if (!running) continue;
      const double silent_s = static_cast<double>(now - node.last_heard_us) * 1e-6;
      for (int d : devices_of(node.state)) {
        later(d,
              RigEventKind::kLost,
              "node " + name + " lost (nothing from it for " + SecondsText(silent_s) +
                  " s: killed, paused or cut off); fusing the other devices");
      }
    }
    for (NodeState& state : received.states) {
      Node& node = nodes_[state.node];
      const bool was_alive = node.alive;
      const bool new_run = node.state.boot_id != state.boot_id;
      const std::string previous = node.state.state;
      node.alive = true;
      node.last_heard_us = now;
      node.state = std::move(state);
      if (!running) continue;
      const std::string name = node.state.node;
      if (!was_alive && node.lost > 0) {
        ++node.rejoined;
        for (int d : devices_of(node.state)) {
          const std::string text = "node " + name + (new_run ? " restarted" : " back") + " after " +
                                   SecondsText(static_cast<double>(now - node.lost_us) * 1e-6) + " s (" +
                                   node.state.state + ")";
          later(d, RigEventKind::kRejoined, text);
        }
      } else if (!was_alive && node.lost == 0 && previous.empty()) {
        later(-1, RigEventKind::kWarning, "node " + name + " appeared");
      }
      if (node.state.state == "failed" && previous != "failed") {
        later(-1, RigEventKind::kError, "node " + name + " failed: " + node.state.text);
      } else if (node.state.state == "stopped" && previous != "stopped") {
        later(-1, RigEventKind::kWarning, "node " + name + " stopped (" + node.state.text + ")");
      }
    }
    // A lost node heard from again without a new state (a paused process resumed: DDS does not send its
    // durable state again to a reader that has it) is back.
    const auto heard = [&](const std::string& name, Node& node) {
      node.last_heard_us = now;
      if (node.alive || node.state.node.empty()) return;
      node.alive = true;
      ++node.rejoined;
      if (!running) return;
      const std::string text = "node " + name + " back after " +
                               SecondsText(static_cast<double>(now - node.lost_us) * 1e-6) + " s (" +
                               node.state.state + ")";
      for (int d : devices_of(node.state)) later(d, RigEventKind::kRejoined, text);
    };
    for (std::size_t h = 0; h < received.health.size(); ++h) {
      NodeHealth& health = received.health[h];
      Node& node = nodes_[health.node];
      heard(health.node, node);
      if (health.echo_server_host_us > 0) {
        node.clock.Add(health.echo_server_host_us,
                       health.echo_received_host_us,
                       health.host_now_us,
                       received.health_received_us[h]);
      }
      for (DeviceHealthMessage& d : health.devices) node.health[d.serial] = d;
    }
    for (BodyFrameMessage& message : received.frames) {
      auto index = index_of_serial_.find(message.serial);
      if (index == index_of_serial_.end()) {
        ++unknown_frames_;
        continue;
      }
      Node& node = nodes_[message.node];
      heard(message.node, node);
      ++node.frames;
      if (node.clock.valid()) {
        node.transport->Add(static_cast<double>(now - (message.publish_host_us - node.clock.offset_us())) *
                            1e-3);
      }
      if (!running) continue;
      LiveBodyFrame frame = std::move(message.frame);
      frame.frame.device_index = index->second;
      // A capture index that goes back is a restarted node counting from 0: continue the device's sequence
      // after the last one (the session identifies a set's frames by device and sequence).
      Sequence& sequence = sequences_[static_cast<std::size_t>(index->second)];
      if (frame.sequence <= sequence.last_in) sequence.offset = sequence.last_out + 1 - frame.sequence;
      sequence.last_in = frame.sequence;
      frame.sequence += sequence.offset;
      sequence.last_out = frame.sequence;
      // The node's publish time on this host's clock (net/host_clock.h; before the first exchange: as sent,
      // exact on one host): the pipeline's latency figure is then from the last device's frame published to
      // fused.
      frame.host_timestamp_us = message.publish_host_us - node.clock.offset_us();
      frames_->Push(std::move(frame));
    }
    if (running) {
      for (auto& [serial, samples] : received.imu) {
        auto index = index_of_serial_.find(serial);
        if (index == index_of_serial_.end()) continue;
        for (LiveImuSample& sample : samples) {
          sample.device_index = index->second;
          imu_->Push(sample);
        }
      }
    }
    for (const std::string& bad : received.bad) {
      ++bad_messages_;
      if (running && bad_messages_ <= options_.bad_message_events) {
        later(-1, RigEventKind::kWarning, "dropped a bad DDS message: " + bad);
      }
    }
  }
  for (Pending& post : posts) Post(post.device_index, post.kind, std::move(post.text));
}

std::vector<std::string> RigServer::node_of_device() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> out(devices_.size());
  for (const auto& [name, node] : nodes_) {
    for (const NodeDevice& d : node.state.devices) {
      auto it = index_of_serial_.find(d.serial);
      if (it != index_of_serial_.end()) out[static_cast<std::size_t>(it->second)] = name;
    }
  }
  return out;
}

std::vector<LiveDeviceHealth> RigServer::health() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<LiveDeviceHealth> out(devices_.size());
  for (auto& h : out) h.connected = false;
  for (const auto& [name, node] : nodes_) {
    for (const NodeDevice& d : node.state.devices) {
      auto it = index_of_serial_.find(d.serial);
      if (it == index_of_serial_.end()) continue;
      LiveDeviceHealth& h = out[static_cast<std::size_t>(it->second)];
      h.connected = node.alive && node.state.state == "started";
      auto health = node.health.find(d.serial);
      if (health != node.health.end()) {
        h.connected = h.connected && health->second.connected;
        h.fps = health->second.fps;
        h.tracker_latency_ms = health->second.tracker_latency_ms;
        h.tracker_dropped = health->second.tracker_dropped;
      }
    }
  }
  return out;
}

std::vector<RigServer::NodeStats> RigServer::node_stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<NodeStats> out;
  for (const auto& [name, node] : nodes_) {
    NodeStats& s = out.emplace_back();
    s.node = name;
    s.frames = node.frames;
    s.lost = node.lost;
    s.rejoined = node.rejoined;
    s.alive = node.alive;
    s.clock_measured = node.clock.valid();
    s.clock_offset_ms = static_cast<double>(node.clock.offset_us()) * 1e-3;
    s.clock_round_trip_ms = static_cast<double>(node.clock.round_trip_us()) * 1e-3;
    const LatencyWindow::Summary transport = node.transport->Summarize();
    s.transport_p50_ms = transport.p50_ms;
    s.transport_p99_ms = transport.p99_ms;
  }
  return out;
}

std::int64_t RigServer::bad_messages() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return bad_messages_;
}

std::int64_t RigServer::unknown_device_frames() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return unknown_frames_;
}

}  // namespace kinmocap
