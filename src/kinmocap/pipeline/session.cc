#include "kinmocap/pipeline/session.h"

#include "kinmocap/calib/depth_offset_refinement.h"
#include "kinmocap/camera/projection.h"
#include "kinmocap/camera/stream_sanitizer.h"
#include "kinmocap/eval/quality.h"
#include "kinmocap/fusion/body_selection.h"
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/device_sidecar.h"
#include "kinmocap/io/k4abt_csv_reader.h"
#include "kinmocap/io/offline_processor_reader.h"
#include "kinmocap/io/session_store.h"
#include "kinmocap/kinematics/joint_angles.h"
#include "kinmocap/pipeline/fuse_stages.h"
#include "kinmocap/pipeline/world_frame_estimation.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <spdlog/spdlog.h>

namespace kinmocap {
StreamFileKind StreamFileKindOf(const std::filesystem::path& path) {
  std::string extension = path.extension().string();
  std::transform(
      extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return std::tolower(c); });
  if (extension == kBodyStreamExtension) return StreamFileKind::kBodyStream;
  if (extension == ".csv") return StreamFileKind::kK4abtCsv;
  if (extension == ".json") return StreamFileKind::kOfflineProcessorJson;
  if (extension == kSessionExtension) return StreamFileKind::kSession;
  return StreamFileKind::kUnknown;
}

std::string DefaultSerial(const std::filesystem::path& path) {
  std::string name = path.filename().string();
  std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
  const bool fixed_name = name == "positions_3d.csv" || name == "azure_positions.csv";
  const std::filesystem::path parent = path.parent_path().filename();
  if (fixed_name && !parent.empty() && parent != "." && parent != "..") return parent.string();
  return path.stem().string();
}

