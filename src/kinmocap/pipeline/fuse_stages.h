// File: fuse_stages.h
// -----------------------------------------------------------------------------
// The fuse pipeline as a chain of named stages that take one synchronized set
// at a time — what the offline `fuse` command, the in-memory FuseSession
// (demo, suite, tests) and later the live rig all run:
//
//   sources (model/frame_source.h)
//     -> ReadTimelines      pass 1: every frame's timestamp (bodies dropped), input checks
//     -> SynchronizeSession clock offsets + synchronized sets (pipeline/session.h)
//     -> SetAssembler       pass 2: frames read forward, each device's joints corrected by the rig's
//                           DeviceJointMap (model/rig_calibration.h), per-device quality on the way
//     -> fusion             RobustFuser (+ TemporalFilter) or the paper's rule, one set at a time
//     -> angles, projections
//     -> FuseSink           files written as they come (FileFuseSink) or kept in memory
//
// Memory is bounded by the rig, the filter's window, the set index (≈ 100 bytes per synchronized set,
// 11 MB for a 1-hour 3-device take) and fixed-size samples for the quality medians — not by the
// take. Motion-based clock offsets (the only whole-take step that needs bodies) read at most the first
// kMotionWindowS seconds of every stream, and say so in the clock report when a stream is longer.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(SessionSources sources, OpenSessionSources(paths, {}));
//   FileFuseSink sink(paths_of_outputs, /*zero_distortion=*/false);
//   KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult result, FuseSources(sources.pointers(), rig, options,
//   &sink)); KINMOCAP_RETURN_IF_ERROR(sink.Close());
#pragma once

#include "kinmocap/eval/quality.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/tables.h"
#include "kinmocap/model/frame_source.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

// How much of each stream motion-based clock-offset estimation reads (seconds from its first frame).
inline constexpr double kMotionWindowS = 300.0;

// The per-device sources of a session, master first (OrderSessionStreams' rule).
struct SessionSources {
  std::vector<std::unique_ptr<BodyFrameSource>> sources;
  std::vector<std::filesystem::path> paths;  // per source, for messages (empty for in-memory ones)
  bool strict = false;

  std::vector<BodyFrameSource*> pointers() const;
};

// Opens every body stream for reading frame by frame: a .kmbs is read straight from the file
// (io/body_stream.h BodyStreamReader, checked and sanitized as it is read; impossible samples are
// reported after the first pass); a .kmsession gives every one of its devices, each read row by row from
// the session (io/session_store.h SessionReader::OpenDevice, sanitized the same way; paths
// "<session>#<serial>"); imports (.csv, .json) are loaded whole by LoadDeviceStream. The same errors as
// LoadDeviceStreams: no paths, a serial twice, two masters.
StatusOr<SessionSources> OpenSessionSources(const std::vector<std::filesystem::path>& paths,
                                            const StreamLoadOptions& options = {});

// Pass 1 of an offline session: each source read to its end, keeping only the timestamps (frames
// without bodies, device_index set); the sources are rewound. Sanitizer warnings of file sources are
// logged here (and are errors with SessionSources::strict).
StatusOr<std::vector<DeviceStream>> ReadTimelines(const SessionSources& sources);

// The first `window_s` seconds of every source with their bodies (for motion-based clock offsets);
// the sources are rewound. *truncated tells whether any stream is longer than the window.
StatusOr<std::vector<DeviceStream>> ReadMotionWindow(const std::vector<BodyFrameSource*>& sources,
                                                     double window_s,
                                                     bool* truncated);

// Synchronization from the timelines (ReadTimelines), reading the first kMotionWindowS seconds of every
// source's bodies only when a motion-based clock offset is needed (the clock report says when a stream is
// longer).
StatusOr<SessionSync> SynchronizeSources(const std::vector<DeviceStream>& timelines,
                                         const std::vector<BodyFrameSource*>& sources,
                                         const SessionSyncOptions& options);

// The frames that `sets` use, read from the session's sources (rewound after) into compact streams,
// one per source; the sets are renumbered to index them. Bounded by the sets, not the take.
StatusOr<std::vector<DeviceStream>> ReadFramesOfSets(const SessionSources& session,
                                                     std::vector<SyncedSet>* sets);

// Timelines, synchronization, then the session's synchronized sets one at a time with every device's frame
// (joints corrected by the rig's DeviceJointMap) — the first stages of FuseSources for a consumer that is
// not fusion (evaluation of each device alone).
//
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<SessionSetReader> reader,
//                             SessionSetReader::Open(sources, rig, SessionSyncOptions()));
//   const SyncedSet* set; std::vector<const BodyFrame*> frames;
//   while (true) { KINMOCAP_ASSIGN_OR_RETURN(bool more, reader->Next(&set, &frames)); if (!more) break; ... }
class SessionSetReader {
 public:
  static StatusOr<std::unique_ptr<SessionSetReader>> Open(const SessionSources& sources,
                                                          const RigCalibration& rig,
                                                          const SessionSyncOptions& options);
  ~SessionSetReader();

