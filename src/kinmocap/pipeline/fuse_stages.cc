#include "kinmocap/pipeline/fuse_stages.h"

#include "kinmocap/camera/projection.h"
#include "kinmocap/camera/stream_sanitizer.h"
#include "kinmocap/eval/quality.h"
#include "kinmocap/filter/two_sided_filter.h"
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/session_store.h"
#include "kinmocap/kinematics/joint_angles.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

// A .kmbs (or one device of a .kmsession) read frame by frame with the sanitizer's rules applied as it
// goes (camera/stream_sanitizer.h FrameSanitizer; the .kmbs reader guarantees non-decreasing timestamps, so
// the frames kept equal SanitizeDeviceStream's).
class SanitizedFileSource final : public BodyFrameSource {
 public:
  SanitizedFileSource(std::unique_ptr<BodyFrameSource> reader, const std::filesystem::path& path)
      : reader_(std::move(reader)), info_(reader_->info()) {
    if (info_.source.empty()) info_.source = path.string();
  }
  const DeviceInfo& info() const override { return info_; }
  StatusOr<bool> Next(BodyFrame* frame) override {
    while (true) {
      KINMOCAP_ASSIGN_OR_RETURN(const bool more, reader_->Next(frame));
      if (!more) return false;
      if (sanitizer_.Process(frame)) return true;
    }
  }
  Status Rewind() override {
    sanitizer_.Restart();
    return reader_->Rewind();
  }
  std::optional<std::size_t> SizeHint() const override { return reader_->SizeHint(); }
  SanitizeReport report() const { return sanitizer_.Report(); }

 private:
  std::unique_ptr<BodyFrameSource> reader_;
  DeviceInfo info_;
  FrameSanitizer sanitizer_;
};

// Opens one stream: a .kmbs as a file source, anything else through LoadDeviceStream.
StatusOr<std::unique_ptr<BodyFrameSource>> OpenSource(const std::filesystem::path& path,
                                                      const StreamLoadOptions& options) {
  if (StreamFileKindOf(path) != StreamFileKind::kBodyStream) {
    KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, LoadDeviceStream(path, options));
    return std::unique_ptr<BodyFrameSource>(std::make_unique<DeviceStreamSource>(std::move(stream)));
  }
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<BodyStreamReader> reader, BodyStreamReader::Open(path));
  return std::unique_ptr<BodyFrameSource>(std::make_unique<SanitizedFileSource>(std::move(reader), path));
}

// Opens one path's streams: a .kmbs as a file source, every device of a .kmsession as a source each
// (named "<path>#<serial>" in *names), anything else through LoadDeviceStream.
StatusOr<std::vector<std::unique_ptr<BodyFrameSource>>> OpenSources(
    const std::filesystem::path& path,
    const StreamLoadOptions& options,
    std::vector<std::filesystem::path>* names) {
  std::vector<std::unique_ptr<BodyFrameSource>> sources;
  if (StreamFileKindOf(path) == StreamFileKind::kSession) {
    KINMOCAP_ASSIGN_OR_RETURN(const std::unique_ptr<SessionReader> session, SessionReader::Open(path));
    for (int d = 0; d < static_cast<int>(session->devices().size()); ++d) {
      KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<BodyFrameSource> device, session->OpenDevice(d));
      names->push_back(device->info().source);
      sources.push_back(std::make_unique<SanitizedFileSource>(std::move(device), path));
    }
    return sources;
  }
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<BodyFrameSource> source, OpenSource(path, options));
  names->push_back(path);
  sources.push_back(std::move(source));
  return sources;
}

}  // namespace

std::vector<BodyFrameSource*> SessionSources::pointers() const {
  std::vector<BodyFrameSource*> out;
  for (const auto& source : sources) out.push_back(source.get());
  return out;
}

