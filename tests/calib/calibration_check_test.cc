#include "kinmocap/calib/calibration_check.h"

#include "kinmocap/sim/simulator.h"
#include "kinmocap/sync/synchronizer.h"

#include "calib/rig_takes.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <gtest/gtest.h>
#include <random>
#include <stdexcept>

namespace kinmocap {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

struct Take {
  std::vector<DeviceStream> streams;
  std::vector<SyncedSet> sets;
};

Take MakeTake(const SimulatorOptions& options) {
  Take take;
  take.streams = Simulate(options).streams;
  take.sets = Synchronize(take.streams, SyncOptions{}).sets;
  return take;
}

RigCalibration CalibrateRig(const Take& take) {
  StatusOr<RigCalibration> rig = CalibrateFromJoints(take.streams, take.sets, JointCalibrationOptions{});
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  return rig.ok() ? *rig : RigCalibration{};
}

CalibrationCheckResult Check(const RigCalibration& rig, const Take& take) {
  StatusOr<CalibrationCheckResult> check = CheckCalibration(rig, take.streams, take.sets);
  EXPECT_TRUE(check.ok()) << check.status().ToString();
  return check.ok() ? *check : CalibrationCheckResult{};
}

class CalibrationCheck : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    rig_take_ = new Take(MakeTake(testing::RigTake(kSeed, 0, std::nullopt, 16.0)));
    rig_ = new RigCalibration(CalibrateRig(*rig_take_));
  }
  static void TearDownTestSuite() {
    delete rig_;
    delete rig_take_;
  }
  static constexpr std::int64_t kSeed = 5;
  static Take* rig_take_;
  static RigCalibration* rig_;
};
Take* CalibrationCheck::rig_take_ = nullptr;
RigCalibration* CalibrationCheck::rig_ = nullptr;

TEST_F(CalibrationCheck, UnmovedRigAgreesWithSaneUncertainty) {
  const CalibrationCheckResult check = Check(*rig_, MakeTake(testing::RigTake(kSeed, 1)));
  ASSERT_EQ(check.devices.size(), 2u);
  EXPECT_FALSE(check.any_moved) << check.Report();
  for (const DeviceCalibrationCheck& device : check.devices) {
    EXPECT_FALSE(device.moved) << check.Report();
    EXPECT_GT(device.frames_used, 100);
    EXPECT_GT(device.joint_pairs_used, 1000);
    // The statistical sigma of an 8 s take: millimetres and hundredths of a degree, not zero.
    EXPECT_GT(device.translation_sigma_mm, 0.1);
    EXPECT_LT(device.translation_sigma_mm, 10.0);
    EXPECT_GT(device.rotation_sigma_deg, 0.005);
    EXPECT_LT(device.rotation_sigma_deg, 0.5);
    // The floor is in the total, in quadrature.
    const double floor_mm = CalibrationCheckOptions().systematic_translation_mm;
    EXPECT_GE(device.translation_total_sigma_mm, floor_mm);
    EXPECT_NEAR(device.translation_total_sigma_mm, std::hypot(device.translation_sigma_mm, floor_mm), 1e-9);
    EXPECT_NEAR(device.translation_significance,
                device.translation_difference_mm / device.translation_total_sigma_mm,
                1e-9);
  }
  EXPECT_NE(check.Report().find("device 'SIM000000001': ok"), std::string::npos) << check.Report();
}

TEST_F(CalibrationCheck, TranslatedDeviceIsFlagged) {
  testing::Move move;
  move.device = 2;
  // Clearly beyond the take-to-take spread (docs/calibration.md measures 20 mm moves over 20 seeds).
  move.world_translation_mm = Eigen::Vector3d(24.0, -24.0, 10.0);  // 35.4 mm
  const CalibrationCheckResult check = Check(*rig_, MakeTake(testing::RigTake(kSeed, 2, move)));
  ASSERT_EQ(check.devices.size(), 2u);
  EXPECT_TRUE(check.any_moved);
  EXPECT_FALSE(check.devices[0].moved) << check.Report();
  EXPECT_TRUE(check.devices[1].moved) << check.Report();
  EXPECT_NEAR(check.devices[1].translation_difference_mm, 35.4, 12.0) << check.Report();
  EXPECT_GE(check.devices[1].translation_significance, 3.0);
  EXPECT_NE(check.Report().find("device 'SIM000000002': MOVED"), std::string::npos) << check.Report();
}

