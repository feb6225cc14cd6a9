// Raw recording (LiveRigOptions::record_raw_dir, `kinmocap capture --record-raw`) through kinmocap's stand-in
// SDK libraries (device/standin: libk4a.so.1.4, libk4abt.so.1.1 and libk4arecord.so.1.4, which writes
// Matroska with libavformat), every file read back with kinmocap's own MkvReader (io/mkv_reader.h) and
// compared with what is known: the rig script (serials, roles, delays, calibration, timestamps), the
// stand-in's depth tag and pixel pattern in every depth / IR image, its colour image (720p MJPG, one grey per
// device) in every capture, the IMU rate; the stand-in recorder's SDK
// rules; an unplugged device continuing in <serial>.part2.mkv; a failed start leaving nothing. Real time:
// each rig runs 1-3 s.
#include "kinmocap/device/k4arecord_library.h"
#include "kinmocap/device/live_rig.h"
#include "kinmocap/device/standin/standin_rig_format.h"
#include "kinmocap/device/standin_rig.h"
#include "kinmocap/io/mkv_reader.h"

#include "device/standin_test_rig.h"

#include <algorithm>
#include <cstdlib>
#include <dlfcn.h>
#include <filesystem>
#include <gtest/gtest.h>
#include <map>
#include <string>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using std::chrono::microseconds;
using std::chrono::milliseconds;

const std::string kK4aStandin = KINMOCAP_K4A_STANDIN;              // build/standin/libk4a.so.1.4
const std::string kK4abtStandin = KINMOCAP_K4ABT_STANDIN;          // build/standin/libk4abt.so.1.1
const std::string kK4aRecordStandin = KINMOCAP_K4ARECORD_STANDIN;  // build/standin/libk4arecord.so.1.4
constexpr std::int64_t kPeriodUs = 33333;
constexpr std::int64_t kBaseUs = 1000000;

// Device d's frame i at kBaseUs + i * period + d * 160 µs + 0.4 ms: a timestamp with a sub-ms part, so the
// recording's ms block times round it.
std::int64_t ScriptTimestampUs(int d, int i) { return kBaseUs + i * kPeriodUs + d * 160 + 400; }

// A daisy chain, device 0 master; 200 Hz IMU; no bodies (the tracker's output is not what is recorded).
StandinRig Chain(int devices, double seconds) {
  return testing::StandinChain(
      devices,
      seconds,
      [](int d, int i) {
        BodyFrame frame;
        frame.device_index = d;
        frame.device_timestamp = microseconds(ScriptTimestampUs(d, i));
        return frame;
      },
      0.01);
}

class RecordRawTest : public testing::StandinRigTest {
 protected:
  void SetUp() override {
    StandinRigTest::SetUp();
    fs::create_directories(dir_ / "raw");
  }

  void Load() {
    StatusOr<std::shared_ptr<const K4aLibrary>> k4a = K4aLibrary::Load(kK4aStandin);
    ASSERT_TRUE(k4a.ok()) << k4a.status().message();
    k4a_ = *k4a;
    StatusOr<std::shared_ptr<const K4aRecordLibrary>> record =
        K4aRecordLibrary::Load(k4a_, kK4aRecordStandin);
    ASSERT_TRUE(record.ok()) << record.status().message();
    record_ = *record;
    EXPECT_TRUE(record_->is_standin());
  }

  std::unique_ptr<LiveRig> OpenRig(LiveRigOptions options) {
    Load();
    if (record_ == nullptr) return nullptr;
    StatusOr<std::shared_ptr<const K4abtLibrary>> k4abt = K4abtLibrary::Load(k4a_, kK4abtStandin);
    EXPECT_TRUE(k4abt.ok()) << k4abt.status().message();
    if (!k4abt.ok()) return nullptr;
    options.record_raw_dir = (dir_ / "raw").string();
    options.depth_mode = DepthMode::kNfov2x2Binned;  // 320 x 288: light enough for real time
    StatusOr<std::unique_ptr<LiveRig>> rig = LiveRig::Open(k4a_, *k4abt, options, record_);
    EXPECT_TRUE(rig.ok()) << rig.status().message();
    return rig.ok() ? std::move(*rig) : nullptr;
  }

  std::vector<fs::path> RawFiles() const {
    std::vector<fs::path> files;
    for (const fs::directory_entry& entry : fs::directory_iterator(dir_ / "raw"))
      files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    return files;
  }