StatusOr<std::vector<std::size_t>> SessionDeviceOrder(const std::vector<std::filesystem::path>& paths,
                                                      const std::vector<const DeviceInfo*>& devices) {
  THROW_CHECK_EQ(paths.size(), devices.size(), "one path per device");
  if (paths.empty()) return InvalidArgumentError("no body streams given");
  std::map<std::string, std::size_t> serials;  // serial -> its first path
  std::vector<std::string> masters;
  for (std::size_t i = 0; i < paths.size(); ++i) {
    const auto [first, inserted] = serials.emplace(devices[i]->serial, i);
    if (!inserted) {
      return InvalidArgumentError(paths[i].string() + ": device serial '" + devices[i]->serial +
                                  "' appears in two streams (also " + paths[first->second].string() +
                                  "); give each device once, or give a stream its serial in a sidecar " +
                                  DeviceSidecarPathFor(paths[i]).string());
    }
    if (devices[i]->role == DeviceRole::kMaster) masters.push_back(paths[i].string());
  }
  if (masters.size() > 1) {
    std::string names;
    for (const std::string& name : masters) names += (names.empty() ? "" : ", ") + name;
    return InvalidArgumentError("more than one stream is MASTER (" + names +
                                "); a rig has exactly one master");
  }
  std::vector<std::size_t> order(paths.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_partition(
      order.begin(), order.end(), [&](std::size_t i) { return devices[i]->role == DeviceRole::kMaster; });
  return order;
}

namespace {

// Drops a stream's impossible samples (camera/stream_sanitizer.h) as LoadDeviceStream documents; `name`
// starts the messages.
Status SanitizeLoaded(const std::string& name, const StreamLoadOptions& options, DeviceStream* stream) {
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(stream, SanitizeOptions{.strict = options.strict});
  if (!report.ok()) return report.status().WithPrefix(name);
  for (const std::string& warning : report->warnings) {
    spdlog::warn("{}: {}", name, warning);
    stream->info.notes.push_back("warning: " + warning);
  }
  return Status::Ok();
}

}  // namespace

StatusOr<std::vector<DeviceStream>> LoadSessionStreams(const std::filesystem::path& path,
                                                       const StreamLoadOptions& options) {
  options.Check();
  KINMOCAP_ASSIGN_OR_RETURN(const std::unique_ptr<SessionReader> reader, SessionReader::Open(path));
  std::vector<DeviceStream> streams;
  for (int d = 0; d < static_cast<int>(reader->devices().size()); ++d) {
    DeviceStream& stream = streams.emplace_back();
    stream.info = reader->devices()[d];
    stream.info.source = path.string() + "#" + stream.info.serial;
    KINMOCAP_ASSIGN_OR_RETURN(std::vector<LiveBodyFrame> frames, reader->ReadFrames(d));
    stream.frames.reserve(frames.size());
    for (LiveBodyFrame& frame : frames) stream.frames.push_back(std::move(frame.frame));
    KINMOCAP_RETURN_IF_ERROR(SanitizeLoaded(stream.info.source, options, &stream));
    for (BodyFrame& frame : stream.frames) frame.device_index = d;
  }
  return streams;
}

StatusOr<DeviceStream> LoadDeviceStream(const std::filesystem::path& path, const StreamLoadOptions& options) {
  options.Check();
  StatusOr<DeviceStream> stream =
      InvalidArgumentError(path.string() + ": unknown body-stream type '" + path.extension().string() +
                           "' (expected .kmbs, a k4abt .csv, an offline_processor .json or a .kmsession)");
  const StreamFileKind kind = StreamFileKindOf(path);
  if (kind == StreamFileKind::kSession) {
    KINMOCAP_ASSIGN_OR_RETURN(std::vector<DeviceStream> streams, LoadSessionStreams(path, options));
    if (streams.size() != 1) {
      return InvalidArgumentError(path.string() + ": a session of " + std::to_string(streams.size()) +
                                  " devices, not one device's stream (give it where several streams are "
                                  "accepted: calibrate, fuse, info)");
    }
    for (BodyFrame& frame : streams[0].frames) frame.device_index = 0;
    return std::move(streams[0]);
  }
  if (kind == StreamFileKind::kBodyStream) stream = ReadBodyStream(path);
  if (kind == StreamFileKind::kK4abtCsv) stream = ReadK4abtCsv(path);
  if (kind == StreamFileKind::kOfflineProcessorJson) stream = ReadOfflineProcessorJson(path);
  const bool is_import = kind == StreamFileKind::kK4abtCsv || kind == StreamFileKind::kOfflineProcessorJson;
  if (!stream.ok()) return stream.status();
  if (is_import) {
    StatusOr<bool> applied = ApplySidecarIfPresent(path, &stream->info);
    if (!applied.ok()) return applied.status();
    if (*applied)
      spdlog::info("{}: device metadata from {}", path.string(), DeviceSidecarPathFor(path).string());
  }
  if (stream->info.serial.empty()) {
    stream->info.serial = DefaultSerial(path);
    stream->info.notes.push_back("serial '" + stream->info.serial + "' from the " +
                                 (stream->info.serial == path.stem().string() ? "file" : "folder") +
                                 " name (the file has none; a sidecar " +
                                 DeviceSidecarPathFor(path).string() + " can give it)");
  }
  if (stream->info.source.empty()) stream->info.source = path.string();
  KINMOCAP_RETURN_IF_ERROR(SanitizeLoaded(path.string(), options, &*stream));
  return stream;
}

void OrderSessionStreams(std::vector<DeviceStream>* streams) {
  std::stable_partition(streams->begin(), streams->end(), [](const DeviceStream& s) {
    return s.info.role == DeviceRole::kMaster;
  });
  for (std::size_t d = 0; d < streams->size(); ++d) {
    for (BodyFrame& frame : (*streams)[d].frames) frame.device_index = static_cast<int>(d);
  }
}

StatusOr<std::vector<DeviceStream>> LoadDeviceStreams(const std::vector<std::filesystem::path>& paths,
                                                      const StreamLoadOptions& options) {
  if (paths.empty()) return InvalidArgumentError("no body streams given");
  std::vector<DeviceStream> loaded;
  std::vector<std::filesystem::path> names;  // per stream: its path, "<session>#<serial>" for a session's
  for (const std::filesystem::path& path : paths) {
    std::vector<DeviceStream> from_path;
    if (StreamFileKindOf(path) == StreamFileKind::kSession) {
      KINMOCAP_ASSIGN_OR_RETURN(from_path, LoadSessionStreams(path, options));
    } else {
      KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, LoadDeviceStream(path, options));
      from_path.push_back(std::move(stream));
    }
    for (DeviceStream& stream : from_path) {
      const std::filesystem::path name = StreamFileKindOf(path) == StreamFileKind::kSession
                                             ? std::filesystem::path(stream.info.source)
                                             : path;
      spdlog::info("{}: device {} ({}), {} frames",
                   name.string(),
                   stream.info.serial,
                   DeviceRoleName(stream.info.role),
                   stream.frames.size());
      names.push_back(name);
      loaded.push_back(std::move(stream));
    }
  }
  std::vector<const DeviceInfo*> devices;
  for (const DeviceStream& stream : loaded) devices.push_back(&stream.info);
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<std::size_t> order, SessionDeviceOrder(names, devices));
  std::vector<DeviceStream> streams;
  for (const std::size_t i : order) streams.push_back(std::move(loaded[i]));
  OrderSessionStreams(&streams);  // numbers the frames' device_index
  return streams;
}

