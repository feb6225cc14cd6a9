// The run-time loaded SDK against kinmocap's stand-in libk4a (device/standin/k4a_standin.cc): loading by path
// and by $KINMOCAP_K4A_LIBRARY, the missing-SDK message, and the devices, roles and warnings of emulated
// rigs.
#include "kinmocap/device/connected_devices.h"

#include <cstdlib>
#include <gtest/gtest.h>
#include <string>

namespace kinmocap {
namespace {

const std::string kStandin = KINMOCAP_K4A_STANDIN;  // the built libk4a.so.1.4 stand-in

class StandinRig : public ::testing::Test {
 protected:
  void TearDown() override {
    unsetenv("KINMOCAP_K4A_STANDIN_DEVICES");
    unsetenv("KINMOCAP_K4A_STANDIN_CABLES");
    unsetenv("KINMOCAP_K4A_STANDIN_OLD_FIRMWARE");
    unsetenv(kK4aLibraryVariable);
  }
};

TEST_F(StandinRig, ADaisyChainOfThree) {
  StatusOr<std::shared_ptr<const K4aLibrary>> k4a = K4aLibrary::Load(kStandin);
  ASSERT_TRUE(k4a.ok()) << k4a.status().message();
  EXPECT_NE((*k4a)->path().find("libk4a.so.1.4"), std::string::npos) << (*k4a)->path();
  EXPECT_TRUE((*k4a)->is_standin());
  StatusOr<std::vector<ConnectedDevice>> devices = ListConnectedDevices(**k4a);
  ASSERT_TRUE(devices.ok()) << devices.status().message();
  ASSERT_EQ(devices->size(), 3u);
  EXPECT_EQ((*devices)[0].serial, "SIM000000000");
  EXPECT_EQ((*devices)[2].serial, "SIM000000002");
  EXPECT_EQ((*devices)[0].role, DeviceRole::kMaster);
  EXPECT_TRUE((*devices)[0].sync_out);
  EXPECT_FALSE((*devices)[0].sync_in);
  EXPECT_EQ((*devices)[1].role, DeviceRole::kSubordinate);
  EXPECT_TRUE((*devices)[1].sync_in && (*devices)[1].sync_out);
  EXPECT_EQ((*devices)[2].role, DeviceRole::kSubordinate);
  EXPECT_FALSE((*devices)[2].sync_out);
  EXPECT_EQ(FirmwareVersionText((*devices)[1].color), "1.6.110");
  EXPECT_EQ(FirmwareVersionText((*devices)[1].depth), "1.6.79");
  EXPECT_EQ((*devices)[1].signature, "Microsoft");
  EXPECT_TRUE(ChainWarnings(*devices).empty());
  // Every device was closed again: they open a second time.
  StatusOr<std::vector<ConnectedDevice>> again = ListConnectedDevices(**k4a);
  ASSERT_TRUE(again.ok()) << again.status().message();
}

TEST_F(StandinRig, NoCablesMeansStandaloneAndOldFirmwareIsAWarning) {
  setenv("KINMOCAP_K4A_STANDIN_CABLES", "none", 1);
  setenv("KINMOCAP_K4A_STANDIN_OLD_FIRMWARE", "1", 1);
  StatusOr<std::shared_ptr<const K4aLibrary>> k4a = K4aLibrary::Load(kStandin);
  ASSERT_TRUE(k4a.ok()) << k4a.status().message();
  StatusOr<std::vector<ConnectedDevice>> devices = ListConnectedDevices(**k4a);
  ASSERT_TRUE(devices.ok());
  for (const ConnectedDevice& d : *devices) EXPECT_EQ(d.role, DeviceRole::kStandalone);
  const std::vector<std::string> warnings = ChainWarnings(*devices);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("SIM000000001 has 1.6.108"), std::string::npos) << warnings[0];
}

TEST_F(StandinRig, TheVariableNamesTheLibraryAndNoDeviceIsNotAnError) {
  setenv(kK4aLibraryVariable, kStandin.c_str(), 1);
  setenv("KINMOCAP_K4A_STANDIN_DEVICES", "0", 1);
  StatusOr<std::shared_ptr<const K4aLibrary>> k4a = K4aLibrary::Load();
  ASSERT_TRUE(k4a.ok()) << k4a.status().message();
  StatusOr<std::vector<ConnectedDevice>> devices = ListConnectedDevices(**k4a);
  ASSERT_TRUE(devices.ok());
  EXPECT_TRUE(devices->empty());
}

TEST_F(StandinRig, AMissingSdkNamesTheLibraryAndTheVariable) {
  const StatusOr<std::shared_ptr<const K4aLibrary>> missing = K4aLibrary::Load("libk4a-not-here.so.1.4");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("'libk4a-not-here.so.1.4'"), std::string::npos);
  EXPECT_NE(missing.status().message().find(kK4aLibraryVariable), std::string::npos);
  // A library without the functions (not a libk4a) names the first one missing.
  const StatusOr<std::shared_ptr<const K4aLibrary>> wrong = K4aLibrary::Load("libm.so.6");
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("k4a_device_get_installed_count"), std::string::npos)
      << wrong.status().message();
}

TEST(RoleFromSyncJacks, AsMicrosoftsSyncDocumentationSays) {
  EXPECT_EQ(RoleFromSyncJacks(false, true), DeviceRole::kMaster);
  EXPECT_EQ(RoleFromSyncJacks(true, false), DeviceRole::kSubordinate);
  EXPECT_EQ(RoleFromSyncJacks(true, true), DeviceRole::kSubordinate);
  EXPECT_EQ(RoleFromSyncJacks(false, false), DeviceRole::kStandalone);
}

}  // namespace
}  // namespace kinmocap
