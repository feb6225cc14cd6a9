// File: live_rig.h
// -----------------------------------------------------------------------------
// The live rig: every connected Azure Kinect DK / Femto device of one daisy
// chain driven through the run-time loaded SDKs (device/k4a_library.h,
// device/k4abt_library.h), each with its own body tracker, delivering body
// frames, IMU samples and events to bounded queues that never block a capture
// thread (util/bounded_queue.h, model/live_frame.h).
//
// It follows Microsoft's multi-device synchronization rules (docs "Synchronize
// multiple Azure Kinect DK devices", ../shared/reference/live-and-outputs.md,
// docs/live.md "Live rig"): the master is the device with only its sync-out
// cable connected, every other device is a subordinate with its sync-in cable
// connected; every subordinate is started before the master; the master runs
// its colour camera; every device uses manual colour exposure (set before the
// start) and the same depth mode and frame rate; the depth captures of the
// devices are offset from each other by delay_step_us (default 160 µs, the
// minimum Microsoft recommends against laser interference), either through
// depth_delay_off_color_usec or subordinate_delay_off_master_usec.
//
// Threads, per device: a capture thread (k4a_device_get_capture -> the
// device's tracker; when the tracker's queue is full the capture is dropped and
// counted, never waited for), a tracker thread (k4abt_tracker_pop_result ->
// frames()), an IMU thread (-> imu()). A device that stops delivering
// (K4A_WAIT_RESULT_FAILED, or silent for lost_after_s) is reported lost, closed,
// reopened by its serial every 0.5 s and restarted in its role; its first
// capture after that is a "rejoined" event (its clock alignment must then be
// re-estimated: a restarted device's timestamps may jump).
//
// Raw recording (LiveRigOptions::record_raw_dir, `kinmocap capture --record-raw`, docs/live.md): each
// device's captures and IMU samples also go to DIR/<serial>.mkv through libk4arecord
// (device/k4arecord_library.h), in k4arecorder's format. Start creates each recording before the cameras
// start (k4a_record_create with the device's handle and configuration, k4a_record_add_imu_track when the IMU
// is on, k4a_record_write_header); the capture thread writes every capture it receives (before it is offered
// to the tracker, so a capture the tracker drops is still recorded), the IMU thread every IMU sample, one
// caller at a time per recording (a mutex each: the SDK requires the caller to serialize). A file is written
// under a temporary name in DIR
// (".<name>.partial") and renamed when it is closed: a file named <serial>.mkv is complete. A write failure
// is an error event and closes that device's recording (it keeps what was written). An unplug closes the
// device's recording (its handle is dead); when the device rejoins, its recording continues in a new file,
// <serial>.part2.mkv (part3, ...), said in an event: its clock may have jumped. Stop flushes and closes every
// recording; a Start that fails leaves no recording behind.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::shared_ptr<const K4aLibrary> k4a, K4aLibrary::Load());
//   KINMOCAP_ASSIGN_OR_RETURN(std::shared_ptr<const K4abtLibrary> k4abt, K4abtLibrary::Load(k4a));
//   LiveRigOptions options;  options.delay_scheme = DelayScheme::kSubordinateDelay;
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<LiveRig> rig, LiveRig::Open(k4a, k4abt, options));
//   KINMOCAP_RETURN_IF_ERROR(rig->Start());
//   LiveBodyFrame frame;
//   while (rig->frames().Pop(&frame, std::chrono::milliseconds(100)) != PopResult::kClosed) { ... }
//   rig->Stop();
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/device/body_tracker.h"
#include "kinmocap/device/connected_devices.h"
#include "kinmocap/device/k4a_library.h"
#include "kinmocap/device/k4abt_library.h"
#include "kinmocap/device/k4arecord_library.h"
#include "kinmocap/model/live_frame.h"
#include "kinmocap/util/bounded_queue.h"
#include "kinmocap/util/status.h"

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// How the devices' depth captures are offset: device i (session order, master = 0) by i * delay_step_us,
// through depth_delay_off_color_usec (every device, master included), or subordinate_delay_off_master_usec
// (subordinates only; the master's depth stays at its colour).
enum class DelayScheme { kDepthDelay, kSubordinateDelay };
std::string_view DelaySchemeName(DelayScheme scheme);  // "depth", "subordinate"
std::optional<DelayScheme> DelaySchemeFromName(std::string_view name);

