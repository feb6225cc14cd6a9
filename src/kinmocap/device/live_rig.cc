#include "kinmocap/device/live_rig.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <shared_mutex>
#include <thread>

namespace kinmocap {

// One device of the session and its threads.
struct LiveRig::Device {
  int index = 0;  // session order
  RigDevicePlan plan;
  k4a::k4a_device_configuration_t config{};
  k4a::k4a_calibration_t calibration{};
  // The handle: the capture thread replaces it (lost -> reopened) under the unique lock after pausing the IMU
  // thread (imu_paused), which uses it under the shared lock.
  std::shared_mutex handle_mutex;
  k4a::k4a_device_t handle = nullptr;
  std::atomic<bool> imu_paused{false};
  bool cameras = false, imu = false;  // started (capture thread / Start / Stop only)
  k4a::k4abt_tracker_t tracker = nullptr;
  std::thread capture_thread, tracker_thread, imu_thread;
  std::atomic<bool> got_capture{false};

  // The raw recording (record_raw_dir): every call on `record` (and its replacement) under record_mutex.
  std::mutex record_mutex;
  k4a::k4a_record_t record = nullptr;
  std::string record_temp, record_path;  // written as record_temp, renamed to record_path at the close
  int record_part = 0;                   // 1: <serial>.mkv, 2: <serial>.part2.mkv, ...
  std::int64_t record_captures = 0;

  // Captures handed to the tracker and not yet returned: device timestamp, sequence, host time received.
  struct Pending {
    std::uint64_t device_timestamp_us;
    std::int64_t sequence, received_host_us;
  };
  std::mutex pending_mutex;
  std::deque<Pending> pending;