TEST_F(CalibrationCheck, TurnedDeviceIsFlagged) {
  testing::Move move;
  move.device = 1;
  move.rotation_in_device = Eigen::Vector3d(0.3, 1.0, 0.0).normalized() * (2.0 * kDegToRad);
  const CalibrationCheckResult check = Check(*rig_, MakeTake(testing::RigTake(kSeed, 3, move)));
  ASSERT_EQ(check.devices.size(), 2u);
  EXPECT_TRUE(check.devices[0].moved) << check.Report();
  EXPECT_FALSE(check.devices[1].moved) << check.Report();
  EXPECT_NEAR(check.devices[0].rotation_difference_deg, 2.0, 0.5) << check.Report();
}

// The joint test: with each test's threshold above its significance, only sqrt(s_t² + s_r²) can flag the
// turn, and does exactly when it reaches joint_significance_sigmas.
TEST_F(CalibrationCheck, TheJointTestFlagsWhatEachAloneMisses) {
  testing::Move move;
  move.device = 1;
  move.rotation_in_device = Eigen::Vector3d(0.3, 1.0, 0.0).normalized() * (1.0 * kDegToRad);
  const Take take = MakeTake(testing::RigTake(kSeed, 3, move));
  const CalibrationCheckResult plain = Check(*rig_, take);
  ASSERT_EQ(plain.devices.size(), 2u);
  const DeviceCalibrationCheck& d = plain.devices[0];
  EXPECT_NEAR(d.joint_significance, std::hypot(d.translation_significance, d.rotation_significance), 1e-12);
  CalibrationCheckOptions options;
  options.significance_sigmas = std::max(d.translation_significance, d.rotation_significance) + 0.1;
  options.joint_significance_sigmas = 0.5 * (options.significance_sigmas - 0.1 + d.joint_significance);
  ASSERT_LT(options.joint_significance_sigmas, d.joint_significance);
  StatusOr<CalibrationCheckResult> joint = CheckCalibration(*rig_, take.streams, take.sets, options);
  ASSERT_TRUE(joint.ok()) << joint.status().ToString();
  EXPECT_TRUE(joint->devices[0].moved) << joint->Report();
  EXPECT_NE(joint->Report().find("together"), std::string::npos) << joint->Report();
  options.joint_significance_sigmas = d.joint_significance + 0.1;
  StatusOr<CalibrationCheckResult> neither = CheckCalibration(*rig_, take.streams, take.sets, options);
  ASSERT_TRUE(neither.ok()) << neither.status().ToString();
  EXPECT_FALSE(neither->devices[0].moved) << neither->Report();
}

