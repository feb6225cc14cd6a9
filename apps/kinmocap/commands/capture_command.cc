// `kinmocap capture --out SESSION.kmsession`: the live rig (device/live_rig.h) through the live pipeline
// (pipeline/live_capture.h) into a session file (io/session_store.h); `--simulated-rig PRESET` runs the same
// path against kinmocap's stand-in SDK libraries, driven by the simulator, so it can be tried without
// hardware. `--record-raw DIR` also writes each device's raw captures to DIR/<serial>.mkv through
// libk4arecord (device/k4arecord_library.h; docs/live.md "Raw recording").
#include "kinmocap/device/k4a_library.h"
#include "kinmocap/device/k4abt_library.h"
#include "kinmocap/device/k4arecord_library.h"
#include "kinmocap/device/live_rig.h"
#include "kinmocap/device/standin_rig.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/io/session_store.h"
#include "kinmocap/pipeline/live_capture.h"
#include "kinmocap/pipeline/standin_rig_of_simulation.h"
#include "kinmocap/sim/reference_calibration.h"
#include "kinmocap/sim/simulator.h"

#include "commands/command_util.h"
#include "commands/commands.h"
#include "commands/live_rig_setup.h"
#include "commands/live_streams.h"

#include <atomic>
#include <cstdlib>
#include <iostream>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
#include <unistd.h>

namespace kinmocap {
namespace {

using internal::Fixed;
using internal::StandinDirectory;
namespace fs = std::filesystem;

}  // namespace

Status RunCaptureImpl(const CaptureCommandOptions& command, std::ostream& out) {
  if (command.duration_s < 0.0) return InvalidArgumentError("--duration must be >= 0 s");
  if (!command.simulate_faults.empty() && command.simulated_rig.empty()) {
    return InvalidArgumentError(
        "--simulate-fault needs --simulated-rig (faults are injected into the stand-in)");
  }
  std::error_code exists_error;
  if (fs::exists(command.out, exists_error)) {
    return InvalidArgumentError(command.out.string() +
                                ": exists; a session is never overwritten (choose another --out)");
  }
  std::optional<RigCalibration> calibration;
  if (!command.calib.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(calibration, ReadRigCalibration(command.calib));
  }
  KINMOCAP_ASSIGN_OR_RETURN(LiveRigOptions rig_options, internal::LiveRigOptionsOf(command));
  KINMOCAP_ASSIGN_OR_RETURN(const std::unique_ptr<internal::CommandSdk> sdk,
                            internal::LoadCommandSdk(command, {}, {}, out));
  const std::shared_ptr<const K4aLibrary>& k4a = sdk->k4a;
  const std::shared_ptr<const K4abtLibrary>& k4abt = sdk->k4abt;
  const std::string& source = sdk->source;
  const double capture_duration_s = sdk->duration_s;
  // --record-raw: libk4arecord, loaded only then (after libk4a, which it links); nothing is written without
  // it.
  std::shared_ptr<const K4aRecordLibrary> record;
  if (!command.record_raw.empty()) {
    std::string record_name = command.record_library;
    const char* variable = std::getenv(kK4aRecordLibraryVariable);
    if (record_name.empty() && !command.simulated_rig.empty() && (variable == nullptr || *variable == '\0')) {
      KINMOCAP_ASSIGN_OR_RETURN(const fs::path standin, StandinDirectory());
      record_name = (standin / kK4aRecordLibraryName).string();
    }
    KINMOCAP_ASSIGN_OR_RETURN(record, K4aRecordLibrary::Load(k4a, record_name));
    out << "Azure Kinect record library: " << record->path()
        << (record->is_standin() ? " (kinmocap's stand-in)" : "") << "\n";
    std::error_code error;
    fs::create_directories(command.record_raw, error);
    if (error) {
      return InvalidArgumentError("--record-raw " + command.record_raw.string() +
                                  ": cannot make the folder: " + error.message());
    }
    rig_options.record_raw_dir = command.record_raw.string();
  }
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<LiveRig> rig, LiveRig::Open(k4a, k4abt, rig_options, record));
  const std::vector<DeviceInfo>& devices = rig->devices();
  if (record != nullptr) {
    for (const DeviceInfo& info : devices) {
      const fs::path path = command.record_raw / (info.serial + ".mkv");
      std::error_code error;
      if (fs::exists(path, error)) {
        return InvalidArgumentError(
            path.string() + ": exists; a raw recording is never overwritten (choose another --record-raw)");
      }
    }
  }
  for (const DeviceInfo& info : devices) {
    out << "  " << info.serial << "  " << DeviceRoleName(info.role) << ", depth delay "
        << info.depth_delay_off_color_us << " us, subordinate delay " << info.subordinate_delay_off_master_us
        << " us\n";
  }
  for (const std::string& warning : rig->warnings()) out << "warning: " << warning << "\n";
  if (calibration) {
    KINMOCAP_RETURN_IF_ERROR(internal::CheckCalibrationCovers(*calibration, devices, command.calib));
  }

  if (command.streams.any() && !calibration) {
    return InvalidArgumentError(
        "--serve / --vmc stream the fused skeletons: they need --calib (without it "
        "nothing is fused)");
  }

