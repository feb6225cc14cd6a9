// File: stream_sanitizer.h
// -----------------------------------------------------------------------------
// Drops the impossible samples of a body stream so that one bad joint never
// poisons (or rejects) an hour of capture. Pure: works on a DeviceStream in
// memory; LoadDeviceStream (pipeline/session.h) runs it on every source.
//
// What is dropped (limits in camera/physical_limits.h):
//   - a joint position that is non-finite or beyond ±100 m (kMaxPlausibleDistanceMm) on any
//     axis: the joint becomes NONE, its position zero;
//   - a joint orientation that is not a unit quaternion within 1e-3 (zero, non-finite, ...):
//     the joint becomes NONE, its orientation identity (one within 1e-3 is normalised);
//   - a second body with the same tracker id in one frame: the later body is skipped
//     (kInvalidBodyId, "no id", may repeat);
//   - frames whose device timestamp does not increase: the fewest frames are skipped so that
//     the rest is strictly increasing (the longest strictly increasing run, preferring earlier
//     frames on ties): a frame going backwards or repeating the previous timestamp is skipped,
//     and a single far-future timestamp costs that one frame, not every frame after it.
// Each kind is counted and reported as ONE warning line naming the first drop (0-based frame
// index in the input and its device timestamp, body id, joint name) and the count, e.g.
//   "positions non-finite or beyond ±100 m: 1 joint sample dropped (first: frame 12 at 400011 us,
//    body 1, WRIST_LEFT)".
// With SanitizeOptions::strict any drop is an error (kInvalidArgument with the same lines) and
// the stream is left unchanged.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(SanitizeReport report, SanitizeDeviceStream(&stream, {}));
//   for (const std::string& line : report.warnings) spdlog::warn("{}: {}", path.string(), line);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/util/status.h"

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct SanitizeOptions {
  // true: any impossible sample is an error instead of a drop (the stream is not changed).
  bool strict = false;

  void Check() const {}  // every value is valid
};

struct SanitizeReport {
  std::int64_t positions_dropped = 0;        // joint samples set to NONE for their position
  std::int64_t orientations_dropped = 0;     // joint samples set to NONE for their orientation
  std::int64_t orientations_normalised = 0;  // norm off by 1e-5..1e-3, normalised (not a drop)
  std::int64_t duplicate_bodies_dropped = 0;
  std::int64_t frames_dropped = 0;    // device timestamp not increasing
  std::vector<std::string> warnings;  // one line per kind with drops, in the order above

  std::int64_t total_dropped() const {
    return positions_dropped + orientations_dropped + duplicate_bodies_dropped + frames_dropped;
  }
};

// Sanitizes *stream in place (see the top of this file). Throws std::invalid_argument if stream
// is null. strict: kInvalidArgument "impossible samples (strict): <warning>; <warning>".
StatusOr<SanitizeReport> SanitizeDeviceStream(DeviceStream* stream, const SanitizeOptions& options);

// The kInvalidArgument error of strict mode: "impossible samples (strict): <warning>; <warning>".
Status StrictSanitizeError(const SanitizeReport& report);

namespace internal {
struct SanitizeFindings;
}  // namespace internal

// The same rules for a stream read one frame at a time (a .kmbs of an hour is never held whole).
// The timestamp rule is the streaming one: a frame whose timestamp is not after the last kept frame's
// is skipped. For a stream whose timestamps never decrease (the .kmbs reader rejects a decrease) that
// is exactly the longest strictly increasing run, so the frames kept, the repairs and the warning
// lines equal SanitizeDeviceStream's. Strict mode is the caller's: after the last frame,
// `Report().total_dropped() > 0` → StrictSanitizeError(Report()).
class FrameSanitizer {
 public:
  FrameSanitizer();
  ~FrameSanitizer();
  FrameSanitizer(FrameSanitizer&&) noexcept;
  FrameSanitizer& operator=(FrameSanitizer&&) noexcept;

  // Examines the next frame of the input: false when it is to be skipped (its timestamp), else
  // repairs it in place (impossible joints become NONE, duplicate bodies are removed).
  bool Process(BodyFrame* frame);
  // Counts and warning lines so far, as SanitizeDeviceStream words them.
  SanitizeReport Report() const;
  // Forgets everything (a source read again from its start).
  void Restart();

 private:
  std::unique_ptr<internal::SanitizeFindings> findings_;
  std::size_t next_index_ = 0;
  std::optional<std::int64_t> last_kept_us_;
};

// Which of `timestamps` to keep so that the kept ones are strictly increasing, dropping as few as
// possible (longest strictly increasing subsequence; among equally long ones, earlier elements are
// preferred, so a repeated timestamp drops the later frame). O(n log n). Shared with the fused
// stream reader.
std::vector<bool> KeepStrictlyIncreasing(const std::vector<std::int64_t>& timestamps);

}  // namespace kinmocap
