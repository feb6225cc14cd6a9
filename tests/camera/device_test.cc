// camera/device.h: the device role names (the suffixes of the Azure Kinect SDK's k4a_wired_sync_mode_t,
// K4A_WIRED_SYNC_MODE_STANDALONE / _MASTER / _SUBORDINATE, which k4arecorder also writes verbatim as the
// K4A_WIRED_SYNC_MODE tag) and their case-insensitive parser, and what a DeviceInfo says before anything
// is known about the device. (Depth-mode and colour-resolution names live in camera/calibration.h and
// are tested in calibration_test.cc; device.h defines no timing constants.)
#include "kinmocap/camera/device.h"

#include <gtest/gtest.h>
#include <string>

namespace kinmocap {
namespace {

TEST(DeviceRoleName, SdkSyncModeNames) {
  EXPECT_EQ(DeviceRoleName(DeviceRole::kStandalone), "STANDALONE");
  EXPECT_EQ(DeviceRoleName(DeviceRole::kMaster), "MASTER");
  EXPECT_EQ(DeviceRoleName(DeviceRole::kSubordinate), "SUBORDINATE");
}

TEST(DeviceRoleFromName, RoundTrip) {
  for (const DeviceRole role : {DeviceRole::kStandalone, DeviceRole::kMaster, DeviceRole::kSubordinate}) {
    EXPECT_EQ(DeviceRoleFromName(DeviceRoleName(role)), role) << DeviceRoleName(role);
  }
}

TEST(DeviceRoleFromName, CaseInsensitiveWithTheSubAbbreviation) {
  EXPECT_EQ(DeviceRoleFromName("master"), DeviceRole::kMaster);
  EXPECT_EQ(DeviceRoleFromName("Master"), DeviceRole::kMaster);
  EXPECT_EQ(DeviceRoleFromName("standalone"), DeviceRole::kStandalone);
  EXPECT_EQ(DeviceRoleFromName("StandAlone"), DeviceRole::kStandalone);
  EXPECT_EQ(DeviceRoleFromName("subordinate"), DeviceRole::kSubordinate);
  EXPECT_EQ(DeviceRoleFromName("SUB"), DeviceRole::kSubordinate);
  EXPECT_EQ(DeviceRoleFromName("sub"), DeviceRole::kSubordinate);
}

TEST(DeviceRoleFromName, UnknownNames) {
  for (const char* name : {"",
                           "MASTERS",
                           "MAST",
                           "SUBORD",
                           "slave",
                           " MASTER",
                           "MASTER ",
                           "K4A_WIRED_SYNC_MODE_MASTER",
                           "STANDALONE\n",
                           "0",
                           "1"}) {
    EXPECT_EQ(DeviceRoleFromName(name), std::nullopt) << "'" << name << "'";
  }
  // A string_view that is not NUL-terminated: only its characters count.
  const std::string text = "MASTERX";
  EXPECT_EQ(DeviceRoleFromName(std::string_view(text).substr(0, 6)), DeviceRole::kMaster);
}

// K4A_DEVICE_CONFIG_INIT_DISABLE_ALL is standalone with zero delays at 30 fps; kinmocap's defaults for a
// device it knows nothing about match that, with NFOV unbinned depth and 720P colour.
TEST(DeviceInfo, Defaults) {
  const DeviceInfo info;
  EXPECT_TRUE(info.serial.empty());
  EXPECT_EQ(info.role, DeviceRole::kStandalone);
  EXPECT_EQ(info.subordinate_delay_off_master_us, 0);
  EXPECT_EQ(info.depth_delay_off_color_us, 0);
  EXPECT_EQ(info.depth_mode, DepthMode::kNfovUnbinned);
  EXPECT_EQ(info.color_resolution, ColorResolution::k720p);
  EXPECT_EQ(info.fps, 30.0);
  EXPECT_FALSE(info.calibration.has_value());
  EXPECT_TRUE(info.source.empty());
  EXPECT_TRUE(info.notes.empty());
  const DeviceStream stream;
  EXPECT_TRUE(stream.frames.empty());
}

}  // namespace
}  // namespace kinmocap
