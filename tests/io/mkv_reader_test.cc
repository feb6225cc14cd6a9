#include "kinmocap/io/mkv_reader.h"

#include "kinmocap/io/recording_summary.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/mem.h>
}

#include "io/synthetic_recording.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using std::chrono::microseconds;
using std::chrono::nanoseconds;

using testing::AddVideoStream;
using testing::BigEndian16;
using testing::ReadBytes;
using testing::SyntheticColorBytes;
using testing::SyntheticColorImage;
using testing::SyntheticDepth;
using testing::SyntheticIr;
using testing::SyntheticSpec;
using testing::TempDir;
using testing::WriteBytes;
using testing::WritePacket;
using testing::WriteSyntheticRecording;

const fs::path kDataDir = testing::PyK4aRecordingDir();
const fs::path kRecording = kDataDir / "recording.mkv";

// JSON text without the whitespace outside strings (the attachment is compact, the file pretty).
std::string StripJsonWhitespace(std::string_view text) {
  std::string out;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      out += c;
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c != ' ' && c != '\n' && c != '\r' && c != '\t' && c != '\0') {
      if (c == '"') in_string = true;
      out += c;
    }
  }
  return out;
}

// Reads every capture and IMU sample; the first error, if any.
Status ReadEverything(MkvReader& reader, int* captures = nullptr, int* samples = nullptr) {
  int n = 0;
  while (true) {
    StatusOr<std::optional<Capture>> capture = reader.NextCapture();
    if (!capture.ok()) return capture.status();
    if (!*capture) break;
    ++n;
  }
  int m = 0;
  while (true) {
    StatusOr<std::optional<ImuSample>> sample = reader.NextImuSample();
    if (!sample.ok()) return sample.status();
    if (!*sample) break;
    ++m;
  }
  if (captures) *captures = n;
  if (samples) *samples = m;
  return Status::Ok();
}

// --- Real recording: header -----------------------------------------------------------------------------

TEST(MkvReaderReal, TagsAndTracks) {
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  const RecordingInfo& info = (*reader)->info();
  EXPECT_EQ(info.serial, "001514394512");
  EXPECT_EQ(info.role, DeviceRole::kStandalone);
  EXPECT_EQ(info.color_mode, "MJPG_720P");
  EXPECT_EQ(info.color_format, ColorFormat::kMjpg);
  EXPECT_EQ(info.color_resolution, ColorResolution::k720p);
  EXPECT_EQ(info.depth_mode, DepthMode::kNfovUnbinned);
  EXPECT_EQ(info.ir_mode, "ACTIVE");
  EXPECT_EQ(info.imu_mode, "ON");
  EXPECT_EQ(info.start_offset, nanoseconds(336277000));
  EXPECT_EQ(info.depth_delay_off_color, nanoseconds(0));
  EXPECT_EQ(info.subordinate_delay_off_master, nanoseconds(0));
  EXPECT_EQ(info.color_firmware_version, "1.6.110");
  EXPECT_EQ(info.depth_firmware_version, "1.6.79");
  EXPECT_DOUBLE_EQ(info.fps, 5.0);
  EXPECT_EQ(info.frame_period, microseconds(200000));
  EXPECT_EQ(info.duration, microseconds(463945));  // pyk4a: length 463945 us
  EXPECT_EQ(info.file_size_bytes, 1699264);
  for (const K4aTrack t : {K4aTrack::kColor, K4aTrack::kDepth, K4aTrack::kIr, K4aTrack::kImu}) {
    const RecordingTrackInfo& track = info.track(t);
    EXPECT_TRUE(track.present) << K4aTrackName(t);
    EXPECT_TRUE(track.found_by_tag) << K4aTrackName(t);
    EXPECT_EQ(track.name, K4aTrackName(t));
    EXPECT_EQ(track.track_uid, info.tags.at("K4A_" + std::string(K4aTrackName(t)) + "_TRACK"));
    EXPECT_FALSE(track.track_uid.empty());
  }
  EXPECT_EQ(info.color_track.width, 1280);
  EXPECT_EQ(info.color_track.height, 720);
  EXPECT_EQ(info.depth_track.codec, "b16g");
  EXPECT_EQ(info.depth_track.width, 640);
  EXPECT_EQ(info.depth_track.height, 576);
  EXPECT_EQ(info.imu_track.codec, "S_K4A/IMU");
  EXPECT_TRUE(info.custom_tracks.empty());
  // Every K4A_* tag of the file is kept verbatim.
  EXPECT_EQ(info.tags.at("K4A_WIRED_SYNC_MODE"), "STANDALONE");
  EXPECT_EQ(info.tags.at("K4A_CALIBRATION_FILE"), "calibration.json");
  EXPECT_EQ(info.tags.size(), 15u);
  EXPECT_TRUE(info.warnings.empty()) << info.warnings.front();
}

TEST(MkvReaderReal, CalibrationAttachmentEqualsCalibrationJson) {
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  const RecordingInfo& info = (*reader)->info();
  const std::string file_json = ReadBytes(kDataDir / "calibration.json");
  ASSERT_FALSE(info.calibration_json.empty());
  EXPECT_NE(info.calibration_json.back(), '\0');
  // The attachment is the compact blob, the file is pretty-printed: same JSON text token by token.
  EXPECT_EQ(StripJsonWhitespace(info.calibration_json), StripJsonWhitespace(file_json));
  EXPECT_EQ(nlohmann::json::parse(info.calibration_json), nlohmann::json::parse(file_json));
  ASSERT_TRUE(info.calibration.has_value());
  EXPECT_EQ(info.calibration->serial, "001514394512");
  StatusOr<FactoryCalibration> from_file = ParseFactoryCalibrationJson(file_json);
  ASSERT_TRUE(from_file.ok());
  const CameraIntrinsics a = info.calibration->DepthIntrinsics(DepthMode::kNfovUnbinned);
  const CameraIntrinsics b = from_file->DepthIntrinsics(DepthMode::kNfovUnbinned);
  EXPECT_EQ(a.fx, b.fx);
  EXPECT_EQ(a.cy, b.cy);
  EXPECT_EQ(info.calibration->color_from_depth.translation_mm, from_file->color_from_depth.translation_mm);
}

TEST(MkvReaderReal, DeviceInfo) {
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok());
  const DeviceInfo device = ToDeviceInfo((*reader)->info());
  EXPECT_EQ(device.serial, "001514394512");
  EXPECT_EQ(device.role, DeviceRole::kStandalone);
  EXPECT_EQ(device.depth_mode, DepthMode::kNfovUnbinned);
  EXPECT_EQ(device.color_resolution, ColorResolution::k720p);
  EXPECT_DOUBLE_EQ(device.fps, 5.0);
  EXPECT_EQ(device.depth_delay_off_color_us, 0);
  EXPECT_EQ(device.source, kRecording.string());
  ASSERT_TRUE(device.calibration.has_value());
  EXPECT_EQ(device.calibration->serial, "001514394512");
}

// --- Real recording: frames ------------------------------------------------------------------------------

