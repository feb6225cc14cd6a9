// File: synthetic_recording.h
// -----------------------------------------------------------------------------
// Test-only writer of synthetic k4arecorder-like Matroska files (docs/azure-kinect.md §3), made with
// libavformat's Matroska muxer: the K4A_* tags (serial, K4A_WIRED_SYNC_MODE, K4A_START_OFFSET_NS,
// K4A_DEPTH_DELAY_NS, K4A_SUBORDINATE_DELAY_NS, firmware, K4A_COLOR_MODE "<FMT>_720P", depth / IR
// modes), COLOR (MJPG, NV12, YUY2, BGRA), DEPTH and IR (b16g) tracks with K4A_*_TRACK tags or
// names only, and the calibration.json attachment. Frames carry a fixed pattern (SyntheticColorImage,
// SyntheticDepth, SyntheticIr) or caller-given colour images (SyntheticSpec::color_images, e.g.
// rendered boards). Used by io/mkv_reader_test and apps/kinmocap/tests/board_recording_test.
//
// Matroska timecodes are in ms, so every block time is a whole number of ms (frame i at
// i · 1000 / fps ms); sub-ms offsets between devices go into K4A_START_OFFSET_NS as on real devices.
// Links FFmpeg (libavformat, libavcodec, libavutil) and OpenCV (imgcodecs, imgproc) directly.
//
// Example:
//   testing::TempDir dir("kinmocap_mkv_");
//   testing::SyntheticSpec spec;
//   spec.role = "MASTER";
//   spec.color = ColorFormat::kMjpg;
//   ASSERT_TRUE(testing::WriteSyntheticRecording(dir.path() / "master.mkv", spec));
#pragma once

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/mem.h>
}

#include "kinmocap/camera/calibration.h"
#include "kinmocap/device/standin/standin_rig_format.h"
#include "kinmocap/io/mkv_reader.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <unistd.h>
#include <vector>

namespace kinmocap::testing {

// The real recording of the shared data (pyk4a); its calibration.json is the default attachment.
inline std::filesystem::path PyK4aRecordingDir() {
  return std::filesystem::path(KINMOCAP_TEST_DATA_DIR) / "pyk4a-recording";
}

inline std::string ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

inline void WriteBytes(const std::filesystem::path& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// A fresh directory under the system temp dir named after `prefix`, the process and the running
// test, removed at the end of its scope.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "kinmocap_mkv_") {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = prefix + std::to_string(::getpid());
    if (info != nullptr) name += std::string("_") + info->test_suite_name() + "_" + info->name();
    path_ = std::filesystem::temp_directory_path() / name;
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

struct SyntheticSpec {
  std::string role = "STANDALONE";  // K4A_WIRED_SYNC_MODE: STANDALONE, MASTER or SUBORDINATE
  std::string serial = "000111222333";
  std::int64_t start_offset_ns = 1'000'000'000;  // device timestamp of block time 0
  std::int64_t depth_delay_ns = 0;               // whole ms
  std::int64_t subordinate_delay_ns = 0;         // K4A_SUBORDINATE_DELAY_NS (SUBORDINATE only)
  std::optional<ColorFormat> color = ColorFormat::kNv12;
  int color_width = 64;
  int color_height = 32;
  bool depth = true;
  bool ir = true;
  std::string depth_mode = "NFOV_2X2BINNED";  // 320 x 288
  bool track_tags = true;                     // K4A_*_TRACK tags (false: track names only)
  bool calibration = true;                    // write the calibration.json attachment
  // Attachment text; empty: the calibration.json of the shared pyk4a recording.
  std::string calibration_json;
  int frames = 3;
  int fps = 5;
  std::vector<int> drop_color;  // frame indices without a colour block
  // Non-empty: frame i's colour is color_images[i] (CV_8UC1 grey or CV_8UC3 BGR, color_width x
  // color_height) encoded as `color` (MJPG or BGRA only), and there are color_images.size() frames.
  std::vector<cv::Mat> color_images;
  int jpeg_quality = 95;  // MJPG quality (cv::imencode), [1, 100]
  // Set: frame i's depth image carries the stand-in's depth tag of (this script device, frame i)
  // (device/standin/standin_rig_format.h), so the stand-in tracker returns that script frame's bodies.
  std::optional<std::uint32_t> depth_tag_device;
};

inline std::uint16_t SyntheticDepth(int frame, int x, int y) {
  return static_cast<std::uint16_t>(500 + 7 * x + 3 * y + 100 * frame);
}
inline std::uint16_t SyntheticIr(int frame, int x, int y) {
  return static_cast<std::uint16_t>(40000 + x + 2 * y + frame);
}

// The BGR image behind the MJPG frames of the fixed pattern.
inline cv::Mat SyntheticColorImage(int frame, int width, int height) {
  cv::Mat bgr(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<std::uint8_t>(x * 255 / width),
                                          static_cast<std::uint8_t>(y * 255 / height),
                                          static_cast<std::uint8_t>(60 * frame + 40));
    }
  }
  return bgr;
}

