#include "kinmocap/pipeline/calibration_takes.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <optional>
#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

// Gap left between consecutive takes when their frames are concatenated, µs.
constexpr std::int64_t kTakeGapUs = 1'000'000;

std::string Quote(const std::string& name) { return "'" + name + "'"; }

// Take `k`'s device order mapped onto the first take's: index[d_k] = d_0. Errors name the take.
StatusOr<std::vector<std::size_t>> MatchDevices(const CalibrationTake& first, const CalibrationTake& take) {
  const auto serial_of = [](const CalibrationTake& t, std::size_t d) {
    return t.sources.sources[d]->info().serial;
  };
  const std::size_t n = first.sources.sources.size();
  std::vector<std::size_t> index;
  for (std::size_t d = 0; d < take.sources.sources.size(); ++d) {
    std::optional<std::size_t> match;
    for (std::size_t e = 0; e < n; ++e) {
      if (serial_of(first, e) == serial_of(take, d)) match = e;
    }
    if (!match) {
      return InvalidArgumentError("take " + Quote(take.name) + ": device " + Quote(serial_of(take, d)) +
                                  " is not in take " + Quote(first.name) +
                                  "; all takes of one calibration must hold the same devices");
    }
    index.push_back(*match);
  }
  for (std::size_t e = 0; e < n; ++e) {
    if (std::find(index.begin(), index.end(), e) == index.end()) {
      return InvalidArgumentError("take " + Quote(take.name) + " has no stream of device " +
                                  Quote(serial_of(first, e)) + " (it is in take " + Quote(first.name) +
                                  "); all takes of one calibration must hold the same devices");
    }
  }
  if (index[0] != 0) {
    return InvalidArgumentError("take " + Quote(take.name) + ": the master is " + Quote(serial_of(take, 0)) +
                                ", in take " + Quote(first.name) + " it is " + Quote(serial_of(first, 0)) +
                                "; all takes of one calibration must have the same master");
  }
  return index;
}

std::int64_t FirstTimestampUs(const std::vector<DeviceStream>& streams) {
  std::int64_t first = std::numeric_limits<std::int64_t>::max();
  for (const DeviceStream& stream : streams) {
    if (!stream.frames.empty()) first = std::min(first, stream.frames.front().device_timestamp.count());
  }
  return first == std::numeric_limits<std::int64_t>::max() ? 0 : first;
}

std::int64_t LastTimestampUs(const std::vector<DeviceStream>& streams) {
  std::int64_t last = std::numeric_limits<std::int64_t>::min();
  for (const DeviceStream& stream : streams) {
    if (!stream.frames.empty()) last = std::max(last, stream.frames.back().device_timestamp.count());
  }
  return last;
}

}  // namespace

