// A STAND-IN for the Azure Kinect Sensor SDK's libk4a.so.1.4, written by kinmocap for its tests and for
// trying the live path without hardware: NOT Microsoft's or Orbbec's library, and no camera is behind it. It
// implements the C functions of device/k4a_types.h with the documented semantics (size probes, results, one
// open handle per device, K4A_WAIT_INFINITE) and emulates a rig, in one of two ways:
//
// 1. A rig script (device/standin_rig.h, format device/standin/standin_rig_format.h) named by
//    $KINMOCAP_K4A_STANDIN_RIG: devices in script order with their jacks, firmware and raw calibration, and
//    per device the frames it delivers, IMU samples and faults. Real-time pacing: once a device in MASTER
//    mode (or, in a chain without one, a STANDALONE device) has started its cameras at host time T0, capture
//    i of every started device is delivered at T0 + (its device timestamp - the starting device's first
//    timestamp); a subordinate started before the master delivers nothing until the master starts, as in a
//    real chain. A device started later skips the captures due before its start. When its frames run out,
//    k4a_device_get_capture times out. Faults: unplugged (every call on its handles fails, get_capture
//    returns K4A_WAIT_RESULT_FAILED, it leaves the installed list; after the replug it opens again under a
//    new handle, its timestamps shifted by replug_clock_jump_us), no sync signal (a subordinate that starts
//    but never delivers), dropped captures, and the tracker's latency and stall (read by the stand-in
//    libk4abt). k4a_device_start_cameras rejects (K4A_RESULT_FAILED) what the SDK rejects: SUBORDINATE
//    without a sync-in cable, MASTER without a sync-out cable or with the colour camera off,
//    depth_delay_off_color_usec or subordinate_delay_off_master_usec beyond one frame period, a subordinate
//    delay outside SUBORDINATE mode, both cameras off, the colour camera on with a format other than MJPG,
//    BGRA32, NV12 or YUY2 (NV12 and YUY2: 720p only), 30 fps with WFOV unbinned or 3072p, and a second
//    start. IMU: after k4a_device_start_imu (cameras running), samples at the script's rate, at rest: about
//    (-9.81, 0, 0) m/s² (the stand-in's choice of gravity along the IMU's x axis for an upright device) and 0
//    rad/s, with small deterministic noise, timestamps on the device clock. k4a_device_get_calibration fills
//    the mode, the image sizes and identity extrinsics only (zero intrinsics): kinmocap reads the raw
//    calibration JSON itself.
//    Images: a device's capture has a DEPTH16 and an IR16 image of its depth mode (PASSIVE_IR: IR only),
//    their pixels made on the first k4a_image_get_buffer: depth a plane 1.5-4 m away whose first pixels hold
//    the depth tag (standin_rig_format.h: the script device and frame), IR a gradient. With the colour camera
//    on, also a colour image of the configured resolution and format (MJPG, BGRA32, NV12 or YUY2) at the
//    depth timestamp minus depth_delay_off_color_usec: not a real picture but one uniform grey image per
//    device (its grey level from the device index), made on the first k4a_image_get_buffer /
//    k4a_image_get_size and shared by all of the device's colour images of that resolution and format (MJPG:
//    one JPEG encoded with FFmpeg's libavcodec, its size the JPEG's, stride 0), so that colour costs no work
//    per frame. k4a_capture_create / k4a_image_create / k4a_capture_set_*_image make captures of the caller's
//    images (reference counted as in the SDK); for such a capture the stand-in libk4abt returns the bodies of
//    the script frame named by its depth image's tag, at its depth image's timestamp (kinmocap track).
//    k4a_calibration_get_from_raw accepts a blob with "CalibrationInformation" and fills what
//    k4a_device_get_calibration fills.
// 2. Without a script, environment variables (what `kinmocap devices` is tried with):
//      KINMOCAP_K4A_STANDIN_DEVICES   number of devices, 0..9 (default 3), serials SIM000000000,
//      SIM000000001, ... KINMOCAP_K4A_STANDIN_CABLES    "daisy" (default: device 0 sync-out only, then
//      in+out, the last sync-in
//                                     only) or "none" (no sync cables)
//      KINMOCAP_K4A_STANDIN_OLD_FIRMWARE  index of a device with older colour firmware (1.6.108) than the
//      rest
//    Such devices have no frames (get_capture times out) and no raw calibration.
// Every device reports depth 1.6.79, audio 1.6.14 (unless scripted), depth sensor 6109.7, release build,
// Microsoft signed (the figures of a real 2019 Azure Kinect DK).
//
// $KINMOCAP_K4A_STANDIN_CHAIN names a file through which stand-in processes on one host share one sync chain,
// as a rig spread over several PCs (kinmocap node) shares the chain's cables: the process whose device starts
// the chain (its MASTER) writes "<pid> <chain start, host µs> <the master's first device timestamp, µs>" into
// it (a temporary file renamed over it); a process whose chain has not started reads it while its devices
// wait, and joins that chain while the writing process is alive (so a file left by an earlier run is
// ignored). The host time is the steady clock (CLOCK_MONOTONIC), which every process of a host shares. Each
// process's script then holds only its own devices, with the device timestamps of the whole rig's simulation.
// $KINMOCAP_K4A_STANDIN_LOG names a file to which every configuration call is appended as one line: the host
// time (steady clock, µs), the function, the device's serial and every argument, and the result, e.g.
//   "123456789 k4a_device_start_cameras serial=SIM000000001 color_format=0 color_resolution=1 depth_mode=2
//    camera_fps=2 synchronized_images_only=0 depth_delay_off_color_usec=160 wired_sync_mode=2
//    subordinate_delay_off_master_usec=0 disable_streaming_indicator=0 result=SUCCEEDED"
// The stand-in libk4abt writes k4abt_tracker_create lines to the same file (kinmocap_standin_log), and the
// stand-in libk4arecord its k4a_record_* calls.
// Built as libk4a.so.1.4 (the real SONAME) in its own folder, never installed over an SDK (docs/live.md).
#include "kinmocap/device/k4a_types.h"
#include "kinmocap/device/standin/standin_rig_format.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavutil/frame.h>
}

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <signal.h>
#include <sstream>
#include <string>
#include <tuple>
#include <unistd.h>
#include <vector>

using namespace kinmocap::k4a;
using kinmocap::standin::Deadline;
using kinmocap::standin::NowUs;
using kinmocap::standin::StandinBody;
using kinmocap::standin::StandinCaptureScript;
using kinmocap::standin::StandinDeviceScript;

#define KINMOCAP_STANDIN_EXPORT __attribute__((visibility("default")))

