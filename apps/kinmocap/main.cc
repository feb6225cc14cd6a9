// kinmocap: one binary, one subcommand per job. Each subcommand only parses its arguments and calls
// the typed, unit-tested Run<Command>Impl in pipeline/commands.h. Errors: one line on stderr naming the
// file/field, exit code 1 (2 for bad command-line usage).
#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <cstdlib>
#include <exception>
#include <iostream>
#include <optional>
#include <string>

#include "kinmocap/pipeline/commands.h"

namespace {

using kinmocap::Status;

int Finish(const Status& status) {
  if (status.ok()) return EXIT_SUCCESS;
  std::cerr << "kinmocap: error: " << status.message() << "\n";
  return EXIT_FAILURE;
}

void AddSyncOptions(CLI::App* command, kinmocap::SyncCommandOptions* sync) {
  command->add_option("--sync-tolerance-us", sync->match_tolerance_us,
                      "Frames of different devices within this many µs (after removing configured delays) "
                      "form one synchronized set")
      ->capture_default_str()
      ->check(CLI::Range(1, 16000));
  command->add_option("--sync", sync->mode,
                      "Clock alignment: 'device' (device timestamps and configured delays), 'auto' (also detect a "
                      "constant sub-frame offset), 'motion' (estimate each subordinate's clock offset from motion)")
      ->capture_default_str()
      ->check(CLI::IsMember({"device", "auto", "motion"}));
}

}  // namespace