StatusOr<SessionSources> OpenSessionSources(const std::vector<std::filesystem::path>& paths,
                                            const StreamLoadOptions& options) {
  options.Check();
  if (paths.empty()) return InvalidArgumentError("no body streams given");
  std::vector<std::unique_ptr<BodyFrameSource>> opened;
  std::vector<std::filesystem::path> names;
  for (const std::filesystem::path& path : paths) {
    KINMOCAP_ASSIGN_OR_RETURN(std::vector<std::unique_ptr<BodyFrameSource>> sources,
                              OpenSources(path, options, &names));
    for (auto& source : sources) opened.push_back(std::move(source));
  }
  std::vector<const DeviceInfo*> devices;
  for (const auto& source : opened) devices.push_back(&source->info());
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<std::size_t> order, SessionDeviceOrder(names, devices));
  SessionSources ordered;
  ordered.strict = options.strict;
  for (const std::size_t i : order) {
    ordered.sources.push_back(std::move(opened[i]));
    ordered.paths.push_back(names[i]);
  }
  return ordered;
}

StatusOr<std::vector<DeviceStream>> ReadTimelines(const SessionSources& sources) {
  std::vector<DeviceStream> timelines;
  BodyFrame frame;
  for (std::size_t d = 0; d < sources.sources.size(); ++d) {
    BodyFrameSource& source = *sources.sources[d];
    DeviceStream& timeline = timelines.emplace_back();
    timeline.info = source.info();
    if (const std::optional<std::size_t> size = source.SizeHint()) timeline.frames.reserve(*size);
    while (true) {
      KINMOCAP_ASSIGN_OR_RETURN(const bool more, source.Next(&frame));
      if (!more) break;
      BodyFrame& kept = timeline.frames.emplace_back();
      kept.device_index = static_cast<int>(d);
      kept.device_timestamp = frame.device_timestamp;
    }
    timeline.frames.shrink_to_fit();
    const std::string path = d < sources.paths.size() ? sources.paths[d].string() : timeline.info.source;
    if (const auto* file = dynamic_cast<const SanitizedFileSource*>(&source)) {
      const SanitizeReport report = file->report();
      if (sources.strict && report.total_dropped() > 0) return StrictSanitizeError(report).WithPrefix(path);
      for (const std::string& warning : report.warnings) spdlog::warn("{}: {}", path, warning);
    }
    spdlog::info("{}: device {} ({}), {} frames",
                 path,
                 timeline.info.serial,
                 DeviceRoleName(timeline.info.role),
                 timeline.frames.size());
    KINMOCAP_RETURN_IF_ERROR(source.Rewind());
  }
  return timelines;
}

StatusOr<std::vector<DeviceStream>> ReadMotionWindow(const std::vector<BodyFrameSource*>& sources,
                                                     double window_s,
                                                     bool* truncated) {
  *truncated = false;
  std::vector<DeviceStream> streams;
  const auto window_us = static_cast<std::int64_t>(window_s * 1e6);
  for (std::size_t d = 0; d < sources.size(); ++d) {
    DeviceStream& stream = streams.emplace_back();
    stream.info = sources[d]->info();
    BodyFrame frame;
    while (true) {
      KINMOCAP_ASSIGN_OR_RETURN(const bool more, sources[d]->Next(&frame));
      if (!more) break;
      if (!stream.frames.empty() &&
          frame.device_timestamp.count() - stream.frames.front().device_timestamp.count() > window_us) {
        *truncated = true;
        break;
      }
      frame.device_index = static_cast<int>(d);
      stream.frames.push_back(frame);
    }
    KINMOCAP_RETURN_IF_ERROR(sources[d]->Rewind());
  }
  return streams;
}

Status MemoryFuseSink::Begin(const std::vector<std::string>& device_serials, std::size_t frame_count) {
  fused.device_serials = device_serials;
  fused.frames.reserve(frame_count);
  return Status::Ok();
}