inline std::string EncodeJpeg(const cv::Mat& bgr, int quality) {
  std::vector<std::uint8_t> jpeg;
  cv::imencode(".jpg", bgr, jpeg, {cv::IMWRITE_JPEG_QUALITY, quality});
  return std::string(jpeg.begin(), jpeg.end());
}

// Raw colour bytes of frame `frame` of the fixed pattern for a raw format, or the JPEG of
// SyntheticColorImage for MJPG.
inline std::string SyntheticColorBytes(ColorFormat format, int frame, int width, int height) {
  std::string bytes;
  switch (format) {
    case ColorFormat::kMjpg:
      bytes = EncodeJpeg(SyntheticColorImage(frame, width, height), 95);
      break;
    case ColorFormat::kBgra:
      for (int i = 0; i < width * height; ++i) {
        bytes += static_cast<char>(i % 251);
        bytes += static_cast<char>((i / width) * 3 + frame);
        bytes += static_cast<char>(200 - frame);
        bytes += static_cast<char>(255);
      }
      break;
    case ColorFormat::kNv12:
      bytes.resize(static_cast<std::size_t>(width * height * 3 / 2));
      for (std::size_t i = 0; i < bytes.size(); ++i)
        bytes[i] = static_cast<char>(16 + (i * 7 + frame * 13) % 220);
      break;
    case ColorFormat::kYuy2:
      bytes.resize(static_cast<std::size_t>(width * height * 2));
      for (std::size_t i = 0; i < bytes.size(); ++i)
        bytes[i] = static_cast<char>(16 + (i * 5 + frame * 11) % 220);
      break;
  }
  return bytes;
}

// A caller-given colour image (grey or BGR) as MJPG or BGRA block bytes; "" for other formats.
inline std::string ColorImageBytes(ColorFormat format, const cv::Mat& image, int jpeg_quality) {
  cv::Mat bgr;
  if (image.channels() == 1) {
    cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  } else {
    bgr = image;
  }
  if (format == ColorFormat::kMjpg) return EncodeJpeg(bgr, jpeg_quality);
  if (format != ColorFormat::kBgra) return "";
  cv::Mat bgra;
  cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
  if (!bgra.isContinuous()) bgra = bgra.clone();
  return std::string(reinterpret_cast<const char*>(bgra.data), bgra.total() * bgra.elemSize());
}

inline AVStream* AddVideoStream(AVFormatContext* format,
                                AVCodecID codec,
                                std::uint32_t tag,
                                AVPixelFormat pixel_format,
                                int width,
                                int height,
                                int fps,
                                const char* name) {
  AVStream* stream = avformat_new_stream(format, nullptr);
  stream->codecpar->codec_type = AVMEDIA_TYPE_VIDEO;
  stream->codecpar->codec_id = codec;
  stream->codecpar->codec_tag = tag;
  stream->codecpar->format = pixel_format;
  stream->codecpar->width = width;
  stream->codecpar->height = height;
  stream->time_base = AVRational{1, 1000};
  stream->avg_frame_rate = AVRational{fps, 1};
  av_dict_set(&stream->metadata, "title", name, 0);
  return stream;
}

inline bool WritePacket(AVFormatContext* format,
                        int stream_index,
                        std::int64_t time_ms,
                        std::int64_t duration_ms,
                        const std::string& bytes) {
  AVPacket* packet = av_packet_alloc();
  if (av_new_packet(packet, static_cast<int>(bytes.size())) < 0) {
    av_packet_free(&packet);
    return false;
  }
  std::memcpy(packet->data, bytes.data(), bytes.size());
  packet->stream_index = stream_index;
  const AVRational ms{1, 1000};
  packet->pts = packet->dts = av_rescale_q(time_ms, ms, format->streams[stream_index]->time_base);
  packet->duration = av_rescale_q(duration_ms, ms, format->streams[stream_index]->time_base);
  packet->flags |= AV_PKT_FLAG_KEY;
  const bool ok = av_interleaved_write_frame(format, packet) >= 0;
  av_packet_free(&packet);
  return ok;
}

