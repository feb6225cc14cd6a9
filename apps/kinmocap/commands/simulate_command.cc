#include "kinmocap/io/output_set.h"
#include "kinmocap/io/scenario_reader.h"
#include "kinmocap/sim/simulator.h"

#include "commands/command_util.h"
#include "commands/commands.h"
#include "commands/simulation_files.h"

#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::ClaimSimulationFolder;
using internal::Clock;
using internal::Fixed;
using internal::Guard;
using internal::ProgressLogger;
using internal::SecondsSince;
using internal::SimulationFiles;
using internal::WriteSimulation;
namespace fs = std::filesystem;

}  // namespace

Status RunSimulateImpl(const SimulateCommandOptions& command, std::ostream& out) {
  if (command.list_presets) {
    for (const std::string& name : PresetNames()) out << name << "\n";
    return Status::Ok();
  }
  SimulatorOptions options;
  if (!command.scenario_path.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(options, ReadScenarioFile(command.scenario_path));
  } else {
    StatusOr<SimulatorOptions> preset = PresetByName(command.preset);
    if (!preset.ok()) return preset.status();
    options = *preset;
  }
  if (command.seed) options.seed = *command.seed;
  if (command.devices) options.rig.num_devices = *command.devices;  // checked by options.Check()
  if (command.duration_s) {
    const double scale = *command.duration_s / options.duration_s;
    options.duration_s = *command.duration_s;
    for (PhaseOptions& phase : options.phases) {  // keep the phases' proportions
      phase.start_s *= scale;
      phase.end_s *= scale;
    }
  }
  return Guard(
      command.scenario_path.empty() ? "preset " + command.preset : command.scenario_path.string(), [&] {
        options.Check();
        const Clock::time_point start = Clock::now();
        const std::vector<fs::path> inputs = {command.scenario_path};
        KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out_dir / "options.json"}, inputs));
        spdlog::info("simulating {} devices, {} people, {:.1f} s at {:.0f} fps (seed {})",
                     options.rig.num_devices,
                     options.people.size(),
                     options.duration_s,
                     options.rig.fps,
                     options.seed);
        const SimulationResult result = Simulate(options, ProgressLogger("simulate"));
        KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(command.out_dir, inputs));
        KINMOCAP_RETURN_IF_ERROR(ClaimSimulationFolder(&outputs, "", SimulationFiles(result), command.force));
        StatusOr<std::vector<fs::path>> written = WriteSimulation(&outputs, "", options, result);
        if (!written.ok()) return written.status();
        KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
        out << "simulated " << result.streams.size() << " devices, " << result.truth.samples.size()
            << " captures each, in " << Fixed(SecondsSince(start), 2) << " s; wrote:\n";
        for (const fs::path& path : *written) out << "  " << path.string() << "\n";
        return Status::Ok();
      });
}

}  // namespace kinmocap