std::string_view ClockModeName(ClockMode mode) {
  switch (mode) {
    case ClockMode::kDevice:
      return "device";
    case ClockMode::kAuto:
      return "auto";
    case ClockMode::kMotion:
      return "motion";
  }
  return "auto";
}

std::optional<ClockMode> ClockModeFromName(std::string_view name) {
  if (name == "device") return ClockMode::kDevice;
  if (name == "auto") return ClockMode::kAuto;
  if (name == "motion") return ClockMode::kMotion;
  return std::nullopt;
}

namespace {
constexpr std::int64_t kMaxPlausibleDelayUs = 2000;
}  // namespace

void SessionSyncOptions::Check() const {
  sync.Check();
  motion.Check();
}

namespace {

// SynchronizeSession with the bodies for motion-based offsets either at hand (`motion_streams`) or
// read on demand (`read_motion_streams`).
StatusOr<SessionSync> SynchronizeTimelines(const std::vector<DeviceStream>& streams,
                                           const SessionSyncOptions& options,
                                           const std::vector<DeviceStream>* motion_streams,
                                           const MotionStreamsFn* read_motion_streams) {
  options.Check();
  std::vector<DeviceStream> motion_window;
  const auto motion_input = [&]() -> StatusOr<const std::vector<DeviceStream>*> {
    if (motion_streams != nullptr) return motion_streams;
    KINMOCAP_ASSIGN_OR_RETURN(motion_window, (*read_motion_streams)());
    motion_streams = &motion_window;
    return motion_streams;
  };
  SessionSync out;
  out.clock.method = "device";
  SyncOptions sync = options.sync;
  const int num_devices = static_cast<int>(streams.size());

  auto use_motion = [&]() -> StatusOr<bool> {
    KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceStream>* bodies, motion_input());
    const MotionOffsetSummary motion = EstimateMotionClockOffsets(*bodies, options.motion);
    out.clock.method = "motion";
    out.clock.clock_offset_us = motion.clock_offset_us;
    out.clock.lines = motion.report;
    for (const std::string& warning : motion.warnings) out.clock.lines.push_back("warning: " + warning);
    sync.clock_offset_us = motion.clock_offset_us;
    // Devices on unrelated clocks capture at unrelated instants: after a motion-based offset the best
    // match can be up to half a frame away. Widen the tolerance to 45 % of the shortest frame period.
    double fps = 0.0;
    for (const DeviceStream& stream : streams) fps = std::max(fps, stream.info.fps);
    if (fps > 0.0 && motion.all_confident) {
      const auto widened = static_cast<std::int64_t>(0.45 * 1e6 / fps);
      if (widened > sync.match_tolerance_us) {
        out.clock.lines.push_back("match tolerance widened to " + std::to_string(widened) +
                                  " us for motion-aligned clocks");
        sync.match_tolerance_us = widened;
      }
    }
    return motion.all_confident;
  };

  if (num_devices > 1 && options.clock == ClockMode::kMotion) {
    KINMOCAP_ASSIGN_OR_RETURN(const bool confident, use_motion());
    if (!confident)
      spdlog::warn("motion-based clock offsets are not confident for every device (see sync report)");
  } else if (num_devices > 1 && options.clock == ClockMode::kAuto) {
    ConstantOffsetOptions constant;
    constant.match_tolerance_us = options.sync.match_tolerance_us;
    const ConstantOffsetSummary summary = DetectConstantClockOffsets(streams, constant);
    bool any_offset = false;
    bool implausible = false;
    for (const DeviceConstantOffset& device : summary.devices) {
      if (device.outcome != ConstantOffsetOutcome::kConstantOffset) continue;
      any_offset = true;
      // Configured subordinate + depth delays are a few hundred µs up to about a millisecond; a larger
      // constant nearest-frame offset means clocks that do not share a base (a whole number of frames
      // may hide in it), which only the motion can resolve.
      implausible = implausible || std::abs(device.median_offset_us) > kMaxPlausibleDelayUs;
    }
    if (summary.motion_sync_recommended || implausible) {
      spdlog::warn("device clocks do not line up; estimating clock offsets from the motion");
      for (const std::string& line : summary.report) out.clock.lines.push_back(line);
      const std::vector<std::string> constant_lines = out.clock.lines;
      KINMOCAP_ASSIGN_OR_RETURN(const bool confident, use_motion());
      out.clock.lines.insert(out.clock.lines.begin(), constant_lines.begin(), constant_lines.end());
      // Devices whose timestamps already line up (or carry a plausible constant offset) keep that;
      // only the others take the motion estimate.
      for (std::size_t d = 0; d < summary.devices.size() && d < sync.clock_offset_us.size(); ++d) {
        const DeviceConstantOffset& device = summary.devices[d];
        if (device.outcome == ConstantOffsetOutcome::kReference ||
            device.outcome == ConstantOffsetOutcome::kAligned) {
          sync.clock_offset_us[d] = 0;
        } else if (device.outcome == ConstantOffsetOutcome::kConstantOffset &&
                   std::abs(device.median_offset_us) <= kMaxPlausibleDelayUs) {
          sync.clock_offset_us[d] = summary.clock_offset_us[d];
        }
      }
      out.clock.clock_offset_us = sync.clock_offset_us;
      if (!confident) spdlog::warn("motion-based clock offsets are not confident for every device");
    } else if (any_offset) {
      out.clock.method = "constant_offset";
      out.clock.clock_offset_us = summary.clock_offset_us;
      out.clock.lines = summary.report;
      sync.clock_offset_us = summary.clock_offset_us;
      for (const std::string& line : summary.report) spdlog::info("clock: {}", line);
    } else {
      out.clock.lines = summary.report;
    }
  }

