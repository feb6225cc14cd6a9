// Depth offsets by evidence (issue 13 item 2): the MAP of RefineWithDepthOffsets (a prior on every
// device's offset, combined with the data's estimate by its information) on simulated takes with known
// truth, under both error models of the simulator. The unit tests assert behaviour; the DISABLED_Measure
// programs print the 20-seed tables of docs (minutes):
//   build/tests/calib_depth_offset_evidence_test --gtest_also_run_disabled_tests --gtest_filter='*Measure*'
// (KINMOCAP_MEASURE_SEEDS = number of seeds, default 20; KINMOCAP_MEASURE_TAKES = takes per rig in (b),
// default 10).
#include "kinmocap/calib/joint_calibration.h"
#include "kinmocap/eval/metrics.h"
#include "kinmocap/sim/simulator.h"
#include "kinmocap/sync/synchronizer.h"

#include "calib/rig_takes.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <gtest/gtest.h>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

enum class ErrorModel { kIndependent, kSystematic };
const char* Name(ErrorModel m) { return m == ErrorModel::kIndependent ? "independent" : "systematic"; }

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v != nullptr ? std::atoi(v) : fallback;
}
double EnvDouble(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v != nullptr ? std::atof(v) : fallback;
}

void SetErrorModel(SimulatorOptions* options, ErrorModel model) {
  if (model == ErrorModel::kSystematic) {
    const bool enabled = options->noise.enabled;
    options->noise = SystematicTrackerNoise();
    options->noise.enabled = enabled;
  }
}

// The simulator draws every device's ray bias; these takes set them exactly instead: the simulator's
// are switched off and b_d is added to every reported joint along its ray (q = P + b P/|P|, the model
// of depth_offset_refinement.h and of the simulator's bias).
void SwitchOffRayBiases(SimulatorOptions* options) {
  options->noise.surface_bias_mm = 0.0;
  options->noise.surface_bias_spread_mm = 0.0;
  options->noise.systematic_depth_offset_mm = 0.0;
  options->noise.systematic_depth_scale = 0.0;
}
void AddRayBiases(const std::vector<double>& offsets_mm, SimulationResult* sim) {
  for (std::size_t d = 0; d < sim->streams.size(); ++d) {
    for (BodyFrame& frame : sim->streams[d].frames) {
      for (Body& body : frame.bodies) {
        for (Joint& joint : body.joints) {
          const float norm = joint.position_mm.norm();
          if (norm > 0.0f) joint.position_mm *= 1.0f + static_cast<float>(offsets_mm[d]) / norm;
        }
      }
    }
    sim->truth.devices[d].depth_offset_mm = offsets_mm[d];
    sim->truth.devices[d].depth_scale = 0.0;
  }
}

struct Calibrated {
  bool ok = false;
  std::vector<ExtrinsicError> error;  // per device against the truth
  std::vector<Rigid3d> transform;
  std::vector<double> offset_mm, data_offset_mm, data_sigma_mm, sigma_mm;
  bool estimated = false;
  std::vector<std::string> warnings;
};

Calibrated Calibrate(const SimulationResult& sim, const JointCalibrationOptions& options) {
  Calibrated out;
  JointCalibrationSummary summary;
  const StatusOr<RigCalibration> rig =
      CalibrateFromJoints(sim.streams, Synchronize(sim.streams, SyncOptions{}).sets, options, &summary);
  if (!rig.ok()) return out;
  out.ok = true;
  for (std::size_t d = 0; d < rig->devices.size(); ++d) {
    out.transform.push_back(rig->devices[d].master_depth_from_device_depth);
    out.error.push_back(ComputeExtrinsicError(rig->devices[d].master_depth_from_device_depth,
                                              sim.truth.devices[d].master_depth_from_device_depth));
    out.offset_mm.push_back(rig->devices[d].depth_offset_mm);
    out.sigma_mm.push_back(summary.devices[d].depth_offset_sigma_mm);
    out.data_offset_mm.push_back(summary.devices[d].depth_offset_data_mm);
    out.data_sigma_mm.push_back(summary.devices[d].depth_offset_data_sigma_mm);
  }
  out.estimated = summary.depth_offsets_estimated;
  out.warnings = summary.warnings;
  return out;
}

