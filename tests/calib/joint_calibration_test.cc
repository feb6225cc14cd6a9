#include "kinmocap/calib/joint_calibration.h"

#include "kinmocap/sync/synchronizer.h"

#include "calib/synthetic_joint_rig.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace kinmocap {
namespace {

using kinmocap::testing::MakeSyntheticJointRig;
using kinmocap::testing::SyntheticJointRig;
using kinmocap::testing::SyntheticJointRigOptions;
using ::testing::HasSubstr;

std::vector<SyncedSet> Sync(const SyntheticJointRig& rig) {
  return Synchronize(rig.streams, SyncOptions{}).sets;
}

void ExpectCalibrated(const SyntheticJointRig& rig, const RigCalibration& calibration, int device) {
  const Rigid3d& estimate = calibration.devices[device].master_depth_from_device_depth;
  const Rigid3d& truth = rig.master_depth_from_device_depth[device];
  EXPECT_LT(TranslationDistanceMm(estimate, truth), 5.0) << "device " << device;
  EXPECT_LT(RotationDistanceDeg(estimate, truth), 0.5) << "device " << device;
}

TEST(CalibrateFromJoints, Nominal) {
  // 3 devices; device 1: 30 % of frames left/right swapped, distractor bodies; device 2 behind the
  // person, every frame swapped; 4 % gross outlier joints everywhere; dropped frames.
  const SyntheticJointRig rig = MakeSyntheticJointRig(SyntheticJointRigOptions{});
  const std::vector<SyncedSet> sets = Sync(rig);
  JointCalibrationSummary summary;
  // This synthetic rig has no ray bias: its prior is 0 (the default -20 mm pulls 5-12 mm here).
  JointCalibrationOptions options;
  options.depth_offset.offset_prior_mean_mm = 0.0;
  const StatusOr<RigCalibration> calibration = CalibrateFromJoints(rig.streams, sets, options, &summary);
  ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
  ASSERT_EQ(calibration->devices.size(), 3u);
  EXPECT_EQ(calibration->devices[0].method, "identity");
  EXPECT_EQ(calibration->devices[0].serial, "000001");
  EXPECT_LT(TranslationDistanceMm(calibration->devices[0].master_depth_from_device_depth, Rigid3d()), 1e-12);
  for (int d = 1; d < 3; ++d) {
    SCOPED_TRACE("device " + std::to_string(d));
    const DeviceExtrinsics& extrinsics = calibration->devices[d];
    const JointCalibrationDeviceSummary& stats = summary.devices[d];
    ExpectCalibrated(rig, *calibration, d);
    EXPECT_EQ(extrinsics.method, "joints");
    EXPECT_EQ(extrinsics.role, DeviceRole::kSubordinate);
    EXPECT_EQ(extrinsics.serial, rig.streams[d].info.serial);
    EXPECT_TRUE(stats.ok);
    // Noise is 10 mm per axis per device: the residual of a pair is about 14 mm * sqrt(3).
    EXPECT_GT(extrinsics.residual_rms_mm, 15.0);
    EXPECT_LT(extrinsics.residual_rms_mm, 35.0);
    EXPECT_LT(extrinsics.residual_median_mm, extrinsics.residual_rms_mm);
    EXPECT_EQ(extrinsics.joint_pairs_used, stats.joint_pairs_used);
    EXPECT_EQ(extrinsics.joint_pairs_used + extrinsics.joint_pairs_rejected, stats.candidate_pairs);
    // Gross outliers of both devices are rejected (the master's too, hence the factor below 1 only
    // on the device's own count).
    EXPECT_GE(extrinsics.joint_pairs_rejected, rig.outliers_injected[d] * 8 / 10);
    EXPECT_GT(extrinsics.joint_pairs_used, stats.candidate_pairs * 8 / 10);
    EXPECT_GT(extrinsics.frames_used, stats.frames_with_pairs * 95 / 100);
    EXPECT_EQ(extrinsics.frames_used + stats.frames_rejected, stats.frames_with_pairs);
    EXPECT_GE(stats.ransac_iterations, JointCalibrationOptions{}.ransac_min_iterations);
  }
  // The swapped frames were recognized: device 2 all of them, device 1 about 30 %.
  EXPECT_GT(summary.devices[2].frames_mirrored, summary.devices[2].frames_used * 98 / 100);
  const double mirrored_1 =
      static_cast<double>(summary.devices[1].frames_mirrored) / summary.devices[1].frames_used;
  EXPECT_NEAR(mirrored_1, static_cast<double>(rig.frames_mirrored[1]) / rig.streams[1].frames.size(), 0.03);
  // No factory calibration on the master: identity and a warning.
  EXPECT_LT(TranslationDistanceMm(calibration->master_color_from_master_depth, Rigid3d()), 1e-12);
  // 600 frames of white 10 mm noise on a figure-eight walk: the data observe the depth offsets (truly
  // 0; data 1-sigma of a few mm, far below the prior's 15 mm), so the posterior, close to the data's
  // estimate, is used without a warning.
  ASSERT_EQ(summary.warnings.size(), 1u);
  EXPECT_THAT(summary.warnings[0], HasSubstr("no factory calibration"));
  EXPECT_TRUE(summary.depth_offsets_estimated) << summary.depth_offset_report;
  for (int d = 0; d < 3; ++d) {
    EXPECT_GT(summary.devices[d].depth_offset_data_sigma_mm, 0.5) << d;
    EXPECT_LT(summary.devices[d].depth_offset_data_sigma_mm, 10.0) << d;
    EXPECT_LE(summary.devices[d].depth_offset_sigma_mm, summary.devices[d].depth_offset_data_sigma_mm) << d;
    EXPECT_LT(std::abs(summary.devices[d].depth_offset_mm),
              3.0 * summary.devices[d].depth_offset_data_sigma_mm)
        << d;
    EXPECT_EQ(calibration->devices[d].depth_offset_mm, summary.devices[d].depth_offset_mm) << d;
  }
  EXPECT_FALSE(calibration->master_factory.has_value());
}

TEST(DepthOffsetMode, NamesRoundTrip) {
  for (DepthOffsetMode mode : {DepthOffsetMode::kAuto, DepthOffsetMode::kOn, DepthOffsetMode::kOff}) {
    EXPECT_EQ(DepthOffsetModeFromName(DepthOffsetModeName(mode)), mode);
  }
  EXPECT_EQ(DepthOffsetModeName(DepthOffsetMode::kAuto), "auto");
  EXPECT_FALSE(DepthOffsetModeFromName("maybe").has_value());
}

TEST(CalibrateFromJoints, ForcedDepthOffsetsStayNearZeroWhereThereAreNone) {
  SyntheticJointRig rig = MakeSyntheticJointRig(SyntheticJointRigOptions{});
  JointCalibrationOptions options;
  options.depth_offsets = DepthOffsetMode::kOn;
  options.depth_offset.offset_prior_mean_mm = 0.0;  // no ray bias in this synthetic rig
  JointCalibrationSummary summary;
  const StatusOr<RigCalibration> calibration = CalibrateFromJoints(rig.streams, Sync(rig), options, &summary);
  ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
  EXPECT_TRUE(summary.depth_offsets_estimated) << summary.depth_offset_report;
  for (int d = 0; d < 3; ++d) {
    EXPECT_LT(std::abs(calibration->devices[d].depth_offset_mm),
              3.0 * calibration->devices[d].depth_offset_sigma_mm)
        << d;
  }
  for (int d = 1; d < 3; ++d) ExpectCalibrated(rig, *calibration, d);
}

TEST(CalibrateFromJoints, WithoutMirroredLabelingsTheBackViewIsNotRecovered) {
  // The same data with the mirror-swapped labeling switched off: the device that only sees the
  // back either fails or is wrong, which is why the option exists.
  SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 300;
  const SyntheticJointRig rig = MakeSyntheticJointRig(rig_options);
  JointCalibrationOptions options;
  options.consider_mirrored_labelings = false;
  JointCalibrationSummary summary;
  const StatusOr<RigCalibration> calibration = CalibrateFromJoints(rig.streams, Sync(rig), options, &summary);
  if (calibration.ok()) {
    const Rigid3d& estimate = calibration->devices[2].master_depth_from_device_depth;
    EXPECT_GT(RotationDistanceDeg(estimate, rig.master_depth_from_device_depth[2]) +
                  TranslationDistanceMm(estimate, rig.master_depth_from_device_depth[2]),
              20.0);
  } else {
    EXPECT_THAT(calibration.status().message(), HasSubstr("serial 000003"));
  }
  // Device 1's swapped frames are rejected whole rather than bending the fit.
  EXPECT_TRUE(summary.devices[1].ok);
  EXPECT_EQ(summary.devices[1].frames_mirrored, 0);
  EXPECT_GE(summary.devices[1].frames_rejected, rig.frames_mirrored[1] * 9 / 10);
}

TEST(CalibrateFromJoints, SameSeedSameResult) {
  SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 200;
  const SyntheticJointRig rig = MakeSyntheticJointRig(rig_options);
  const std::vector<SyncedSet> sets = Sync(rig);
  // 200 frames do not observe the offsets (data 1-sigma > 15 mm): they stay near the prior mean. This
  // synthetic rig has no ray bias, so its prior is 0 (the default -20 mm would cost 6-9 mm here).
  JointCalibrationOptions options;
  options.depth_offset.offset_prior_mean_mm = 0.0;
  const StatusOr<RigCalibration> a = CalibrateFromJoints(rig.streams, sets, options);
  const StatusOr<RigCalibration> b = CalibrateFromJoints(rig.streams, sets, options);
  ASSERT_TRUE(a.ok() && b.ok());
  for (int d = 1; d < 3; ++d) {
    const Rigid3d& ta = a->devices[d].master_depth_from_device_depth;
    const Rigid3d& tb = b->devices[d].master_depth_from_device_depth;
    EXPECT_EQ(ta.ToMatrix4(), tb.ToMatrix4()) << d;
    EXPECT_EQ(a->devices[d].joint_pairs_used, b->devices[d].joint_pairs_used);
    ExpectCalibrated(rig, *a, d);
  }
}

TEST(CalibrateFromJoints, DeviceOrderOfSubordinatesDoesNotMatter) {
  SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 200;
  const SyntheticJointRig rig = MakeSyntheticJointRig(rig_options);
  SyntheticJointRig swapped = rig;
  std::swap(swapped.streams[1], swapped.streams[2]);
  std::swap(swapped.master_depth_from_device_depth[1], swapped.master_depth_from_device_depth[2]);
  const StatusOr<RigCalibration> a = CalibrateFromJoints(rig.streams, Sync(rig), JointCalibrationOptions{});
  const StatusOr<RigCalibration> b =
      CalibrateFromJoints(swapped.streams, Sync(swapped), JointCalibrationOptions{});
  ASSERT_TRUE(a.ok() && b.ok());
  for (int d = 1; d < 3; ++d) {
    const int other = 3 - d;
    EXPECT_EQ(a->devices[d].serial, b->devices[other].serial);
    EXPECT_LT(TranslationDistanceMm(a->devices[d].master_depth_from_device_depth,
                                    b->devices[other].master_depth_from_device_depth),
              1e-9);
    EXPECT_EQ(a->devices[d].joint_pairs_used, b->devices[other].joint_pairs_used);
  }
}

TEST(CalibrateFromJoints, MasterColourFromFactoryCalibration) {
  SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 100;
  SyntheticJointRig rig = MakeSyntheticJointRig(rig_options);
  FactoryCalibration factory;
  factory.serial = "000001";
  factory.color_from_depth = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX())),
                                     Eigen::Vector3d(-32.0, -2.0, 4.0));
  rig.streams[0].info.calibration = factory;
  JointCalibrationSummary summary;
  JointCalibrationOptions options;
  options.depth_offsets = DepthOffsetMode::kOff;  // 100 frames: too few to observe them (a warning otherwise)
  const StatusOr<RigCalibration> calibration = CalibrateFromJoints(rig.streams, Sync(rig), options, &summary);
  ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
  EXPECT_EQ(calibration->master_color_from_master_depth.ToMatrix4(), factory.color_from_depth.ToMatrix4());
  ASSERT_TRUE(calibration->master_factory.has_value());
  EXPECT_EQ(calibration->master_factory->serial, "000001");
  EXPECT_TRUE(summary.warnings.empty());
}

