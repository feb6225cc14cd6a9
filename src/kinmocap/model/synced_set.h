// File: synced_set.h
// -----------------------------------------------------------------------------
// SyncedSet: one synchronized capture across the rig: for each device of the
// session, the index of its body frame in that device's stream (or nothing when
// the device dropped the frame). Produced by the synchronizer, consumed by
// calibration and fusion.
//
// Example:
//   for (const SyncedSet& set : sets) {
//     for (int d = 0; d < set.num_devices(); ++d)
//       if (set.frame_index[d]) Use(streams[d].frames[*set.frame_index[d]]);
//   }
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <vector>

namespace kinmocap {

// Default largest distance in aligned time between a frame and its synchronized set, µs: the SDK's
// green_screen sample uses 100 µs (the SDK team recommends 50, #700). Written once, here: the
// synchronizer, the clock-offset check and the CLI take their defaults from it.
inline constexpr std::int64_t kDefaultMatchToleranceUs = 100;

struct SyncedSet {
  // Reference time of the set on the master's clock, after removing each device's configured
  // delays (µs). For a set without the master, the aligned time of its first member.
  std::chrono::microseconds timestamp{0};
  // Per device (session order, 0 = master): index into that device's frames, nullopt if missing.
  std::vector<std::optional<std::size_t>> frame_index;
  // Largest |aligned timestamp - set timestamp| over the members, µs.
  std::int64_t max_residual_us = 0;

  int num_devices() const { return static_cast<int>(frame_index.size()); }
  bool Has(int device) const { return frame_index[device].has_value(); }
  int NumPresent() const {
    int n = 0;
    for (const auto& f : frame_index) n += f.has_value() ? 1 : 0;
    return n;
  }
};

}  // namespace kinmocap
