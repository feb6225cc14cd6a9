#include "kinmocap/sync/synchronizer.h"

#include "kinmocap/sync/timestamp_matcher.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

namespace kinmocap {
namespace {

// One device's frames in aligned-time order.
struct DeviceTimeline {
  std::vector<std::int64_t> aligned_us;  // ascending
  std::vector<std::size_t> frame_index;  // original index into DeviceStream::frames
  std::vector<bool> used;
};

std::string DeviceLabel(const std::vector<DeviceStream>& streams, int device) {
  std::ostringstream out;
  out << "device " << device;
  if (!streams[device].info.serial.empty()) out << " (serial " << streams[device].info.serial << ")";
  return out.str();
}

int ReferenceDevice(const std::vector<DeviceStream>& streams, std::vector<std::string>* warnings) {
  int masters = 0;
  int master = 0;
  for (std::size_t d = 0; d < streams.size(); ++d) {
    if (streams[d].info.role == DeviceRole::kMaster) {
      ++masters;
      master = static_cast<int>(d);
    }
  }
  if (masters == 1) return master;
  if (masters > 1) {
    warnings->push_back(std::to_string(masters) +
                        " streams have role MASTER; using device 0 as the synchronization reference");
  }
  return 0;
}

std::string RangeText(const DeviceTimeline& timeline) {
  if (timeline.aligned_us.empty()) return "no frames";
  std::ostringstream out;
  out << "aligned " << timeline.aligned_us.front() << ".." << timeline.aligned_us.back() << " us";
  return out.str();
}

}  // namespace

void SyncOptions::Check() const {
  THROW_CHECK_GT(match_tolerance_us, 0, "match_tolerance_us must be positive");
  THROW_CHECK_LT(match_tolerance_us, 500000, "match_tolerance_us must be below half a frame period");
  THROW_CHECK_GE(min_devices_per_set, 1, "min_devices_per_set must be at least 1");
}

std::int64_t AlignedTimestampUs(const DeviceInfo& info,
                                std::chrono::microseconds device_timestamp,
                                std::int64_t clock_offset_us) {
  return device_timestamp.count() - info.subordinate_delay_off_master_us - info.depth_delay_off_color_us -
         clock_offset_us;
}

SyncResult Synchronize(const std::vector<DeviceStream>& streams, const SyncOptions& options) {
  options.Check();
  const int num_devices = static_cast<int>(streams.size());
  THROW_CHECK(options.clock_offset_us.empty() || options.clock_offset_us.size() == streams.size(),
              "clock_offset_us must be empty or hold one entry per stream");
  const int max_devices_per_set = std::max(1, num_devices);
  THROW_CHECK_LE(
      options.min_devices_per_set, max_devices_per_set, "min_devices_per_set exceeds the number of streams");
  const std::int64_t tolerance_us = options.match_tolerance_us;
  for (const DeviceStream& stream : streams) {
    THROW_CHECK_GT(stream.info.fps, 0.0, "stream fps must be positive");
    const double period_us = 1e6 / stream.info.fps;
    THROW_CHECK_LT(2.0 * static_cast<double>(tolerance_us),
                   period_us,
                   "match_tolerance_us must be below half the frame period (never a whole frame, P1)");
  }

  SyncResult result;
  SyncReport& report = result.report;
  report.frames_per_device.assign(num_devices, 0);
  report.frames_matched_per_device.assign(num_devices, 0);
  report.frames_dropped_per_device.assign(num_devices, 0);
  report.frames_unmatched_per_device.assign(num_devices, 0);
  report.frames_out_of_order_per_device.assign(num_devices, 0);
  if (num_devices == 0) return result;

  // Aligned, sorted timelines.
  std::vector<DeviceTimeline> timelines(num_devices);
  for (int d = 0; d < num_devices; ++d) {
    const DeviceStream& stream = streams[d];
    const std::int64_t offset_us = options.clock_offset_us.empty() ? 0 : options.clock_offset_us[d];
    const std::size_t n = stream.frames.size();
    report.frames_per_device[d] = static_cast<int>(n);
    std::vector<std::pair<std::int64_t, std::size_t>> order(n);
    int out_of_order = 0;
    for (std::size_t i = 0; i < n; ++i) {
      order[i] = {AlignedTimestampUs(stream.info, stream.frames[i].device_timestamp, offset_us), i};
      if (i > 0 && stream.frames[i].device_timestamp < stream.frames[i - 1].device_timestamp) ++out_of_order;
    }
    report.frames_out_of_order_per_device[d] = out_of_order;
    if (out_of_order > 0) {
      std::sort(order.begin(), order.end());
      report.warnings.push_back(DeviceLabel(streams, d) + ": " + std::to_string(out_of_order) +
                                " frames out of device-timestamp order; matched in timestamp order");
    }
    DeviceTimeline& timeline = timelines[d];
    timeline.aligned_us.reserve(n);
    timeline.frame_index.reserve(n);
    int duplicates = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (i > 0 && order[i].first - order[i - 1].first <= tolerance_us) ++duplicates;
      timeline.aligned_us.push_back(order[i].first);
      timeline.frame_index.push_back(order[i].second);
    }
    timeline.used.assign(n, false);
    if (duplicates > 0) {
      report.warnings.push_back(DeviceLabel(streams, d) + ": " + std::to_string(duplicates) +
                                " frames within the match tolerance of the previous frame (duplicate "
                                "timestamps); they cannot share a set");
    }
    if (n == 0) report.warnings.push_back(DeviceLabel(streams, d) + ": stream has no frames");
  }