  std::shared_ptr<const K4aLibrary> k4a_;
  std::shared_ptr<const K4aRecordLibrary> record_;
};

struct ReadBack {
  RecordingInfo info;
  std::vector<std::int64_t> depth_us, ir_us, color_us;  // device timestamps
  std::vector<std::uint32_t> tag_devices, tag_frames;
  std::vector<ImuSample> imu;
  int pixel_mismatches = 0;
  int color_mismatches = 0;  // colour images not 1280x720 BGR of the device's grey (k4a_standin.cc)
};

// Reads a whole recording; checks every depth image's pattern (the stand-in libk4a's: depth 1500 + 2500 x /
// width after the tag, IR 200 + ((x + y + frame) & 1023)) on a grid of pixels.
ReadBack Read(const fs::path& path) {
  ReadBack back;
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path);
  EXPECT_TRUE(reader.ok()) << reader.status().message();
  if (!reader.ok()) return back;
  back.info = (*reader)->info();
  for (;;) {
    StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
    EXPECT_TRUE(capture.ok()) << capture.status().message();
    if (!capture.ok() || !*capture) break;
    const Capture& c = **capture;
    EXPECT_TRUE(c.depth && c.ir && c.color) << path << " capture " << c.index;
    if (!c.depth || !c.ir || !c.color) continue;
    const cv::Mat& depth = c.depth->image;
    const cv::Mat& ir = c.ir->image;
    back.depth_us.push_back(c.depth->device_timestamp.count());
    back.ir_us.push_back(c.ir->device_timestamp.count());
    std::uint32_t device = 0, frame = 0;
    EXPECT_TRUE(standin::ReadDepthTag(depth.ptr<std::uint8_t>(0), depth.cols * 2, &device, &frame))
        << path << " capture " << c.index << ": no depth tag";
    back.tag_devices.push_back(device);
    back.tag_frames.push_back(frame);
    // The stand-in's colour: one JPEG per device, uniform grey 40 + 20 * device (JPEG: within 2).
    const cv::Mat& color = c.color->image;
    back.color_us.push_back(c.color->device_timestamp.count());
    if (color.cols != 1280 || color.rows != 720 || color.type() != CV_8UC3) {
      ++back.color_mismatches;
    } else {
      const int grey = 40 + 20 * static_cast<int>(device % 10);
      for (int y = 0; y < color.rows; y += 97) {
        for (int x = 0; x < color.cols; x += 131) {
          const cv::Vec3b p = color.at<cv::Vec3b>(y, x);
          back.color_mismatches +=
              std::abs(p[0] - grey) > 2 || std::abs(p[1] - grey) > 2 || std::abs(p[2] - grey) > 2;
        }
      }
    }
    for (int y = 1; y < depth.rows; y += 37) {
      for (int x = 0; x < depth.cols; x += 29) {
        back.pixel_mismatches += depth.at<std::uint16_t>(y, x) != 1500 + (2500 * x) / depth.cols;
        back.pixel_mismatches +=
            ir.at<std::uint16_t>(y, x) != 200 + ((x + y + static_cast<int>(frame)) & 0x3FF);
      }
    }
  }
  for (;;) {
    StatusOr<std::optional<ImuSample>> sample = (*reader)->NextImuSample();
    EXPECT_TRUE(sample.ok()) << sample.status().message();
    if (!sample.ok() || !*sample) break;
    back.imu.push_back(**sample);
  }
  return back;
}

int Count(const std::vector<std::string>& lines, const std::string& text) {
  return static_cast<int>(std::count_if(
      lines.begin(), lines.end(), [&](const std::string& l) { return l.find(text) != l.npos; }));
}

