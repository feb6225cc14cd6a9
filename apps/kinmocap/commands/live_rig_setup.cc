#include "commands/live_rig_setup.h"

#include "kinmocap/device/standin_rig.h"
#include "kinmocap/pipeline/standin_rig_of_simulation.h"
#include "kinmocap/sim/simulator.h"

#include "commands/command_util.h"

#include <cstdlib>
#include <iostream>
#include <spdlog/spdlog.h>
#include <unistd.h>

namespace kinmocap::internal {
namespace {

namespace fs = std::filesystem;

// A fault of the simulated rig: "unplug:DEVICE:AT_S:BACK_S", "no-sync:DEVICE", "stall:DEVICE:AT_S:FOR_S".
Status ApplyFault(const std::string& text, StandinRig* rig) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t colon = text.find(':', start);
    parts.push_back(text.substr(start, colon - start));
    if (colon == std::string::npos) break;
    start = colon + 1;
  }
  auto number = [&](std::size_t i) -> StatusOr<double> {
    char* end = nullptr;
    const double value = std::strtod(parts[i].c_str(), &end);
    if (parts[i].empty() || *end != '\0' || !(value >= 0.0)) {
      return InvalidArgumentError("--simulate-fault '" + text + "': '" + parts[i] + "' is not a number >= 0");
    }
    return value;
  };
  const std::size_t expected = parts[0] == "no-sync" ? 2 : 4;
  if ((parts[0] != "unplug" && parts[0] != "no-sync" && parts[0] != "stall") || parts.size() != expected) {
    return InvalidArgumentError(
        "--simulate-fault '" + text +
        "': expected unplug:DEVICE:AT_S:BACK_S, no-sync:DEVICE or stall:DEVICE:AT_S:FOR_S");
  }
  KINMOCAP_ASSIGN_OR_RETURN(const double device, number(1));
  if (device != static_cast<int>(device) || device >= static_cast<double>(rig->devices.size())) {
    return InvalidArgumentError("--simulate-fault '" + text + "': no device " + parts[1] + " (the rig has " +
                                std::to_string(rig->devices.size()) + ", 0 = master)");
  }
  StandinDevice& d = rig->devices[static_cast<std::size_t>(device)];
  if (parts[0] == "no-sync") {
    d.no_sync_signal = true;
  } else if (parts[0] == "unplug") {
    KINMOCAP_ASSIGN_OR_RETURN(const double at, number(2));
    KINMOCAP_ASSIGN_OR_RETURN(const double back, number(3));
    if (back <= at)
      return InvalidArgumentError("--simulate-fault '" + text + "': plugged back before unplugged");
    d.unplug_at_s = at;
    d.replug_at_s = back;
    d.replug_clock_jump_us = 7'654'321;  // a restarted device's clock no longer matches the chain's
  } else {
    KINMOCAP_ASSIGN_OR_RETURN(const double at, number(2));
    KINMOCAP_ASSIGN_OR_RETURN(const double seconds, number(3));
    d.tracker_stall_at_s = at;
    d.tracker_stall_s = seconds;
  }
  return Status::Ok();
}

// The simulated rig as the stand-in plays it: the simulator's frames are the tracker's output, the devices
// cabled as a daisy chain (master: sync-out only; subordinates: sync-in, and sync-out but the last).
StatusOr<StandinRig> SimulatedStandinRig(const CaptureCommandOptions& command, double duration_s) {
  KINMOCAP_ASSIGN_OR_RETURN(SimulatorOptions options, PresetByName(command.simulated_rig));
  options.duration_s = duration_s;
  options.seed = command.seed;
  if (command.devices != 0) {
    if (command.devices < 1 || command.devices > 9) {
      return InvalidArgumentError("--devices: a sync chain holds 1 to 9 devices, not " +
                                  std::to_string(command.devices));
    }
    options.rig.num_devices = command.devices;
  }
  spdlog::info("simulating the rig '{}' for {} s", command.simulated_rig, Fixed(duration_s, 1));
  StandinRig rig = StandinRigOfSimulation(Simulate(options));
  for (const std::string& fault : command.simulate_faults) KINMOCAP_RETURN_IF_ERROR(ApplyFault(fault, &rig));
  return rig;
}

}  // namespace

