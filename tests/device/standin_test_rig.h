// Shared by the device tests that drive kinmocap's stand-in SDK libraries (device/standin) with small rig
// scripts (device/standin_rig.h): a factory calibration, a daisy chain of scripted devices, and a fixture
// with a scratch folder, the stand-in's call log ($KINMOCAP_K4A_STANDIN_LOG) and the script it plays.
#pragma once

#include "kinmocap/device/k4abt_library.h"
#include "kinmocap/device/standin_rig.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <gtest/gtest.h>
#include <string>
#include <unistd.h>
#include <vector>

namespace kinmocap::testing {

// A plausible factory calibration of `serial` (depth fx, fy = depth_fx, normalized).
inline FactoryCalibration StandinCalibration(const std::string& serial, double depth_fx = 0.49) {
  FactoryCalibration c;
  c.serial = serial;
  c.depth.sensor_width = c.depth.sensor_height = 1024;
  c.depth.cx = c.depth.cy = 0.5;
  c.depth.fx = c.depth.fy = depth_fx;
  c.color.sensor_width = 4096;
  c.color.sensor_height = 3072;
  c.color.cx = 0.5;
  c.color.cy = 0.5;
  c.color.fx = 0.47;
  c.color.fy = 0.63;
  c.color_from_depth.translation_mm = Eigen::Vector3d(-32.0, -2.0, 4.0);
  c.color.camera_from_depth = c.color_from_depth;
  return c;
}

// A daisy chain: device 0 master (sync-out only), then in+out, the last sync-in only; serials SIM00000000d,
// 200 Hz IMU, seconds * 30 frames per device, frame i of device d = frame(d, i).
template <typename Frame>
StandinRig StandinChain(int devices, double seconds, Frame frame, double depth_fx_step = 0.0) {
  StandinRig rig;
  for (int d = 0; d < devices; ++d) {
    StandinDevice& device = rig.devices.emplace_back();
    device.serial = "SIM00000000" + std::to_string(d);
    device.sync_in = d > 0;
    device.sync_out = d + 1 < devices;
    device.calibration = StandinCalibration(device.serial, 0.49 + depth_fx_step * d);
    device.imu_rate_hz = 200;
    for (int i = 0; i < static_cast<int>(seconds * 30); ++i) device.stream.frames.push_back(frame(d, i));
  }
  return rig;
}

// A scratch folder per test (removed after it), the stand-in's log in it, and the script set by Script().
class StandinRigTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() / ("kinmocap_" + std::string(info->test_suite_name()) +
                                                     "_" + std::to_string(::getpid()) + "_" + info->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    log_ = dir_ / "standin.log";
    setenv(kStandinLogVariable, log_.c_str(), 1);
  }
  void TearDown() override {
    unsetenv(kStandinRigVariable);
    unsetenv(kStandinLogVariable);
    unsetenv(kK4abtLibraryVariable);
    std::error_code ignored;
    std::filesystem::remove_all(dir_, ignored);
  }

  void Script(const StandinRig& rig) {
    script_ = rig;
    const std::filesystem::path path = dir_ / "rig.kmsr";
    ASSERT_TRUE(WriteStandinRig(path, rig).ok());
    setenv(kStandinRigVariable, path.c_str(), 1);
  }

  std::vector<std::string> LogLines() const {
    std::ifstream in(log_);
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    return lines;
  }

  std::filesystem::path dir_, log_;
  StandinRig script_;
};

}  // namespace kinmocap::testing
