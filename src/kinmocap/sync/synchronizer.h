// File: synchronizer.h
// -----------------------------------------------------------------------------
// Groups the body frames of N hardware-synced device streams into synchronized
// sets by device timestamp (docs/azure-kinect.md §2.3, pitfalls P1 and P17).
//
// Every frame gets an aligned time on the master's colour clock:
//
//   aligned_us = device_timestamp_us - subordinate_delay_off_master_us
//                - depth_delay_off_color_us - clock_offset_us[d]
//
// (the SDK's expected subordinate timestamp is master colour time + subordinate delay, + the depth
// delay for a depth-derived frame such as a body frame; green_screen get_synchronized_captures).
//
// Matching, in two passes, never by frame index:
//   1. Every frame of the reference device (the stream whose role is MASTER; stream 0 when no
//      stream, or more than one, has that role) opens a set whose timestamp is its aligned time;
//      each other device contributes its unused frame nearest in aligned time, if that frame is
//      within match_tolerance_us.
//   2. The remaining frames (e.g. the master dropped a frame) are grouped in time order: the
//      earliest opens a set (timestamp = its aligned time) and each other device adds its earliest
//      unused frame within match_tolerance_us after it.
// Both passes match by the rule of sync/timestamp_matcher.h (nearest unused frame, ties to the earlier).
// So a dropped frame gives a set without that device (no stall), a device whose stream starts or
// ends earlier is re-aligned by time, and a device that stops simply stops appearing. The result
// does not depend on the order of the streams (the reference device is chosen by role): permuting
// the streams permutes SyncedSet::frame_index and the report vectors, nothing else.
//
// Unsorted input: frames of a stream that are not in device-timestamp order are matched in
// timestamp order all the same (SyncedSet::frame_index still indexes the original vector) and the
// report carries a warning naming the device. Frames of one device closer together than the
// tolerance (duplicates) cannot share a set; the extra ones end up unmatched.
//
// Example:
//   SyncOptions options;                       // 100 µs tolerance
//   SyncResult result = Synchronize(streams, options);
//   for (const std::string& w : result.report.warnings) spdlog::warn("{}", w);
//   for (const SyncedSet& set : result.sets) Fuse(streams, set);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/model/synced_set.h"

#include <cstdint>
#include <string>
#include <vector>

namespace kinmocap {

struct SyncOptions {
  // Largest |aligned time - set timestamp| for a frame to join a set, µs. Must be > 0 and below
  // half of every stream's frame period (Synchronize checks against DeviceInfo::fps) — never a
  // whole frame (the original system's 33 000 µs accepted neighbouring frames, P1). The SDK
  // sample uses 100 µs, the SDK team recommends 50 µs (#700).
  std::int64_t match_tolerance_us = kDefaultMatchToleranceUs;
  // Extra per-device clock offset, µs: how far device d's clock reads ahead of the master's
  // (subtracted from its timestamps). Empty = none; otherwise one entry per stream. Set by
  // clock-offset estimation for devices whose clocks are not hardware-synced.
  std::vector<std::int64_t> clock_offset_us;
  // Sets holding fewer devices than this are not emitted (their frames count as unmatched);
  // 1..number of streams. 1 keeps single-device sets (e.g. after every other device stopped).
  int min_devices_per_set = 1;

  void Check() const;
};

struct SyncReport {
  int sets_made = 0;                           // number of sets in SyncResult::sets
  int sets_with_all_devices = 0;               // sets holding every device
  std::vector<int> frames_per_device;          // frames in each stream
  std::vector<int> frames_matched_per_device;  // frames in an emitted set with >= 1 other device
  // Frames the device dropped while streaming: capture slots inside its streaming interval (first..
  // last aligned time, ± tolerance) where it has no frame in any emitted set. A slot is a run of
  // emitted sets less than half a frame period apart (a frame jittered out of its set forms its own
  // set in the same slot: it counts as unmatched, not as a drop of the others).
  std::vector<int> frames_dropped_per_device;
  // Frames in no emitted set with another device (alone, duplicates, no overlap);
  // matched + unmatched = frames_per_device.
  std::vector<int> frames_unmatched_per_device;
  std::vector<int> frames_out_of_order_per_device;  // frames whose timestamp precedes the previous one
  std::int64_t max_residual_us = 0;                 // largest SyncedSet::max_residual_us
  std::vector<std::string> warnings;                // one line each, naming the device
};

struct SyncResult {
  std::vector<SyncedSet> sets;  // ascending timestamp
  SyncReport report;
};

// Groups the frames of `streams` (session order, 0 = master by convention) into synchronized
// sets, as described at the top of this file. Throws std::invalid_argument when options fail
// Check(), when clock_offset_us is non-empty and its size differs from streams.size(), when a
// stream's fps is not positive, or when 2 * match_tolerance_us is not below a stream's frame
// period. Streams from different sessions (no frame of any device within tolerance of another
// device's frame) give no sets and a warning — never a crash.
SyncResult Synchronize(const std::vector<DeviceStream>& streams, const SyncOptions& options);

// The aligned time (µs, master colour clock) of a frame of `info`'s device, as defined above;
// clock_offset_us is that device's extra offset (0 if none).
std::int64_t AlignedTimestampUs(const DeviceInfo& info,
                                std::chrono::microseconds device_timestamp,
                                std::int64_t clock_offset_us = 0);

}  // namespace kinmocap
