// File: online_synchronizer.h
// -----------------------------------------------------------------------------
// The synchronizer of a live rig: frames arrive one at a time, from every
// device, in each device's own order but interleaved as their body trackers
// finish, and synchronized sets must leave as soon as they are whole — never
// after the take. The causal form of sync/synchronizer.h, with the same
// aligned time (AlignedTimestampUs: device timestamp minus the configured
// delays minus the clock offset in force) and the same tolerance rule:
//
//   joining  a frame joins the open set whose timestamp is nearest its aligned time within
//            match_tolerance_us and that has no frame of its device yet; otherwise it opens a set.
//            A set's timestamp is the master's aligned time once the master's frame is in it,
//            else its earliest member's (as the offline pass 2).
//   leaving  sets leave oldest first, each as soon as one of these holds (its "decision"):
//              "complete"  every device of the session has a frame in it;
//              "passed"    every active device missing from it has since delivered a later frame
//                          (it dropped that capture: waiting longer cannot fill the set);
//              "timeout"   wait_timeout_us of host time since the set opened;
//              "end"       Flush() at the end of the capture.
//            A device is active while it delivered within inactive_after_us (host time; one not heard
//            from yet: within inactive_after_us of the capture's first frame), so a device that is
//            unplugged is not waited for after that.
//   late     a frame older than the last set that left (+ tolerance) can join nothing: dropped and
//            counted per device.
//
// The decisions depend on host arrival times, so a replay cannot re-derive them: the live pipeline
// stores every set's membership (pipeline/live_capture.h) and replay fuses the stored sets.
//
// Clock offsets: devices of one sync chain share the master's clock up to the configured delays, so
// every offset starts at 0. A device that rejoins after being unplugged restarted its clock
// (ResetClock): its frames are held out of sets until clock_estimate_frames of them give a new offset
// against the devices still aligned. Each held frame is paired with the aligned frame whose capture
// arrived nearest in host time (arrival minus tracker latency, so trackers of different speed do not
// bias it); the median difference is the coarse offset, refined by the median distance of the held
// frames' aligned times to the nearest aligned frame. Valid while the pairing's host-time error stays
// below half a frame period (16.7 ms at 30 fps).
//
// Example:
//   OnlineSynchronizer sync(devices, OnlineSyncOptions());
//   sync.Add(frame, HostNowUs());
//   for (OnlineSet& set : sync.Poll(HostNowUs())) Fuse(set);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/model/live_frame.h"
#include "kinmocap/model/synced_set.h"

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct OnlineSyncOptions {
  // Largest |aligned time - set timestamp| for a frame to join a set, µs; > 0 and below half a frame period.
  std::int64_t match_tolerance_us = kDefaultMatchToleranceUs;
  // Host time an open set waits for an active device, µs; > 0. Above the spread of the trackers'
  // latencies (tens of ms on a GPU), below what a live viewer tolerates.
  std::int64_t wait_timeout_us = 200'000;
  // A device silent this long (host time) is not waited for, µs; > 0.
  std::int64_t inactive_after_us = 500'000;
  // Frames of a rejoined device used to re-estimate its clock offset; >= 3.
  int clock_estimate_frames = 15;

  void Check() const;
};

// One synchronized set as it left the synchronizer.
struct OnlineSet {
  std::int64_t set_index = 0;                        // 0, 1, 2 ... in leaving order
  std::int64_t timestamp_us = 0;                     // SyncedSet::timestamp
  std::int64_t max_residual_us = 0;                  // largest |aligned time - timestamp| of its members
  std::string decision;                              // "complete", "passed", "timeout", "end"
  std::int64_t host_timestamp_us = 0;                // when it left
  std::vector<std::optional<LiveBodyFrame>> frames;  // per device (session order)

  std::vector<const BodyFrame*> BodyFrames() const;  // nullptr where a device is missing
  int NumPresent() const;
};

struct OnlineSyncStats {
  std::int64_t sets = 0, complete = 0, passed = 0, timed_out = 0;
  std::vector<std::int64_t> frames_per_device;  // frames added
  std::vector<std::int64_t> late_per_device;    // dropped: older than the last set that left
  std::vector<std::int64_t> held_per_device;    // held out while the device's clock was re-estimated
  std::vector<std::int64_t> clock_offset_us;    // in force, per device
};

class OnlineSynchronizer {
 public:
  // `devices`: session order (0 = master), with their delays and fps. Throws std::invalid_argument when
  // options fail Check(), there are no devices, or 2 * tolerance is not below a device's frame period.
  OnlineSynchronizer(std::vector<DeviceInfo> devices, const OnlineSyncOptions& options);

  // A frame as it arrives; frame.frame.device_index names its device. `host_now_us`: the arrival time
  // (normally frame.host_timestamp_us). Frames of one device must come in their device-timestamp order
  // (an older one is counted late).
  void Add(LiveBodyFrame frame, std::int64_t host_now_us);
  // The device's clock restarted (it rejoined): hold its frames out until its offset is re-estimated.
  void ResetClock(int device);
  // The sets that may leave at `host_now_us`, oldest first.
  std::vector<OnlineSet> Poll(std::int64_t host_now_us);
  // Every set still open, oldest first (decision "end"), at the end of the capture.
  std::vector<OnlineSet> Flush(std::int64_t host_now_us);

  const OnlineSyncStats& stats() const { return stats_; }
  // Lines worth a user's attention since the last call ("device X: clock re-estimated ..."), oldest first.
  std::vector<std::string> TakeNotes();

 private:
  struct OpenSet {
    std::int64_t timestamp_us = 0;
    std::int64_t opened_host_us = 0;
    std::vector<std::optional<LiveBodyFrame>> frames;
    std::vector<std::int64_t> aligned_us;  // per member
  };
  struct DeviceState {
    bool aligned = true;
    std::optional<std::int64_t> last_host_us;     // last arrival
    std::optional<std::int64_t> last_aligned_us;  // aligned time of its last frame (aligned only)
    std::optional<std::int64_t> last_device_timestamp_us;
    std::vector<std::pair<std::int64_t, std::int64_t>>
        held;  // (delay-corrected timestamp, capture host time)
  };
  struct ReferenceFrame {
    std::int64_t aligned_us = 0, capture_host_us = 0;
  };

  void Join(LiveBodyFrame frame, int d, std::int64_t aligned_us, std::int64_t host_now_us);
  void EstimateClock(int d);
  bool Active(int d, std::int64_t host_now_us) const;
  std::optional<std::string> Decision(const OpenSet& set, std::int64_t host_now_us) const;
  OnlineSet Leave(OpenSet set, std::string decision, std::int64_t host_now_us);

  std::vector<DeviceInfo> devices_;
  OnlineSyncOptions options_;
  std::vector<DeviceState> state_;
  std::deque<OpenSet> open_;              // ascending timestamp
  std::deque<ReferenceFrame> reference_;  // recent frames of aligned devices (clock re-estimation)
  std::optional<std::int64_t> last_left_us_;
  std::optional<std::int64_t> first_host_us_;  // the first frame's arrival
  std::int64_t next_set_index_ = 0;
  OnlineSyncStats stats_;
  std::vector<std::string> notes_;
};

}  // namespace kinmocap