  mutable std::mutex health_mutex;
  DeviceHealth health;
  std::deque<std::int64_t> result_times_us;  // the last second's results
  std::int64_t last_result_host_us = 0;
  bool stall_warned = false;
};

namespace {

std::string Lower(std::string_view text) {
  std::string lower(text);
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return lower;
}

std::string DeviceName(int index, const std::string& serial) {
  return "device " + std::to_string(index) + " (" + serial + ")";
}

// "%g" seconds: "0.5", "2".
std::string SecondsText(double seconds) {
  char text[32];
  std::snprintf(text, sizeof(text), "%g", seconds);
  return text;
}

// Why the SDK would reject a start in this role with these options, most specific first.
std::string RejectionHint(DeviceRole role, const LiveRigOptions& options) {
  if (role == DeviceRole::kMaster && options.color_resolution == ColorResolution::kOff) {
    return "the SDK runs a master only with its colour camera on: set a colour resolution";
  }
  if (options.fps == 30 && (options.depth_mode == DepthMode::kWfovUnbinned ||
                            options.color_resolution == ColorResolution::k3072p)) {
    return "the sensor does not run WFOV_UNBINNED depth or 3072P colour at 30 fps: use 15 fps or another "
           "mode";
  }
  return "the SDK requires a sync-in cable for a subordinate, a sync-out cable for the master, delays within "
         "one "
         "frame period, and cameras not already started";
}

std::string JackText(const ConnectedDevice& d) {
  return d.serial + " (sync-in " + (d.sync_in ? "connected" : "free") + ", sync-out " +
         (d.sync_out ? "connected" : "free") + ")";
}

}  // namespace

std::string_view DelaySchemeName(DelayScheme scheme) {
  return scheme == DelayScheme::kDepthDelay ? "depth" : "subordinate";
}
std::optional<DelayScheme> DelaySchemeFromName(std::string_view name) {
  const std::string lower = Lower(name);
  if (lower == "depth") return DelayScheme::kDepthDelay;
  if (lower == "subordinate") return DelayScheme::kSubordinateDelay;
  return std::nullopt;
}

int DefaultColorExposureUs(int powerline_hz) { return powerline_hz == 50 ? 10000 : 8330; }

void LiveRigOptions::Check() const {
  THROW_CHECK(fps == 5 || fps == 15 || fps == 30, "fps must be 5, 15 or 30");
  THROW_CHECK(depth_mode != DepthMode::kOff && depth_mode != DepthMode::kPassiveIr,
              "depth_mode: the body tracker needs depth (not OFF or PASSIVE_IR)");
  THROW_CHECK(powerline_hz == 50 || powerline_hz == 60, "powerline_hz must be 50 or 60");
  THROW_CHECK_GE(delay_step_us, 0, "delay_step_us must not be negative");
  THROW_CHECK_LT(delay_step_us, 1000000 / fps, "delay_step_us must be below one frame period");
  THROW_CHECK(color_exposure_us >= 0 && color_exposure_us <= 200000,
              "color_exposure_us must be in [0, 200000]");
  THROW_CHECK_GE(gpu_device_id, 0, "gpu_device_id must not be negative");
  THROW_CHECK(frame_queue_capacity >= 1 && imu_queue_capacity >= 1 && event_queue_capacity >= 1,
              "queue capacities must be at least 1");
  THROW_CHECK(no_sync_timeout_s > 0 && lost_after_s > 0 && reopen_interval_s > 0 && tracker_stall_s > 0,
              "no_sync_timeout_s, lost_after_s, reopen_interval_s and tracker_stall_s must be positive");
}

StatusOr<std::vector<RigDevicePlan>> PlanRig(const std::vector<ConnectedDevice>& devices,
                                             const LiveRigOptions& options) {
  options.Check();
  if (devices.empty()) {
    return FailedPreconditionError(
        "no device connected (check the USB and power cables; `kinmocap devices`)");
  }
  if (devices.size() > 9) {
    return InvalidArgumentError(
        std::to_string(devices.size()) +
        " devices connected: a daisy chain has at most 9 (one master, 8 subordinates)");
  }
  std::vector<std::size_t> order;
  std::vector<DeviceRole> roles(devices.size(), DeviceRole::kSubordinate);
  if (options.chain_part) {
    // Part of a chain over several PCs: the master (only its sync-out connected) first, if it is here.
    int masters = 0;
    for (std::size_t i = 0; i < devices.size(); ++i) {
      if (devices[i].sync_out && !devices[i].sync_in) {
        roles[i] = DeviceRole::kMaster;
        ++masters;
        order.insert(order.begin(), i);
      } else if (devices[i].sync_in) {
        order.push_back(i);
      } else {
        return FailedPreconditionError(
            JackText(devices[i]) +
            " has no sync cable: every device of a chain over several PCs is in the "
            "chain (the master's sync-out to the next device's sync-in)");
      }
    }
    if (masters > 1) return FailedPreconditionError("two masters on this PC: a chain has one master");
    std::vector<RigDevicePlan> plan;
    for (std::size_t i : order) {
      RigDevicePlan& p = plan.emplace_back();
      p.k4a_index = devices[i].index;
      p.serial = devices[i].serial;
      p.role = roles[i];
    }
    return plan;
  }
  if (devices.size() == 1) {
    if (!options.master_serial.empty() && options.master_serial != devices[0].serial) {
      return NotFoundError("master " + options.master_serial +
                           " is not connected (connected: " + devices[0].serial + ")");
    }
    roles[0] = DeviceRole::kStandalone;
    order.push_back(0);
  } else {
    std::size_t master = devices.size();
    if (!options.master_serial.empty()) {
      std::string connected;
      for (std::size_t i = 0; i < devices.size(); ++i) {
        if (devices[i].serial == options.master_serial) master = i;
        connected += (i ? ", " : "") + devices[i].serial;
      }
      if (master == devices.size()) {
        return NotFoundError("master " + options.master_serial +
                             " is not connected (connected: " + connected + ")");
      }
      if (!devices[master].sync_out) {
        return FailedPreconditionError("master " + JackText(devices[master]) +
                                       " has no cable in its sync-out jack: the master's sync-out feeds the "
                                       "first subordinate's sync-in");
      }
    } else {
      std::vector<std::size_t> masters;
      for (std::size_t i = 0; i < devices.size(); ++i) {
        if (devices[i].sync_out && !devices[i].sync_in) masters.push_back(i);
      }
      if (masters.empty()) {
        std::string list;
        for (std::size_t i = 0; i < devices.size(); ++i) list += (i ? "; " : "") + JackText(devices[i]);
        return FailedPreconditionError(
            "no master: the chain's first device must have only its sync-out cable connected (its sync-in "
            "free): " +
            list);
      }
      if (masters.size() > 1) {
        std::string list;
        for (std::size_t i = 0; i < masters.size(); ++i)
          list += (i ? " and " : "") + devices[masters[i]].serial;
        return FailedPreconditionError("two masters: " + list +
                                       " have only their sync-out cable connected; a chain has one master: "
                                       "connect each device's sync-out "
                                       "to the next one's sync-in (or name the master with master_serial)");
      }
      master = masters[0];
    }
    roles[master] = DeviceRole::kMaster;
    order.push_back(master);
    for (std::size_t i = 0; i < devices.size(); ++i) {
      if (i == master) continue;
      if (!devices[i].sync_in) {
        return FailedPreconditionError("subordinate " + JackText(devices[i]) +
                                       " has no cable in its sync-in jack: a subordinate takes the chain's "
                                       "sync signal there (from the previous device's sync-out)");
      }
      order.push_back(i);
    }
  }
  const std::int64_t period_us = 1000000 / options.fps;
  const std::int64_t largest_us = static_cast<std::int64_t>(order.size() - 1) * options.delay_step_us;
  if (largest_us >= period_us) {
    return InvalidArgumentError("delays of " + std::to_string(options.delay_step_us) + " µs for " +
                                std::to_string(order.size()) + " devices reach " +
                                std::to_string(largest_us) + " µs, beyond one frame period (" +
                                std::to_string(period_us) + " µs)");
  }
  std::vector<RigDevicePlan> plan;
  for (std::size_t s = 0; s < order.size(); ++s) {
    const ConnectedDevice& d = devices[order[s]];
    RigDevicePlan& p = plan.emplace_back();
    p.k4a_index = d.index;
    p.serial = d.serial;
    p.role = roles[order[s]];
    const std::int64_t delay = static_cast<std::int64_t>(s) * options.delay_step_us;
    if (options.delay_scheme == DelayScheme::kDepthDelay) {
      p.depth_delay_off_color_us = delay;
    } else if (p.role == DeviceRole::kSubordinate) {
      p.subordinate_delay_off_master_us = delay;
    }
  }
  return plan;
}

StatusOr<std::unique_ptr<LiveRig>> LiveRig::Open(std::shared_ptr<const K4aLibrary> k4a,
                                                 std::shared_ptr<const K4abtLibrary> k4abt,
                                                 const LiveRigOptions& options,
                                                 std::shared_ptr<const K4aRecordLibrary> record) {
  THROW_CHECK(k4a != nullptr && k4abt != nullptr, "LiveRig::Open needs both SDKs loaded");
  options.Check();
  if (!options.record_raw_dir.empty()) {
    if (record == nullptr) {
      return InvalidArgumentError("raw recording into " + options.record_raw_dir +
                                  " needs the record library (K4aRecordLibrary::Load)");
    }
    std::error_code error;
    if (!std::filesystem::is_directory(options.record_raw_dir, error)) {
      return InvalidArgumentError(options.record_raw_dir + ": not a folder (for the raw recordings)");
    }
  }
  KINMOCAP_ASSIGN_OR_RETURN(std::vector<ConnectedDevice> connected, ListConnectedDevices(*k4a));
  KINMOCAP_ASSIGN_OR_RETURN(std::vector<RigDevicePlan> plan, PlanRig(connected, options));
  std::unique_ptr<LiveRig> rig(new LiveRig());
  rig->k4a_ = std::move(k4a);
  rig->k4abt_ = std::move(k4abt);
  if (!options.record_raw_dir.empty()) rig->record_ = std::move(record);
  rig->options_ = options;
  rig->plan_ = plan;
  // Part of a chain: this PC's devices alone need not look like a whole chain.
  if (!options.chain_part) rig->warnings_ = ChainWarnings(connected);
  if (rig->k4a_->is_standin() || rig->k4abt_->is_standin()) {
    rig->warnings_.push_back("kinmocap's stand-in SDK (" + rig->k4a_->path() + ", " + rig->k4abt_->path() +
                             "): no camera and no body tracker behind it");
  }
  rig->frames_ = std::make_unique<BoundedQueue<LiveBodyFrame>>(options.frame_queue_capacity);
  rig->imu_ = std::make_unique<BoundedQueue<LiveImuSample>>(options.imu_queue_capacity);
  rig->events_ = std::make_unique<BoundedQueue<RigEvent>>(options.event_queue_capacity);
  const K4aApi& api = rig->k4a_->api();
  for (std::size_t s = 0; s < plan.size(); ++s) {
    auto device = std::make_unique<Device>();
    device->index = static_cast<int>(s);
    device->plan = plan[s];
    device->config = rig->Configuration(plan[s]);
    const std::string name = DeviceName(device->index, plan[s].serial);
    if (api.device_open(plan[s].k4a_index, &device->handle) != k4a::K4A_RESULT_SUCCEEDED ||
        device->handle == nullptr) {
      device->handle = nullptr;
      rig->devices_.push_back(std::move(device));
      rig->Stop();
      return UnavailableError(name + " cannot be opened (in use by another program, or unplugged?)");
    }
    DeviceInfo info;
    info.serial = plan[s].serial;
    info.role = plan[s].role;
    info.depth_delay_off_color_us = plan[s].depth_delay_off_color_us;
    info.subordinate_delay_off_master_us = plan[s].subordinate_delay_off_master_us;
    info.depth_mode = options.depth_mode;
    info.color_resolution = options.color_resolution;
    info.fps = options.fps;
    info.source = std::string(rig->k4a_->is_standin() ? "stand-in " : "") + "k4a device " + plan[s].serial +
                  " (" + rig->k4a_->path() + ")";
    std::size_t size = 0;
    if (api.device_get_raw_calibration(device->handle, nullptr, &size) == k4a::K4A_BUFFER_RESULT_TOO_SMALL &&
        size > 0 && size < (64u << 20)) {
      std::string raw(size, '\0');
      if (api.device_get_raw_calibration(device->handle,
                                         reinterpret_cast<std::uint8_t*>(raw.data()),
                                         &size) == k4a::K4A_BUFFER_RESULT_SUCCEEDED) {
        raw.resize(std::min(raw.size(), raw.find('\0')));
        if (StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(raw); calibration.ok()) {
          info.calibration = *calibration;
        } else {
          rig->warnings_.push_back(
              name + ": its raw factory calibration does not parse: " + calibration.status().message());
        }
      }
    }
    if (!info.calibration) rig->warnings_.push_back(name + ": no factory calibration read from the device");
    if (api.device_get_calibration(device->handle,
                                   device->config.depth_mode,
                                   device->config.color_resolution,
                                   &device->calibration) != k4a::K4A_RESULT_SUCCEEDED) {
      rig->devices_.push_back(std::move(device));
      rig->Stop();
      return InternalError(name + ": k4a_device_get_calibration failed for " +
                           std::string(DepthModeName(options.depth_mode)) + " / " +
                           std::string(ColorResolutionName(options.color_resolution)));
    }
    rig->infos_.push_back(std::move(info));
    rig->devices_.push_back(std::move(device));
  }
  return rig;
}

LiveRig::~LiveRig() { Stop(); }

k4a::k4a_device_configuration_t LiveRig::Configuration(const RigDevicePlan& plan) const {
  k4a::k4a_device_configuration_t c{};
  c.color_format = k4a::K4A_IMAGE_FORMAT_COLOR_MJPG;
  c.color_resolution = ToK4aColorResolution(options_.color_resolution);
  c.depth_mode = ToK4aDepthMode(options_.depth_mode);
  c.camera_fps = options_.fps == 5    ? k4a::K4A_FRAMES_PER_SECOND_5
                 : options_.fps == 15 ? k4a::K4A_FRAMES_PER_SECOND_15
                                      : k4a::K4A_FRAMES_PER_SECOND_30;
  c.synchronized_images_only = options_.color_resolution != ColorResolution::kOff;
  c.depth_delay_off_color_usec = static_cast<std::int32_t>(plan.depth_delay_off_color_us);
  c.wired_sync_mode = plan.role == DeviceRole::kMaster        ? k4a::K4A_WIRED_SYNC_MODE_MASTER
                      : plan.role == DeviceRole::kSubordinate ? k4a::K4A_WIRED_SYNC_MODE_SUBORDINATE
                                                              : k4a::K4A_WIRED_SYNC_MODE_STANDALONE;
  c.subordinate_delay_off_master_usec = static_cast<std::uint32_t>(plan.subordinate_delay_off_master_us);
  c.disable_streaming_indicator = false;
  return c;
}

Status LiveRig::Prepare(Device& device) {
  const K4aApi& api = k4a_->api();
  const std::string name = DeviceName(device.index, device.plan.serial);
  const int exposure = options_.color_exposure_us > 0 ? options_.color_exposure_us
                                                      : DefaultColorExposureUs(options_.powerline_hz);
  if (api.device_set_color_control(device.handle,
                                   k4a::K4A_COLOR_CONTROL_POWERLINE_FREQUENCY,
                                   k4a::K4A_COLOR_CONTROL_MODE_MANUAL,
                                   options_.powerline_hz == 50 ? 1 : 2) != k4a::K4A_RESULT_SUCCEEDED) {
    return FailedPreconditionError(name + ": k4a_device_set_color_control rejected the powerline frequency " +
                                   std::to_string(options_.powerline_hz) + " Hz");
  }
  if (api.device_set_color_control(device.handle,
                                   k4a::K4A_COLOR_CONTROL_EXPOSURE_TIME_ABSOLUTE,
                                   k4a::K4A_COLOR_CONTROL_MODE_MANUAL,
                                   exposure) != k4a::K4A_RESULT_SUCCEEDED) {
    return FailedPreconditionError(name + ": k4a_device_set_color_control rejected the manual exposure of " +
                                   std::to_string(exposure) + " µs");
  }
  return Status::Ok();
}

Status LiveRig::StartCameras(Device& device) {
  const K4aApi& api = k4a_->api();
  const k4a::k4a_device_configuration_t& c = device.config;
  if (api.device_start_cameras(device.handle, &c) != k4a::K4A_RESULT_SUCCEEDED) {
    return FailedPreconditionError(
        DeviceName(device.index, device.plan.serial) + ": k4a_device_start_cameras rejected " +
        std::string(DeviceRoleName(device.plan.role)) + " with depth " +
        std::string(DepthModeName(options_.depth_mode)) + ", colour " +
        std::string(ColorResolutionName(options_.color_resolution)) + ", " + std::to_string(options_.fps) +
        " fps, depth_delay_off_color_usec " + std::to_string(c.depth_delay_off_color_usec) +
        ", subordinate_delay_off_master_usec " + std::to_string(c.subordinate_delay_off_master_usec) + " (" +
        RejectionHint(device.plan.role, options_) + ")");
  }
  device.cameras = true;
  return Status::Ok();
}

Status LiveRig::ApplyChainPlan(const std::vector<RigDevicePlan>& chain) {
  std::lock_guard<std::mutex> lock(lifecycle_mutex_);
  if (!options_.chain_part) return FailedPreconditionError("ApplyChainPlan: the rig is not part of a chain");
  if (started_ || stopped_) return FailedPreconditionError("ApplyChainPlan: the rig already started");
  std::vector<const RigDevicePlan*> planned(devices_.size(), nullptr);
  for (std::size_t s = 0; s < devices_.size(); ++s) {
    const Device& device = *devices_[s];
    for (const RigDevicePlan& p : chain) {
      if (p.serial == device.plan.serial) planned[s] = &p;
    }
    const std::string name = DeviceName(device.index, device.plan.serial);
    if (planned[s] == nullptr) return FailedPreconditionError(name + " is not in the server's chain plan");
    if (planned[s]->role != device.plan.role) {
      return FailedPreconditionError(name + ": the server planned it as " +
                                     std::string(DeviceRoleName(planned[s]->role)) + ", its cables make it " +
                                     std::string(DeviceRoleName(device.plan.role)));
    }
  }
  for (std::size_t s = 0; s < devices_.size(); ++s) {
    Device& device = *devices_[s];
    device.plan.depth_delay_off_color_us = planned[s]->depth_delay_off_color_us;
    device.plan.subordinate_delay_off_master_us = planned[s]->subordinate_delay_off_master_us;
    device.config = Configuration(device.plan);
    plan_[s] = device.plan;
    infos_[s].depth_delay_off_color_us = device.plan.depth_delay_off_color_us;
    infos_[s].subordinate_delay_off_master_us = device.plan.subordinate_delay_off_master_us;
  }
  return Status::Ok();
}

Status LiveRig::Start() {
  std::lock_guard<std::mutex> lock(lifecycle_mutex_);
  if (started_ || stopped_) return FailedPreconditionError("LiveRig::Start: already started (or stopped)");
  started_ = true;
  const K4aApi& api = k4a_->api();
  const K4abtApi& bt = k4abt_->api();
  const auto fail = [&](Status status) {
    Post(-1, RigEventKind::kError, status.message());
    StopLocked();
    return status;
  };
  for (const std::unique_ptr<Device>& device : devices_) {
    const k4a::k4abt_tracker_configuration_t config = TrackerConfiguration(options_.sensor_orientation,
                                                                           options_.processing_mode,
                                                                           options_.model,
                                                                           options_.gpu_device_id,
                                                                           options_.model_path);
    if (bt.tracker_create(&device->calibration, config, &device->tracker) != k4a::K4A_RESULT_SUCCEEDED) {
      device->tracker = nullptr;
      return fail(FailedPreconditionError(DeviceName(device->index, device->plan.serial) +
                                          ": k4abt_tracker_create failed " +
                                          TrackerCreateHint(config, options_.processing_mode)));
    }
    if (Status status = Prepare(*device); !status.ok()) return fail(status);
    if (record_ != nullptr) {
      if (Status status = OpenRecording(*device); !status.ok()) return fail(status);
    }
  }
  // Every subordinate first, then the master (Microsoft's rule: otherwise their timestamps do not align).
  for (const std::unique_ptr<Device>& device : devices_) {
    if (device->plan.role != DeviceRole::kSubordinate) continue;
    if (Status status = StartCameras(*device); !status.ok()) return fail(status);
  }
  std::int64_t master_start_us = HostNowUs();
  for (const std::unique_ptr<Device>& device : devices_) {
    if (device->plan.role == DeviceRole::kSubordinate) continue;
    master_start_us = HostNowUs();
    if (Status status = StartCameras(*device); !status.ok()) return fail(status);
  }
  for (const std::unique_ptr<Device>& device : devices_) {
    if (options_.imu) {
      if (api.device_start_imu(device->handle) != k4a::K4A_RESULT_SUCCEEDED) {
        return fail(
            InternalError(DeviceName(device->index, device->plan.serial) + ": k4a_device_start_imu failed"));
      }
      device->imu = true;
    }
    {
      std::lock_guard<std::mutex> health_lock(device->health_mutex);
      device->health.connected = true;
      device->last_result_host_us = master_start_us;
    }
    Post(device->index,
         RigEventKind::kStarted,
         DeviceName(device->index, device->plan.serial) + " started as " +
             std::string(DeviceRoleName(device->plan.role)) + " (depth delay " +
             std::to_string(device->plan.depth_delay_off_color_us) + " µs, subordinate delay " +
             std::to_string(device->plan.subordinate_delay_off_master_us) + " µs)");
  }
  for (const std::unique_ptr<Device>& device : devices_) {
    Device* d = device.get();
    d->capture_thread = std::thread([this, d] { CaptureLoop(*d); });
    d->tracker_thread = std::thread([this, d] { TrackerLoop(*d); });
    if (options_.imu) d->imu_thread = std::thread([this, d] { ImuLoop(*d); });
  }
  // A subordinate whose sync cable carries no signal starts but never delivers. Part of a chain without its
  // master here: the master starts on another PC after this one has started (the server's barrier), so there
  // is nothing to wait for here; the server sees a silent device in its health and its sets.
  bool master_here = false;
  for (const std::unique_ptr<Device>& device : devices_)
    master_here |= device->plan.role != DeviceRole::kSubordinate;
  const std::int64_t deadline_us =
      master_start_us + static_cast<std::int64_t>(options_.no_sync_timeout_s * 1e6);
  for (;;) {
    const Device* silent = nullptr;
    for (const std::unique_ptr<Device>& device : devices_) {
      if (device->plan.role == DeviceRole::kSubordinate && !device->got_capture.load()) silent = device.get();
    }
    if (silent == nullptr || (!master_here && options_.chain_part)) break;
    if (HostNowUs() >= deadline_us) {
      return fail(UnavailableError(DeviceName(silent->index, silent->plan.serial) +
                                   " is a subordinate and got no capture " +
                                   SecondsText(options_.no_sync_timeout_s) +
                                   " s after the master started: no sync signal on its sync-in cable "
                                   "(check the cable from the previous device's sync-out into its sync-in "
                                   "jack, and that the master runs)"));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  start_succeeded_ = true;
  return Status::Ok();
}

bool LiveRig::SleepUnlessStopped(double seconds) {
  std::unique_lock<std::mutex> lock(stop_mutex_);
  return !stop_cv_.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return stop_.load(); });
}

void LiveRig::Post(int device_index, RigEventKind kind, std::string text, std::int64_t count) {
  RigEvent event;
  event.host_timestamp_us = HostNowUs();
  event.device_index = device_index;
  event.kind = kind;
  event.count = count;
  event.text = std::move(text);
  events_->Push(std::move(event));
}

std::optional<k4a::k4a_device_t> LiveRig::Reopen(const std::string& serial) {
  // One search at a time: two lost devices' threads would otherwise open each other's device while looking.
  std::lock_guard<std::mutex> lock(reopen_mutex_);
  const K4aApi& api = k4a_->api();
  const std::uint32_t count = api.device_get_installed_count();
  for (std::uint32_t index = 0; index < count; ++index) {
    k4a::k4a_device_t handle = nullptr;
    if (api.device_open(index, &handle) != k4a::K4A_RESULT_SUCCEEDED || handle == nullptr) continue;
    StatusOr<std::string> found = ReadDeviceSerial(api, handle, index);
    if (found.ok() && *found == serial) return handle;
    api.device_close(handle);
  }
  return std::nullopt;
}

void LiveRig::CaptureLoop(Device& device) {
  const K4aApi& api = k4a_->api();
  const K4abtApi& bt = k4abt_->api();
  const std::string name = DeviceName(device.index, device.plan.serial);
  const std::int64_t lost_after_us = static_cast<std::int64_t>(options_.lost_after_s * 1e6);
  std::int64_t sequence = 0, last_capture_us = HostNowUs(), drops_unposted = 0,
               drops_posted_at_us = HostNowUs();
  bool connected = true, delivering = false, rejoin_pending = false;
  while (!stop_.load()) {
    if (!connected) {
      if (!SleepUnlessStopped(options_.reopen_interval_s)) break;
      std::optional<k4a::k4a_device_t> handle = Reopen(device.plan.serial);
      if (!handle) continue;
      std::unique_lock<std::shared_mutex> lock(device.handle_mutex);
      device.handle = *handle;
      if (!Prepare(device).ok()) {
        api.device_close(device.handle);
        device.handle = nullptr;
        continue;
      }
      if (record_ != nullptr) {
        if (Status status = OpenRecording(device); !status.ok()) {
          Post(device.index,
               RigEventKind::kError,
               name + ": its raw recording does not continue after the reopen: " + status.message());
        }
      }
      if (!StartCameras(device).ok()) {
        CloseRecording(device, false);
        api.device_close(device.handle);
        device.handle = nullptr;
        continue;
      }
      if (options_.imu) device.imu = api.device_start_imu(device.handle) == k4a::K4A_RESULT_SUCCEEDED;
      device.imu_paused = false;
      connected = true;
      rejoin_pending = true;
      delivering = false;
      last_capture_us = HostNowUs();
      continue;
    }
    k4a::k4a_capture_t capture = nullptr;
    k4a::k4a_wait_result_t result;
    {
      std::shared_lock<std::shared_mutex> lock(device.handle_mutex);
      result = api.device_get_capture(device.handle, &capture, 100);
    }
    const std::int64_t now = HostNowUs();
    if (result == k4a::K4A_WAIT_RESULT_SUCCEEDED) {
      std::uint64_t timestamp_us = 0;
      if (k4a::k4a_image_t depth = api.capture_get_depth_image(capture)) {
        timestamp_us = api.image_get_device_timestamp_usec(depth);
        api.image_release(depth);
      }
      if (record_ != nullptr) WriteCapture(device, capture);
      last_capture_us = now;
      delivering = true;
      device.got_capture = true;
      if (rejoin_pending) {
        rejoin_pending = false;
        {
          std::lock_guard<std::mutex> lock(device.health_mutex);
          device.health.connected = true;
        }
        Post(device.index,
             RigEventKind::kRejoined,
             name + " rejoined as " + std::string(DeviceRoleName(device.plan.role)) +
                 ": its clock alignment must be re-estimated (a restarted device's timestamps may have "
                 "jumped)");
      }
      {
        std::lock_guard<std::mutex> lock(device.pending_mutex);
        device.pending.push_back({timestamp_us, sequence, now});
      }
      ++sequence;
      if (bt.tracker_enqueue_capture(device.tracker, capture, 0) != k4a::K4A_WAIT_RESULT_SUCCEEDED) {
        {
          std::lock_guard<std::mutex> lock(device.pending_mutex);
          if (!device.pending.empty()) device.pending.pop_back();
        }
        std::lock_guard<std::mutex> lock(device.health_mutex);
        ++device.health.tracker_dropped;
        ++drops_unposted;
      }
      api.capture_release(capture);
    } else if (result == k4a::K4A_WAIT_RESULT_FAILED ||
               (delivering && now - last_capture_us > lost_after_us) ||
               (rejoin_pending && now - last_capture_us > lost_after_us)) {
      if (!rejoin_pending) {
        Post(device.index,
             RigEventKind::kLost,
             name + " lost (" +
                 (result == k4a::K4A_WAIT_RESULT_FAILED
                      ? std::string("k4a_device_get_capture failed: unplugged?")
                      : "no capture for " + SecondsText(options_.lost_after_s) + " s") +
                 "): the others keep running; reopening it by serial every " +
                 SecondsText(options_.reopen_interval_s) + " s");
      }
      {
        std::lock_guard<std::mutex> lock(device.health_mutex);
        device.health.connected = false;
      }
      device.imu_paused = true;
      if (record_ != nullptr) {
        std::lock_guard<std::mutex> record_lock(device.record_mutex);
        if (device.record != nullptr) {
          const std::string path = device.record_path;
          const std::int64_t captures = device.record_captures;
          CloseRecordingLocked(device, true);
          Post(device.index,
               RigEventKind::kWarning,
               name + ": its raw recording " + path + " closed at the loss (" + std::to_string(captures) +
                   " captures); it continues in " + device.plan.serial + ".part" +
                   std::to_string(device.record_part + 1) + ".mkv if the device rejoins");
        }
      }
      std::unique_lock<std::shared_mutex> lock(device.handle_mutex);
      if (device.imu) api.device_stop_imu(device.handle);
      if (device.cameras) api.device_stop_cameras(device.handle);
      api.device_close(device.handle);
      device.handle = nullptr;
      device.cameras = device.imu = false;
      connected = false;
      rejoin_pending = true;  // the next capture after a reopen is the rejoin
    }
    if (drops_unposted > 0 && now - drops_posted_at_us >= 1000000) {
      Post(device.index,
           RigEventKind::kDrop,
           name + ": " + std::to_string(drops_unposted) +
               " captures dropped because its body tracker's queue was full (the tracker is slower than the "
               "camera)",
           drops_unposted);
      drops_unposted = 0;
      drops_posted_at_us = now;
    }
  }
  if (drops_unposted > 0) {
    Post(device.index,
         RigEventKind::kDrop,
         name + ": " + std::to_string(drops_unposted) +
             " captures dropped because its body tracker's queue was full",
         drops_unposted);
  }
}

void LiveRig::TrackerLoop(Device& device) {
  const K4abtApi& bt = k4abt_->api();
  const std::string name = DeviceName(device.index, device.plan.serial);
  const std::int64_t stall_us = static_cast<std::int64_t>(options_.tracker_stall_s * 1e6);
  for (;;) {
    k4a::k4abt_frame_t result = nullptr;
    const k4a::k4a_wait_result_t wait = bt.tracker_pop_result(device.tracker, &result, 50);
    const std::int64_t now = HostNowUs();
    if (wait == k4a::K4A_WAIT_RESULT_FAILED) break;  // shut down and empty
    if (wait == k4a::K4A_WAIT_RESULT_TIMEOUT) {
      if (stop_.load()) break;
      bool waiting;
      {
        std::lock_guard<std::mutex> lock(device.pending_mutex);
        waiting = !device.pending.empty();
      }
      std::int64_t dropped = 0;
      bool warn = false;
      {
        std::lock_guard<std::mutex> lock(device.health_mutex);
        if (waiting && !device.stall_warned && now - device.last_result_host_us > stall_us) {
          device.stall_warned = warn = true;
          dropped = device.health.tracker_dropped;
        }
      }
      if (warn) {
        Post(device.index,
             RigEventKind::kWarning,
             name + ": its body tracker returned no result for " + SecondsText(options_.tracker_stall_s) +
                 " s although captures wait (stalled GPU?); captures are dropped meanwhile (" +
                 std::to_string(dropped) + " so far)");
      }
      continue;
    }
    LiveBodyFrame live;
    live.frame.device_index = device.index;
    const std::uint64_t timestamp_us = bt.frame_get_device_timestamp_usec(result);
    live.frame.device_timestamp = std::chrono::microseconds(static_cast<std::int64_t>(timestamp_us));
    live.frame.bodies = BodiesOfResult(bt, result);
    bt.frame_release(result);
    live.host_timestamp_us = now;
    {
      std::lock_guard<std::mutex> lock(device.pending_mutex);
      while (!device.pending.empty() && device.pending.front().device_timestamp_us != timestamp_us) {
        device.pending.pop_front();  // a capture the tracker did not return
      }
      if (!device.pending.empty()) {
        live.sequence = device.pending.front().sequence;
        live.tracker_latency_us = now - device.pending.front().received_host_us;
        device.pending.pop_front();
      }
    }
    bool recovered = false;
    {
      std::lock_guard<std::mutex> lock(device.health_mutex);
      DeviceHealth& health = device.health;
      ++health.frames;
      const double latency_ms = static_cast<double>(live.tracker_latency_us) * 1e-3;
      health.tracker_latency_ms =
          health.frames == 1 ? latency_ms : 0.9 * health.tracker_latency_ms + 0.1 * latency_ms;
      device.result_times_us.push_back(now);
      while (!device.result_times_us.empty() && device.result_times_us.front() < now - 1000000) {
        device.result_times_us.pop_front();
      }
      health.fps = static_cast<double>(device.result_times_us.size());
      device.last_result_host_us = now;
      recovered = device.stall_warned;
      device.stall_warned = false;
    }
    if (recovered) Post(device.index, RigEventKind::kWarning, name + ": its body tracker delivers again");
    frames_->Push(std::move(live));
    std::lock_guard<std::mutex> lock(queue_drops_mutex_);
    const std::int64_t dropped = frames_->dropped();
    if (dropped > queue_drops_posted_ && now - queue_drops_posted_at_us_ >= 1000000) {
      Post(-1,
           RigEventKind::kDrop,
           std::to_string(dropped - queue_drops_posted_) +
               " body frames dropped from the full frames queue (its reader is slower than the rig)",
           dropped - queue_drops_posted_);
      queue_drops_posted_ = dropped;
      queue_drops_posted_at_us_ = now;
    }
  }
}

void LiveRig::ImuLoop(Device& device) {
  const K4aApi& api = k4a_->api();
  while (!stop_.load()) {
    if (device.imu_paused.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      continue;
    }
    k4a::k4a_imu_sample_t sample{};
    k4a::k4a_wait_result_t result;
    {
      std::shared_lock<std::shared_mutex> lock(device.handle_mutex);
      if (device.handle == nullptr || !device.imu) {
        result = k4a::K4A_WAIT_RESULT_FAILED;
      } else {
        result = api.device_get_imu_sample(device.handle, &sample, 20);
      }
    }
    if (result == k4a::K4A_WAIT_RESULT_SUCCEEDED) {
      LiveImuSample live;
      live.device_index = device.index;
      live.acc_timestamp_us = static_cast<std::int64_t>(sample.acc_timestamp_usec);
      live.acc_mps2 = {sample.acc_sample.xyz.x, sample.acc_sample.xyz.y, sample.acc_sample.xyz.z};
      live.gyro_timestamp_us = static_cast<std::int64_t>(sample.gyro_timestamp_usec);
      live.gyro_radps = {sample.gyro_sample.xyz.x, sample.gyro_sample.xyz.y, sample.gyro_sample.xyz.z};
      live.temperature_c = sample.temperature;
      imu_->Push(std::move(live));
      if (record_ != nullptr) WriteImuSample(device, sample);
    } else if (result == k4a::K4A_WAIT_RESULT_FAILED) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the capture thread handles a lost device
    }
  }
}