  out.result = Synchronize(streams, sync);
  if (num_devices > 1) {
    int multi = 0;
    for (const SyncedSet& set : out.result.sets) multi += set.NumPresent() > 1 ? 1 : 0;
    if (multi == 0) {
      std::string serials;
      for (const DeviceStream& s : streams) serials += (serials.empty() ? "" : ", ") + s.info.serial;
      return FailedPreconditionError(
          "the streams of devices " + serials + " share no synchronized frames (no timestamps within " +
          std::to_string(sync.match_tolerance_us) +
          " us after delays and offsets): are they from different sessions? Try --sync motion");
    }
  }
  return out;
}

}  // namespace

StatusOr<SessionSync> SynchronizeSession(const std::vector<DeviceStream>& streams,
                                         const SessionSyncOptions& options) {
  return SynchronizeTimelines(streams, options, &streams, nullptr);
}

StatusOr<SessionSync> SynchronizeSession(const std::vector<DeviceStream>& timelines,
                                         const SessionSyncOptions& options,
                                         const MotionStreamsFn& read_motion_streams) {
  return SynchronizeTimelines(timelines, options, nullptr, &read_motion_streams);
}

void CalibrateSessionOptions::Check() const {
  sync.Check();
  joints.Check();
  THROW_CHECK_GE(holdout_every_n_sets, 0, "holdout_every_n_sets");
  THROW_CHECK_NE(holdout_every_n_sets, 1, "holding out every set leaves nothing to calibrate with");
  if (world_frame) world_frame->Check();
  if (gravity_up_in_master_depth) {
    THROW_CHECK(
        gravity_up_in_master_depth->allFinite() && std::abs(gravity_up_in_master_depth->norm() - 1.0) < 1e-6,
        "gravity_up_in_master_depth must be a unit vector");
  }
}

StatusOr<CalibrateSessionResult> CalibrateSession(const std::vector<DeviceStream>& streams,
                                                  const CalibrateSessionOptions& options) {
  options.Check();
  if (streams.size() < 2) {
    return InvalidArgumentError(
        "calibration needs at least two device streams (master and a subordinate), got " +
        std::to_string(streams.size()));
  }
  KINMOCAP_ASSIGN_OR_RETURN(SessionSync sync, SynchronizeSession(streams, options.sync));
  return CalibrateSynchronized(streams, std::move(sync), options);
}