// The three calibrations compared: the rigid fit, the data's estimate behind the old 2 mm gate, the MAP.
struct Method {
  const char* name;
  JointCalibrationOptions options;
};
std::vector<Method> Methods() {
  JointCalibrationOptions rigid;
  rigid.depth_offsets = DepthOffsetMode::kOff;
  JointCalibrationOptions gate;
  gate.depth_offset.offset_prior_sigma_mm = 0.0;
  JointCalibrationOptions map;
  map.depth_offset.map_bias_prior_mm = EnvDouble("KM_BIAS_PRIOR", map.depth_offset.map_bias_prior_mm);
  map.depth_offset.correlated_frames = EnvDouble("KM_CORR", map.depth_offset.correlated_frames);
  map.depth_offset.offset_prior_sigma_mm =
      EnvDouble("KM_PRIOR_SIGMA", map.depth_offset.offset_prior_sigma_mm);
  map.depth_offset.weight_joints_by_expected_error = EnvInt("KM_WEIGHT", 1) != 0;
  gate.depth_offset.weight_joints_by_expected_error = false;
  map.depth_offset.rigid_refit = EnvInt("KM_RIGID_REFIT", 1) != 0;
  return {{"rigid", rigid}, {"gate", gate}, {"map", map}};
}

// Per method: the worst and the mean over seeds and subordinates.
struct Stats {
  double max_mm = 0.0, max_deg = 0.0, sum_mm = 0.0, sum_deg = 0.0, sum_offset_error = 0.0;
  int count = 0, offsets = 0, failed = 0;
  void Add(const Calibrated& c, const SimulationResult& sim) {
    if (!c.ok) {
      ++failed;
      return;
    }
    for (std::size_t d = 1; d < c.error.size(); ++d) {
      max_mm = std::max(max_mm, c.error[d].translation_mm);
      max_deg = std::max(max_deg, c.error[d].rotation_deg);
      sum_mm += c.error[d].translation_mm;
      sum_deg += c.error[d].rotation_deg;
      ++count;
    }
    for (std::size_t d = 0; d < c.offset_mm.size(); ++d) {
      sum_offset_error += std::abs(c.offset_mm[d] - sim.truth.devices[d].depth_offset_mm);
      ++offsets;
    }
  }
  void Print(const char* scenario, const char* model, const char* method) const {
    std::printf("| %s | %s | %s | %.1f | %.1f | %.3f | %.3f | %.1f | %d |\n",
                scenario,
                model,
                method,
                count ? sum_mm / count : 0.0,
                max_mm,
                count ? sum_deg / count : 0.0,
                max_deg,
                offsets ? sum_offset_error / offsets : 0.0,
                failed);
  }
};

void PrintHeader() {
  std::printf(
      "| scenario | model | method | mean mm | worst mm | mean deg | worst deg | mean abs offset error mm | "
      "failed |\n|---|---|---|---|---|---|---|---|---|\n");
}

// (a) A 10 s walk of the rig of `seed` (rig_takes.h) with ray biases -5, -20, -35 mm (a rotation of
// them per seed).
SimulationResult ShortWalk(int seed, ErrorModel model) {
  SimulatorOptions options = testing::RigTake(seed, seed % 5, std::nullopt, 10.0);
  SetErrorModel(&options, model);
  SwitchOffRayBiases(&options);
  SimulationResult sim = Simulate(options);
  const double biases[3] = {-5.0, -20.0, -35.0};
  std::vector<double> offsets;
  for (int d = 0; d < 3; ++d) offsets.push_back(biases[(d + seed) % 3]);
  AddRayBiases(offsets, &sim);
  return sim;
}