StatusOr<CalibrateTakesResult> CalibrateTakes(const std::vector<CalibrationTake>& takes,
                                              const CalibrateSessionOptions& options) {
  options.Check();
  if (takes.empty()) return InvalidArgumentError("no takes to calibrate");
  CalibrateTakesResult out;
  if (takes.size() == 1) {
    KINMOCAP_ASSIGN_OR_RETURN(out.calibration, CalibrateSources(takes[0].sources, options, &out.note));
    const std::size_t total = out.calibration.sync.result.sets.size();
    const std::size_t stride = CalibrationSetStride(total);
    out.takes.push_back({takes[0].name, total, (total + stride - 1) / stride});
    return out;
  }
  for (const CalibrationTake& take : takes) {
    if (take.sources.sources.size() < 2) {
      return InvalidArgumentError("take " + Quote(take.name) +
                                  ": calibration needs at least two device streams (master and a "
                                  "subordinate), got " +
                                  std::to_string(take.sources.sources.size()));
    }
  }
  std::vector<std::vector<std::size_t>> device_index;
  for (const CalibrationTake& take : takes) {
    KINMOCAP_ASSIGN_OR_RETURN(std::vector<std::size_t> index, MatchDevices(takes[0], take));
    device_index.push_back(std::move(index));
  }

  // 1. Every take synchronized on its own.
  std::vector<SessionSync> syncs;
  std::size_t total = 0;
  for (const CalibrationTake& take : takes) {
    StatusOr<SessionSync> sync = ReadAndSynchronize(take.sources, options.sync);
    if (!sync.ok()) return sync.status().WithPrefix("take " + Quote(take.name));
    total += sync->result.sets.size();
    syncs.push_back(std::move(sync).value());
  }
  // 2. The sets used over all takes together, then only their frames, concatenated per device.
  const std::size_t stride = CalibrationSetStride(total);
  const std::size_t num_devices = takes[0].sources.sources.size();
  std::vector<DeviceStream> combined(num_devices);
  SessionSync combined_sync;
  combined_sync.clock.method = syncs[0].clock.method;
  std::size_t used_total = 0;
  std::int64_t next_start_us = 0;
  for (std::size_t k = 0; k < takes.size(); ++k) {
    std::vector<SyncedSet> sets = EveryNthSet(syncs[k].result.sets, stride);
    used_total += sets.size();
    out.takes.push_back({takes[k].name, syncs[k].result.sets.size(), sets.size()});
    StatusOr<std::vector<DeviceStream>> read = ReadFramesOfSets(takes[k].sources, &sets);
    if (!read.ok()) return read.status().WithPrefix("take " + Quote(takes[k].name));
    std::vector<DeviceStream> streams = std::move(read).value();
    // Later takes after earlier ones on the device clocks, so each concatenated stream stays in time order.
    const std::int64_t shift_us = k == 0 ? 0 : next_start_us - FirstTimestampUs(streams);
    std::vector<std::size_t> offset(num_devices);
    for (std::size_t d = 0; d < num_devices; ++d) {
      const std::size_t to = device_index[k][d];
      DeviceStream& target = combined[to];
      if (k == 0) target.info = streams[d].info;
      offset[to] = target.frames.size();
      for (BodyFrame& frame : streams[d].frames) {
        frame.device_index = static_cast<int>(to);
        frame.device_timestamp += std::chrono::microseconds(shift_us);
        target.frames.push_back(std::move(frame));
      }
    }
    for (const SyncedSet& set : sets) {
      SyncedSet& renumbered = combined_sync.result.sets.emplace_back();
      renumbered.timestamp = set.timestamp + std::chrono::microseconds(shift_us);
      renumbered.max_residual_us = set.max_residual_us;
      renumbered.frame_index.assign(num_devices, std::nullopt);
      for (std::size_t d = 0; d < num_devices; ++d) {
        const std::size_t to = device_index[k][d];
        if (set.frame_index[d]) renumbered.frame_index[to] = offset[to] + *set.frame_index[d];
      }
    }
    for (const std::string& line : syncs[k].clock.lines) {
      combined_sync.clock.lines.push_back("take " + Quote(takes[k].name) + ": " + line);
    }
    next_start_us = LastTimestampUs(combined) + kTakeGapUs;
  }
  if (stride > 1) {
    out.note = SubsampledSetsLine(used_total, total, stride);
    spdlog::info("calibrate: {}", out.note);
  }
  spdlog::info("calibrating one rig from {} takes ({} synchronized sets)", takes.size(), used_total);
  KINMOCAP_ASSIGN_OR_RETURN(out.calibration,
                            CalibrateSynchronized(combined, std::move(combined_sync), options));
  return out;
}

StatusOr<CalibrationCheckResult> CheckCalibrationSources(const SessionSources& sources,
                                                         const RigCalibration& rig,
                                                         const SessionSyncOptions& sync_options,
                                                         const CalibrationCheckOptions& options,
                                                         std::string* note) {
  sync_options.Check();
  options.Check();
  if (note != nullptr) note->clear();
  if (sources.sources.size() < 2) {
    return InvalidArgumentError(
        "checking a calibration needs at least two device streams (master and a subordinate), got " +
        std::to_string(sources.sources.size()));
  }
  // The rig's devices first: a take of another rig is refused before any reading.
  std::vector<const DeviceInfo*> infos;
  for (const auto& source : sources.sources) infos.push_back(&source->info());
  KINMOCAP_RETURN_IF_ERROR(DeviceJointMaps(rig, infos).status());
  KINMOCAP_ASSIGN_OR_RETURN(const SessionSync sync, ReadAndSynchronize(sources, sync_options));
  const std::size_t total = sync.result.sets.size();
  const std::size_t stride = CalibrationSetStride(total);
  std::vector<SyncedSet> sets = EveryNthSet(sync.result.sets, stride);
  if (stride > 1 && note != nullptr) *note = SubsampledSetsLine(sets.size(), total, stride);
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceStream> streams, ReadFramesOfSets(sources, &sets));
  return CheckCalibration(rig, streams, sets, options);
}

}  // namespace kinmocap
