// File: live_frame.h
// -----------------------------------------------------------------------------
// What a live device gives the rest of kinmocap, whatever it is (a camera and
// its body tracker through the SDK, the stand-in library, a network node, a
// session replayed): body frames with their host time, IMU samples and events.
// The live rig (device/live_rig.h) produces them, the session store
// (io/session_store.h) keeps them, the live pipeline (pipeline/live_capture.h)
// fuses them.
//
// Times: device_timestamp (BodyFrame) is the device's own clock, the time base
// of synchronization; host_timestamp_us is this PC's steady clock
// (std::chrono::steady_clock, µs) when the frame reached kinmocap, used only for
// latency figures.
#pragma once

#include "kinmocap/skeleton/body.h"

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <string>

namespace kinmocap {

// Microseconds on this PC's steady clock.
inline std::int64_t HostNowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

struct LiveBodyFrame {
  BodyFrame frame;  // device_index: the device's index in the session (0 = master)
  // Per device, counting every capture the device delivered (from 0), so that gaps show drops.
  std::int64_t sequence = 0;
  std::int64_t host_timestamp_us = 0;   // when the tracker's result reached kinmocap
  std::int64_t tracker_latency_us = 0;  // capture received -> tracker result, host clock
};

// One IMU sample (k4a_imu_sample_t), in the IMU's own axes.
struct LiveImuSample {
  int device_index = 0;
  std::int64_t acc_timestamp_us = 0;  // accelerometer, device clock
  Eigen::Vector3f acc_mps2 = Eigen::Vector3f::Zero();
  std::int64_t gyro_timestamp_us = 0;  // gyroscope, device clock
  Eigen::Vector3f gyro_radps = Eigen::Vector3f::Zero();
  float temperature_c = 0.0f;
};

enum class RigEventKind {
  kStarted,   // the device's cameras started
  kLost,      // the device stopped delivering (unplugged, K4A_WAIT_RESULT_FAILED)
  kRejoined,  // a lost device delivers again
  kDrop,      // frames dropped (the count in `count`): a queue overflow or the tracker's queue full
  kWarning,   // anything a user should read (firmware versions differ, a stalled tracker, ...)
  kError,     // a fault that stops the device or the capture
  kStopped,   // the capture ended (Ctrl-C, --duration, an error)
};

struct RigEvent {
  std::int64_t host_timestamp_us = 0;
  int device_index = -1;  // -1: the rig as a whole
  RigEventKind kind = RigEventKind::kWarning;
  std::int64_t count = 0;  // kDrop: frames dropped
  std::string text;        // one line, for the terminal and the session
};

}  // namespace kinmocap
