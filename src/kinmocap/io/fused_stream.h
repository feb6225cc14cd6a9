// File: fused_stream.h
// -----------------------------------------------------------------------------
// The fused outputs of `kinmocap fuse`: the fused stream (JSON Lines, ".jsonl")
// with confidence and provenance, read back by `angles` and `eval`, and the
// fused CSV (one row per synchronized set and person) for spreadsheets.
// Conventions for both: positions mm in the master colour-camera frame
// (+X right, +Y down, +Z forward), quaternions w,x,y,z, timestamps the
// synchronized set's time on the master device clock in µs.
//
// Fused stream, one JSON value per line (docs/formats.md has the full spec):
//   line 1: {"format":"kinmocap fused stream","format_version":1,"frame":"master_color",
//            "units":"mm",...,"joint_names":[32 SDK names],"device_serials":["A","B","C"],
//            "frame_count":1800}
//   line 2+: {"timestamp_us":800222,"devices_present":[0,1,2],"bodies":[{"person_id":0,
//            "position_mm":[[x,y,z] x 32],"orientation_wxyz":[[w,x,y,z] x 32],
//            "confidence":[32 ints 0..3],"contributing_devices":[[0,2],...x 32],
//            "rejected_devices":[[1],...x 32],"sigma_mm":[32 numbers],
//            "predicted":[32 booleans]}]}
// Positions and sigma are written to 0.001 mm, quaternion components to 1e-7
// (trailing zeros dropped: 2500.25, -0.5, 12), so write -> read reproduces every
// value to within half that step; a non-finite number is written as null and read
// back as NaN; a joint with confidence >= LOW and a non-finite position is written as NONE
// (JSONL and CSV). Device indices refer to device_serials. The reader
// names the line (1-based) and key in errors, e.g.
// "fused.jsonl:17: bodies[0].confidence: expected 32 integers 0..3". Unknown keys
// are ignored; blank lines are skipped; "frame_count" (optional) is checked.
//
// Fused CSV: a first comment line ("# kinmocap fused CSV v1; ...") stating units,
// frame, axes, time base, confidence levels and quaternion order (pitfall P15),
// then the header row "timestamp_us,person_id,PELVIS_x,PELVIS_y,PELVIS_z,PELVIS_c,
// ...,EAR_RIGHT_c", then one row per fused body of each set (a set without bodies
// gives one row with empty person_id and every joint NONE). x/y/z are empty when the
// joint is NONE; NAME_c is the confidence 0..3. Same number format as the stream.
// With include_orientation, the columns
// NAME_qw, NAME_qx, NAME_qy, NAME_qz follow each NAME_c.
//
// Example:
//   FusedSession session{.device_serials = serials, .frames = fused_frames};
//   KINMOCAP_RETURN_IF_ERROR(WriteFusedStream(out_dir / "fused.jsonl", session));
//   KINMOCAP_RETURN_IF_ERROR(WriteFusedCsv(out_dir / "fused.csv", session));
//   KINMOCAP_ASSIGN_OR_RETURN(FusedSession back, ReadFusedStream(out_dir / "fused.jsonl"));
#pragma once

#include "kinmocap/model/fused_body.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

inline constexpr int kFusedStreamFormatVersion = 1;

// OK when the session can be written and read back: at most kMaxDevices serials, every
// device mask (devices_present, contributing_devices, rejected_devices) only names devices
// below device_serials.size(), confidences 0..3. kInvalidArgument naming frame/body/joint.
Status ValidateFusedSession(const FusedSession& session);

// The fused stream as JSON Lines (header line + one line per frame, each ending in '\n').
// Precondition: ValidateFusedSession(session).ok() (else the reader rejects the text).
std::string FusedSessionToJsonLines(const FusedSession& session);

struct FusedStreamReadOptions {
  // true: an impossible frame (below) is an error naming the file and line; false: it is dropped,
  // counted and reported in the warnings.
  bool strict = false;

  void Check() const {}  // every value is valid
};

