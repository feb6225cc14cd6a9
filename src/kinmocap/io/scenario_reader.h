// File: scenario_reader.h
// -----------------------------------------------------------------------------
// Scenario files: a JSON description of a simulated session (rig, people and
// their motion, phases, observation effects, noise, seed) -> SimulatorOptions,
// and the reverse (SimulatorOptionsToJson), which `kinmocap simulate` writes
// next to its outputs as the effective options. The format is specified in
// docs/formats.md ("Scenario files"); example files are in
// scenarios/.
//
// Semantics: start from the preset named by "preset" (default: the library
// defaults, i.e. SimulatorOptions{}), then every key present overrides that
// field; objects merge key by key, arrays ("people", "phases", "occluders",
// "strong_light", "poses", ...) replace the preset's list, and each array
// element starts from that element type's defaults. A "bvh" motion's "file"
// is relative to the scenario file's folder and is loaded with the BVH reader.
//
// Errors (kInvalidArgument unless a file is missing) name the file and the
// key path, e.g.
//   "s.json: rig.fps: must be 5, 15 or 30, got -30"
//   "s.json: rig.devicez: unknown key"
//   "s.json: people[0].motion.file: walk.bvh:12: expected OFFSET, got 'CHANNELS'"
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(SimulatorOptions options, ReadScenarioFile("scenarios/default.json"));
//   SimulationResult result = Simulate(options);
//   KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(out / "options.json", SimulatorOptionsToJson(options)));
#pragma once

#include "kinmocap/sim/simulator.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <string>
#include <string_view>

namespace kinmocap {

inline constexpr int kScenarioFormatVersion = 1;

// Parses scenario JSON text. `base_dir` resolves relative BVH paths; `name_for_errors` starts every
// error message (usually the file path; may be empty). The result has passed SimulatorOptions::Check().
StatusOr<SimulatorOptions> ParseScenarioJson(std::string_view text,
                                             const std::filesystem::path& base_dir,
                                             std::string_view name_for_errors = "");

// Reads and parses a scenario file (BVH paths relative to its folder).
StatusOr<SimulatorOptions> ReadScenarioFile(const std::filesystem::path& path);

// The complete options as scenario JSON (every field, pretty-printed, ending in a newline);
// ParseScenarioJson of it gives the same options back (BVH clips are re-read from their
// source_path, written as given).
std::string SimulatorOptionsToJson(const SimulatorOptions& options);

}  // namespace kinmocap
