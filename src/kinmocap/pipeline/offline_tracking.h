// File: offline_tracking.h
// -----------------------------------------------------------------------------
// Body tracking of k4arecorder recordings (`kinmocap track`): kinmocap's own Matroska reader
// (io/mkv_reader.h) gives each capture's depth and IR images with their device timestamps and the
// recording's calibration.json; the Body Tracking SDK, loaded at run time, tracks them
// (device/body_tracker.h OfflineTracker); the result is the recording's body stream — the device's
// metadata from the recording (serial, role, delays, modes, fps, factory calibration) and one body frame
// per capture with depth, at that capture's depth device timestamp — the same DeviceStream every other
// source gives, ready for `calibrate` and `fuse`. What the Azure Kinect Samples' offline_processor does,
// without the Sensor SDK's playback API.
//
// Captures without a depth image (colour only, or a depth block the recording lacks) are skipped and
// counted. Progress is reported about once a second of wall time and at the end.
//
// Example:
//   TrackRecordingOptions options;  options.tracker.processing_mode = TrackerProcessingMode::kCpu;
//   KINMOCAP_ASSIGN_OR_RETURN(TrackedRecording tracked, TrackRecording("sub1.mkv", k4abt, options, {}));
//   KINMOCAP_RETURN_IF_ERROR(WriteBodyStream(out / "sub1.kmbs", tracked.stream));
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/device/body_tracker.h"
#include "kinmocap/util/status.h"

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace kinmocap {

struct TrackRecordingOptions {
  OfflineTracker::Options tracker;
  bool use_ir = true;  // hand the recorded IR image to the tracker with the depth (the SDK uses both)
  void Check() const { tracker.Check(); }
};

struct TrackProgress {
  std::filesystem::path recording;
  std::int64_t captures = 0;                      // read so far
  std::chrono::microseconds recording_time{0};    // device time tracked so far, from the first capture
  std::chrono::microseconds recording_length{0};  // the recording's duration (0: unknown)
  bool done = false;
};

struct TrackedRecording {
  DeviceStream stream;                      // device metadata + one body frame per tracked capture
  std::int64_t captures = 0;                // captures in the recording
  std::int64_t captures_without_depth = 0;  // skipped
  std::int64_t frames_with_bodies = 0;      // body frames with at least one body
  double wall_seconds = 0;                  // tracking time
};

// Tracks one recording. Errors name the file: not a k4arecorder recording, no depth track, no (or a
// damaged) calibration attachment, the tracker rejecting the calibration or failing, a result timestamp
// that matches no capture.
StatusOr<TrackedRecording> TrackRecording(const std::filesystem::path& recording,
                                          std::shared_ptr<const K4abtLibrary> k4abt,
                                          const TrackRecordingOptions& options,
                                          const std::function<void(const TrackProgress&)>& progress);

}  // namespace kinmocap