Status LiveRig::OpenRecording(Device& device) {
  namespace fs = std::filesystem;
  const K4aRecordApi& api = record_->api();
  const std::string name = DeviceName(device.index, device.plan.serial);
  std::lock_guard<std::mutex> lock(device.record_mutex);
  const int part = device.record_part + 1;
  const std::string file =
      device.plan.serial + (part == 1 ? std::string() : ".part" + std::to_string(part)) + ".mkv";
  const fs::path path = fs::path(options_.record_raw_dir) / file;
  const fs::path temp = fs::path(options_.record_raw_dir) / ("." + file + ".partial");
  std::error_code error;
  if (fs::exists(path, error)) {
    return FailedPreconditionError(path.string() + ": exists; a raw recording is never overwritten");
  }
  k4a::k4a_record_t record = nullptr;
  const auto failed = [&](const std::string& call) {
    if (record != nullptr) api.record_close(record);
    fs::remove(temp, error);
    return InternalError(name + ": " + call + " failed for its raw recording " + path.string() + " (" +
                         record_->path() + ")");
  };
  if (api.record_create(temp.c_str(), device.handle, device.config, &record) != k4a::K4A_RESULT_SUCCEEDED ||
      record == nullptr) {
    record = nullptr;
    return failed("k4a_record_create");
  }
  if (options_.imu && api.record_add_imu_track(record) != k4a::K4A_RESULT_SUCCEEDED)
    return failed("k4a_record_add_imu_track");
  if (api.record_write_header(record) != k4a::K4A_RESULT_SUCCEEDED) return failed("k4a_record_write_header");
  device.record = record;
  device.record_part = part;
  device.record_temp = temp.string();
  device.record_path = path.string();
  device.record_captures = 0;
  return Status::Ok();
}