TEST(CalibrateFromJoints, TooFewPairsNamesTheDeviceAndTheCounts) {
  SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 5;
  const SyntheticJointRig rig = MakeSyntheticJointRig(rig_options);
  JointCalibrationSummary summary;
  const StatusOr<RigCalibration> calibration =
      CalibrateFromJoints(rig.streams, Sync(rig), JointCalibrationOptions{}, &summary);
  ASSERT_FALSE(calibration.ok());
  EXPECT_EQ(calibration.status().code(), StatusCode::kFailedPrecondition);
  const std::string message = calibration.status().message();
  EXPECT_THAT(message, HasSubstr("device 1 (serial 000002)"));
  EXPECT_THAT(message,
              HasSubstr("found " + std::to_string(summary.devices[1].candidate_pairs) + " joint pairs"));
  EXPECT_THAT(message, HasSubstr("MEDIUM"));
  EXPECT_THAT(message, HasSubstr("at least 100 pairs in at least 10 frames"));
  EXPECT_GT(summary.devices[1].candidate_pairs, 0);
}

TEST(CalibrateFromJoints, MostlyLowConfidenceIsTooFew) {
  SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 100;
  rig_options.devices[2].low_fraction = 0.995;  // the device predicts nearly every joint
  const SyntheticJointRig rig = MakeSyntheticJointRig(rig_options);
  const StatusOr<RigCalibration> calibration =
      CalibrateFromJoints(rig.streams, Sync(rig), JointCalibrationOptions{});
  ASSERT_FALSE(calibration.ok());
  EXPECT_THAT(calibration.status().message(), HasSubstr("serial 000003"));
  EXPECT_THAT(calibration.status().message(), HasSubstr("found"));
}

