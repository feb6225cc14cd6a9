// File: commands.h
// -----------------------------------------------------------------------------
// The typed implementation of every `kinmocap` subcommand, one file each
// (<command>_command.cc; board_commands.h for calibrate --board and
// simulate-board). main.cc only parses arguments into these structs and calls
// Run<Command>Impl; tests (apps/kinmocap/tests) call them directly. They wire
// the library's stages (kinmocap/pipeline) to files. Each writes
// human-readable results to `out`, progress to the spdlog logger (stderr),
// files atomically, and returns a Status whose message is the one error line
// the CLI prints.
//
// Example:
//   DemoCommandOptions options;
//   options.out_dir = "kinmocap-demo";
//   Status status = RunDemoImpl(options, std::cout);
#pragma once

#include "kinmocap/calib/depth_offset_refinement.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/util/status.h"

#include <cstdint>
#include <filesystem>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

namespace kinmocap {

std::string VersionString();

struct SyncCommandOptions {
  std::int64_t match_tolerance_us = kDefaultMatchToleranceUs;  // µs, after removing configured delays
  std::string mode = "auto";                                   // "device", "auto", "motion"
};

struct SimulateCommandOptions {
  std::filesystem::path scenario_path;  // empty: use `preset`
  std::string preset = "default";
  bool list_presets = false;
  std::filesystem::path out_dir = "kinmocap-sim";
  bool force = false;  // remove another simulated take's files from out_dir (else refused)
  std::optional<int> seed;
  std::optional<double> duration_s;
  std::optional<int> devices;  // override the rig's device count (as capture --simulated-rig --devices)
};
Status RunSimulateImpl(const SimulateCommandOptions& options, std::ostream& out);

struct CalibrateCommandOptions {
  // One take: its stream files (master first) or its folder (the .kmbs files in it); several folders:
  // one rig fitted to all takes together (pipeline/calibration_takes.h).
  std::vector<std::filesystem::path> streams;
  std::filesystem::path out;
  int random_seed = 1;
  // Depth offsets along each device's rays (calib/depth_offset_refinement.h): "auto" (the posterior of
  // the prior below and the take's evidence), "on", "off".
  std::string depth_offsets = "auto";
  // The prior on every device's offset: mean and 1-sigma, mm (sigma 0: the data alone, behind the 2 mm
  // gate). The defaults are k4abt's ray bias on real takes (docs/calibration.md).
  double depth_offset_prior_mean_mm = DepthOffsetOptions{}.offset_prior_mean_mm;
  double depth_offset_prior_sigma_mm = DepthOffsetOptions{}.offset_prior_sigma_mm;
  SyncCommandOptions sync;
  bool strict = false;  // impossible samples in the inputs are errors instead of dropped (docs/formats.md)
  // The world frame after the rig fit (calib/world_frame.h): "z" (Z up) or "y" (Y up); false: none.
  std::string up = "z";
  bool world_frame = true;
  // The master's k4arecorder recording (.mkv): "up" from its IMU accelerometer while still, instead of the
  // floor's normal (the floor's height still comes from the feet). Empty: up from the floor.
  std::filesystem::path gravity;
};
Status RunCalibrateImpl(const CalibrateCommandOptions& options, std::ostream& out);

// Exit status of `check-calibration` when a device has moved (0: all agree, 1: error, 2: usage).
inline constexpr int kExitCalibrationMoved = 3;

struct CheckCalibrationCommandOptions {
  std::filesystem::path calib;                 // the rig (calibrate's output)
  std::vector<std::filesystem::path> streams;  // one take: its stream files or its folder
  int random_seed = 1;                         // RANSAC and bootstrap seed
  // Decision (calib/calibration_check.h CalibrationCheckOptions): systematic floor (mm, degrees), sigmas,
  // smallest move (mm, degrees).
  double systematic_translation_mm = 3.0;
  double systematic_rotation_deg = 0.3;
  double significance_sigmas = 3.0;
  double joint_significance_sigmas = 3.4;
  double min_translation_change_mm = 10.0;
  double min_rotation_change_deg = 0.5;
  SyncCommandOptions sync;
  bool strict = false;  // impossible samples in the inputs are errors instead of dropped (docs/formats.md)
};
// Prints the per-device table and verdicts; *moved (not null) tells whether any device moved.
Status RunCheckCalibrationImpl(const CheckCalibrationCommandOptions& options, std::ostream& out, bool* moved);

struct FuseCommandOptions {
  std::vector<std::filesystem::path> streams;
  std::filesystem::path calib;
  std::filesystem::path out_dir;
  std::string fusion_method = "kinmocap";  // "kinmocap" or "paper"
  bool no_filter = false;                  // kinmocap without the temporal filter
  bool free_bone_lengths = false;          // kinmocap without holding bone lengths (fusion and filter)
  bool causal_filter = false;              // the live (causal) filter instead of the two-sided one
  bool zero_distortion = false;
  SyncCommandOptions sync;
  bool strict = false;  // impossible samples in the inputs are errors instead of dropped (docs/formats.md)
  // After fusing, `kinmocap export` of the fused stream in each of these formats (bvh, fbx, trc, mot, c3d,
  // csv) into out_dir/take.<format> (take_person<ID>.<format> with several people), in the calibration's
  // world frame.
  std::vector<std::string> exports;
};
Status RunFuseImpl(const FuseCommandOptions& options, std::ostream& out);

struct AnglesCommandOptions {
  std::filesystem::path fused;
  std::filesystem::path out;
  bool strict = false;  // impossible samples in the inputs are errors instead of dropped (docs/formats.md)
};
Status RunAnglesImpl(const AnglesCommandOptions& options, std::ostream& out);

struct ExportCommandOptions {
  std::filesystem::path fused;  // fused.jsonl from `kinmocap fuse`
  std::string format;           // "bvh", "fbx", "trc", "mot", "c3d" or "csv"
  // The file to write; with several people, one file each: <stem>_person<ID><extension>.
  std::filesystem::path out;
  std::optional<std::uint32_t> person;  // only this person
  std::filesystem::path calib;          // the rig calibration whose world frame to use (optional)
  std::string up;                       // "y" or "z"; empty: the format's convention (C3D: z, else y)
  std::string bvh_units = "cm";         // BVH length unit: "mm", "cm" or "m"
  std::string blender = "blender";      // --format fbx: the Blender to run (commands/blender_fbx.h)
  bool strict = false;
};
Status RunExportImpl(const ExportCommandOptions& options, std::ostream& out);

struct DevicesCommandOptions {
  std::string library;  // the libk4a to load; empty: $KINMOCAP_K4A_LIBRARY, else libk4a.so.1.4
  bool json = false;
};
// Lists the connected devices through the run-time loaded SDK (device/connected_devices.h); NotFound naming
// the library and its variable when the SDK is missing. No device connected is not an error.
Status RunDevicesImpl(const DevicesCommandOptions& options, std::ostream& out);

// The live outputs of capture and replay (commands/live_streams.h).
struct StreamCommandOptions {
  int serve_port = -1;               // -1: no server; 0: any free port
  std::string listen = "127.0.0.1";  // not loopback: needs a token (made when not given)
  std::string token;
  std::string vmc;      // "HOST:PORT"; empty: no VMC
  int vmc_person = -1;  // -1: the lowest person id of each frame