struct kinmocap::k4a::k4a_device_s {
  std::uint32_t device;  // index in the rig
  std::uint64_t generation;
};
// An image: reference counted (a capture holds one reference per image set on it). The images of a device's
// capture are rendered on the first k4a_image_get_buffer (most callers only read the timestamp): depth a
// tilted plane 1.5-4 m away with the depth tag (standin_rig_format.h) in its first pixels, IR a gradient.
struct kinmocap::k4a::k4a_image_s {
  std::atomic<int> references{1};
  k4a_image_format_t format = K4A_IMAGE_FORMAT_CUSTOM;
  int width = 0, height = 0, stride = 0;
  std::size_t size = 0;
  std::uint64_t device_timestamp_us = 0;
  bool rendered = true;  // false: a device image whose pixels are made on first access
  std::uint32_t tag_device = 0, tag_frame = 0;
  std::once_flag render_once;
  std::vector<std::uint8_t> buffer;
  // A device's colour image: the pixels shared by all its colour images (SharedColor), set at rendering.
  std::shared_ptr<const std::vector<std::uint8_t>> shared;
  // k4a_image_create_from_buffer: the caller's memory, handed back through the callback at the last release.
  std::uint8_t* external = nullptr;
  k4a_memory_destroy_cb_t* release_cb = nullptr;
  void* release_context = nullptr;
};
// kCallerCapture in `device`: made by k4a_capture_create (no script behind it).
struct kinmocap::k4a::k4a_capture_s {
  std::uint64_t device_timestamp_us = 0;
  std::uint32_t device = 0;
  std::vector<StandinBody> bodies;
  double tracker_latency_ms = 0;
  std::int64_t stall_begin_host_us = 0, stall_end_host_us = 0;
  k4a_image_t depth = nullptr, ir = nullptr, color = nullptr;
};

