#include "kinmocap/io/device_sidecar.h"

#include "kinmocap/io/file_util.h"

#include <filesystem>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <string>

namespace kinmocap {
namespace {

using ::testing::Contains;
using ::testing::HasSubstr;

const std::filesystem::path kCalibration = std::filesystem::path(KINMOCAP_TEST_DATA_DIR) /
                                           "azure-kinect-calibrations" /
                                           "factory_calibration_001514394512.json";

class SidecarTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("kinmocap_sidecar_test_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path Write(const std::string& name, const std::string& text) {
    const std::filesystem::path path = dir_ / name;
    EXPECT_TRUE(WriteFileAtomically(path, text).ok());
    return path;
  }
  std::filesystem::path dir_;
};

Status ApplyText(const std::string& text, DeviceInfo* info) {
  const StatusOr<DeviceSidecar> sidecar = ParseDeviceSidecar(text, "cam2.device.json");
  if (!sidecar.ok()) return sidecar.status();
  return ApplyDeviceSidecar(*sidecar, "cam2.device.json", info);
}

TEST_F(SidecarTest, Nominal) {
  const std::filesystem::path path = Write("sub1_positions.device.json", R"({
    "version": 1,
    "serial": "000222333444",
    "role": "subordinate",
    "subordinate_delay_off_master_us": 160,
    "depth_delay_off_color_us": 80,
    "depth_mode": "WFOV_2X2BINNED",
    "color_resolution": "1080P",
    "fps": 15,
    "notes": ["left of the master"]
  })");
  DeviceInfo info;
  info.notes.push_back("imported");
  ASSERT_TRUE(ApplySidecar(path, &info).ok());
  EXPECT_EQ(info.serial, "000222333444");
  EXPECT_EQ(info.role, DeviceRole::kSubordinate);
  EXPECT_EQ(info.subordinate_delay_off_master_us, 160);
  EXPECT_EQ(info.depth_delay_off_color_us, 80);
  EXPECT_EQ(info.depth_mode, DepthMode::kWfov2x2Binned);
  EXPECT_EQ(info.color_resolution, ColorResolution::k1080p);
  EXPECT_DOUBLE_EQ(info.fps, 15.0);
  EXPECT_FALSE(info.calibration.has_value());
  EXPECT_THAT(info.notes,
              ::testing::ElementsAre(
                  "imported", "left of the master", "device metadata from sidecar '" + path.string() + "'"));
}

TEST_F(SidecarTest, OnlyGivenFieldsChange) {
  DeviceInfo info;
  info.serial = "keep";
  info.fps = 5.0;
  info.depth_delay_off_color_us = -80;
  ASSERT_TRUE(ApplyText(R"({"role": "MASTER"})", &info).ok());
  EXPECT_EQ(info.role, DeviceRole::kMaster);
  EXPECT_EQ(info.serial, "keep");
  EXPECT_DOUBLE_EQ(info.fps, 5.0);
  EXPECT_EQ(info.depth_delay_off_color_us, -80);
  EXPECT_TRUE(ApplyText("{}", &info).ok());
}

TEST_F(SidecarTest, NamingConventionAndIfPresent) {
  EXPECT_EQ(DeviceSidecarPathFor("take1/azure_positions.csv"),
            std::filesystem::path("take1/azure_positions.device.json"));
  EXPECT_EQ(DeviceSidecarPathFor("sub1.json"), std::filesystem::path("sub1.device.json"));
  const std::filesystem::path import_path = Write("sub1.json", "{}");
  DeviceInfo info;
  StatusOr<bool> applied = ApplySidecarIfPresent(import_path, &info);
  ASSERT_TRUE(applied.ok());
  EXPECT_FALSE(*applied);
  Write("sub1.device.json", R"({"serial": "42"})");
  applied = ApplySidecarIfPresent(import_path, &info);
  ASSERT_TRUE(applied.ok()) << applied.status().ToString();
  EXPECT_TRUE(*applied);
  EXPECT_EQ(info.serial, "42");
  Write("sub1.device.json", R"({"serial": 42})");
  applied = ApplySidecarIfPresent(import_path, &info);
  ASSERT_FALSE(applied.ok());
  EXPECT_THAT(applied.status().message(),
              HasSubstr("sub1.device.json: serial: expected a string, got number"));
}