TEST_F(RecordRawTest, EachDeviceIsRecordedAndReadsBackAsTheScriptSaysWithinHalfAMillisecond) {
  Script(Chain(3, 2.0));
  LiveRigOptions options;
  options.delay_scheme = DelayScheme::kSubordinateDelay;
  std::unique_ptr<LiveRig> rig = OpenRig(options);
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Start().ok());
  std::map<int, std::vector<LiveBodyFrame>> live;
  const std::int64_t end_us = HostNowUs() + 1300000;
  LiveBodyFrame frame;
  while (HostNowUs() < end_us) {
    if (rig->frames().Pop(&frame, milliseconds(50)) == PopResult::kItem)
      live[frame.frame.device_index].push_back(frame);
  }
  rig->Stop();
  const std::vector<LiveRig::RawRecording> raw = rig->raw_recordings();
  ASSERT_EQ(raw.size(), 3u);
  ASSERT_EQ(RawFiles().size(), 3u) << "one complete file per device, no temporary left";
  const std::vector<std::string> log = LogLines();
  for (const LiveRig::RawRecording& recording : raw) {
    const int d = recording.device_index;
    const DeviceInfo& device = rig->devices()[static_cast<std::size_t>(d)];
    const StandinDevice& scripted = script_.devices[static_cast<std::size_t>(d)];
    SCOPED_TRACE(device.serial);
    EXPECT_EQ(fs::path(recording.path), dir_ / "raw" / (device.serial + ".mkv"));
    const ReadBack back = Read(recording.path);
    const RecordingInfo& info = back.info;
    EXPECT_EQ(info.serial, device.serial);
    EXPECT_EQ(info.role, device.role);
    EXPECT_EQ(info.role, d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate);
    EXPECT_EQ(info.subordinate_delay_off_master.count(), device.subordinate_delay_off_master_us * 1000);
    EXPECT_EQ(info.subordinate_delay_off_master.count(), d * 160000);
    EXPECT_EQ(info.depth_delay_off_color.count(), device.depth_delay_off_color_us * 1000);
    EXPECT_EQ(info.depth_mode, DepthMode::kNfov2x2Binned);
    EXPECT_EQ(info.ir_mode, "ACTIVE");
    EXPECT_EQ(info.imu_mode, "ON");
    EXPECT_EQ(info.color_mode, "MJPG_720P");  // the LiveRig's default colour
    ASSERT_TRUE(info.color_format.has_value());
    EXPECT_EQ(*info.color_format, ColorFormat::kMjpg);
    EXPECT_EQ(info.color_resolution, ColorResolution::k720p);
    EXPECT_TRUE(info.color_track.present && info.color_track.found_by_tag);
    EXPECT_EQ(info.color_track.width, 1280);
    EXPECT_EQ(info.color_track.height, 720);
    EXPECT_TRUE(info.depth_track.found_by_tag && info.ir_track.found_by_tag && info.imu_track.found_by_tag);
    EXPECT_NEAR(info.fps, 30.0, 0.01);
    EXPECT_EQ(info.color_firmware_version, "1.6.110");
    EXPECT_EQ(info.depth_firmware_version, "1.6.79");
    EXPECT_EQ(info.calibration_json, FactoryCalibrationToJson(scripted.calibration));
    ASSERT_TRUE(info.calibration.has_value()) << info.calibration_error;
    EXPECT_EQ(info.calibration->serial, device.serial);
    EXPECT_DOUBLE_EQ(info.calibration->depth.fx, scripted.calibration.depth.fx);

    // Every capture the device delivered, in order, each the script's frame its depth tag names.
    ASSERT_GE(back.depth_us.size(), 20u);
    EXPECT_EQ(static_cast<std::int64_t>(back.depth_us.size()), recording.captures);
    // ... every call logged, none failed.
    EXPECT_EQ(Count(log, "k4a_record_write_capture serial=" + device.serial + " "), recording.captures);
    EXPECT_EQ(Count(log, "k4a_record_create path=" + (dir_ / "raw" / ("." + device.serial)).string()), 1);
    EXPECT_EQ(back.pixel_mismatches, 0);
    EXPECT_EQ(back.color_mismatches, 0);
    ASSERT_EQ(back.color_us.size(), back.depth_us.size()) << "a colour image in every capture";
    EXPECT_EQ(info.start_offset.count(), back.depth_us.front() * 1000) << "start offset = first capture";
    for (std::size_t k = 0; k < back.depth_us.size(); ++k) {
      EXPECT_EQ(back.tag_devices[k], static_cast<std::uint32_t>(d));
      EXPECT_EQ(back.tag_frames[k], back.tag_frames.front() + k) << "a capture missing at " << k;
      const std::int64_t truth = ScriptTimestampUs(d, static_cast<int>(back.tag_frames[k]));
      EXPECT_LE(std::abs(back.depth_us[k] - truth), 500) << "capture " << k;
      EXPECT_LE(std::abs(back.ir_us[k] - truth), 500) << "capture " << k;
      // Colour: the depth timestamp minus the depth delay, as on the device.
      const std::int64_t color_truth = truth - device.depth_delay_off_color_us;
      EXPECT_LE(std::abs(back.color_us[k] - color_truth), 500) << "capture " << k;
      if (k == 0) {
        EXPECT_EQ(back.depth_us[k], truth) << "the first capture is exact";
        EXPECT_EQ(back.color_us[k], color_truth) << "the first capture is exact";
      }
    }
    // Every body frame of the live rig came from a recorded capture (within 0.5 ms).
    ASSERT_FALSE(live[d].empty());
    for (const LiveBodyFrame& f : live[d]) {
      const std::int64_t t = f.frame.device_timestamp.count();
      const bool found = std::any_of(
          back.depth_us.begin(), back.depth_us.end(), [&](std::int64_t r) { return std::abs(r - t) <= 500; });
      EXPECT_TRUE(found) << "live frame at " << t << " us is not in the recording";
    }
    // IMU at the script's 200 Hz over the recording, exact device timestamps (ns in the file), at rest.
    const double seconds = static_cast<double>(back.depth_us.back() - back.depth_us.front()) * 1e-6;
    EXPECT_GE(static_cast<double>(back.imu.size()), 0.8 * 200 * seconds);
    EXPECT_LE(static_cast<double>(back.imu.size()), 1.2 * 200 * (seconds + 0.1));
    for (std::size_t k = 0; k < back.imu.size(); ++k) {
      const ImuSample& s = back.imu[k];
      EXPECT_NEAR(s.acc_mps2.norm(), 9.81, 0.1);
      EXPECT_GE(s.acc_device_timestamp.count(), back.depth_us.front());
      EXPECT_LE(s.acc_device_timestamp.count(), back.depth_us.back() + kPeriodUs + 1000);
      if (k > 0) {
        EXPECT_GT(s.acc_device_timestamp, back.imu[k - 1].acc_device_timestamp);
      }
    }
  }
}

