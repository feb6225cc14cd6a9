// `kinmocap track DEV.mkv ... --out DIR`: the Body Tracking SDK run on k4arecorder recordings
// (pipeline/offline_tracking.h), one body stream per recording (DIR/<serial>.kmbs, optionally also the
// Azure Kinect Samples' offline_processor JSON), ready for `kinmocap calibrate` and `fuse`.
#include "kinmocap/device/k4a_library.h"
#include "kinmocap/device/k4abt_library.h"
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/io/offline_processor_reader.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/pipeline/offline_tracking.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>

namespace kinmocap {
namespace {

using internal::Fixed;
using internal::Guard;
using internal::StandinDirectory;
namespace fs = std::filesystem;

StatusOr<OfflineTracker::Options> TrackerOptions(const TrackCommandOptions& command) {
  OfflineTracker::Options options;
  const auto mode = TrackerProcessingModeFromName(command.tracker_mode);
  const auto model = TrackerModelFromName(command.tracker_model);
  const auto orientation = SensorOrientationFromName(command.orientation);
  if (!mode) return InvalidArgumentError("--tracker-mode: unknown mode '" + command.tracker_mode + "'");
  if (!model) return InvalidArgumentError("--tracker-model: unknown model '" + command.tracker_model + "'");
  if (!orientation)
    return InvalidArgumentError("--orientation: unknown orientation '" + command.orientation + "'");
  options.processing_mode = *mode;
  options.model = *model;
  options.sensor_orientation = *orientation;
  options.gpu_device_id = command.gpu;
  options.model_path = command.model_path;
  options.temporal_smoothing = static_cast<float>(command.smoothing);
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    return InvalidArgumentError(e.what());
  }
  return options;
}

// "<serial>": the recording's serial (or its file stem when it has none), unique over the recordings.
StatusOr<std::vector<std::string>> OutputStems(const std::vector<fs::path>& recordings) {
  std::vector<std::string> stems;
  std::map<std::string, fs::path> seen;
  for (const fs::path& path : recordings) {
    MkvReaderOptions header_only;
    header_only.read_color = header_only.read_depth = header_only.read_ir = false;
    KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open(path, header_only));
    const std::string stem = reader->info().serial.empty() ? path.stem().string() : reader->info().serial;
    if (const auto [it, fresh] = seen.emplace(stem, path); !fresh) {
      return InvalidArgumentError("recordings '" + it->second.string() + "' and '" + path.string() +
                                  "' are of the same device (" + stem +
                                  "): track the takes into different folders");
    }
    stems.push_back(stem);
  }
  return stems;
}

}  // namespace

Status RunTrackImpl(const TrackCommandOptions& command, std::ostream& out) {
  if (command.recordings.empty()) return InvalidArgumentError("track: no recording given");
  KINMOCAP_ASSIGN_OR_RETURN(const OfflineTracker::Options tracker_options, TrackerOptions(command));
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<std::string> stems, OutputStems(command.recordings));
  std::vector<fs::path> outputs;
  for (const std::string& stem : stems) {
    outputs.push_back(command.out_dir / (stem + std::string(kBodyStreamExtension)));
    if (command.offline_json) outputs.push_back(command.out_dir / (stem + ".json"));
  }
  KINMOCAP_RETURN_IF_ERROR(internal::CheckOutputs(outputs, command.recordings));

  // The SDKs: the real ones, or kinmocap's stand-ins answering from a simulated rig's script.
  std::string k4a_name = command.library, k4abt_name = command.tracker_library;
  if (!command.standin_rig.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(const fs::path standin, StandinDirectory());
    ::setenv("KINMOCAP_K4A_STANDIN_RIG", command.standin_rig.c_str(), 1);
    if (k4a_name.empty()) k4a_name = (standin / kK4aLibraryName).string();
    if (k4abt_name.empty()) k4abt_name = (standin / kK4abtLibraryName).string();
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::shared_ptr<const K4aLibrary> k4a, K4aLibrary::Load(k4a_name));
  KINMOCAP_ASSIGN_OR_RETURN(const std::shared_ptr<const K4abtLibrary> k4abt,
                            K4abtLibrary::Load(k4a, k4abt_name));
  out << "Body Tracking SDK: " << k4abt->path() << (k4abt->is_standin() ? " (kinmocap's stand-in)" : "")
      << ", processing mode " << command.tracker_mode << ", model " << command.tracker_model << "\n";

  TrackRecordingOptions options;
  options.tracker = tracker_options;
  options.use_ir = !command.no_ir;
  return Guard("track", [&]() -> Status {
    std::vector<TrackedRecording> tracked;
    for (std::size_t i = 0; i < command.recordings.size(); ++i) {
      const fs::path& path = command.recordings[i];
      const std::string prefix =
          "track " + std::to_string(i + 1) + "/" + std::to_string(command.recordings.size());
      const auto progress = [&](const TrackProgress& p) {
        std::cerr << prefix << " " << path.filename().string() << ": " << p.captures << " captures, "
                  << Fixed(p.recording_time.count() * 1e-6, 1) << " s";
        if (p.recording_length.count() > 0) {
          std::cerr << " of " << Fixed(p.recording_length.count() * 1e-6, 1) << " s";
        }
        std::cerr << (p.done ? " done" : "") << "\n";
      };
      KINMOCAP_ASSIGN_OR_RETURN(TrackedRecording one, TrackRecording(path, k4abt, options, progress));
      if (k4abt->is_standin()) {
        one.stream.info.notes.push_back("tracked by kinmocap's stand-in libk4abt (no neural network): " +
                                        k4abt->path());
      }
      tracked.push_back(std::move(one));
    }
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet files, OutputSet::Begin(command.out_dir, command.recordings));
    for (std::size_t i = 0; i < tracked.size(); ++i) {
      const std::string& stem = stems[i];
      KINMOCAP_RETURN_IF_ERROR(
          WriteBodyStream(files.Staged(stem + std::string(kBodyStreamExtension)), tracked[i].stream));
      if (command.offline_json) {
        std::ofstream json(files.Staged(stem + ".json"), std::ios::binary | std::ios::trunc);
        json << FormatOfflineProcessorJson(tracked[i].stream);
        if (!json.flush())
          return InternalError("cannot write " + (command.out_dir / (stem + ".json")).string());
      }
    }
    KINMOCAP_RETURN_IF_ERROR(files.Commit());
    for (std::size_t i = 0; i < tracked.size(); ++i) {
      const TrackedRecording& t = tracked[i];
      const double length_s =
          t.stream.frames.size() > 1
              ? (t.stream.frames.back().device_timestamp - t.stream.frames.front().device_timestamp).count() *
                    1e-6
              : 0.0;
      out << command.recordings[i].string() << " (" << stems[i] << ", " << DeviceRoleName(t.stream.info.role)
          << "): " << t.stream.frames.size() << " body frames of " << t.captures << " captures, "
          << t.frames_with_bodies << " with a body; " << Fixed(length_s, 1) << " s tracked in "
          << Fixed(t.wall_seconds, 1) << " s";
      if (t.wall_seconds > 0 && length_s > 0)
        out << " (" << Fixed(length_s / t.wall_seconds, 1) << "x real time)";
      out << "\n";
    }
    out << "wrote:\n";
    for (const fs::path& path : outputs) out << "  " << path.string() << "\n";
    out << "next: kinmocap calibrate " << (command.out_dir / "*.kmbs").string() << " --out rig.json\n";
    return Status::Ok();
  });
}

}  // namespace kinmocap
