#include "kinmocap/pipeline/session.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "kinmocap/calib/depth_offset_refinement.h"
#include "kinmocap/camera/projection.h"
#include "kinmocap/camera/stream_sanitizer.h"
#include "kinmocap/eval/quality.h"
#include "kinmocap/fusion/body_selection.h"
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/device_sidecar.h"
#include "kinmocap/io/k4abt_csv_reader.h"
#include "kinmocap/io/offline_processor_reader.h"
#include "kinmocap/kinematics/joint_angles.h"
#include "kinmocap/util/check.h"

namespace kinmocap {
namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

}  // namespace

StatusOr<DeviceStream> LoadDeviceStream(const std::filesystem::path& path, const StreamLoadOptions& options) {
  options.Check();
  const std::string extension = Lower(path.extension().string());
  StatusOr<DeviceStream> stream = InvalidArgumentError(
      path.string() + ": unknown body-stream type '" + extension +
      "' (expected .kmbs, a k4abt .csv or an offline_processor .json)");
  bool is_import = false;
  if (extension == ".kmbs") {
    stream = ReadBodyStream(path);
  } else if (extension == ".csv") {
    stream = ReadK4abtCsv(path);
    is_import = true;
  } else if (extension == ".json") {
    stream = ReadOfflineProcessorJson(path);
    is_import = true;
  }
  if (!stream.ok()) return stream.status();
  if (is_import) {
    StatusOr<bool> applied = ApplySidecarIfPresent(path, &stream->info);
    if (!applied.ok()) return applied.status();
    if (*applied) spdlog::info("{}: device metadata from {}", path.string(), DeviceSidecarPathFor(path).string());
  }
  if (stream->info.serial.empty()) stream->info.serial = path.stem().string();
  if (stream->info.source.empty()) stream->info.source = path.string();
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&*stream, SanitizeOptions{.strict = options.strict});
  if (!report.ok()) return report.status().WithPrefix(path.string());
  for (const std::string& warning : report->warnings) {
    spdlog::warn("{}: {}", path.string(), warning);
    stream->info.notes.push_back("warning: " + warning);
  }
  return stream;
}

void OrderSessionStreams(std::vector<DeviceStream>* streams) {
  std::stable_partition(streams->begin(), streams->end(),
                        [](const DeviceStream& s) { return s.info.role == DeviceRole::kMaster; });
  for (std::size_t d = 0; d < streams->size(); ++d) {
    for (BodyFrame& frame : (*streams)[d].frames) frame.device_index = static_cast<int>(d);
  }
}

StatusOr<std::vector<DeviceStream>> LoadDeviceStreams(const std::vector<std::filesystem::path>& paths,
                                                      const StreamLoadOptions& options) {
  if (paths.empty()) return InvalidArgumentError("no body streams given");
  std::vector<DeviceStream> streams;
  std::set<std::string> serials;
  int masters = 0;
  for (const std::filesystem::path& path : paths) {
    KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, LoadDeviceStream(path, options));
    if (!serials.insert(stream.info.serial).second) {
      return InvalidArgumentError(path.string() + ": device serial '" + stream.info.serial +
                                  "' appears in two streams; give each device once");
    }
    masters += stream.info.role == DeviceRole::kMaster ? 1 : 0;
    spdlog::info("{}: device {} ({}), {} frames", path.string(), stream.info.serial,
                 DeviceRoleName(stream.info.role), stream.frames.size());
    streams.push_back(std::move(stream));
  }
  if (masters > 1) return InvalidArgumentError("more than one stream is MASTER; a rig has exactly one master");
  OrderSessionStreams(&streams);
  return streams;
}

