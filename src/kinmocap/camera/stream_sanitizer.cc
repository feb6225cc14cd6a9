#include "kinmocap/camera/stream_sanitizer.h"

#include "kinmocap/camera/physical_limits.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <optional>

namespace kinmocap {
namespace {

// Count and first occurrence of one kind of drop.
struct Finding {
  std::int64_t count = 0;
  std::string first;  // "frame 12 at 400011 us, body 1, WRIST_LEFT"
  void Add(const std::string& where) {
    if (count++ == 0) first = where;
  }
};

std::string FrameWhere(std::size_t f, const BodyFrame& frame) {
  return "frame " + std::to_string(f) + " at " + std::to_string(frame.device_timestamp.count()) + " us";
}

std::string BodyWhere(std::size_t f, const BodyFrame& frame, const Body& body) {
  return FrameWhere(f, frame) + ", body " +
         (body.id == kInvalidBodyId ? std::string("without id") : std::to_string(body.id));
}

// Orientations closer to unit norm than this are float rounding and left alone.
constexpr double kNormaliseAbove = 1e-5;

bool NeedsNormalising(const Eigen::Quaternionf& q) {
  return std::abs(static_cast<double>(q.norm()) - 1.0) > kNormaliseAbove;
}

bool PositionPossible(const Eigen::Vector3f& p) {
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(p[k]) || std::abs(static_cast<double>(p[k])) > kMaxPlausibleDistanceMm) return false;
  }
  return true;
}

void AddWarning(const Finding& finding,
                const std::string& what,
                const std::string& unit,
                const std::string& action,
                std::vector<std::string>* warnings) {
  if (finding.count == 0) return;
  warnings->push_back(what + ": " + std::to_string(finding.count) + " " + unit +
                      (finding.count == 1 ? "" : "s") + " " + action + " (first: " + finding.first + ")");
}

}  // namespace

std::vector<bool> KeepStrictlyIncreasing(const std::vector<std::int64_t>& timestamps) {
  const std::size_t n = timestamps.size();
  std::vector<bool> keep(n, false);
  if (n == 0) return keep;
  // Longest strictly increasing subsequence, built from the right as the longest strictly
  // decreasing one of the reversed sequence (values negated): an element equal to a tail replaces
  // it, so among equal timestamps the earliest frame wins.
  std::vector<std::size_t> tails;           // tails[len - 1]: element ending the best run of that length
  std::vector<std::size_t> previous(n, n);  // chain link (n = none)
  const auto value = [&](std::size_t i) { return -static_cast<long double>(timestamps[i]); };
  for (std::size_t k = n; k-- > 0;) {
    const auto at = std::lower_bound(tails.begin(), tails.end(), k, [&](std::size_t tail, std::size_t i) {
      return value(tail) < value(i);
    });
    const std::size_t length = static_cast<std::size_t>(at - tails.begin());
    if (length > 0) previous[k] = tails[length - 1];
    if (at == tails.end()) {
      tails.push_back(k);
    } else {
      *at = k;
    }
  }
  for (std::size_t i = tails.back(); i != n; i = previous[i]) keep[i] = true;
  return keep;
}

namespace internal {

// The findings of every kind, and the repairs they need, gathered frame by frame.
struct SanitizeFindings {
  struct JointFix {
    std::size_t frame, body;
    int joint;
    bool position, orientation;
  };
  Finding positions, orientations, duplicates, timestamps;
  std::int64_t normalised = 0;
  std::vector<JointFix> joint_fixes;                                  // frame = the caller's index
  std::vector<std::pair<std::size_t, std::size_t>> duplicate_bodies;  // (frame, body index)

  // Records a frame skipped for its timestamp; `previous_kept_us` is the last kept frame's time.
  void SkipFrame(std::size_t f, const BodyFrame& frame, std::optional<std::int64_t> previous_kept_us) {
    std::string where = FrameWhere(f, frame);
    if (previous_kept_us) where += ", after " + std::to_string(*previous_kept_us) + " us";
    timestamps.Add(where);
  }

  // Inspects the bodies and joints of kept frame number `f` (its index in the input), recording the
  // repairs under `fix_index` (the index the caller applies them with).
  void InspectFrame(std::size_t f, const BodyFrame& frame, std::size_t fix_index) {
    for (std::size_t b = 0; b < frame.bodies.size(); ++b) {
      const Body& body = frame.bodies[b];
      if (body.id != kInvalidBodyId &&
          std::any_of(frame.bodies.begin(),
                      frame.bodies.begin() + static_cast<std::ptrdiff_t>(b),
                      [&](const Body& earlier) { return earlier.id == body.id; })) {
        duplicates.Add(BodyWhere(f, frame, body));
        duplicate_bodies.emplace_back(fix_index, b);
        continue;
      }
      for (int j = 0; j < kNumJoints; ++j) {
        const Joint& joint = body.joints[j];
        const bool bad_position = !PositionPossible(joint.position_mm);
        const float norm = joint.orientation.norm();
        const bool bad_orientation = !(std::abs(static_cast<double>(norm) - 1.0) <= kUnitQuaternionTolerance);
        if (!bad_orientation && NeedsNormalising(joint.orientation)) ++normalised;
        if (!bad_position && !bad_orientation) continue;
        const std::string where =
            BodyWhere(f, frame, body) + ", " + std::string(JointName(JointFromIndex(j)));
        if (bad_position) positions.Add(where);
        if (bad_orientation) orientations.Add(where);
        joint_fixes.push_back({fix_index, b, j, bad_position, bad_orientation});
      }
    }
  }

