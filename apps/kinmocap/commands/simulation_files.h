// File: simulation_files.h
// -----------------------------------------------------------------------------
// How `simulate` and `demo` lay a simulated take out in a folder
// (docs/formats.md, "A simulated take"): per device the body stream
// device<N>_<serial>.kmbs and its factory calibration, truth/ (ground truth),
// options.json. The folder is claimed first, so that a take never lies beside
// another take's leftover files. Internal to the CLI.
//
// Example:
//   KINMOCAP_RETURN_IF_ERROR(ClaimSimulationFolder(&outputs, "", SimulationFiles(result), force));
//   KINMOCAP_ASSIGN_OR_RETURN(std::vector<fs::path> written, WriteSimulation(&outputs, "", options, result));
#pragma once

#include "kinmocap/io/output_set.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/sim/simulator.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <string>
#include <vector>

namespace kinmocap::internal {

// "device<index>_<serial>", the stem of a device's files.
std::string DeviceFileStem(int index, const DeviceStream& stream);

// The files of a simulation, relative to its folder: per device the body stream and factory calibration,
// the truth, the options.
std::vector<std::filesystem::path> SimulationFiles(const SimulationResult& result);

// Files in `dir` that `simulate` owns (device<N>_*.kmbs, device<N>_*_factory_calibration.json,
// options.json, truth/...) and that a simulation writing `keep` would not replace: another take's.
std::vector<std::filesystem::path> OtherSimulationFiles(const std::filesystem::path& dir,
                                                        const std::vector<std::filesystem::path>& keep);

// Refuses (without `force`) a folder holding files of another simulated take that this one would leave
// beside its own; with `force` they are removed at the commit.
Status ClaimSimulationFolder(OutputSet* outputs,
                             const std::filesystem::path& sub,
                             const std::vector<std::filesystem::path>& files,
                             bool force);

// Stages a simulation's per-device streams, factory calibrations, truth and options in `sub` of the
// output set; returns their final paths.
StatusOr<std::vector<std::filesystem::path>> WriteSimulation(OutputSet* outputs,
                                                             const std::filesystem::path& sub,
                                                             const SimulatorOptions& options,
                                                             const SimulationResult& result);

}  // namespace kinmocap::internal
