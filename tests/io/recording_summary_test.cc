// The summary of `kinmocap info FILE.mkv` (io/recording_summary.h) on the real k4arecorder recording of
// tests/data/pyk4a-recording, against the facts its SOURCE.md documents (device 001514394512,
// STANDALONE, MJPG_720P, NFOV_UNBINNED, IR ACTIVE, IMU ON, depth delay 0, K4A_START_OFFSET_NS 336277000,
// firmware 1.6.110 / 1.6.79, 5 fps, length 463945 us, one capture at 800222 us, 1,699,264 bytes) and
// docs/formats.md ("kinmocap info FILE.mkv": the JSON keys; 1 IMU sample at 336277 us; depth 640x576,
// colour 1280x720), and the Azure Kinect mode sizes (NFOV unbinned depth and IR 640x576, 720P colour
// 1280x720). The intrinsics are checked against the normalised factory parameters of calibration.json
// (cx, cy, fx, fy are normalised by the sensor size; 720P scales the 4096-wide colour sensor to 1280,
// NFOV unbinned keeps the 1024-wide depth sensor's scale). A missing file is an error naming it.
#include "kinmocap/io/recording_summary.h"

#include "test_dir.h"

#include <filesystem>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using std::chrono::microseconds;
using std::chrono::nanoseconds;

const fs::path kRecording = fs::path(KINMOCAP_TEST_DATA_DIR) / "pyk4a-recording" / "recording.mkv";

// calibration.json, Cameras[*].Intrinsics.ModelParameters[2] (fx, normalised by the sensor width).
constexpr double kDepthFxNormalised = 0.4927808940410614;  // CALIBRATION_CameraLocationD0, 1024 wide
constexpr double kColorFxNormalised = 0.4779651165008545;  // CALIBRATION_CameraLocationPV0, 4096 wide

class RecordingSummaryReal : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    StatusOr<RecordingSummary> summary = SummarizeRecording(kRecording);
    ASSERT_TRUE(summary.ok()) << summary.status().ToString();
    summary_ = new RecordingSummary(std::move(summary).value());
  }
  static void TearDownTestSuite() {
    delete summary_;
    summary_ = nullptr;
  }
  static RecordingSummary* summary_;
};
RecordingSummary* RecordingSummaryReal::summary_ = nullptr;

// The line of `text` that starts with `label`, or "" when there is none.
std::string LineStartingWith(const std::string& text, const std::string& label) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(label, 0) == 0) return line;
  }
  return "";
}

bool Contains(const std::string& text, const std::string& needle) {
  return text.find(needle) != std::string::npos;
}

TEST_F(RecordingSummaryReal, DocumentedFacts) {
  const RecordingSummary& s = *summary_;
  const RecordingInfo& info = s.info;
  EXPECT_EQ(info.path, kRecording.string());
  EXPECT_EQ(info.file_size_bytes, 1699264);
  EXPECT_EQ(info.serial, "001514394512");
  EXPECT_EQ(info.role, DeviceRole::kStandalone);
  EXPECT_EQ(info.color_mode, "MJPG_720P");
  ASSERT_TRUE(info.color_format.has_value());
  EXPECT_EQ(*info.color_format, ColorFormat::kMjpg);
  EXPECT_EQ(info.color_resolution, ColorResolution::k720p);
  EXPECT_EQ(info.depth_mode, DepthMode::kNfovUnbinned);
  EXPECT_EQ(info.ir_mode, "ACTIVE");
  EXPECT_EQ(info.imu_mode, "ON");
  EXPECT_EQ(info.depth_delay_off_color, nanoseconds(0));
  EXPECT_EQ(info.subordinate_delay_off_master, nanoseconds(0));
  EXPECT_EQ(info.start_offset, nanoseconds(336277000));
  EXPECT_EQ(info.color_firmware_version, "1.6.110");
  EXPECT_EQ(info.depth_firmware_version, "1.6.79");
  EXPECT_DOUBLE_EQ(info.fps, 5.0);
  EXPECT_EQ(info.duration, microseconds(463945));

  // "Only one capture inside": one colour, depth and IR frame, all at 800222 us.
  for (const auto& [name, track] :
       {std::pair{"color", &s.color}, std::pair{"depth", &s.depth}, std::pair{"ir", &s.ir}}) {
    SCOPED_TRACE(name);
    EXPECT_TRUE(track->present);
    EXPECT_EQ(track->count, 1);
    EXPECT_EQ(track->first_timestamp, microseconds(800222));
    EXPECT_EQ(track->last_timestamp, microseconds(800222));
  }
  EXPECT_EQ(s.color.codec, "MJPG");
  EXPECT_EQ(s.color.width, 1280);
  EXPECT_EQ(s.color.height, 720);
  EXPECT_EQ(s.depth.codec, "b16g");
  EXPECT_EQ(s.depth.width, 640);
  EXPECT_EQ(s.depth.height, 576);
  EXPECT_EQ(s.ir.codec, "b16g");
  EXPECT_EQ(s.ir.width, 640);
  EXPECT_EQ(s.ir.height, 576);
  EXPECT_TRUE(s.imu.present);
  EXPECT_EQ(s.imu.codec, "S_K4A/IMU");
  EXPECT_EQ(s.imu.count, 1);
  EXPECT_EQ(s.imu.first_timestamp, microseconds(336277));  // docs/formats.md: at the start offset

  // The calibration attachment and the intrinsics of the recorded modes.
  ASSERT_TRUE(info.calibration.has_value());
  EXPECT_EQ(info.calibration->serial, "001514394512");
  ASSERT_TRUE(s.depth_intrinsics.has_value());
  ASSERT_TRUE(s.color_intrinsics.has_value());
  EXPECT_EQ(s.depth_intrinsics->width, 640);
  EXPECT_EQ(s.depth_intrinsics->height, 576);
  EXPECT_EQ(s.color_intrinsics->width, 1280);
  EXPECT_EQ(s.color_intrinsics->height, 720);
  EXPECT_NEAR(s.depth_intrinsics->fx, kDepthFxNormalised * 1024.0, 0.01);  // 504.61 px
  EXPECT_NEAR(s.color_intrinsics->fx, kColorFxNormalised * 1280.0, 0.01);  // 611.80 px
  // SOURCE.md: depth -> colour translation about (-32.1, -2.2, +3.9) mm.
  const Eigen::Vector3d t = info.calibration->color_from_depth.translation_mm;
  EXPECT_NEAR(t.x(), -32.1, 0.1);
  EXPECT_NEAR(t.y(), -2.2, 0.1);
  EXPECT_NEAR(t.z(), 3.9, 0.1);
  EXPECT_TRUE(s.warnings.empty()) << s.warnings.front();
}