TEST_F(RecordRawTest, TheStandinRecorderRejectsWhatTheSdkRejects) {
  StandinRig rig = Chain(1, 0.1);
  rig.devices[0].sync_out = false;
  Script(rig);
  Load();
  ASSERT_NE(record_, nullptr);
  const K4aApi& k4a = k4a_->api();
  const K4aRecordApi& api = record_->api();
  k4a::k4a_device_t device = nullptr;
  ASSERT_EQ(k4a.device_open(0, &device), k4a::K4A_RESULT_SUCCEEDED);
  k4a::k4a_device_configuration_t config{};
  config.depth_mode = k4a::K4A_DEPTH_MODE_NFOV_2X2BINNED;
  config.camera_fps = k4a::K4A_FRAMES_PER_SECOND_30;
  const std::string path = (dir_ / "raw" / "direct.mkv").string();
  k4a::k4a_record_t r = nullptr;
  EXPECT_EQ(api.record_create(nullptr, device, config, &r), k4a::K4A_RESULT_FAILED);
  EXPECT_EQ(api.record_create(path.c_str(), nullptr, config, &r), k4a::K4A_RESULT_FAILED);
  EXPECT_EQ(api.record_create(path.c_str(), device, config, nullptr), k4a::K4A_RESULT_FAILED);
  EXPECT_EQ(api.record_create((dir_ / "no" / "such" / "x.mkv").c_str(), device, config, &r),
            k4a::K4A_RESULT_FAILED);
  ASSERT_EQ(api.record_create(path.c_str(), device, config, &r), k4a::K4A_RESULT_SUCCEEDED);

  // Makes a capture of the caller's DEPTH16 / IR16 images (w x h) at `timestamp_us`, depth value `value`.
  const auto make = [&](k4a::k4a_image_format_t depth_format,
                        int w,
                        int h,
                        std::uint64_t timestamp_us,
                        std::uint16_t value) {
    k4a::k4a_capture_t capture = nullptr;
    EXPECT_EQ(k4a.capture_create(&capture), k4a::K4A_RESULT_SUCCEEDED);
    k4a::k4a_image_t depth = nullptr, ir = nullptr;
    EXPECT_EQ(k4a.image_create(depth_format, w, h, 0, &depth), k4a::K4A_RESULT_SUCCEEDED);
    EXPECT_EQ(k4a.image_create(k4a::K4A_IMAGE_FORMAT_IR16, w, h, 0, &ir), k4a::K4A_RESULT_SUCCEEDED);
    auto* pixels = reinterpret_cast<std::uint16_t*>(k4a.image_get_buffer(depth));
    for (int i = 0; i < w * h; ++i) pixels[i] = static_cast<std::uint16_t>(value + i % 7);
    k4a.image_set_device_timestamp_usec(depth, timestamp_us);
    k4a.image_set_device_timestamp_usec(ir, timestamp_us);
    k4a.capture_set_depth_image(capture, depth);
    k4a.capture_set_ir_image(capture, ir);
    k4a.image_release(depth);
    k4a.image_release(ir);
    return capture;
  };
  k4a::k4a_capture_t good = make(k4a::K4A_IMAGE_FORMAT_DEPTH16, 320, 288, 5000250, 1000);
  k4a::k4a_imu_sample_t sample{};
  sample.acc_timestamp_usec = sample.gyro_timestamp_usec = 5000300;
  sample.acc_sample.xyz = {-9.81f, 0.0f, 0.0f};
  EXPECT_EQ(api.record_write_capture(r, good), k4a::K4A_RESULT_FAILED) << "before the header";
  EXPECT_EQ(api.record_write_imu_sample(r, sample), k4a::K4A_RESULT_FAILED) << "before the header";
  EXPECT_EQ(api.record_flush(r), k4a::K4A_RESULT_FAILED) << "before the header";
  EXPECT_EQ(api.record_add_tag(r, nullptr, "x"), k4a::K4A_RESULT_FAILED);
  EXPECT_EQ(api.record_add_tag(r, "K4A_KINMOCAP_NOTE", "direct"), k4a::K4A_RESULT_SUCCEEDED);
  EXPECT_EQ(api.record_add_imu_track(r), k4a::K4A_RESULT_SUCCEEDED);
  EXPECT_EQ(api.record_add_imu_track(r), k4a::K4A_RESULT_FAILED) << "twice";
  ASSERT_EQ(api.record_write_header(r), k4a::K4A_RESULT_SUCCEEDED);
  EXPECT_EQ(api.record_write_header(r), k4a::K4A_RESULT_FAILED) << "twice";
  EXPECT_EQ(api.record_add_tag(r, "K4A_LATE", "x"), k4a::K4A_RESULT_FAILED) << "after the header";
  EXPECT_EQ(api.record_add_imu_track(r), k4a::K4A_RESULT_FAILED) << "after the header";
  EXPECT_EQ(api.record_write_capture(r, nullptr), k4a::K4A_RESULT_FAILED);
  k4a::k4a_capture_t small = make(k4a::K4A_IMAGE_FORMAT_DEPTH16, 100, 100, 5000250, 1000);
  k4a::k4a_capture_t wrong_format = make(k4a::K4A_IMAGE_FORMAT_IR16, 320, 288, 5000250, 1000);
  EXPECT_EQ(api.record_write_capture(r, small), k4a::K4A_RESULT_FAILED) << "not the mode's size";
  EXPECT_EQ(api.record_write_capture(r, wrong_format), k4a::K4A_RESULT_FAILED) << "IR16 as depth";
  ASSERT_EQ(api.record_write_capture(r, good), k4a::K4A_RESULT_SUCCEEDED);
  EXPECT_EQ(api.record_write_imu_sample(r, sample), k4a::K4A_RESULT_SUCCEEDED);
  k4a::k4a_capture_t earlier = make(k4a::K4A_IMAGE_FORMAT_DEPTH16, 320, 288, 4000000, 1000);
  EXPECT_EQ(api.record_write_capture(r, earlier), k4a::K4A_RESULT_FAILED) << "before the first capture";
  k4a::k4a_capture_t second = make(k4a::K4A_IMAGE_FORMAT_DEPTH16, 320, 288, 5033583, 2000);
  ASSERT_EQ(api.record_write_capture(r, second), k4a::K4A_RESULT_SUCCEEDED);
  EXPECT_EQ(api.record_flush(r), k4a::K4A_RESULT_SUCCEEDED);
  api.record_close(r);
  api.record_close(nullptr);  // harmless, as in the SDK
  for (k4a::k4a_capture_t c : {good, small, wrong_format, earlier, second}) k4a.capture_release(c);
  k4a.device_close(device);

  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().message();
  const RecordingInfo& info = (*reader)->info();
  EXPECT_EQ(info.serial, "SIM000000000");
  EXPECT_EQ(info.role, DeviceRole::kStandalone);
  EXPECT_EQ(info.tags.at("K4A_KINMOCAP_NOTE"), "direct");
  EXPECT_EQ(info.tags.count("K4A_LATE"), 0u);
  EXPECT_EQ(info.start_offset.count(), 5000250000);
  std::vector<Capture> captures;
  for (;;) {
    StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
    ASSERT_TRUE(capture.ok()) << capture.status().message();
    if (!*capture) break;
    captures.push_back(**capture);
  }
  ASSERT_EQ(captures.size(), 2u);
  EXPECT_EQ(captures[0].depth->device_timestamp.count(), 5000250);
  EXPECT_EQ(captures[1].depth->device_timestamp.count(), 5033250) << "33.333 ms rounded to 33 ms";
  EXPECT_EQ(captures[0].depth->image.at<std::uint16_t>(0, 3), 1003);  // little-endian again
  EXPECT_EQ(captures[1].depth->image.at<std::uint16_t>(2, 5), 2000 + (2 * 320 + 5) % 7);
  StatusOr<std::optional<ImuSample>> imu = (*reader)->NextImuSample();
  ASSERT_TRUE(imu.ok() && imu->has_value());
  EXPECT_EQ((*imu)->acc_device_timestamp.count(), 5000300);
  EXPECT_FLOAT_EQ((*imu)->acc_mps2.x(), -9.81f);

  const std::vector<std::string> log = LogLines();
  EXPECT_EQ(Count(log, "k4a_record_create path=(null) serial=- result=FAILED"), 1);
  EXPECT_EQ(Count(log, "k4a_record_write_header serial=SIM000000000 result=FAILED"), 1);
  EXPECT_EQ(Count(log, "k4a_record_add_tag serial=SIM000000000 name=K4A_LATE result=FAILED"), 1);
  EXPECT_EQ(Count(log, "depth image 100x100, the mode is 320x288) result=FAILED"), 1);
  EXPECT_EQ(Count(log, "k4a_record_close serial=SIM000000000 captures=2 imu_samples=1"), 1);
}

