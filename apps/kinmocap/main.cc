// kinmocap: one binary, one subcommand per job. Each subcommand only parses its arguments and calls
// the typed, unit-tested Run<Command>Impl in commands/commands.h. Errors: one line on stderr naming the
// file/field, exit code 1 (2 for bad command-line usage; check-calibration: 3 when a device moved).
#include "kinmocap/io/output_set.h"

#include "commands/board_commands.h"
#include "commands/commands.h"
#include "commands/live_streams.h"

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <optional>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <string>

namespace {

using kinmocap::Status;

int Finish(const Status& status) {
  if (status.ok()) return EXIT_SUCCESS;
  std::cerr << "kinmocap: error: " << kinmocap::UserFacingMessage(status.message()) << "\n";
  return EXIT_FAILURE;
}

void AddSyncOptions(CLI::App* command, kinmocap::SyncCommandOptions* sync) {
  command
      ->add_option("--sync-tolerance-us",
                   sync->match_tolerance_us,
                   "Frames of different devices within this many µs (after removing configured delays) "
                   "form one synchronized set")
      ->capture_default_str()
      ->check(CLI::Range(1, 16000));
  command
      ->add_option(
          "--sync",
          sync->mode,
          "Clock alignment: 'device' (device timestamps and configured delays), 'auto' (also detect a "
          "constant sub-frame offset), 'motion' (estimate each subordinate's clock offset from motion)")
      ->capture_default_str()
      ->check(CLI::IsMember({"device", "auto", "motion"}));
}

void AddStrictFlag(CLI::App* command, bool* strict) {
  command->add_flag(
      "--strict",
      *strict,
      "Make an impossible sample in an input (a joint beyond 100 m or not finite, a zero quaternion, "
      "a duplicate body id, a timestamp going backwards) an error; by default it is dropped, "
      "counted and reported in one warning per kind");
}

// The live rig's device flags of `capture` and `node` (`whole_chain`: also the master and the delays, which a
// node of a rig over several PCs gets from the server).
void AddLiveRigFlags(CLI::App* command, kinmocap::CaptureCommandOptions* o, bool whole_chain) {
  command->add_option(
      "--simulated-rig",
      o->simulated_rig,
      "No hardware: a simulator preset (e.g. two_people, walk_circle, calibration_walk) played in "
      "real time by kinmocap's stand-in SDK libraries");
  command->add_option("--seed", o->seed, "The simulated rig's seed (same seed, same rig)")
      ->capture_default_str();
  command->add_option(
      "--devices", o->devices, "The simulated rig's number of devices, 1-9 (default: the preset's, 3)");
  command->add_option("--simulate-fault",
                      o->simulate_faults,
                      "With --simulated-rig: unplug:DEVICE:AT_S:BACK_S (unplugged and plugged back), "
                      "no-sync:DEVICE (its sync cable carries no signal), stall:DEVICE:AT_S:FOR_S (its "
                      "tracker stalls); DEVICE 0 = master");
  if (whole_chain) {
    command->add_option("--master", o->master, "The master's serial (default: from the sync jacks)");
  }
  command->add_option("--depth-mode", o->depth_mode, "Depth mode of every device")
      ->capture_default_str()
      ->check(CLI::IsMember({"NFOV_2X2BINNED", "NFOV_UNBINNED", "WFOV_2X2BINNED", "WFOV_UNBINNED"}));
  command
      ->add_option("--color-resolution",
                   o->color_resolution,
                   "Colour resolution (the master's colour camera must run for the sync signal)")
      ->capture_default_str()
      ->check(CLI::IsMember({"720P", "1080P", "1440P", "1536P", "2160P", "3072P"}));
  command->add_option("--fps", o->fps, "Frame rate of every device")
      ->capture_default_str()
      ->check(CLI::IsMember({5, 15, 30}));
  if (whole_chain) {
    command
        ->add_option("--delay-scheme",
                     o->delay_scheme,
                     "How the devices' depth captures are spread so their lasers do not interfere: depth "
                     "(depth_delay_off_color_usec = step x device) or subordinate "
                     "(subordinate_delay_off_master_usec = step x device)")
        ->capture_default_str()
        ->check(CLI::IsMember({"depth", "subordinate"}));
    command->add_option("--delay-step", o->delay_step_us, "Delay between devices, us (>= 160)")
        ->capture_default_str();
  }
  command->add_option("--powerline", o->powerline_hz, "Mains frequency for the colour exposure, Hz")
      ->capture_default_str()
      ->check(CLI::IsMember({50, 60}));
  command
      ->add_option("--exposure",
                   o->exposure_us,
                   "Manual colour exposure, us (manual exposure is required for sync; 0: 8330 at 60 Hz, "
                   "10000 at 50 Hz)")
      ->capture_default_str();
  command->add_option("--tracker-mode", o->tracker_mode, "Body tracker processing mode")
      ->capture_default_str()
      ->check(CLI::IsMember({"gpu", "cuda", "tensorrt", "cpu"}));
  command->add_option("--tracker-model", o->tracker_model, "Body tracker model")
      ->capture_default_str()
      ->check(CLI::IsMember({"full", "lite"}));
  command->add_option("--gpu", o->gpu, "GPU index for the trackers")->capture_default_str();
  command
      ->add_option("--orientation",
                   o->orientation,
                   "How the devices are mounted, for the body tracker (K4ABT_SENSOR_ORIENTATION_*)")
      ->capture_default_str()
      ->check(CLI::IsMember({"default", "clockwise90", "counterclockwise90", "flip180"}));
  command->add_flag("--no-imu", o->no_imu, "Do not record the IMU");
  command->add_option("--library", o->library, "The libk4a to load");
  command->add_option("--tracker-library", o->tracker_library, "The libk4abt to load");
}

// The DDS flags of `node` and `serve`.
void AddDdsFlags(CLI::App* command, kinmocap::DdsCommandOptions* o) {
  command
      ->add_option(
          "--rig",
          o->rig,
          "The rig's name: its DDS topics are rt/kinmocap/<rig>/... ([A-Za-z][A-Za-z0-9_]*; two rigs "
          "of different names never mix)")
      ->capture_default_str();
  command->add_option("--domain", o->domain, "DDS domain id (0-230)")->capture_default_str();
  command
      ->add_option("--lease",
                   o->lease_s,
                   "How long a silent participant still counts as alive, s: a killed or paused node is seen "
                   "lost after this")
      ->capture_default_str();
  command->add_option(
      "--interface",
      o->interface_name,
      "Expose DDS on this network interface, e.g. eth0 (default: loopback only; discovery by "
      "multicast there). Needs DDS Security: --secure --keys DIR (docs/live.md \"Security\")");
  command->add_flag("--secure",
                    o->secure,
                    "DDS Security (authentication by the rig's CA, encrypted payloads, access control per "
                    "topic), on loopback too; needs --keys");
  command
      ->add_option("--keys",
                   o->keys,
                   "The rig's keys folder, made by `kinmocap rig-keys` (on this PC: its public files and "
                   "this participant's folder); turns on --secure")
      ->type_name("DIR");
  command->add_option(
      "--identity",
      o->identity,
      "This participant's identity in --keys (default: the node's --name; for serve: server)");
}

}  // namespace