StatusOr<CalibrateSessionResult> CalibrateSynchronized(const std::vector<DeviceStream>& streams,
                                                       SessionSync sync,
                                                       const CalibrateSessionOptions& options) {
  options.Check();
  CalibrateSessionResult out;
  out.sync = std::move(sync);
  std::vector<SyncedSet> fit_sets;
  std::vector<SyncedSet> holdout_sets;
  for (std::size_t i = 0; i < out.sync.result.sets.size(); ++i) {
    const bool holdout = options.holdout_every_n_sets > 0 && i % options.holdout_every_n_sets == 0;
    (holdout ? holdout_sets : fit_sets).push_back(out.sync.result.sets[i]);
  }
  spdlog::info("calibrating {} devices from joints over {} synchronized sets ({} held out)",
               streams.size(),
               fit_sets.size(),
               holdout_sets.size());
  StatusOr<RigCalibration> rig = CalibrateFromJoints(streams, fit_sets, options.joints, &out.summary);
  if (!rig.ok()) return rig.status();
  out.rig = std::move(rig).value();
  std::vector<Rigid3d> transforms;
  for (const DeviceExtrinsics& device : out.rig.devices)
    transforms.push_back(device.master_depth_from_device_depth);
  StatusOr<RigStreams> placed = ApplyRig(streams, out.rig);
  if (transforms.size() == streams.size() && placed.ok()) {
    // Cross-device residual on the held-out sets (in the master's depth frame), each subordinate under its
    // better labelling.
    QualityOptions quality;
    quality.min_confidence = Confidence::kMedium;
    quality.allow_mirror_swap = true;
    const CalibrationResidualReport residual =
        CalibrationResidual(placed->streams, holdout_sets, transforms, {}, quality);
    for (std::size_t d = 1; d < streams.size(); ++d) {
      const ResidualStats& stats = residual.devices[d].overall;
      out.holdout.push_back(
          {streams[d].info.serial, static_cast<int>(stats.samples), stats.rms_mm, stats.median_mm});
    }
  }
  if (options.world_frame) {
    WorldFrameInput input = WorldFrameInputFromStreams(streams, out.sync.result.sets, out.rig);
    if (options.gravity_up_in_master_depth) {
      input.gravity_up =
          (out.rig.master_color_from_master_depth.rotation * *options.gravity_up_in_master_depth)
              .normalized();
    }
    StatusOr<WorldFrameResult> world = EstimateWorldFrame(input, *options.world_frame);
    if (world.ok()) {
      out.rig.world = world->ToWorldFrame(options.world_frame->up_axis);
      out.world_frame = std::move(world).value();
    } else {
      out.world_frame_error = world.status().message();
    }
  }
  return out;
}

TemporalFilterOptions LiveFusedStreamFilterOptions() {
  TemporalFilterOptions options;
  options.position.min_cutoff_hz = 1.0;
  options.position.beta = 0.4;
  options.position.noise_deadband_factor = 0.3;
  options.position.compensate_lag = true;
  return options;
}

TemporalFilterOptions FusedStreamFilterOptions() {
  TemporalFilterOptions options = LiveFusedStreamFilterOptions();
  options.position.beta = 0.3;
  options.position.d_cutoff_hz = 2.0;
  options.position.compensate_lag = false;
  return options;
}

void FuseSessionOptions::Check() const {
  sync.Check();
  fusion.Check();
  robust.Check();
  filter.Check();
}

namespace {

std::vector<const DeviceInfo*> InfosOf(const std::vector<DeviceStream>& streams) {
  std::vector<const DeviceInfo*> infos;
  for (const DeviceStream& stream : streams) infos.push_back(&stream.info);
  return infos;
}

}  // namespace

StatusOr<RigStreams> ApplyRig(const std::vector<DeviceStream>& streams, const RigCalibration& rig) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceJointMap> maps, DeviceJointMaps(rig, InfosOf(streams)));
  RigStreams out;
  out.streams = streams;
  for (std::size_t d = 0; d < streams.size(); ++d) {
    for (BodyFrame& frame : out.streams[d].frames) maps[d].CorrectFrame(&frame);
    out.master_color_from_device_depth.push_back(maps[d].master_color_from_device_depth());
  }
  return out;
}

std::optional<CameraIntrinsics> MasterColorIntrinsics(const DeviceInfo* master, const RigCalibration& rig) {
  std::optional<FactoryCalibration> factory = rig.master_factory;
  ColorResolution resolution = ColorResolution::k720p;
  if (master != nullptr) {
    if (!factory) factory = master->calibration;
    resolution = master->color_resolution;
  }
  if (!factory || resolution == ColorResolution::kOff) return std::nullopt;
  return factory->ColorIntrinsics(resolution);
}

std::optional<CameraIntrinsics> MasterColorIntrinsics(const std::vector<DeviceStream>& streams,
                                                      const RigCalibration& rig) {
  return MasterColorIntrinsics(streams.empty() ? nullptr : &streams[0].info, rig);
}

StatusOr<FuseSessionResult> FuseSession(const std::vector<DeviceStream>& streams,
                                        const RigCalibration& rig,
                                        const FuseSessionOptions& options) {
  SessionSources sources;
  for (const DeviceStream& stream : streams)
    sources.sources.push_back(std::make_unique<DeviceStreamSource>(&stream));
  MemoryFuseSink sink;
  KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult out, FuseSources(sources, rig, options, &sink));
  out.fused = std::move(sink.fused);
  out.angles = std::move(sink.angles);
  out.projections = std::move(sink.projections);
  return out;
}

}  // namespace kinmocap