Status MemoryFuseSink::Add(const FusedFrame& frame,
                           const std::vector<AngleRow>& frame_angles,
                           const std::vector<ProjectionRow>& frame_projections) {
  fused.frames.push_back(frame);
  angles.insert(angles.end(), frame_angles.begin(), frame_angles.end());
  projections.insert(projections.end(), frame_projections.begin(), frame_projections.end());
  return Status::Ok();
}

struct FileFuseSink::Impl {
  Paths paths;
  bool zero_distortion = false;
  FusedFileWriter jsonl, csv;
  std::optional<BufferedFileWriter> angles, projections;
};

FileFuseSink::FileFuseSink(Paths paths, bool zero_distortion) : impl_(std::make_unique<Impl>()) {
  impl_->paths = std::move(paths);
  impl_->zero_distortion = zero_distortion;
}
FileFuseSink::~FileFuseSink() = default;

Status FileFuseSink::Begin(const std::vector<std::string>& device_serials, std::size_t frame_count) {
  Impl& s = *impl_;
  KINMOCAP_ASSIGN_OR_RETURN(
      s.jsonl,
      FusedFileWriter::Open(
          s.paths.fused_jsonl, FusedFileWriter::Kind::kJsonLines, device_serials, frame_count));
  KINMOCAP_ASSIGN_OR_RETURN(
      s.csv,
      FusedFileWriter::Open(s.paths.fused_csv, FusedFileWriter::Kind::kCsv, device_serials, frame_count));
  KINMOCAP_ASSIGN_OR_RETURN(BufferedFileWriter angles, BufferedFileWriter::Open(s.paths.angles_csv));
  KINMOCAP_ASSIGN_OR_RETURN(BufferedFileWriter projections,
                            BufferedFileWriter::Open(s.paths.projections_csv));
  s.angles.emplace(std::move(angles));
  s.projections.emplace(std::move(projections));
  *s.angles->text() = AnglesCsvHeader();
  *s.projections->text() = ProjectionsCsvHeader(s.zero_distortion);
  return Status::Ok();
}

Status FileFuseSink::Add(const FusedFrame& frame,
                         const std::vector<AngleRow>& angles,
                         const std::vector<ProjectionRow>& projections) {
  Impl& s = *impl_;
  KINMOCAP_RETURN_IF_ERROR(s.jsonl.Add(frame));
  KINMOCAP_RETURN_IF_ERROR(s.csv.Add(frame));
  for (const AngleRow& row : angles) AppendAngleRow(row, s.angles->text());
  for (const ProjectionRow& row : projections) AppendProjectionRow(row, s.projections->text());
  KINMOCAP_RETURN_IF_ERROR(s.angles->Flush());
  return s.projections->Flush();
}

Status FileFuseSink::Close() {
  Impl& s = *impl_;
  THROW_CHECK(s.angles.has_value(), "FileFuseSink::Close before Begin");
  KINMOCAP_RETURN_IF_ERROR(s.jsonl.Close());
  KINMOCAP_RETURN_IF_ERROR(s.csv.Close());
  KINMOCAP_RETURN_IF_ERROR(s.angles->Commit());
  return s.projections->Commit();
}

namespace {

// Pass 2's reader: each device's frames read forward once; frame i of device d on request. Every frame
// read is corrected by the device's joint map and handed to that device's quality accumulator, whether
// or not a set uses it (quality covers whole streams).
class SetAssembler {
 public:
  // `quality` (per device) may be null.
  SetAssembler(std::vector<BodyFrameSource*> sources,
               const std::vector<DeviceJointMap>* maps,
               std::vector<StreamQualityAccumulator>* quality)
      : sources_(std::move(sources)), maps_(maps), quality_(quality), cursors_(sources_.size()) {}

  // The frames of one set (nullptr where a device is missing), valid until the next call.
  StatusOr<std::vector<const BodyFrame*>> FramesOf(const SyncedSet& set) {
    std::vector<const BodyFrame*> frames(sources_.size(), nullptr);
    for (std::size_t d = 0; d < sources_.size(); ++d) {
      if (!set.frame_index[d]) continue;
      KINMOCAP_RETURN_IF_ERROR(AdvanceTo(d, *set.frame_index[d] + 1));
      frames[d] = &cursors_[d].frame;
    }
    return frames;
  }