TEST(MkvReaderReal, OneCaptureWithColorDepthIrAt800222) {
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
  ASSERT_TRUE(capture.ok()) << capture.status().ToString();
  ASSERT_TRUE(capture->has_value());
  const Capture& c = **capture;
  EXPECT_EQ(c.index, 0);
  EXPECT_EQ(c.timestamp, microseconds(800222));  // SOURCE.md: first colour/depth/IR timestamp
  ASSERT_TRUE(c.color && c.depth && c.ir);
  EXPECT_EQ(c.color->device_timestamp, microseconds(800222));
  EXPECT_EQ(c.depth->device_timestamp, microseconds(800222));
  EXPECT_EQ(c.ir->device_timestamp, microseconds(800222));
  EXPECT_EQ(c.color->image.type(), CV_8UC3);
  EXPECT_EQ(c.color->image.cols, 1280);
  EXPECT_EQ(c.color->image.rows, 720);
  EXPECT_EQ(c.depth->image.type(), CV_16UC1);
  EXPECT_EQ(c.depth->image.cols, 640);
  EXPECT_EQ(c.depth->image.rows, 576);
  EXPECT_EQ(c.ir->image.type(), CV_16UC1);
  EXPECT_EQ(c.ir->image.cols, 640);
  EXPECT_EQ(c.ir->image.rows, 576);
  // Only one capture inside (pyk4a).
  StatusOr<std::optional<Capture>> next = (*reader)->NextCapture();
  ASSERT_TRUE(next.ok()) << next.status().ToString();
  EXPECT_FALSE(next->has_value());
}

TEST(MkvReaderReal, DepthIsPlausibleMillimetresInTheRightByteOrder) {
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok());
  StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
  ASSERT_TRUE(capture.ok() && capture->has_value() && (*capture)->depth);
  const cv::Mat& depth = (*capture)->depth->image;
  int valid = 0;
  std::uint16_t max_mm = 0;
  std::vector<int> steps;  // |horizontal neighbour difference| between valid pixels
  for (int y = 0; y < depth.rows; ++y) {
    for (int x = 0; x < depth.cols; ++x) {
      const std::uint16_t d = depth.at<std::uint16_t>(y, x);
      if (d == 0) continue;
      ++valid;
      max_mm = std::max(max_mm, d);
      if (x + 1 < depth.cols && depth.at<std::uint16_t>(y, x + 1) != 0) {
        steps.push_back(std::abs(static_cast<int>(depth.at<std::uint16_t>(y, x + 1)) - d));
      }
    }
  }
  EXPECT_GT(valid, depth.rows * depth.cols / 4);  // most of an NFOV image is valid
  EXPECT_LT(max_mm, 10000);
  ASSERT_FALSE(steps.empty());
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  // Real surfaces are smooth: neighbours differ by a few mm. Read little-endian, every step of the
  // low byte would jump by multiples of 256.
  EXPECT_LT(steps[steps.size() / 2], 20);
}

TEST(MkvReaderReal, ColorMatchesAnIndependentJpegDecoder) {
  const std::string bytes = ReadBytes(kRecording);
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok());
  StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
  ASSERT_TRUE(capture.ok() && capture->has_value() && (*capture)->color);
  const RecordingImage& color = *(*capture)->color;
  // The JPEG starts (FF D8 FF) right after the block header at block_offset_bytes.
  ASSERT_GE(color.block_offset_bytes, 0);
  const std::size_t start = bytes.find("\xFF\xD8\xFF", static_cast<std::size_t>(color.block_offset_bytes));
  ASSERT_NE(start, std::string::npos);
  EXPECT_LT(start, static_cast<std::size_t>(color.block_offset_bytes) + 16);
  const std::vector<std::uint8_t> jpeg(bytes.begin() + static_cast<std::ptrdiff_t>(start), bytes.end());
  const cv::Mat reference = cv::imdecode(jpeg, cv::IMREAD_COLOR);  // libjpeg(-turbo), BGR
  ASSERT_FALSE(reference.empty());
  ASSERT_EQ(reference.size(), color.image.size());
  cv::Mat difference;
  cv::absdiff(reference, color.image, difference);
  const cv::Scalar mean = cv::mean(difference);
  for (int ch = 0; ch < 3; ++ch) EXPECT_LT(mean[ch], 3.0) << "channel " << ch;
  const cv::Scalar image_mean = cv::mean(color.image);
  EXPECT_GT(image_mean[0] + image_mean[1] + image_mean[2], 30.0);  // not a black frame
}

TEST(MkvReaderReal, ImuSamplesShowGravity) {
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok());
  std::vector<ImuSample> samples;
  while (true) {
    StatusOr<std::optional<ImuSample>> sample = (*reader)->NextImuSample();
    ASSERT_TRUE(sample.ok()) << sample.status().ToString();
    if (!*sample) break;
    samples.push_back(**sample);
  }
  ASSERT_FALSE(samples.empty());
  const RecordingInfo& info = (*reader)->info();
  for (const ImuSample& s : samples) {
    EXPECT_NEAR(s.acc_mps2.norm(), 9.81, 0.5);
    EXPECT_LT(s.gyro_radps.norm(), 0.1);  // the device sits still
  }
  // The IMU block is at block time 0: its own (nanosecond) sample timestamps are the start offset.
  EXPECT_EQ(samples.front().acc_device_timestamp, info.DeviceTimestamp(microseconds(0)));
  EXPECT_EQ(samples.front().acc_device_timestamp, microseconds(336277));
}

TEST(MkvReaderReal, CapturesAndImuAreIndependentAndRewind) {
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok());
  StatusOr<std::optional<ImuSample>> sample = (*reader)->NextImuSample();
  ASSERT_TRUE(sample.ok() && sample->has_value());
  StatusOr<std::optional<Capture>> first = (*reader)->NextCapture();
  ASSERT_TRUE(first.ok() && first->has_value());
  ASSERT_TRUE((*reader)->Rewind().ok());
  StatusOr<std::optional<Capture>> again = (*reader)->NextCapture();
  ASSERT_TRUE(again.ok() && again->has_value());
  EXPECT_EQ((*again)->timestamp, (*first)->timestamp);
  EXPECT_EQ(cv::norm((*again)->depth->image, (*first)->depth->image, cv::NORM_INF), 0.0);
  StatusOr<std::optional<ImuSample>> sample_again = (*reader)->NextImuSample();
  ASSERT_TRUE(sample_again.ok() && sample_again->has_value());
  EXPECT_EQ((*sample_again)->acc_device_timestamp, (*sample)->acc_device_timestamp);
}

TEST(MkvReaderReal, DisabledTracksStayEmpty) {
  MkvReaderOptions options;
  options.read_color = false;
  options.read_ir = false;
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording, options);
  ASSERT_TRUE(reader.ok());
  StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
  ASSERT_TRUE(capture.ok() && capture->has_value());
  EXPECT_FALSE((*capture)->color.has_value());
  EXPECT_FALSE((*capture)->ir.has_value());
  ASSERT_TRUE((*capture)->depth.has_value());
  EXPECT_EQ((*capture)->timestamp, microseconds(800222));  // depth time minus depth delay 0
}