TEST_F(RecordingSummaryReal, TextNamesTheFacts) {
  const std::string text = FormatRecordingSummary(*summary_);
  SCOPED_TRACE(text);
  const std::string recording = LineStartingWith(text, "Recording:");
  EXPECT_TRUE(Contains(recording, kRecording.string())) << recording;
  EXPECT_TRUE(Contains(recording, "1699264 bytes")) << recording;
  const std::string device = LineStartingWith(text, "Device:");
  EXPECT_TRUE(Contains(device, "001514394512")) << device;
  EXPECT_TRUE(Contains(device, "STANDALONE")) << device;
  const std::string delays = LineStartingWith(text, "Delays:");
  EXPECT_TRUE(Contains(delays, "depth 0 us")) << delays;
  EXPECT_TRUE(Contains(delays, "subordinate 0 us")) << delays;
  const std::string start = LineStartingWith(text, "Start:");
  EXPECT_TRUE(Contains(start, "336277 us")) << start;
  EXPECT_TRUE(Contains(start, "336277000")) << start;
  const std::string firmware = LineStartingWith(text, "Firmware:");
  EXPECT_TRUE(Contains(firmware, "1.6.110")) << firmware;
  EXPECT_TRUE(Contains(firmware, "1.6.79")) << firmware;
  const std::string modes = LineStartingWith(text, "Modes:");
  for (const char* needle : {"MJPG", "720P", "1280x720", "NFOV_UNBINNED", "ACTIVE", "IMU ON", "5.00 fps"}) {
    EXPECT_TRUE(Contains(modes, needle)) << needle << " not in: " << modes;
  }
  EXPECT_TRUE(Contains(LineStartingWith(text, "Duration:"), "463945 us"));
  for (const char* track : {"  COLOR", "  DEPTH", "  IR "}) {
    const std::string line = LineStartingWith(text, track);
    EXPECT_TRUE(Contains(line, " 1 frames")) << line;
    EXPECT_TRUE(Contains(line, "first 800222 us, last 800222 us")) << line;
  }
  const std::string imu = LineStartingWith(text, "  IMU");
  EXPECT_TRUE(Contains(imu, " 1 samples")) << imu;
  EXPECT_TRUE(Contains(imu, "first 336277 us")) << imu;
  const std::string calibration = LineStartingWith(text, "Calibration:");
  EXPECT_TRUE(Contains(calibration, "serial 001514394512")) << calibration;
  EXPECT_TRUE(Contains(LineStartingWith(text, "  depth NFOV_UNBINNED:"), "640x576"));
  EXPECT_TRUE(Contains(LineStartingWith(text, "  colour 720P:"), "1280x720"));
  EXPECT_EQ(LineStartingWith(text, "Warning:"), "");
}

