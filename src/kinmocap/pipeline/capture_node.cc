#include "kinmocap/pipeline/capture_node.h"

#include "kinmocap/model/live_frame.h"
#include "kinmocap/util/check.h"

#include <chrono>
#include <cmath>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

namespace kinmocap {
namespace {

std::string RoleText(DeviceRole role) {
  return role == DeviceRole::kMaster        ? "master"
         : role == DeviceRole::kSubordinate ? "subordinate"
                                            : "standalone";
}

NodeState Announcement(const LiveRig& rig,
                       const std::vector<ConnectedDevice>& jacks,
                       const std::string& state,
                       const std::string& text) {
  NodeState out;
  out.state = state;
  out.text = text;
  for (const DeviceInfo& info : rig.devices()) {
    NodeDevice& device = out.devices.emplace_back();
    device.serial = info.serial;
    device.info = info;
    for (const ConnectedDevice& c : jacks) {
      if (c.serial == info.serial) {
        device.sync_in = c.sync_in;
        device.sync_out = c.sync_out;
      }
    }
  }
  return out;
}

}  // namespace

void CaptureNodeOptions::Check() const {
  THROW_CHECK(std::isfinite(duration_s) && duration_s >= 0, "duration_s must be >= 0");
  THROW_CHECK(health_interval_s > 0 && progress_interval_s > 0 && imu_batch_s > 0,
              "health_interval_s, progress_interval_s and imu_batch_s must be positive");
}

std::string FormatCaptureNodeProgress(const CaptureNodeProgress& p) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(1);
  out << "node " << p.elapsed_s << " s: " << p.state << ", " << p.servers
      << (p.servers == 1 ? " server" : " servers") << " reading";
  if (p.publish_errors > 0) out << ", " << p.publish_errors << " publish errors";
  for (const CaptureNodeProgress::Device& d : p.devices) {
    out << "\n  " << d.serial << " (" << d.role << "): ";
    if (!d.connected) {
      out << "LOST";
    } else {
      out << d.fps << " fps";
    }
    out << ", " << d.published << " frames published";
  }
  return out.str();
}