  bool any() const { return serve_port >= 0 || !vmc.empty(); }
};

struct CaptureCommandOptions {
  std::filesystem::path out;  // the session file to create (.kmsession); never overwritten
  std::filesystem::path
      calib;                // rig calibration: fuse live (optional; without it the session is recorded only)
  double duration_s = 0.0;  // 0: until Ctrl-C
  std::string simulated_rig;  // a simulator preset played by the stand-in SDK libraries (no hardware)
  std::int64_t seed = 1;      // the simulated rig's seed
  int devices = 0;            // the simulated rig's device count (1..9); 0: the preset's
  std::vector<std::string> simulate_faults;  // unplug:D:AT:BACK, no-sync:D, stall:D:AT:FOR (simulated rig)
  std::string library;          // the libk4a to load; empty: $KINMOCAP_K4A_LIBRARY, else libk4a.so.1.4
  std::string tracker_library;  // the libk4abt to load; empty: $KINMOCAP_K4ABT_LIBRARY, else libk4abt.so.1.1
  std::string master;           // the master's serial; empty: the device with only sync-out connected
  std::string depth_mode = "NFOV_UNBINNED";
  std::string color_resolution = "720P";
  int fps = 30;
  std::string delay_scheme = "depth";  // "depth" (depth_delay_off_color_usec) or "subordinate"
  int delay_step_us = 160;
  int powerline_hz = 60;
  int exposure_us = 0;  // 0: the default for the powerline frequency
  std::string orientation =
      "default";  // how the devices are mounted: default, clockwise90, counterclockwise90, flip180
  std::string tracker_mode = "gpu";
  std::string tracker_model = "full";
  int gpu = 0;
  bool no_imu = false;
  // Non-empty: also each device's raw colour / depth / IR / IMU into <record_raw>/<serial>.mkv (k4arecorder's
  // format) through libk4arecord, loaded only then.
  std::filesystem::path record_raw;
  std::string record_library;    // the libk4arecord to load; empty: $KINMOCAP_K4ARECORD_LIBRARY, else
                                 // libk4arecord.so.1.4 (with --simulated-rig: the stand-in)
  StreamCommandOptions streams;  // --serve, --vmc (commands/live_streams.h)
  std::string command_line;      // stored in the session
};
Status RunCaptureImpl(const CaptureCommandOptions& options, std::ostream& out);

// The DDS settings of `node` and `serve` (net/dds_participant.h DdsOptions).
struct DdsCommandOptions {
  std::string rig = "rig";     // the rig's name: topics rt/kinmocap/<rig>/...
  int domain = 0;              // DDS domain id
  std::string interface_name;  // --interface: beyond loopback (needs DDS Security)
  bool secure = false;         // --secure: DDS Security (needs --keys)
  std::filesystem::path keys;  // --keys: the rig's keys folder (kinmocap rig-keys); turns security on
  std::string identity;  // --identity: this participant's identity in it (default: node name / "server")
  double lease_s = 0.5;  // how long a silent node counts as alive
};

// `kinmocap rig-keys`: the CAs, certificates and signed documents of a secure rig (net/rig_keys.h).
struct RigKeysCommandOptions {
  std::string rig;
  std::filesystem::path out;  // the keys folder to create (never overwritten)
  std::vector<std::string> nodes;
  std::string server = "server";
  std::vector<std::string> readers;
  int days = 365;      // identities' validity
  int ca_days = 3650;  // the CAs' validity
};
Status RunRigKeysImpl(const RigKeysCommandOptions& options, std::ostream& out);

struct NodeCommandOptions {
  CaptureCommandOptions rig;  // the devices' flags, as `capture` has them (--out, --calib unused)
  DdsCommandOptions dds;
  std::string name;               // the node's name in the rig; empty: the host name
  std::vector<int> node_devices;  // --node-devices: the simulated rig's devices this node plays (0 = master)
  std::filesystem::path standin_chain;  // --standin-chain: the file the simulated nodes share the chain by
  double simulated_length_s = 0.0;      // --simulated-length: the simulated take's length; 0: --duration's
};
Status RunNodeImpl(const NodeCommandOptions& options, std::ostream& out);

struct ServeCommandOptions {
  std::filesystem::path out;    // the session file to create (.kmsession)
  std::filesystem::path calib;  // rig calibration: the devices to wait for, and fuse
  int devices = 0;              // without --calib: wait for this many devices and record only
  double duration_s = 0.0;      // 0: until Ctrl-C
  double wait_s = 60.0;         // for the nodes
  std::string delay_scheme = "depth";
  int delay_step_us = 160;
  DdsCommandOptions dds;
  bool no_dds_output = false;    // do not publish rt/kinmocap/<rig>/fused
  StreamCommandOptions streams;  // --serve, --vmc
  std::string command_line;
};
Status RunServeImpl(const ServeCommandOptions& options, std::ostream& out);

struct ReplayCommandOptions {
  std::filesystem::path session;
  std::filesystem::path out_dir;
  std::filesystem::path calib;  // optional: another rig calibration than the one the session stored
  bool realtime = false;        // at the recorded speed
  bool no_filter = false;
  StreamCommandOptions streams;  // --serve, --vmc (commands/live_streams.h)
};
Status RunReplayImpl(const ReplayCommandOptions& options, std::ostream& out);

struct TrackCommandOptions {
  std::vector<std::filesystem::path> recordings;  // k4arecorder .mkv files
  std::filesystem::path out_dir;
  std::string tracker_mode = "gpu";     // gpu, cuda, tensorrt, cpu
  std::string tracker_model = "full";   // full, lite
  std::string orientation = "default";  // K4ABT_SENSOR_ORIENTATION_*
  int gpu = 0;
  std::string model_path;             // non-empty: this model file
  double smoothing = 0.0;             // k4abt temporal smoothing, [0, 1]
  bool no_ir = false;                 // depth only
  bool offline_json = false;          // also <serial>.json in offline_processor's format
  std::string library;                // the libk4a to load
  std::string tracker_library;        // the libk4abt to load
  std::filesystem::path standin_rig;  // non-empty: kinmocap's stand-ins with this rig script
};
Status RunTrackImpl(const TrackCommandOptions& options, std::ostream& out);

struct ViewCommandOptions {
  // fused.jsonl, a `fuse` output folder (its fused.jsonl) or a `demo` folder (fused/fused.jsonl, the
  // calibration.json and the sim/ streams beside it).
  std::filesystem::path input;
  std::vector<std::filesystem::path> streams;  // the per-device body streams, to draw each device's skeletons
  std::filesystem::path calib;                 // the rig: camera poses, world frame, device skeletons
  std::string bind = "127.0.0.1";              // another address needs a token (made when not given)
  int port = 8080;                             // 0: any free port
  std::string token;
  double stop_after_s = 0.0;  // > 0: stop serving after this long (scripts, tests); 0: until Ctrl-C
  SyncCommandOptions sync;
  bool strict = false;
};
// Serves the viewer until SIGINT / SIGTERM (or stop_after_s); the first line on `out` is the page's URL.
Status RunViewImpl(const ViewCommandOptions& options, std::ostream& out);

struct EvalCommandOptions {
  std::filesystem::path truth_dir;
  std::filesystem::path fused;
  std::vector<std::filesystem::path> streams;
  std::filesystem::path calib;
  std::filesystem::path report = "report.json";
  bool strict = false;  // impossible samples in the inputs are errors instead of dropped (docs/formats.md)
};
Status RunEvalImpl(const EvalCommandOptions& options, std::ostream& out);

struct DemoCommandOptions {
  std::filesystem::path out_dir = "kinmocap-demo";
  std::optional<int> seed;
};
Status RunDemoImpl(const DemoCommandOptions& options, std::ostream& out);

struct ImportCommandOptions {
  std::filesystem::path input;    // k4abt CSV, offline_processor JSON (or a .kmbs to re-validate)
  std::filesystem::path sidecar;  // optional device metadata (default: <input>.device.json if present)
  std::filesystem::path
      recording;  // optional k4arecorder .mkv of the same device: serial, role, delays, calibration
  std::filesystem::path out;  // .kmbs to write
  bool strict = false;  // impossible samples in the inputs are errors instead of dropped (docs/formats.md)
};
Status RunImportImpl(const ImportCommandOptions& options, std::ostream& out);

struct BenchAccuracyCommandOptions {
  bool small = false;                  // CI form: short takes
  std::vector<std::string> scenarios;  // empty = all
  std::filesystem::path cmu_scenario;  // scenario file with the CMU BVH motion; empty = default search
  std::filesystem::path json;          // write every figure here (optional)
  std::int64_t seed = 1;
  bool list = false;  // list the scenarios and exit
  // The tracker error model of every scenario: "independent" (the simulator's defaults) or "systematic"
  // (sim/observation.h SystematicTrackerNoise).
  std::string error_model = "independent";
};
// Prints the tables; FailedPrecondition ("N of M goals not met") when a goal fails, after writing
// the JSON.
Status RunBenchAccuracyImpl(const BenchAccuracyCommandOptions& options, std::ostream& out);

struct InfoCommandOptions {
  std::filesystem::path file;
  bool json = false;
  bool strict = false;  // impossible samples in the inputs are errors instead of dropped (docs/formats.md)
};
Status RunInfoImpl(const InfoCommandOptions& options, std::ostream& out);

// `kinmocap overlay`: the fused skeleton (and the device's own, --bodies) drawn on every colour frame of
// one device's recording, as an MP4 (docs/formats.md "Overlay video").
struct OverlayCommandOptions {
  std::filesystem::path recording;  // the device's k4arecorder .mkv (colour track + factory calibration)
  std::filesystem::path fused;      // fused.jsonl from `kinmocap fuse`
  std::filesystem::path out;        // the .mp4 to write
  // The rig calibration (calibrate's output); required when the recording is not the fused stream's
  // master (device_serials[0]): it moves master-colour joints into this device's colour frame.
  std::filesystem::path calib;
  std::filesystem::path bodies;  // the device's own body stream (.kmbs, k4abt CSV, JSON); optional
  // The fused run's sync_report.json (clock_offset_us per device); empty: the one beside `fused`, if any.
  std::filesystem::path sync_report;
  bool no_distortion = false;  // project without the factory lens distortion (the paper's s = 1)
  bool fused_only = false;     // leave out the colour frames that have no fused frame (else drawn bare)
  std::string codec = "auto";  // "auto" (H.264 if libx264 is there, else MPEG-4), "h264", "mpeg4"
  bool strict = false;  // impossible samples in the inputs are errors instead of dropped (docs/formats.md)

  void Check() const;
};
Status RunOverlayImpl(const OverlayCommandOptions& options, std::ostream& out);

struct ReportCommandOptions {
  // The output folder of `kinmocap fuse`, or of `kinmocap demo` (then its fused/ is reported).
  std::filesystem::path dir;
  std::filesystem::path out = "report.html";  // the page to write
  std::string title;                          // empty: the take folder's name
  bool strict = false;  // impossible frames in fused.jsonl are errors instead of dropped (docs/formats.md)
};
// One self-contained HTML page of plots (io/html_report.h); prints the plots written and the page's size.
Status RunReportImpl(const ReportCommandOptions& options, std::ostream& out);

}  // namespace kinmocap