TEST(MkvReaderReal, MemoryEqualsFile) {
  auto bytes = std::make_shared<const std::string>(ReadBytes(kRecording));
  StatusOr<std::unique_ptr<MkvReader>> from_memory = MkvReader::OpenMemory("in-memory.mkv", bytes);
  StatusOr<std::unique_ptr<MkvReader>> from_file = MkvReader::Open(kRecording);
  ASSERT_TRUE(from_memory.ok() && from_file.ok());
  EXPECT_EQ((*from_memory)->info().path, "in-memory.mkv");
  EXPECT_EQ((*from_memory)->info().tags, (*from_file)->info().tags);
  StatusOr<std::optional<Capture>> a = (*from_memory)->NextCapture();
  StatusOr<std::optional<Capture>> b = (*from_file)->NextCapture();
  ASSERT_TRUE(a.ok() && b.ok() && a->has_value() && b->has_value());
  EXPECT_EQ(cv::norm((*a)->color->image, (*b)->color->image, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm((*a)->ir->image, (*b)->ir->image, cv::NORM_INF), 0.0);
}

// --- Summary -----------------------------------------------------------------------------------------------

TEST(RecordingSummary, RealFile) {
  StatusOr<RecordingSummary> summary = SummarizeRecording(kRecording);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  for (const TrackSummary* track : {&summary->color, &summary->depth, &summary->ir}) {
    EXPECT_TRUE(track->present);
    EXPECT_EQ(track->count, 1);
    EXPECT_EQ(track->first_timestamp, microseconds(800222));
    EXPECT_EQ(track->last_timestamp, microseconds(800222));
  }
  EXPECT_EQ(summary->imu.count, 1);
  EXPECT_EQ(summary->imu.first_timestamp, microseconds(336277));
  ASSERT_TRUE(summary->depth_intrinsics && summary->color_intrinsics);
  EXPECT_EQ(summary->depth_intrinsics->width, 640);
  EXPECT_EQ(summary->color_intrinsics->height, 720);
  // 720P colour: fx ≈ 0.478 * 4096 / 3.2 (4096 → 1280 scaling) ≈ 612 px.
  EXPECT_NEAR(summary->color_intrinsics->fx, 612.0, 10.0);

  const std::string text = FormatRecordingSummary(*summary);
  for (const char* needle : {"001514394512",
                             "STANDALONE",
                             "MJPG 720P",
                             "NFOV_UNBINNED",
                             "800222",
                             "336277",
                             "463945",
                             "5.00 fps"}) {
    EXPECT_NE(text.find(needle), std::string::npos) << needle << " missing in:\n" << text;
  }
  const nlohmann::json json = nlohmann::json::parse(RecordingSummaryToJson(*summary));
  EXPECT_EQ(json["serial"], "001514394512");
  EXPECT_EQ(json["role"], "STANDALONE");
  EXPECT_EQ(json["depth_mode"], "NFOV_UNBINNED");
  EXPECT_EQ(json["start_offset_ns"], 336277000);
  EXPECT_EQ(json["duration_us"], 463945);
  EXPECT_EQ(json["tracks"]["depth"]["count"], 1);
  EXPECT_EQ(json["tracks"]["color"]["first_timestamp_us"], 800222);
  EXPECT_EQ(json["tracks"]["imu"]["count"], 1);
  EXPECT_EQ(json["calibration"]["depth"]["width"], 640);
  EXPECT_EQ(json["tags"]["K4A_DEPTH_FIRMWARE_VERSION"], "1.6.79");
}

// --- Bad input
// -----------------------------------------------------------------------------------------------

TEST(MkvReaderBadInput, TruncatedCopiesFailWithTheCutOffset) {
  const std::string bytes = ReadBytes(kRecording);
  TempDir dir;
  const std::size_t n = bytes.size();
  for (const std::size_t cut :
       {std::size_t{0}, std::size_t{100}, std::size_t{1000}, n / 10, n / 2, n * 9 / 10}) {
    const fs::path path = dir.path() / ("cut_" + std::to_string(cut) + ".mkv");
    WriteBytes(path, std::string_view(bytes).substr(0, cut));
    StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path);
    ASSERT_FALSE(reader.ok()) << cut;
    const std::string message = reader.status().message();
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    if (cut == 0) {
      EXPECT_EQ(reader.status().code(), StatusCode::kInvalidArgument) << message;
      EXPECT_NE(message.find("empty"), std::string::npos) << message;
    } else {
      EXPECT_EQ(reader.status().code(), StatusCode::kOutOfRange) << message;
      EXPECT_NE(message.find("truncated"), std::string::npos) << message;
      EXPECT_NE(message.find(std::to_string(cut)), std::string::npos) << message;
    }
    StatusOr<RecordingSummary> summary = SummarizeRecording(path);
    EXPECT_FALSE(summary.ok());
  }
}

TEST(MkvReaderBadInput, AllowTruncatedReadsWhatIsThere) {
  const std::string bytes = ReadBytes(kRecording);
  TempDir dir;
  MkvReaderOptions options;
  options.allow_truncated = true;
  // 90 %: colour and depth blocks complete, the IR block cut. 50 %: only colour.
  for (const auto& [cut, expect_depth] :
       {std::pair{bytes.size() * 9 / 10, true}, std::pair{bytes.size() / 2, false}}) {
    const fs::path path = dir.path() / ("cut_" + std::to_string(cut) + ".mkv");
    WriteBytes(path, std::string_view(bytes).substr(0, cut));
    StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path, options);
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    EXPECT_FALSE((*reader)->info().warnings.empty());
    StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
    ASSERT_TRUE(capture.ok()) << capture.status().ToString();
    ASSERT_TRUE(capture->has_value());
    EXPECT_TRUE((*capture)->color.has_value());
    EXPECT_EQ((*capture)->depth.has_value(), expect_depth);
    EXPECT_FALSE((*capture)->ir.has_value());
    StatusOr<std::optional<Capture>> end = (*reader)->NextCapture();
    ASSERT_TRUE(end.ok()) << end.status().ToString();
    EXPECT_FALSE(end->has_value());
  }
}

TEST(MkvReaderBadInput, FlippedDepthByteChangesExactlyOnePixelByTheHighByte) {
  const std::string bytes = ReadBytes(kRecording);
  StatusOr<std::unique_ptr<MkvReader>> original = MkvReader::Open(kRecording);
  ASSERT_TRUE(original.ok());
  StatusOr<std::optional<Capture>> capture = (*original)->NextCapture();
  ASSERT_TRUE(capture.ok() && capture->has_value());
  const cv::Mat depth = (*capture)->depth->image;
  // Locate the depth data: the first 64 pixels written big-endian.
  std::vector<std::uint16_t> head(depth.ptr<std::uint16_t>(0), depth.ptr<std::uint16_t>(0) + 64);
  const std::size_t data =
      bytes.find(BigEndian16(head), static_cast<std::size_t>((*capture)->depth->block_offset_bytes));
  ASSERT_NE(data, std::string::npos);
  // Flip the high byte of pixel (row 300, column 320).
  const int row = 300, col = 320;
  const std::size_t offset = data + 2 * static_cast<std::size_t>(row * depth.cols + col);
  std::string flipped = bytes;
  flipped[offset] = static_cast<char>(flipped[offset] ^ 0x10);
  StatusOr<std::unique_ptr<MkvReader>> reader =
      MkvReader::OpenMemory("flipped.mkv", std::make_shared<const std::string>(flipped));
  ASSERT_TRUE(reader.ok());
  StatusOr<std::optional<Capture>> changed = (*reader)->NextCapture();
  ASSERT_TRUE(changed.ok() && changed->has_value());
  cv::Mat difference;
  cv::absdiff((*changed)->depth->image, depth, difference);
  EXPECT_EQ(cv::countNonZero(difference), 1);
  EXPECT_EQ(difference.at<std::uint16_t>(row, col), 0x1000);
}