StatusOr<DdsOptions> DdsOptionsOf(const DdsCommandOptions& command, const std::string& default_identity) {
  DdsOptions options;
  options.rig = command.rig;
  options.domain_id = command.domain;
  options.network_interface = command.interface_name;
  options.secure = command.secure || !command.keys.empty();
  options.keys = command.keys.string();
  options.identity = command.identity.empty() ? default_identity : command.identity;
  options.lease_s = command.lease_s;
  if (options.secure && command.keys.empty()) {
    return InvalidArgumentError(
        "--secure needs --keys DIR, the rig's keys (made by: kinmocap rig-keys --rig " + command.rig +
        " --out DIR --nodes ...)");
  }
  if (!command.identity.empty() && command.keys.empty()) {
    return InvalidArgumentError("--identity names an identity in the rig's keys: it needs --keys DIR");
  }
  if (!options.secure && !options.network_interface.empty() && options.network_interface != "lo") {
    return InvalidArgumentError("--interface " + options.network_interface +
                                " exposes DDS beyond this PC: that needs DDS Security (--secure --keys DIR, "
                                "docs/live.md \"Security\")");
  }
  return options;
}

Status CheckCalibrationCovers(const RigCalibration& calibration,
                              const std::vector<DeviceInfo>& devices,
                              const std::filesystem::path& calib) {
  std::vector<const DeviceInfo*> infos;
  for (const DeviceInfo& info : devices) infos.push_back(&info);
  return DeviceJointMaps(calibration, infos).status().WithPrefix(calib.string());
}

void PrintLiveSyncSummary(const LiveCaptureResult& result,
                          const std::vector<DeviceInfo>& devices,
                          const std::vector<std::string>& device_notes,
                          bool fused,
                          const std::string& latency_what,
                          std::ostream& out) {
  for (std::size_t d = 0; d < devices.size(); ++d) {
    out << "  " << devices[d].serial << ": " << result.sync.frames_per_device[d] << " frames";
    if (d < device_notes.size() && !device_notes[d].empty()) out << ", " << device_notes[d];
    if (result.sync.late_per_device[d] > 0) out << ", " << result.sync.late_per_device[d] << " late";
    if (result.sync.held_per_device[d] > 0)
      out << ", " << result.sync.held_per_device[d] << " held while re-aligning its clock";
    out << "\n";
  }
  out << "  " << result.sets << " synchronized sets (" << result.sync.complete << " complete, "
      << result.sync.passed << " without every device (a frame dropped, or a device away), "
      << result.sync.timed_out << " timed out)\n";
  if (fused) {
    out << "  " << result.fused << " fused frames; latency " << latency_what << ": p50 "
        << Fixed(result.added_latency_p50_ms, 2) << " ms, p99 " << Fixed(result.added_latency_p99_ms, 2)
        << " ms\n";
  }
}

std::string DdsTransportText(const DdsOptions& options) {
  std::string text = options.network_interface.empty() || options.network_interface == "lo"
                         ? "loopback only"
                         : "interface " + options.network_interface;
  text += options.secure ? ", DDS Security as '" + options.identity + "' (keys " + options.keys + ")"
                         : ", open (no DDS Security)";
  return text;
}

StatusOr<LiveRigOptions> LiveRigOptionsOf(const CaptureCommandOptions& command) {
  LiveRigOptions rig_options;
  rig_options.master_serial = command.master;
  if (const auto mode = DepthModeFromName(command.depth_mode)) {
    rig_options.depth_mode = *mode;
  } else {
    return InvalidArgumentError("--depth-mode: unknown mode '" + command.depth_mode + "'");
  }
  if (const auto resolution = ColorResolutionFromName(command.color_resolution)) {
    rig_options.color_resolution = *resolution;
  } else {
    return InvalidArgumentError("--color-resolution: unknown resolution '" + command.color_resolution + "'");
  }
  rig_options.fps = command.fps;
  if (const auto scheme = DelaySchemeFromName(command.delay_scheme)) {
    rig_options.delay_scheme = *scheme;
  } else {
    return InvalidArgumentError("--delay-scheme: unknown scheme '" + command.delay_scheme + "'");
  }
  rig_options.delay_step_us = command.delay_step_us;
  rig_options.powerline_hz = command.powerline_hz;
  rig_options.color_exposure_us = command.exposure_us;
  if (const auto mode = TrackerProcessingModeFromName(command.tracker_mode)) {
    rig_options.processing_mode = *mode;
  } else {
    return InvalidArgumentError("--tracker-mode: unknown mode '" + command.tracker_mode + "'");
  }
  if (const auto model = TrackerModelFromName(command.tracker_model)) {
    rig_options.model = *model;
  } else {
    return InvalidArgumentError("--tracker-model: unknown model '" + command.tracker_model + "'");
  }
  if (const auto orientation = SensorOrientationFromName(command.orientation)) {
    rig_options.sensor_orientation = *orientation;
  } else {
    return InvalidArgumentError("--orientation: unknown orientation '" + command.orientation + "'");
  }
  rig_options.gpu_device_id = command.gpu;
  rig_options.imu = !command.no_imu;
  try {
    rig_options.Check();
  } catch (const std::invalid_argument& e) {
    return InvalidArgumentError(e.what());
  }

  return rig_options;
}

