#include "kinmocap/io/file_util.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/io/scenario_reader.h"
#include "kinmocap/pipeline/accuracy_suite.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::Clock;
using internal::Fixed;
using internal::FolderOf;
using internal::Guard;
using internal::SecondsSince;
namespace fs = std::filesystem;

}  // namespace

Status RunBenchAccuracyImpl(const BenchAccuracyCommandOptions& command, std::ostream& out) {
  AccuracySuiteOptions options;
  options.small = command.small;
  options.only = command.scenarios;
  options.seed = command.seed;
  options.systematic_errors = command.error_model == "systematic";
  std::filesystem::path cmu_path = command.cmu_scenario;
  if (cmu_path.empty() && fs::exists("scenarios/cmu_walk.json")) cmu_path = "scenarios/cmu_walk.json";
  if (!cmu_path.empty()) {
    StatusOr<SimulatorOptions> cmu = ReadScenarioFile(cmu_path);
    if (!cmu.ok()) return cmu.status().WithPrefix("--cmu-scenario " + cmu_path.string());
    options.cmu = *cmu;
  }
  if (!command.json.empty()) KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.json}, {cmu_path}));
  if (command.list) {
    for (const AccuracyScenario& s : AccuracyScenarios(command.small, options.cmu, command.seed)) {
      out << s.name << ": " << s.description << " (" << Fixed(s.simulation.duration_s, 0) << " s)\n";
    }
    return Status::Ok();
  }
  return Guard("bench-accuracy", [&]() -> Status {
    const Clock::time_point start = Clock::now();
    KINMOCAP_ASSIGN_OR_RETURN(AccuracySuiteResult result,
                              RunAccuracySuite(options, [](const std::string& name, int index, int count) {
                                spdlog::info("scenario {}/{}: {}", index + 1, count, name);
                              }));
    out << FormatAccuracySuite(result);
    out << "ran " << result.scenarios.size() << " scenarios in " << Fixed(SecondsSince(start), 1) << " s\n";
    if (!command.json.empty()) {
      KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(FolderOf(command.json), {cmu_path}));
      KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(outputs.Staged(command.json.filename()),
                                                   AccuracySuiteToJson(result).dump(2) + "\n"));
      KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
      out << "wrote " << command.json.string() << "\n";
    }
    if (!result.AllGoalsMet()) {
      int failed = 0, total = 0;
      for (const ScenarioAccuracy& s : result.scenarios) {
        for (const GoalCheck& g : s.goals) {
          ++total;
          if (!g.passed) ++failed;
        }
      }
      return FailedPreconditionError(std::to_string(failed) + " of " + std::to_string(total) +
                                     " accuracy goals not met (see the [FAIL] lines)");
    }
    return Status::Ok();
  });
}

}  // namespace kinmocap
