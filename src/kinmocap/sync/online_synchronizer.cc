#include "kinmocap/sync/online_synchronizer.h"

#include "kinmocap/sync/synchronizer.h"
#include "kinmocap/util/check.h"
#include "kinmocap/util/statistics.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <utility>

namespace kinmocap {
namespace {

// Recent frames of aligned devices kept for re-estimating a clock: 4 s at 30 fps of 8 devices.
constexpr std::size_t kReferenceFrames = 1024;

std::int64_t MedianUs(std::vector<std::int64_t> values) {
  std::vector<double> as_double(values.begin(), values.end());
  return static_cast<std::int64_t>(std::llround(Median(std::move(as_double))));
}

}  // namespace

void OnlineSyncOptions::Check() const {
  THROW_CHECK_GT(match_tolerance_us, 0, "match tolerance must be positive (µs)");
  THROW_CHECK_GT(wait_timeout_us, 0, "set wait timeout must be positive (µs)");
  THROW_CHECK_GT(inactive_after_us, 0, "inactive_after_us must be positive (µs)");
  THROW_CHECK_GE(clock_estimate_frames, 3, "clock re-estimation needs at least 3 frames");
}

std::vector<const BodyFrame*> OnlineSet::BodyFrames() const {
  std::vector<const BodyFrame*> out(frames.size(), nullptr);
  for (std::size_t d = 0; d < frames.size(); ++d) {
    if (frames[d]) out[d] = &frames[d]->frame;
  }
  return out;
}

int OnlineSet::NumPresent() const {
  int n = 0;
  for (const auto& frame : frames) n += frame ? 1 : 0;
  return n;
}

OnlineSynchronizer::OnlineSynchronizer(std::vector<DeviceInfo> devices, const OnlineSyncOptions& options)
    : devices_(std::move(devices)), options_(options), state_(devices_.size()) {
  options_.Check();
  THROW_CHECK(!devices_.empty(), "OnlineSynchronizer needs at least one device");
  for (const DeviceInfo& info : devices_) {
    THROW_CHECK(info.fps > 0.0, "device " + info.serial + ": fps must be positive");
    THROW_CHECK(2.0 * static_cast<double>(options_.match_tolerance_us) < 1e6 / info.fps,
                "device " + info.serial + ": twice the match tolerance must be below its frame period");
  }
  const std::size_t n = devices_.size();
  stats_.frames_per_device.assign(n, 0);
  stats_.late_per_device.assign(n, 0);
  stats_.held_per_device.assign(n, 0);
  stats_.clock_offset_us.assign(n, 0);
}

bool OnlineSynchronizer::Active(int d, std::int64_t host_now_us) const {
  const DeviceState& s = state_[d];
  if (!s.aligned) return false;
  // A device not heard from yet is expected for inactive_after_us from the first frame of the capture.
  const std::optional<std::int64_t> heard_us = s.last_host_us ? s.last_host_us : first_host_us_;
  return heard_us && host_now_us - *heard_us < options_.inactive_after_us;
}

void OnlineSynchronizer::ResetClock(int device) {
  THROW_CHECK(device >= 0 && device < static_cast<int>(state_.size()), "ResetClock: no such device");
  DeviceState& s = state_[device];
  s.aligned = false;
  s.held.clear();
  s.last_aligned_us.reset();
  s.last_device_timestamp_us.reset();
}

void OnlineSynchronizer::Add(LiveBodyFrame frame, std::int64_t host_now_us) {
  const int d = frame.frame.device_index;
  THROW_CHECK(d >= 0 && d < static_cast<int>(devices_.size()),
              "OnlineSynchronizer: frame of an unknown device");
  DeviceState& s = state_[d];
  if (!first_host_us_) first_host_us_ = host_now_us;
  ++stats_.frames_per_device[d];
  s.last_host_us = host_now_us;
  const std::int64_t timestamp_us = frame.frame.device_timestamp.count();
  if (s.last_device_timestamp_us && timestamp_us <= *s.last_device_timestamp_us) {
    ++stats_.late_per_device[d];  // out of order: its place is gone
    return;
  }
  s.last_device_timestamp_us = timestamp_us;
  if (!s.aligned) {
    ++stats_.held_per_device[d];
    s.held.emplace_back(AlignedTimestampUs(devices_[d], frame.frame.device_timestamp, 0),
                        host_now_us - frame.tracker_latency_us);
    if (static_cast<int>(s.held.size()) >= options_.clock_estimate_frames) EstimateClock(d);
    return;
  }
  const std::int64_t aligned_us =
      AlignedTimestampUs(devices_[d], frame.frame.device_timestamp, stats_.clock_offset_us[d]);
  s.last_aligned_us = aligned_us;
  reference_.push_back({aligned_us, host_now_us - frame.tracker_latency_us});
  if (reference_.size() > kReferenceFrames) reference_.pop_front();
  if (last_left_us_ && aligned_us <= *last_left_us_ + options_.match_tolerance_us) {
    ++stats_.late_per_device[d];
    return;
  }
  Join(std::move(frame), d, aligned_us, host_now_us);
}

void OnlineSynchronizer::Join(LiveBodyFrame frame, int d, std::int64_t aligned_us, std::int64_t host_now_us) {
  // The nearest open set within tolerance that lacks this device (ties to the earlier).
  OpenSet* best = nullptr;
  std::int64_t best_distance = std::numeric_limits<std::int64_t>::max();
  for (OpenSet& set : open_) {
    const std::int64_t distance = std::llabs(set.timestamp_us - aligned_us);
    if (distance <= options_.match_tolerance_us && !set.frames[d] && distance < best_distance) {
      best = &set;
      best_distance = distance;
    }
  }
  if (best == nullptr) {
    OpenSet set;
    set.timestamp_us = aligned_us;
    set.opened_host_us = host_now_us;
    set.frames.resize(devices_.size());
    set.aligned_us.assign(devices_.size(), 0);
    auto at = std::upper_bound(open_.begin(), open_.end(), aligned_us, [](std::int64_t t, const OpenSet& s) {
      return t < s.timestamp_us;
    });
    best = &*open_.insert(at, std::move(set));
  }
  best->frames[d] = std::move(frame);
  best->aligned_us[d] = aligned_us;
  // The master's aligned time is the set's time, else its earliest member's (the offline rule); the order
  // of open sets cannot change by it (members are within tolerance, sets more than a tolerance apart).
  if (d == 0) {
    best->timestamp_us = aligned_us;
  } else if (!best->frames[0]) {
    best->timestamp_us = std::min(best->timestamp_us, aligned_us);
  }
}

void OnlineSynchronizer::EstimateClock(int d) {
  DeviceState& s = state_[d];
  std::vector<std::int64_t> coarse;
  for (const auto& [corrected_us, capture_host_us] : s.held) {
    const ReferenceFrame* nearest = nullptr;
    for (const ReferenceFrame& r : reference_) {
      if (nearest == nullptr || std::llabs(r.capture_host_us - capture_host_us) <
                                    std::llabs(nearest->capture_host_us - capture_host_us)) {
        nearest = &r;
      }
    }
    if (nearest != nullptr) coarse.push_back(corrected_us - nearest->aligned_us);
  }
  if (coarse.size() < static_cast<std::size_t>(options_.clock_estimate_frames)) {
    // No aligned device to compare with: this device becomes the reference as it is.
    stats_.clock_offset_us[d] = 0;
    notes_.push_back("device " + devices_[d].serial +
                     ": no other device to re-align its clock with; its own clock is used");
  } else {
    const std::int64_t coarse_us = MedianUs(coarse);
    std::vector<std::int64_t> residual;
    for (const auto& [corrected_us, capture_host_us] : s.held) {
      const std::int64_t aligned_us = corrected_us - coarse_us;
      std::int64_t best = std::numeric_limits<std::int64_t>::max();
      for (const ReferenceFrame& r : reference_) {
        if (std::llabs(aligned_us - r.aligned_us) < std::llabs(best)) best = aligned_us - r.aligned_us;
      }
      residual.push_back(best);
    }
    stats_.clock_offset_us[d] = coarse_us + MedianUs(residual);
    notes_.push_back("device " + devices_[d].serial + ": clock re-estimated from " +
                     std::to_string(s.held.size()) + " frames after it rejoined: offset " +
                     std::to_string(stats_.clock_offset_us[d]) + " µs; its frames are fused again");
  }
  s.aligned = true;
  s.held.clear();
}

std::optional<std::string> OnlineSynchronizer::Decision(const OpenSet& set, std::int64_t host_now_us) const {
  bool all = true, passed = true;
  for (std::size_t d = 0; d < devices_.size(); ++d) {
    if (set.frames[d]) continue;
    all = false;
    if (!Active(static_cast<int>(d), host_now_us)) continue;
    const DeviceState& s = state_[d];
    if (!s.last_aligned_us || *s.last_aligned_us <= set.timestamp_us + options_.match_tolerance_us)
      passed = false;
  }
  if (all) return "complete";
  if (passed) return "passed";
  if (host_now_us - set.opened_host_us >= options_.wait_timeout_us) return "timeout";
  return std::nullopt;
}

OnlineSet OnlineSynchronizer::Leave(OpenSet set, std::string decision, std::int64_t host_now_us) {
  OnlineSet out;
  out.set_index = next_set_index_++;
  out.timestamp_us = set.timestamp_us;
  for (std::size_t d = 0; d < set.frames.size(); ++d) {
    if (set.frames[d])
      out.max_residual_us =
          std::max<std::int64_t>(out.max_residual_us, std::llabs(set.aligned_us[d] - set.timestamp_us));
  }
  out.decision = std::move(decision);
  out.host_timestamp_us = host_now_us;
  out.frames = std::move(set.frames);
  ++stats_.sets;
  if (out.decision == "complete") ++stats_.complete;
  if (out.decision == "passed") ++stats_.passed;
  if (out.decision == "timeout") ++stats_.timed_out;
  last_left_us_ = last_left_us_ ? std::max(*last_left_us_, out.timestamp_us) : out.timestamp_us;
  return out;
}

std::vector<OnlineSet> OnlineSynchronizer::Poll(std::int64_t host_now_us) {
  std::vector<OnlineSet> out;
  while (!open_.empty()) {
    std::optional<std::string> decision = Decision(open_.front(), host_now_us);
    if (!decision) break;
    OpenSet set = std::move(open_.front());
    open_.pop_front();
    out.push_back(Leave(std::move(set), std::move(*decision), host_now_us));
  }
  return out;
}

std::vector<OnlineSet> OnlineSynchronizer::Flush(std::int64_t host_now_us) {
  std::vector<OnlineSet> out = Poll(host_now_us);
  while (!open_.empty()) {
    OpenSet set = std::move(open_.front());
    open_.pop_front();
    out.push_back(Leave(std::move(set), "end", host_now_us));
  }
  return out;
}

std::vector<std::string> OnlineSynchronizer::TakeNotes() { return std::exchange(notes_, {}); }

}  // namespace kinmocap
