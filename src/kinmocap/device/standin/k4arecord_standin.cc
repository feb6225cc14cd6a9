// A STAND-IN for the Azure Kinect Sensor SDK's libk4arecord.so.1.4, written by kinmocap for its tests and for
// trying `kinmocap capture --record-raw` without hardware: NOT Microsoft's library. It implements the record
// functions of device/k4arecord_types.h with the SDK's rules and writes a real Matroska file with FFmpeg's
// libavformat (its Matroska muxer), in the layout of a k4arecorder recording that kinmocap's MkvReader
// (io/mkv_reader.h) reads back (docs/formats.md "Azure Kinect recordings", docs/live.md "Raw recording"):
//   - global tags K4A_DEVICE_SERIAL_NUMBER (k4a_device_get_serialnum), K4A_WIRED_SYNC_MODE,
//   K4A_DEPTH_DELAY_NS
//     (colour and depth on, as the SDK), K4A_SUBORDINATE_DELAY_NS (subordinates), K4A_COLOR_FIRMWARE_VERSION
//     / K4A_DEPTH_FIRMWARE_VERSION (k4a_device_get_version), K4A_COLOR_MODE ("<FORMAT>_<RES>", e.g.
//     "MJPG_720P", or "OFF"), K4A_START_OFFSET_NS, and every k4a_record_add_tag tag;
//   - the calibration.json attachment (k4a_device_get_raw_calibration without its NUL), tag
//   K4A_CALIBRATION_FILE;
//   - with the colour camera on, a COLOR track (tag K4A_COLOR_TRACK) of the configured resolution: MJPG as
//     an MJPEG track, one JPEG per block; BGRA32, NV12, YUY2 raw with their FourCC "BGRA", "NV12", "YUY2"
//     (packed rows), one block per capture with a colour image, at the colour image's timestamp;
//   - DEPTH and IR tracks ("b16g": 16-bit big-endian, as k4arecorder stores them; the API's images are
//     little-endian) of the configured depth mode, tagged K4A_DEPTH_TRACK / K4A_IR_TRACK, K4A_DEPTH_MODE,
//     K4A_IR_MODE (PASSIVE_IR: IR only, K4A_DEPTH_MODE global);
//   - with k4a_record_add_imu_track, an IMU track (subtitle type, tags K4A_IMU_TRACK, K4A_IMU_MODE "ON"): one
//     block per sample, 40 bytes little-endian: u64 acc_timestamp_ns, f32 acc[3], u64 gyro_timestamp_ns,
//     f32 gyro[3].
// Differences from the real library, by design:
//   - Block times are whole milliseconds (libavformat's Matroska muxer uses a TimecodeScale of 1 ms; the SDK
//     uses 1 µs). K4A_START_OFFSET_NS is the first capture's earliest image timestamp exactly (its depth
//     timestamp, or its colour timestamp when the depth delay puts colour first), so that image reads back
//     exactly and every other image's timestamp within 0.5 ms (rounded to the ms). IMU samples keep their
//     exact timestamps in their payload.
//   - The Matroska header is written when the first capture arrives (k4a_record_write_header only checks and
//     changes the state), because K4A_START_OFFSET_NS must be known then. IMU samples before the first
//     capture are not kept; an IMU sample that arrives after a later capture was written gets that block time
//     (its own timestamp is in its payload); IMU samples more than one frame period after the last capture
//     are not kept at k4a_record_close, so that the file's duration ends with its video, as a reader expects.
//   - The colour images of the stand-in libk4a are one uniform grey image per device (its MJPG one cached
//     JPEG), not real pictures: the recorder writes whatever colour image a capture has.
//   - The IMU track's CodecID is "S_TEXT/UTF8" (libavformat writes no other codec for a subtitle track; the
//     SDK writes "S_K4A/IMU"); MkvReader finds it by its K4A_IMU_TRACK tag.
// Validation as the SDK: a null path, device or handle fails; k4a_record_create fails for a dead device
// handle, a depth mode or colour resolution out of range, the colour camera on with a format that is not a
// colour format, or a file it cannot create; tags and the IMU track only before the header
// (and the IMU track once); captures and IMU samples only after it (IMU samples only with the IMU track); a
// capture without a depth or IR image of the configured mode, a depth / IR image whose format, size or stride
// do not match the configured depth mode, a colour image whose format or size do not match the configured
// colour format and resolution (or an empty one), or a capture earlier than the first one fails (a capture
// without a colour image is written without one); a write after a failed muxer write fails. The caller
// serializes the calls on one handle (as the SDK requires); no threads here. Every call is appended to
// $KINMOCAP_K4A_STANDIN_LOG through the stand-in libk4a's kinmocap_standin_log, one line with its arguments
// and result, except successful k4a_record_write_imu_sample calls (up to 1600 a second), which
// k4a_record_close counts in its line. Built as libk4arecord.so.1.4 (the real SONAME) in build/standin/,
// linked against the stand-in libk4a as the real one is linked against libk4a.so.1.4, and against FFmpeg's
// shared libraries; never installed.
#include "kinmocap/device/k4arecord_types.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/dict.h>
#include <libavutil/mem.h>
}

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <deque>
#include <string>
#include <utility>
#include <vector>

