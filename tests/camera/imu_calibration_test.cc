#include "kinmocap/camera/imu_calibration.h"

#include "kinmocap/camera/calibration.h"

#include "real_calibration.h"

#include <cmath>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace kinmocap {
namespace {

using ::testing::HasSubstr;
using Json = nlohmann::json;

constexpr char kFactoryCopy[] =
    KINMOCAP_TEST_DATA_DIR "/azure-kinect-calibrations/factory_calibration_001514394512.json";

// Unit 001514394512 (both real files: the pyk4a recording's attachment and the factory copy): the
// accelerometer's Rt as printed in the blob, translation metres -> mm.
TEST(ImuCalibration, RealAccelerometerExtrinsics) {
  for (const char* path : {test_data::kPyk4aCalibration, kFactoryCopy}) {
    StatusOr<InertialExtrinsics> imu = ParseInertialExtrinsicsJson(test_data::ReadTestFile(path));
    ASSERT_TRUE(imu.ok()) << path << ": " << imu.status().ToString();
    ASSERT_TRUE(imu->accelerometer_from_depth.has_value());
    ASSERT_TRUE(imu->gyroscope_from_depth.has_value());
    const Eigen::Matrix3d r = imu->accelerometer_from_depth->RotationMatrix();
    EXPECT_NEAR(r(0, 1), 0.1084766760468483, 1e-6);
    EXPECT_NEAR(r(1, 0), -0.9999940395355225, 1e-6);
    EXPECT_NEAR(r(2, 1), 0.994095504283905, 1e-6);
    EXPECT_NEAR(imu->accelerometer_from_depth->translation_mm.x(), -50.9832426905632, 1e-6);
    EXPECT_NEAR(imu->accelerometer_from_depth->translation_mm.y(), 3.4723200369626284, 1e-6);
    // The depth camera's forward (+Z) is the accelerometer's -X; its down (+Y) is the accelerometer's +Z
    // tilted about 6 degrees (the depth camera's tilt in the housing).
    const Eigen::Vector3d forward = r * Eigen::Vector3d::UnitZ();
    EXPECT_GT(-forward.x(), 0.99);
    const Eigen::Vector3d down = r * Eigen::Vector3d::UnitY();
    EXPECT_NEAR(std::acos(down.z()) * 180.0 / M_PI, 6.2, 0.3);
    // The gyroscope sits at the depth camera's origin in the blob, axes within 0.3 degrees of the
    // accelerometer's.
    EXPECT_LT(imu->gyroscope_from_depth->translation_mm.norm(), 1e-9);
    EXPECT_LT(RotationDistanceDeg(*imu->gyroscope_from_depth, *imu->accelerometer_from_depth), 0.3);
  }
}

TEST(ImuCalibration, AbsentAndBad) {
  Json blob = Json::parse(test_data::ReadTestFile(test_data::kPyk4aCalibration));
  Json no_imu = blob;
  no_imu["CalibrationInformation"].erase("InertialSensors");
  StatusOr<InertialExtrinsics> none = ParseInertialExtrinsicsJson(no_imu.dump());
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->accelerometer_from_depth.has_value());
  // The simulator's blobs carry an empty array.
  StatusOr<FactoryCalibration> factory = ParseFactoryCalibrationJson(blob.dump());
  ASSERT_TRUE(factory.ok());
  StatusOr<InertialExtrinsics> simulated = ParseInertialExtrinsicsJson(FactoryCalibrationToJson(*factory));
  ASSERT_TRUE(simulated.ok());
  EXPECT_FALSE(simulated->accelerometer_from_depth.has_value());
  Json scaled = blob;
  for (Json& sensor : scaled["CalibrationInformation"]["InertialSensors"]) {
    if (sensor["SensorType"] == "CALIBRATION_InertialSensorType_Accelerometer") {
      for (Json& v : sensor["Rt"]["Rotation"]) v = v.get<double>() * 1.1;
    }
  }
  StatusOr<InertialExtrinsics> bad = ParseInertialExtrinsicsJson(scaled.dump());
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("InertialSensors[1].Rt.Rotation: not a rotation matrix"));
  EXPECT_FALSE(ParseInertialExtrinsicsJson("{").ok());
}

}  // namespace
}  // namespace kinmocap