// Parses a fused stream; `name_for_errors` (usually the path) starts every message.
// kInvalidArgument naming line and key; kUnimplemented for another format_version;
// kOutOfRange when fewer frames than the header's frame_count (truncated file).
// Impossible values are dropped (camera/stream_sanitizer.h's rules): frames with a negative
// timestamp, frames whose timestamp does not increase (the fewest, as KeepStrictlyIncreasing),
// and a joint with confidence >= LOW but a null position becomes NONE. Each kind gives ONE line
// appended to *warnings (when not null), e.g. "fused.jsonl: timestamps not increasing: 1 frame
// dropped (first: frame 2 (line 4) at 100 us, after 200 us)"; with options.strict the first
// findings are a kInvalidArgument "fused.jsonl: impossible frames (strict): ..." instead.
StatusOr<FusedSession> ParseFusedStream(std::string_view text,
                                        std::string_view name_for_errors,
                                        const FusedStreamReadOptions& options = {},
                                        std::vector<std::string>* warnings = nullptr);

// A fused stream read one frame at a time (`angles`, `eval`): memory of one frame plus a few bytes per
// frame, whatever the length. Open reads the file once (every line parsed and checked, the same errors
// and the same dropped frames and warnings as ReadFusedStream); Next then gives the kept frames.
class FusedStreamReader {
 public:
  static StatusOr<FusedStreamReader> Open(const std::filesystem::path& path,
                                          const FusedStreamReadOptions& options = {},
                                          std::vector<std::string>* warnings = nullptr);
  FusedStreamReader();
  ~FusedStreamReader();
  FusedStreamReader(FusedStreamReader&&) noexcept;
  FusedStreamReader& operator=(FusedStreamReader&&) noexcept;

  const std::vector<std::string>& device_serials() const { return header_.device_serials; }
  std::size_t frames_kept() const { return frames_kept_; }
  // The next kept frame; false at the end.
  StatusOr<bool> Next(FusedFrame* frame);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  FusedSession header_;  // device serials (no frames)
  std::size_t frames_kept_ = 0;
};

// ValidateFusedSession + FusedSessionToJsonLines, written atomically.
Status WriteFusedStream(const std::filesystem::path& path, const FusedSession& session);
// ReadFileToString + ParseFusedStream.
StatusOr<FusedSession> ReadFusedStream(const std::filesystem::path& path,
                                       const FusedStreamReadOptions& options = {},
                                       std::vector<std::string>* warnings = nullptr);

struct FusedCsvOptions {
  bool include_orientation = false;  // add NAME_qw, NAME_qx, NAME_qy, NAME_qz after each NAME_c
  bool include_comment_line = true;  // first line "# kinmocap fused CSV v1; ..." (units, frame, orders)

  void Check() const {}  // every combination is valid
};

// The fused CSV described above ('\n' line ends). Precondition: confidences 0..3.
std::string FusedSessionToCsv(const FusedSession& session, const FusedCsvOptions& options = {});

// ValidateFusedSession + FusedSessionToCsv, written atomically.
Status WriteFusedCsv(const std::filesystem::path& path,
                     const FusedSession& session,
                     const FusedCsvOptions& options = {});

// The fused stream or CSV written one frame at a time (the `fuse` command's sinks): the same bytes as
// WriteFusedStream / WriteFusedCsv of the whole session, atomically (the file appears at Close). The
// JSONL header announces `frame_count`; Close fails if a different number of frames was added.
class FusedFileWriter {
 public:
  enum class Kind { kJsonLines, kCsv };
  static StatusOr<FusedFileWriter> Open(const std::filesystem::path& path,
                                        Kind kind,
                                        const std::vector<std::string>& device_serials,
                                        std::size_t frame_count,
                                        const FusedCsvOptions& csv_options = {});
  FusedFileWriter();
  ~FusedFileWriter();  // without Close: nothing is written
  FusedFileWriter(FusedFileWriter&&) noexcept;
  FusedFileWriter& operator=(FusedFileWriter&&) noexcept;

  // Checks the frame (ValidateFusedSession's rules) and appends it.
  Status Add(const FusedFrame& frame);
  Status Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

namespace internal {
// The writers' formatters: hand the text to `flush` in chunks of about 1 MB (the last one
// possibly empty) and stop at the first error it returns.
Status FormatFusedJsonLines(const FusedSession& session,
                            const std::function<Status(std::string_view)>& flush);
Status FormatFusedCsv(const FusedSession& session,
                      const FusedCsvOptions& options,
                      const std::function<Status(std::string_view)>& flush);
}  // namespace internal

}  // namespace kinmocap
