#include "kinmocap/camera/physical_limits.h"

#include <cmath>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <limits>

namespace kinmocap {
namespace {

using ::testing::HasSubstr;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(PhysicalLimitsTest, FpsBounds) {
  for (double fps : {1.0, 5.0, 15.0, 30.0, 240.0}) EXPECT_TRUE(CheckFps(fps, "fps").ok()) << fps;
  for (double fps : {0.0, 0.999, 240.001, 1e308, -30.0, kInf, kNaN}) {
    const Status status = CheckFps(fps, "fps");
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument) << fps;
    EXPECT_THAT(status.message(), HasSubstr("fps: must be in [1, 240] frames/s, got ")) << fps;
  }
  EXPECT_THAT(CheckFps(1e308, "header: key 'fps'").message(),
              HasSubstr("header: key 'fps': must be in [1, 240]"));
  EXPECT_THAT(CheckFps(1e308, "fps").message(), HasSubstr("got 1e+308"));
}

TEST(PhysicalLimitsTest, SubordinateDelayWithinOneFrame) {
  // 30 fps: period 33333.3 us.
  EXPECT_TRUE(CheckSubordinateDelay(0, 30.0, "d").ok());
  EXPECT_TRUE(CheckSubordinateDelay(160, 30.0, "d").ok());
  EXPECT_TRUE(CheckSubordinateDelay(33333, 30.0, "d").ok());
  EXPECT_FALSE(CheckSubordinateDelay(33334, 30.0, "d").ok());
  EXPECT_TRUE(CheckSubordinateDelay(199999, 5.0, "d").ok());  // 5 fps: period 200000 us
  EXPECT_FALSE(CheckSubordinateDelay(200000, 5.0, "d").ok());
  const Status negative = CheckSubordinateDelay(-5, 30.0, "subordinate_delay_off_master_us");
  EXPECT_EQ(
      negative.message(),
      "subordinate_delay_off_master_us: must be in [0, 33333.3) us (one frame period at 30 fps), got -5");
  EXPECT_THAT(CheckSubordinateDelay(1'000'000'000'000, 30.0, "d").message(), HasSubstr("got 1000000000000"));
}

TEST(PhysicalLimitsTest, DepthDelayWithinOneFrameEitherWay) {
  EXPECT_TRUE(CheckDepthDelay(-5, 30.0, "d").ok());  // negative is legal for the depth delay
  EXPECT_TRUE(CheckDepthDelay(-33333, 30.0, "d").ok());
  EXPECT_TRUE(CheckDepthDelay(33333, 30.0, "d").ok());
  EXPECT_FALSE(CheckDepthDelay(-33334, 30.0, "d").ok());
  EXPECT_FALSE(CheckDepthDelay(33334, 30.0, "d").ok());
  EXPECT_THAT(
      CheckDepthDelay(1'000'000'000'000, 30.0, "depth_delay_off_color_us").message(),
      HasSubstr("depth_delay_off_color_us: must be within one frame period, (-33333.3, 33333.3) us at 30 "
                "fps, got 1000000000000"));
}

TEST(PhysicalLimitsTest, SerialNotEmpty) {
  EXPECT_TRUE(CheckSerial("000123", "serial").ok());
  EXPECT_THAT(CheckSerial("", "serial").message(), HasSubstr("serial: must not be empty"));
}

TEST(PhysicalLimitsTest, TranslationWithin100Metres) {
  EXPECT_TRUE(CheckTranslation(Eigen::Vector3d(2391.4, -41.7, 1512.9), "t").ok());
  EXPECT_TRUE(CheckTranslation(Eigen::Vector3d(1e5, -1e5, 0), "t").ok());  // exactly 100 m per axis
  for (const Eigen::Vector3d& t : {Eigen::Vector3d(1e308, 0, 0),
                                   Eigen::Vector3d(0, 1e30, 0),
                                   Eigen::Vector3d(0, 0, -100000.5),
                                   Eigen::Vector3d(kNaN, 0, 0),
                                   Eigen::Vector3d(0, kInf, 0)}) {
    const Status status = CheckTranslation(t, "devices[1].m");
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument) << t.transpose();
    EXPECT_THAT(status.message(), HasSubstr("devices[1].m: translation ("));
    EXPECT_THAT(status.message(), HasSubstr("mm is beyond the physical limit of 100 m (1e5 mm) per axis"));
  }
  EXPECT_THAT(CheckTranslation(Eigen::Vector3d(1e308, 0, 0), "t").message(), HasSubstr("(1e+308, 0, 0) mm"));
}

TEST(PhysicalLimitsTest, UnitQuaternionTolerance) {
  EXPECT_TRUE(CheckUnitQuaternion(1, 0, 0, 0, "q").ok());
  EXPECT_TRUE(CheckUnitQuaternion(1.0009, 0, 0, 0, "q").ok());  // within 1e-3
  EXPECT_FALSE(CheckUnitQuaternion(1.0011, 0, 0, 0, "q").ok());
  EXPECT_FALSE(CheckUnitQuaternion(0.5, 0.5, 0.5, 0.4, "q").ok());  // norm 0.95
  EXPECT_THAT(CheckUnitQuaternion(0, 0, 0, 0, "q").message(), HasSubstr("q: not a unit quaternion (norm 0"));
  EXPECT_FALSE(CheckUnitQuaternion(kNaN, 0, 0, 0, "q").ok());
}

TEST(PhysicalLimitsTest, DeviceInfoLimitsNameTheField) {
  DeviceInfo info;
  info.serial = "A";
  EXPECT_TRUE(CheckDeviceInfoLimits(info).ok());
  DeviceInfo bad = info;
  bad.serial = "";
  EXPECT_THAT(CheckDeviceInfoLimits(bad, "x.").message(), HasSubstr("x.serial: must not be empty"));
  bad = info;
  bad.fps = 1e308;
  EXPECT_THAT(CheckDeviceInfoLimits(bad).message(), HasSubstr("fps: must be in [1, 240]"));
  bad = info;
  bad.subordinate_delay_off_master_us = -5;
  EXPECT_THAT(CheckDeviceInfoLimits(bad).message(),
              HasSubstr("subordinate_delay_off_master_us: must be in [0, "));
  bad = info;
  bad.depth_delay_off_color_us = 1'000'000'000'000;
  EXPECT_THAT(CheckDeviceInfoLimits(bad).message(),
              HasSubstr("depth_delay_off_color_us: must be within one frame"));
}

}  // namespace
}  // namespace kinmocap