  const SessionSync& sync() const;
  const std::vector<DeviceJointMap>& maps() const;  // per device, session order
  // The next set and its frames (nullptr where a device is missing), valid until the next call; false
  // after the last set.
  StatusOr<bool> Next(const SyncedSet** set, std::vector<const BodyFrame*>* frames);

 private:
  struct Impl;
  explicit SessionSetReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// What consumes the fused stream: Begin once, then Add per synchronized set, in time order.
class FuseSink {
 public:
  virtual ~FuseSink() = default;
  virtual Status Begin(const std::vector<std::string>& device_serials, std::size_t frame_count) = 0;
  // One fused frame, with one angle row per body and one projection row per body (none without the
  // master's colour intrinsics).
  virtual Status Add(const FusedFrame& frame,
                     const std::vector<AngleRow>& angles,
                     const std::vector<ProjectionRow>& projections) = 0;
};

// Angles and 2-D projections of one fused frame, one row per body each (projections only with the master's
// colour intrinsics): what every fuse sink gets with the frame.
void AnglesAndProjections(const FusedFrame& frame,
                          const std::optional<CameraIntrinsics>& intrinsics,
                          std::vector<AngleRow>* angles,
                          std::vector<ProjectionRow>* projections);

// The cross-device residual of a fused take, matched as fusion matches labels: a subordinate's body that fits
// the master's better left/right-swapped (a camera seeing the person's back, or the master doing so) is
// scored swapped. What FuseSources and the live replay (pipeline/live_capture.h) score.
ResidualAccumulator FusedResidualAccumulator(int num_devices);
// The quality figures of a fused take from its accumulators: FuseSessionResult::quality (the lines) and
// quality_report (the same figures, quality.json).
void SetFusedQuality(const ResidualAccumulator& residual,
                     const std::vector<StreamQualityAccumulator>& devices,
                     const StreamQualityAccumulator& fused,
                     FuseSessionResult* out);

// Keeps everything in memory (FuseSessionResult's fused, angles, projections).
class MemoryFuseSink final : public FuseSink {
 public:
  Status Begin(const std::vector<std::string>& device_serials, std::size_t frame_count) override;
  Status Add(const FusedFrame& frame,
             const std::vector<AngleRow>& angles,
             const std::vector<ProjectionRow>& projections) override;
  FusedSession fused;
  std::vector<AngleRow> angles;
  std::vector<ProjectionRow> projections;
};

// Writes fused.jsonl, fused.csv, angles.csv and projections.csv as the frames come, each atomically
// (the files appear at Close; nothing is left behind on error). The bytes equal those of the
// whole-session writers (WriteFusedStream, WriteFusedCsv, AnglesToCsv, ProjectionsToCsv).
class FileFuseSink final : public FuseSink {
 public:
  struct Paths {
    std::filesystem::path fused_jsonl, fused_csv, angles_csv, projections_csv;
  };
  FileFuseSink(Paths paths, bool zero_distortion);
  ~FileFuseSink() override;
  Status Begin(const std::vector<std::string>& device_serials, std::size_t frame_count) override;
  Status Add(const FusedFrame& frame,
             const std::vector<AngleRow>& angles,
             const std::vector<ProjectionRow>& projections) override;
  Status Close();  // after the last Add

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Timeline, synchronization, then fusion set by set into `sink`. The result holds everything but the
// fused frames, angles and projections (those went to the sink): sync, stats, quality, warnings.
StatusOr<FuseSessionResult> FuseSources(const SessionSources& sources,
                                        const RigCalibration& rig,
                                        const FuseSessionOptions& options,
                                        FuseSink* sink);

// The most synchronized sets joint calibration uses: 10 minutes at 30 fps (a calibration walk takes
// one or two). A longer take is subsampled uniformly (every k-th set) and the summary says how many
// were used.
inline constexpr std::size_t kMaxCalibrationSets = 18'000;

// The subsampling of calibration sets, shared by one take (CalibrateSources), several takes and the
// calibration check (pipeline/calibration_takes.h): the stride that keeps `total` sets (over all takes)
// within kMaxCalibrationSets (1 when they fit), every stride-th set of `sets` (from the first), and the
// summary line "used N of M synchronized sets (every k-th)".
std::size_t CalibrationSetStride(std::size_t total);
std::vector<SyncedSet> EveryNthSet(const std::vector<SyncedSet>& sets, std::size_t stride);
std::string SubsampledSetsLine(std::size_t used, std::size_t total, std::size_t stride);

// Pass 1 and synchronization of a take: ReadTimelines, then SynchronizeSources (the first stages of
// CalibrateSources and of the checks of a rig).
StatusOr<SessionSync> ReadAndSynchronize(const SessionSources& sources, const SessionSyncOptions& options);

// CalibrateSession for a take of any length with bounded memory: timelines, synchronization, then only
// the frames of the sets used are read (at most kMaxCalibrationSets). The same result as CalibrateSession
// of the loaded streams when the take has no more sets than that. *note (when not null) gets the line
// "used N of M synchronized sets (every k-th)" when the take was subsampled, else is cleared.
StatusOr<CalibrateSessionResult> CalibrateSources(const SessionSources& sources,
                                                  const CalibrateSessionOptions& options,
                                                  std::string* note = nullptr);

}  // namespace kinmocap