// The manual colour exposure used when color_exposure_us is 0: one half period of the mains (8330 µs at
// 60 Hz, 10000 µs at 50 Hz), so that lights do not flicker in the images; kinmocap's choice, within the
// values the SDK accepts.
int DefaultColorExposureUs(int powerline_hz);

struct LiveRigOptions {
  std::string master_serial;  // empty: the device with only its sync-out cable connected
  DepthMode depth_mode = DepthMode::kNfovUnbinned;
  ColorResolution color_resolution = ColorResolution::k720p;  // the master needs it on (the SDK rejects OFF)
  int fps = 30;                                               // 5, 15 or 30
  DelayScheme delay_scheme = DelayScheme::kDepthDelay;
  int delay_step_us =
      160;                // between consecutive devices; (devices - 1) * step must stay below a frame period
  int powerline_hz = 60;  // 50 or 60 (K4A_COLOR_CONTROL_POWERLINE_FREQUENCY)
  int color_exposure_us = 0;  // manual exposure, µs; 0: DefaultColorExposureUs(powerline_hz)
  SensorOrientation sensor_orientation = SensorOrientation::kDefault;
  TrackerProcessingMode processing_mode = TrackerProcessingMode::kGpu;
  TrackerModel model = TrackerModel::kFull;
  int gpu_device_id = 0;
  std::string model_path;  // non-empty: this model file, whatever `model` says
  bool imu = true;
  std::size_t frame_queue_capacity = 64;  // all devices' frames share one queue (drop-oldest)
  std::size_t imu_queue_capacity = 16384;
  std::size_t event_queue_capacity = 1024;
  double no_sync_timeout_s =
      2.0;                    // a subordinate without a capture this long after the master's start: error
  double lost_after_s = 0.5;  // a delivering device silent this long is lost (and reopened every 0.5 s)
  double reopen_interval_s = 0.5;  // how often a lost device is looked for
  double tracker_stall_s = 0.5;    // a tracker with captures but no result this long: a warning event
  // Non-empty: an existing folder; each device's raw capture also goes to <record_raw_dir>/<serial>.mkv
  // through libk4arecord (Open's `record`; see the top of this file). An existing file is never overwritten.
  std::string record_raw_dir;
  // This PC holds part of a chain spread over several PCs (`kinmocap node`, docs/live.md "A rig over several
  // PCs"): each device's role comes from its jacks alone (sync-in: subordinate; only sync-out: master), the
  // master may be on another PC, and the chain's roles and delays come from the server (ApplyChainPlan,
  // before Start).
  bool chain_part = false;

  void Check() const;  // throws std::invalid_argument naming the field
};

// One device of the session, as planned from the jacks and the options.
struct RigDevicePlan {
  std::uint32_t k4a_index = 0;
  std::string serial;
  DeviceRole role = DeviceRole::kStandalone;
  std::int64_t depth_delay_off_color_us = 0;
  std::int64_t subordinate_delay_off_master_us = 0;
};

// Pure: the session order (master first, then the subordinates in k4a index order; one device alone is
// STANDALONE), the roles from the jacks (or options.master_serial), the delays of the scheme. Errors name the
// devices and the cables: no device, more than 9, no master, two masters, master_serial not connected or
// without a sync-out cable, a subordinate without a sync-in cable, delays beyond one frame period. With
// options.chain_part: roles from the jacks only, no master needed, a device without a sync cable is an error,
// delays 0 (the server's plan sets them).
StatusOr<std::vector<RigDevicePlan>> PlanRig(const std::vector<ConnectedDevice>& devices,
                                             const LiveRigOptions& options);

class LiveRig {
 public:
  // Lists the devices, plans the rig and opens every device (kept open until Stop), reading each one's raw
  // factory calibration. `k4abt` must have been loaded over `k4a` (K4abtLibrary::Load(k4a)), and so must
  // `record` (K4aRecordLibrary::Load(k4a)), which options.record_raw_dir needs (kInvalidArgument without it).
  static StatusOr<std::unique_ptr<LiveRig>> Open(std::shared_ptr<const K4aLibrary> k4a,
                                                 std::shared_ptr<const K4abtLibrary> k4abt,
                                                 const LiveRigOptions& options,
                                                 std::shared_ptr<const K4aRecordLibrary> record = nullptr);
  ~LiveRig();  // Stop()
  LiveRig(const LiveRig&) = delete;
  LiveRig& operator=(const LiveRig&) = delete;

