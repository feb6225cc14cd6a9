// End to end on the default simulated rig (3 Azure Kinects, the paper's four phases): simulate the
// experiment and the rig's calibration walk → synchronize → calibrate from joints (on the walk) → fuse
// → evaluate against ground truth. Asserts the measured results of the seed-system issue.
#include "kinmocap/eval/metrics.h"
#include "kinmocap/pipeline/evaluation.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"

#include <algorithm>
#include <gtest/gtest.h>
#include <string>

namespace kinmocap {
namespace {

class SeedSystem : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sim_ = new SimulationResult(Simulate(DefaultPreset()));
    const SimulationResult walk = Simulate(CalibrationWalkPreset());  // same rig and seed
    StatusOr<CalibrateSessionResult> calibration = CalibrateSession(walk.streams, CalibrateSessionOptions());
    ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
    calibration_ = new CalibrateSessionResult(std::move(calibration).value());
    StatusOr<CalibrateSessionResult> standing = CalibrateSession(sim_->streams, CalibrateSessionOptions());
    ASSERT_TRUE(standing.ok()) << standing.status().ToString();
    standing_ = new CalibrateSessionResult(std::move(standing).value());
    StatusOr<FuseSessionResult> fused = FuseSession(sim_->streams, calibration_->rig, FuseSessionOptions());
    ASSERT_TRUE(fused.ok()) << fused.status().ToString();
    fused_ = new FuseSessionResult(std::move(fused).value());

    StatusOr<RigStreams> placed = ApplyRig(sim_->streams, calibration_->rig);  // as fusion sees them
    ASSERT_TRUE(placed.ok()) << placed.status().ToString();
    EvaluationInputs inputs;
    inputs.truth = &sim_->truth;
    inputs.master_depth_delay_us = sim_->streams[0].info.depth_delay_off_color_us;
    inputs.calibration = calibration_->rig;
    for (std::size_t d = 0; d < sim_->streams.size(); ++d) {
      inputs.sources.push_back(DevicePoses("device" + std::to_string(d),
                                           placed->streams[d],
                                           static_cast<int>(d),
                                           fused_->sync.result.sets,
                                           placed->master_color_from_device_depth[d]));
    }
    inputs.sources.push_back(FusedPoses("fused", fused_->fused.frames));
    evaluation_ = new SessionEvaluation(EvaluateSession(inputs, EvaluationOptions()));
  }
  static void TearDownTestSuite() {
    delete evaluation_;
    delete fused_;
    delete standing_;
    delete calibration_;
    delete sim_;
  }

  static double PhaseMpjpe(const std::string& source, const std::string& phase) {
    for (const SourceEvaluation& s : evaluation_->sources) {
      if (s.name != source) continue;
      for (const MpjpeSummary& p : s.phases) {
        if (p.name == phase) {
          EXPECT_TRUE(p.overall.mean_mm.has_value()) << source << " " << phase;
          return p.overall.mean_mm.value_or(1e9);
        }
      }
    }
    ADD_FAILURE() << "no " << source << "/" << phase;
    return 1e9;
  }

  static SimulationResult* sim_;
  static CalibrateSessionResult* calibration_;  // from the calibration walk
  static CalibrateSessionResult* standing_;     // from the experiment take itself
  static FuseSessionResult* fused_;
  static SessionEvaluation* evaluation_;
};

SimulationResult* SeedSystem::sim_ = nullptr;
CalibrateSessionResult* SeedSystem::calibration_ = nullptr;
CalibrateSessionResult* SeedSystem::standing_ = nullptr;
FuseSessionResult* SeedSystem::fused_ = nullptr;
SessionEvaluation* SeedSystem::evaluation_ = nullptr;

TEST_F(SeedSystem, SynchronizesEveryCaptureWithinTolerance) {
  const SyncReport& report = fused_->sync.result.report;
  EXPECT_GE(report.sets_made, static_cast<int>(0.95 * sim_->truth.samples.size()));
  EXPECT_LE(report.max_residual_us, 100);
}