// BGRA32 colour from the stand-in's device captures, raw in the file: its timestamp the depth one minus the
// depth delay (colour first: the start offset), its pixels the device's grey exactly; a colour image of the
// wrong size fails the write.
TEST_F(RecordRawTest, BgraColourIsRecordedRawAndAMismatchingColourImageFails) {
  StandinRig rig = Chain(1, 1.0);
  rig.devices[0].sync_out = false;
  Script(rig);
  Load();
  ASSERT_NE(record_, nullptr);
  const K4aApi& k4a = k4a_->api();
  const K4aRecordApi& api = record_->api();
  k4a::k4a_device_t device = nullptr;
  ASSERT_EQ(k4a.device_open(0, &device), k4a::K4A_RESULT_SUCCEEDED);
  k4a::k4a_device_configuration_t config{};
  config.color_format = k4a::K4A_IMAGE_FORMAT_COLOR_BGRA32;
  config.color_resolution = k4a::K4A_COLOR_RESOLUTION_720P;
  config.depth_mode = k4a::K4A_DEPTH_MODE_NFOV_2X2BINNED;
  config.camera_fps = k4a::K4A_FRAMES_PER_SECOND_30;
  config.depth_delay_off_color_usec = 300;
  ASSERT_EQ(k4a.device_start_cameras(device, &config), k4a::K4A_RESULT_SUCCEEDED);
  const std::string path = (dir_ / "raw" / "bgra.mkv").string();
  k4a::k4a_record_t r = nullptr;
  ASSERT_EQ(api.record_create(path.c_str(), device, config, &r), k4a::K4A_RESULT_SUCCEEDED);
  ASSERT_EQ(api.record_write_header(r), k4a::K4A_RESULT_SUCCEEDED);
  std::vector<std::int64_t> depth_us;
  k4a::k4a_capture_t last = nullptr;
  for (int i = 0; i < 5; ++i) {
    k4a::k4a_capture_t capture = nullptr;
    ASSERT_EQ(k4a.device_get_capture(device, &capture, 2000), k4a::K4A_WAIT_RESULT_SUCCEEDED);
    k4a::k4a_image_t color = k4a.capture_get_color_image(capture);
    k4a::k4a_image_t depth = k4a.capture_get_depth_image(capture);
    ASSERT_NE(color, nullptr);
    ASSERT_NE(depth, nullptr);
    EXPECT_EQ(k4a.image_get_format(color), k4a::K4A_IMAGE_FORMAT_COLOR_BGRA32);
    EXPECT_EQ(k4a.image_get_width_pixels(color), 1280);
    EXPECT_EQ(k4a.image_get_height_pixels(color), 720);
    EXPECT_EQ(k4a.image_get_stride_bytes(color), 4 * 1280);
    EXPECT_EQ(k4a.image_get_size(color), 4u * 1280 * 720);
    const auto t = static_cast<std::int64_t>(k4a.image_get_device_timestamp_usec(depth));
    EXPECT_EQ(static_cast<std::int64_t>(k4a.image_get_device_timestamp_usec(color)), t - 300);
    depth_us.push_back(t);
    k4a.image_release(color);
    k4a.image_release(depth);
    EXPECT_EQ(api.record_write_capture(r, capture), k4a::K4A_RESULT_SUCCEEDED);
    if (last != nullptr) k4a.capture_release(last);
    last = capture;
  }
  // The last capture's depth and IR with a colour image of the wrong size (the stand-in's
  // k4a_capture_set_color_image: not in K4aApi).
  void* library = dlopen(kK4aStandin.c_str(), RTLD_NOW | RTLD_NOLOAD);
  ASSERT_NE(library, nullptr);
  auto* set_color = reinterpret_cast<void (*)(k4a::k4a_capture_t, k4a::k4a_image_t)>(
      dlsym(library, "k4a_capture_set_color_image"));
  dlclose(library);  // K4aLibrary keeps it loaded
  ASSERT_NE(set_color, nullptr);
  k4a::k4a_capture_t wrong = nullptr;
  ASSERT_EQ(k4a.capture_create(&wrong), k4a::K4A_RESULT_SUCCEEDED);
  k4a::k4a_image_t depth = k4a.capture_get_depth_image(last), ir = k4a.capture_get_ir_image(last),
                   small = nullptr;
  ASSERT_EQ(k4a.image_create(k4a::K4A_IMAGE_FORMAT_COLOR_BGRA32, 640, 480, 0, &small),
            k4a::K4A_RESULT_SUCCEEDED);
  k4a.capture_set_depth_image(wrong, depth);
  k4a.capture_set_ir_image(wrong, ir);
  set_color(wrong, small);
  EXPECT_EQ(api.record_write_capture(r, wrong), k4a::K4A_RESULT_FAILED) << "colour not the resolution's size";
  for (k4a::k4a_image_t image : {depth, ir, small}) k4a.image_release(image);
  k4a.capture_release(wrong);
  k4a.capture_release(last);
  api.record_close(r);
  k4a.device_stop_cameras(device);
  k4a.device_close(device);

  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().message();
  const RecordingInfo& info = (*reader)->info();
  ASSERT_TRUE(info.color_format.has_value());
  EXPECT_EQ(*info.color_format, ColorFormat::kBgra);
  EXPECT_EQ(info.color_mode, "BGRA_720P");
  EXPECT_EQ(info.color_track.codec, "BGRA");
  EXPECT_EQ(info.depth_delay_off_color.count(), 300000);
  EXPECT_EQ(info.start_offset.count(), (depth_us.front() - 300) * 1000) << "colour first: the start";
  std::size_t k = 0;
  for (;; ++k) {
    StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
    ASSERT_TRUE(capture.ok()) << capture.status().message();
    if (!*capture) break;
    const Capture& c = **capture;
    ASSERT_TRUE(c.color && c.depth) << "capture " << k;
    ASSERT_LT(k, depth_us.size());
    EXPECT_LE(std::abs(c.depth->device_timestamp.count() - depth_us[k]), 500) << "capture " << k;
    EXPECT_LE(std::abs(c.color->device_timestamp.count() - (depth_us[k] - 300)), 500) << "capture " << k;
    if (k == 0) {
      EXPECT_EQ(c.color->device_timestamp.count(), depth_us[k] - 300) << "the first colour image is exact";
    }
    ASSERT_EQ(c.color->image.type(), CV_8UC3);
    EXPECT_EQ(c.color->image.cols, 1280);
    EXPECT_EQ(c.color->image.rows, 720);
    EXPECT_EQ(c.color->image.at<cv::Vec3b>(359, 640), cv::Vec3b(40, 40, 40)) << "device 0's grey";
  }
  EXPECT_EQ(k, depth_us.size());
  EXPECT_EQ(Count(LogLines(), "(colour image 640x480, the resolution is 1280x720) result=FAILED"), 1);
}