using namespace kinmocap::k4a;

#define KINMOCAP_STANDIN_EXPORT __attribute__((visibility("default")))

// From the stand-in libk4a (the record library is linked against libk4a, as the SDK's is).
extern "C" {
void kinmocap_standin_log(const char* line);
k4a_buffer_result_t k4a_device_get_serialnum(k4a_device_t, char*, std::size_t*);
k4a_result_t k4a_device_get_version(k4a_device_t, k4a_hardware_version_t*);
k4a_buffer_result_t k4a_device_get_raw_calibration(k4a_device_t, std::uint8_t*, std::size_t*);
k4a_image_t k4a_capture_get_depth_image(k4a_capture_t);
k4a_image_t k4a_capture_get_ir_image(k4a_capture_t);
k4a_image_t k4a_capture_get_color_image(k4a_capture_t);
std::uint8_t* k4a_image_get_buffer(k4a_image_t);
std::size_t k4a_image_get_size(k4a_image_t);
k4a_image_format_t k4a_image_get_format(k4a_image_t);
int k4a_image_get_width_pixels(k4a_image_t);
int k4a_image_get_height_pixels(k4a_image_t);
int k4a_image_get_stride_bytes(k4a_image_t);
std::uint64_t k4a_image_get_device_timestamp_usec(k4a_image_t);
void k4a_image_release(k4a_image_t);
}

struct kinmocap::k4a::k4a_record_s {
  std::string path, serial, calibration, color_firmware, depth_firmware;
  k4a_device_configuration_t config{};
  std::vector<std::pair<std::string, std::string>> tags;
  bool imu_track = false, header = false, muxing = false, failed = false;
  AVFormatContext* format = nullptr;
  int color_stream = -1, depth_stream = -1, ir_stream = -1, imu_stream = -1;
  std::int64_t start_us = -1;        // the first capture's device timestamp; -1: none yet
  std::int64_t last_video_ms = -1;   // block time of the last capture written
  std::int64_t last_written_ms = 0;  // block time of the last block written (blocks go in time order)
  std::deque<k4a_imu_sample_t> imu;  // samples waiting for a capture at or after them
  std::int64_t captures = 0, imu_written = 0, imu_not_kept = 0;
};