int main(int argc, char** argv) {
  // First, before any thread starts: Ctrl-C / SIGTERM remove this run's temporary outputs.
  kinmocap::InstallCleanupOnSignals();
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
  auto* scenario_option =
      simulate
          ->add_option("--scenario", simulate_options.scenario_path, "Scenario file (JSON, docs/formats.md)")
          ->check(CLI::ExistingFile);
  simulate->add_option("--preset", simulate_options.preset, "Built-in scenario (see --list-presets)")
      ->capture_default_str()
      ->excludes(scenario_option);
  simulate->add_flag("--list-presets", simulate_options.list_presets, "List the built-in scenarios and exit");
  simulate->add_option("--out", simulate_options.out_dir, "Output folder")->capture_default_str();
  simulate->add_flag(
      "--force",
      simulate_options.force,
      "Remove the files of another simulated take from the output folder (device streams, factory "
      "calibrations, truth, options that this run would not replace); without it such a folder is "
      "refused. Other files are never touched");
  simulate->add_option("--seed", simulate_options.seed, "Override the scenario's random seed");
  simulate->add_option("--devices",
                       simulate_options.devices,
                       "Override the rig's number of devices (1-9; the cameras stay on the preset's circle)");
  simulate->add_option("--duration", simulate_options.duration_s, "Override the duration, seconds")
      ->check(CLI::PositiveNumber);

  // calibrate
  kinmocap::CalibrateCommandOptions calibrate_options;
  kinmocap::CalibrateBoardCommandOptions calibrate_board_options;
  CLI::App* calibrate = app.add_subcommand(
      "calibrate",
      "Estimate every device's extrinsics relative to the master, either from the body joints seen by "
      "several "
      "devices at once (one robust least-squares fit per device over the whole take), or with --board from a "
      "printed chessboard / ChArUco board seen by the colour cameras:\n"
      "  kinmocap calibrate dev0.kmbs dev1.kmbs dev2.kmbs --out calib.json\n"
      "  kinmocap calibrate take1/ take2/ take3/ --out calib.json   (one rig from several takes, a folder "
      "each)\n"
      "  kinmocap calibrate --board charuco:5x7:150mm:90mm:DICT_4X4_50 --images master/ sub1/ sub2/ "
      "--device-calibration master.json sub1.json sub2.json --out calib.json\n"
      "  kinmocap calibrate --board chessboard:9x6:80mm master.mkv sub1.mkv sub2.mkv --out calib.json");
  calibrate
      ->add_option("streams",
                   calibrate_options.streams,
                   "Per-device body streams, master first (.kmbs, k4abt CSV, offline_processor JSON), or "
                   "take folders (the .kmbs files in each): several folders = one rig fitted to all takes "
                   "together; with --board: k4arecorder recordings (.mkv), one per device")
      ->check(CLI::ExistingPath);
  calibrate->add_option("--out", calibrate_options.out, "Calibration file to write (JSON)")->required();
  calibrate->add_option("--seed", calibrate_options.random_seed, "RANSAC seed")->capture_default_str();
  AddStrictFlag(calibrate, &calibrate_options.strict);
  calibrate
      ->add_option(
          "--depth-offsets",
          calibrate_options.depth_offsets,
          "Joints: also estimate each device's depth offset along its viewing rays (time-of-flight "
          "systematic error + surface bias, typically 10-30 mm, which a rigid fit turns into "
          "translation error): auto = the posterior of a prior (-20 +- 15 mm) and what the take shows: a "
          "walk through the capture volume moves them to the data, a take in place leaves them near "
          "the prior with a warning (docs/calibration.md); on = the same, also when implausible; off "
          "= the rigid fit")
      ->check(CLI::IsMember({"auto", "on", "off"}))
      ->capture_default_str();
  calibrate
      ->add_option("--depth-offset-prior-mm",
                   calibrate_options.depth_offset_prior_mean_mm,
                   "Joints: the prior's mean for every device's depth offset, mm (negative = joints reported "
                   "nearer than they are; the default is k4abt's ray bias on real takes)")
      ->capture_default_str()
      ->check(CLI::Range(-100.0, 100.0));
  calibrate
      ->add_option("--depth-offset-prior-sigma-mm",
                   calibrate_options.depth_offset_prior_sigma_mm,
                   "Joints: the prior's 1-sigma, mm; 0 = no prior (the take's estimate alone, used only when "
                   "its 1-sigma is <= 2 mm, else the rigid fit)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  auto* up_option =
      calibrate
          ->add_option("--up",
                       calibrate_options.up,
                       "Joints: the world frame's up axis: z = Z up, X forward toward the master, Y left "
                       "(biomechanics); y = Y up, Z forward toward the master, X left (animation). The "
                       "floor comes from the feet over the take, up from the floor (body streams have no "
                       "IMU), the origin on the floor below the rig centre (docs/calibration.md)")
          ->check(CLI::IsMember({"z", "y"}))
          ->capture_default_str();
  calibrate
      ->add_flag_function(
          "--no-world-frame",
          [&calibrate_options](std::int64_t) { calibrate_options.world_frame = false; },
          "Joints: do not estimate the world frame (the calibration then has none)")
      ->excludes(up_option);
  calibrate
      ->add_option(
          "--gravity",
          calibrate_options.gravity,
          "The master's k4arecorder recording (.mkv): the world frame's up from its IMU accelerometer "
          "averaged while still, instead of the floor's normal (the floor's height still comes from "
          "the feet; the summary gives the angle between the two)")
      ->check(CLI::ExistingFile);
  AddSyncOptions(calibrate, &calibrate_options.sync);
  auto* board_option = calibrate->add_option(
      "--board",
      calibrate_board_options.board,
      "Calibrate from a board instead of body joints: chessboard:<W>x<H>:<square> (W x H INNER corners, e.g. "
      "chessboard:9x6:80mm) or charuco:<X>x<Y>:<square>:<marker>[:<dictionary>] (X x Y squares, e.g. "
      "charuco:5x7:150mm:90mm:DICT_4X4_50); inputs: --images or --recordings (or positional .mkv files)");
  auto* images_option =
      calibrate
          ->add_option("--images",
                       calibrate_board_options.image_folders,
                       "With --board: one folder of colour images per device, master first (images matched "
                       "by file name or the timestamp in it)")
          ->needs(board_option);
  calibrate
      ->add_option(
          "--recordings",
          calibrate_board_options.recordings,
          "With --board: k4arecorder recordings (.mkv), one per device (the MASTER file is the master)")
      ->needs(board_option)
      ->excludes(images_option)
      ->check(CLI::ExistingFile);
  calibrate
      ->add_option("--device-calibration",
                   calibrate_board_options.device_calibrations,
                   "With --board: factory calibration.json per device, in input order (default: a "
                   "recording's attachment; DIR.calibration.json or DIR/calibration.json for a folder DIR)")
      ->needs(board_option)
      ->check(CLI::ExistingFile);
  calibrate
      ->add_flag("--estimate-intrinsics",
                 calibrate_board_options.estimate_intrinsics,
                 "With --board: non-Kinect cameras: estimate each camera's intrinsics from its views too")
      ->needs(board_option);
  calibrate
      ->add_option(
          "--preview",
          calibrate_board_options.preview_dir,
          "With --board: write PNGs of the detected (green) and reprojected (blue) corners per device "
          "into this folder")
      ->needs(board_option);
  calibrate
      ->add_option("--compare",
                   calibrate_board_options.compare,
                   "With --board: report the disagreement (mm, degrees per device) with another calibration "
                   "file, e.g. the joint-based one or the truth")
      ->needs(board_option)
      ->check(CLI::ExistingFile);
  calibrate
      ->add_option("--threads",
                   calibrate_board_options.num_threads,
                   "With --board: threads for board detection and the solver")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  calibrate
      ->add_option("--chessboard-detector",
                   calibrate_board_options.chessboard_detector,
                   "With --board: chessboard detector: auto (fast stages first), classic "
                   "(findChessboardCorners only) or sector (findChessboardCornersSB, exhaustive: slow, finds "
                   "oblique or blurred boards)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "classic", "sector"}))
      ->needs(board_option);
  calibrate->callback([&] {
    if (calibrate_board_options.board.empty()) {
      if (calibrate_options.streams.empty()) {
        throw CLI::RequiredError(
            "calibrate: the body streams (positional), or --board with --images or recordings");
      }
      return;
    }
    for (const auto& path : calibrate_options.streams) {
      if (path.extension() != ".mkv" && path.extension() != ".MKV") {
        throw CLI::ValidationError("calibrate --board",
                                   "positional inputs must be k4arecorder recordings (.mkv), got '" +
                                       path.string() + "'; use --images DIR... for image folders");
      }
      calibrate_board_options.recordings.push_back(path);
    }
    if (calibrate_board_options.recordings.empty() && calibrate_board_options.image_folders.empty()) {
      throw CLI::RequiredError("calibrate --board: --images DIR... or recordings (.mkv), one per device");
    }
    if (!calibrate_board_options.recordings.empty() && !calibrate_board_options.image_folders.empty()) {
      throw CLI::ValidationError("calibrate --board", "give either --images or recordings, not both");
    }
  });

  // check-calibration
  kinmocap::CheckCalibrationCommandOptions check_options;
  CLI::App* check_calibration = app.add_subcommand(
      "check-calibration",
      "Check a rig against a new take: per subordinate, this take's own joint calibration of the device "
      "against the rig's (difference in mm and degrees, its uncertainty: a block bootstrap plus a systematic "
      "floor, and the significance) and a verdict, ok or MOVED. Exit status 0 when every device agrees, 3 "
      "when a device moved, 1 on error:\n"
      "  kinmocap check-calibration --calib calib.json dev0.kmbs dev1.kmbs dev2.kmbs\n"
      "  kinmocap check-calibration --calib calib.json today/");
  check_calibration
      ->add_option("--calib", check_options.calib, "Rig calibration file from `kinmocap calibrate`")
      ->required();
  check_calibration
      ->add_option(
          "streams",
          check_options.streams,
          "One take: per-device body streams (.kmbs, k4abt CSV, offline_processor JSON) or its folder")
      ->required()
      ->check(CLI::ExistingPath);
  check_calibration->add_option("--seed", check_options.random_seed, "RANSAC and bootstrap seed")
      ->capture_default_str();
  check_calibration
      ->add_option(
          "--systematic-mm",
          check_options.systematic_translation_mm,
          "Take-to-take spread of an unmoved rig's translation (1 sigma, mm), added to the statistical "
          "sigma in quadrature")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1000.0));
  check_calibration
      ->add_option("--systematic-deg",
                   check_options.systematic_rotation_deg,
                   "Take-to-take spread of an unmoved rig's rotation (1 sigma, degrees)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 90.0));
  check_calibration
      ->add_option(
          "--sigmas", check_options.significance_sigmas, "A difference is significant at this many sigma")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 100.0));
  check_calibration
      ->add_option(
          "--joint-sigmas",
          check_options.joint_significance_sigmas,
          "Translation and rotation together are significant at this many sigma, sqrt(s_t^2 + s_r^2) "
          "(3.4 has the false-alarm rate of 3 on each alone: docs/calibration.md)")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 100.0));
  check_calibration
      ->add_option("--min-move-mm",
                   check_options.min_translation_change_mm,
                   "Smallest translation change reported as a move, mm")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10000.0));
  check_calibration
      ->add_option("--min-move-deg",
                   check_options.min_rotation_change_deg,
                   "Smallest rotation change reported as a move, degrees")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 180.0));
  AddStrictFlag(check_calibration, &check_options.strict);
  AddSyncOptions(check_calibration, &check_options.sync);

  // simulate-board
  kinmocap::SimulateBoardCommandOptions simulate_board_options;
  CLI::App* simulate_board = app.add_subcommand("simulate-board",
                                                "Render a calibration board moved through the simulated rig "
                                                "(real Kinect intrinsics and distortion, blur, "
                                                "noise, partial views) into one image folder per device "
                                                "(OUT/<device>/<timestamp>.png), write each device's "
                                                "factory calibration (OUT/<device>.calibration.json) and the "
                                                "true rig (OUT/truth_calibration.json), and print "
                                                "the `kinmocap calibrate --board` command to run next");
  simulate_board->add_option("--board", simulate_board_options.board, "Board spec (see calibrate --board)")
      ->capture_default_str();
  simulate_board->add_option("--views", simulate_board_options.views, "Board poses (synchronized views)")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  simulate_board->add_option("--out", simulate_board_options.out_dir, "Output folder")->capture_default_str();
  simulate_board->add_option("--seed", simulate_board_options.seed, "Random seed (rig units, poses, noise)")
      ->capture_default_str();
  simulate_board
      ->add_option("--preset",
                   simulate_board_options.preset,
                   "Simulator preset whose rig is used (see simulate --list-presets)")
      ->capture_default_str();
  simulate_board->add_option("--threads", simulate_board_options.num_threads, "Rendering threads")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));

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
  AddStrictFlag(fuse, &fuse_options.strict);
  fuse->add_option(
          "--fusion",
          fuse_options.fusion_method,
          "Fusion rule: kinmocap (people associated across devices with stable ids, left/right flips "
          "undone, joints weighted by their expected error with outliers rejected, each person's bone "
          "lengths held, then the temporal filter) or paper (Jeong et al. 2020: highest confidence level "
          "wins, one person, no filter)")
      ->capture_default_str()
      ->check(CLI::IsMember({"kinmocap", "paper"}));
  fuse->add_flag("--no-filter",
                 fuse_options.no_filter,
                 "kinmocap fusion without the temporal filter (no smoothing or gap filling; the fusion still "
                 "holds bone lengths unless --free-bone-lengths)");
  fuse->add_flag("--causal-filter",
                 fuse_options.causal_filter,
                 "Filter as a live stream must (causal: each set from the sets before it only, with a little "
                 "lag on fast motion) instead of forward and backward over the take (no lag; the default)");
  fuse->add_flag("--free-bone-lengths",
                 fuse_options.free_bone_lengths,
                 "kinmocap fusion joint by joint only: do not hold each person's bone lengths (in fusion or "
                 "the filter)");
  fuse->add_flag("--no-distortion",
                 fuse_options.zero_distortion,
                 "Project with zero distortion (the paper's s = 1) instead of the factory model");
  fuse->add_option(
          "--export",
          fuse_options.exports,
          "Also export the fused take, as `kinmocap export` does, into the output folder as take.FORMAT "
          "(take_personID.FORMAT with several people), in the calibration's world frame: bvh, fbx, "
          "trc, mot, c3d or csv; several: --export bvh,trc")
      ->delimiter(',')
      ->check(CLI::IsMember({"bvh", "fbx", "trc", "mot", "c3d", "csv"}));
  AddSyncOptions(fuse, &fuse_options.sync);

  // angles
  kinmocap::AnglesCommandOptions angles_options;
  CLI::App* angles =
      app.add_subcommand("angles", "Joint angles A-L (paper Table 2) of a fused stream, as CSV");
  angles->add_option("fused", angles_options.fused, "fused.jsonl from `kinmocap fuse`")
      ->required()
      ->check(CLI::ExistingFile);
  angles->add_option("--out", angles_options.out, "CSV to write")->required();
  AddStrictFlag(angles, &angles_options.strict);

  // export
  kinmocap::ExportCommandOptions export_options;
  CLI::App* export_command = app.add_subcommand(
      "export",
      "A fused stream as BVH or FBX (a rigged skeleton for Blender, MotionBuilder, Unity; FBX through "
      "Blender's "
      "own exporter), TRC (joints as markers "
      "for OpenSim), MOT (ISB joint angles for OpenSim) or C3D (joints as points with kinmocap's sigma as "
      "residual, for Visual3D, Vicon, Qualisys tools) or CSV (frame, time, x/y/z of each joint in mm), one "
      "file "
      "per person, in the world frame");
  export_command->add_option("fused", export_options.fused, "fused.jsonl from `kinmocap fuse`")
      ->required()
      ->check(CLI::ExistingFile);
  export_command->add_option("--format", export_options.format, "bvh, fbx, trc, mot, c3d or csv")
      ->required()
      ->check(CLI::IsMember({"bvh", "fbx", "trc", "mot", "c3d", "csv"}));
  export_command
      ->add_option("--out",
                   export_options.out,
                   "File to write; with several people one per person: <stem>_person<ID><ext>")
      ->required();
  export_command->add_option("--person", export_options.person, "Export only this person id");
  export_command
      ->add_option(
          "--calib", export_options.calib, "Rig calibration (calibrate's output) for its world frame")
      ->check(CLI::ExistingFile);
  export_command
      ->add_option("--up",
                   export_options.up,
                   "TRC / C3D / CSV axes: y (OpenSim's X forward, Y up, Z right; TRC's default) or z (Z up, "
                   "X forward; "
                   "the default of C3D and CSV); BVH is always Y up")
      ->check(CLI::IsMember({"y", "z"}));
  export_command
      ->add_option("--bvh-units", export_options.bvh_units, "BVH (and FBX source) length unit: mm, cm or m")
      ->check(CLI::IsMember({"mm", "cm", "m"}))
      ->capture_default_str();
  export_command
      ->add_option("--blender",
                   export_options.blender,
                   "--format fbx: the Blender program that converts (Debian's blender 3.4; found on PATH)")
      ->capture_default_str();
  AddStrictFlag(export_command, &export_options.strict);

  // devices
  kinmocap::DevicesCommandOptions devices_options;
  CLI::App* devices = app.add_subcommand(
      "devices",
      "The Azure Kinect DK / Orbbec Femto devices on this PC: serial, firmware, sync-in / sync-out cables "
      "and "
      "the role each gets in a daisy chain (master: only sync-out connected; subordinate: sync-in "
      "connected). "
      "Loads the Azure Kinect Sensor SDK (libk4a.so.1.4, or Orbbec's K4A wrapper) at run time; "
      "KINMOCAP_K4A_LIBRARY names another file (docs/live.md)");
  devices->add_option("--library",
                      devices_options.library,
                      "The libk4a to load (default: $KINMOCAP_K4A_LIBRARY, "
                      "else libk4a.so.1.4 from the loader's path)");
  devices->add_flag("--json", devices_options.json, "Print JSON");

  // capture
  kinmocap::CaptureCommandOptions capture_options;
  CLI::App* capture = app.add_subcommand(
      "capture",
      "Capture from the live rig: every Azure Kinect DK / Orbbec Femto device on this PC on its sync chain "
      "(master: the device with only sync-out connected; subordinates started first; depth captures 160 us "
      "apart), each with its body tracker, synchronized and (with --calib) fused as it happens, into a "
      "session file that survives a crash. Ctrl-C ends it cleanly. Without hardware:\n"
      "  kinmocap capture --simulated-rig two_people --duration 10 --out take.kmsession\n"
      "Live outputs: --serve 8080 (the viewer at http://127.0.0.1:8080/?live and WebSocket JSON at "
      "ws://127.0.0.1:8080/live), --vmc 127.0.0.1:39539 (VMC for avatars); both need --calib.\n"
      "Loads the SDKs at run time (libk4a.so.1.4, libk4abt.so.1.1; KINMOCAP_K4A_LIBRARY / "
      "KINMOCAP_K4ABT_LIBRARY name other files; docs/live.md)");
  capture
      ->add_option("--out", capture_options.out, "The session file to create (.kmsession; never overwritten)")
      ->required();
  capture
      ->add_option(
          "--calib",
          capture_options.calib,
          "Rig calibration (`kinmocap calibrate`): fuse live; without it the session is recorded only")
      ->check(CLI::ExistingFile);
  capture->add_option("--duration", capture_options.duration_s, "Seconds to capture (0: until Ctrl-C)")
      ->capture_default_str();
  AddLiveRigFlags(capture, &capture_options, true);
  capture
      ->add_option(
          "--record-raw",
          capture_options.record_raw,
          "Also write each device's raw depth / IR / IMU to DIR/<serial>.mkv in k4arecorder's format through "
          "the "
          "SDK's libk4arecord.so.1.4 (with --simulated-rig: kinmocap's stand-in, which records no colour); "
          "files "
          "are renamed into place when complete; after an unplug a device continues in <serial>.part2.mkv")
      ->type_name("DIR");
  capture->add_option("--record-library",
                      capture_options.record_library,
                      "The libk4arecord to load for --record-raw (default: $KINMOCAP_K4ARECORD_LIBRARY, else "
                      "libk4arecord.so.1.4)");
  kinmocap::internal::AddStreamOptions(capture, &capture_options.streams);

  // node
  kinmocap::NodeCommandOptions node_options;
  CLI::App* node = app.add_subcommand(
      "node",
      "One PC's devices as a capture node of a rig spread over several PCs: the live rig of `capture` (each "
      "device with its body tracker), published on DDS (Eclipse Cyclone DDS) for `kinmocap serve`, which "
      "starts "
      "the chain (this node's subordinates before the master's node) and fuses. Loopback only unless "
      "--interface (with --secure). "
      "Without hardware, three nodes of one simulated rig on this PC:\n"
      "  kinmocap node --rig lab --name pc0 --simulated-rig walk --node-devices 0 --standin-chain "
      "/tmp/lab.chain\n"
      "  kinmocap node --rig lab --name pc1 --simulated-rig walk --node-devices 1 --standin-chain "
      "/tmp/lab.chain\n"
      "  kinmocap node --rig lab --name pc2 --simulated-rig walk --node-devices 2 --standin-chain "
      "/tmp/lab.chain\n"
      "(docs/live.md \"A rig over several PCs\")");
  AddDdsFlags(node, &node_options.dds);
  node->add_option("--name", node_options.name, "This node's name in the rig (default: the host name)");
  node->add_option("--duration",
                   node_options.rig.duration_s,
                   "Seconds to capture after the start (0: until Ctrl-C; a simulated rig: its length)")
      ->capture_default_str();
  AddLiveRigFlags(node, &node_options.rig, false);
  node->add_option(
          "--node-devices",
          node_options.node_devices,
          "With --simulated-rig: the devices of the simulated rig this node plays (0 = master), e.g. 1,2")
      ->delimiter(',');
  node->add_option(
      "--standin-chain",
      node_options.standin_chain,
      "With --simulated-rig: a file the simulated nodes of this PC share their sync chain through "
      "(the same for every node of the rig)");
  node->add_option(
      "--simulated-length",
      node_options.simulated_length_s,
      "With --simulated-rig: the simulated take's length, s (default: --duration; a node started "
      "late in a take needs its later frames)");

  // serve
  kinmocap::ServeCommandOptions serve_options;
  CLI::App* serve = app.add_subcommand(
      "serve",
      "The fusion server of a rig spread over several PCs: waits for the rig's nodes (`kinmocap node`), "
      "starts "
      "the chain (subordinates' nodes first, then the master's), synchronizes by device timestamp and fuses "
      "as `capture` does, into a crash-safe session file; publishes the fused bodies on DDS "
      "(rt/kinmocap/<rig>/fused) and, with --serve / --vmc, the live streams. A node lost (killed, paused) "
      "is "
      "noticed within --lease and the others go on; it rejoins when it comes back. Example:\n"
      "  kinmocap serve --rig lab --calib rig.json --out take.kmsession --duration 30");
  AddDdsFlags(serve, &serve_options.dds);
  serve->add_option("--out", serve_options.out, "The session file to create (.kmsession; never overwritten)")
      ->required();
  serve
      ->add_option(
          "--calib",
          serve_options.calib,
          "Rig calibration: the devices to wait for, and fuse with (without it: --devices N, recorded "
          "only)")
      ->check(CLI::ExistingFile);
  serve->add_option(
      "--devices", serve_options.devices, "Without --calib: how many devices to wait for (1-9)");
  serve->add_option("--duration", serve_options.duration_s, "Seconds to run (0: until Ctrl-C)")
      ->capture_default_str();
  serve->add_option("--wait", serve_options.wait_s, "Seconds to wait for the nodes")->capture_default_str();
  serve
      ->add_option("--delay-scheme",
                   serve_options.delay_scheme,
                   "How the chain's depth captures are spread: depth (depth_delay_off_color_usec = step x "
                   "device) or subordinate (subordinate_delay_off_master_usec = step x device)")
      ->capture_default_str()
      ->check(CLI::IsMember({"depth", "subordinate"}));
  serve->add_option("--delay-step", serve_options.delay_step_us, "Delay between devices, us (>= 160)")
      ->capture_default_str();
  serve->add_flag("--no-dds-output",
                  serve_options.no_dds_output,
                  "Do not publish the fused bodies on rt/kinmocap/<rig>/fused");
  kinmocap::internal::AddStreamOptions(serve, &serve_options.streams);

  // rig-keys
  kinmocap::RigKeysCommandOptions rig_keys_options;
  CLI::App* rig_keys = app.add_subcommand(
      "rig-keys",
      "Make the keys of a secure rig (`node` / `serve` --secure --keys DIR): two CAs (identities, "
      "permissions), a certificate and signed permissions per node, server and reader, and the signed "
      "governance (DDS Security 1.1; docs/live.md \"Certificates\"). Example:\n"
      "  kinmocap rig-keys --rig lab --out lab-keys --nodes pc1,pc2,pc3 --readers viewer");
  rig_keys->add_option("--rig", rig_keys_options.rig, "The rig's name (as --rig of node and serve)")
      ->required();
  rig_keys->add_option("--out", rig_keys_options.out, "The keys folder to create (never overwritten)")
      ->required()
      ->type_name("DIR");
  rig_keys
      ->add_option("--nodes",
                   rig_keys_options.nodes,
                   "The capture nodes' identities (their `node --name`), e.g. pc1,pc2,pc3")
      ->required()
      ->delimiter(',');
  rig_keys->add_option("--server", rig_keys_options.server, "The fusion server's identity")
      ->capture_default_str();
  rig_keys
      ->add_option("--readers",
                   rig_keys_options.readers,
                   "Identities that may only read the fused bodies (a viewer, a ROS 2 bridge), e.g. viewer")
      ->delimiter(',');
  rig_keys->add_option("--days", rig_keys_options.days, "How long the identities are valid, days")
      ->capture_default_str();
  rig_keys->add_option("--ca-days", rig_keys_options.ca_days, "How long the CAs are valid, days")
      ->capture_default_str();

  // replay
  kinmocap::ReplayCommandOptions replay_options;
  CLI::App* replay = app.add_subcommand(
      "replay",
      "Fuse a captured session again, offline: the synchronized sets exactly as the live capture formed "
      "them, "
      "through the same causal fusion, into the files `kinmocap fuse` writes; says whether the result equals "
      "the live output bit for bit");
  replay->add_option("session", replay_options.session, "A session file from `kinmocap capture`")
      ->required()
      ->check(CLI::ExistingFile);
  replay->add_option("--out", replay_options.out_dir, "Output folder")->required();
  replay
      ->add_option(
          "--calib", replay_options.calib, "Rig calibration (default: the one the session was captured with)")
      ->check(CLI::ExistingFile);
  replay->add_flag("--realtime", replay_options.realtime, "At the recorded speed");
  replay->add_flag("--no-filter", replay_options.no_filter, "Without the temporal filter");
  kinmocap::internal::AddStreamOptions(replay, &replay_options.streams);

  // track
  kinmocap::TrackCommandOptions track_options;
  CLI::App* track = app.add_subcommand(
      "track",
      "Run the Azure Kinect Body Tracking SDK on k4arecorder recordings (what the Azure Kinect Samples' "
      "offline_processor does): kinmocap reads each .mkv itself (depth and IR images, device timestamps, the "
      "calibration.json attachment) and writes one body stream per recording, DIR/<serial>.kmbs, with the "
      "device's metadata, ready for `kinmocap calibrate` and `fuse`:\n"
      "  kinmocap track master.mkv sub1.mkv sub2.mkv --out bodies/ --tracker-mode cuda\n"
      "  kinmocap calibrate bodies/*.kmbs --out rig.json\n"
      "Without hardware, on a simulated rig's raw recordings:\n"
      "  kinmocap track raw/SIM*.mkv --standin-rig raw/standin-rig.kmsr --out bodies/\n"
      "Loads the SDKs at run time (libk4a.so.1.4, libk4abt.so.1.1; KINMOCAP_K4A_LIBRARY / "
      "KINMOCAP_K4ABT_LIBRARY name other files; docs/live.md)");
  track->add_option("recordings", track_options.recordings, "k4arecorder recordings (.mkv), one per device")
      ->required()
      ->check(CLI::ExistingFile);
  track->add_option("--out", track_options.out_dir, "Output folder")->required();
  track->add_option("--tracker-mode", track_options.tracker_mode, "Body tracker processing mode")
      ->capture_default_str()
      ->check(CLI::IsMember({"gpu", "cuda", "tensorrt", "cpu"}));
  track->add_option("--tracker-model", track_options.tracker_model, "Body tracker model")
      ->capture_default_str()
      ->check(CLI::IsMember({"full", "lite"}));
  track->add_option(
      "--model-path", track_options.model_path, "The tracker's model file (overrides --tracker-model)");
  track->add_option("--gpu", track_options.gpu, "GPU index for the tracker")->capture_default_str();
  track
      ->add_option("--orientation",
                   track_options.orientation,
                   "How the device was mounted, for the body tracker (K4ABT_SENSOR_ORIENTATION_*)")
      ->capture_default_str()
      ->check(CLI::IsMember({"default", "clockwise90", "counterclockwise90", "flip180"}));
  track
      ->add_option("--smoothing",
                   track_options.smoothing,
                   "The tracker's temporal smoothing, 0-1 (0: none; kinmocap filters after fusion)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  track->add_flag("--no-ir", track_options.no_ir, "Hand the tracker depth images only");
  track->add_flag("--offline-json",
                  track_options.offline_json,
                  "Also write DIR/<serial>.json in the offline_processor's JSON format");
  track->add_option("--library", track_options.library, "The libk4a to load");
  track->add_option("--tracker-library", track_options.tracker_library, "The libk4abt to load");
  track
      ->add_option("--standin-rig",
                   track_options.standin_rig,
                   "No SDK: kinmocap's stand-in tracker, answering from this simulated rig's script (the "
                   "standin-rig.kmsr that `capture --simulated-rig ... --record-raw DIR` leaves in DIR)")
      ->check(CLI::ExistingFile);

  // view
  kinmocap::ViewCommandOptions view_options;
  CLI::App* view = app.add_subcommand(
      "view",
      "A fused take in the browser: a 3-D viewer served on 127.0.0.1 (floor grid, the cameras as frusta, "
      "each device's skeletons in its colour, the fused skeletons with their person ids and joints coloured "
      "by confidence: green HIGH, yellow MEDIUM, orange LOW; a timeline to scrub and play). Open the URL it "
      "prints; Ctrl-C stops it.\n"
      "  kinmocap view kinmocap-demo/        (the demo: fused take, calibration and device streams)\n"
      "  kinmocap view fused/ dev0.kmbs dev1.kmbs dev2.kmbs --calib calib.json\n"
      "  kinmocap view fused/fused.jsonl     (fused skeletons only, in a floor frame from the feet)");
  view->add_option("input",
                   view_options.input,
                   "fused.jsonl, the folder `kinmocap fuse` wrote, or a `kinmocap demo` folder")
      ->required()
      ->check(CLI::ExistingPath);
  view->add_option("streams",
                   view_options.streams,
                   "The per-device body streams of the take (master first), to draw each device's skeletons "
                   "(needs --calib)")
      ->check(CLI::ExistingFile);
  view->add_option("--calib",
                   view_options.calib,
                   "Rig calibration: the cameras' poses, the world frame, the device skeletons (found beside "
                   "a demo or fuse folder when not given)")
      ->check(CLI::ExistingFile);
  view->add_option("--port", view_options.port, "TCP port (0: any free port)")->capture_default_str();
  view->add_option("--bind",
                   view_options.bind,
                   "Address to listen on; anything but loopback exposes the take to the network and needs "
                   "the token (one is made and printed in the URL when --token is not given)")
      ->capture_default_str();
  view->add_option("--token", view_options.token, "Token every request must carry (?token=... in the URL)");
  view->add_option(
          "--stop-after-s", view_options.stop_after_s, "Stop serving after this many seconds (0: at Ctrl-C)")
      ->capture_default_str();
  AddSyncOptions(view, &view_options.sync);
  AddStrictFlag(view, &view_options.strict);
  // overlay
  kinmocap::OverlayCommandOptions overlay_options;
  CLI::App* overlay = app.add_subcommand(
      "overlay",
      "An MP4 of one device's recording with the skeletons drawn on every colour frame: the fused skeleton "
      "(green, thick, black-outlined joints) and, with --bodies, the device's own body tracking (thin, the "
      "device's colour: master red, then blue, magenta, orange, cyan by rig order); joints LOW as rings, "
      "MEDIUM/HIGH filled. Projected with the recording's factory colour intrinsics and distortion. Each "
      "colour frame is matched to the fused frame nearest its time on the master clock (colour timestamp - "
      "subordinate delay - the clock_offset_us of sync_report.json beside the fused stream) within half a "
      "frame period; unmatched frames are written without skeletons and counted. H.264 (libx264) or "
      "MPEG-4 Part 2, yuv420p, at the recording's frame rate (docs/formats.md \"Overlay video\")");
  overlay->add_option("recording", overlay_options.recording, "The device's k4arecorder .mkv (colour track)")
      ->required()
      ->check(CLI::ExistingFile);
  overlay->add_option("fused", overlay_options.fused, "fused.jsonl from `kinmocap fuse`")
      ->required()
      ->check(CLI::ExistingFile);
  overlay->add_option("--out", overlay_options.out, ".mp4 to write")->required();
  overlay
      ->add_option("--calib",
                   overlay_options.calib,
                   "Rig calibration (calibrate's output); required when the recording is not the fused "
                   "stream's master")
      ->check(CLI::ExistingFile);
  overlay
      ->add_option("--bodies",
                   overlay_options.bodies,
                   "The device's own body stream (.kmbs, k4abt CSV, offline_processor JSON), drawn too")
      ->check(CLI::ExistingFile);
  overlay
      ->add_option("--sync-report",
                   overlay_options.sync_report,
                   "The fused run's sync_report.json for the device's clock offset (default: beside the "
                   "fused stream, if there)")
      ->check(CLI::ExistingFile);
  overlay->add_flag("--no-distortion",
                    overlay_options.no_distortion,
                    "Project without the lens distortion (the paper's s = 1)");
  overlay->add_flag("--fused-only",
                    overlay_options.fused_only,
                    "Leave out the colour frames that have no fused frame (default: write them bare)");
  overlay
      ->add_option(
          "--codec", overlay_options.codec, "auto (H.264 if libx264 is available, else MPEG-4), h264, mpeg4")
      ->check(CLI::IsMember({"auto", "h264", "mpeg4"}))
      ->capture_default_str();
  AddStrictFlag(overlay, &overlay_options.strict);
  // report
  kinmocap::ReportCommandOptions report_options;
  CLI::App* report = app.add_subcommand(
      "report",
      "One self-contained HTML page (inline SVG plots, no network, printable) of a fused take: a summary "
      "table, then joint angles over time, per-device coverage and confidence, cross-device residuals, "
      "sync offsets and frames, and bone lengths over time (docs/formats.md \"Visual report\")");
  report
      ->add_option("dir",
                   report_options.dir,
                   "The folder `kinmocap fuse` wrote (fused.jsonl, angles.csv, sync_report.json, "
                   "quality.json), or a `kinmocap demo` folder (its fused/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  report->add_option("--out", report_options.out, "HTML page to write")->capture_default_str();
  report->add_option("--title", report_options.title, "Title of the page (default: the take folder's name)");
  AddStrictFlag(report, &report_options.strict);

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
  eval->add_option(
          "--calib", eval_options.calib, "Calibration used for the device streams and extrinsic error")
      ->check(CLI::ExistingFile);
  eval->add_option("--out", eval_options.report, "report.json to write")->capture_default_str();
  AddStrictFlag(eval, &eval_options.strict);

  // demo
  kinmocap::DemoCommandOptions demo_options;
  CLI::App* demo = app.add_subcommand("demo",
                                      "The whole system on 3 simulated Azure Kinects (paper's four phases): "
                                      "simulate, calibrate, fuse, angles, "
                                      "evaluate; print the accuracy table and write every output");
  demo->add_option("--out", demo_options.out_dir, "Output folder")->capture_default_str();
  demo->add_option("--seed", demo_options.seed, "Override the simulator seed");

  // import
  kinmocap::ImportCommandOptions import_options;
  CLI::App* import_command = app.add_subcommand(
      "import",
      "Convert a body-tracking export (k4abt semicolon CSV, offline_processor JSON) into a body stream");
  import_command
      ->add_option("input", import_options.input, "positions CSV (its orientations sibling is found) or JSON")
      ->required()
      ->check(CLI::ExistingFile);
  import_command
      ->add_option("--sidecar",
                   import_options.sidecar,
                   "Device metadata JSON (serial, role, delays, calibration); default <input>.device.json")
      ->check(CLI::ExistingFile);
  import_command
      ->add_option("--recording",
                   import_options.recording,
                   "k4arecorder .mkv of the same device: takes its serial, role, delays, modes and "
                   "factory calibration (a --sidecar, applied after, can override)")
      ->check(CLI::ExistingFile);
  import_command->add_option("--out", import_options.out, ".kmbs body stream to write")->required();
  AddStrictFlag(import_command, &import_options.strict);

  // info
  kinmocap::InfoCommandOptions info_options;
  CLI::App* info =
      app.add_subcommand("info", "Summarize a recording (.mkv), body stream (.kmbs) or calibration");
  info->add_option("file", info_options.file, "File to describe")->required()->check(CLI::ExistingFile);
  info->add_flag("--json", info_options.json, "Machine-readable JSON instead of text");
  AddStrictFlag(info, &info_options.strict);

  // bench-accuracy
  kinmocap::BenchAccuracyCommandOptions bench_options;
  CLI::App* bench = app.add_subcommand(
      "bench-accuracy",
      "Run the simulated scenario suite (paper phases, turning, back view, walking, two "
      "people crossing, range "
      "limit, frame drops, clock offset, standing, CMU motion, noiseless, fast squats) and compare the best "
      "single device, the paper's "
      "fusion and kinmocap's against the ground truth; exits 1 when a goal is not met");
  bench->add_flag("--small", bench_options.small, "Short takes (the CI form, ~2 min under sanitizers)");
  bench->add_option("--scenario", bench_options.scenarios, "Run only these scenarios (see --list)");
  bench
      ->add_option("--cmu-scenario",
                   bench_options.cmu_scenario,
                   "Scenario file with the CMU BVH motion (default: scenarios/cmu_walk.json if present)")
      ->check(CLI::ExistingFile);
  bench->add_option("--json", bench_options.json, "Also write every figure as JSON to this file");
  bench->add_option("--seed", bench_options.seed, "Base random seed")->capture_default_str();
  bench->add_flag("--list", bench_options.list, "List the scenarios and exit");
  bench
      ->add_option(
          "--error-model",
          bench_options.error_model,
          "Tracker errors of every scenario: independent (per-joint noise and biases, the simulator's "
          "defaults) or systematic (errors carried down the limbs, bone lengths steady per device, "
          "ray bias 20 +- 15 mm per device: calibrated against real two-device takes, "
          "docs/simulator.md 4.5)")
      ->check(CLI::IsMember({"independent", "systematic"}))
      ->capture_default_str();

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
    if (*calibrate && !calibrate_board_options.board.empty()) {
      calibrate_board_options.out = calibrate_options.out;
      return Finish(kinmocap::RunCalibrateBoardImpl(calibrate_board_options, std::cout));
    }
    if (*calibrate) return Finish(kinmocap::RunCalibrateImpl(calibrate_options, std::cout));
    if (*check_calibration) {
      bool moved = false;
      const Status status = kinmocap::RunCheckCalibrationImpl(check_options, std::cout, &moved);
      if (status.ok() && moved) return kinmocap::kExitCalibrationMoved;
      return Finish(status);
    }
    if (*simulate_board) return Finish(kinmocap::RunSimulateBoardImpl(simulate_board_options, std::cout));
    if (*fuse) return Finish(kinmocap::RunFuseImpl(fuse_options, std::cout));
    if (*angles) return Finish(kinmocap::RunAnglesImpl(angles_options, std::cout));
    if (*export_command) return Finish(kinmocap::RunExportImpl(export_options, std::cout));
    if (*view) return Finish(kinmocap::RunViewImpl(view_options, std::cout));
    if (*devices) return Finish(kinmocap::RunDevicesImpl(devices_options, std::cout));
    if (*capture) {
      for (int i = 0; i < argc; ++i)
        capture_options.command_line += (i > 0 ? " " : "") + std::string(argv[i]);
      return Finish(kinmocap::RunCaptureImpl(capture_options, std::cout));
    }
    if (*node) return Finish(kinmocap::RunNodeImpl(node_options, std::cout));
    if (*serve) {
      for (int i = 0; i < argc; ++i) serve_options.command_line += (i > 0 ? " " : "") + std::string(argv[i]);
      return Finish(kinmocap::RunServeImpl(serve_options, std::cout));
    }
    if (*rig_keys) return Finish(kinmocap::RunRigKeysImpl(rig_keys_options, std::cout));
    if (*replay) return Finish(kinmocap::RunReplayImpl(replay_options, std::cout));
    if (*track) return Finish(kinmocap::RunTrackImpl(track_options, std::cout));
    if (*overlay) return Finish(kinmocap::RunOverlayImpl(overlay_options, std::cout));
    if (*report) return Finish(kinmocap::RunReportImpl(report_options, std::cout));
    if (*eval) return Finish(kinmocap::RunEvalImpl(eval_options, std::cout));
    if (*demo) return Finish(kinmocap::RunDemoImpl(demo_options, std::cout));
    if (*import_command) return Finish(kinmocap::RunImportImpl(import_options, std::cout));
    if (*info) return Finish(kinmocap::RunInfoImpl(info_options, std::cout));
    if (*bench) return Finish(kinmocap::RunBenchAccuracyImpl(bench_options, std::cout));
  } catch (const std::exception& e) {
    // Precondition violations (THROW_CHECK) and anything unexpected: one line, non-zero exit.
    std::cerr << "kinmocap: error: " << e.what() << "\n";
    return EXIT_FAILURE;
  }
  return EXIT_FAILURE;
}