  nlohmann::ordered_json options_json = {{"fps", command.fps},
                                         {"depth_mode", command.depth_mode},
                                         {"color_resolution", command.color_resolution},
                                         {"delay_scheme", command.delay_scheme},
                                         {"delay_step_us", command.delay_step_us},
                                         {"powerline_hz", command.powerline_hz},
                                         {"exposure_us", command.exposure_us},
                                         {"tracker_mode", command.tracker_mode},
                                         {"tracker_model", command.tracker_model},
                                         {"orientation", command.orientation},
                                         {"calib", command.calib.string()},
                                         {"duration_s", command.duration_s}};
  SessionHeader header{
      VersionString(), CurrentUtcIso8601(), command.command_line, source, options_json.dump()};
  // The live streams start before the session file, so a port in use leaves nothing behind.
  std::unique_ptr<internal::CommandStreams> streams;
  if (command.streams.any()) {
    KINMOCAP_ASSIGN_OR_RETURN(
        streams,
        internal::CommandStreams::Start(
            command.streams,
            internal::MakeLiveStreamInfo(devices, *calibration, command.calib, "capture"),
            nullptr,
            out));
  }
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<SessionWriter> session,
                            SessionWriter::Create(command.out, header, devices));
  if (Status started = rig->Start(); !started.ok()) {
    rig->Stop();
    (void)session->Finish("stopped: " + started.message());
    session.reset();
    std::error_code ignored;
    fs::remove(command.out, ignored);  // a session that never started holds nothing
    return started;
  }
  const internal::StopOnSignals stop_on_signals;
  const std::atomic<bool>& stop = stop_on_signals.requested();
  out << "capturing " << devices.size() << " devices into " << command.out.string()
      << (capture_duration_s > 0 ? " for " + Fixed(capture_duration_s, 1) + " s"
                                 : std::string(" until Ctrl-C"))
      << (calibration ? ", fusing with " + command.calib.string()
                      : std::string(", recording only (no --calib)"))
      << "\n"
      << std::flush;
  LiveInputs inputs{&rig->frames(),
                    &rig->imu(),
                    &rig->events(),
                    [&rig] {
                      std::vector<LiveDeviceHealth> out_health;
                      for (const LiveRig::DeviceHealth& h : rig->health()) {
                        out_health.push_back({h.connected, h.fps, h.tracker_latency_ms, h.tracker_dropped});
                      }
                      return out_health;
                    },
                    streams ? streams->outputs() : nullptr};
  LiveCaptureOptions capture_options;
  capture_options.duration_s = capture_duration_s;
  internal::ProgressPrinter printer;
  StatusOr<LiveCaptureResult> result = RunLiveCapture(
      devices,
      inputs,
      calibration ? &*calibration : nullptr,
      session.get(),
      streams ? static_cast<FuseSink*>(streams->outputs()) : nullptr,
      capture_options,
      stop,
      [&](const LiveProgress& progress) {
        // --quiet: errors only, no progress.
        if (spdlog::should_log(spdlog::level::info)) printer.Print(FormatLiveProgress(progress));
      },
      [&rig] { rig->Stop(); });
  rig->Stop();
  if (!result.ok()) {
    (void)session->Finish("stopped: " + result.status().message());
    return result.status().WithPrefix("capture (the session holds what was captured before)");
  }
  KINMOCAP_RETURN_IF_ERROR(session->Finish("complete"));
  const SessionWriter::Stats stats = session->stats();
  out << "capture ended: " << result->stop_reason << "\n";
  const std::vector<LiveRig::DeviceHealth> health = rig->health();
  std::vector<std::string> notes(devices.size());
  for (std::size_t d = 0; d < devices.size() && d < health.size(); ++d) {
    if (health[d].tracker_dropped > 0) {
      notes[d] =
          std::to_string(health[d].tracker_dropped) + " captures dropped (its tracker's queue was full)";
    }
  }
  internal::PrintLiveSyncSummary(*result, devices, notes, calibration.has_value(), "fusion added", out);
  if (result->queue_dropped > 0)
    out << "  " << result->queue_dropped << " frames dropped: the pipeline fell behind\n";
  out << "  " << result->imu_samples << " IMU samples, " << result->events << " events\n";
  if (streams) streams->PrintSummary(out);
  for (const LiveRig::RawRecording& raw : rig->raw_recordings()) {
    out << "  raw recording: " << raw.path << " (" << raw.captures << " captures)\n";
  }
  if (record != nullptr && !sdk->standin_script.empty()) {
    // The simulated rig's script beside its recordings: what the stand-in tracker answers `kinmocap track
    // --standin-rig` from (the recordings' depth tags name its devices and frames).
    const fs::path script = command.record_raw / kStandinRigScriptName;
    const fs::path partial = command.record_raw / (std::string(".") + kStandinRigScriptName + ".partial");
    std::error_code error;
    fs::copy_file(sdk->standin_script, partial, fs::copy_options::overwrite_existing, error);
    if (!error) fs::rename(partial, script, error);
    if (error) return InternalError("cannot write " + script.string() + ": " + error.message());
    out << "  stand-in rig script: " << script.string() << "   (kinmocap track "
        << command.record_raw.string() << "/*.mkv --standin-rig " << script.string() << " --out DIR)\n";
  }
  out << "wrote " << command.out.string() << " (" << Fixed(static_cast<double>(stats.bytes) / 1e6, 1)
      << " MB)\n";
  if (calibration) {
    out << "next: kinmocap replay " << command.out.string()
        << " --out DIR   (the fused files, as `fuse` writes them)\n";
  } else {
    out << "next: kinmocap calibrate " << command.out.string() << " --out rig.json, then kinmocap replay "
        << command.out.string() << " --calib rig.json --out DIR\n";
  }
  return Status::Ok();
}

}  // namespace kinmocap