  SanitizeReport Report() const {
    SanitizeReport report;
    report.positions_dropped = positions.count;
    report.orientations_dropped = orientations.count;
    report.orientations_normalised = normalised;
    report.duplicate_bodies_dropped = duplicates.count;
    report.frames_dropped = timestamps.count;
    AddWarning(
        positions, "positions non-finite or beyond ±100 m", "joint sample", "dropped", &report.warnings);
    AddWarning(orientations,
               "orientations not a unit quaternion (zero, non-finite or norm off by > 1e-3)",
               "joint sample",
               "dropped",
               &report.warnings);
    AddWarning(duplicates, "duplicate body ids in a frame", "body", "skipped", &report.warnings);
    AddWarning(timestamps, "device timestamps not increasing", "frame", "skipped", &report.warnings);
    return report;
  }

  // Applies the recorded repairs to `frames` (indexed by fix_index): joints first (indices refer to
  // the input), then normalisation, then bodies (from the back).
  template <typename FrameAt>
  void Apply(FrameAt&& frame_at, std::size_t first, std::size_t last, const std::vector<bool>* keep) const {
    for (const JointFix& fix : joint_fixes) {
      Joint& joint = frame_at(fix.frame).bodies[fix.body].joints[fix.joint];
      joint.confidence = Confidence::kNone;
      if (fix.position) joint.position_mm.setZero();
      if (fix.orientation) joint.orientation = Eigen::Quaternionf::Identity();
    }
    if (normalised > 0) {
      for (std::size_t f = first; f < last; ++f) {
        if (keep != nullptr && !(*keep)[f]) continue;
        for (Body& body : frame_at(f).bodies) {
          for (Joint& joint : body.joints) {
            if (NeedsNormalising(joint.orientation)) joint.orientation.normalize();
          }
        }
      }
    }
    for (auto it = duplicate_bodies.rbegin(); it != duplicate_bodies.rend(); ++it) {
      std::vector<Body>& bodies = frame_at(it->first).bodies;
      bodies.erase(bodies.begin() + static_cast<std::ptrdiff_t>(it->second));
    }
  }
};

}  // namespace internal

Status StrictSanitizeError(const SanitizeReport& report) {
  std::string message = "impossible samples (strict)";
  for (std::size_t i = 0; i < report.warnings.size(); ++i)
    message += (i == 0 ? ": " : "; ") + report.warnings[i];
  return InvalidArgumentError(message);
}

StatusOr<SanitizeReport> SanitizeDeviceStream(DeviceStream* stream, const SanitizeOptions& options) {
  THROW_CHECK(stream != nullptr, "SanitizeDeviceStream needs a stream");
  options.Check();
  std::vector<BodyFrame>& frames = stream->frames;

  // Pass 1: find every drop without changing the stream (strict leaves it untouched).
  std::vector<std::int64_t> timestamps(frames.size());
  for (std::size_t f = 0; f < frames.size(); ++f) timestamps[f] = frames[f].device_timestamp.count();
  const std::vector<bool> keep_frame = KeepStrictlyIncreasing(timestamps);
  internal::SanitizeFindings findings;
  std::optional<std::int64_t> last_kept_us;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    if (!keep_frame[f]) {
      findings.SkipFrame(f, frames[f], last_kept_us);
      continue;
    }
    last_kept_us = frames[f].device_timestamp.count();
    findings.InspectFrame(f, frames[f], f);
  }
  SanitizeReport report = findings.Report();
  if (options.strict && report.total_dropped() > 0) return StrictSanitizeError(report);

  // Pass 2: apply, then remove the skipped frames.
  findings.Apply([&](std::size_t f) -> BodyFrame& { return frames[f]; }, 0, frames.size(), &keep_frame);
  if (report.frames_dropped > 0) {
    std::size_t out = 0;
    for (std::size_t f = 0; f < frames.size(); ++f) {
      if (keep_frame[f]) {
        if (out != f) frames[out] = std::move(frames[f]);
        ++out;
      }
    }
    frames.resize(out);
  }
  return report;
}

FrameSanitizer::FrameSanitizer() : findings_(std::make_unique<internal::SanitizeFindings>()) {}
FrameSanitizer::~FrameSanitizer() = default;
FrameSanitizer::FrameSanitizer(FrameSanitizer&&) noexcept = default;
FrameSanitizer& FrameSanitizer::operator=(FrameSanitizer&&) noexcept = default;

bool FrameSanitizer::Process(BodyFrame* frame) {
  THROW_CHECK(frame != nullptr, "FrameSanitizer::Process needs a frame");
  const std::size_t f = next_index_++;
  const std::int64_t timestamp_us = frame->device_timestamp.count();
  if (last_kept_us_ && timestamp_us <= *last_kept_us_) {
    findings_->SkipFrame(f, *frame, last_kept_us_);
    return false;
  }
  last_kept_us_ = timestamp_us;
  findings_->joint_fixes.clear();
  findings_->duplicate_bodies.clear();
  const std::int64_t normalised_before = findings_->normalised;
  findings_->InspectFrame(f, *frame, 0);
  const std::int64_t normalised = findings_->normalised;
  // Apply only this frame's repairs (Apply normalises when any sample of the frame needs it).
  findings_->normalised = normalised - normalised_before;
  findings_->Apply([&](std::size_t) -> BodyFrame& { return *frame; }, 0, 1, nullptr);
  findings_->normalised = normalised;
  findings_->joint_fixes.clear();
  findings_->duplicate_bodies.clear();
  return true;
}

SanitizeReport FrameSanitizer::Report() const { return findings_->Report(); }

void FrameSanitizer::Restart() {
  findings_ = std::make_unique<internal::SanitizeFindings>();
  next_index_ = 0;
  last_kept_us_.reset();
}

}  // namespace kinmocap