TEST_F(RecordRawTest, AnUnpluggedDeviceContinuesInASecondFileAndAFailedStartLeavesNothing) {
  StandinRig script = Chain(2, 3.0);
  script.devices[1].unplug_at_s = 0.5;
  script.devices[1].replug_at_s = 1.0;
  script.devices[1].replug_clock_jump_us = 5000000;
  Script(script);
  std::unique_ptr<LiveRig> rig = OpenRig(LiveRigOptions());
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Start().ok());
  std::vector<RigEvent> events;
  const std::int64_t end_us = HostNowUs() + 2200000;
  while (HostNowUs() < end_us) {
    RigEvent event;
    if (rig->events().Pop(&event, milliseconds(50)) == PopResult::kItem) events.push_back(event);
  }
  rig->Stop();
  for (RigEvent event; rig->events().TryPop(&event);) events.push_back(event);
  const bool closed_event = std::any_of(events.begin(), events.end(), [](const RigEvent& e) {
    return e.device_index == 1 && e.text.find("SIM000000001.mkv closed at the loss") != std::string::npos &&
           e.text.find("continues in SIM000000001.part2.mkv") != std::string::npos;
  });
  EXPECT_TRUE(closed_event);
  const std::vector<fs::path> files = RawFiles();
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files[0].filename(), "SIM000000000.mkv");
  EXPECT_EQ(files[1].filename(), "SIM000000001.mkv");
  EXPECT_EQ(files[2].filename(), "SIM000000001.part2.mkv");
  const ReadBack before = Read(files[1]), after = Read(files[2]);
  ASSERT_FALSE(before.depth_us.empty());
  ASSERT_FALSE(after.depth_us.empty());
  EXPECT_LT(before.depth_us.back(), 5000000) << "before the unplug: the chain's clock";
  EXPECT_GT(after.depth_us.front(), 5000000) << "after the replug: its clock jumped";
  EXPECT_GT(after.tag_frames.front(), before.tag_frames.back());
  EXPECT_EQ(before.pixel_mismatches + after.pixel_mismatches, 0);
  EXPECT_EQ(before.color_mismatches + after.color_mismatches, 0);
  EXPECT_EQ(after.color_us.size(), after.depth_us.size());
  // The default delay scheme: device 1's depth 160 µs after its colour.
  EXPECT_EQ(after.info.depth_delay_off_color.count(), 160000);
  for (std::size_t k = 0; k < after.color_us.size() && k < after.depth_us.size(); ++k)
    EXPECT_LE(std::abs(after.color_us[k] - (after.depth_us[k] - 160)), 500) << "capture " << k;
  EXPECT_EQ(after.info.start_offset.count(), after.color_us.front() * 1000) << "colour first: the start";
  EXPECT_EQ(after.info.serial, "SIM000000001");

  // A subordinate without sync signal: Start fails, and no recording is left behind.
  rig.reset();
  for (const fs::path& file : files) fs::remove(file);
  StandinRig silent = Chain(2, 2.0);
  silent.devices[1].no_sync_signal = true;
  Script(silent);
  LiveRigOptions options;
  options.no_sync_timeout_s = 0.4;
  rig = OpenRig(options);
  ASSERT_NE(rig, nullptr);
  EXPECT_FALSE(rig->Start().ok());
  rig->Stop();
  EXPECT_TRUE(RawFiles().empty()) << RawFiles().front();
  EXPECT_TRUE(rig->raw_recordings().empty());
}