TEST_F(RecordingSummaryReal, JsonHasTheDocumentedKeysAndValues) {
  const nlohmann::json j = nlohmann::json::parse(RecordingSummaryToJson(*summary_));
  ASSERT_TRUE(j.is_object());
  for (const char* key : {"path",
                          "file_size_bytes",
                          "serial",
                          "role",
                          "depth_delay_off_color_us",
                          "subordinate_delay_off_master_us",
                          "start_offset_ns",
                          "color_firmware_version",
                          "depth_firmware_version",
                          "color_format",
                          "color_resolution",
                          "color_mode",
                          "depth_mode",
                          "ir_mode",
                          "imu_mode",
                          "fps",
                          "duration_us",
                          "tracks",
                          "custom_tracks",
                          "tags",
                          "calibration",
                          "warnings"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["path"], kRecording.string());
  EXPECT_EQ(j["file_size_bytes"], 1699264);
  EXPECT_EQ(j["serial"], "001514394512");
  EXPECT_EQ(j["role"], "STANDALONE");
  EXPECT_EQ(j["depth_delay_off_color_us"], 0);
  EXPECT_EQ(j["subordinate_delay_off_master_us"], 0);
  EXPECT_EQ(j["start_offset_ns"], 336277000);
  EXPECT_EQ(j["color_firmware_version"], "1.6.110");
  EXPECT_EQ(j["depth_firmware_version"], "1.6.79");
  EXPECT_EQ(j["color_format"], "MJPG");
  EXPECT_EQ(j["color_resolution"], "720P");
  EXPECT_EQ(j["color_mode"], "MJPG_720P");
  EXPECT_EQ(j["depth_mode"], "NFOV_UNBINNED");
  EXPECT_EQ(j["ir_mode"], "ACTIVE");
  EXPECT_EQ(j["imu_mode"], "ON");
  EXPECT_EQ(j["fps"], 5.0);
  EXPECT_EQ(j["duration_us"], 463945);
  for (const char* name : {"color", "depth", "ir"}) {
    SCOPED_TRACE(name);
    const nlohmann::json& track = j["tracks"][name];
    EXPECT_EQ(track["present"], true);
    EXPECT_EQ(track["count"], 1);
    EXPECT_EQ(track["first_timestamp_us"], 800222);
    EXPECT_EQ(track["last_timestamp_us"], 800222);
  }
  EXPECT_EQ(j["tracks"]["color"]["width"], 1280);
  EXPECT_EQ(j["tracks"]["color"]["height"], 720);
  EXPECT_EQ(j["tracks"]["depth"]["width"], 640);
  EXPECT_EQ(j["tracks"]["depth"]["height"], 576);
  EXPECT_EQ(j["tracks"]["depth"]["codec"], "b16g");
  EXPECT_EQ(j["tracks"]["imu"]["present"], true);
  EXPECT_EQ(j["tracks"]["imu"]["count"], 1);
  EXPECT_EQ(j["tracks"]["imu"]["first_timestamp_us"], 336277);
  EXPECT_FALSE(j["tracks"]["imu"].contains("width"));  // not a video track
  EXPECT_TRUE(j["custom_tracks"].empty());
  EXPECT_EQ(j["tags"]["K4A_WIRED_SYNC_MODE"], "STANDALONE");
  EXPECT_EQ(j["tags"]["K4A_DEPTH_DELAY_NS"], "0");
  EXPECT_EQ(j["tags"]["K4A_START_OFFSET_NS"], "336277000");
  ASSERT_TRUE(j["calibration"].is_object());
  EXPECT_EQ(j["calibration"]["serial"], "001514394512");
  EXPECT_EQ(j["calibration"]["depth"]["width"], 640);
  EXPECT_EQ(j["calibration"]["depth"]["height"], 576);
  EXPECT_EQ(j["calibration"]["color"]["width"], 1280);
  EXPECT_EQ(j["calibration"]["color"]["height"], 720);
  EXPECT_NEAR(j["calibration"]["color"]["fx"].get<double>(), kColorFxNormalised * 1280.0, 0.01);
  EXPECT_NEAR(j["calibration"]["color_from_depth"]["translation_mm"][0].get<double>(), -32.1, 0.1);
  ASSERT_EQ(j["calibration"]["color_from_depth"]["rotation_wxyz"].size(), 4u);
  EXPECT_TRUE(j["calibration_error"].is_null());
  EXPECT_TRUE(j["warnings"].empty());
}

TEST(RecordingSummaryMissing, AnErrorNamingTheFile) {
  const TestDir dir("recording_summary");
  const fs::path missing = dir.path() / "no_such_file.mkv";
  StatusOr<RecordingSummary> summary = SummarizeRecording(missing);
  ASSERT_FALSE(summary.ok());
  EXPECT_EQ(summary.status().code(), StatusCode::kNotFound);
  EXPECT_NE(summary.status().message().find(missing.string()), std::string::npos)
      << summary.status().message();
}

}  // namespace
}  // namespace kinmocap
