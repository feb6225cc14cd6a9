#include "kinmocap/pipeline/world_frame_estimation.h"

#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <gtest/gtest.h>

namespace kinmocap {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
const std::filesystem::path kRecording =
    std::filesystem::path(KINMOCAP_TEST_DATA_DIR) / "pyk4a-recording" / "recording.mkv";

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * kRadToDeg;
}

// The real recording (unit 001514394512, a sensor test clip with the device sitting still): its IMU track's
// one accelerometer reading is gravity's reaction (|a| = 9.81 m/s² within 2 %), and mapped with the
// attachment's accelerometer extrinsics it points up for an upright camera: within 30 degrees of the
// depth and colour cameras' -Y. The depth and colour "up" differ by the factory depth -> colour rotation.
TEST(WorldFrameEstimation, RealRecordingGravity) {
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  ASSERT_TRUE((*reader)->info().calibration.has_value());
  const Rigid3d color_from_depth = (*reader)->info().calibration->color_from_depth;
  // The clip (0.46 s) holds ONE IMU sample (gyro 0.006 rad/s): a window of one sample must be accepted.
  std::size_t count = 0;
  while (true) {
    StatusOr<std::optional<ImuSample>> sample = (*reader)->NextImuSample();
    ASSERT_TRUE(sample.ok());
    if (!*sample) break;
    ++count;
  }
  EXPECT_EQ(count, 1u);
  GravityOptions one_sample;
  one_sample.min_window_samples = 1;
  EXPECT_EQ(ReadRecordingGravity(kRecording, color_from_depth).status().code(),
            StatusCode::kFailedPrecondition);
  StatusOr<RecordingGravity> gravity = ReadRecordingGravity(kRecording, color_from_depth, one_sample);
  ASSERT_TRUE(gravity.ok()) << gravity.status().ToString();
  std::printf(
      "real recording: |a| = %.3f m/s^2 over %d samples (%d still windows, %d rejected); up in depth "
      "(%.3f, %.3f, %.3f), %.1f deg from -Y; in colour (%.3f, %.3f, %.3f), %.1f deg from -Y\n",
      gravity->imu.magnitude_mps2,
      gravity->imu.samples_used,
      gravity->imu.windows_used,
      gravity->imu.windows_rejected,
      gravity->up_in_master_depth.x(),
      gravity->up_in_master_depth.y(),
      gravity->up_in_master_depth.z(),
      AngleDeg(gravity->up_in_master_depth, -Eigen::Vector3d::UnitY()),
      gravity->up_in_master_color.x(),
      gravity->up_in_master_color.y(),
      gravity->up_in_master_color.z(),
      AngleDeg(gravity->up_in_master_color, -Eigen::Vector3d::UnitY()));
  EXPECT_NEAR(gravity->imu.magnitude_mps2, 9.81, 0.2);
  EXPECT_GT(gravity->imu.samples_used, 0);
  EXPECT_LT(AngleDeg(gravity->up_in_master_depth, -Eigen::Vector3d::UnitY()), 30.0);
  EXPECT_LT(AngleDeg(gravity->up_in_master_color, -Eigen::Vector3d::UnitY()), 30.0);
  EXPECT_NEAR(AngleDeg(gravity->up_in_master_depth, gravity->up_in_master_color),
              RotationDistanceDeg(color_from_depth, Rigid3d::Identity()),
              5.0);
  // The sign matters: the reading, not its negative, is up.
  EXPECT_GT(AngleDeg(-gravity->up_in_master_color, -Eigen::Vector3d::UnitY()), 150.0);
}

TEST(WorldFrameEstimation, SimulatedRecordingHasNoImu) {
  const std::filesystem::path missing = std::filesystem::path(KINMOCAP_TEST_DATA_DIR) / "no-such.mkv";
  EXPECT_FALSE(ReadRecordingGravity(missing, Rigid3d::Identity()).ok());
}

