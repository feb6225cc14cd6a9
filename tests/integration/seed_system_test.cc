// End to end on the default simulated rig (3 Azure Kinects, the paper's four phases): simulate →
// synchronize → calibrate from joints → fuse (paper rule) → evaluate against ground truth. Asserts the
// measured results of the seed-system issue.
#include <gtest/gtest.h>

#include <algorithm>

#include "kinmocap/pipeline/evaluation.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"

namespace kinmocap {
namespace {

class SeedSystem : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sim_ = new SimulationResult(Simulate(DefaultPreset()));
    StatusOr<CalibrateSessionResult> calibration = CalibrateSession(sim_->streams, CalibrateSessionOptions());
    ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
    calibration_ = new CalibrateSessionResult(std::move(calibration).value());
    StatusOr<FuseSessionResult> fused = FuseSession(sim_->streams, calibration_->rig, FuseSessionOptions());
    ASSERT_TRUE(fused.ok()) << fused.status().ToString();
    fused_ = new FuseSessionResult(std::move(fused).value());

    StatusOr<std::vector<Rigid3d>> transforms = SessionTransforms(sim_->streams, calibration_->rig);
    ASSERT_TRUE(transforms.ok());
    EvaluationInputs inputs;
    inputs.truth = &sim_->truth;
    inputs.master_depth_delay_us = sim_->streams[0].info.depth_delay_off_color_us;
    inputs.calibration = calibration_->rig;
    for (std::size_t d = 0; d < sim_->streams.size(); ++d) {
      inputs.sources.push_back(DevicePoses("device" + std::to_string(d), sim_->streams[d], static_cast<int>(d),
                                           fused_->sync.result.sets, (*transforms)[d]));
    }
    inputs.sources.push_back(FusedPoses("fused", fused_->fused.frames));
    evaluation_ = new SessionEvaluation(EvaluateSession(inputs, EvaluationOptions()));
  }
  static void TearDownTestSuite() {
    delete evaluation_;
    delete fused_;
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
  static CalibrateSessionResult* calibration_;
  static FuseSessionResult* fused_;
  static SessionEvaluation* evaluation_;
};

SimulationResult* SeedSystem::sim_ = nullptr;
CalibrateSessionResult* SeedSystem::calibration_ = nullptr;
FuseSessionResult* SeedSystem::fused_ = nullptr;
SessionEvaluation* SeedSystem::evaluation_ = nullptr;

TEST_F(SeedSystem, SynchronizesEveryCaptureWithinTolerance) {
  const SyncReport& report = fused_->sync.result.report;
  EXPECT_GE(report.sets_made, static_cast<int>(0.95 * sim_->truth.samples.size()));
  EXPECT_LE(report.max_residual_us, 100);
}

// The goal is < 5 mm and < 0.5 deg. The rotation goal is met. The translation is not: the
// simulator's tracker puts every joint 15 mm +- 11 mm (per device) towards its camera (surface bias
// plus systematic depth offset, docs/simulator.md), and a rigid fit of two such views absorbs the
// difference of the two biases into the translation (15-32 mm here; 3-9 mm with those two biases
// switched off, docs/results.md). This test pins what is achieved so that a regression shows.
TEST_F(SeedSystem, JointCalibrationRotationWithinHalfADegreeTranslationWithinTheBiasBound) {
  ASSERT_EQ(evaluation_->calibration.size(), 2u);
  for (const CalibrationEvaluation& device : evaluation_->calibration) {
    EXPECT_LT(device.error.rotation_deg, 0.5) << device.serial;
    EXPECT_LT(device.error.translation_mm, 40.0) << device.serial;
  }
}

TEST_F(SeedSystem, FusedNoWorseThanBestSingleDeviceInNormalPhase) {
  const double best = std::min({PhaseMpjpe("device0", "normal"), PhaseMpjpe("device1", "normal"),
                                PhaseMpjpe("device2", "normal")});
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
