// File: accuracy_suite.h
// -----------------------------------------------------------------------------
// The scenario suite of `kinmocap bench-accuracy` (issue 6 §5-6): seeded
// simulated takes covering what rooms do, each run through the whole pipeline
// (simulate -> synchronize -> calibrate from joints -> fuse) and scored against
// the ground truth (eval/people_metrics.h) for
//   - "best device": the single device with the lowest MPJPE (among those that
//     report the people in at least half the tracked frames), all its bodies, its
//     own tracker ids;
//   - "paper": the paper's rule (fusion/paper_fusion.h, one person);
//   - "kinmocap": robust multi-person fusion (fusion/robust_fusion.h) + the
//     temporal filter (filter/temporal_filter.h);
//   - "kinmocap_raw": the same fusion with the filter off (for the filter's goals).
// Every scenario uses the calibration estimated from its own take (so a device that
// only sees a person's back must also calibrate), and reports its error.
//
// Goals checked (issue 6 §6): kinmocap MPJPE <= paper and <= best device on every
// scenario; on "turning" at most half the paper's; zero identity switches on
// "crossing"; no duplicated person anywhere; at rest ("standing") the filter lowers
// jitter at least 3x; at walking speed ("walk_circle") it adds less than one frame
// of lag.
//
// Example:
//   AccuracySuiteOptions options;
//   options.small = true;  // the CI form: short takes
//   KINMOCAP_ASSIGN_OR_RETURN(AccuracySuiteResult result, RunAccuracySuite(options));
//   std::cout << FormatAccuracySuite(result);
//   if (!result.AllGoalsMet()) return 1;
#pragma once

#include "kinmocap/eval/metrics.h"
#include "kinmocap/eval/people_metrics.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"
#include "kinmocap/util/status.h"

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct AccuracyScenario {
  std::string name;         // e.g. "turning"
  std::string description;  // one line
  SimulatorOptions simulation;
};

// The built-in scenarios. small: shorter takes (the CI form, ~10-20 s each) instead of 60 s.
// cmu: the simulator options of the CMU-motion scenario (a BVH clip, read by io/ beforehand);
// nullopt leaves that scenario out. seed: every scenario's seed is this plus its index.
std::vector<AccuracyScenario> AccuracyScenarios(bool small,
                                                const std::optional<SimulatorOptions>& cmu,
                                                std::int64_t seed);

struct AccuracySuiteOptions {
  bool small = false;                   // CI form (shorter takes)
  std::vector<std::string> only;        // scenario names to run; empty = all
  std::optional<SimulatorOptions> cmu;  // the CMU scenario's options, if available
  std::int64_t seed = 1;                // base seed
  // Every scenario's tracker errors from SystematicTrackerNoise() (sim/observation.h; a scenario without
  // noise stays without) instead of its own (the independent-joint defaults).
  bool systematic_errors = false;
  FuseSessionOptions fuse;            // fusion/filter options (method is set per method)
  CalibrateSessionOptions calibrate;  // joint calibration options
  PeopleMetricsOptions metrics;

  void Check() const;
};

struct MethodAccuracy {
  std::string name;  // "best device (sub1)", "paper", "kinmocap", "kinmocap_raw"
  PeopleEvaluation evaluation;
  // Bone-length variation without ground truth (eval/quality.h MeasureBoneLengthVariation, MEDIUM joints,
  // one body followed): mean coefficient of variation over the bones. A rigid skeleton has 0.
  double bone_cv = 0.0;
};

struct GoalCheck {
  std::string name;  // e.g. "kinmocap <= paper"
  bool passed = false;
  std::string detail;  // the numbers compared
};

struct ScenarioAccuracy {
  std::string name;
  std::string description;
  double duration_s = 0.0;
  int num_devices = 0;
  int num_people = 0;
  std::vector<std::string> serials;
  std::vector<ExtrinsicError> calibration_error;   // per device (master: 0)
  std::vector<double> depth_offset_mm;             // per device: the calibration's (0: not estimated)
  std::vector<double> true_depth_offset_mm;        // per device: the simulator's (ray bias, at 0 m)
  std::string best_device;                         // serial of the best single device
  std::vector<double> device_bone_cv;              // per device alone: mean bone-length CV (as bone_cv)
  std::vector<MethodAccuracy> methods;             // best device, paper, kinmocap, kinmocap_raw
  std::vector<std::int64_t> swapped_bodies;        // kinmocap: per device, bodies whose labelling was undone
  std::vector<std::int64_t> truth_swapped_bodies;  // truth: per device, bodies the simulator mirrored
  std::int64_t people_created = 0;                 // kinmocap: global ids issued
  std::vector<GoalCheck> goals;

  const MethodAccuracy* Method(std::string_view name) const;
};

struct AccuracySuiteResult {
  std::vector<ScenarioAccuracy> scenarios;
  std::vector<std::string> notes;  // e.g. scenarios left out and why
  bool AllGoalsMet() const;
};

// Runs the suite; progress(scenario name, index, count) before each scenario. Errors: an unknown
// name in `only`, a pipeline stage failing (the scenario is named).
StatusOr<AccuracySuiteResult> RunAccuracySuite(
    const AccuracySuiteOptions& options,
    const std::function<void(const std::string&, int, int)>& progress = {});

// One table per scenario (MPJPE overall and per joint group, angle RMSE, jitter, id switches,
// duplicates, coverage; then the goals), and a summary line.
std::string FormatAccuracySuite(const AccuracySuiteResult& result);
// Every figure of the tables (docs/formats.md, "bench-accuracy JSON").
nlohmann::ordered_json AccuracySuiteToJson(const AccuracySuiteResult& result);

}  // namespace kinmocap