  // Reads what no set used, to the end of every stream.
  Status Drain() {
    for (std::size_t d = 0; d < sources_.size(); ++d) {
      KINMOCAP_RETURN_IF_ERROR(AdvanceTo(d, std::numeric_limits<std::size_t>::max()));
    }
    return Status::Ok();
  }

 private:
  struct Cursor {
    BodyFrame frame;
    std::size_t frames_read = 0;
    bool ended = false;
  };

  // Reads device d until `count` frames have been read (or the stream ends).
  Status AdvanceTo(std::size_t d, std::size_t count) {
    Cursor& cursor = cursors_[d];
    if (count != std::numeric_limits<std::size_t>::max() && count < cursor.frames_read) {
      return InternalError("synchronized sets ask for frame " + std::to_string(count - 1) + " of device " +
                           std::to_string(d) + " after frame " + std::to_string(cursor.frames_read - 1));
    }
    while (!cursor.ended && cursor.frames_read < count) {
      KINMOCAP_ASSIGN_OR_RETURN(const bool more, sources_[d]->Next(&cursor.frame));
      if (!more) {
        cursor.ended = true;
        break;
      }
      cursor.frame.device_index = static_cast<int>(d);
      (*maps_)[d].CorrectFrame(&cursor.frame);
      if (quality_ != nullptr) (*quality_)[d].Add(cursor.frame);
      ++cursor.frames_read;
    }
    if (count != std::numeric_limits<std::size_t>::max() && cursor.frames_read < count) {
      return InternalError("device " + std::to_string(d) + " has fewer frames in the second pass (" +
                           std::to_string(cursor.frames_read) + ") than its timeline");
    }
    return Status::Ok();
  }

  std::vector<BodyFrameSource*> sources_;
  const std::vector<DeviceJointMap>* maps_;
  std::vector<StreamQualityAccumulator>* quality_;
  std::vector<Cursor> cursors_;
};

}  // namespace

void AnglesAndProjections(const FusedFrame& frame,
                          const std::optional<CameraIntrinsics>& intrinsics,
                          std::vector<AngleRow>* angles,
                          std::vector<ProjectionRow>* projections) {
  angles->clear();
  projections->clear();
  for (const FusedBody& body : frame.bodies) {
    angles->push_back(
        {frame.timestamp, body.person_id, ComputeJointAngles(body), ComputeClinicalAnglesOf(body)});
    if (!intrinsics) continue;
    ProjectionRow row{frame.timestamp, body.person_id, {}};
    for (JointId j : AllJoints()) {
      const FusedJoint& joint = body.joint(j);
      if (joint.confidence == Confidence::kNone) continue;
      row.pixel[Index(j)] = Project(*intrinsics, joint.position_mm.cast<double>());
    }
    projections->push_back(row);
  }
}

// Synchronization from the timelines, reading the motion window only if an estimate needs it.
StatusOr<SessionSync> SynchronizeSources(const std::vector<DeviceStream>& timelines,
                                         const std::vector<BodyFrameSource*>& sources,
                                         const SessionSyncOptions& options) {
  bool truncated = false;
  const MotionStreamsFn motion = [&]() { return ReadMotionWindow(sources, kMotionWindowS, &truncated); };
  KINMOCAP_ASSIGN_OR_RETURN(SessionSync sync, SynchronizeSession(timelines, options, motion));
  if (truncated) {
    sync.clock.lines.push_back("motion-based offsets estimated from the first " +
                               std::to_string(static_cast<int>(kMotionWindowS)) + " s of each stream");
  }
  return sync;
}

struct SessionSetReader::Impl {
  std::vector<DeviceJointMap> maps;
  SessionSync sync;
  std::unique_ptr<SetAssembler> assembler;
  std::size_t next = 0;
};