TEST(CalibrateFromJoints, DifferentPersonFailsAfterOutlierRejection) {
  SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 300;
  rig_options.devices[2].other_person = true;
  const SyntheticJointRig rig = MakeSyntheticJointRig(rig_options);
  JointCalibrationSummary summary;
  const StatusOr<RigCalibration> calibration =
      CalibrateFromJoints(rig.streams, Sync(rig), JointCalibrationOptions{}, &summary);
  ASSERT_FALSE(calibration.ok());
  EXPECT_EQ(calibration.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(calibration.status().message(), HasSubstr("serial 000003"));
  EXPECT_THAT(calibration.status().message(), HasSubstr("agree with one rigid transform"));
  EXPECT_TRUE(summary.devices[1].ok);
  EXPECT_FALSE(summary.devices[2].ok);
}

TEST(CalibrateFromJoints, MasterOnlyRig) {
  SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 10;
  rig_options.devices.resize(1);
  const SyntheticJointRig rig = MakeSyntheticJointRig(rig_options);
  const StatusOr<RigCalibration> calibration =
      CalibrateFromJoints(rig.streams, Sync(rig), JointCalibrationOptions{});
  ASSERT_TRUE(calibration.ok());
  ASSERT_EQ(calibration->devices.size(), 1u);
  EXPECT_EQ(calibration->devices[0].method, "identity");
}

TEST(CalibrateFromJoints, BadInputThrows) {
  SyntheticJointRigOptions rig_options;
  rig_options.num_frames = 20;
  const SyntheticJointRig rig = MakeSyntheticJointRig(rig_options);
  std::vector<SyncedSet> sets = Sync(rig);
  EXPECT_THROW((void)CalibrateFromJoints({}, {}, JointCalibrationOptions{}), std::invalid_argument);
  std::vector<SyncedSet> wrong_count = sets;
  wrong_count[0].frame_index.pop_back();
  EXPECT_THROW((void)CalibrateFromJoints(rig.streams, wrong_count, JointCalibrationOptions{}),
               std::invalid_argument);
  std::vector<SyncedSet> out_of_range = sets;
  out_of_range[0].frame_index[1] = 100000;
  EXPECT_THROW((void)CalibrateFromJoints(rig.streams, out_of_range, JointCalibrationOptions{}),
               std::invalid_argument);
  JointCalibrationOptions options;
  options.min_confidence = Confidence::kNone;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = JointCalibrationOptions{};
  options.inlier_threshold_mm = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = JointCalibrationOptions{};
  options.ransac_min_iterations = 500;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  EXPECT_NO_THROW(JointCalibrationOptions{}.Check());
}

}  // namespace
}  // namespace kinmocap