// (b) Take `variant` of the rig of `seed` where the person stays in place: standing, or squatting
// (fast_squats), at a position within 0.2 m of the centre and a heading that differ per take; the
// simulator's own ray biases.
SimulationResult InPlace(int seed, int variant, bool squats, ErrorModel model, double duration_s = 10.0) {
  StatusOr<SimulatorOptions> preset = PresetByName("arm_raises");
  SimulatorOptions options = *preset;
  options.seed = seed;
  options.duration_s = duration_s;
  options.phases = {{squats ? "fast_squats" : "standing", 0.0, duration_s}};
  MotionOptions& motion = options.people[0].motion;
  motion.type = squats ? MotionType::kSquats : MotionType::kStanding;
  if (squats) motion.period_s = 1.2;
  const double angle = 2.1 * variant;
  motion.position_mm = Eigen::Vector2d(150.0 * std::cos(angle), 150.0 * std::sin(angle));
  motion.heading_deg = 15.0 * std::sin(1.3 * variant);
  SetErrorModel(&options, model);
  return Simulate(options);
}

// (c) The demo's 30 s calibration walk (CalibrationWalkPreset) of seed `seed`.
SimulationResult CalibrationWalk(int seed, ErrorModel model) {
  SimulatorOptions options = CalibrationWalkPreset();
  options.seed = seed;
  SetErrorModel(&options, model);
  return Simulate(options);
}

JointCalibrationOptions Map() { return JointCalibrationOptions{}; }
JointCalibrationOptions Rigid() {
  JointCalibrationOptions options;
  options.depth_offsets = DepthOffsetMode::kOff;
  return options;
}

// A 10 s walk observes the offsets: the MAP recovers them (true -35, -5, -20 mm) and the transforms
// (independent error model).
TEST(DepthOffsetEvidence, AShortWalkRecoversTheTrueOffsets) {
  const SimulationResult sim = ShortWalk(2, ErrorModel::kIndependent);
  JointCalibrationSummary summary;
  const StatusOr<RigCalibration> rig =
      CalibrateFromJoints(sim.streams, Synchronize(sim.streams, SyncOptions{}).sets, Map(), &summary);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  EXPECT_TRUE(summary.depth_offsets_estimated) << summary.depth_offset_report;
  EXPECT_TRUE(summary.warnings.empty()) << summary.warnings[0];
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(rig->devices[d].depth_offset_mm, sim.truth.devices[d].depth_offset_mm, 7.0) << d;
    EXPECT_LT(summary.devices[d].depth_offset_data_sigma_mm, 8.0) << d;  // measured 5.3-5.6
  }
  for (int d = 1; d < 3; ++d) {
    const ExtrinsicError e = ComputeExtrinsicError(rig->devices[d].master_depth_from_device_depth,
                                                   sim.truth.devices[d].master_depth_from_device_depth);
    std::printf("device %d: %.1f mm %.3f deg, offset %.1f (true %.1f)\n",
                d,
                e.translation_mm,
                e.rotation_deg,
                rig->devices[d].depth_offset_mm,
                sim.truth.devices[d].depth_offset_mm);
    // Measured 7.3 and 7.8 mm, 0.08 and 0.09 deg (master offset 5.5 mm off); the rigid fit: 41 and 43 mm.
    EXPECT_LT(e.translation_mm, 12.0) << d;
    EXPECT_LT(e.rotation_deg, 0.3) << d;
  }
}