std::string_view ClockModeName(ClockMode mode) {
  switch (mode) {
    case ClockMode::kDevice: return "device";
    case ClockMode::kAuto: return "auto";
    case ClockMode::kMotion: return "motion";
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

StatusOr<SessionSync> SynchronizeSession(const std::vector<DeviceStream>& streams, const SessionSyncOptions& options) {
  options.Check();
  SessionSync out;
  out.clock.method = "device";
  SyncOptions sync = options.sync;
  const int num_devices = static_cast<int>(streams.size());

  auto use_motion = [&]() {
    const MotionOffsetSummary motion = EstimateMotionClockOffsets(streams, options.motion);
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
    if (!use_motion()) spdlog::warn("motion-based clock offsets are not confident for every device (see sync report)");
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
      const bool confident = use_motion();
      out.clock.lines.insert(out.clock.lines.begin(), constant_lines.begin(), constant_lines.end());
      // Devices whose timestamps already line up (or carry a plausible constant offset) keep that;
      // only the others take the motion estimate.
      for (std::size_t d = 0; d < summary.devices.size() && d < sync.clock_offset_us.size(); ++d) {
        const DeviceConstantOffset& device = summary.devices[d];
        if (device.outcome == ConstantOffsetOutcome::kReference || device.outcome == ConstantOffsetOutcome::kAligned) {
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
          "the streams of devices " + serials +
          " share no synchronized frames (no timestamps within " + std::to_string(sync.match_tolerance_us) +
          " us after delays and offsets): are they from different sessions? Try --sync motion");
    }
  }
  return out;
}

void CalibrateSessionOptions::Check() const {
  sync.Check();
  joints.Check();
  THROW_CHECK_GE(holdout_every_n_sets, 0, "holdout_every_n_sets");
  THROW_CHECK_NE(holdout_every_n_sets, 1, "holding out every set leaves nothing to calibrate with");
}

StatusOr<CalibrateSessionResult> CalibrateSession(const std::vector<DeviceStream>& streams,
                                                  const CalibrateSessionOptions& options) {
  options.Check();
  if (streams.size() < 2) {
    return InvalidArgumentError("calibration needs at least two device streams (master and a subordinate), got " +
                                std::to_string(streams.size()));
  }
  CalibrateSessionResult out;
  KINMOCAP_ASSIGN_OR_RETURN(out.sync, SynchronizeSession(streams, options.sync));
  std::vector<SyncedSet> fit_sets;
  std::vector<SyncedSet> holdout_sets;
  for (std::size_t i = 0; i < out.sync.result.sets.size(); ++i) {
    const bool holdout = options.holdout_every_n_sets > 0 && i % options.holdout_every_n_sets == 0;
    (holdout ? holdout_sets : fit_sets).push_back(out.sync.result.sets[i]);
  }
  spdlog::info("calibrating {} devices from joints over {} synchronized sets ({} held out)", streams.size(),
               fit_sets.size(), holdout_sets.size());
  StatusOr<RigCalibration> rig = CalibrateFromJoints(streams, fit_sets, options.joints, &out.summary);
  if (!rig.ok()) return rig.status();
  out.rig = std::move(rig).value();
  std::vector<Rigid3d> transforms;
  for (const DeviceExtrinsics& device : out.rig.devices) transforms.push_back(device.master_depth_from_device_depth);
  if (transforms.size() == streams.size()) {
    // Cross-device residual on the held-out sets, each subordinate under its better labelling.
    QualityOptions quality;
    quality.min_confidence = Confidence::kMedium;
    quality.allow_mirror_swap = true;
    const CalibrationResidualReport residual =
        HasDepthOffsets(out.rig) ? CalibrationResidual(RemoveDepthOffsets(streams, out.rig), holdout_sets, transforms, {}, quality)
                                 : CalibrationResidual(streams, holdout_sets, transforms, {}, quality);
    for (std::size_t d = 1; d < streams.size(); ++d) {
      const ResidualStats& stats = residual.devices[d].overall;
      out.holdout.push_back({streams[d].info.serial, static_cast<int>(stats.samples), stats.rms_mm, stats.median_mm});
    }
  }
  return out;
}

TemporalFilterOptions FusedStreamFilterOptions() {
  TemporalFilterOptions options;
  options.position.min_cutoff_hz = 1.0;
  options.position.beta = 0.2;
  options.position.noise_deadband_factor = 0.3;
  return options;
}

void FuseSessionOptions::Check() const {
  sync.Check();
  fusion.Check();
  robust.Check();
  filter.Check();
}

StatusOr<std::vector<Rigid3d>> SessionTransforms(const std::vector<DeviceStream>& streams,
                                                 const RigCalibration& rig) {
  std::vector<Rigid3d> out;
  for (const DeviceStream& stream : streams) {
    const std::optional<int> index = rig.FindSerial(stream.info.serial);
    if (!index) {
      return InvalidArgumentError("device '" + stream.info.serial + "' (" + stream.info.source +
                                  ") is not in the calibration file; calibrate this rig again");
    }
    out.push_back(rig.master_color_from_master_depth * rig.devices[*index].master_depth_from_device_depth);
  }
  for (const DeviceExtrinsics& device : rig.devices) {
    const bool present = std::any_of(streams.begin(), streams.end(),
                                     [&](const DeviceStream& s) { return s.info.serial == device.serial; });
    if (!present) {
      return InvalidArgumentError("the calibration names device '" + device.serial +
                                  "', which is not among the given streams; give its stream or recalibrate");
    }
  }
  return out;
}

std::optional<CameraIntrinsics> MasterColorIntrinsics(const std::vector<DeviceStream>& streams,
                                                      const RigCalibration& rig) {
  std::optional<FactoryCalibration> factory = rig.master_factory;
  ColorResolution resolution = ColorResolution::k720p;
  if (!streams.empty()) {
    if (!factory) factory = streams[0].info.calibration;
    resolution = streams[0].info.color_resolution;
  }
  if (!factory || resolution == ColorResolution::kOff) return std::nullopt;
  return factory->ColorIntrinsics(resolution);
}

bool HasDepthOffsets(const RigCalibration& rig) {
  return std::any_of(rig.devices.begin(), rig.devices.end(),
                     [](const DeviceExtrinsics& d) { return d.depth_offset_mm != 0.0; });
}

std::vector<DeviceStream> RemoveDepthOffsets(const std::vector<DeviceStream>& streams, const RigCalibration& rig) {
  std::vector<DeviceStream> out = streams;
  for (DeviceStream& stream : out) {
    const std::optional<int> index = rig.FindSerial(stream.info.serial);
    if (!index) continue;
    const double offset_mm = rig.devices[*index].depth_offset_mm;
    if (offset_mm == 0.0) continue;
    for (BodyFrame& frame : stream.frames) {
      for (Body& body : frame.bodies) {
        for (Joint& joint : body.joints) {
          joint.position_mm = RemoveDepthOffset(joint.position_mm.cast<double>(), offset_mm).cast<float>();
        }
      }
    }
  }
  return out;
}

StatusOr<FuseSessionResult> FuseSession(const std::vector<DeviceStream>& input_streams,
                                        const RigCalibration& rig,
                                        const FuseSessionOptions& options) {
  options.Check();
  const bool offsets = HasDepthOffsets(rig);
  std::vector<DeviceStream> corrected;
  if (offsets) corrected = RemoveDepthOffsets(input_streams, rig);
  const std::vector<DeviceStream>& streams = offsets ? corrected : input_streams;
  if (streams.empty()) return InvalidArgumentError("no body streams to fuse");
  if (streams.size() > kMaxDevices) {
    return InvalidArgumentError("at most " + std::to_string(kMaxDevices) + " devices can be fused");
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<Rigid3d> transforms, SessionTransforms(streams, rig));
  FuseSessionResult out;
  KINMOCAP_ASSIGN_OR_RETURN(out.sync, SynchronizeSession(streams, options.sync));
  for (const DeviceStream& stream : streams) out.fused.device_serials.push_back(stream.info.serial);
  out.fused.frames.reserve(out.sync.result.sets.size());
  if (options.fusion.method == FusionMethod::kKinmocap) {
    std::vector<DeviceGeometry> devices;
    for (std::size_t d = 0; d < streams.size(); ++d) devices.push_back({transforms[d], streams[d].info.depth_mode});
    RobustFuser fuser(std::move(devices), options.robust);
    TemporalFilter filter(options.filter);
    for (const SyncedSet& set : out.sync.result.sets) {
      out.fused.frames.push_back(filter.Process(fuser.Fuse(FramesOfSet(set, streams), set.timestamp)));
    }
    out.robust_stats = fuser.stats();
    out.filter_summary = filter.summary();
  } else {
    for (const SyncedSet& set : out.sync.result.sets) {
      out.fused.frames.push_back(
          Fuse(FramesOfSet(set, streams), transforms, set.timestamp, options.fusion, &out.stats));
    }
  }

  std::vector<std::size_t> all_sets(out.sync.result.sets.size());
  for (std::size_t i = 0; i < all_sets.size(); ++i) all_sets[i] = i;
  const QualityReport quality = EvaluateQuality(streams, out.sync.result.sets, transforms, all_sets,
                                                &out.fused.frames, QualityOptions());
  out.quality = FormatQualityReport(quality);

  std::optional<CameraIntrinsics> intrinsics = MasterColorIntrinsics(streams, rig);
  if (!intrinsics) out.warnings.push_back("no master colour calibration: 2-D projections not written");
  if (intrinsics && options.zero_distortion) intrinsics = intrinsics->WithoutDistortion();
  for (const FusedFrame& frame : out.fused.frames) {
    for (const FusedBody& body : frame.bodies) {
      out.angles.push_back({frame.timestamp, body.person_id, ComputeJointAngles(body)});
      if (!intrinsics) continue;
      ProjectionRow row{frame.timestamp, body.person_id, {}};
      for (JointId j : AllJoints()) {
        const FusedJoint& joint = body.joint(j);
        if (joint.confidence == Confidence::kNone) continue;
        row.pixel[Index(j)] = Project(*intrinsics, joint.position_mm.cast<double>());
      }
      out.projections.push_back(row);
    }
  }
  return out;
}

}  // namespace kinmocap
