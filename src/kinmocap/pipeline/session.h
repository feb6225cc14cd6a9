// File: session.h
// -----------------------------------------------------------------------------
// The pipeline wiring shared by every command: load per-device body streams
// from any supported source, synchronize them (with clock-offset detection),
// calibrate from joints, fuse, compute angles and 2-D projections. Pure
// in-memory stages; only LoadDeviceStream(s) touches files (through io/).
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::vector<DeviceStream> streams, LoadDeviceStreams(paths));
//   KINMOCAP_ASSIGN_OR_RETURN(CalibrateSessionResult calibration, CalibrateSession(streams, {}));
//   KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult fused, FuseSession(streams, calibration.rig, {}));
#pragma once

#include "kinmocap/calib/joint_calibration.h"
#include "kinmocap/calib/world_frame.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/eval/quality.h"
#include "kinmocap/filter/temporal_filter.h"
#include "kinmocap/fusion/paper_fusion.h"
#include "kinmocap/fusion/robust_fusion.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/tables.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/sync/clock_offset.h"
#include "kinmocap/sync/synchronizer.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct StreamLoadOptions {
  // true: an impossible sample (camera/stream_sanitizer.h: a joint beyond ±100 m or non-finite, a
  // zero orientation, a duplicate body id, a timestamp going backwards) is an error naming the file;
  // false: it is dropped, counted and warned about.
  bool strict = false;

  void Check() const {}  // every value is valid
};

// What a body-stream path holds, by its extension (case-insensitive): .kmbs, .csv, .json, .kmsession (a
// session file, io/session_store.h: every device of a live capture).
enum class StreamFileKind { kBodyStream, kK4abtCsv, kOfflineProcessorJson, kSession, kUnknown };
StreamFileKind StreamFileKindOf(const std::filesystem::path& path);

// The serial of an import whose file has none: the parent folder's name for the fixed file names of the
// k4abt extractors (positions_3d.csv, azure_positions.csv: one folder per device, device0/positions_3d.csv),
// else the file stem. LoadDeviceStream uses it and notes it in the stream's notes.
std::string DefaultSerial(const std::filesystem::path& path);

// The rules of a session's devices, one per path, as given: at least one, each serial once, at most one
// MASTER. Returns the session order: the master first, the others in their order. Errors name the paths.
StatusOr<std::vector<std::size_t>> SessionDeviceOrder(const std::vector<std::filesystem::path>& paths,
                                                      const std::vector<const DeviceInfo*>& devices);

// Reads one device's body stream: .kmbs (kinmocap body stream), .csv (k4abt semicolon CSV with its
// sibling orientations file), .json (Azure Kinect Samples offline_processor); a .kmsession only when it
// holds one device (else kInvalidArgument: LoadDeviceStreams takes all of them). Metadata for imports
// comes from a sidecar `<file>.device.json` when present. An empty serial becomes DefaultSerial(path).
// Then SanitizeDeviceStream (camera/stream_sanitizer.h) drops impossible samples: each kind of drop
// is one spdlog::warn "<path>: <line>" and is kept in the stream's notes as "warning: <line>"
// (printed by `import` and `info`, and written into a .kmbs made from the stream); with
// options.strict it is a kInvalidArgument error "<path>: impossible samples (strict): <lines>".
StatusOr<DeviceStream> LoadDeviceStream(const std::filesystem::path& path,
                                        const StreamLoadOptions& options = {});
// Every device of a session file (.kmsession, io/session_store.h) in session order (master first), each
// sanitized as LoadDeviceStream does; each stream's source is "<path>#<serial>" and its frames'
// device_index its index in the session.
StatusOr<std::vector<DeviceStream>> LoadSessionStreams(const std::filesystem::path& path,
                                                       const StreamLoadOptions& options = {});
// Loads every stream and orders them by SessionDeviceOrder; device_index of every frame is set to the
// session order. A .kmsession path expands into all its devices (LoadSessionStreams), named
// "<path>#<serial>" in messages.
StatusOr<std::vector<DeviceStream>> LoadDeviceStreams(const std::vector<std::filesystem::path>& paths,
                                                      const StreamLoadOptions& options = {});