TEST_F(CalibrationCheck, TakeOfAnotherRigIsRefused) {
  RigCalibration other = *rig_;
  other.devices[2].serial = "OTHER";
  const StatusOr<CalibrationCheckResult> check = CheckCalibration(other, rig_take_->streams, rig_take_->sets);
  ASSERT_FALSE(check.ok());
  EXPECT_EQ(check.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(check.status().message().find("SIM000000002"), std::string::npos) << check.status().message();

  RigCalibration master = *rig_;
  std::swap(master.devices[0], master.devices[1]);
  const StatusOr<CalibrationCheckResult> swapped =
      CheckCalibration(master, rig_take_->streams, rig_take_->sets);
  ASSERT_FALSE(swapped.ok());
  EXPECT_NE(swapped.status().message().find("master"), std::string::npos) << swapped.status().message();
}

// The detection goals over 20 seeds (issue 13 item 3), printed; minutes, so not run by default:
//   build/tests/calib_calibration_check_test --gtest_also_run_disabled_tests --gtest_filter='*Measure*'
// (KINMOCAP_RIG_TAKE_S, KINMOCAP_CHECK_TAKE_S: the rig's take and the checked takes, s, default 30 and 10).
// Per seed s: the rig from take 0; take 1 of the same
// rig checked (false alarms); take 2 with a subordinate translated 20 mm in a random direction, take 3 with
// it turned 1 degree about a random axis (detections, counted only when the other device stays ok).
TEST(CalibrationCheckMeasure, DISABLED_MeasureDetection) {
  const char* length = std::getenv("KINMOCAP_CHECK_TAKE_S");
  const double take_s = length != nullptr ? std::atof(length) : 10.0;
  const char* rig_length = std::getenv("KINMOCAP_RIG_TAKE_S");
  const double rig_s = rig_length != nullptr ? std::atof(rig_length) : 30.0;
  const int seeds = 20;
  int false_alarms = 0, detected_20mm = 0, detected_1deg = 0;
  double max_mm = 0.0, max_deg = 0.0, min_sig_20 = 1e9, min_sig_1 = 1e9, max_sig_unmoved = 0.0;
  std::mt19937_64 random(11);
  std::normal_distribution<double> normal;
  const auto random_unit = [&]() {
    const Eigen::Vector3d v(normal(random), normal(random), normal(random));
    return Eigen::Vector3d(v.normalized());
  };
  for (int s = 1; s <= seeds; ++s) {
    const RigCalibration rig = CalibrateRig(MakeTake(testing::RigTake(s, 0, std::nullopt, rig_s)));
    const CalibrationCheckResult unmoved = Check(rig, MakeTake(testing::RigTake(s, 1, std::nullopt, take_s)));
    false_alarms += unmoved.any_moved ? 1 : 0;
    for (const DeviceCalibrationCheck& d : unmoved.devices) {
      max_mm = std::max(max_mm, d.translation_difference_mm);
      max_deg = std::max(max_deg, d.rotation_difference_deg);
      max_sig_unmoved = std::max({max_sig_unmoved, d.translation_significance, d.rotation_significance});
      std::printf(
          "seed %2d unmoved %s: %5.1f mm (stat %4.1f, sig %4.1f), %5.3f deg (stat %5.3f, sig %4.1f), "
          "camera %5.1f mm\n",
          s,
          d.serial.c_str(),
          d.translation_difference_mm,
          d.translation_sigma_mm,
          d.translation_significance,
          d.rotation_difference_deg,
          d.rotation_sigma_deg,
          d.rotation_significance,
          d.camera_translation_difference_mm);
    }
    testing::Move shift;
    shift.device = 1 + s % 2;
    shift.world_translation_mm = 20.0 * random_unit();
    const CalibrationCheckResult shifted = Check(rig, MakeTake(testing::RigTake(s, 2, shift, take_s)));
    const DeviceCalibrationCheck& sd = shifted.devices.at(static_cast<std::size_t>(shift.device - 1));
    const bool other_ok = !shifted.devices.at(static_cast<std::size_t>(2 - shift.device)).moved;
    detected_20mm += sd.moved && other_ok ? 1 : 0;
    min_sig_20 = std::min(min_sig_20, sd.translation_significance);
    std::printf(
        "seed %2d moved 20 mm: %5.1f mm (stat %4.1f, sig %4.1f), %5.3f deg (stat %5.3f, sig %4.1f): %s\n",
        s,
        sd.translation_difference_mm,
        sd.translation_sigma_mm,
        sd.translation_significance,
        sd.rotation_difference_deg,
        sd.rotation_sigma_deg,
        sd.rotation_significance,
        sd.moved ? (other_ok ? "detected" : "detected, other device false alarm") : "MISSED");
    testing::Move turn;
    turn.device = 2 - s % 2;
    turn.rotation_in_device = random_unit() * kDegToRad;
    const CalibrationCheckResult turned = Check(rig, MakeTake(testing::RigTake(s, 3, turn, take_s)));
    const DeviceCalibrationCheck& td = turned.devices.at(static_cast<std::size_t>(turn.device - 1));
    const bool other_ok_turn = !turned.devices.at(static_cast<std::size_t>(2 - turn.device)).moved;
    detected_1deg += td.moved && other_ok_turn ? 1 : 0;
    min_sig_1 = std::min(min_sig_1, std::max(td.rotation_significance, td.translation_significance));
    std::printf(
        "seed %2d turned 1 deg: %5.1f mm (stat %4.1f, sig %4.1f), %5.3f deg (stat %5.3f, sig %4.1f): %s\n",
        s,
        td.translation_difference_mm,
        td.translation_sigma_mm,
        td.translation_significance,
        td.rotation_difference_deg,
        td.rotation_sigma_deg,
        td.rotation_significance,
        td.moved ? (other_ok_turn ? "detected" : "detected, other device false alarm") : "MISSED");
  }
  std::printf(
      "rig from %.0f s, takes %.0f s: false alarms %d of %d unmoved takes (largest difference %.1f mm, %.3f "
      "deg, "
      "significance %.1f); 20 mm moves detected %d of %d (lowest significance %.1f); 1 deg turns "
      "detected %d of %d (lowest significance %.1f)\n",
      rig_s,
      take_s,
      false_alarms,
      seeds,
      max_mm,
      max_deg,
      max_sig_unmoved,
      detected_20mm,
      seeds,
      min_sig_20,
      detected_1deg,
      seeds,
      min_sig_1);
}

TEST(CalibrationCheckOptions, CheckRejectsBadValues) {
  CalibrationCheckOptions options;
  EXPECT_NO_THROW(options.Check());
  options.bootstrap_resamples = 5;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.systematic_translation_mm = -1.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.significance_sigmas = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.joint_significance_sigmas = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.block_frames = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