// A standing take does not observe them: they stay near the prior, and the transforms are the rigid fit of
// the pairs shifted by the prior's offset (as repeatable take to take as the rigid fit).
TEST(DepthOffsetEvidence, AStandingTakeStaysAtThePriorWithTheRigidFit) {
  const SimulationResult sim = InPlace(1, 0, /*squats=*/false, ErrorModel::kIndependent);
  JointCalibrationSummary summary;
  const StatusOr<RigCalibration> rig =
      CalibrateFromJoints(sim.streams, Synchronize(sim.streams, SyncOptions{}).sets, Map(), &summary);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  const double mean = DepthOffsetOptions{}.offset_prior_mean_mm;
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(rig->devices[d].depth_offset_mm, mean, 1.0) << d;
    EXPECT_GT(summary.devices[d].depth_offset_data_sigma_mm, DepthOffsetOptions{}.offset_prior_sigma_mm) << d;
  }
  ASSERT_FALSE(summary.warnings.empty());
  EXPECT_NE(summary.warnings.back().find("depth offsets not observable from this take"), std::string::npos)
      << summary.warnings.back();
  // The rigid fit of the same take with the prior's offset removed from every joint.
  SimulationResult shifted = sim;
  AddRayBiases({-mean, -mean, -mean}, &shifted);
  const Calibrated rigid = Calibrate(shifted, Rigid());
  ASSERT_TRUE(rigid.ok);
  for (int d = 1; d < 3; ++d) {
    const ExtrinsicError e =
        ComputeExtrinsicError(rig->devices[d].master_depth_from_device_depth, rigid.transform[d]);
    std::printf("device %d: MAP against the rigid fit of the shifted take %.2f mm %.3f deg\n",
                d,
                e.translation_mm,
                e.rotation_deg);
    EXPECT_LT(e.translation_mm, 5.0) << d;
    EXPECT_LT(e.rotation_deg, 0.1) << d;
  }
}

TEST(DepthOffsetEvidence, DISABLED_MeasureShortWalks) {
  const int seeds = EnvInt("KINMOCAP_MEASURE_SEEDS", 20);
  const std::vector<Method> methods = Methods();
  PrintHeader();
  for (ErrorModel model : {ErrorModel::kIndependent, ErrorModel::kSystematic}) {
    std::vector<Stats> stats(methods.size());
    for (int seed = 1; seed <= seeds; ++seed) {
      const SimulationResult sim = ShortWalk(seed, model);
      for (std::size_t m = 0; m < methods.size(); ++m) {
        const Calibrated c = Calibrate(sim, methods[m].options);
        stats[m].Add(c, sim);
        if (std::getenv("KM_VERBOSE") != nullptr && c.ok) {
          std::printf("  seed %d %s:", seed, methods[m].name);
          for (std::size_t d = 0; d < c.error.size(); ++d) {
            std::printf(" [%zu] %.1f mm %.2f deg b %.1f (data %.1f ± %.1f, true %.1f)",
                        d,
                        c.error[d].translation_mm,
                        c.error[d].rotation_deg,
                        c.offset_mm[d],
                        c.data_offset_mm[d],
                        c.data_sigma_mm[d],
                        sim.truth.devices[d].depth_offset_mm);
          }
          std::printf("\n");
        }
      }
    }
    for (std::size_t m = 0; m < methods.size(); ++m)
      stats[m].Print("short walk 10 s", Name(model), methods[m].name);
  }
}

// Per rig: the takes' calibrations pairwise (every subordinate): the largest and the median difference.
struct Agreement {
  std::vector<double> mm, deg;
  double worst_mm = 0.0, worst_deg = 0.0;
  void Add(const std::vector<Calibrated>& takes) {
    for (std::size_t a = 0; a < takes.size(); ++a) {
      for (std::size_t b = a + 1; b < takes.size(); ++b) {
        if (!takes[a].ok || !takes[b].ok) continue;
        for (std::size_t d = 1; d < takes[a].transform.size(); ++d) {
          const ExtrinsicError e = ComputeExtrinsicError(takes[a].transform[d], takes[b].transform[d]);
          mm.push_back(e.translation_mm);
          deg.push_back(e.rotation_deg);
          worst_mm = std::max(worst_mm, e.translation_mm);
          worst_deg = std::max(worst_deg, e.rotation_deg);
        }
      }
    }
  }
  static double Median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  }
};