int main(int argc, char** argv) {
  auto logger = spdlog::stderr_color_mt("kinmocap");
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("[%H:%M:%S] %v");

  CLI::App app{
      "kinmocap: motion capture from several synchronized Azure Kinect DK / Orbbec Femto cameras.\n"
      "Typical session:  kinmocap calibrate dev*.kmbs --out calib.json\n"
      "                  kinmocap fuse dev*.kmbs --calib calib.json --out fused/\n"
      "Try it on simulated cameras:  kinmocap demo"};
  app.require_subcommand(1);
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "More log output on stderr");
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "Only errors on stderr (no progress)");

  // version
  CLI::App* version = app.add_subcommand("version", "Print the kinmocap version");

  // simulate
  kinmocap::SimulateCommandOptions simulate_options;
  CLI::App* simulate = app.add_subcommand(
      "simulate",
      "Simulate a rig of Azure Kinects watching people; write per-device body streams (.kmbs), per-device "
      "factory calibrations, the ground truth and the effective options");
  auto* scenario_option = simulate->add_option("--scenario", simulate_options.scenario_path,
                                               "Scenario file (JSON, docs/formats.md)")
                              ->check(CLI::ExistingFile);
  simulate->add_option("--preset", simulate_options.preset, "Built-in scenario (see --list-presets)")
      ->capture_default_str()
      ->excludes(scenario_option);
  simulate->add_flag("--list-presets", simulate_options.list_presets, "List the built-in scenarios and exit");
  simulate->add_option("--out", simulate_options.out_dir, "Output folder")->capture_default_str();
  simulate->add_option("--seed", simulate_options.seed, "Override the scenario's random seed");
  simulate->add_option("--duration", simulate_options.duration_s, "Override the duration, seconds")
      ->check(CLI::PositiveNumber);

  // calibrate
  kinmocap::CalibrateCommandOptions calibrate_options;
  CLI::App* calibrate = app.add_subcommand(
      "calibrate",
      "Estimate every device's extrinsics relative to the master from the body joints seen by several devices "
      "at once (one robust least-squares fit per device over the whole take)");
  calibrate->add_option("streams", calibrate_options.streams,
                        "Per-device body streams, master first (.kmbs, k4abt CSV, offline_processor JSON)")
      ->required()
      ->check(CLI::ExistingFile);
  calibrate->add_option("--out", calibrate_options.out, "Calibration file to write (JSON)")->required();
  calibrate->add_option("--seed", calibrate_options.random_seed, "RANSAC seed")->capture_default_str();
  AddSyncOptions(calibrate, &calibrate_options.sync);

  // fuse
  kinmocap::FuseCommandOptions fuse_options;
  CLI::App* fuse = app.add_subcommand(
      "fuse",
      "Synchronize, transform into the master colour camera and fuse the devices' skeletons; write the fused "
      "stream (JSONL, CSV), joint angles, 2-D projections and the sync report");
  fuse->add_option("streams", fuse_options.streams, "Per-device body streams, master first")
      ->required()
      ->check(CLI::ExistingFile);
  fuse->add_option("--calib", fuse_options.calib, "Calibration file from `kinmocap calibrate`")
      ->required()
      ->check(CLI::ExistingFile);
  fuse->add_option("--out", fuse_options.out_dir, "Output folder")->required();
  fuse->add_option("--fusion", fuse_options.fusion_method, "Fusion rule")
      ->capture_default_str()
      ->check(CLI::IsMember({"paper"}));
  fuse->add_flag("--no-distortion", fuse_options.zero_distortion,
                 "Project with zero distortion (the paper's s = 1) instead of the factory model");
  AddSyncOptions(fuse, &fuse_options.sync);

  // angles
  kinmocap::AnglesCommandOptions angles_options;
  CLI::App* angles = app.add_subcommand("angles", "Joint angles A-L (paper Table 2) of a fused stream, as CSV");
  angles->add_option("fused", angles_options.fused, "fused.jsonl from `kinmocap fuse`")
      ->required()
      ->check(CLI::ExistingFile);
  angles->add_option("--out", angles_options.out, "CSV to write")->required();

  // eval
  kinmocap::EvalCommandOptions eval_options;
  CLI::App* eval = app.add_subcommand(
      "eval", "Compare a fused stream (and optionally each device alone) with simulator ground truth");
  eval->add_option("--truth", eval_options.truth_dir, "Ground-truth folder written by `kinmocap simulate`")
      ->required()
      ->check(CLI::ExistingDirectory);
  eval->add_option("fused", eval_options.fused, "fused.jsonl (or the folder `kinmocap fuse` wrote)")
      ->required()
      ->check(CLI::ExistingPath);
  eval->add_option("--streams", eval_options.streams, "Device streams, to also evaluate each device alone")
      ->check(CLI::ExistingFile);
  eval->add_option("--calib", eval_options.calib, "Calibration used for the device streams and extrinsic error")
      ->check(CLI::ExistingFile);
  eval->add_option("--out", eval_options.report, "report.json to write")->capture_default_str();

  // demo
  kinmocap::DemoCommandOptions demo_options;
  CLI::App* demo = app.add_subcommand(
      "demo",
      "The whole system on 3 simulated Azure Kinects (paper's four phases): simulate, calibrate, fuse, angles, "
      "evaluate; print the accuracy table and write every output");
  demo->add_option("--out", demo_options.out_dir, "Output folder")->capture_default_str();
  demo->add_option("--seed", demo_options.seed, "Override the simulator seed");

  // import
  kinmocap::ImportCommandOptions import_options;
  CLI::App* import_command = app.add_subcommand(
      "import", "Convert a body-tracking export (k4abt semicolon CSV, offline_processor JSON) into a body stream");
  import_command->add_option("input", import_options.input, "positions CSV (its orientations sibling is found) or JSON")
      ->required()
      ->check(CLI::ExistingFile);
  import_command->add_option("--sidecar", import_options.sidecar,
                     "Device metadata JSON (serial, role, delays, calibration); default <input>.device.json")
      ->check(CLI::ExistingFile);
  import_command->add_option("--recording", import_options.recording,
                             "k4arecorder .mkv of the same device: takes its serial, role, delays, modes and "
                             "factory calibration (a --sidecar, applied after, can override)")
      ->check(CLI::ExistingFile);
  import_command->add_option("--out", import_options.out, ".kmbs body stream to write")->required();

  // info
  kinmocap::InfoCommandOptions info_options;
  CLI::App* info = app.add_subcommand("info", "Summarize a recording (.mkv), body stream (.kmbs) or calibration");
  info->add_option("file", info_options.file, "File to describe")->required()->check(CLI::ExistingFile);
  info->add_flag("--json", info_options.json, "Machine-readable JSON instead of text");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Usage errors: one line in the same form as every other error, exit code 2.
    std::cerr << "kinmocap: error: " << e.what() << " (see kinmocap --help)\n";
    return 2;
  }
  if (verbose) spdlog::set_level(spdlog::level::debug);
  if (quiet) spdlog::set_level(spdlog::level::err);

  try {
    if (*version) {
      std::cout << "kinmocap " << kinmocap::VersionString() << "\n";
      return EXIT_SUCCESS;
    }
    if (*simulate) return Finish(kinmocap::RunSimulateImpl(simulate_options, std::cout));
    if (*calibrate) return Finish(kinmocap::RunCalibrateImpl(calibrate_options, std::cout));
    if (*fuse) return Finish(kinmocap::RunFuseImpl(fuse_options, std::cout));
    if (*angles) return Finish(kinmocap::RunAnglesImpl(angles_options, std::cout));
    if (*eval) return Finish(kinmocap::RunEvalImpl(eval_options, std::cout));
    if (*demo) return Finish(kinmocap::RunDemoImpl(demo_options, std::cout));
    if (*import_command) return Finish(kinmocap::RunImportImpl(import_options, std::cout));
    if (*info) return Finish(kinmocap::RunInfoImpl(info_options, std::cout));
  } catch (const std::exception& e) {
    // Precondition violations (THROW_CHECK) and anything unexpected: one line, non-zero exit.
    std::cerr << "kinmocap: error: " << e.what() << "\n";
    return EXIT_FAILURE;
  }
  return EXIT_FAILURE;
}
