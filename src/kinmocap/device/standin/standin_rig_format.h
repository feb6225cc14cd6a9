// File: standin_rig_format.h
// -----------------------------------------------------------------------------
// The rig script of kinmocap's stand-in SDK libraries (device/standin: the
// stand-in libk4a.so.1.4 and libk4abt.so.1.1), header-only and standard C++ only,
// because the stand-ins are shared libraries that must not link kinmocap's static
// (non-PIC) libraries. kinmocap writes the file (device/standin_rig.h
// WriteStandinRig), the stand-in libk4a reads it from $KINMOCAP_K4A_STANDIN_RIG.
//
// File format (every integer and float little-endian; f64 = IEEE-754 double, f32 = float):
//   magic "KMSR" (4 bytes), u32 version = 1, u32 device_count (0..9), then per device:
//     u32 n + n bytes  serial (UTF-8)
//     u8 sync_in, u8 sync_out, u8 no_sync_signal, u8 reserved (0)
//     u32[3] firmware colour, u32[3] depth, u32[3] audio (major, minor, iteration)
//     u32 n + n bytes  raw factory calibration JSON (what k4a_device_get_raw_calibration returns, without
//     NUL) f64 imu_rate_hz (0: no IMU samples) f64 unplug_at_s, f64 replug_at_s (NaN: never), i64
//     replug_clock_jump_us f64 tracker_stall_at_s (NaN: never), f64 tracker_stall_s, f64 tracker_latency_ms
//     u32 n + n × i64  dropped capture indices
//     u32 frame_count, then per frame: i64 device_timestamp_us, u32 body_count, then per body:
//       u32 id, 32 joints × (f32 position_mm[3], f32 orientation wxyz[4], u32 confidence 0..3)
// A reader checks every length against what is left of the file, the magic, the version and the limits
// below, and reports the first problem as one line with its byte offset.
//
// Example:
//   StandinRigScript rig;  rig.devices.push_back({.serial = "SIM000000000", .sync_out = true});
//   std::string bytes = EncodeStandinRig(rig);
//   StandinRigScript back;  std::string error;
//   bool ok = DecodeStandinRig(bytes, &back, &error);
#pragma once

#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

namespace kinmocap::standin {

static_assert(std::endian::native == std::endian::little,
              "the stand-in rig format is read in place: little-endian");

inline constexpr char kRigMagic[4] = {'K', 'M', 'S', 'R'};
inline constexpr std::uint32_t kRigVersion = 1;
inline constexpr std::uint32_t kRigMaxDevices = 9;
inline constexpr std::uint32_t kRigJoints = 32;
inline constexpr std::uint32_t kRigMaxBodies = 16;

// Plain layouts, shared by both stand-ins (the tracker gets a capture's bodies from the stand-in libk4a as an
// array of StandinBody, kinmocap_standin_capture_script).
struct StandinJoint {
  float position_mm[3];
  float orientation_wxyz[4];
  std::uint32_t confidence;
};
struct StandinBody {
  std::uint32_t id;
  StandinJoint joints[kRigJoints];
};
struct StandinFrame {
  std::int64_t device_timestamp_us = 0;
  std::vector<StandinBody> bodies;
};
struct StandinDeviceScript {
  std::string serial;
  bool sync_in = false, sync_out = false, no_sync_signal = false;
  std::uint32_t firmware_color[3] = {1, 6, 110}, firmware_depth[3] = {1, 6, 79},
                firmware_audio[3] = {1, 6, 14};
  std::string calibration_json;
  double imu_rate_hz = 1600.0;
  double unplug_at_s = std::numeric_limits<double>::quiet_NaN();
  double replug_at_s = std::numeric_limits<double>::quiet_NaN();
  std::int64_t replug_clock_jump_us = 0;
  double tracker_stall_at_s = std::numeric_limits<double>::quiet_NaN();
  double tracker_stall_s = 0.0;
  double tracker_latency_ms = 15.0;
  std::vector<std::int64_t> dropped_capture_indices;
  std::vector<StandinFrame> frames;
};
struct StandinRigScript {
  std::vector<StandinDeviceScript> devices;
};

namespace format_detail {

template <typename T>
void Put(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out->append(bytes, sizeof(T));
}
inline void PutText(std::string* out, const std::string& text) {
  Put<std::uint32_t>(out, static_cast<std::uint32_t>(text.size()));
  out->append(text);
}

class Reader {
 public:
  explicit Reader(const std::string& bytes) : bytes_(bytes) {}
  template <typename T>
  bool Get(T* value, const char* what) {
    if (bytes_.size() - offset_ < sizeof(T)) return Fail(what, "the file ends");
    std::memcpy(value, bytes_.data() + offset_, sizeof(T));
    offset_ += sizeof(T);
    return true;
  }
  bool GetText(std::string* text, const char* what) {
    std::uint32_t size = 0;
    if (!Get(&size, what)) return false;
    if (bytes_.size() - offset_ < size) return Fail(what, "its length runs past the end of the file");
    text->assign(bytes_.data() + offset_, size);
    offset_ += size;
    return true;
  }
  // A count of items of at least item_bytes each: at most what the rest of the file can hold.
  bool GetCount(std::uint32_t* count, std::size_t item_bytes, const char* what) {
    if (!Get(count, what)) return false;
    if (item_bytes > 0 && *count > (bytes_.size() - offset_) / item_bytes) {
      return Fail(what, "the count is larger than the rest of the file");
    }
    return true;
  }
  bool Fail(const char* what, const std::string& why) {
    if (error_.empty()) error_ = std::string(what) + " at byte " + std::to_string(offset_) + ": " + why;
    return false;
  }
  bool at_end() const { return offset_ == bytes_.size(); }
  const std::string& error() const { return error_; }