void PrintVerbose(int seed, const char* method, const Calibrated& c, const SimulationResult& sim) {
  if (std::getenv("KM_VERBOSE") == nullptr || !c.ok) return;
  std::printf("  seed %d %s:", seed, method);
  for (std::size_t d = 0; d < c.error.size(); ++d) {
    std::printf(" [%zu] %.1f mm %.2f deg b %.1f (data %.1f ± %.1f, true %.1f)",
                d,
                c.error[d].translation_mm,
                c.error[d].rotation_deg,
                c.offset_mm[d],
                c.data_offset_mm[d],
                c.data_sigma_mm[d],
                sim.truth.devices[d].depth_offset_mm);
  }
  std::printf("\n");
}

void MeasureInPlace(bool squats) {
  const int seeds = EnvInt("KINMOCAP_MEASURE_SEEDS", 20);
  const int takes = EnvInt("KINMOCAP_MEASURE_TAKES", 10);
  const std::vector<Method> methods = Methods();
  const char* scenario = squats ? "squats in place 10 s" : "standing 10 s";
  PrintHeader();
  for (ErrorModel model : {ErrorModel::kIndependent, ErrorModel::kSystematic}) {
    std::vector<Stats> stats(methods.size());
    std::vector<Agreement> agreement(methods.size());
    for (int seed = 1; seed <= seeds; ++seed) {
      std::vector<std::vector<Calibrated>> per_method(methods.size());
      for (int v = 0; v < takes; ++v) {
        const SimulationResult sim = InPlace(seed, v, squats, model);
        for (std::size_t m = 0; m < methods.size(); ++m) {
          per_method[m].push_back(Calibrate(sim, methods[m].options));
          PrintVerbose(seed, methods[m].name, per_method[m].back(), sim);
          stats[m].Add(per_method[m].back(), sim);
        }
      }
      for (std::size_t m = 0; m < methods.size(); ++m) agreement[m].Add(per_method[m]);
    }
    for (std::size_t m = 0; m < methods.size(); ++m) stats[m].Print(scenario, Name(model), methods[m].name);
    std::printf("\nagreement of %d takes per rig (pairwise, every subordinate), %s:\n", takes, Name(model));
    std::printf("| method | median mm | worst mm | median deg | worst deg |\n|---|---|---|---|---|\n");
    for (std::size_t m = 0; m < methods.size(); ++m) {
      std::printf("| %s | %.1f | %.1f | %.3f | %.3f |\n",
                  methods[m].name,
                  Agreement::Median(agreement[m].mm),
                  agreement[m].worst_mm,
                  Agreement::Median(agreement[m].deg),
                  agreement[m].worst_deg);
    }
    std::printf("\n");
  }
}

TEST(DepthOffsetEvidence, DISABLED_MeasureStanding) { MeasureInPlace(false); }
TEST(DepthOffsetEvidence, DISABLED_MeasureSquatsInPlace) { MeasureInPlace(true); }

TEST(DepthOffsetEvidence, DISABLED_MeasureCalibrationWalk) {
  const int seeds = EnvInt("KINMOCAP_MEASURE_SEEDS", 20);
  const std::vector<Method> methods = Methods();
  PrintHeader();
  for (ErrorModel model : {ErrorModel::kIndependent, ErrorModel::kSystematic}) {
    std::vector<Stats> stats(methods.size());
    for (int seed = 1; seed <= seeds; ++seed) {
      const SimulationResult sim = CalibrationWalk(seed, model);
      for (std::size_t m = 0; m < methods.size(); ++m) stats[m].Add(Calibrate(sim, methods[m].options), sim);
    }
    for (std::size_t m = 0; m < methods.size(); ++m)
      stats[m].Print("calibration walk 30 s", Name(model), methods[m].name);
  }
}

}  // namespace
}  // namespace kinmocap