void LiveRig::WriteCapture(Device& device, k4a::k4a_capture_t capture) {
  std::lock_guard<std::mutex> lock(device.record_mutex);
  if (device.record == nullptr) return;
  if (record_->api().record_write_capture(device.record, capture) == k4a::K4A_RESULT_SUCCEEDED) {
    ++device.record_captures;
    return;
  }
  const std::string path = device.record_path;
  const std::int64_t captures = device.record_captures;
  CloseRecordingLocked(device, captures > 0);  // a file without a capture holds nothing: not kept
  Post(device.index,
       RigEventKind::kError,
       DeviceName(device.index, device.plan.serial) +
           ": k4a_record_write_capture failed: its raw recording " + path + " ends after " +
           std::to_string(captures) + " captures (disk full?); the capture goes on");
}

void LiveRig::WriteImuSample(Device& device, const k4a::k4a_imu_sample_t& sample) {
  std::lock_guard<std::mutex> lock(device.record_mutex);
  if (device.record == nullptr) return;
  if (record_->api().record_write_imu_sample(device.record, sample) == k4a::K4A_RESULT_SUCCEEDED) return;
  const std::string path = device.record_path;
  CloseRecordingLocked(device, true);
  Post(device.index,
       RigEventKind::kError,
       DeviceName(device.index, device.plan.serial) +
           ": k4a_record_write_imu_sample failed: its raw recording " + path +
           " ends here; the capture goes on");
}