  // The timelines as the timestamp matcher sees them (each is sorted above).
  std::vector<SortedTimestamps<std::int64_t>> sorted;
  sorted.reserve(num_devices);
  for (const DeviceTimeline& timeline : timelines) sorted.emplace_back(timeline.aligned_us);

  const int reference = ReferenceDevice(streams, &report.warnings);
  std::vector<SyncedSet> sets;
  auto new_set = [&](int device, std::size_t position) {
    SyncedSet set;
    set.timestamp = std::chrono::microseconds(timelines[device].aligned_us[position]);
    set.frame_index.assign(num_devices, std::nullopt);
    set.frame_index[device] = timelines[device].frame_index[position];
    timelines[device].used[position] = true;
    return set;
  };

  // Pass 1: every reference frame anchors a set; others join with their nearest frame in tolerance.
  const DeviceTimeline& reference_timeline = timelines[reference];
  for (std::size_t r = 0; r < reference_timeline.aligned_us.size(); ++r) {
    SyncedSet set = new_set(reference, r);
    const std::int64_t t = set.timestamp.count();
    for (int d = 0; d < num_devices; ++d) {
      if (d == reference) continue;
      DeviceTimeline& timeline = timelines[d];
      const std::optional<std::size_t> best = sorted[d].Nearest(
          t, tolerance_us, TimestampTie::kFirst, [&](std::size_t i) { return !timeline.used[i]; });
      if (best) {
        set.frame_index[d] = timeline.frame_index[*best];
        timeline.used[*best] = true;
      }
    }
    sets.push_back(std::move(set));
  }

  // Pass 2: leftover frames of the other devices, grouped in time order.
  struct Leftover {
    std::int64_t aligned_us;
    int device;
    std::size_t position;
  };
  std::vector<Leftover> leftovers;
  for (int d = 0; d < num_devices; ++d) {
    for (std::size_t i = 0; i < timelines[d].aligned_us.size(); ++i) {
      if (!timelines[d].used[i]) leftovers.push_back({timelines[d].aligned_us[i], d, i});
    }
  }
  // Ties in time between devices give the same set whichever opens it, so the device index only
  // makes the order total.
  std::sort(leftovers.begin(), leftovers.end(), [](const Leftover& a, const Leftover& b) {
    return a.aligned_us != b.aligned_us ? a.aligned_us < b.aligned_us : a.device < b.device;
  });
  for (const Leftover& leftover : leftovers) {
    if (timelines[leftover.device].used[leftover.position]) continue;
    SyncedSet set = new_set(leftover.device, leftover.position);
    const std::int64_t t = leftover.aligned_us;
    for (int d = 0; d < num_devices; ++d) {
      if (d == leftover.device) continue;
      DeviceTimeline& timeline = timelines[d];
      // The nearest unused frame at or after t is the earliest one.
      const std::optional<std::size_t> earliest =
          sorted[d].Nearest(t, tolerance_us, TimestampTie::kFirst, [&](std::size_t i) {
            return !timeline.used[i] && timeline.aligned_us[i] >= t;
          });
      if (earliest) {
        set.frame_index[d] = timeline.frame_index[*earliest];
        timeline.used[*earliest] = true;
      }
    }
    sets.push_back(std::move(set));
  }