// The whole chain on a simulated calibration walk: the fitted rig (joint calibration with depth offsets),
// every device's feet through its DeviceJointMap, the floor; against the simulator's floor (world z = 0).
TEST(WorldFrameEstimation, CalibrateSessionEstimatesTheWorldFrame) {
  SimulatorOptions walk = CalibrationWalkPreset();
  walk.seed = 11;
  walk.duration_s = 16.0;
  walk.phases = {{"walk", 0.0, 16.0}};
  const SimulationResult take = Simulate(walk);
  CalibrateSessionOptions options;
  options.world_frame = WorldFrameOptions{};
  StatusOr<CalibrateSessionResult> result = CalibrateSession(take.streams, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ASSERT_TRUE(result->world_frame.has_value()) << result->world_frame_error;
  ASSERT_TRUE(result->rig.world.has_value());
  EXPECT_EQ(result->rig.world->up_source, "floor");
  EXPECT_EQ(result->rig.world->floor_contacts, result->world_frame->inliers);
  const Rigid3d true_world_from_master_color =
      take.truth.devices[0].world_from_device_depth * take.truth.master_color_from_master_depth.Inverse();
  const Rigid3d true_from_estimated =
      true_world_from_master_color * result->rig.world->world_from_master_color.Inverse();
  const Eigen::Vector3d origin = true_from_estimated * Eigen::Vector3d(Eigen::Vector3d::Zero());
  const double up_deg =
      AngleDeg(true_from_estimated.rotation * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ());
  std::printf("calibrated rig: floor height error %.1f mm, up error %.2f deg, %d contacts, RMS %.1f mm\n",
              std::abs(origin.z()),
              up_deg,
              result->world_frame->inliers,
              result->world_frame->floor_rms_mm);
  EXPECT_LE(std::abs(origin.z()), 10.0);
  EXPECT_LE(up_deg, 0.5);
  // Without the option there is none.
  StatusOr<CalibrateSessionResult> plain = CalibrateSession(take.streams, CalibrateSessionOptions());
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(plain->rig.world.has_value());
}

// The master's gravity (as ReadRecordingGravity gives it, in the master depth frame) sets "up": exact gravity
// gives the true up; gravity tilted by 3 degrees tilts the world with it, and the floor's own normal is
// reported 3 degrees off gravity.
TEST(WorldFrameEstimation, CalibrateSessionTakesUpFromGravity) {
  SimulatorOptions walk = CalibrationWalkPreset();
  walk.seed = 12;
  walk.duration_s = 16.0;
  walk.phases = {{"walk", 0.0, 16.0}};
  const SimulationResult take = Simulate(walk);
  const Rigid3d true_world_from_master_color =
      take.truth.devices[0].world_from_device_depth * take.truth.master_color_from_master_depth.Inverse();
  const Eigen::Vector3d true_up_in_depth =
      take.truth.devices[0].world_from_device_depth.rotation.inverse() * Eigen::Vector3d::UnitZ();
  for (const double tilt_deg : {0.0, 3.0}) {
    const Eigen::Vector3d gravity =
        Eigen::AngleAxisd(tilt_deg * 3.14159265358979323846 / 180.0, Eigen::Vector3d::UnitX()) *
        true_up_in_depth;
    CalibrateSessionOptions options;
    options.world_frame = WorldFrameOptions{};
    options.gravity_up_in_master_depth = gravity.normalized();
    StatusOr<CalibrateSessionResult> result = CalibrateSession(take.streams, options);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    ASSERT_TRUE(result->rig.world.has_value()) << result->world_frame_error;
    EXPECT_EQ(result->rig.world->up_source, "gravity");
    const Rigid3d true_from_estimated =
        true_world_from_master_color * result->rig.world->world_from_master_color.Inverse();
    const double up_deg =
        AngleDeg(true_from_estimated.rotation * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ());
    ASSERT_TRUE(result->world_frame->floor_gravity_angle_deg.has_value());
    std::printf("gravity tilted %.1f deg: up error %.3f deg, floor %.2f deg off gravity\n",
                tilt_deg,
                up_deg,
                *result->world_frame->floor_gravity_angle_deg);
    EXPECT_NEAR(up_deg, tilt_deg, 0.05);
    EXPECT_NEAR(*result->world_frame->floor_gravity_angle_deg, tilt_deg, 0.5);
  }
}

}  // namespace
}  // namespace kinmocap