SessionSetReader::SessionSetReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SessionSetReader::~SessionSetReader() = default;
const SessionSync& SessionSetReader::sync() const { return impl_->sync; }
const std::vector<DeviceJointMap>& SessionSetReader::maps() const { return impl_->maps; }

StatusOr<std::unique_ptr<SessionSetReader>> SessionSetReader::Open(const SessionSources& session,
                                                                   const RigCalibration& rig,
                                                                   const SessionSyncOptions& options) {
  options.Check();
  const std::vector<BodyFrameSource*> sources = session.pointers();
  if (sources.empty()) return InvalidArgumentError("no body streams given");
  std::vector<const DeviceInfo*> infos;
  for (BodyFrameSource* source : sources) infos.push_back(&source->info());
  auto impl = std::make_unique<Impl>();
  KINMOCAP_ASSIGN_OR_RETURN(impl->maps, DeviceJointMaps(rig, infos));
  {
    KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceStream> timelines, ReadTimelines(session));
    KINMOCAP_ASSIGN_OR_RETURN(impl->sync, SynchronizeSources(timelines, sources, options));
  }
  impl->assembler = std::make_unique<SetAssembler>(sources, &impl->maps, nullptr);
  return std::unique_ptr<SessionSetReader>(new SessionSetReader(std::move(impl)));
}

StatusOr<bool> SessionSetReader::Next(const SyncedSet** set, std::vector<const BodyFrame*>* frames) {
  Impl& s = *impl_;
  const std::vector<SyncedSet>& sets = s.sync.result.sets;
  if (s.next >= sets.size()) {
    KINMOCAP_RETURN_IF_ERROR(s.assembler->Drain());  // the sources' own checks run to their end
    return false;
  }
  *set = &sets[s.next++];
  KINMOCAP_ASSIGN_OR_RETURN(*frames, s.assembler->FramesOf(**set));
  return true;
}