namespace {

constexpr int kDepthSize[6][2] = {{0, 0}, {320, 288}, {640, 576}, {512, 512}, {1024, 1024}, {1024, 1024}};
constexpr int kColorSize[7][2] = {
    {0, 0}, {1280, 720}, {1920, 1080}, {2560, 1440}, {2048, 1536}, {3840, 2160}, {4096, 3072}};
constexpr std::size_t kImuSampleBytes = 40;
constexpr std::size_t kMaxPendingImu = 16384;

const char* ResultName(k4a_result_t result) {
  return result == K4A_RESULT_SUCCEEDED ? "SUCCEEDED" : "FAILED";
}

k4a_result_t Logged(k4a_result_t result, const std::string& line) {
  kinmocap_standin_log((line + " result=" + ResultName(result)).c_str());
  return result;
}

std::string Serial(const k4a_record_s* r) { return r == nullptr ? "-" : r->serial; }

bool HasDepthTrack(const k4a_device_configuration_t& c) {
  return c.depth_mode != K4A_DEPTH_MODE_OFF && c.depth_mode != K4A_DEPTH_MODE_PASSIVE_IR;
}
bool HasIrTrack(const k4a_device_configuration_t& c) { return c.depth_mode != K4A_DEPTH_MODE_OFF; }
bool HasColorTrack(const k4a_device_configuration_t& c) {
  return c.color_resolution != K4A_COLOR_RESOLUTION_OFF;
}

// The colour format's name in K4A_COLOR_MODE (the FourCC of the raw ones); null: not a colour format.
const char* ColorFormatTag(k4a_image_format_t format) {
  switch (format) {
    case K4A_IMAGE_FORMAT_COLOR_MJPG:
      return "MJPG";
    case K4A_IMAGE_FORMAT_COLOR_NV12:
      return "NV12";
    case K4A_IMAGE_FORMAT_COLOR_YUY2:
      return "YUY2";
    case K4A_IMAGE_FORMAT_COLOR_BGRA32:
      return "BGRA";
    default:
      return nullptr;
  }
}

const char* ColorResolutionTag(k4a_color_resolution_t resolution) {
  switch (resolution) {
    case K4A_COLOR_RESOLUTION_720P:
      return "720P";
    case K4A_COLOR_RESOLUTION_1080P:
      return "1080P";
    case K4A_COLOR_RESOLUTION_1440P:
      return "1440P";
    case K4A_COLOR_RESOLUTION_1536P:
      return "1536P";
    case K4A_COLOR_RESOLUTION_2160P:
      return "2160P";
    case K4A_COLOR_RESOLUTION_3072P:
      return "3072P";
    default:
      return "OFF";
  }
}

// K4A_COLOR_MODE: "<FORMAT>_<RES>" ("MJPG_720P"), "OFF" without colour.
std::string ColorModeTag(const k4a_device_configuration_t& c) {
  if (!HasColorTrack(c)) return "OFF";
  return std::string(ColorFormatTag(c.color_format)) + "_" + ColorResolutionTag(c.color_resolution);
}

// Bytes of a raw colour block, rows packed (0 for MJPG: the JPEG's size).
std::size_t RawColorBytes(k4a_image_format_t format, int width, int height) {
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  return format == K4A_IMAGE_FORMAT_COLOR_NV12     ? pixels + pixels / 2
         : format == K4A_IMAGE_FORMAT_COLOR_YUY2   ? 2 * pixels
         : format == K4A_IMAGE_FORMAT_COLOR_BGRA32 ? 4 * pixels
                                                   : 0;
}
// Bytes of one packed row of a raw colour format (NV12: of either plane).
int RawColorRowBytes(k4a_image_format_t format, int width) {
  return format == K4A_IMAGE_FORMAT_COLOR_YUY2     ? 2 * width
         : format == K4A_IMAGE_FORMAT_COLOR_BGRA32 ? 4 * width
                                                   : width;
}

const char* DepthModeTag(k4a_depth_mode_t mode) {
  switch (mode) {
    case K4A_DEPTH_MODE_NFOV_2X2BINNED:
      return "NFOV_2X2BINNED";
    case K4A_DEPTH_MODE_NFOV_UNBINNED:
      return "NFOV_UNBINNED";
    case K4A_DEPTH_MODE_WFOV_2X2BINNED:
      return "WFOV_2X2BINNED";
    case K4A_DEPTH_MODE_WFOV_UNBINNED:
      return "WFOV_UNBINNED";
    case K4A_DEPTH_MODE_PASSIVE_IR:
      return "PASSIVE_IR";
    default:
      return "OFF";
  }
}

const char* SyncModeTag(k4a_wired_sync_mode_t mode) {
  return mode == K4A_WIRED_SYNC_MODE_MASTER        ? "MASTER"
         : mode == K4A_WIRED_SYNC_MODE_SUBORDINATE ? "SUBORDINATE"
                                                   : "STANDALONE";
}

int Fps(k4a_fps_t fps) {
  return fps == K4A_FRAMES_PER_SECOND_5 ? 5 : fps == K4A_FRAMES_PER_SECOND_15 ? 15 : 30;
}

std::string Version(const k4a_version_t& v) {
  return std::to_string(v.major) + "." + std::to_string(v.minor) + "." + std::to_string(v.iteration);
}

// A device's buffer result as a string: probe the size, then read (the SDK's size protocol).
template <typename Read>
bool ReadBuffer(Read read, std::string* out) {
  std::size_t size = 0;
  if (read(nullptr, &size) != K4A_BUFFER_RESULT_TOO_SMALL || size == 0 || size > (64u << 20)) return false;
  std::string bytes(size, '\0');
  if (read(bytes.data(), &size) != K4A_BUFFER_RESULT_SUCCEEDED) return false;
  bytes.resize(std::min(bytes.size(), bytes.find('\0')));
  *out = std::move(bytes);
  return true;
}

void SetTag(AVDictionary** dictionary, const char* name, const std::string& value) {
  av_dict_set(dictionary, name, value.c_str(), 0);
}

AVStream* AddB16gTrack(AVFormatContext* format, const k4a_device_configuration_t& c, const char* name) {
  AVStream* stream = avformat_new_stream(format, nullptr);
  if (stream == nullptr) return nullptr;
  stream->codecpar->codec_type = AVMEDIA_TYPE_VIDEO;
  stream->codecpar->codec_id = AV_CODEC_ID_RAWVIDEO;
  stream->codecpar->codec_tag = MKTAG('b', '1', '6', 'g');
  stream->codecpar->format = AV_PIX_FMT_GRAY16BE;
  stream->codecpar->width = kDepthSize[c.depth_mode][0];
  stream->codecpar->height = kDepthSize[c.depth_mode][1];
  stream->time_base = AVRational{1, 1000};
  stream->avg_frame_rate = AVRational{Fps(c.camera_fps), 1};
  av_dict_set(&stream->metadata, "title", name, 0);
  return stream;
}

// The COLOR track as k4arecorder stores each format: MJPG as MJPEG, the others raw with their FourCC.
AVStream* AddColorTrack(AVFormatContext* format, const k4a_device_configuration_t& c) {
  AVStream* stream = avformat_new_stream(format, nullptr);
  if (stream == nullptr) return nullptr;
  AVCodecParameters* par = stream->codecpar;
  par->codec_type = AVMEDIA_TYPE_VIDEO;
  switch (c.color_format) {
    case K4A_IMAGE_FORMAT_COLOR_MJPG:
      par->codec_id = AV_CODEC_ID_MJPEG;
      par->format = AV_PIX_FMT_YUVJ420P;
      break;
    case K4A_IMAGE_FORMAT_COLOR_NV12:
      par->codec_id = AV_CODEC_ID_RAWVIDEO;
      par->codec_tag = MKTAG('N', 'V', '1', '2');
      par->format = AV_PIX_FMT_NV12;
      break;
    case K4A_IMAGE_FORMAT_COLOR_YUY2:
      par->codec_id = AV_CODEC_ID_RAWVIDEO;
      par->codec_tag = MKTAG('Y', 'U', 'Y', '2');
      par->format = AV_PIX_FMT_YUYV422;
      break;
    default:
      par->codec_id = AV_CODEC_ID_RAWVIDEO;
      par->codec_tag = MKTAG('B', 'G', 'R', 'A');
      par->format = AV_PIX_FMT_BGRA;
      break;
  }
  par->width = kColorSize[c.color_resolution][0];
  par->height = kColorSize[c.color_resolution][1];
  stream->time_base = AVRational{1, 1000};
  stream->avg_frame_rate = AVRational{Fps(c.camera_fps), 1};
  av_dict_set(&stream->metadata, "title", "COLOR", 0);
  return stream;
}

// The Matroska header: tracks, tags, the attachment; K4A_START_OFFSET_NS = start_us.
bool BeginMuxing(k4a_record_s& r) {
  AVFormatContext* f = r.format;
  f->flags |= AVFMT_FLAG_BITEXACT;  // track UIDs 1, 2, ... (the K4A_*_TRACK tags name them), no dates
  f->strict_std_compliance = FF_COMPLIANCE_EXPERIMENTAL;  // raw video in VFW mode
  const k4a_device_configuration_t& c = r.config;
  SetTag(&f->metadata, "K4A_DEVICE_SERIAL_NUMBER", r.serial);
  SetTag(&f->metadata, "K4A_WIRED_SYNC_MODE", SyncModeTag(c.wired_sync_mode));
  if (c.wired_sync_mode == K4A_WIRED_SYNC_MODE_SUBORDINATE) {
    SetTag(&f->metadata,
           "K4A_SUBORDINATE_DELAY_NS",
           std::to_string(static_cast<std::int64_t>(c.subordinate_delay_off_master_usec) * 1000));
  }
  if (c.depth_mode != K4A_DEPTH_MODE_OFF && c.color_resolution != K4A_COLOR_RESOLUTION_OFF) {
    SetTag(&f->metadata,
           "K4A_DEPTH_DELAY_NS",
           std::to_string(static_cast<std::int64_t>(c.depth_delay_off_color_usec) * 1000));
  }
  SetTag(&f->metadata, "K4A_COLOR_FIRMWARE_VERSION", r.color_firmware);
  SetTag(&f->metadata, "K4A_DEPTH_FIRMWARE_VERSION", r.depth_firmware);
  SetTag(&f->metadata, "K4A_COLOR_MODE", ColorModeTag(c));
  SetTag(&f->metadata, "K4A_START_OFFSET_NS", std::to_string(r.start_us * 1000));
  for (const auto& [name, value] : r.tags) SetTag(&f->metadata, name.c_str(), value);
  int uid = 0;
  if (HasColorTrack(c)) {
    AVStream* s = AddColorTrack(f, c);
    if (s == nullptr) return false;
    SetTag(&s->metadata, "K4A_COLOR_TRACK", std::to_string(++uid));
    r.color_stream = s->index;
  }
  if (HasDepthTrack(c)) {
    AVStream* s = AddB16gTrack(f, c, "DEPTH");
    if (s == nullptr) return false;
    SetTag(&s->metadata, "K4A_DEPTH_TRACK", std::to_string(++uid));
    SetTag(&s->metadata, "K4A_DEPTH_MODE", DepthModeTag(c.depth_mode));
    r.depth_stream = s->index;
  } else if (c.depth_mode == K4A_DEPTH_MODE_PASSIVE_IR) {
    SetTag(&f->metadata, "K4A_DEPTH_MODE", DepthModeTag(c.depth_mode));
  }
  if (HasIrTrack(c)) {
    AVStream* s = AddB16gTrack(f, c, "IR");
    if (s == nullptr) return false;
    SetTag(&s->metadata, "K4A_IR_TRACK", std::to_string(++uid));
    SetTag(&s->metadata, "K4A_IR_MODE", c.depth_mode == K4A_DEPTH_MODE_PASSIVE_IR ? "PASSIVE" : "ACTIVE");
    r.ir_stream = s->index;
  }
  if (r.imu_track) {
    AVStream* s = avformat_new_stream(f, nullptr);
    if (s == nullptr) return false;
    s->codecpar->codec_type = AVMEDIA_TYPE_SUBTITLE;
    s->codecpar->codec_id = AV_CODEC_ID_SUBRIP;
    s->time_base = AVRational{1, 1000};
    av_dict_set(&s->metadata, "title", "IMU", 0);
    SetTag(&s->metadata, "K4A_IMU_TRACK", std::to_string(++uid));
    SetTag(&s->metadata, "K4A_IMU_MODE", "ON");
    r.imu_stream = s->index;
  }
  if (!r.calibration.empty()) {
    AVStream* s = avformat_new_stream(f, nullptr);
    if (s == nullptr) return false;
    s->codecpar->codec_type = AVMEDIA_TYPE_ATTACHMENT;
    s->codecpar->extradata =
        static_cast<std::uint8_t*>(av_mallocz(r.calibration.size() + AV_INPUT_BUFFER_PADDING_SIZE));
    if (s->codecpar->extradata == nullptr) return false;
    std::memcpy(s->codecpar->extradata, r.calibration.data(), r.calibration.size());
    s->codecpar->extradata_size = static_cast<int>(r.calibration.size());
    av_dict_set(&s->metadata, "filename", "calibration.json", 0);
    av_dict_set(&s->metadata, "mimetype", "application/octet-stream", 0);
    av_dict_set(&s->metadata, "K4A_CALIBRATION_FILE", "calibration.json", 0);
  }
  AVDictionary* options = nullptr;
  av_dict_set(&options, "allow_raw_vfw", "1", 0);
  // Clusters of at most 32 ms, as k4arecorder writes them (also keeps the muxer's cluster buffer small), and
  // no CRC-32 elements (k4arecorder writes none).
  av_dict_set(&options, "cluster_time_limit", "32", 0);
  av_dict_set(&options, "write_crc32", "0", 0);
  const bool ok = avformat_write_header(f, &options) >= 0;
  av_dict_free(&options);
  r.muxing = ok;
  return ok;
}

// One block of `size` bytes that fill(data) writes, at time_ms.
template <typename Fill>
bool WriteBlock(k4a_record_s& r,
                int stream,
                std::int64_t time_ms,
                std::int64_t duration_ms,
                std::size_t size,
                Fill fill) {
  AVPacket* packet = av_packet_alloc();
  if (packet == nullptr || av_new_packet(packet, static_cast<int>(size)) < 0) {
    av_packet_free(&packet);
    return false;
  }
  fill(packet->data);
  packet->stream_index = stream;
  const AVRational ms{1, 1000};
  const AVRational base = r.format->streams[stream]->time_base;
  packet->pts = packet->dts = av_rescale_q(time_ms, ms, base);
  packet->duration = av_rescale_q(duration_ms, ms, base);
  packet->flags |= AV_PKT_FLAG_KEY;
  const bool ok = av_write_frame(r.format, packet) >= 0;
  av_packet_free(&packet);
  if (ok) r.last_written_ms = std::max(r.last_written_ms, time_ms);
  return ok;
}

std::int64_t BlockMs(const k4a_record_s& r, std::int64_t timestamp_us) {
  return std::llround(static_cast<double>(timestamp_us - r.start_us) / 1000.0);
}

// Writes the waiting IMU samples whose block time is at most `until_ms` (in time order: never before the last
// block written).
bool WriteImu(k4a_record_s& r, std::int64_t until_ms) {
  while (!r.imu.empty()) {
    const k4a_imu_sample_t s = r.imu.front();
    const std::int64_t ms = BlockMs(r, static_cast<std::int64_t>(s.acc_timestamp_usec));
    if (ms > until_ms) break;
    r.imu.pop_front();
    const std::uint64_t acc_ns = s.acc_timestamp_usec * 1000, gyro_ns = s.gyro_timestamp_usec * 1000;
    const auto fill = [&](std::uint8_t* block) {
      std::memcpy(block, &acc_ns, 8);
      std::memcpy(block + 8, s.acc_sample.v, 12);
      std::memcpy(block + 20, &gyro_ns, 8);
      std::memcpy(block + 28, s.gyro_sample.v, 12);
    };
    if (!WriteBlock(r, r.imu_stream, std::max(ms, r.last_written_ms), 1, kImuSampleBytes, fill)) return false;
    ++r.imu_written;
  }
  return true;
}

// Why an image of a track does not fit the configuration ("" when it fits).
std::string ImageProblem(k4a_image_t image, k4a_image_format_t format, const k4a_device_configuration_t& c) {
  const int width = kDepthSize[c.depth_mode][0], height = kDepthSize[c.depth_mode][1];
  if (image == nullptr) return "missing";
  if (k4a_image_get_format(image) != format) return "format " + std::to_string(k4a_image_get_format(image));
  const int w = k4a_image_get_width_pixels(image), h = k4a_image_get_height_pixels(image);
  const int stride = k4a_image_get_stride_bytes(image);
  if (w != width || h != height) {
    return std::to_string(w) + "x" + std::to_string(h) + ", the mode is " + std::to_string(width) + "x" +
           std::to_string(height);
  }
  if (stride < 2 * w || k4a_image_get_size(image) < static_cast<std::size_t>(stride) * h)
    return "stride or size too small";
  return "";
}

// Why a colour image does not fit the configured colour format and resolution ("" when it fits).
std::string ColorImageProblem(k4a_image_t image, const k4a_device_configuration_t& c) {
  const int width = kColorSize[c.color_resolution][0], height = kColorSize[c.color_resolution][1];
  const k4a_image_format_t format = k4a_image_get_format(image);
  if (format != c.color_format) return "format " + std::to_string(format);
  const int w = k4a_image_get_width_pixels(image), h = k4a_image_get_height_pixels(image);
  if (w != width || h != height) {
    return std::to_string(w) + "x" + std::to_string(h) + ", the resolution is " + std::to_string(width) +
           "x" + std::to_string(height);
  }
  const std::size_t size = k4a_image_get_size(image);
  if (format == K4A_IMAGE_FORMAT_COLOR_MJPG) return size == 0 ? "empty" : "";
  const int stride = k4a_image_get_stride_bytes(image);
  const std::size_t rows = format == K4A_IMAGE_FORMAT_COLOR_NV12 ? static_cast<std::size_t>(h) * 3 / 2 : h;
  if (stride < RawColorRowBytes(format, w) || size < static_cast<std::size_t>(stride) * rows)
    return "stride or size too small";
  return "";
}

// A colour image's bytes into its block: the JPEG as it is, raw formats with packed rows.
void ToColorBlock(k4a_image_t image, std::uint8_t* out) {
  const k4a_image_format_t format = k4a_image_get_format(image);
  const std::uint8_t* pixels = k4a_image_get_buffer(image);
  if (format == K4A_IMAGE_FORMAT_COLOR_MJPG) {
    std::memcpy(out, pixels, k4a_image_get_size(image));
    return;
  }
  const int w = k4a_image_get_width_pixels(image), h = k4a_image_get_height_pixels(image);
  const int stride = k4a_image_get_stride_bytes(image);
  const auto row_bytes = static_cast<std::size_t>(RawColorRowBytes(format, w));
  const int rows = format == K4A_IMAGE_FORMAT_COLOR_NV12 ? h + h / 2 : h;
  for (int y = 0; y < rows; ++y)
    std::memcpy(out + static_cast<std::size_t>(y) * row_bytes,
                pixels + static_cast<std::size_t>(y) * stride,
                row_bytes);
}

// A 16-bit image's pixels into its big-endian b16g block (width * height * 2 bytes at `out`).
void ToB16g(k4a_image_t image, std::uint8_t* out) {
  const int w = k4a_image_get_width_pixels(image), h = k4a_image_get_height_pixels(image);
  const int stride = k4a_image_get_stride_bytes(image);
  const std::uint8_t* pixels = k4a_image_get_buffer(image);
  std::vector<std::uint16_t> row(static_cast<std::size_t>(w));
  for (int y = 0; y < h; ++y) {
    std::memcpy(row.data(), pixels + static_cast<std::size_t>(y) * stride, row.size() * 2);
    for (std::uint16_t& v : row) v = __builtin_bswap16(v);
    std::memcpy(out + static_cast<std::size_t>(y) * w * 2, row.data(), row.size() * 2);
  }
}

}  // namespace