TEST_F(SidecarTest, CalibrationFileRelativeToTheSidecar) {
  StatusOr<std::string> blob = ReadFileToString(kCalibration);
  ASSERT_TRUE(blob.ok()) << blob.status().ToString();
  std::filesystem::create_directories(dir_ / "calib");
  Write("calib/master.json", *blob);
  const std::filesystem::path path =
      Write("master.device.json", R"({"role": "MASTER", "factory_calibration_file": "calib/master.json"})");
  DeviceInfo info;
  ASSERT_TRUE(ApplySidecar(path, &info).ok());
  ASSERT_TRUE(info.calibration.has_value());
  EXPECT_EQ(info.serial, "001514394512");  // taken from the calibration's Metadata.SerialId
  // The real unit's NFOV unbinned depth intrinsics (docs/azure-kinect.md §4.6).
  const CameraIntrinsics depth = info.calibration->DepthIntrinsics(DepthMode::kNfovUnbinned);
  EXPECT_NEAR(depth.fx, 504.61, 0.01);
  EXPECT_NEAR(depth.cx, 332.78, 0.01);
  // An absolute path works too; a missing file names the sidecar and the path.
  ASSERT_TRUE(ApplyText("{}", &info).ok());
  Write("abs.device.json", R"({"factory_calibration_file": ")" + kCalibration.string() + R"("})");
  DeviceInfo other;
  ASSERT_TRUE(ApplySidecar(dir_ / "abs.device.json", &other).ok());
  EXPECT_TRUE(other.calibration.has_value());
  Write("bad.device.json", R"({"factory_calibration_file": "nope.json"})");
  const Status missing = ApplySidecar(dir_ / "bad.device.json", &other);
  EXPECT_EQ(missing.code(), StatusCode::kNotFound);
  EXPECT_THAT(missing.message(), HasSubstr("bad.device.json: factory_calibration_file"));
  EXPECT_THAT(missing.message(), HasSubstr("nope.json"));
  // A calibration file that is not a calibration names that file.
  Write("junk.json", R"({"CalibrationInformation": 3})");
  Write("junk.device.json", R"({"factory_calibration_file": "junk.json"})");
  const Status junk = ApplySidecar(dir_ / "junk.device.json", &other);
  EXPECT_EQ(junk.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(junk.message(), ::testing::StartsWith((dir_ / "junk.json").string()));
}

TEST_F(SidecarTest, FormatRoundTripWithEmbeddedCalibration) {
  StatusOr<std::string> blob = ReadFileToString(kCalibration);
  ASSERT_TRUE(blob.ok());
  StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(*blob);
  ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
  DeviceInfo original;
  original.serial = "001514394512";
  original.role = DeviceRole::kSubordinate;
  original.subordinate_delay_off_master_us = 320;
  original.depth_delay_off_color_us = -80;
  original.depth_mode = DepthMode::kNfovUnbinned;
  original.color_resolution = ColorResolution::k720p;
  original.fps = 30.0;
  original.calibration = *calibration;
  const std::filesystem::path path = Write("sub2.device.json", FormatDeviceSidecar(original));
  DeviceInfo back;
  ASSERT_TRUE(ApplySidecar(path, &back).ok());
  EXPECT_EQ(back.serial, original.serial);
  EXPECT_EQ(back.role, original.role);
  EXPECT_EQ(back.subordinate_delay_off_master_us, 320);
  EXPECT_EQ(back.depth_delay_off_color_us, -80);
  EXPECT_EQ(back.depth_mode, original.depth_mode);
  EXPECT_EQ(back.color_resolution, original.color_resolution);
  EXPECT_DOUBLE_EQ(back.fps, 30.0);
  ASSERT_TRUE(back.calibration.has_value());
  EXPECT_LT(TranslationDistanceMm(back.calibration->color_from_depth, calibration->color_from_depth), 1e-6);
  EXPECT_NEAR(back.calibration->ColorIntrinsics(ColorResolution::k720p).fx,
              calibration->ColorIntrinsics(ColorResolution::k720p).fx,
              1e-9);
}

TEST_F(SidecarTest, BadInput) {
  struct Case {
    std::string text;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"", "cam2.device.json: empty file"},
      {"[]", "cam2.device.json: expected a JSON object, got array"},
      {R"({"serail": "1"})",
       "cam2.device.json: unknown key 'serail' (known: version, serial, role, "
       "subordinate_delay_off_master_us, depth_delay_off_color_us, depth_mode, "
       "color_resolution, fps, factory_calibration_file, factory_calibration, notes)"},
      {R"({"version": 2})", "cam2.device.json: version: unsupported version 2 (this reader knows 1)"},
      {R"({"role": "SLAVE"})",
       "cam2.device.json: role: unknown role 'SLAVE' (STANDALONE, MASTER or SUBORDINATE)"},
      {R"({"subordinate_delay_off_master_us": "160"})",
       "cam2.device.json: subordinate_delay_off_master_us: expected an integer number of microseconds"},
      {R"({"depth_delay_off_color_us": 80.5})",
       "cam2.device.json: depth_delay_off_color_us: expected an integer number of microseconds"},
      {R"({"depth_mode": "NFOV"})", "cam2.device.json: depth_mode: unknown depth mode 'NFOV'"},
      {R"({"color_resolution": "4K"})", "cam2.device.json: color_resolution: unknown colour resolution '4K'"},
      {R"({"fps": 0})", "cam2.device.json: fps: must be in [1, 240] frames/s, got 0"},
      {R"({"fps": 1e308})", "cam2.device.json: fps: must be in [1, 240] frames/s, got 1e+308"},
      {R"({"fps": 0.5})", "cam2.device.json: fps: must be in [1, 240] frames/s, got 0.5"},
      {R"({"serial": ""})", "cam2.device.json: serial: must not be empty (devices are matched by serial)"},
      {R"({"fps": "30"})", "cam2.device.json: fps: expected a number, got string"},
      {R"({"notes": ["a", 3]})", "cam2.device.json: notes[1]: expected a string, got number"},
      {R"({"factory_calibration": 3})",
       "cam2.device.json: factory_calibration: expected the raw calibration object, got number"},
      {R"({"factory_calibration": {}, "factory_calibration_file": "c.json"})",
       "cam2.device.json: give either factory_calibration_file or factory_calibration, not both"},
      {R"({"factory_calibration_file": ""})", "cam2.device.json: factory_calibration_file: empty path"},
      {R"({"role": "MASTER", "subordinate_delay_off_master_us": 160})",
       "cam2.device.json: subordinate_delay_off_master_us: must be 0 on a MASTER device, got 160"},
      {R"({"role": "SUBORDINATE", "subordinate_delay_off_master_us": 40000})",
       "cam2.device.json: subordinate_delay_off_master_us: must be in [0, 33333.3) us (one frame period at "
       "30 fps), "
       "got 40000"},
      {R"({"subordinate_delay_off_master_us": -5})",
       "cam2.device.json: subordinate_delay_off_master_us: must be in [0, 33333.3) us (one frame period at "
       "30 fps), "
       "got -5"},
      {R"({"subordinate_delay_off_master_us": 1000000000000})",
       "cam2.device.json: subordinate_delay_off_master_us: must be in [0, 33333.3) us (one frame period at "
       "30 fps), "
       "got 1000000000000"},
      {R"({"fps": 5, "subordinate_delay_off_master_us": 200000})",
       "cam2.device.json: subordinate_delay_off_master_us: must be in [0, 200000) us (one frame period at 5 "
       "fps), "
       "got 200000"},
      {R"({"depth_delay_off_color_us": -34000})",
       "cam2.device.json: depth_delay_off_color_us: must be within one frame period, (-33333.3, 33333.3) us "
       "at 30 "
       "fps, got -34000"},
      {R"({"depth_delay_off_color_us": 1000000000000})",
       "cam2.device.json: depth_delay_off_color_us: must be within one frame period, (-33333.3, 33333.3) us "
       "at 30 "
       "fps, got 1000000000000"},
  };
  for (const Case& c : cases) {
    DeviceInfo info;
    info.serial = "unchanged";
    const Status status = ApplyText(c.text, &info);
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument) << c.text;
    EXPECT_EQ(status.message(), c.message) << c.text;
    EXPECT_EQ(info.serial, "unchanged");  // a failed apply leaves the info untouched
  }
  // A JSON syntax error and an embedded blob that is not a calibration.
  DeviceInfo info;
  EXPECT_THAT(ApplyText("{\"serial\": ", &info).message(),
              ::testing::StartsWith("cam2.device.json: JSON syntax error"));
  EXPECT_THAT(ApplyText(R"({"factory_calibration": {"CalibrationInformation": {}}})", &info).message(),
              ::testing::StartsWith("cam2.device.json: factory_calibration: "));
  EXPECT_THROW((void)ApplySidecar(dir_ / "x.json", nullptr), std::invalid_argument);
}

TEST_F(SidecarTest, SerialMustMatchTheCalibration) {
  StatusOr<std::string> blob = ReadFileToString(kCalibration);
  ASSERT_TRUE(blob.ok());
  Write("c.json", *blob);
  Write("s.device.json", R"({"serial": "000999", "factory_calibration_file": "c.json"})");
  DeviceInfo info;
  const Status status = ApplySidecar(dir_ / "s.device.json", &info);
  EXPECT_EQ(status.message(),
            (dir_ / "s.device.json").string() +
                ": serial '000999' does not match the factory calibration's '001514394512'");
}

}  // namespace
}  // namespace kinmocap