void LiveRig::CloseRecording(Device& device, bool keep) {
  std::lock_guard<std::mutex> lock(device.record_mutex);
  CloseRecordingLocked(device, keep);
}

void LiveRig::CloseRecordingLocked(Device& device, bool keep) {
  if (device.record == nullptr) return;
  const K4aRecordApi& api = record_->api();
  const bool flushed = api.record_flush(device.record) == k4a::K4A_RESULT_SUCCEEDED;
  api.record_close(device.record);
  device.record = nullptr;
  std::error_code error;
  if (!keep) {
    std::filesystem::remove(device.record_temp, error);
    --device.record_part;  // its name is free again
    return;
  }
  std::filesystem::rename(device.record_temp, device.record_path, error);
  if (error) {
    Post(device.index,
         RigEventKind::kError,
         DeviceName(device.index, device.plan.serial) + ": its raw recording cannot be renamed from " +
             device.record_temp + " to " + device.record_path + ": " + error.message());
    return;
  }
  if (!flushed) {
    Post(device.index,
         RigEventKind::kWarning,
         DeviceName(device.index, device.plan.serial) + ": k4a_record_flush failed before closing " +
             device.record_path);
  }
  std::lock_guard<std::mutex> raw_lock(raw_mutex_);
  raw_recordings_.push_back({device.index, device.record_path, device.record_captures});
}