TEST(MkvReaderBadInput, FlippedBytesNeverCrashAndErrorsNameTheFile) {
  const std::string bytes = ReadBytes(kRecording);
  // Header elements (EBML, Segment size, SeekHead, Info, Tracks, Attachments, Tags), cluster
  // headers, block payloads, the Cues, plus a few seeded random offsets.
  std::vector<std::size_t> offsets{
      0, 4, 45, 60, 1100, 1400, 1760, 3000, 5700, 7490, 7500, 7550, 100000, 224672, bytes.size() - 20};
  std::mt19937 rng(20240601u);
  std::uniform_int_distribution<std::size_t> pick(0, bytes.size() - 1);
  for (int i = 0; i < 6; ++i) offsets.push_back(pick(rng));
  int failures = 0;
  for (const std::size_t offset : offsets) {
    std::string flipped = bytes;
    flipped[offset] = static_cast<char>(~flipped[offset]);
    const std::string name = "flip_" + std::to_string(offset) + ".mkv";
    auto shared = std::make_shared<const std::string>(std::move(flipped));
    StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::OpenMemory(name, shared);
    Status status = reader.status();
    if (reader.ok()) status = ReadEverything(**reader);
    if (!status.ok()) {
      ++failures;
      EXPECT_EQ(status.message().rfind(name, 0), 0u) << "offset " << offset << ": " << status.ToString();
    }
    StatusOr<RecordingSummary> summary = SummarizeRecordingMemory(name, shared);
    if (!summary.ok()) {
      EXPECT_EQ(summary.status().message().rfind(name, 0), 0u) << summary.status().ToString();
    }
  }
  EXPECT_GT(failures, 0);  // at least the EBML magic flip fails
}

TEST(MkvReaderBadInput, DamagedBlockSizesAreDataLossWithTheirPosition) {
  const std::string bytes = ReadBytes(kRecording);
  StatusOr<std::unique_ptr<MkvReader>> original = MkvReader::Open(kRecording);
  ASSERT_TRUE(original.ok());
  StatusOr<std::optional<Capture>> capture = (*original)->NextCapture();
  ASSERT_TRUE(capture.ok() && capture->has_value());
  for (const RecordingImage* image : {&*(*capture)->color, &*(*capture)->depth, &*(*capture)->ir}) {
    // The SimpleBlock's 3-byte size field ends right before the block at block_offset_bytes.
    const auto offset = static_cast<std::size_t>(image->block_offset_bytes - 2);
    std::string damaged = bytes;
    damaged[offset] = static_cast<char>(~damaged[offset]);
    const std::string name = "size_" + std::to_string(offset) + ".mkv";
    StatusOr<std::unique_ptr<MkvReader>> reader =
        MkvReader::OpenMemory(name, std::make_shared<const std::string>(damaged));
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    const Status status = ReadEverything(**reader);
    EXPECT_EQ(status.code(), StatusCode::kDataLoss) << status.ToString();
    EXPECT_EQ(status.message().rfind(name + ": corrupt Matroska data near byte ", 0), 0u)
        << status.ToString();
  }
}