StatusOr<FuseSessionResult> FuseSources(const SessionSources& session,
                                        const RigCalibration& rig,
                                        const FuseSessionOptions& options,
                                        FuseSink* sink) {
  options.Check();
  THROW_CHECK(sink != nullptr, "FuseSources needs a sink");
  const std::vector<BodyFrameSource*> sources = session.pointers();
  if (sources.empty()) return InvalidArgumentError("no body streams to fuse");
  if (sources.size() > static_cast<std::size_t>(kMaxDevices)) {
    return InvalidArgumentError("at most " + std::to_string(kMaxDevices) + " devices can be fused");
  }
  std::vector<const DeviceInfo*> infos;
  for (BodyFrameSource* source : sources) infos.push_back(&source->info());
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceJointMap> maps, DeviceJointMaps(rig, infos));
  std::vector<Rigid3d> transforms;
  for (const DeviceJointMap& map : maps) transforms.push_back(map.master_color_from_device_depth());

  // Pass 1: timelines, synchronization.
  FuseSessionResult out;
  std::vector<StreamQualityAccumulator> device_quality;
  {
    KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceStream> timelines, ReadTimelines(session));
    KINMOCAP_ASSIGN_OR_RETURN(out.sync, SynchronizeSources(timelines, sources, options.sync));
    for (const DeviceStream& timeline : timelines) {
      std::vector<std::int64_t> times;
      times.reserve(timeline.frames.size());
      for (const BodyFrame& frame : timeline.frames) times.push_back(frame.device_timestamp.count());
      device_quality.emplace_back(QualityOptions(), MedianFrameSpacingUs(times));
    }
  }
  const std::vector<SyncedSet>& sets = out.sync.result.sets;
  std::vector<std::int64_t> set_times;
  set_times.reserve(sets.size());
  for (const SyncedSet& set : sets) set_times.push_back(set.timestamp.count());
  StreamQualityAccumulator fused_quality(QualityOptions(), MedianFrameSpacingUs(set_times));
  set_times = {};
  ResidualAccumulator residual = FusedResidualAccumulator(static_cast<int>(sources.size()));

  // Pass 2: set by set.
  std::vector<std::string> serials;
  for (const DeviceInfo* info : infos) serials.push_back(info->serial);
  KINMOCAP_RETURN_IF_ERROR(sink->Begin(serials, sets.size()));
  std::optional<CameraIntrinsics> intrinsics = MasterColorIntrinsics(infos[0], rig);
  if (!intrinsics) out.warnings.push_back("no master colour calibration: 2-D projections not written");
  if (intrinsics && options.zero_distortion) intrinsics = intrinsics->WithoutDistortion();
  SetAssembler assembler(sources, &maps, &device_quality);
  std::unique_ptr<RobustFuser> fuser;
  std::unique_ptr<TemporalFilter> filter;            // causal
  std::unique_ptr<TwoSidedFilter> two_sided_filter;  // offline
  if (options.fusion.method == FusionMethod::kKinmocap) {
    std::vector<DeviceGeometry> devices;
    for (std::size_t d = 0; d < sources.size(); ++d) devices.push_back({transforms[d], infos[d]->depth_mode});
    fuser = std::make_unique<RobustFuser>(std::move(devices), options.robust);
    if (options.causal_filter) {
      filter = std::make_unique<TemporalFilter>(options.filter);
    } else {
      TwoSidedFilterOptions two_sided;
      two_sided.filter = options.filter;
      two_sided_filter = std::make_unique<TwoSidedFilter>(two_sided);
    }
  }
  std::vector<AngleRow> angles;
  std::vector<ProjectionRow> projections;
  auto emit = [&](const FusedFrame& fused) -> Status {
    fused_quality.Add(fused);
    AnglesAndProjections(fused, intrinsics, &angles, &projections);
    return sink->Add(fused, angles, projections);
  };
  for (const SyncedSet& set : sets) {
    KINMOCAP_ASSIGN_OR_RETURN(const std::vector<const BodyFrame*> frames, assembler.FramesOf(set));
    residual.AddSet(frames, transforms);
    if (!fuser) {
      KINMOCAP_RETURN_IF_ERROR(emit(Fuse(frames, transforms, set.timestamp, options.fusion, &out.stats)));
    } else if (filter) {
      KINMOCAP_RETURN_IF_ERROR(emit(filter->Process(fuser->Fuse(frames, set.timestamp))));
    } else {
      for (const FusedFrame& fused : two_sided_filter->Process(fuser->Fuse(frames, set.timestamp))) {
        KINMOCAP_RETURN_IF_ERROR(emit(fused));
      }
    }
  }
  if (two_sided_filter) {
    for (const FusedFrame& fused : two_sided_filter->Flush()) KINMOCAP_RETURN_IF_ERROR(emit(fused));
  }
  KINMOCAP_RETURN_IF_ERROR(assembler.Drain());
  if (fuser) {
    out.robust_stats = fuser->stats();
    out.filter_summary = filter ? filter->summary() : two_sided_filter->summary();
  }
  for (const std::string& serial : serials) out.fused.device_serials.push_back(serial);

  SetFusedQuality(residual, device_quality, fused_quality, &out);
  return out;
}

ResidualAccumulator FusedResidualAccumulator(int num_devices) {
  QualityOptions options;
  options.allow_mirror_swap = true;
  return ResidualAccumulator(num_devices, options);
}

void SetFusedQuality(const ResidualAccumulator& residual,
                     const std::vector<StreamQualityAccumulator>& devices,
                     const StreamQualityAccumulator& fused,
                     FuseSessionResult* out) {
  QualityReport quality;
  quality.residual = residual.Result();
  for (const StreamQualityAccumulator& device : devices) quality.devices.push_back(device.Result());
  quality.fused = fused.Result();
  out->quality = FormatQualityReport(quality);
  out->quality_report = std::move(quality);
}