  // Session order: serial, role, delays, modes, fps, factory calibration (when the device has one), source.
  const std::vector<DeviceInfo>& devices() const { return infos_; }
  const std::vector<RigDevicePlan>& plan() const { return plan_; }
  // ChainWarnings (no master, firmware versions differ, ...) and the stand-in's note.
  const std::vector<std::string>& warnings() const { return warnings_; }

  // Creates the trackers, sets manual exposure and the powerline frequency on every device, starts every
  // subordinate, then the master, then the IMUs and the threads. An error (a rejected configuration, a
  // subordinate without a capture within no_sync_timeout_s of the master's start) stops everything again.
  // Part of a chain (LiveRigOptions::chain_part): the roles and delays the server planned for the whole chain
  // (every device of every PC). Before Start. Errors: a device of this PC missing from the plan, or planned
  // in a role its jacks do not allow.
  Status ApplyChainPlan(const std::vector<RigDevicePlan>& chain);
  Status Start();

  BoundedQueue<LiveBodyFrame>& frames() { return *frames_; }
  BoundedQueue<LiveImuSample>& imu() { return *imu_; }
  BoundedQueue<RigEvent>& events() { return *events_; }

  struct DeviceHealth {
    bool connected = false;
    std::int64_t frames = 0;           // tracker results delivered
    std::int64_t tracker_dropped = 0;  // captures dropped because the tracker's queue was full
    double fps = 0;                    // tracker results in the last second
    double tracker_latency_ms = 0;     // smoothed (capture received -> result)
  };
  std::vector<DeviceHealth> health() const;  // thread-safe snapshot, session order

  // The raw recordings closed so far (complete files, in the order they were closed): path and captures.
  struct RawRecording {
    int device_index = 0;
    std::string path;
    std::int64_t captures = 0;
  };
  std::vector<RawRecording> raw_recordings() const;  // thread-safe

  // Idempotent: threads joined, IMUs and cameras stopped, trackers shut down and destroyed, devices closed,
  // a kStopped event, the queues closed.
  void Stop();

 private:
  struct Device;
  LiveRig() = default;
  k4a::k4a_device_configuration_t Configuration(const RigDevicePlan& plan) const;
  Status Prepare(Device& device);  // colour controls
  Status StartCameras(Device& device);
  std::optional<k4a::k4a_device_t> Reopen(const std::string& serial);
  void CaptureLoop(Device& device);
  void TrackerLoop(Device& device);
  void ImuLoop(Device& device);
  // The raw recording of a device (record_raw_dir): created with its handle and configuration (the next part
  // after an unplug), written under its record_mutex, closed (kept: renamed to its name; else removed).
  Status OpenRecording(Device& device);
  void WriteCapture(Device& device, k4a::k4a_capture_t capture);
  void WriteImuSample(Device& device, const k4a::k4a_imu_sample_t& sample);
  void CloseRecording(Device& device, bool keep);
  void CloseRecordingLocked(Device& device, bool keep);
  void Post(int device_index, RigEventKind kind, std::string text, std::int64_t count = 0);
  bool SleepUnlessStopped(double seconds);
  void StopLocked();

  std::shared_ptr<const K4aLibrary> k4a_;
  std::shared_ptr<const K4abtLibrary> k4abt_;
  std::shared_ptr<const K4aRecordLibrary> record_;  // null: no raw recording
  LiveRigOptions options_;
  std::vector<RigDevicePlan> plan_;
  std::vector<DeviceInfo> infos_;
  std::vector<std::string> warnings_;
  std::vector<std::unique_ptr<Device>> devices_;
  std::unique_ptr<BoundedQueue<LiveBodyFrame>> frames_;
  std::unique_ptr<BoundedQueue<LiveImuSample>> imu_;
  std::unique_ptr<BoundedQueue<RigEvent>> events_;
  std::mutex lifecycle_mutex_;  // Start / Stop
  bool started_ = false, stopped_ = false;
  bool start_succeeded_ = false;  // Stop keeps the raw recordings only after a successful Start
  mutable std::mutex raw_mutex_;
  std::vector<RawRecording> raw_recordings_;
  std::atomic<bool> stop_{false};
  std::mutex stop_mutex_;
  std::condition_variable stop_cv_;
  std::mutex reopen_mutex_;
  std::mutex queue_drops_mutex_;
  std::int64_t queue_drops_posted_ = 0, queue_drops_posted_at_us_ = 0;
};

}  // namespace kinmocap