// Puts the MASTER first (stable) and renumbers BodyFrame::device_index.
void OrderSessionStreams(std::vector<DeviceStream>* streams);

enum class ClockMode {
  kDevice,  // trust device timestamps and the configured delays (hardware-synced rig)
  kAuto,    // also detect a constant sub-frame offset (imports without delay metadata); if clocks do
            // not overlap, fall back to motion-based offsets
  kMotion,  // estimate every subordinate's clock offset from the motion itself
};
std::string_view ClockModeName(ClockMode mode);
std::optional<ClockMode> ClockModeFromName(std::string_view name);

struct SessionSyncOptions {
  SyncOptions sync;  // tolerance (µs) etc.
  ClockMode clock = ClockMode::kAuto;
  MotionOffsetOptions motion;  // used by kMotion and the kAuto fallback

  void Check() const;
};

struct SessionSync {
  SyncResult result;
  ClockAlignmentReport clock;
};

// Synchronizes the session; FailedPrecondition when several devices share no synchronized set
// (streams from different sessions), naming the devices.
StatusOr<SessionSync> SynchronizeSession(const std::vector<DeviceStream>& streams,
                                         const SessionSyncOptions& options);
// The same from timelines (streams whose frames may have no bodies: only timestamps are needed), with
// the bodies for motion-based clock offsets read on demand (at most once, only when a motion estimate
// is needed; pipeline/fuse_stages.h ReadMotionWindow).
using MotionStreamsFn = std::function<StatusOr<std::vector<DeviceStream>>()>;
StatusOr<SessionSync> SynchronizeSession(const std::vector<DeviceStream>& timelines,
                                         const SessionSyncOptions& options,
                                         const MotionStreamsFn& read_motion_streams);

struct CalibrateSessionOptions {
  SessionSyncOptions sync;
  JointCalibrationOptions joints;
  // Every n-th synchronized set is held out of the fit and used to report the cross-device residual
  // on frames not used to estimate it; 0 = no hold-out. >= 0.
  int holdout_every_n_sets = 5;
  // After the rig fit, the world frame (calib/world_frame.h) from every device's foot joints in the
  // master colour frame (pipeline/world_frame_estimation.h); nullopt = not estimated. Its failure is not
  // the calibration's: CalibrateSessionResult::world_frame_error says why and rig.world stays empty.
  std::optional<WorldFrameOptions> world_frame;
  // "Up" measured by the master's accelerometer (pipeline/world_frame_estimation.h ReadRecordingGravity:
  // RecordingGravity::up_in_master_depth, unit), in the master depth frame; with world_frame, the floor's
  // normal is then gravity and only the floor's height is fitted. nullopt: up from the floor.
  std::optional<Eigen::Vector3d> gravity_up_in_master_depth;

  void Check() const;
};

struct HoldoutResidual {
  std::string serial;
  int pairs = 0;  // MEDIUM-on-both joint pairs on held-out sets
  double rms_mm = 0.0;
  double median_mm = 0.0;
};

struct CalibrateSessionResult {
  RigCalibration rig;
  JointCalibrationSummary summary;
  SessionSync sync;
  std::vector<HoldoutResidual> holdout;  // per subordinate
  // With options.world_frame: the estimate (also in rig.world) or why there is none.
  std::optional<WorldFrameResult> world_frame;
  std::string world_frame_error;
};

StatusOr<CalibrateSessionResult> CalibrateSession(const std::vector<DeviceStream>& streams,
                                                  const CalibrateSessionOptions& options);
// The same after synchronization (options.sync unused): `sync`'s sets index into `streams`.
StatusOr<CalibrateSessionResult> CalibrateSynchronized(const std::vector<DeviceStream>& streams,
                                                       SessionSync sync,
                                                       const CalibrateSessionOptions& options);