TEST_F(RecordRawTest, AMissingRecordLibraryNamesItAndTheVariable) {
  StatusOr<std::shared_ptr<const K4aLibrary>> k4a = K4aLibrary::Load(kK4aStandin);
  ASSERT_TRUE(k4a.ok());
  StatusOr<std::shared_ptr<const K4aRecordLibrary>> record =
      K4aRecordLibrary::Load(*k4a, "/nonexistent/libk4arecord.so.1.4");
  ASSERT_FALSE(record.ok());
  const std::string message = record.status().message();
  EXPECT_NE(message.find("cannot load the Azure Kinect record library '/nonexistent/libk4arecord.so.1.4'"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("KINMOCAP_K4ARECORD_LIBRARY"), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << "one line";
  // Raw recording without the library is refused by LiveRig::Open.
  StatusOr<std::shared_ptr<const K4abtLibrary>> k4abt = K4abtLibrary::Load(*k4a, kK4abtStandin);
  ASSERT_TRUE(k4abt.ok());
  LiveRigOptions options;
  options.record_raw_dir = (dir_ / "raw").string();
  StatusOr<std::unique_ptr<LiveRig>> rig = LiveRig::Open(*k4a, *k4abt, options);
  ASSERT_FALSE(rig.ok());
  EXPECT_NE(rig.status().message().find("needs the record library"), std::string::npos);
}

}  // namespace
}  // namespace kinmocap