namespace {

constexpr std::uint32_t kMaxDevices = 9;
constexpr std::uint32_t kCallerCapture = 0xFFFFFFFFu;
constexpr int kDepthSize[6][2] = {{0, 0}, {320, 288}, {640, 576}, {512, 512}, {1024, 1024}, {1024, 1024}};
constexpr int kColorSize[7][2] = {
    {0, 0}, {1280, 720}, {1920, 1080}, {2560, 1440}, {2048, 1536}, {3840, 2160}, {4096, 3072}};

k4a_image_t NewImage(k4a_image_format_t format, int width, int height, int stride, std::size_t size) {
  auto* image = new k4a_image_s();
  image->format = format;
  image->width = width;
  image->height = height;
  image->stride = stride;
  image->size = size;
  return image;
}
void Reference(k4a_image_t image) {
  if (image != nullptr) image->references.fetch_add(1, std::memory_order_relaxed);
}
void Release(k4a_image_t image) {
  if (image == nullptr || image->references.fetch_sub(1, std::memory_order_acq_rel) != 1) return;
  if (image->release_cb != nullptr) image->release_cb(image->external, image->release_context);
  delete image;
}
bool IsColor(k4a_image_format_t format) {
  return format == K4A_IMAGE_FORMAT_COLOR_MJPG || format == K4A_IMAGE_FORMAT_COLOR_NV12 ||
         format == K4A_IMAGE_FORMAT_COLOR_YUY2 || format == K4A_IMAGE_FORMAT_COLOR_BGRA32;
}
// The grey level of device `device`'s colour images.
std::uint8_t ColorGrey(std::uint32_t device) { return static_cast<std::uint8_t>(40 + 20 * (device % 10)); }

// One JPEG of a uniform grey image (full-range YUV 4:2:0, the MJPEG encoder of FFmpeg's libavcodec); empty
// when it cannot be encoded.
std::vector<std::uint8_t> UniformGreyJpeg(std::uint8_t grey, int width, int height) {
  std::vector<std::uint8_t> jpeg;
  const AVCodec* codec = avcodec_find_encoder(AV_CODEC_ID_MJPEG);
  AVCodecContext* context = codec != nullptr ? avcodec_alloc_context3(codec) : nullptr;
  AVFrame* frame = av_frame_alloc();
  AVPacket* packet = av_packet_alloc();
  if (context != nullptr && frame != nullptr && packet != nullptr) {
    context->width = width;
    context->height = height;
    context->pix_fmt = AV_PIX_FMT_YUVJ420P;
    context->time_base = AVRational{1, 30};
    frame->format = context->pix_fmt;
    frame->width = width;
    frame->height = height;
    if (avcodec_open2(context, codec, nullptr) >= 0 && av_frame_get_buffer(frame, 0) >= 0) {
      for (int plane = 0; plane < 3; ++plane) {
        const int rows = plane == 0 ? height : (height + 1) / 2;
        for (int y = 0; y < rows; ++y) {
          std::memset(frame->data[plane] + static_cast<std::ptrdiff_t>(y) * frame->linesize[plane],
                      plane == 0 ? grey : 128,
                      static_cast<std::size_t>(plane == 0 ? width : (width + 1) / 2));
        }
      }
      if (avcodec_send_frame(context, frame) >= 0 && avcodec_receive_packet(context, packet) >= 0) {
        jpeg.assign(packet->data, packet->data + packet->size);
      }
    }
  }
  av_packet_free(&packet);
  av_frame_free(&frame);
  avcodec_free_context(&context);
  return jpeg;
}
// The pixels of device `device`'s colour images of a format and size, made once and shared: a uniform grey
// (MJPG: its JPEG; BGRA32: B = G = R = grey, A = 255; NV12 / YUY2: Y = grey, U = V = 128).
std::shared_ptr<const std::vector<std::uint8_t>> SharedColor(k4a_image_format_t format,
                                                             std::uint32_t device,
                                                             int width,
                                                             int height) {
  static std::mutex mutex;
  static std::map<std::tuple<int, std::uint32_t, int, int>, std::shared_ptr<const std::vector<std::uint8_t>>>
      cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto& slot = cache[{static_cast<int>(format), device, width, height}];
  if (slot != nullptr) return slot;
  const std::uint8_t grey = ColorGrey(device);
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  auto bytes = std::make_shared<std::vector<std::uint8_t>>();
  switch (format) {
    case K4A_IMAGE_FORMAT_COLOR_MJPG:
      *bytes = UniformGreyJpeg(grey, width, height);
      break;
    case K4A_IMAGE_FORMAT_COLOR_BGRA32:
      bytes->resize(pixels * 4);
      for (std::size_t i = 0; i < pixels; ++i) {
        std::uint8_t* p = bytes->data() + 4 * i;
        p[0] = p[1] = p[2] = grey;
        p[3] = 255;
      }
      break;
    case K4A_IMAGE_FORMAT_COLOR_NV12:
      bytes->assign(pixels + pixels / 2, 128);
      std::fill(bytes->begin(), bytes->begin() + static_cast<std::ptrdiff_t>(pixels), grey);
      break;
    case K4A_IMAGE_FORMAT_COLOR_YUY2:
      bytes->assign(pixels * 2, 128);
      for (std::size_t i = 0; i < pixels; ++i) (*bytes)[2 * i] = grey;
      break;
    default:
      break;
  }
  slot = std::move(bytes);
  return slot;
}
// Row by row from one precomputed line (raw recording renders every image: kept cheap): depth depends on x
// only, IR on (x + y + frame) mod 1024, so IR row y is the line from offset (y + frame) mod 1024.
void Render(k4a_image_s& image) {
  if (IsColor(image.format)) {
    image.shared = SharedColor(image.format, image.tag_device, image.width, image.height);
    image.size = image.shared->size();
    return;
  }
  image.buffer.assign(image.size, 0);
  const bool depth = image.format == K4A_IMAGE_FORMAT_DEPTH16;
  const int width = image.width;
  std::vector<std::uint16_t> line(static_cast<std::size_t>(width) + (depth ? 0 : 1024));
  for (int x = 0; x < static_cast<int>(line.size()); ++x) {
    line[x] = depth ? static_cast<std::uint16_t>(1500 + (2500 * x) / std::max(1, width))
                    : static_cast<std::uint16_t>(200 + (x & 0x3FF));
  }
  for (int y = 0; y < image.height; ++y) {
    const int offset = depth ? 0 : (y + static_cast<int>(image.tag_frame)) & 0x3FF;
    std::memcpy(image.buffer.data() + static_cast<std::size_t>(y) * image.stride,
                line.data() + offset,
                static_cast<std::size_t>(width) * sizeof(std::uint16_t));
  }
  if (image.format == K4A_IMAGE_FORMAT_DEPTH16 && image.height > 0) {
    kinmocap::standin::WriteDepthTag(reinterpret_cast<std::uint16_t*>(image.buffer.data()),
                                     image.width,
                                     image.tag_device,
                                     image.tag_frame);
  }
}
// The image's pixels: the caller's memory, or its own buffer (a device image's rendered on first access).
std::uint8_t* Pixels(k4a_image_s& image) {
  if (image.external != nullptr) return image.external;
  if (!image.rendered) std::call_once(image.render_once, [&] { Render(image); });
  // A shared colour image's pixels are read-only in fact (the SDK hands out a non-const pointer).
  if (image.shared != nullptr) return const_cast<std::uint8_t*>(image.shared->data());
  return image.buffer.data();
}
// A device's 16-bit image (DEPTH16 or IR16) of a depth mode, rendered on first access.
k4a_image_t DeviceImage(k4a_image_format_t format,
                        k4a_depth_mode_t mode,
                        std::uint64_t timestamp_us,
                        std::uint32_t device,
                        std::uint32_t frame) {
  const int width = kDepthSize[mode][0], height = kDepthSize[mode][1];
  k4a_image_t image =
      NewImage(format, width, height, 2 * width, static_cast<std::size_t>(2 * width) * height);
  image->device_timestamp_us = timestamp_us;
  image->rendered = false;
  image->tag_device = device;
  image->tag_frame = frame;
  return image;
}

// A device's colour image of a resolution and format, rendered on first access (see SharedColor); its
// size is known then only for MJPG (the JPEG's).
k4a_image_t DeviceColorImage(k4a_image_format_t format,
                             k4a_color_resolution_t resolution,
                             std::uint64_t timestamp_us,
                             std::uint32_t device) {
  const int width = kColorSize[resolution][0], height = kColorSize[resolution][1];
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  int stride = 0;
  std::size_t size = 0;
  switch (format) {
    case K4A_IMAGE_FORMAT_COLOR_NV12:
      stride = width;
      size = pixels + pixels / 2;
      break;
    case K4A_IMAGE_FORMAT_COLOR_YUY2:
      stride = 2 * width;
      size = 2 * pixels;
      break;
    case K4A_IMAGE_FORMAT_COLOR_BGRA32:
      stride = 4 * width;
      size = 4 * pixels;
      break;
    default:  // MJPG: stride 0, the size the JPEG's once rendered
      break;
  }
  k4a_image_t image = NewImage(format, width, height, stride, size);
  image->device_timestamp_us = timestamp_us;
  image->rendered = false;
  image->tag_device = device;
  return image;
}

struct Device {
  StandinDeviceScript script;
  bool open = false;
  std::uint64_t generation = 0;  // bumped at an unplug: older handles are dead
  bool unplug_applied = false, replugged = false;
  bool cameras = false, imu = false;
  k4a_device_configuration_t config{};
  std::int64_t start_host_us = 0;
  std::size_t next_capture = 0;
  std::int64_t imu_start_host_us = 0, next_imu = 0;
  std::uint32_t noise = 12345;
};

struct Rig {
  bool scripted = false;
  std::vector<Device> devices;
  int handles = 0;                     // handles not yet closed (dead ones included)
  std::int64_t chain_start_us = -1;    // host time the chain started; -1: not yet
  std::int64_t chain_first_ts_us = 0;  // the starting device's first device timestamp
};

std::mutex& Mutex() {
  static std::mutex mutex;
  return mutex;
}
std::condition_variable& Changed() {
  static std::condition_variable changed;
  return changed;
}
Rig& TheRig() {
  static Rig rig;
  return rig;
}

void LogLine(const std::string& line) {
  const char* path = std::getenv("KINMOCAP_K4A_STANDIN_LOG");
  if (path == nullptr || *path == '\0') return;
  static std::mutex log_mutex;
  std::lock_guard<std::mutex> lock(log_mutex);
  std::ofstream out(path, std::ios::app);
  out << NowUs() << ' ' << line << '\n';
}

long EnvLong(const char* name, long fallback) {
  const char* value = std::getenv(name);
  return value == nullptr || *value == '\0' ? fallback : std::strtol(value, nullptr, 10);
}

// (Re)reads the rig: the script when $KINMOCAP_K4A_STANDIN_RIG is set, else the environment. Only while no
// handle is open, so that a running session keeps its state.
void Reload(Rig& rig) {
  rig = Rig();
  const char* path = std::getenv("KINMOCAP_K4A_STANDIN_RIG");
  if (path != nullptr && *path != '\0') {
    rig.scripted = true;
    std::ifstream in(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    kinmocap::standin::StandinRigScript script;
    std::string error;
    if (!in.good() && !in.eof()) {
      std::fprintf(stderr, "kinmocap stand-in libk4a: cannot read %s: no devices\n", path);
      return;
    }
    if (!kinmocap::standin::DecodeStandinRig(bytes, &script, &error)) {
      std::fprintf(stderr, "kinmocap stand-in libk4a: %s: %s: no devices\n", path, error.c_str());
      return;
    }
    for (StandinDeviceScript& d : script.devices) rig.devices.push_back(Device{std::move(d)});
    return;
  }
  const long count =
      std::clamp(EnvLong("KINMOCAP_K4A_STANDIN_DEVICES", 3), 0L, static_cast<long>(kMaxDevices));
  const char* cables = std::getenv("KINMOCAP_K4A_STANDIN_CABLES");
  const bool chain = (cables == nullptr || std::strcmp(cables, "none") != 0) && count > 1;
  const long old_firmware = EnvLong("KINMOCAP_K4A_STANDIN_OLD_FIRMWARE", -1);
  for (long i = 0; i < count; ++i) {
    Device device;
    device.script.serial = "SIM00000000" + std::to_string(i);
    device.script.sync_in = chain && i > 0;
    device.script.sync_out = chain && i + 1 < count;
    if (i == old_firmware) device.script.firmware_color[2] = 108;
    device.script.imu_rate_hz = 0;
    rig.devices.push_back(std::move(device));
  }
}

const char* SharedChainPath() {
  const char* path = std::getenv("KINMOCAP_K4A_STANDIN_CHAIN");
  return path != nullptr && *path != '\0' ? path : nullptr;
}

// The chain this process started, for the other processes of the host ($KINMOCAP_K4A_STANDIN_CHAIN).
void PublishSharedChain(const Rig& rig) {
  const char* path = SharedChainPath();
  if (path == nullptr) return;
  const std::string partial = std::string(path) + ".partial." + std::to_string(::getpid());
  {
    std::ofstream out(partial, std::ios::trunc);
    out << ::getpid() << ' ' << rig.chain_start_us << ' ' << rig.chain_first_ts_us << '\n';
    if (!out.good()) return;
  }
  std::rename(partial.c_str(), path);
}

// Joins the chain another process of this host started, if there is one and its process lives.
void AdoptSharedChain(Rig& rig) {
  const char* path = SharedChainPath();
  if (path == nullptr || rig.chain_start_us >= 0) return;
  std::ifstream in(path);
  long long pid = 0, start_us = -1, first_ts_us = 0;
  if (!(in >> pid >> start_us >> first_ts_us) || pid <= 0 || start_us < 0) return;
  if (pid != ::getpid() && ::kill(static_cast<pid_t>(pid), 0) != 0) return;  // left by a process now gone
  rig.chain_start_us = start_us;
  rig.chain_first_ts_us = first_ts_us;
}

bool Unplugged(const Rig& rig, const Device& d, std::int64_t now) {
  if (rig.chain_start_us < 0 || std::isnan(d.script.unplug_at_s)) return false;
  const double t = static_cast<double>(now - rig.chain_start_us) * 1e-6;
  return t >= d.script.unplug_at_s && (std::isnan(d.script.replug_at_s) || t < d.script.replug_at_s);
}

// Applies the scripted plug state at `now`.
void Update(Rig& rig, std::int64_t now) {
  for (Device& d : rig.devices) {
    if (Unplugged(rig, d, now)) {
      if (!d.unplug_applied) {
        d.unplug_applied = true;
        ++d.generation;
        d.open = d.cameras = d.imu = false;
      }
    } else if (d.unplug_applied && !d.replugged) {
      d.replugged = true;
    }
  }
}

// The device behind a live handle, or null (closed, unplugged: the handle is dead).
Device* Live(Rig& rig, k4a_device_t handle, std::int64_t now) {
  if (handle == nullptr || handle->device >= rig.devices.size()) return nullptr;
  Update(rig, now);
  Device& d = rig.devices[handle->device];
  if (d.generation != handle->generation || !d.open) return nullptr;
  return &d;
}

// Devices present now, in script order (an unplugged device leaves the list and the indices close up).
std::vector<std::uint32_t> Present(Rig& rig, std::int64_t now) {
  Update(rig, now);
  std::vector<std::uint32_t> present;
  for (std::uint32_t i = 0; i < rig.devices.size(); ++i) {
    if (!Unplugged(rig, rig.devices[i], now)) present.push_back(i);
  }
  return present;
}

std::int64_t Timestamp(const Device& d, std::size_t i) {
  return d.script.frames[i].device_timestamp_us + (d.replugged ? d.script.replug_clock_jump_us : 0);
}
std::int64_t DeliverAt(const Rig& rig, const Device& d, std::size_t i) {
  return rig.chain_start_us + (d.script.frames[i].device_timestamp_us - rig.chain_first_ts_us);
}
std::int64_t StallUs(const Rig& rig, double at_s) {
  return rig.chain_start_us + static_cast<std::int64_t>(std::llround(at_s * 1e6));
}

const char* ResultName(k4a_result_t result) {
  return result == K4A_RESULT_SUCCEEDED ? "SUCCEEDED" : "FAILED";
}

std::int64_t FramePeriodUs(k4a_fps_t fps) {
  return fps == K4A_FRAMES_PER_SECOND_5 ? 200000 : fps == K4A_FRAMES_PER_SECOND_15 ? 66666 : 33333;
}

k4a_result_t CheckConfiguration(const Device& d, const k4a_device_configuration_t& c) {
  if (d.cameras) return K4A_RESULT_FAILED;  // started twice
  if (c.camera_fps < K4A_FRAMES_PER_SECOND_5 || c.camera_fps > K4A_FRAMES_PER_SECOND_30)
    return K4A_RESULT_FAILED;
  if (c.depth_mode < K4A_DEPTH_MODE_OFF || c.depth_mode > K4A_DEPTH_MODE_PASSIVE_IR) return K4A_RESULT_FAILED;
  if (c.color_resolution < K4A_COLOR_RESOLUTION_OFF || c.color_resolution > K4A_COLOR_RESOLUTION_3072P) {
    return K4A_RESULT_FAILED;
  }
  if (c.depth_mode == K4A_DEPTH_MODE_OFF && c.color_resolution == K4A_COLOR_RESOLUTION_OFF) {
    return K4A_RESULT_FAILED;
  }
  // Colour on: a colour format, NV12 and YUY2 at 720p only (as the SDK).
  if (c.color_resolution != K4A_COLOR_RESOLUTION_OFF &&
      (!IsColor(c.color_format) ||
       ((c.color_format == K4A_IMAGE_FORMAT_COLOR_NV12 || c.color_format == K4A_IMAGE_FORMAT_COLOR_YUY2) &&
        c.color_resolution != K4A_COLOR_RESOLUTION_720P))) {
    return K4A_RESULT_FAILED;
  }
  if (c.camera_fps == K4A_FRAMES_PER_SECOND_30 &&
      (c.depth_mode == K4A_DEPTH_MODE_WFOV_UNBINNED || c.color_resolution == K4A_COLOR_RESOLUTION_3072P)) {
    return K4A_RESULT_FAILED;
  }
  const std::int64_t period = FramePeriodUs(c.camera_fps);
  if (std::abs(static_cast<std::int64_t>(c.depth_delay_off_color_usec)) >= period) return K4A_RESULT_FAILED;
  if (static_cast<std::int64_t>(c.subordinate_delay_off_master_usec) >= period) return K4A_RESULT_FAILED;
  switch (c.wired_sync_mode) {
    case K4A_WIRED_SYNC_MODE_STANDALONE:
      if (c.subordinate_delay_off_master_usec != 0) return K4A_RESULT_FAILED;
      break;
    case K4A_WIRED_SYNC_MODE_MASTER:
      if (!d.script.sync_out || c.color_resolution == K4A_COLOR_RESOLUTION_OFF) return K4A_RESULT_FAILED;
      if (c.subordinate_delay_off_master_usec != 0) return K4A_RESULT_FAILED;
      break;
    case K4A_WIRED_SYNC_MODE_SUBORDINATE:
      if (!d.script.sync_in) return K4A_RESULT_FAILED;
      break;
    default:
      return K4A_RESULT_FAILED;
  }
  return K4A_RESULT_SUCCEEDED;
}

// What k4a_device_get_calibration and k4a_calibration_get_from_raw give: the modes, the image sizes, identity
// extrinsics and zero intrinsics (kinmocap reads the raw calibration JSON itself).
void FillCalibration(k4a_depth_mode_t depth_mode,
                     k4a_color_resolution_t color_resolution,
                     k4a_calibration_t* calibration) {
  std::memset(calibration, 0, sizeof(*calibration));
  for (k4a_calibration_extrinsics_t(&row)[K4A_CALIBRATION_TYPE_NUM] : calibration->extrinsics) {
    for (k4a_calibration_extrinsics_t& e : row) e.rotation[0] = e.rotation[4] = e.rotation[8] = 1.0f;
  }
  for (k4a_calibration_camera_t* camera :
       {&calibration->depth_camera_calibration, &calibration->color_camera_calibration}) {
    camera->extrinsics.rotation[0] = camera->extrinsics.rotation[4] = camera->extrinsics.rotation[8] = 1.0f;
    camera->intrinsics.type = K4A_CALIBRATION_LENS_DISTORTION_MODEL_BROWN_CONRADY;
    camera->intrinsics.parameter_count = 14;
    camera->metric_radius = 1.7f;
  }
  calibration->depth_camera_calibration.resolution_width = kDepthSize[depth_mode][0];
  calibration->depth_camera_calibration.resolution_height = kDepthSize[depth_mode][1];
  calibration->color_camera_calibration.resolution_width = kColorSize[color_resolution][0];
  calibration->color_camera_calibration.resolution_height = kColorSize[color_resolution][1];
  calibration->depth_mode = depth_mode;
  calibration->color_resolution = color_resolution;
}

bool ValidModes(k4a_depth_mode_t depth_mode, k4a_color_resolution_t color_resolution) {
  return depth_mode >= K4A_DEPTH_MODE_OFF && depth_mode <= K4A_DEPTH_MODE_PASSIVE_IR &&
         color_resolution >= K4A_COLOR_RESOLUTION_OFF && color_resolution <= K4A_COLOR_RESOLUTION_3072P;
}

// The SDK's size probe: null or too small -> the size needed (with the NUL) and TOO_SMALL.
template <typename Byte>
k4a_buffer_result_t CopyOut(const std::string& text, Byte* out, std::size_t* size) {
  const std::size_t needed = text.size() + 1;
  if (out == nullptr || *size < needed) {
    *size = needed;
    return K4A_BUFFER_RESULT_TOO_SMALL;
  }
  std::memcpy(out, text.c_str(), needed);
  *size = needed;
  return K4A_BUFFER_RESULT_SUCCEEDED;
}

// Waits on the rig's condition until `until` (host µs), at most 20 ms so that scripted faults are noticed.
void WaitUntil(std::unique_lock<std::mutex>& lock, std::int64_t until) {
  const std::int64_t now = NowUs();
  const std::int64_t wait_us = std::clamp<std::int64_t>(until - now, 0, 20000);
  Changed().wait_for(lock, std::chrono::microseconds(wait_us));
}

// The SDK's waiting calls (get_capture, get_imu_sample): under the rig's lock, `next(rig, device, now)`
// returns the host time its next item is due (INT64_MAX: none) and, when that is not after `now`, has
// delivered it. FAILED for a dead handle or stopped cameras (or IMU), TIMEOUT when the timeout ends first.
template <typename Next>
k4a_wait_result_t WaitForItem(k4a_device_t handle, std::int32_t timeout_in_ms, bool imu, Next next) {
  const std::int64_t deadline = Deadline(timeout_in_ms);
  std::unique_lock<std::mutex> lock(Mutex());
  Rig& rig = TheRig();
  for (;;) {
    const std::int64_t now = NowUs();
    Device* d = Live(rig, handle, now);
    if (d == nullptr || !d->cameras || (imu && !d->imu)) return K4A_WAIT_RESULT_FAILED;
    if (rig.chain_start_us < 0) AdoptSharedChain(rig);  // checked again every WaitUntil (<= 20 ms)
    const std::int64_t due = next(rig, *d, now);
    if (due <= now) return K4A_WAIT_RESULT_SUCCEEDED;
    if (now >= deadline) return K4A_WAIT_RESULT_TIMEOUT;
    WaitUntil(lock, std::min(due, deadline));
  }
}

// A caller-made capture as the stand-in tracker sees it: its depth image's timestamp, and, when the image
// carries the depth tag of a frame of the rig script ($KINMOCAP_K4A_STANDIN_RIG), that frame's bodies and the
// device's tracker latency (no stall: stalls are scripted on the live chain's clock). No depth image or no
// tag: no bodies.
void CallerCaptureScript(k4a_capture_t capture) {
  capture->bodies.clear();
  capture->tracker_latency_ms = 0;
  capture->device_timestamp_us = capture->depth != nullptr ? capture->depth->device_timestamp_us : 0;
  if (capture->depth == nullptr) return;
  k4a_image_s& depth = *capture->depth;
  std::uint32_t device = 0, frame = 0;
  if (!kinmocap::standin::ReadDepthTag(Pixels(depth), depth.size, &device, &frame)) return;
  std::lock_guard<std::mutex> lock(Mutex());
  Rig& rig = TheRig();
  if (rig.handles == 0 && !rig.scripted) Reload(rig);
  if (device >= rig.devices.size() || frame >= rig.devices[device].script.frames.size()) return;
  capture->bodies = rig.devices[device].script.frames[frame].bodies;
  capture->tracker_latency_ms = rig.devices[device].script.tracker_latency_ms;
}

}  // namespace

extern "C" {

// Marks this library as kinmocap's stand-in (device/k4a_library.h K4aLibrary::is_standin).
KINMOCAP_STANDIN_EXPORT extern const char kinmocap_k4a_standin_marker[] =
    "kinmocap stand-in for libk4a 1.4: no hardware";

// Stand-in private: one line to $KINMOCAP_K4A_STANDIN_LOG (used by the stand-in libk4abt too).
KINMOCAP_STANDIN_EXPORT void kinmocap_standin_log(const char* line) { LogLine(line); }

// Stand-in private: what the script says about a capture (for the stand-in libk4abt). 0 on success.
KINMOCAP_STANDIN_EXPORT int kinmocap_standin_capture_script(k4a_capture_t capture,
                                                            StandinCaptureScript* out) {
  if (capture == nullptr || out == nullptr) return 1;
  if (capture->device == kCallerCapture) CallerCaptureScript(capture);
  out->device_timestamp_us = capture->device_timestamp_us;
  out->device = capture->device;
  out->body_count = static_cast<std::uint32_t>(capture->bodies.size());
  out->bodies = capture->bodies.data();
  out->tracker_latency_ms = capture->tracker_latency_ms;
  out->stall_begin_host_us = capture->stall_begin_host_us;
  out->stall_end_host_us = capture->stall_end_host_us;
  return 0;
}

KINMOCAP_STANDIN_EXPORT std::uint32_t k4a_device_get_installed_count() {
  std::lock_guard<std::mutex> lock(Mutex());
  Rig& rig = TheRig();
  if (rig.handles == 0) Reload(rig);
  return static_cast<std::uint32_t>(Present(rig, NowUs()).size());
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_device_open(std::uint32_t index, k4a_device_t* device_handle) {
  std::lock_guard<std::mutex> lock(Mutex());
  Rig& rig = TheRig();
  if (rig.handles == 0 && rig.devices.empty()) Reload(rig);
  const std::vector<std::uint32_t> present = Present(rig, NowUs());
  if (device_handle == nullptr || index >= present.size()) return K4A_RESULT_FAILED;
  Device& d = rig.devices[present[index]];
  if (d.open) return K4A_RESULT_FAILED;  // the SDK opens a device once at a time
  d.open = true;
  *device_handle = new k4a_device_s{present[index], d.generation};
  ++rig.handles;
  if (rig.scripted) LogLine("k4a_device_open index=" + std::to_string(index) + " serial=" + d.script.serial);
  return K4A_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT void k4a_device_close(k4a_device_t device_handle) {
  if (device_handle == nullptr) return;
  std::lock_guard<std::mutex> lock(Mutex());
  Rig& rig = TheRig();
  if (Device* d = Live(rig, device_handle, NowUs())) {
    d->open = d->cameras = d->imu = false;
    if (rig.scripted) LogLine("k4a_device_close serial=" + d->script.serial);
  }
  delete device_handle;
  if (--rig.handles == 0) rig.chain_start_us = -1;  // the next session starts a new chain
  Changed().notify_all();
}

KINMOCAP_STANDIN_EXPORT k4a_buffer_result_t k4a_device_get_serialnum(k4a_device_t device_handle,
                                                                     char* serial_number,
                                                                     std::size_t* serial_number_size) {
  std::lock_guard<std::mutex> lock(Mutex());
  Device* d = Live(TheRig(), device_handle, NowUs());
  if (d == nullptr || serial_number_size == nullptr) return K4A_BUFFER_RESULT_FAILED;
  return CopyOut(d->script.serial, serial_number, serial_number_size);
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_device_get_version(k4a_device_t device_handle,
                                                            k4a_hardware_version_t* version) {
  std::lock_guard<std::mutex> lock(Mutex());
  Device* d = Live(TheRig(), device_handle, NowUs());
  if (d == nullptr || version == nullptr) return K4A_RESULT_FAILED;
  const StandinDeviceScript& s = d->script;
  version->rgb = {s.firmware_color[0], s.firmware_color[1], s.firmware_color[2]};
  version->depth = {s.firmware_depth[0], s.firmware_depth[1], s.firmware_depth[2]};
  version->audio = {s.firmware_audio[0], s.firmware_audio[1], s.firmware_audio[2]};
  version->depth_sensor = {6109, 7, 0};
  version->firmware_build = K4A_FIRMWARE_BUILD_RELEASE;
  version->firmware_signature = K4A_FIRMWARE_SIGNATURE_MSFT;
  return K4A_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_device_get_sync_jack(k4a_device_t device_handle,
                                                              bool* sync_in_jack_connected,
                                                              bool* sync_out_jack_connected) {
  std::lock_guard<std::mutex> lock(Mutex());
  Device* d = Live(TheRig(), device_handle, NowUs());
  if (d == nullptr || sync_in_jack_connected == nullptr || sync_out_jack_connected == nullptr) {
    return K4A_RESULT_FAILED;
  }
  *sync_in_jack_connected = d->script.sync_in;
  *sync_out_jack_connected = d->script.sync_out;
  return K4A_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT k4a_buffer_result_t k4a_device_get_raw_calibration(k4a_device_t device_handle,
                                                                           std::uint8_t* data,
                                                                           std::size_t* data_size) {
  std::lock_guard<std::mutex> lock(Mutex());
  Device* d = Live(TheRig(), device_handle, NowUs());
  if (d == nullptr || data_size == nullptr || d->script.calibration_json.empty())
    return K4A_BUFFER_RESULT_FAILED;
  return CopyOut(d->script.calibration_json, data, data_size);
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_device_get_calibration(k4a_device_t device_handle,
                                                                k4a_depth_mode_t depth_mode,
                                                                k4a_color_resolution_t color_resolution,
                                                                k4a_calibration_t* calibration) {
  std::lock_guard<std::mutex> lock(Mutex());
  Device* d = Live(TheRig(), device_handle, NowUs());
  if (d == nullptr || calibration == nullptr || !ValidModes(depth_mode, color_resolution)) {
    return K4A_RESULT_FAILED;
  }
  FillCalibration(depth_mode, color_resolution, calibration);
  return K4A_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_device_set_color_control(k4a_device_t device_handle,
                                                                  k4a_color_control_command_t command,
                                                                  k4a_color_control_mode_t mode,
                                                                  std::int32_t value) {
  std::lock_guard<std::mutex> lock(Mutex());
  Device* d = Live(TheRig(), device_handle, NowUs());
  k4a_result_t result = K4A_RESULT_SUCCEEDED;
  if (d == nullptr || command < K4A_COLOR_CONTROL_EXPOSURE_TIME_ABSOLUTE ||
      command > K4A_COLOR_CONTROL_POWERLINE_FREQUENCY ||
      (mode != K4A_COLOR_CONTROL_MODE_AUTO && mode != K4A_COLOR_CONTROL_MODE_MANUAL)) {
    result = K4A_RESULT_FAILED;
  } else if (command == K4A_COLOR_CONTROL_POWERLINE_FREQUENCY && mode == K4A_COLOR_CONTROL_MODE_MANUAL &&
             value != 1 && value != 2) {
    result = K4A_RESULT_FAILED;
  } else if (command == K4A_COLOR_CONTROL_EXPOSURE_TIME_ABSOLUTE && mode == K4A_COLOR_CONTROL_MODE_MANUAL &&
             (value <= 0 || value > 200000)) {
    result = K4A_RESULT_FAILED;
  }
  if (d != nullptr && TheRig().scripted) {
    LogLine("k4a_device_set_color_control serial=" + d->script.serial +
            " command=" + std::to_string(command) + " mode=" + std::to_string(mode) +
            " value=" + std::to_string(value) + " result=" + ResultName(result));
  }
  return result;
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_device_start_cameras(k4a_device_t device_handle,
                                                              const k4a_device_configuration_t* config) {
  std::lock_guard<std::mutex> lock(Mutex());
  Rig& rig = TheRig();
  const std::int64_t now = NowUs();
  Device* d = Live(rig, device_handle, now);
  if (d == nullptr || config == nullptr) return K4A_RESULT_FAILED;
  const k4a_device_configuration_t& c = *config;
  const k4a_result_t result = CheckConfiguration(*d, c);
  if (rig.scripted) {
    std::ostringstream line;
    line << "k4a_device_start_cameras serial=" << d->script.serial << " color_format=" << c.color_format
         << " color_resolution=" << c.color_resolution << " depth_mode=" << c.depth_mode
         << " camera_fps=" << c.camera_fps << " synchronized_images_only=" << c.synchronized_images_only
         << " depth_delay_off_color_usec=" << c.depth_delay_off_color_usec
         << " wired_sync_mode=" << c.wired_sync_mode
         << " subordinate_delay_off_master_usec=" << c.subordinate_delay_off_master_usec
         << " disable_streaming_indicator=" << c.disable_streaming_indicator
         << " result=" << ResultName(result);
    LogLine(line.str());
  }
  if (result != K4A_RESULT_SUCCEEDED) return result;
  d->cameras = true;
  d->config = c;
  d->start_host_us = now;
  d->next_capture = 0;
  const bool starts_chain = c.wired_sync_mode == K4A_WIRED_SYNC_MODE_MASTER ||
                            (c.wired_sync_mode == K4A_WIRED_SYNC_MODE_STANDALONE && rig.chain_start_us < 0);
  if (starts_chain && rig.chain_start_us < 0) {
    rig.chain_start_us = now;
    rig.chain_first_ts_us = d->script.frames.empty() ? 0 : d->script.frames.front().device_timestamp_us;
    PublishSharedChain(rig);
  }
  Changed().notify_all();
  return K4A_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT void k4a_device_stop_cameras(k4a_device_t device_handle) {
  std::lock_guard<std::mutex> lock(Mutex());
  Rig& rig = TheRig();
  if (Device* d = Live(rig, device_handle, NowUs())) {
    d->cameras = d->imu = false;
    if (rig.scripted) LogLine("k4a_device_stop_cameras serial=" + d->script.serial);
  }
  Changed().notify_all();
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_device_start_imu(k4a_device_t device_handle) {
  std::lock_guard<std::mutex> lock(Mutex());
  Rig& rig = TheRig();
  Device* d = Live(rig, device_handle, NowUs());
  if (d == nullptr) return K4A_RESULT_FAILED;
  const k4a_result_t result = d->cameras && !d->imu ? K4A_RESULT_SUCCEEDED : K4A_RESULT_FAILED;
  if (rig.scripted)
    LogLine("k4a_device_start_imu serial=" + d->script.serial + " result=" + ResultName(result));
  if (result == K4A_RESULT_SUCCEEDED) {
    d->imu = true;
    d->imu_start_host_us = NowUs();
    d->next_imu = 0;
  }
  return result;
}

KINMOCAP_STANDIN_EXPORT void k4a_device_stop_imu(k4a_device_t device_handle) {
  std::lock_guard<std::mutex> lock(Mutex());
  Rig& rig = TheRig();
  if (Device* d = Live(rig, device_handle, NowUs())) {
    d->imu = false;
    if (rig.scripted) LogLine("k4a_device_stop_imu serial=" + d->script.serial);
  }
}

KINMOCAP_STANDIN_EXPORT k4a_wait_result_t k4a_device_get_capture(k4a_device_t device_handle,
                                                                 k4a_capture_t* capture_handle,
                                                                 std::int32_t timeout_in_ms) {
  if (capture_handle == nullptr) return K4A_WAIT_RESULT_FAILED;
  return WaitForItem(device_handle, timeout_in_ms, false, [&](Rig& rig, Device& d, std::int64_t now) {
    if (rig.chain_start_us < 0 || d.script.no_sync_signal) return INT64_MAX;
    const std::vector<std::int64_t>& dropped = d.script.dropped_capture_indices;
    while (d.next_capture < d.script.frames.size() &&
           (DeliverAt(rig, d, d.next_capture) < d.start_host_us ||
            std::find(dropped.begin(), dropped.end(), static_cast<std::int64_t>(d.next_capture)) !=
                dropped.end())) {
      ++d.next_capture;
    }
    if (d.next_capture >= d.script.frames.size()) return INT64_MAX;
    const std::int64_t due = DeliverAt(rig, d, d.next_capture);
    if (due > now) return due;
    const std::size_t i = d.next_capture++;
    const bool stall = !std::isnan(d.script.tracker_stall_at_s);
    const std::int64_t stall_begin = stall ? StallUs(rig, d.script.tracker_stall_at_s) : 0;
    auto* capture = new k4a_capture_s();
    capture->device_timestamp_us = static_cast<std::uint64_t>(Timestamp(d, i));
    capture->device = device_handle->device;
    capture->bodies = d.script.frames[i].bodies;
    capture->tracker_latency_ms = d.script.tracker_latency_ms;
    capture->stall_begin_host_us = stall_begin;
    capture->stall_end_host_us =
        stall ? stall_begin + static_cast<std::int64_t>(std::llround(d.script.tracker_stall_s * 1e6)) : 0;
    const k4a_depth_mode_t mode = d.config.depth_mode;
    const auto frame = static_cast<std::uint32_t>(i);
    if (mode != K4A_DEPTH_MODE_OFF && mode != K4A_DEPTH_MODE_PASSIVE_IR) {
      capture->depth =
          DeviceImage(K4A_IMAGE_FORMAT_DEPTH16, mode, capture->device_timestamp_us, capture->device, frame);
    }
    if (mode != K4A_DEPTH_MODE_OFF) {
      capture->ir =
          DeviceImage(K4A_IMAGE_FORMAT_IR16, mode, capture->device_timestamp_us, capture->device, frame);
    }
    if (d.config.color_resolution != K4A_COLOR_RESOLUTION_OFF) {
      // Colour and depth of one capture differ by the depth delay, as on the device.
      const std::int64_t color_us = static_cast<std::int64_t>(capture->device_timestamp_us) -
                                    static_cast<std::int64_t>(d.config.depth_delay_off_color_usec);
      capture->color = DeviceColorImage(d.config.color_format,
                                        d.config.color_resolution,
                                        static_cast<std::uint64_t>(std::max<std::int64_t>(color_us, 0)),
                                        capture->device);
    }
    *capture_handle = capture;
    return due;
  });
}

KINMOCAP_STANDIN_EXPORT k4a_wait_result_t k4a_device_get_imu_sample(k4a_device_t device_handle,
                                                                    k4a_imu_sample_t* imu_sample,
                                                                    std::int32_t timeout_in_ms) {
  if (imu_sample == nullptr) return K4A_WAIT_RESULT_FAILED;
  return WaitForItem(device_handle, timeout_in_ms, true, [&](Rig& rig, Device& d, std::int64_t now) {
    if (d.script.imu_rate_hz <= 0) return INT64_MAX;
    const double period_us = 1e6 / d.script.imu_rate_hz;
    // The SDK keeps about a second of samples: a reader further behind loses the oldest.
    const std::int64_t kept = static_cast<std::int64_t>(d.script.imu_rate_hz);
    const std::int64_t newest =
        static_cast<std::int64_t>(static_cast<double>(now - d.imu_start_host_us) / period_us);
    if (newest - d.next_imu > kept) d.next_imu = newest - kept;
    const std::int64_t due =
        d.imu_start_host_us +
        static_cast<std::int64_t>(std::llround(static_cast<double>(d.next_imu) * period_us));
    if (due > now) return due;
    ++d.next_imu;
    const auto noise = [&] {
      d.noise = d.noise * 1664525u + 1013904223u;
      return (static_cast<float>(d.noise >> 8) / 16777216.0f - 0.5f) * 0.02f;
    };
    const std::int64_t timestamp_us = rig.chain_start_us >= 0
                                          ? rig.chain_first_ts_us + (due - rig.chain_start_us) +
                                                (d.replugged ? d.script.replug_clock_jump_us : 0)
                                          : due - d.start_host_us;
    imu_sample->temperature = 30.0f;
    imu_sample->acc_sample.xyz = {-9.81f + noise(), noise(), noise()};
    imu_sample->acc_timestamp_usec = static_cast<std::uint64_t>(std::max<std::int64_t>(timestamp_us, 0));
    imu_sample->gyro_sample.xyz = {noise() * 0.1f, noise() * 0.1f, noise() * 0.1f};
    imu_sample->gyro_timestamp_usec = imu_sample->acc_timestamp_usec;
    return due;
  });
}

KINMOCAP_STANDIN_EXPORT void k4a_capture_release(k4a_capture_t capture_handle) {
  if (capture_handle == nullptr) return;
  Release(capture_handle->depth);
  Release(capture_handle->ir);
  Release(capture_handle->color);
  delete capture_handle;
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_capture_create(k4a_capture_t* capture_handle) {
  if (capture_handle == nullptr) return K4A_RESULT_FAILED;
  auto* capture = new k4a_capture_s();
  capture->device = kCallerCapture;
  *capture_handle = capture;
  return K4A_RESULT_SUCCEEDED;
}

namespace {
k4a_image_t Get(k4a_image_t image) {
  Reference(image);
  return image;
}
void Set(k4a_image_t& slot, k4a_image_t image) {
  Reference(image);
  Release(slot);
  slot = image;
}
}  // namespace

KINMOCAP_STANDIN_EXPORT k4a_image_t k4a_capture_get_depth_image(k4a_capture_t capture_handle) {
  return capture_handle == nullptr ? nullptr : Get(capture_handle->depth);
}
KINMOCAP_STANDIN_EXPORT k4a_image_t k4a_capture_get_ir_image(k4a_capture_t capture_handle) {
  return capture_handle == nullptr ? nullptr : Get(capture_handle->ir);
}
KINMOCAP_STANDIN_EXPORT k4a_image_t k4a_capture_get_color_image(k4a_capture_t capture_handle) {
  return capture_handle == nullptr ? nullptr : Get(capture_handle->color);
}
KINMOCAP_STANDIN_EXPORT void k4a_capture_set_depth_image(k4a_capture_t capture_handle,
                                                         k4a_image_t image_handle) {
  if (capture_handle != nullptr) Set(capture_handle->depth, image_handle);
}
KINMOCAP_STANDIN_EXPORT void k4a_capture_set_ir_image(k4a_capture_t capture_handle,
                                                      k4a_image_t image_handle) {
  if (capture_handle != nullptr) Set(capture_handle->ir, image_handle);
}
KINMOCAP_STANDIN_EXPORT void k4a_capture_set_color_image(k4a_capture_t capture_handle,
                                                         k4a_image_t image_handle) {
  if (capture_handle != nullptr) Set(capture_handle->color, image_handle);
}

// The SDK's formats with a fixed layout: bytes per pixel of the first plane (NV12: a half-height UV plane
// follows); 0: no fixed layout (MJPG, CUSTOM: k4a_image_create_from_buffer only).
KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_image_create(k4a_image_format_t format,
                                                      int width_pixels,
                                                      int height_pixels,
                                                      int stride_bytes,
                                                      k4a_image_t* image_handle) {
  if (image_handle == nullptr || width_pixels <= 0 || height_pixels <= 0 || stride_bytes < 0 ||
      width_pixels > 16384 || height_pixels > 16384) {
    return K4A_RESULT_FAILED;
  }
  int pixel_bytes = 0;
  switch (format) {
    case K4A_IMAGE_FORMAT_COLOR_NV12:
    case K4A_IMAGE_FORMAT_CUSTOM8:
      pixel_bytes = 1;
      break;
    case K4A_IMAGE_FORMAT_COLOR_YUY2:
    case K4A_IMAGE_FORMAT_DEPTH16:
    case K4A_IMAGE_FORMAT_IR16:
    case K4A_IMAGE_FORMAT_CUSTOM16:
      pixel_bytes = 2;
      break;
    case K4A_IMAGE_FORMAT_COLOR_BGRA32:
      pixel_bytes = 4;
      break;
    default:
      return K4A_RESULT_FAILED;
  }
  const int stride = stride_bytes == 0 ? pixel_bytes * width_pixels : stride_bytes;
  if (stride < pixel_bytes * width_pixels) return K4A_RESULT_FAILED;
  std::size_t size = static_cast<std::size_t>(stride) * static_cast<std::size_t>(height_pixels);
  if (format == K4A_IMAGE_FORMAT_COLOR_NV12) size += size / 2;
  k4a_image_t image = NewImage(format, width_pixels, height_pixels, stride, size);
  image->buffer.resize(size);
  *image_handle = image;
  return K4A_RESULT_SUCCEEDED;
}

// Any format; the buffer must hold stride * height bytes when the stride is given.
KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_image_create_from_buffer(k4a_image_format_t format,
                                                                  int width_pixels,
                                                                  int height_pixels,
                                                                  int stride_bytes,
                                                                  std::uint8_t* buffer,
                                                                  std::size_t buffer_size,
                                                                  k4a_memory_destroy_cb_t* buffer_release_cb,
                                                                  void* buffer_release_cb_context,
                                                                  k4a_image_t* image_handle) {
  if (image_handle == nullptr || buffer == nullptr || buffer_size == 0 || width_pixels <= 0 ||
      height_pixels <= 0 || stride_bytes < 0 || format < K4A_IMAGE_FORMAT_COLOR_MJPG ||
      format > K4A_IMAGE_FORMAT_CUSTOM ||
      static_cast<std::size_t>(stride_bytes) * static_cast<std::size_t>(height_pixels) > buffer_size) {
    return K4A_RESULT_FAILED;
  }
  k4a_image_t image = NewImage(format, width_pixels, height_pixels, stride_bytes, buffer_size);
  image->external = buffer;
  image->release_cb = buffer_release_cb;
  image->release_context = buffer_release_cb_context;
  *image_handle = image;
  return K4A_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT std::uint8_t* k4a_image_get_buffer(k4a_image_t image_handle) {
  return image_handle == nullptr ? nullptr : Pixels(*image_handle);
}
KINMOCAP_STANDIN_EXPORT std::size_t k4a_image_get_size(k4a_image_t image_handle) {
  if (image_handle == nullptr) return 0;
  // A device's MJPG image: its size is the JPEG's, known once made.
  if (!image_handle->rendered && image_handle->format == K4A_IMAGE_FORMAT_COLOR_MJPG) Pixels(*image_handle);
  return image_handle->size;
}
KINMOCAP_STANDIN_EXPORT k4a_image_format_t k4a_image_get_format(k4a_image_t image_handle) {
  return image_handle == nullptr ? K4A_IMAGE_FORMAT_CUSTOM : image_handle->format;
}
KINMOCAP_STANDIN_EXPORT int k4a_image_get_width_pixels(k4a_image_t image_handle) {
  return image_handle == nullptr ? 0 : image_handle->width;
}
KINMOCAP_STANDIN_EXPORT int k4a_image_get_height_pixels(k4a_image_t image_handle) {
  return image_handle == nullptr ? 0 : image_handle->height;
}
KINMOCAP_STANDIN_EXPORT int k4a_image_get_stride_bytes(k4a_image_t image_handle) {
  return image_handle == nullptr ? 0 : image_handle->stride;
}

KINMOCAP_STANDIN_EXPORT std::uint64_t k4a_image_get_device_timestamp_usec(k4a_image_t image_handle) {
  return image_handle == nullptr ? 0 : image_handle->device_timestamp_us;
}
KINMOCAP_STANDIN_EXPORT void k4a_image_set_device_timestamp_usec(k4a_image_t image_handle,
                                                                 std::uint64_t timestamp_usec) {
  if (image_handle != nullptr) image_handle->device_timestamp_us = timestamp_usec;
}

KINMOCAP_STANDIN_EXPORT void k4a_image_release(k4a_image_t image_handle) { Release(image_handle); }

// Accepts a blob that looks like the SDK's calibration JSON (non-empty, with "CalibrationInformation");
// fills what k4a_device_get_calibration fills.
KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_calibration_get_from_raw(char* raw_calibration,
                                                                  std::size_t raw_calibration_size,
                                                                  k4a_depth_mode_t depth_mode,
                                                                  k4a_color_resolution_t color_resolution,
                                                                  k4a_calibration_t* calibration) {
  if (raw_calibration == nullptr || raw_calibration_size == 0 || calibration == nullptr ||
      !ValidModes(depth_mode, color_resolution)) {
    return K4A_RESULT_FAILED;
  }
  const std::string raw(raw_calibration, strnlen(raw_calibration, raw_calibration_size));
  const bool ok = raw.find("\"CalibrationInformation\"") != std::string::npos;
  LogLine(std::string("k4a_calibration_get_from_raw size=") + std::to_string(raw_calibration_size) +
          " depth_mode=" + std::to_string(depth_mode) + " color_resolution=" +
          std::to_string(color_resolution) + " result=" + (ok ? "SUCCEEDED" : "FAILED"));
  if (!ok) return K4A_RESULT_FAILED;
  FillCalibration(depth_mode, color_resolution, calibration);
  return K4A_RESULT_SUCCEEDED;
}

}  // extern "C"