  // Residuals; aligned time of a member, looked up through its original frame index.
  std::vector<std::vector<std::int64_t>> aligned_by_frame(num_devices);
  for (int d = 0; d < num_devices; ++d) {
    aligned_by_frame[d].resize(timelines[d].aligned_us.size());
    for (std::size_t i = 0; i < timelines[d].aligned_us.size(); ++i) {
      aligned_by_frame[d][timelines[d].frame_index[i]] = timelines[d].aligned_us[i];
    }
  }
  for (SyncedSet& set : sets) {
    for (int d = 0; d < num_devices; ++d) {
      if (!set.frame_index[d]) continue;
      set.max_residual_us = std::max(
          set.max_residual_us, std::abs(aligned_by_frame[d][*set.frame_index[d]] - set.timestamp.count()));
    }
  }

  // Emit, in time order.
  std::erase_if(sets, [&](const SyncedSet& set) { return set.NumPresent() < options.min_devices_per_set; });
  std::stable_sort(sets.begin(), sets.end(), [&](const SyncedSet& a, const SyncedSet& b) {
    if (a.timestamp != b.timestamp) return a.timestamp < b.timestamp;
    if (a.Has(reference) != b.Has(reference)) return a.Has(reference);
    return a.NumPresent() > b.NumPresent();
  });

  int multi_device_sets = 0;
  for (const SyncedSet& set : sets) multi_device_sets += set.NumPresent() >= 2 ? 1 : 0;
  int devices_with_frames = 0;
  for (int d = 0; d < num_devices; ++d) devices_with_frames += timelines[d].aligned_us.empty() ? 0 : 1;
  if (devices_with_frames >= 2 && multi_device_sets == 0) {
    std::ostringstream out;
    out << "no frame of any device matched a frame of another device within +-" << tolerance_us
        << " us: the streams do not overlap in time (different sessions, or wrong delays / clock offsets?);";
    for (int d = 0; d < num_devices; ++d)
      out << " " << DeviceLabel(streams, d) << ": " << RangeText(timelines[d]) << ";";
    std::string text = out.str();
    text.pop_back();
    report.warnings.push_back(text);
    sets.clear();
  }

  // Report.
  for (const SyncedSet& set : sets) {
    report.max_residual_us = std::max(report.max_residual_us, set.max_residual_us);
    if (set.NumPresent() == num_devices) ++report.sets_with_all_devices;
    if (set.NumPresent() < 2) continue;
    for (int d = 0; d < num_devices; ++d) report.frames_matched_per_device[d] += set.Has(d) ? 1 : 0;
  }
  // Capture slots: runs of sets less than half the shortest frame period apart.
  double min_period_us = std::numeric_limits<double>::max();
  for (const DeviceStream& stream : streams) min_period_us = std::min(min_period_us, 1e6 / stream.info.fps);
  std::vector<std::int64_t> slot_time_us;
  std::vector<std::vector<bool>> slot_has(num_devices);
  for (const SyncedSet& set : sets) {
    const std::int64_t t = set.timestamp.count();
    if (slot_time_us.empty() || static_cast<double>(t - slot_time_us.back()) >= 0.5 * min_period_us) {
      slot_time_us.push_back(t);
      for (int d = 0; d < num_devices; ++d) slot_has[d].push_back(false);
    }
    for (int d = 0; d < num_devices; ++d) {
      if (set.Has(d)) slot_has[d].back() = true;
    }
  }
  for (int d = 0; d < num_devices; ++d) {
    report.frames_unmatched_per_device[d] = report.frames_per_device[d] - report.frames_matched_per_device[d];
    const DeviceTimeline& timeline = timelines[d];
    if (timeline.aligned_us.empty()) continue;
    const std::int64_t first_us = timeline.aligned_us.front() - tolerance_us;
    const std::int64_t last_us = timeline.aligned_us.back() + tolerance_us;
    for (std::size_t s = 0; s < slot_time_us.size(); ++s) {
      if (!slot_has[d][s] && slot_time_us[s] >= first_us && slot_time_us[s] <= last_us) {
        ++report.frames_dropped_per_device[d];
      }
    }
    if (num_devices >= 2 && multi_device_sets > 0 && report.frames_matched_per_device[d] == 0) {
      report.warnings.push_back(
          DeviceLabel(streams, d) + ": none of its " + std::to_string(timeline.aligned_us.size()) +
          " frames matched another device within +-" + std::to_string(tolerance_us) + " us (" +
          RangeText(timeline) + "; reference " + DeviceLabel(streams, reference) + ": " +
          RangeText(timelines[reference]) + ")");
    }
  }
  report.sets_made = static_cast<int>(sets.size());
  result.sets = std::move(sets);
  return result;
}

}  // namespace kinmocap