std::vector<LiveRig::RawRecording> LiveRig::raw_recordings() const {
  std::lock_guard<std::mutex> lock(raw_mutex_);
  return raw_recordings_;
}

std::vector<LiveRig::DeviceHealth> LiveRig::health() const {
  std::vector<DeviceHealth> health;
  const std::int64_t now = HostNowUs();
  for (const std::unique_ptr<Device>& device : devices_) {
    std::lock_guard<std::mutex> lock(device->health_mutex);
    DeviceHealth h = device->health;
    h.fps = static_cast<double>(std::count_if(device->result_times_us.begin(),
                                              device->result_times_us.end(),
                                              [&](std::int64_t t) { return t >= now - 1000000; }));
    health.push_back(h);
  }
  return health;
}

void LiveRig::Stop() {
  std::lock_guard<std::mutex> lock(lifecycle_mutex_);
  StopLocked();
}

void LiveRig::StopLocked() {
  if (stopped_) return;
  stopped_ = true;
  {
    std::lock_guard<std::mutex> lock(stop_mutex_);
    stop_ = true;
  }
  stop_cv_.notify_all();
  const K4aApi& api = k4a_->api();
  const K4abtApi& bt = k4abt_->api();
  for (const std::unique_ptr<Device>& device : devices_) {
    if (device->capture_thread.joinable()) device->capture_thread.join();
    if (device->imu_thread.joinable()) device->imu_thread.join();
  }
  for (const std::unique_ptr<Device>& device : devices_) CloseRecording(*device, start_succeeded_);
  for (const std::unique_ptr<Device>& device : devices_) {
    if (device->handle != nullptr) {
      if (device->imu) api.device_stop_imu(device->handle);
      if (device->cameras) api.device_stop_cameras(device->handle);
      device->imu = device->cameras = false;
    }
    if (device->tracker != nullptr) bt.tracker_shutdown(device->tracker);
  }
  for (const std::unique_ptr<Device>& device : devices_) {
    if (device->tracker_thread.joinable()) device->tracker_thread.join();
    if (device->tracker != nullptr) bt.tracker_destroy(device->tracker);
    device->tracker = nullptr;
    if (device->handle != nullptr) api.device_close(device->handle);
    device->handle = nullptr;
    std::lock_guard<std::mutex> health_lock(device->health_mutex);
    device->health.connected = false;
  }
  if (events_ != nullptr) {
    Post(-1, RigEventKind::kStopped, "the rig stopped");
    events_->Close();
  }
  if (frames_ != nullptr) frames_->Close();
  if (imu_ != nullptr) imu_->Close();
}

}  // namespace kinmocap