inline std::string BigEndian16(const std::vector<std::uint16_t>& values) {
  std::string bytes;
  for (const std::uint16_t v : values) {
    bytes += static_cast<char>(v >> 8);
    bytes += static_cast<char>(v & 0xFF);
  }
  return bytes;
}

// Writes `spec` to `path`; false (with a gtest failure) when FFmpeg refuses or the spec's colour
// images do not fit it.
inline bool WriteSyntheticRecording(const std::filesystem::path& path, const SyntheticSpec& spec) {
  const bool given_images = !spec.color_images.empty();
  if (given_images) {
    const bool encodable = spec.color == ColorFormat::kMjpg || spec.color == ColorFormat::kBgra;
    EXPECT_TRUE(encodable) << "color_images need colour format MJPG or BGRA";
    if (!encodable) return false;
    for (const cv::Mat& image : spec.color_images) {
      const bool fits = image.depth() == CV_8U && (image.channels() == 1 || image.channels() == 3) &&
                        image.cols == spec.color_width && image.rows == spec.color_height;
      EXPECT_TRUE(fits) << "color_images must be 8-bit grey or BGR of " << spec.color_width << "x"
                        << spec.color_height;
      if (!fits) return false;
    }
  }
  const int frames = given_images ? static_cast<int>(spec.color_images.size()) : spec.frames;

  AVFormatContext* format = nullptr;
  if (avformat_alloc_output_context2(&format, nullptr, "matroska", path.c_str()) < 0) return false;
  format->strict_std_compliance = FF_COMPLIANCE_EXPERIMENTAL;  // raw video in VFW mode
  av_dict_set(&format->metadata, "K4A_WIRED_SYNC_MODE", spec.role.c_str(), 0);
  av_dict_set(&format->metadata, "K4A_DEVICE_SERIAL_NUMBER", spec.serial.c_str(), 0);
  av_dict_set(&format->metadata, "K4A_START_OFFSET_NS", std::to_string(spec.start_offset_ns).c_str(), 0);
  av_dict_set(&format->metadata, "K4A_DEPTH_DELAY_NS", std::to_string(spec.depth_delay_ns).c_str(), 0);
  av_dict_set(&format->metadata, "K4A_COLOR_FIRMWARE_VERSION", "1.6.110", 0);
  av_dict_set(&format->metadata, "K4A_DEPTH_FIRMWARE_VERSION", "1.6.79", 0);
  if (spec.role == "SUBORDINATE") {
    av_dict_set(
        &format->metadata, "K4A_SUBORDINATE_DELAY_NS", std::to_string(spec.subordinate_delay_ns).c_str(), 0);
  }
  const ImageSize depth_size = DepthModeSize(*DepthModeFromName(spec.depth_mode));
  int color_index = -1, depth_index = -1, ir_index = -1;
  if (spec.color) {
    const ColorFormat f = *spec.color;
    // How k4arecorder stores each colour format: MJPG as MJPEG, the others raw with their FourCC.
    struct Coding {
      AVCodecID codec;
      std::uint32_t tag;
      AVPixelFormat pixels;
    };
    const Coding coding = f == ColorFormat::kMjpg ? Coding{AV_CODEC_ID_MJPEG, 0, AV_PIX_FMT_YUVJ422P}
                          : f == ColorFormat::kNv12
                              ? Coding{AV_CODEC_ID_RAWVIDEO, MKTAG('N', 'V', '1', '2'), AV_PIX_FMT_NV12}
                          : f == ColorFormat::kYuy2
                              ? Coding{AV_CODEC_ID_RAWVIDEO, MKTAG('Y', 'U', 'Y', '2'), AV_PIX_FMT_YUYV422}
                              : Coding{AV_CODEC_ID_RAWVIDEO, MKTAG('B', 'G', 'R', 'A'), AV_PIX_FMT_BGRA};
    AVStream* s = AddVideoStream(format,
                                 coding.codec,
                                 coding.tag,
                                 coding.pixels,
                                 spec.color_width,
                                 spec.color_height,
                                 spec.fps,
                                 "COLOR");
    if (spec.track_tags) av_dict_set(&s->metadata, "K4A_COLOR_TRACK", "1001", 0);
    const std::string mode = std::string(ColorFormatName(f)) + "_720P";
    av_dict_set(&s->metadata, "K4A_COLOR_MODE", mode.c_str(), 0);
    color_index = s->index;
  }
  if (spec.depth) {
    AVStream* s = AddVideoStream(format,
                                 AV_CODEC_ID_RAWVIDEO,
                                 MKTAG('b', '1', '6', 'g'),
                                 AV_PIX_FMT_GRAY16BE,
                                 depth_size.width,
                                 depth_size.height,
                                 spec.fps,
                                 "DEPTH");
    if (spec.track_tags) av_dict_set(&s->metadata, "K4A_DEPTH_TRACK", "1002", 0);
    av_dict_set(&s->metadata, "K4A_DEPTH_MODE", spec.depth_mode.c_str(), 0);
    depth_index = s->index;
  } else {
    av_dict_set(&format->metadata, "K4A_DEPTH_MODE", spec.depth_mode.c_str(), 0);
  }
  if (spec.ir) {
    AVStream* s = AddVideoStream(format,
                                 AV_CODEC_ID_RAWVIDEO,
                                 MKTAG('b', '1', '6', 'g'),
                                 AV_PIX_FMT_GRAY16BE,
                                 depth_size.width,
                                 depth_size.height,
                                 spec.fps,
                                 "IR");
    if (spec.track_tags) av_dict_set(&s->metadata, "K4A_IR_TRACK", "1003", 0);
    av_dict_set(&s->metadata, "K4A_IR_MODE", "ACTIVE", 0);
    ir_index = s->index;
  }
  if (spec.calibration) {
    const std::string json = spec.calibration_json.empty()
                                 ? ReadBytes(PyK4aRecordingDir() / "calibration.json")
                                 : spec.calibration_json;
    AVStream* s = avformat_new_stream(format, nullptr);
    s->codecpar->codec_type = AVMEDIA_TYPE_ATTACHMENT;
    s->codecpar->extradata =
        static_cast<std::uint8_t*>(av_mallocz(json.size() + AV_INPUT_BUFFER_PADDING_SIZE));
    std::memcpy(s->codecpar->extradata, json.data(), json.size());
    s->codecpar->extradata_size = static_cast<int>(json.size());
    av_dict_set(&s->metadata, "filename", "calibration.json", 0);
    av_dict_set(&s->metadata, "mimetype", "application/octet-stream", 0);
    av_dict_set(&s->metadata, "K4A_CALIBRATION_FILE", "calibration.json", 0);
  }
  bool ok = avio_open(&format->pb, path.c_str(), AVIO_FLAG_WRITE) >= 0;
  AVDictionary* options = nullptr;
  av_dict_set(&options, "allow_raw_vfw", "1", 0);
  ok = ok && avformat_write_header(format, &options) >= 0;
  av_dict_free(&options);
  const std::int64_t period_ms = 1000 / spec.fps;
  const std::int64_t delay_ms = spec.depth_delay_ns / 1'000'000;
  const std::int64_t base_ms = delay_ms < 0 ? -delay_ms : 0;  // block times stay >= 0
  for (int i = 0; ok && i < frames; ++i) {
    const std::int64_t t = base_ms + i * period_ms;
    const bool drop = std::find(spec.drop_color.begin(), spec.drop_color.end(), i) != spec.drop_color.end();
    if (color_index >= 0 && !drop) {
      ok = WritePacket(format,
                       color_index,
                       t,
                       period_ms,
                       given_images
                           ? ColorImageBytes(*spec.color, spec.color_images[i], spec.jpeg_quality)
                           : SyntheticColorBytes(*spec.color, i, spec.color_width, spec.color_height));
    }
    if (depth_index < 0 && ir_index < 0) continue;
    std::vector<std::uint16_t> depth, ir;
    for (int y = 0; y < depth_size.height; ++y) {
      for (int x = 0; x < depth_size.width; ++x) {
        depth.push_back(SyntheticDepth(i, x, y));
        ir.push_back(SyntheticIr(i, x, y));
      }
    }
    if (spec.depth_tag_device) {
      standin::WriteDepthTag(
          depth.data(), depth_size.width, *spec.depth_tag_device, static_cast<std::uint32_t>(i));
    }
    if (ok && depth_index >= 0)
      ok = WritePacket(format, depth_index, t + delay_ms, period_ms, BigEndian16(depth));
    if (ok && ir_index >= 0) ok = WritePacket(format, ir_index, t + delay_ms, period_ms, BigEndian16(ir));
  }
  ok = ok && av_write_trailer(format) >= 0;
  if (format->pb != nullptr) avio_closep(&format->pb);
  avformat_free_context(format);
  EXPECT_TRUE(ok) << "FFmpeg could not write " << path;
  return ok;
}

}  // namespace kinmocap::testing