// The temporal filter's settings for fused streams, offline (FuseSessionOptions::causal_filter false: the
// filter runs forward and backward, filter/two_sided_filter.h): TemporalFilterOptions with the position One
// Euro filter at min_cutoff 1.0 Hz, beta 0.3 Hz per mm/s, d_cutoff 2.0 Hz, noise dead band factor 0.3 and
// no lag compensation (the two passes' lags cancel). The filter module's own defaults (0.15 Hz, 0.05) were
// tuned on a lone noisy joint and smooth the already averaged fused joints so hard that slow motion lags.
// On the bench-accuracy suite, with fusion holding bone lengths and the depth offsets by evidence: costs
// 0.09 mm on exact input (goal <= 1), lowers jitter at rest 4.2x (goal 3x), and on fast squats is below the
// unfiltered fusion by 0.04-0.05 mm (independent error model; 0.1 with the systematic one). d_cutoff 1.5 Hz
// (jitter 5.4x) was 0.04-0.08 mm above the unfiltered fusion there once the calibration improved. Grid in
// docs/results.md.
TemporalFilterOptions FusedStreamFilterOptions();
// The same for a live (causal) stream, FuseSessionOptions::causal_filter true: d_cutoff 1 Hz and lag
// compensation on (OneEuroOptions::compensate_lag), which brings its cost on exact input to 0.18 mm.
TemporalFilterOptions LiveFusedStreamFilterOptions();

struct FuseSessionOptions {
  SessionSyncOptions sync;
  // fusion.method: kPaper (the paper's rule, one person, no filter) or kKinmocap (robust, then the
  // temporal filter below).
  FusionOptions fusion;
  RobustFusionOptions robust;                                 // kKinmocap only
  TemporalFilterOptions filter = FusedStreamFilterOptions();  // kKinmocap only (enabled = false: unfiltered)
  // false (offline): `filter` run forward and backward and averaged (filter/two_sided_filter.h: no lag;
  // each set's output is final 120 sets later); true: `filter` run causally alone, as a live stream must
  // be (then use LiveFusedStreamFilterOptions()).
  bool causal_filter = false;
  bool zero_distortion = false;  // projections with the paper's s = 1 instead of the factory model

  void Check() const;
};

struct FuseSessionResult {
  SessionSync sync;
  FusedSession fused;
  FusionStats stats;                       // kPaper
  RobustFusionStats robust_stats;          // kKinmocap
  TemporalFilterSummary filter_summary;    // kKinmocap
  std::vector<AngleRow> angles;            // one row per fused body
  std::vector<ProjectionRow> projections;  // one row per fused body (empty without master intrinsics)
  std::vector<std::string> warnings;
  // Quality without ground truth (eval/quality.h) over every set: cross-device residual, bone-length
  // variation, fraction of MEDIUM joints and jitter, per device and fused; one line each.
  std::vector<std::string> quality;
  QualityReport quality_report;  // the same figures (quality.json)
};

// A session's streams as the rig places them: every device's joints corrected by its DeviceJointMap
// (model/rig_calibration.h: depth offset removed) and each device's master_color_from_device_depth. What
// evaluation, the suite and the calibration's hold-out compare; fusion applies the same maps frame by
// frame. InvalidArgument when a stream has no entry in the calibration or the calibration names a
// device that is not in the session.
struct RigStreams {
  std::vector<DeviceStream> streams;                    // corrected copies, session order
  std::vector<Rigid3d> master_color_from_device_depth;  // per stream
};
StatusOr<RigStreams> ApplyRig(const std::vector<DeviceStream>& streams, const RigCalibration& rig);

// Synchronizes, fuses (each device through its DeviceJointMap), filters, computes angles and projections:
// the chain of pipeline/fuse_stages.h over streams in memory.
StatusOr<FuseSessionResult> FuseSession(const std::vector<DeviceStream>& streams,
                                        const RigCalibration& rig,
                                        const FuseSessionOptions& options);

// Master colour intrinsics of the session (master's factory calibration and colour resolution), if known.
std::optional<CameraIntrinsics> MasterColorIntrinsics(const std::vector<DeviceStream>& streams,
                                                      const RigCalibration& rig);
// The same from the master's metadata (nullptr: none known).
std::optional<CameraIntrinsics> MasterColorIntrinsics(const DeviceInfo* master, const RigCalibration& rig);

}  // namespace kinmocap