// The goal: < 5 mm and < 0.5 deg per subordinate. On the calibration walk the depth offsets
// of every device are estimated with the transforms (calib/depth_offset_refinement.h); seed 1 of the
// default rig gives 4.9 / 2.8 mm (over seeds 1-10: mean 3.6 mm, 17 of 20 devices below 5 mm,
// docs/results.md).
TEST_F(SeedSystem, JointCalibrationOnTheCalibrationWalkWithinFiveMillimetresAndHalfADegree) {
  ASSERT_TRUE(calibration_->summary.depth_offsets_estimated) << calibration_->summary.depth_offset_report;
  ASSERT_EQ(evaluation_->calibration.size(), 2u);
  for (const CalibrationEvaluation& device : evaluation_->calibration) {
    EXPECT_LT(device.error.rotation_deg, 0.5) << device.serial;
    EXPECT_LT(device.error.translation_mm, 5.0) << device.serial;
  }
  // The offsets themselves: the truth is offset + scale error · distance, here at the 2.5 m radius.
  for (std::size_t d = 0; d < calibration_->rig.devices.size(); ++d) {
    const double truth = sim_->truth.devices[d].depth_offset_mm + sim_->truth.devices[d].depth_scale * 2500.0;
    EXPECT_NEAR(calibration_->rig.devices[d].depth_offset_mm, truth, 3.0) << d;
    EXPECT_GT(calibration_->rig.devices[d].depth_offset_sigma_mm, 0.0) << d;
  }
}

// On the experiment take the person stays near the rig centre: the take does not observe the offsets,
// they stay near the prior (-20 mm) with a warning, and the translations carry each device's bias minus
// the prior's.
TEST_F(SeedSystem, StandingTakeKeepsTheOffsetsNearThePriorAndSaysWhy) {
  bool warned = false;
  for (const std::string& w : standing_->summary.warnings)
    warned |= w.find("depth offsets not observable from this take") != std::string::npos;
  EXPECT_TRUE(warned);
  const double prior = DepthOffsetOptions{}.offset_prior_mean_mm;
  for (std::size_t d = 0; d < standing_->rig.devices.size(); ++d) {
    // Measured -19.7, -21.9, -23.5 (true -8.3, -7.4, -24.5): the weak evidence moves them a little.
    EXPECT_NEAR(standing_->rig.devices[d].depth_offset_mm, prior, 5.0) << d;
  }
  for (std::size_t d = 1; d < standing_->rig.devices.size(); ++d) {
    const ExtrinsicError error =
        ComputeExtrinsicError(standing_->rig.devices[d].master_depth_from_device_depth,
                              sim_->truth.devices[d].master_depth_from_device_depth);
    EXPECT_LT(error.rotation_deg, 0.5) << d;
    EXPECT_LT(error.translation_mm, 40.0) << d;  // measured 23.5 and 12.0 mm (rigid fit: 14.9 and 31.6)
  }
}

TEST_F(SeedSystem, FusedNoWorseThanBestSingleDeviceInNormalPhase) {
  const double best = std::min(
      {PhaseMpjpe("device0", "normal"), PhaseMpjpe("device1", "normal"), PhaseMpjpe("device2", "normal")});
  EXPECT_LE(PhaseMpjpe("fused", "normal"), best);
}

TEST_F(SeedSystem, FusedBeatsTheOccludedDeviceInEachOcclusionPhase) {
  EXPECT_LT(PhaseMpjpe("fused", "sub1_occluded"), PhaseMpjpe("device1", "sub1_occluded"));
  EXPECT_LT(PhaseMpjpe("fused", "sub2_occluded"), PhaseMpjpe("device2", "sub2_occluded"));
  EXPECT_LT(PhaseMpjpe("fused", "master_strong_light"), PhaseMpjpe("device0", "master_strong_light"));
}

TEST_F(SeedSystem, FusedJointsCarryProvenance) {
  std::int64_t with_provenance = 0;
  std::int64_t confident = 0;
  for (const FusedFrame& frame : fused_->fused.frames) {
    for (const FusedBody& body : frame.bodies) {
      for (const FusedJoint& joint : body.joints) {
        if (joint.confidence == Confidence::kNone) {
          EXPECT_EQ(joint.contributing_devices, 0u);
          continue;
        }
        ++confident;
        with_provenance += joint.contributing_devices != 0 ? 1 : 0;
        EXPECT_EQ(joint.contributing_devices & ~frame.devices_present, 0u);
      }
    }
  }
  EXPECT_GT(confident, 0);
  EXPECT_EQ(with_provenance, confident);
}

}  // namespace
}  // namespace kinmocap