StatusOr<std::vector<DeviceStream>> ReadFramesOfSets(const SessionSources& session,
                                                     std::vector<SyncedSet>* sets) {
  std::vector<DeviceStream> streams;
  for (std::size_t d = 0; d < session.sources.size(); ++d) {
    BodyFrameSource& source = *session.sources[d];
    DeviceStream& stream = streams.emplace_back();
    stream.info = source.info();
    std::vector<std::size_t> wanted;
    for (const SyncedSet& set : *sets) {
      if (set.frame_index[d]) wanted.push_back(*set.frame_index[d]);
    }
    std::sort(wanted.begin(), wanted.end());
    wanted.erase(std::unique(wanted.begin(), wanted.end()), wanted.end());
    stream.frames.reserve(wanted.size());
    BodyFrame frame;
    std::size_t index = 0;
    for (const std::size_t want : wanted) {
      while (index <= want) {
        KINMOCAP_ASSIGN_OR_RETURN(const bool more, source.Next(&frame));
        if (!more)
          return InternalError("device " + std::to_string(d) + " ended before frame " + std::to_string(want));
        ++index;
      }
      frame.device_index = static_cast<int>(d);
      stream.frames.push_back(frame);
    }
    KINMOCAP_RETURN_IF_ERROR(source.Rewind());
    for (SyncedSet& set : *sets) {
      if (!set.frame_index[d]) continue;
      set.frame_index[d] = static_cast<std::size_t>(
          std::lower_bound(wanted.begin(), wanted.end(), *set.frame_index[d]) - wanted.begin());
    }
  }
  return streams;
}

std::size_t CalibrationSetStride(std::size_t total) {
  return total > kMaxCalibrationSets ? (total + kMaxCalibrationSets - 1) / kMaxCalibrationSets : 1;
}

std::vector<SyncedSet> EveryNthSet(const std::vector<SyncedSet>& sets, std::size_t stride) {
  if (stride <= 1) return sets;
  std::vector<SyncedSet> out;
  for (std::size_t i = 0; i < sets.size(); i += stride) out.push_back(sets[i]);
  return out;
}

std::string SubsampledSetsLine(std::size_t used, std::size_t total, std::size_t stride) {
  return "used " + std::to_string(used) + " of " + std::to_string(total) + " synchronized sets (every " +
         std::to_string(stride) + "th)";
}

StatusOr<SessionSync> ReadAndSynchronize(const SessionSources& sources, const SessionSyncOptions& options) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceStream> timelines, ReadTimelines(sources));
  return SynchronizeSources(timelines, sources.pointers(), options);
}

StatusOr<CalibrateSessionResult> CalibrateSources(const SessionSources& session,
                                                  const CalibrateSessionOptions& options,
                                                  std::string* note) {
  options.Check();
  if (note != nullptr) note->clear();
  if (session.sources.size() < 2) {
    return InvalidArgumentError(
        "calibration needs at least two device streams (master and a subordinate), got " +
        std::to_string(session.sources.size()));
  }
  KINMOCAP_ASSIGN_OR_RETURN(SessionSync sync, ReadAndSynchronize(session, options.sync));
  // The sets used: all of them, or every k-th of a long take.
  SessionSync used = sync;
  const std::size_t total = sync.result.sets.size();
  const std::size_t stride = CalibrationSetStride(total);
  if (stride > 1) {
    used.result.sets = EveryNthSet(sync.result.sets, stride);
    const std::string line = SubsampledSetsLine(used.result.sets.size(), total, stride);
    spdlog::info("calibrate: {}", line);
    if (note != nullptr) *note = line;
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceStream> streams,
                            ReadFramesOfSets(session, &used.result.sets));
  KINMOCAP_ASSIGN_OR_RETURN(CalibrateSessionResult result,
                            CalibrateSynchronized(streams, std::move(used), options));
  result.sync = std::move(sync);
  return result;
}

}  // namespace kinmocap