 private:
  const std::string& bytes_;
  std::size_t offset_ = 0;
  std::string error_;
};

}  // namespace format_detail

inline std::string EncodeStandinRig(const StandinRigScript& rig) {
  using format_detail::Put;
  using format_detail::PutText;
  std::string out(kRigMagic, 4);
  Put<std::uint32_t>(&out, kRigVersion);
  Put<std::uint32_t>(&out, static_cast<std::uint32_t>(rig.devices.size()));
  for (const StandinDeviceScript& d : rig.devices) {
    PutText(&out, d.serial);
    Put<std::uint8_t>(&out, d.sync_in ? 1 : 0);
    Put<std::uint8_t>(&out, d.sync_out ? 1 : 0);
    Put<std::uint8_t>(&out, d.no_sync_signal ? 1 : 0);
    Put<std::uint8_t>(&out, 0);
    for (std::uint32_t v : d.firmware_color) Put(&out, v);
    for (std::uint32_t v : d.firmware_depth) Put(&out, v);
    for (std::uint32_t v : d.firmware_audio) Put(&out, v);
    PutText(&out, d.calibration_json);
    Put(&out, d.imu_rate_hz);
    Put(&out, d.unplug_at_s);
    Put(&out, d.replug_at_s);
    Put(&out, d.replug_clock_jump_us);
    Put(&out, d.tracker_stall_at_s);
    Put(&out, d.tracker_stall_s);
    Put(&out, d.tracker_latency_ms);
    Put<std::uint32_t>(&out, static_cast<std::uint32_t>(d.dropped_capture_indices.size()));
    for (std::int64_t index : d.dropped_capture_indices) Put(&out, index);
    Put<std::uint32_t>(&out, static_cast<std::uint32_t>(d.frames.size()));
    for (const StandinFrame& frame : d.frames) {
      Put(&out, frame.device_timestamp_us);
      Put<std::uint32_t>(&out, static_cast<std::uint32_t>(frame.bodies.size()));
      for (const StandinBody& body : frame.bodies) {
        Put(&out, body.id);
        for (const StandinJoint& joint : body.joints) {
          for (float v : joint.position_mm) Put(&out, v);
          for (float v : joint.orientation_wxyz) Put(&out, v);
          Put(&out, joint.confidence);
        }
      }
    }
  }
  return out;
}

// False with *error set (one line, with the byte offset) on any problem; *rig is then unspecified.
inline bool DecodeStandinRig(const std::string& bytes, StandinRigScript* rig, std::string* error) {
  format_detail::Reader in(bytes);
  const auto fail = [&](bool) {
    *error = in.error();
    return false;
  };
  char magic[4];
  for (char& c : magic) {
    if (!in.Get(&c, "magic")) return fail(false);
  }
  if (std::memcmp(magic, kRigMagic, 4) != 0)
    return fail(in.Fail("magic", "not a stand-in rig script (KMSR)"));
  std::uint32_t version = 0, device_count = 0;
  if (!in.Get(&version, "version")) return fail(false);
  if (version != kRigVersion)
    return fail(in.Fail("version", "version " + std::to_string(version) + ", expected 1"));
  if (!in.GetCount(&device_count, 1, "device_count")) return fail(false);
  if (device_count > kRigMaxDevices) return fail(in.Fail("device_count", "more than 9 devices"));
  rig->devices.assign(device_count, {});
  for (StandinDeviceScript& d : rig->devices) {
    std::uint8_t flags[4];
    if (!in.GetText(&d.serial, "serial")) return fail(false);
    for (std::uint8_t& flag : flags) {
      if (!in.Get(&flag, "sync flags")) return fail(false);
    }
    d.sync_in = flags[0] != 0;
    d.sync_out = flags[1] != 0;
    d.no_sync_signal = flags[2] != 0;
    for (std::uint32_t& v : d.firmware_color) {
      if (!in.Get(&v, "firmware")) return fail(false);
    }
    for (std::uint32_t& v : d.firmware_depth) {
      if (!in.Get(&v, "firmware")) return fail(false);
    }
    for (std::uint32_t& v : d.firmware_audio) {
      if (!in.Get(&v, "firmware")) return fail(false);
    }
    if (!in.GetText(&d.calibration_json, "calibration") || !in.Get(&d.imu_rate_hz, "imu_rate_hz") ||
        !in.Get(&d.unplug_at_s, "unplug_at_s") || !in.Get(&d.replug_at_s, "replug_at_s") ||
        !in.Get(&d.replug_clock_jump_us, "replug_clock_jump_us") ||
        !in.Get(&d.tracker_stall_at_s, "tracker_stall_at_s") ||
        !in.Get(&d.tracker_stall_s, "tracker_stall_s") ||
        !in.Get(&d.tracker_latency_ms, "tracker_latency_ms")) {
      return fail(false);
    }
    if (!(d.imu_rate_hz >= 0 && d.imu_rate_hz <= 10000) || !(d.tracker_latency_ms >= 0) ||
        !(d.tracker_stall_s >= 0)) {
      return fail(in.Fail("device", "imu_rate_hz, tracker_latency_ms or tracker_stall_s out of range"));
    }
    std::uint32_t count = 0;
    if (!in.GetCount(&count, sizeof(std::int64_t), "dropped_capture_indices")) return fail(false);
    d.dropped_capture_indices.resize(count);
    for (std::int64_t& index : d.dropped_capture_indices) {
      if (!in.Get(&index, "dropped capture index")) return fail(false);
    }
    if (!in.GetCount(&count, 12, "frame_count")) return fail(false);
    d.frames.resize(count);
    for (StandinFrame& frame : d.frames) {
      std::uint32_t bodies = 0;
      if (!in.Get(&frame.device_timestamp_us, "device_timestamp_us") ||
          !in.GetCount(&bodies, 4 + kRigJoints * 32, "body_count")) {
        return fail(false);
      }
      if (bodies > kRigMaxBodies) return fail(in.Fail("body_count", "more than 16 bodies"));
      frame.bodies.resize(bodies);
      for (StandinBody& body : frame.bodies) {
        if (!in.Get(&body.id, "body id")) return fail(false);
        for (StandinJoint& joint : body.joints) {
          for (float& v : joint.position_mm) {
            if (!in.Get(&v, "joint")) return fail(false);
          }
          for (float& v : joint.orientation_wxyz) {
            if (!in.Get(&v, "joint")) return fail(false);
          }
          if (!in.Get(&joint.confidence, "joint")) return fail(false);
          if (joint.confidence > 3) return fail(in.Fail("joint", "confidence above 3"));
        }
      }
    }
  }
  if (!in.at_end()) return fail(in.Fail("end", "bytes after the last device"));
  return true;
}

}  // namespace kinmocap::standin