CommandSdk::~CommandSdk() {
  std::error_code ignored;
  if (!standin_dir.empty()) fs::remove_all(standin_dir, ignored);
}

StatusOr<std::unique_ptr<CommandSdk>> LoadCommandSdk(const CaptureCommandOptions& command,
                                                     const std::vector<int>& node_devices,
                                                     const std::filesystem::path& standin_chain,
                                                     std::ostream& out,
                                                     double simulated_length_s) {
  auto sdk = std::make_unique<CommandSdk>();
  sdk->duration_s = command.duration_s;
  // The SDK: the real one, or the stand-ins playing a simulated rig.
  std::string k4a_name = command.library, k4abt_name = command.tracker_library, source;
  if (!command.simulated_rig.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(const fs::path standin, StandinDirectory());
    // The simulated take lasts the capture (+1 s for the start); without --duration, the preset's length.
    KINMOCAP_ASSIGN_OR_RETURN(const SimulatorOptions preset, PresetByName(command.simulated_rig));
    if (sdk->duration_s == 0.0) sdk->duration_s = preset.duration_s;
    const double length_s = simulated_length_s > 0 ? simulated_length_s : sdk->duration_s;
    KINMOCAP_ASSIGN_OR_RETURN(StandinRig rig, SimulatedStandinRig(command, length_s + 1.0));
    if (!node_devices.empty()) {
      // This process plays only its own devices of the simulated rig (a node of a rig over several PCs).
      StandinRig part;
      for (int d : node_devices) {
        if (d < 0 || d >= static_cast<int>(rig.devices.size())) {
          return InvalidArgumentError("--node-devices: no device " + std::to_string(d) + " (the rig has " +
                                      std::to_string(rig.devices.size()) + ", 0 = master)");
        }
        part.devices.push_back(rig.devices[static_cast<std::size_t>(d)]);
      }
      rig = std::move(part);
    }
    char pattern[] = "/tmp/kinmocap-standin-XXXXXX";
    if (::mkdtemp(pattern) == nullptr)
      return InternalError("cannot make a temporary folder for the stand-in rig");
    sdk->standin_dir = pattern;
    sdk->standin_script = sdk->standin_dir / "rig.kmsr";
    KINMOCAP_RETURN_IF_ERROR(WriteStandinRig(sdk->standin_script, rig));
    ::setenv(kStandinRigVariable, sdk->standin_script.c_str(), 1);
    if (!standin_chain.empty()) ::setenv("KINMOCAP_K4A_STANDIN_CHAIN", standin_chain.c_str(), 1);
    if (k4a_name.empty()) k4a_name = (standin / kK4aLibraryName).string();
    if (k4abt_name.empty()) k4abt_name = (standin / kK4abtLibraryName).string();
    source = "simulated-rig:" + command.simulated_rig;
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::shared_ptr<const K4aLibrary> k4a, K4aLibrary::Load(k4a_name));
  KINMOCAP_ASSIGN_OR_RETURN(const std::shared_ptr<const K4abtLibrary> k4abt,
                            K4abtLibrary::Load(k4a, k4abt_name));
  if (source.empty()) source = "k4a:" + k4a->path();
  out << "Azure Kinect Sensor SDK: " << k4a->path() << (k4a->is_standin() ? " (kinmocap's stand-in)" : "")
      << "\n"
      << "Body Tracking SDK: " << k4abt->path() << (k4abt->is_standin() ? " (kinmocap's stand-in)" : "")
      << "\n";
  sdk->k4a = k4a;
  sdk->k4abt = k4abt;
  sdk->source = source;
  return sdk;
}

ProgressPrinter::ProgressPrinter() : tty_(::isatty(2) == 1) {}

void ProgressPrinter::Print(const std::string& text) {
  std::size_t lines = 1;
  for (char c : text) lines += c == '\n' ? 1 : 0;
  if (tty_ && lines_ > 0) std::cerr << "\x1b[" << lines_ << "F\x1b[J";
  std::cerr << text << "\n" << std::flush;
  lines_ = lines;
}

}  // namespace kinmocap::internal
