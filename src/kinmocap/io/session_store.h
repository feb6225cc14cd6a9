// File: session_store.h
// -----------------------------------------------------------------------------
// The session file (".kmsession"): one SQLite database per live capture
// session (issue 15 §4) holding the devices (with their factory calibrations),
// every body frame of every device (device and host times), the IMU samples,
// the rig's events, the synchronized sets as the live synchronizer formed them,
// the fused output and the rig calibration in use. docs/formats.md "Session
// file (.kmsession)" has the schema and every blob layout.
//
// Writing (SessionWriter) is crash-safe: the database is in WAL mode
// (synchronous=NORMAL) while capturing; Add* only append to a pending batch in
// memory, and a writer thread commits the batch in one transaction at least
// every commit_interval_s, then checkpoints (PRAGMA wal_checkpoint(PASSIVE)) so
// the main file holds every committed batch. A process killed at any moment
// (kill -9) loses at most the batch not yet committed (< 1 s) and leaves a file
// that opens: its state reads "capturing". Finish() commits the rest, records
// the state and switches the file back to a rollback-journal database, so a
// finished session is one file with nothing beside it. A write error (full
// disk: SQLITE_FULL) stops writing; the file keeps every batch committed before.
//
// Reading (SessionReader) never modifies the file and never leaves files beside
// it: a finished session is opened with the URI "file:PATH?mode=ro&immutable=1".
// A session whose writer was killed still has its "-wal" file beside it (the
// last committed batch may be in it, and the main file may be half-way through
// a checkpoint); such a session is read from a private copy of the file and its
// WAL in a temporary folder (removed when the reader and its sources are gone),
// where SQLite's own recovery applies the WAL. Nothing beside the original is
// touched.
//
// Blobs (bodies, fused bodies, IMU samples, the per-device sequence numbers of a
// set, the factory calibration) are little-endian with floats stored bit for
// bit: what was written reads back exactly. Their decoders (the internal:: ones
// below, fuzzed by fuzz/session_blobs_fuzzer.cc) check sizes and values and
// never read out of bounds; a bad blob is an error naming the file, table, row
// and column.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<SessionWriter> writer,
//                             SessionWriter::Create("take.kmsession", header, devices));
//   writer->AddFrame(live_frame);                   // from any thread, never waits for the disk
//   KINMOCAP_RETURN_IF_ERROR(writer->Finish("complete"));
//
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<SessionReader> reader, SessionReader::Open("take.kmsession"));
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<BodyFrameSource> master, reader->OpenDevice(0));
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/model/frame_source.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/model/live_frame.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/util/status.h"

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace kinmocap {

inline constexpr int kSessionSchemaVersion = 1;  // PRAGMA user_version and meta 'schema_version'
inline constexpr char kSessionExtension[] = ".kmsession";

struct SessionHeader {
  std::string kinmocap_version;  // the writing program's version (the CLI's VersionString())
  std::string created_utc;       // ISO 8601, e.g. "2026-12-25T02:45:00Z" (CurrentUtcIso8601())
  std::string command_line;      // how the capture was started
  std::string source;            // "simulated-rig:walk", "k4a:/usr/lib/.../libk4a.so.1.4", ...
  std::string options_json;      // the capture's options, a JSON object ("{}" allowed; "" is stored as "{}")
};

// The current UTC time as ISO 8601 with seconds, "YYYY-MM-DDThh:mm:ssZ".
std::string CurrentUtcIso8601();

// One synchronized set as the live synchronizer formed it (its decision is stored so replay makes the
// same one).
struct SessionSet {
  std::int64_t set_index = 0;
  std::int64_t timestamp_us = 0;  // SyncedSet::timestamp
  std::int64_t max_residual_us = 0;
  std::vector<std::int64_t> sequence;  // per device (session order): LiveBodyFrame::sequence, -1 = none
  std::string decision;                // "complete" | "timeout" (free text, short)
  std::int64_t host_timestamp_us = 0;  // when the set was formed
};

struct SessionWriterOptions {
  // (0, 1]: pending data is committed (one transaction) at least this often, seconds.
  double commit_interval_s = 0.25;
  // 0: no limit; else the database may not grow beyond this many bytes (PRAGMA max_page_count, rounded
  // down to whole pages; at least the pages the empty session needs): emulates a full disk in tests.
  std::int64_t max_bytes = 0;

  void Check() const;  // throws std::invalid_argument
};

class SessionWriter {
 public:
  // Fails (naming the path) if the file exists: a session is never overwritten. Creates the schema,
  // header, devices (session order, index 0 = master; at most kMaxDevices, each serial once), state
  // "capturing"; the first commit is done before returning.
  static StatusOr<std::unique_ptr<SessionWriter>> Create(const std::filesystem::path& path,
                                                         const SessionHeader& header,
                                                         const std::vector<DeviceInfo>& devices,
                                                         const SessionWriterOptions& options = {});
  ~SessionWriter();  // Finish("stopped: not finished") if Finish was not called
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;

  // Thread-safe; never wait for the disk (they append to the pending batch the writer thread commits).
  // After an error or Finish they are ignored. A frame's device is frame.frame.device_index; a frame,
  // sample or event naming a device outside the session is an error when committed.
  void AddFrame(const LiveBodyFrame& frame);
  void AddImu(const LiveImuSample& sample);
  void AddEvent(const RigEvent& event);
  void AddSet(const SessionSet& set);
  void AddFused(std::int64_t set_index, const FusedFrame& frame);
  void SetRigCalibration(const RigCalibration& rig);  // the last one given is kept

  // The first write error (e.g. "take.kmsession: disk full (database or disk is full) after 1234 frames"),
  // else Ok. After an error nothing more is written and the file stays valid with everything committed
  // before.
  Status status() const;
  struct Stats {
    std::int64_t frames = 0, imu_samples = 0, events = 0, sets = 0, fused = 0, commits = 0, bytes = 0;
    double last_commit_ms = 0;  // the last batch's transaction + checkpoint, wall-clock ms
  };
  Stats stats() const;  // committed so far; bytes: the database's size (pages x page size)

  // Commits what is pending, writes the state (e.g. "complete", "stopped: device lost"), switches the
  // file back to a plain rollback-journal database (a finished session is ONE file, no -wal/-shm beside
  // it) and closes. After a write error the state is still attempted (best effort: "stopped: <error>"
  // when `state` is "complete") and the error is returned. A second call returns the first's status.
  Status Finish(std::string_view state = "complete");

  class Impl;

 private:
  explicit SessionWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

class SessionReader {
 public:
  // Read-only, never modifies the file or leaves files beside it (see the top of this file). A file that
  // is not a session, a newer schema version, or a corrupt one: one clear error naming the path.
  static StatusOr<std::unique_ptr<SessionReader>> Open(const std::filesystem::path& path);
  ~SessionReader();
  SessionReader(const SessionReader&) = delete;
  SessionReader& operator=(const SessionReader&) = delete;

  const std::filesystem::path& path() const;
  const SessionHeader& header() const;
  const std::string& state() const;  // "capturing" when the writer never finished (killed)
  const std::vector<DeviceInfo>& devices() const;
  const std::optional<RigCalibration>& rig_calibration() const;
  // true when the session was read from a private copy because its writer left a -wal file (killed).
  bool recovered() const;

  // One device's body frames in sequence order, streamed (not loaded whole) as a BodyFrameSource
  // (model/frame_source.h; Rewind supported; independent of this reader's lifetime); info() is the
  // device's DeviceInfo with source = "<path>#<serial>". Frames get device_index 0.
  StatusOr<std::unique_ptr<BodyFrameSource>> OpenDevice(int device_index) const;
  StatusOr<std::vector<LiveBodyFrame>> ReadFrames(int device_index) const;  // whole, with host times
  StatusOr<std::vector<LiveImuSample>> ReadImu(int device_index) const;
  StatusOr<std::vector<RigEvent>> ReadEvents() const;
  StatusOr<std::vector<SessionSet>> ReadSets() const;
  // (set_index, frame), in set order.
  StatusOr<std::vector<std::pair<std::int64_t, FusedFrame>>> ReadFused() const;

  struct Counts {
    std::int64_t frames = 0, imu_samples = 0, events = 0, sets = 0, fused = 0;
    std::vector<std::int64_t> frames_per_device;  // session order
    // Per device, the first and last device timestamp of its frames (0 when it has none).
    std::vector<std::pair<std::int64_t, std::int64_t>> timestamp_range_us;
    // The same for the frames' host timestamps (this PC's steady clock, µs): a device whose clock restarted
    // (unplugged and plugged back) jumps in device time, not in host time.
    std::vector<std::pair<std::int64_t, std::int64_t>> host_range_us;
  };
  Counts counts() const;  // counted when the session is opened

  class Impl;

 private:
  explicit SessionReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// "take.kmsession" (case-insensitive extension).
bool IsSessionPath(const std::filesystem::path& path);

namespace internal {
// The blob codecs of the session file (docs/formats.md "Session file (.kmsession)"). Decoders return
// kDataLoss naming what is wrong ("size 931 is not a multiple of 932", "body 1 joint PELVIS: confidence 7
// not in 0..3"); the reader prefixes file, table, row and column. They never read beyond the blob.
inline constexpr std::size_t kFusedJointBytes = 7 * 4 + 1 + 4 + 4 + 4 + 1;         // 42
inline constexpr std::size_t kFusedBodyBytes = 4 + kNumJoints * kFusedJointBytes;  // 1348
inline constexpr std::size_t kImuSampleBytes = 8 + 3 * 4 + 8 + 3 * 4 + 4;          // 44

std::string EncodeBodiesBlob(const std::vector<Body>& bodies);
Status DecodeBodiesBlob(std::string_view blob, std::vector<Body>* bodies);
std::string EncodeFusedBodiesBlob(const std::vector<FusedBody>& bodies);
Status DecodeFusedBodiesBlob(std::string_view blob, std::vector<FusedBody>* bodies);
// Samples without their device_index (a column of the row); decoding sets device_index.
std::string EncodeImuBlob(const std::vector<LiveImuSample>& samples);
Status DecodeImuBlob(std::string_view blob, int device_index, std::vector<LiveImuSample>* samples);
std::string EncodeSequenceBlob(const std::vector<std::int64_t>& sequence);
Status DecodeSequenceBlob(std::string_view blob, std::vector<std::int64_t>* sequence);
std::string EncodeFactoryCalibrationBlob(const FactoryCalibration& calibration);
StatusOr<FactoryCalibration> DecodeFactoryCalibrationBlob(std::string_view blob);
}  // namespace internal

}  // namespace kinmocap