StatusOr<CaptureNodeResult> RunCaptureNode(LiveRig* rig,
                                           const std::vector<ConnectedDevice>& jacks,
                                           NodeLink* link,
                                           const CaptureNodeOptions& options,
                                           const std::atomic<bool>& stop,
                                           const std::function<void(const CaptureNodeProgress&)>& progress) {
  options.Check();
  CaptureNodeResult result;
  const std::vector<DeviceInfo> devices = rig->devices();
  bool holds_master = false;
  for (const DeviceInfo& info : devices) holds_master = holds_master || info.role != DeviceRole::kSubordinate;
  std::vector<std::int64_t> published(devices.size(), 0);
  const std::int64_t begin_us = HostNowUs();
  std::int64_t started_us = 0;
  std::int64_t next_progress_us = begin_us;
  std::int64_t next_health_us = begin_us;
  std::int64_t next_imu_us = begin_us;
  std::vector<std::vector<LiveImuSample>> imu(devices.size());
  const auto publish_error = [&](const Status& status) {
    if (!status.ok()) ++result.publish_errors;
  };
  KINMOCAP_RETURN_IF_ERROR(link->PublishState(Announcement(*rig, jacks, "waiting", "")));

  const auto send_progress = [&](const std::string& state) {
    if (!progress) return;
    CaptureNodeProgress p;
    p.elapsed_s = static_cast<double>(HostNowUs() - begin_us) * 1e-6;
    p.state = state;
    p.servers = link->MatchedServers();
    p.publish_errors = result.publish_errors;
    const std::vector<LiveRig::DeviceHealth> health = rig->health();
    for (std::size_t d = 0; d < devices.size(); ++d) {
      CaptureNodeProgress::Device& device = p.devices.emplace_back();
      device.serial = devices[d].serial;
      device.role = RoleText(devices[d].role);
      device.connected = !result.started || (d < health.size() && health[d].connected);
      device.fps = d < health.size() ? health[d].fps : 0.0;
      device.published = published[d];
    }
    progress(p);
  };
  const auto publish_frame = [&](LiveBodyFrame&& frame) {
    const std::size_t d = static_cast<std::size_t>(frame.frame.device_index);
    if (d >= devices.size()) return;
    BodyFrameMessage message;
    message.serial = devices[d].serial;
    message.frame = std::move(frame);
    publish_error(link->PublishFrame(std::move(message)));
    ++published[d];
    ++result.frames;
  };
  const auto drain = [&](bool flush_imu) {
    LiveBodyFrame frame;
    while (rig->frames().TryPop(&frame)) publish_frame(std::move(frame));
    LiveImuSample sample;
    while (rig->imu().TryPop(&sample)) {
      const std::size_t d = static_cast<std::size_t>(sample.device_index);
      if (d < imu.size()) imu[d].push_back(sample);
    }
    if (flush_imu || HostNowUs() >= next_imu_us) {
      for (std::size_t d = 0; d < imu.size(); ++d) {
        if (imu[d].empty()) continue;
        publish_error(link->PublishImu(devices[d].serial, imu[d]));
        result.imu_samples += static_cast<std::int64_t>(imu[d].size());
        imu[d].clear();
      }
      next_imu_us = HostNowUs() + static_cast<std::int64_t>(options.imu_batch_s * 1e6);
    }
    RigEvent event;
    while (rig->events().TryPop(&event)) {
      ++result.events;
      result.events_text.push_back(event.text);
    }
  };

  while (!stop.load()) {
    const std::int64_t now = HostNowUs();
    if (!result.started) {
      // The start barrier: the newest step of the server's plan.
      if (std::optional<ChainControl> control = link->TakeControl()) {
        const bool go =
            control->command == "start-master" || (!holds_master && control->command == "start-subordinates");
        if (go) {
          Status applied = rig->ApplyChainPlan(control->chain);
          if (applied.ok()) applied = rig->Start();
          if (!applied.ok()) {
            (void)link->PublishState(Announcement(*rig, jacks, "failed", applied.message()));
            return applied;
          }
          result.started = true;
          started_us = HostNowUs();
          KINMOCAP_RETURN_IF_ERROR(link->PublishState(Announcement(*rig, jacks, "started", "")));
        }
      }
      if (!result.started) {
        if (now >= next_progress_us) {
          send_progress("waiting for the server's start");
          next_progress_us = now + static_cast<std::int64_t>(options.progress_interval_s * 1e6);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
    }
    // Capturing: wait for the next frame (at most 10 ms, for the IMU batches and the clock).
    LiveBodyFrame frame;
    const PopResult popped = rig->frames().Pop(&frame, std::chrono::milliseconds(10));
    if (popped == PopResult::kItem) publish_frame(std::move(frame));
    drain(false);
    if (popped == PopResult::kClosed) {
      result.stop_reason = "the rig stopped";
      break;
    }
    const std::int64_t after = HostNowUs();
    if (after >= next_health_us) {
      NodeHealth health;
      const std::vector<LiveRig::DeviceHealth> h = rig->health();
      for (std::size_t d = 0; d < devices.size(); ++d) {
        DeviceHealthMessage& m = health.devices.emplace_back();
        m.serial = devices[d].serial;
        if (d < h.size()) {
          m.connected = h[d].connected;
          m.fps = static_cast<float>(h[d].fps);
          m.tracker_latency_ms = static_cast<float>(h[d].tracker_latency_ms);
          m.tracker_dropped = h[d].tracker_dropped;
        }
        m.frames_published = published[d];
        m.frames_dropped = rig->frames().dropped();
      }
      publish_error(link->PublishHealth(health));
      next_health_us = after + static_cast<std::int64_t>(options.health_interval_s * 1e6);
    }
    if (after >= next_progress_us) {
      send_progress("capturing");
      next_progress_us = after + static_cast<std::int64_t>(options.progress_interval_s * 1e6);
    }
    if (options.duration_s > 0 && after - started_us >= static_cast<std::int64_t>(options.duration_s * 1e6)) {
      result.stop_reason = "duration reached";
      break;
    }
  }
  if (result.stop_reason.empty()) result.stop_reason = "stopped (Ctrl-C)";
  rig->Stop();
  drain(true);  // what the rig still held when it stopped
  (void)link->PublishState(Announcement(*rig, jacks, "stopped", result.stop_reason));
  return result;
}

}  // namespace kinmocap