TEST(MkvReaderBadInput, FlippedMagicIsNotMatroska) {
  std::string bytes = ReadBytes(kRecording);
  bytes[0] = static_cast<char>(~bytes[0]);
  StatusOr<std::unique_ptr<MkvReader>> reader =
      MkvReader::OpenMemory("magic.mkv", std::make_shared<const std::string>(bytes));
  ASSERT_FALSE(reader.ok());
  EXPECT_EQ(reader.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(reader.status().message().find("not a Matroska file"), std::string::npos);
  EXPECT_NE(reader.status().message().find("byte 0"), std::string::npos);
}

TEST(MkvReaderBadInput, NotMatroskaAndMissingFile) {
  TempDir dir;
  const fs::path text = dir.path() / "notes.mkv";
  WriteBytes(text, "timestamp;body_idx;PELVIS (c)\n1;2;3\n");
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(text);
  ASSERT_FALSE(reader.ok());
  EXPECT_EQ(reader.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(reader.status().message().find(text.string()), std::string::npos);
  EXPECT_NE(reader.status().message().find("not a Matroska file"), std::string::npos);

  StatusOr<std::unique_ptr<MkvReader>> missing = MkvReader::Open(dir.path() / "nope.mkv");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("nope.mkv"), std::string::npos);

  // A Matroska file that is not an Azure Kinect recording: the EBML header and Segment of the real
  // file followed by nothing usable is already "truncated"; a WebM-like file without K4A tracks:
  const fs::path plain = dir.path() / "plain.mkv";
  AVFormatContext* format = nullptr;
  ASSERT_GE(avformat_alloc_output_context2(&format, nullptr, "matroska", plain.c_str()), 0);
  AddVideoStream(format, AV_CODEC_ID_MJPEG, 0, AV_PIX_FMT_YUVJ422P, 64, 32, 5, "video");
  ASSERT_GE(avio_open(&format->pb, plain.c_str(), AVIO_FLAG_WRITE), 0);
  ASSERT_GE(avformat_write_header(format, nullptr), 0);
  ASSERT_TRUE(WritePacket(format, 0, 0, 200, SyntheticColorBytes(ColorFormat::kMjpg, 0, 64, 32)));
  ASSERT_GE(av_write_trailer(format), 0);
  avio_closep(&format->pb);
  avformat_free_context(format);
  StatusOr<std::unique_ptr<MkvReader>> plain_reader = MkvReader::Open(plain);
  ASSERT_FALSE(plain_reader.ok());
  EXPECT_EQ(plain_reader.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(plain_reader.status().message().find("not an Azure Kinect recording"), std::string::npos)
      << plain_reader.status().message();
}

TEST(MkvReaderBadInput, RecordingWithoutDepthTrack) {
  TempDir dir;
  SyntheticSpec spec;
  spec.depth = false;
  const fs::path path = dir.path() / "no_depth.mkv";
  ASSERT_TRUE(WriteSyntheticRecording(path, spec));
  // Readable by default: captures have colour and IR only.
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  EXPECT_FALSE((*reader)->info().depth_track.present);
  EXPECT_EQ((*reader)->info().depth_mode, DepthMode::kNfov2x2Binned);  // global K4A_DEPTH_MODE
  StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
  ASSERT_TRUE(capture.ok() && capture->has_value()) << capture.status().ToString();
  EXPECT_FALSE((*capture)->depth.has_value());
  EXPECT_TRUE((*capture)->color.has_value());
  EXPECT_TRUE((*capture)->ir.has_value());
  // Required for body tracking: a clear error naming the file.
  MkvReaderOptions options;
  options.require_depth = true;
  StatusOr<std::unique_ptr<MkvReader>> strict = MkvReader::Open(path, options);
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(strict.status().message().find(path.string()), std::string::npos);
  EXPECT_NE(strict.status().message().find("no DEPTH track"), std::string::npos);
}

TEST(MkvReaderBadInput, WrongDepthSizeForModeAndMissingCalibration) {
  TempDir dir;
  SyntheticSpec spec;
  spec.calibration = false;
  const fs::path path = dir.path() / "no_calibration.mkv";
  ASSERT_TRUE(WriteSyntheticRecording(path, spec));
  StatusOr<std::unique_ptr<MkvReader>> lenient = MkvReader::Open(path);
  ASSERT_TRUE(lenient.ok()) << lenient.status().ToString();
  EXPECT_FALSE((*lenient)->info().calibration.has_value());
  const auto& warnings = (*lenient)->info().warnings;
  EXPECT_TRUE(std::any_of(warnings.begin(), warnings.end(), [](const std::string& w) {
    return w.find("no calibration.json") != std::string::npos;
  }));
  EXPECT_EQ((*lenient)->info().calibration_error, "no calibration.json attachment");
  MkvReaderOptions options;
  options.require_calibration = true;
  StatusOr<std::unique_ptr<MkvReader>> strict = MkvReader::Open(path, options);
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.status().code(), StatusCode::kNotFound);

  // A depth track of 320x288 labelled NFOV_UNBINNED (640x576): rejected with both sizes named.
  std::string bytes = ReadBytes(path);
  const std::size_t tag = bytes.find("NFOV_2X2BINNED");
  ASSERT_NE(tag, std::string::npos);
  bytes.replace(tag, 14, "WFOV_2X2BINNED");  // same length, 512x512
  StatusOr<std::unique_ptr<MkvReader>> wrong =
      MkvReader::OpenMemory("wrong_mode.mkv", std::make_shared<const std::string>(bytes));
  ASSERT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(wrong.status().message().find("320x288"), std::string::npos) << wrong.status().message();
  EXPECT_NE(wrong.status().message().find("512x512"), std::string::npos) << wrong.status().message();
}

// The reproduction of issue 11: a damaged calibration attachment gave "calibration none" and no word
// in `import --recording`. The reason is now kept (calibration_error, warnings, the summary, the
// DeviceInfo notes) and is the error where the calibration is required.
TEST(MkvReaderBadInput, DamagedCalibrationAttachmentIsReported) {
  TempDir dir;
  const std::string real = ReadBytes(testing::PyK4aRecordingDir() / "calibration.json");
  std::string implausible = real;  // parses as JSON, but a colour camera 1e30 m from the depth camera
  const std::size_t translation = implausible.find("\"Translation\"");
  ASSERT_NE(translation, std::string::npos);
  const std::size_t open = implausible.find('[', translation);
  implausible.replace(open, implausible.find(']', open) - open + 1, "[1e30, 0, 0]");
  struct Case {
    std::string name;
    std::string attachment;
    std::string reason;  // substring of calibration_error
  };
  const std::vector<Case> cases = {
      {"cut in half", real.substr(0, real.size() / 2), "calibration.json attachment does not parse: "},
      {"not JSON", "\x01\x02garbage", "calibration.json attachment does not parse: "},
      {"implausible translation",
       implausible,
       "Translation: translation (1e+33, 0, 0) mm is beyond the physical limit"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    SyntheticSpec spec;
    spec.calibration_json = c.attachment;
    const fs::path path = dir.path() / "damaged.mkv";
    ASSERT_TRUE(WriteSyntheticRecording(path, spec));
    StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path);
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    const RecordingInfo& info = (*reader)->info();
    EXPECT_FALSE(info.calibration.has_value());
    EXPECT_THAT(info.calibration_error,
                ::testing::StartsWith("calibration.json attachment does not parse: "));
    EXPECT_THAT(info.calibration_error, ::testing::HasSubstr(c.reason));
    EXPECT_THAT(info.warnings, ::testing::Contains(info.calibration_error));
    EXPECT_THAT(ToDeviceInfo(info).notes,
                ::testing::Contains("warning: " + info.calibration_error + ": no factory calibration from " +
                                    path.string()));

    StatusOr<RecordingSummary> summary = SummarizeRecording(path);
    ASSERT_TRUE(summary.ok()) << summary.status().ToString();
    EXPECT_THAT(FormatRecordingSummary(*summary),
                ::testing::HasSubstr("Calibration: none (" + info.calibration_error + ")\n"));
    const nlohmann::json json = nlohmann::json::parse(RecordingSummaryToJson(*summary));
    EXPECT_TRUE(json["calibration"].is_null());
    EXPECT_EQ(json["calibration_error"], info.calibration_error);

    MkvReaderOptions options;
    options.require_calibration = true;
    StatusOr<std::unique_ptr<MkvReader>> required = MkvReader::Open(path, options);
    EXPECT_EQ(required.status().code(), StatusCode::kNotFound);
    EXPECT_EQ(required.status().message(), path.string() + ": " + info.calibration_error);
  }
  // A good attachment: no error, null in the JSON.
  SyntheticSpec spec;
  const fs::path good = dir.path() / "good.mkv";
  ASSERT_TRUE(WriteSyntheticRecording(good, spec));
  StatusOr<RecordingSummary> summary = SummarizeRecording(good);
  ASSERT_TRUE(summary.ok());
  EXPECT_TRUE(summary->info.calibration_error.empty());
  EXPECT_TRUE(nlohmann::json::parse(RecordingSummaryToJson(*summary))["calibration_error"].is_null());
}

// --- Synthetic recordings: formats, grouping, names --------------------------------------------------------

TEST(MkvReaderSynthetic, RawColorFormatsAndB16gRoundTrip) {
  TempDir dir;
  for (const ColorFormat format :
       {ColorFormat::kNv12, ColorFormat::kYuy2, ColorFormat::kBgra, ColorFormat::kMjpg}) {
    SCOPED_TRACE(std::string(ColorFormatName(format)));
    SyntheticSpec spec;
    spec.color = format;
    const fs::path path = dir.path() / (std::string(ColorFormatName(format)) + ".mkv");
    ASSERT_TRUE(WriteSyntheticRecording(path, spec));
    StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path);
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    EXPECT_EQ((*reader)->info().color_format, format);
    EXPECT_EQ((*reader)->info().serial, "000111222333");
    for (int i = 0; i < spec.frames; ++i) {
      StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
      ASSERT_TRUE(capture.ok()) << capture.status().ToString();
      ASSERT_TRUE(capture->has_value());
      const Capture& c = **capture;
      ASSERT_TRUE(c.color && c.depth && c.ir);
      EXPECT_EQ(c.timestamp, microseconds(1'000'000 + 200'000 * i));
      const cv::Mat& bgr = c.color->image;
      ASSERT_EQ(bgr.type(), CV_8UC3);
      ASSERT_EQ(bgr.cols, 64);
      ASSERT_EQ(bgr.rows, 32);
      if (format == ColorFormat::kMjpg) {
        cv::Mat difference;
        cv::absdiff(bgr, SyntheticColorImage(i, 64, 32), difference);
        const cv::Scalar mean = cv::mean(difference);
        EXPECT_LT(mean[0] + mean[1] + mean[2], 12.0);
      } else {
        const std::string raw = SyntheticColorBytes(format, i, 64, 32);
        StatusOr<cv::Mat> expected =
            DecodeRawColor(format, reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size(), 64, 32);
        ASSERT_TRUE(expected.ok());
        EXPECT_EQ(cv::norm(bgr, *expected, cv::NORM_INF), 0.0);
      }
      for (const auto& [point, label] : {std::pair{cv::Point(0, 0), "origin"},
                                         std::pair{cv::Point(319, 287), "corner"},
                                         std::pair{cv::Point(123, 45), "inside"}}) {
        EXPECT_EQ(c.depth->image.at<std::uint16_t>(point), SyntheticDepth(i, point.x, point.y)) << label;
        EXPECT_EQ(c.ir->image.at<std::uint16_t>(point), SyntheticIr(i, point.x, point.y)) << label;
      }
    }
    StatusOr<std::optional<Capture>> end = (*reader)->NextCapture();
    ASSERT_TRUE(end.ok() && !end->has_value());
  }
}

TEST(MkvReaderSynthetic, DepthDelayGroupsBlocksAsTheSdk) {
  TempDir dir;
  for (const std::int64_t delay_ms : {3, -3}) {
    SCOPED_TRACE(delay_ms);
    SyntheticSpec spec;
    spec.depth_delay_ns = delay_ms * 1'000'000;
    spec.drop_color = {1};
    spec.frames = 4;
    const fs::path path = dir.path() / ("delay_" + std::to_string(delay_ms) + ".mkv");
    ASSERT_TRUE(WriteSyntheticRecording(path, spec));
    StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path);
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    EXPECT_EQ((*reader)->info().depth_delay_off_color, std::chrono::milliseconds(delay_ms));
    const std::int64_t base_us = 1'000'000 + (delay_ms < 0 ? -delay_ms * 1000 : 0);
    for (int i = 0; i < 4; ++i) {
      StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
      ASSERT_TRUE(capture.ok() && capture->has_value());
      const Capture& c = **capture;
      const microseconds color_time(base_us + 200'000 * i);
      EXPECT_EQ(c.index, i);
      EXPECT_EQ(c.timestamp, color_time);  // colour clock, also without the colour block
      EXPECT_EQ(c.color.has_value(), i != 1);
      ASSERT_TRUE(c.depth && c.ir);
      // Images keep their own device timestamps.
      EXPECT_EQ(c.depth->device_timestamp, color_time + microseconds(delay_ms * 1000));
      EXPECT_EQ(c.ir->device_timestamp, c.depth->device_timestamp);
      EXPECT_EQ(c.depth->frame_index, i);
      if (c.color) {
        EXPECT_EQ(c.color->device_timestamp, color_time);
      }
      EXPECT_EQ(c.depth->image.at<std::uint16_t>(0, 0), SyntheticDepth(i, 0, 0));
    }
  }
}

TEST(MkvReaderSynthetic, TracksFoundByNameWithoutTags) {
  TempDir dir;
  SyntheticSpec spec;
  spec.track_tags = false;
  const fs::path path = dir.path() / "names.mkv";
  ASSERT_TRUE(WriteSyntheticRecording(path, spec));
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  const RecordingInfo& info = (*reader)->info();
  EXPECT_TRUE(info.color_track.present && info.depth_track.present && info.ir_track.present);
  EXPECT_FALSE(info.color_track.found_by_tag);
  EXPECT_FALSE(info.imu_track.present);
  int captures = 0;
  ASSERT_TRUE(ReadEverything(**reader, &captures).ok());
  EXPECT_EQ(captures, 3);
}

TEST(MkvReaderSynthetic, SummaryCountsFrames) {
  TempDir dir;
  SyntheticSpec spec;
  spec.frames = 5;
  spec.drop_color = {2, 3};
  const fs::path path = dir.path() / "summary.mkv";
  ASSERT_TRUE(WriteSyntheticRecording(path, spec));
  StatusOr<RecordingSummary> summary = SummarizeRecording(path);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->color.count, 3);
  EXPECT_EQ(summary->depth.count, 5);
  EXPECT_EQ(summary->ir.count, 5);
  EXPECT_FALSE(summary->imu.present);
  EXPECT_EQ(summary->color.first_timestamp, microseconds(1'000'000));
  EXPECT_EQ(summary->color.last_timestamp, microseconds(1'800'000));
  EXPECT_EQ(summary->depth.last_timestamp, microseconds(1'800'000));
  EXPECT_FALSE(summary->color_intrinsics.has_value());  // 64x32 is no Azure Kinect resolution
  ASSERT_TRUE(summary->depth_intrinsics.has_value());
  EXPECT_EQ(summary->depth_intrinsics->width, 320);
}

// --- Recording sets
// ---------------------------------------------------------------------------------------------

RecordingInfo InfoWithRole(const std::string& path, DeviceRole role) {
  RecordingInfo info;
  info.path = path;
  info.role = role;
  return info;
}

TEST(RecordingSetRoles, ExactlyOneMasterOthersSubordinate) {
  using R = DeviceRole;
  StatusOr<std::vector<int>> order = CheckRecordingSetRoles({InfoWithRole("s1.mkv", R::kSubordinate),
                                                             InfoWithRole("m.mkv", R::kMaster),
                                                             InfoWithRole("s2.mkv", R::kSubordinate)});
  ASSERT_TRUE(order.ok());
  EXPECT_EQ(*order, (std::vector<int>{1, 0, 2}));
  EXPECT_TRUE(CheckRecordingSetRoles({InfoWithRole("a.mkv", R::kStandalone)}).ok());

  StatusOr<std::vector<int>> two_masters =
      CheckRecordingSetRoles({InfoWithRole("a.mkv", R::kMaster), InfoWithRole("b.mkv", R::kMaster)});
  ASSERT_FALSE(two_masters.ok());
  EXPECT_EQ(two_masters.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(two_masters.status().message().find("found 2"), std::string::npos);
  EXPECT_NE(two_masters.status().message().find("a.mkv (MASTER)"), std::string::npos);
  EXPECT_NE(two_masters.status().message().find("b.mkv (MASTER)"), std::string::npos);

  StatusOr<std::vector<int>> no_master = CheckRecordingSetRoles(
      {InfoWithRole("a.mkv", R::kSubordinate), InfoWithRole("b.mkv", R::kSubordinate)});
  ASSERT_FALSE(no_master.ok());
  EXPECT_NE(no_master.status().message().find("found 0"), std::string::npos);

  StatusOr<std::vector<int>> standalone =
      CheckRecordingSetRoles({InfoWithRole("m.mkv", R::kMaster), InfoWithRole("x.mkv", R::kStandalone)});
  ASSERT_FALSE(standalone.ok());
  EXPECT_NE(standalone.status().message().find("x.mkv (STANDALONE)"), std::string::npos);
  EXPECT_FALSE(CheckRecordingSetRoles({}).ok());
}

TEST(RecordingSet, MergesDevicesInDeviceTimestampOrderMasterFirst) {
  TempDir dir;
  SyntheticSpec master, sub1, sub2;
  master.role = "MASTER";
  master.serial = "000000000001";
  master.start_offset_ns = 5'000'000'000;
  sub1.role = sub2.role = "SUBORDINATE";
  sub1.serial = "000000000002";
  sub2.serial = "000000000003";
  // Shared device clock: subordinates capture 160 / 320 µs after the master.
  sub1.subordinate_delay_ns = 160'000;
  sub1.start_offset_ns = master.start_offset_ns + 160'000;
  sub2.subordinate_delay_ns = 320'000;
  sub2.start_offset_ns = master.start_offset_ns + 320'000;
  sub2.frames = 2;  // stops one frame early
  const fs::path m = dir.path() / "master.mkv", s1 = dir.path() / "sub1.mkv", s2 = dir.path() / "sub2.mkv";
  ASSERT_TRUE(WriteSyntheticRecording(m, master));
  ASSERT_TRUE(WriteSyntheticRecording(s1, sub1));
  ASSERT_TRUE(WriteSyntheticRecording(s2, sub2));

  StatusOr<std::unique_ptr<RecordingSet>> set = RecordingSet::Open({s2, m, s1});
  ASSERT_TRUE(set.ok()) << set.status().ToString();
  ASSERT_EQ((*set)->num_devices(), 3);
  EXPECT_EQ((*set)->device(0).info().serial, "000000000001");
  EXPECT_EQ((*set)->device(1).info().serial, "000000000003");  // subordinates keep input order
  EXPECT_EQ((*set)->device(2).info().serial, "000000000002");
  const std::vector<DeviceInfo> devices = (*set)->device_infos();
  EXPECT_EQ(devices[1].subordinate_delay_off_master_us, 320);
  EXPECT_EQ(devices[2].subordinate_delay_off_master_us, 160);
  EXPECT_TRUE((*set)->warnings().empty());

  std::vector<std::pair<int, std::int64_t>> order;
  while (true) {
    StatusOr<std::optional<SetCapture>> next = (*set)->NextCapture();
    ASSERT_TRUE(next.ok()) << next.status().ToString();
    if (!*next) break;
    order.emplace_back((*next)->device_index, (*next)->capture.timestamp.count());
  }
  const std::int64_t t0 = 5'000'000;
  const std::vector<std::pair<int, std::int64_t>> expected{{0, t0},
                                                           {2, t0 + 160},
                                                           {1, t0 + 320},
                                                           {0, t0 + 200'000},
                                                           {2, t0 + 200'160},
                                                           {1, t0 + 200'320},
                                                           {0, t0 + 400'000},
                                                           {2, t0 + 400'160}};
  EXPECT_EQ(order, expected);

  // Two masters: a clear error naming both files.
  StatusOr<std::unique_ptr<RecordingSet>> bad = RecordingSet::Open({m, m});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find(m.string() + " (MASTER)"), std::string::npos)
      << bad.status().message();
}

// --- Track selection and EBML checks (pure)
// ------------------------------------------------------------------

internal::TrackCandidate Candidate(internal::TrackCandidate::Kind kind,
                                   std::string name,
                                   std::map<std::string, std::string> tags = {}) {
  static int next_index = 0;
  internal::TrackCandidate c;
  c.stream_index = next_index++;
  c.kind = kind;
  c.name = std::move(name);
  c.tags = std::move(tags);
  return c;
}

TEST(SelectK4aTracks, TagsFirstThenNames) {
  using K = internal::TrackCandidate::Kind;
  // The tag wins over a track that is merely named DEPTH.
  const std::vector<internal::TrackCandidate> candidates{
      Candidate(K::kVideo, "DEPTH"),
      Candidate(K::kVideo, "renamed", {{"K4A_DEPTH_TRACK", "77"}}),
      Candidate(K::kVideo, "COLOR"),
      Candidate(K::kVideo, "DEPTH_IR"),
      Candidate(K::kSubtitle, "IMU"),
      Candidate(K::kAttachment, "calibration.json"),
      Candidate(K::kSubtitle, "K4A_CUSTOM")};
  const internal::K4aTrackSelection s = internal::SelectK4aTracks(candidates);
  EXPECT_EQ(s.depth, 1);
  EXPECT_TRUE(s.depth_by_tag);
  EXPECT_EQ(s.color, 2);
  EXPECT_FALSE(s.color_by_tag);
  EXPECT_EQ(s.ir, 3);  // legacy name
  EXPECT_EQ(s.imu, 4);
  EXPECT_EQ(s.custom, (std::vector<int>{0, 6}));
}

TEST(SelectK4aTracks, NoDepthTrackAndWrongKinds) {
  using K = internal::TrackCandidate::Kind;
  const std::vector<internal::TrackCandidate> candidates{Candidate(K::kVideo, "COLOR"),
                                                         Candidate(K::kVideo, "IR"),
                                                         Candidate(K::kVideo, "IMU"),
                                                         Candidate(K::kSubtitle, "DEPTH")};
  const internal::K4aTrackSelection s = internal::SelectK4aTracks(candidates);
  EXPECT_EQ(s.color, 0);
  EXPECT_EQ(s.ir, 1);
  EXPECT_FALSE(s.depth.has_value());  // a subtitle track named DEPTH is not a depth track
  EXPECT_FALSE(s.imu.has_value());    // a video track named IMU is not the IMU track
  EXPECT_EQ(s.custom, (std::vector<int>{2, 3}));
  EXPECT_FALSE(internal::SelectK4aTracks({}).color.has_value());
}

TEST(CheckEbmlLayout, MagicSegmentSizeAndUnknownSize) {
  const std::string bytes = ReadBytes(kRecording);
  const std::string head = bytes.substr(0, 4096);
  const auto size = static_cast<std::int64_t>(bytes.size());
  std::int64_t cut = 0;
  EXPECT_TRUE(internal::CheckEbmlLayout(head, size, false, &cut).ok());
  EXPECT_EQ(cut, -1);
  const Status short_file = internal::CheckEbmlLayout(head, size - 1, false, &cut);
  EXPECT_EQ(short_file.code(), StatusCode::kOutOfRange);
  EXPECT_NE(short_file.message().find(std::to_string(size)), std::string::npos);  // declared size
  EXPECT_TRUE(internal::CheckEbmlLayout(head, size - 1, true, &cut).ok());
  EXPECT_EQ(cut, size - 1);
  // An unknown-size Segment (interrupted recording) cannot be checked and passes.
  std::string unknown = head;
  ASSERT_EQ(static_cast<std::uint8_t>(unknown[44]), 0x01u);  // 8-byte size vint at byte 44
  for (int i = 45; i < 52; ++i) unknown[i] = static_cast<char>(0xFF);
  EXPECT_TRUE(internal::CheckEbmlLayout(unknown, 1000, false, &cut).ok());
  EXPECT_EQ(internal::CheckEbmlLayout("RIFF....", 8, false, &cut).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(internal::CheckEbmlLayout("", 0, false, &cut).code(), StatusCode::kInvalidArgument);
}

// --- Raw converters on synthetic buffers
// ---------------------------------------------------------------------

// BT.601 limited range (what libyuv and OpenCV use), rounded and clamped.
cv::Vec3b ReferenceYuvToBgr(int y, int u, int v) {
  const double c = 1.164 * (y - 16);
  auto clamp = [](double x) { return static_cast<std::uint8_t>(std::clamp(std::lround(x), 0L, 255L)); };
  return cv::Vec3b(clamp(c + 2.018 * (u - 128)),
                   clamp(c - 0.813 * (v - 128) - 0.391 * (u - 128)),
                   clamp(c + 1.596 * (v - 128)));
}

void ExpectNearBgr(const cv::Vec3b& actual, const cv::Vec3b& expected, int x, int y) {
  for (int ch = 0; ch < 3; ++ch) {
    EXPECT_NEAR(actual[ch], expected[ch], 3) << "pixel (" << x << ", " << y << ") channel " << ch;
  }
}

TEST(DecodeRawColor, Nv12PlanesAndChromaPlacement) {
  const int w = 8, h = 4;
  std::vector<std::uint8_t> nv12(static_cast<std::size_t>(w * h * 3 / 2));
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x)
      nv12[static_cast<std::size_t>(y * w + x)] = static_cast<std::uint8_t>(60 + 10 * x + 5 * y);
  }
  // Left half of the chroma: red-ish (U 90, V 240); right half: blue-ish (U 240, V 110).
  for (int cy = 0; cy < h / 2; ++cy) {
    for (int cx = 0; cx < w / 2; ++cx) {
      const std::size_t at = static_cast<std::size_t>(w * h + cy * w + 2 * cx);
      nv12[at] = cx < w / 4 ? 90 : 240;
      nv12[at + 1] = cx < w / 4 ? 240 : 110;
    }
  }
  StatusOr<cv::Mat> bgr = DecodeRawColor(ColorFormat::kNv12, nv12.data(), nv12.size(), w, h);
  ASSERT_TRUE(bgr.ok()) << bgr.status().ToString();
  ASSERT_EQ(bgr->type(), CV_8UC3);
  ASSERT_EQ(bgr->size(), cv::Size(w, h));
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int u = x < w / 2 ? 90 : 240, v = x < w / 2 ? 240 : 110;
      ExpectNearBgr(bgr->at<cv::Vec3b>(y, x), ReferenceYuvToBgr(60 + 10 * x + 5 * y, u, v), x, y);
    }
  }
}

TEST(DecodeRawColor, Yuy2) {
  const int w = 4, h = 2;
  // Y0 U Y1 V per pixel pair.
  const std::vector<std::uint8_t> yuy2{
      50, 90, 80, 240, 120, 200, 150, 60, 200, 128, 30, 128, 16, 100, 235, 180};
  StatusOr<cv::Mat> bgr = DecodeRawColor(ColorFormat::kYuy2, yuy2.data(), yuy2.size(), w, h);
  ASSERT_TRUE(bgr.ok()) << bgr.status().ToString();
  for (int y = 0; y < h; ++y) {
    for (int pair = 0; pair < w / 2; ++pair) {
      const std::size_t at = static_cast<std::size_t>((y * w / 2 + pair) * 4);
      for (int k = 0; k < 2; ++k) {
        ExpectNearBgr(bgr->at<cv::Vec3b>(y, 2 * pair + k),
                      ReferenceYuvToBgr(yuy2[at + 2 * k], yuy2[at + 1], yuy2[at + 3]),
                      2 * pair + k,
                      y);
      }
    }
  }
}

TEST(DecodeRawColor, BgraDropsAlphaKeepsOrder) {
  const std::vector<std::uint8_t> bgra{1, 2, 3, 255, 10, 20, 30, 0, 100, 110, 120, 7, 200, 210, 220, 9};
  StatusOr<cv::Mat> bgr = DecodeRawColor(ColorFormat::kBgra, bgra.data(), bgra.size(), 2, 2);
  ASSERT_TRUE(bgr.ok());
  EXPECT_EQ(bgr->at<cv::Vec3b>(0, 0), cv::Vec3b(1, 2, 3));
  EXPECT_EQ(bgr->at<cv::Vec3b>(0, 1), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(bgr->at<cv::Vec3b>(1, 0), cv::Vec3b(100, 110, 120));
  EXPECT_EQ(bgr->at<cv::Vec3b>(1, 1), cv::Vec3b(200, 210, 220));
}

TEST(DecodeRawColor, WrongSizesAreErrors) {
  std::vector<std::uint8_t> bytes(100);
  EXPECT_EQ(DecodeRawColor(ColorFormat::kBgra, bytes.data(), bytes.size(), 4, 4).status().code(),
            StatusCode::kDataLoss);
  EXPECT_EQ(DecodeRawColor(ColorFormat::kNv12, bytes.data(), 99, 10, 6).status().code(),
            StatusCode::kDataLoss);
  EXPECT_EQ(DecodeRawColor(ColorFormat::kYuy2, bytes.data(), 30, 3, 5).status().code(),
            StatusCode::kInvalidArgument);  // odd width
  EXPECT_EQ(DecodeRawColor(ColorFormat::kMjpg, bytes.data(), bytes.size(), 5, 5).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_FALSE(DecodeRawColor(ColorFormat::kBgra, bytes.data(), bytes.size(), 0, 25).ok());
}

TEST(DecodeB16g, BigEndianToHostOrder) {
  const std::vector<std::uint8_t> bytes{
      0x01, 0x02, 0xFF, 0x00, 0x00, 0x00, 0x12, 0x34, 0xAB, 0xCD, 0x00, 0x07};
  StatusOr<cv::Mat> image = DecodeB16g(bytes.data(), bytes.size(), 3, 2);
  ASSERT_TRUE(image.ok());
  ASSERT_EQ(image->type(), CV_16UC1);
  EXPECT_EQ(image->at<std::uint16_t>(0, 0), 0x0102);
  EXPECT_EQ(image->at<std::uint16_t>(0, 1), 0xFF00);
  EXPECT_EQ(image->at<std::uint16_t>(0, 2), 0);
  EXPECT_EQ(image->at<std::uint16_t>(1, 0), 0x1234);
  EXPECT_EQ(image->at<std::uint16_t>(1, 1), 0xABCD);
  EXPECT_EQ(image->at<std::uint16_t>(1, 2), 7);
  const Status wrong = DecodeB16g(bytes.data(), bytes.size() - 1, 3, 2).status();
  EXPECT_EQ(wrong.code(), StatusCode::kDataLoss);
  EXPECT_NE(wrong.message().find("expected 12"), std::string::npos);
}

TEST(ParseImuBlock, LittleEndianSamplesWithNanosecondTimestamps) {
  auto put_u64 = [](std::string* out, std::uint64_t v) {
    for (int i = 0; i < 8; ++i) *out += static_cast<char>((v >> (8 * i)) & 0xFF);
  };
  auto put_f32 = [](std::string* out, float f) {
    std::uint32_t v;
    std::memcpy(&v, &f, 4);
    for (int i = 0; i < 4; ++i) *out += static_cast<char>((v >> (8 * i)) & 0xFF);
  };
  std::string block;
  put_u64(&block, 336'277'000);
  for (const float a : {-2.5f, 0.25f, -9.5f}) put_f32(&block, a);
  put_u64(&block, 336'278'999);
  for (const float g : {0.001f, -0.002f, 0.003f}) put_f32(&block, g);
  put_u64(&block, 336'902'000);
  for (const float a : {1.0f, 2.0f, 3.0f}) put_f32(&block, a);
  put_u64(&block, 336'903'000);
  for (const float g : {4.0f, 5.0f, 6.0f}) put_f32(&block, g);
  ASSERT_EQ(block.size(), 80u);
  StatusOr<std::vector<ImuSample>> samples =
      ParseImuBlock(reinterpret_cast<const std::uint8_t*>(block.data()), block.size());
  ASSERT_TRUE(samples.ok());
  ASSERT_EQ(samples->size(), 2u);
  EXPECT_EQ((*samples)[0].acc_device_timestamp, microseconds(336277));
  EXPECT_EQ((*samples)[0].gyro_device_timestamp, microseconds(336278));  // ns truncated to µs
  EXPECT_EQ((*samples)[0].acc_mps2, Eigen::Vector3f(-2.5f, 0.25f, -9.5f));
  EXPECT_EQ((*samples)[0].gyro_radps, Eigen::Vector3f(0.001f, -0.002f, 0.003f));
  EXPECT_EQ((*samples)[1].acc_device_timestamp, microseconds(336902));
  EXPECT_EQ((*samples)[1].gyro_radps, Eigen::Vector3f(4.0f, 5.0f, 6.0f));
  EXPECT_EQ(ParseImuBlock(reinterpret_cast<const std::uint8_t*>(block.data()), 39).status().code(),
            StatusCode::kDataLoss);
  EXPECT_EQ(ParseImuBlock(nullptr, 0).status().code(), StatusCode::kDataLoss);
}

TEST(ColorFormat, Names) {
  for (const ColorFormat f :
       {ColorFormat::kMjpg, ColorFormat::kNv12, ColorFormat::kYuy2, ColorFormat::kBgra}) {
    EXPECT_EQ(ColorFormatFromName(ColorFormatName(f)), f);
  }
  EXPECT_EQ(ColorFormatFromName("nv12"), ColorFormat::kNv12);
  EXPECT_FALSE(ColorFormatFromName("RGB").has_value());
}

TEST(MkvReaderOptions, Check) {
  MkvReaderOptions options;
  EXPECT_NO_THROW(options.Check());
  options.decoder_threads = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  EXPECT_THROW(MkvReader::Open(kRecording, options).ok(), std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