extern "C" {

// Marks this library as kinmocap's stand-in (device/k4arecord_library.h K4aRecordLibrary::is_standin).
KINMOCAP_STANDIN_EXPORT extern const char kinmocap_k4arecord_standin_marker[] =
    "kinmocap stand-in for libk4arecord 1.4: Matroska through libavformat";

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_record_create(const char* path,
                                                       k4a_device_t device,
                                                       const k4a_device_configuration_t device_config,
                                                       k4a_record_t* recording_handle) {
  const k4a_device_configuration_t& c = device_config;
  std::string line = std::string("k4a_record_create path=") + (path != nullptr ? path : "(null)");
  if (path == nullptr || *path == '\0' || device == nullptr || recording_handle == nullptr)
    return Logged(K4A_RESULT_FAILED, line + " serial=-");
  auto* r = new k4a_record_s();
  r->path = path;
  r->config = c;
  const bool read =
      ReadBuffer([&](char* data, std::size_t* size) { return k4a_device_get_serialnum(device, data, size); },
                 &r->serial);
  line += " serial=" + (read ? r->serial : std::string("-")) + " depth_mode=" + std::to_string(c.depth_mode) +
          " color_resolution=" + std::to_string(c.color_resolution) +
          " camera_fps=" + std::to_string(c.camera_fps) +
          " wired_sync_mode=" + std::to_string(c.wired_sync_mode) +
          " depth_delay_off_color_usec=" + std::to_string(c.depth_delay_off_color_usec) +
          " subordinate_delay_off_master_usec=" + std::to_string(c.subordinate_delay_off_master_usec);
  k4a_hardware_version_t version{};
  const bool valid = read && k4a_device_get_version(device, &version) == K4A_RESULT_SUCCEEDED &&
                     c.depth_mode >= K4A_DEPTH_MODE_OFF && c.depth_mode <= K4A_DEPTH_MODE_PASSIVE_IR &&
                     c.camera_fps >= K4A_FRAMES_PER_SECOND_5 && c.camera_fps <= K4A_FRAMES_PER_SECOND_30 &&
                     c.color_resolution >= K4A_COLOR_RESOLUTION_OFF &&
                     c.color_resolution <= K4A_COLOR_RESOLUTION_3072P &&
                     (!HasColorTrack(c) || ColorFormatTag(c.color_format) != nullptr);
  if (valid) {
    r->color_firmware = Version(version.rgb);
    r->depth_firmware = Version(version.depth);
    // A device without a raw calibration (the stand-in's environment mode) records none.
    (void)ReadBuffer(
        [&](char* data, std::size_t* size) {
          return k4a_device_get_raw_calibration(device, reinterpret_cast<std::uint8_t*>(data), size);
        },
        &r->calibration);
  }
  if (!valid || avformat_alloc_output_context2(&r->format, nullptr, "matroska", path) < 0 ||
      avio_open(&r->format->pb, path, AVIO_FLAG_WRITE) < 0) {
    if (r->format != nullptr) avformat_free_context(r->format);
    delete r;
    return Logged(K4A_RESULT_FAILED, line);
  }
  *recording_handle = r;
  return Logged(K4A_RESULT_SUCCEEDED, line);
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_record_add_tag(k4a_record_t recording_handle,
                                                        const char* name,
                                                        const char* value) {
  const std::string line = "k4a_record_add_tag serial=" + Serial(recording_handle) +
                           " name=" + (name != nullptr ? name : "(null)");
  if (recording_handle == nullptr || name == nullptr || *name == '\0' || value == nullptr ||
      recording_handle->header) {
    return Logged(K4A_RESULT_FAILED, line);
  }
  recording_handle->tags.emplace_back(name, value);
  return Logged(K4A_RESULT_SUCCEEDED, line);
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_record_add_imu_track(k4a_record_t recording_handle) {
  const std::string line = "k4a_record_add_imu_track serial=" + Serial(recording_handle);
  if (recording_handle == nullptr || recording_handle->header || recording_handle->imu_track)
    return Logged(K4A_RESULT_FAILED, line);
  recording_handle->imu_track = true;
  return Logged(K4A_RESULT_SUCCEEDED, line);
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_record_write_header(k4a_record_t recording_handle) {
  const std::string line = "k4a_record_write_header serial=" + Serial(recording_handle);
  if (recording_handle == nullptr || recording_handle->header) return Logged(K4A_RESULT_FAILED, line);
  recording_handle->header = true;  // the Matroska header follows with the first capture (see the top)
  return Logged(K4A_RESULT_SUCCEEDED, line);
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_record_write_capture(k4a_record_t recording_handle,
                                                              k4a_capture_t capture_handle) {
  std::string line = "k4a_record_write_capture serial=" + Serial(recording_handle);
  if (recording_handle == nullptr || capture_handle == nullptr || !recording_handle->header ||
      recording_handle->failed) {
    return Logged(K4A_RESULT_FAILED, line);
  }
  k4a_record_s& r = *recording_handle;
  k4a_image_t depth = HasDepthTrack(r.config) ? k4a_capture_get_depth_image(capture_handle) : nullptr;
  k4a_image_t ir = HasIrTrack(r.config) ? k4a_capture_get_ir_image(capture_handle) : nullptr;
  k4a_image_t color = HasColorTrack(r.config) ? k4a_capture_get_color_image(capture_handle) : nullptr;
  const auto release = [&] {
    k4a_image_release(depth);
    k4a_image_release(ir);
    k4a_image_release(color);
  };
  std::string problem;
  if (depth == nullptr && ir == nullptr) problem = "no depth or IR image";
  if (problem.empty() && depth != nullptr) {
    if (std::string why = ImageProblem(depth, K4A_IMAGE_FORMAT_DEPTH16, r.config); !why.empty())
      problem = "depth image " + why;
  }
  if (problem.empty() && ir != nullptr) {
    if (std::string why = ImageProblem(ir, K4A_IMAGE_FORMAT_IR16, r.config); !why.empty())
      problem = "IR image " + why;
  }
  if (problem.empty() && color != nullptr) {
    if (std::string why = ColorImageProblem(color, r.config); !why.empty()) problem = "colour image " + why;
  }
  const std::int64_t timestamp_us =
      depth == nullptr && ir == nullptr
          ? 0
          : static_cast<std::int64_t>(k4a_image_get_device_timestamp_usec(depth != nullptr ? depth : ir));
  const std::int64_t color_us =
      color != nullptr ? static_cast<std::int64_t>(k4a_image_get_device_timestamp_usec(color)) : timestamp_us;
  line += " device_timestamp_usec=" + std::to_string(timestamp_us);
  if (color != nullptr) line += " color_timestamp_usec=" + std::to_string(color_us);
  if (problem.empty() && r.start_us >= 0 && std::min(timestamp_us, color_us) < r.start_us)
    problem = "before the first capture";
  if (!problem.empty()) {
    release();
    return Logged(K4A_RESULT_FAILED, line + " (" + problem + ")");
  }
  if (r.start_us < 0) {
    r.start_us = std::min(timestamp_us, color_us);  // the first capture's earliest image
    if (!BeginMuxing(r)) {
      release();
      r.failed = true;
      return Logged(K4A_RESULT_FAILED, line + " (the Matroska header could not be written)");
    }
  }
  // Blocks in time order: the colour block before or after depth and IR, as the depth delay puts it.
  const std::int64_t depth_ms = BlockMs(r, timestamp_us), color_ms = BlockMs(r, color_us);
  const std::int64_t period_ms = 1000 / Fps(r.config.camera_fps);
  const bool color_first = color != nullptr && color_ms < depth_ms;
  bool ok =
      WriteImu(r, std::max(color != nullptr ? std::min(depth_ms, color_ms) : depth_ms, r.last_written_ms));
  const auto write_color = [&] {
    if (!ok || color == nullptr || r.color_stream < 0) return;
    const std::size_t size = k4a_image_get_format(color) == K4A_IMAGE_FORMAT_COLOR_MJPG
                                 ? k4a_image_get_size(color)
                                 : RawColorBytes(k4a_image_get_format(color),
                                                 k4a_image_get_width_pixels(color),
                                                 k4a_image_get_height_pixels(color));
    ok = WriteBlock(
        r, r.color_stream, std::max(color_ms, r.last_written_ms), period_ms, size, [&](std::uint8_t* block) {
          ToColorBlock(color, block);
        });
  };
  if (color_first) write_color();
  const std::int64_t ms = std::max(depth_ms, r.last_written_ms);
  for (auto [image, stream] : {std::pair{depth, r.depth_stream}, std::pair{ir, r.ir_stream}}) {
    if (!ok || image == nullptr || stream < 0) continue;
    const std::size_t size = static_cast<std::size_t>(k4a_image_get_width_pixels(image)) *
                             static_cast<std::size_t>(k4a_image_get_height_pixels(image)) * 2;
    ok = WriteBlock(r, stream, ms, period_ms, size, [&](std::uint8_t* block) { ToB16g(image, block); });
  }
  if (!color_first) write_color();
  release();
  if (!ok) {
    r.failed = true;
    return Logged(K4A_RESULT_FAILED, line + " (the muxer failed)");
  }
  r.last_video_ms = r.last_written_ms;
  ++r.captures;
  return Logged(K4A_RESULT_SUCCEEDED, line);
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_record_write_imu_sample(k4a_record_t recording_handle,
                                                                 k4a_imu_sample_t imu_sample) {
  if (recording_handle == nullptr || !recording_handle->header || !recording_handle->imu_track ||
      recording_handle->failed) {
    return Logged(K4A_RESULT_FAILED,
                  "k4a_record_write_imu_sample serial=" + Serial(recording_handle) +
                      " acc_timestamp_usec=" + std::to_string(imu_sample.acc_timestamp_usec));
  }
  k4a_record_s& r = *recording_handle;
  if (r.start_us < 0 || static_cast<std::int64_t>(imu_sample.acc_timestamp_usec) < r.start_us) {
    ++r.imu_not_kept;  // before the first capture (see the top)
    return K4A_RESULT_SUCCEEDED;
  }
  if (r.imu.size() >= kMaxPendingImu) {
    r.imu.pop_front();
    ++r.imu_not_kept;
  }
  r.imu.push_back(imu_sample);
  return K4A_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4a_record_flush(k4a_record_t recording_handle) {
  const std::string line = "k4a_record_flush serial=" + Serial(recording_handle);
  if (recording_handle == nullptr || !recording_handle->header || recording_handle->failed)
    return Logged(K4A_RESULT_FAILED, line);
  k4a_record_s& r = *recording_handle;
  if (r.muxing) {
    av_write_frame(r.format, nullptr);  // flushes the muxer's buffered cluster
    avio_flush(r.format->pb);
  }
  return Logged(K4A_RESULT_SUCCEEDED, line);
}

KINMOCAP_STANDIN_EXPORT void k4a_record_close(k4a_record_t recording_handle) {
  if (recording_handle == nullptr) return;
  k4a_record_s& r = *recording_handle;
  bool ok = !r.failed;
  if (ok && r.header && !r.muxing) {
    r.start_us = 0;  // no capture: a file with its header and no blocks
    ok = BeginMuxing(r);
  }
  if (ok && r.muxing) {
    ok = WriteImu(r, r.last_video_ms + 1000 / Fps(r.config.camera_fps));
    r.imu_not_kept += static_cast<std::int64_t>(r.imu.size());
    ok = av_write_trailer(r.format) >= 0 && ok;
  }
  if (r.format != nullptr) {
    avio_closep(&r.format->pb);
    avformat_free_context(r.format);
  }
  kinmocap_standin_log(("k4a_record_close serial=" + r.serial + " captures=" + std::to_string(r.captures) +
                        " imu_samples=" + std::to_string(r.imu_written) +
                        " imu_samples_not_kept=" + std::to_string(r.imu_not_kept) +
                        " header=" + (r.header ? "1" : "0") + " result=" + (ok ? "SUCCEEDED" : "FAILED"))
                           .c_str());
  delete recording_handle;
}

}  // extern "C"