namespace kinmocap::standin {

// What the stand-in libk4a tells the stand-in libk4abt about one of its captures (the stand-in-private
// function kinmocap_standin_capture_script): the device timestamp, the script's bodies for it (valid while
// the capture is), the device's tracker latency and its scripted stall on the host's steady clock (µs; begin
// == end: none).
struct StandinCaptureScript {
  std::uint64_t device_timestamp_us;
  std::uint32_t device;  // index in the script (a caller-made capture: its depth tag's device)
  std::uint32_t body_count;
  const StandinBody* bodies;
  double tracker_latency_ms;
  std::int64_t stall_begin_host_us, stall_end_host_us;
};

// The stand-in's "scene" in a depth image: the stand-in libk4a writes, into the first kDepthTagWords pixels
// of every depth image it delivers, which script device and which of its frames the image shows; the stand-in
// libk4abt reads it back from a capture made by the caller (kinmocap track: depth images read from a
// recording) to return that frame's bodies, the way a real tracker finds the person in the depth image. Words
// (16-bit depth pixels): 'K' 'M' (0x4B4D), 'S' 'T' (0x5354), device, frame & 0xFFFF, frame >> 16, and the
// XOR of the five and 0xA5A5. kinmocap's Matroska test writer puts the same tag into its depth frames.
inline constexpr int kDepthTagWords = 6;
inline void WriteDepthTag(std::uint16_t* first_row, int width, std::uint32_t device, std::uint32_t frame) {
  if (first_row == nullptr || width < kDepthTagWords) return;
  const std::uint16_t words[5] = {0x4B4D,
                                  0x5354,
                                  static_cast<std::uint16_t>(device),
                                  static_cast<std::uint16_t>(frame & 0xFFFFu),
                                  static_cast<std::uint16_t>(frame >> 16)};
  std::uint16_t check = 0xA5A5;
  for (int k = 0; k < 5; ++k) {
    first_row[k] = words[k];
    check = static_cast<std::uint16_t>(check ^ words[k]);
  }
  first_row[5] = check;
}
// True when the first row (at least kDepthTagWords pixels of `bytes`) holds a valid tag.
inline bool ReadDepthTag(const std::uint8_t* bytes,
                         std::size_t size,
                         std::uint32_t* device,
                         std::uint32_t* frame) {
  if (bytes == nullptr || size < kDepthTagWords * sizeof(std::uint16_t)) return false;
  std::uint16_t words[kDepthTagWords];
  std::memcpy(words, bytes, sizeof(words));
  std::uint16_t check = 0xA5A5;
  for (int k = 0; k < 5; ++k) check = static_cast<std::uint16_t>(check ^ words[k]);
  if (words[0] != 0x4B4D || words[1] != 0x5354 || words[5] != check) return false;
  *device = words[2];
  *frame = static_cast<std::uint32_t>(words[3]) | (static_cast<std::uint32_t>(words[4]) << 16);
  return true;
}

// Both stand-ins' clock: the host's steady clock in µs (the clock of HostNowUs, model/live_frame.h).
inline std::int64_t NowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
// The host time a k4a timeout_in_ms ends (K4A_WAIT_INFINITE and any negative value: never).
inline std::int64_t Deadline(std::int32_t timeout_in_ms) {
  return timeout_in_ms < 0 ? INT64_MAX : NowUs() + static_cast<std::int64_t>(timeout_in_ms) * 1000;
}

}  // namespace kinmocap::standin
