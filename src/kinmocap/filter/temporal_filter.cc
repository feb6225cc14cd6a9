#include "kinmocap/filter/temporal_filter.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <map>
#include <optional>
#include <utility>

namespace kinmocap {
namespace {

using std::chrono::microseconds;

struct JointTrack {
  explicit JointTrack(const TemporalFilterOptions& options)
      : position(options.position), orientation(options.orientation) {}

  OneEuroVectorFilter position;
  OneEuroQuaternionFilter orientation;
  std::optional<microseconds> last_observed;  // time of the last non-NONE input
  int missing_frames = 0;                     // frames since then
  bool gap_left_counted = false;              // the current gap was counted as left
  FusedJoint last_output;                     // last observed output joint
};

struct PersonTrack {
  PersonTrack(std::uint32_t id, const TemporalFilterOptions& options) : person_id(id), bones(options.bones) {
    joints.reserve(kNumJoints);
    for (int j = 0; j < kNumJoints; ++j) joints.emplace_back(options);
  }

  std::uint32_t person_id = 0;
  microseconds last_seen{0};
  bool seen_this_frame = false;
  std::vector<JointTrack> joints;
  BoneLengthWindow bones;
};

}  // namespace

struct TemporalFilter::State {
  explicit State(const TemporalFilterOptions& options) : variation(options.bones.min_confidence) {}

  std::vector<PersonTrack> persons;  // sorted by person_id
  std::optional<microseconds> last_timestamp;
  TemporalFilterSummary summary;
  BoneLengthVariation variation;
};

void TemporalFilterOptions::Check() const {
  position.Check();
  orientation.Check();
  gap.Check();
  bones.Check();
  THROW_CHECK_GT(drop_person_after.count(), 0, "TemporalFilterOptions.drop_person_after must be positive");
}

TemporalFilter::TemporalFilter(const TemporalFilterOptions& options)
    : options_(options), state_(std::make_unique<State>(options)) {
  options_.Check();
}

TemporalFilter::~TemporalFilter() = default;
TemporalFilter::TemporalFilter(TemporalFilter&&) noexcept = default;
TemporalFilter& TemporalFilter::operator=(TemporalFilter&&) noexcept = default;

const TemporalFilterSummary& TemporalFilter::summary() const {
  state_->summary.bones = state_->variation.Summary();
  return state_->summary;
}

int TemporalFilter::num_tracked_persons() const { return static_cast<int>(state_->persons.size()); }

void TemporalFilter::Reset() {
  state_->persons.clear();
  state_->last_timestamp.reset();
}

namespace {

// A NONE joint at time t: the constant-velocity prediction when the gap is still short (and fill is
// allowed), else `input` unchanged. Counts into `gaps` (joints left only when count_left).
FusedJoint PredictJoint(JointTrack& track,
                        const FusedJoint& input,
                        microseconds t,
                        const GapFillOptions& options,
                        bool fill,
                        bool count_left,
                        GapFillSummary* gaps) {
  ++track.missing_frames;
  const bool short_gap = track.last_observed.has_value() && track.position.initialized() &&
                         track.missing_frames <= options.max_gap_frames &&
                         t - *track.last_observed <= options.max_gap;
  if (options.enabled && fill && short_gap) {
    FusedJoint out;
    out.position_mm = track.position.Predict(t).cast<float>();
    out.orientation = track.last_output.orientation;
    out.confidence = Confidence::kLow;
    out.contributing_devices = 0;
    out.rejected_devices = 0;
    out.sigma_mm = track.last_output.sigma_mm;
    out.predicted = true;
    ++gaps->num_joints_filled;
    if (track.missing_frames == 1) ++gaps->num_gaps_filled;
    return out;
  }
  if (count_left) {
    ++gaps->num_joints_left;
    if (!track.gap_left_counted) {
      ++gaps->num_gaps_left;
      track.gap_left_counted = true;
    }
  }
  return input;
}

}  // namespace

FusedFrame TemporalFilter::Process(const FusedFrame& frame) {
  TemporalFilterSummary& summary = state_->summary;
  ++summary.num_frames;
  if (!options_.enabled) return frame;

  const microseconds t = frame.timestamp;
  if (state_->last_timestamp.has_value() && t < *state_->last_timestamp) {
    state_->persons.clear();
    ++summary.num_timestamp_resets;
  }
  state_->last_timestamp = t;

  std::vector<PersonTrack>& persons = state_->persons;
  for (PersonTrack& person : persons) person.seen_this_frame = false;

  FusedFrame out;
  out.timestamp = frame.timestamp;
  out.devices_present = frame.devices_present;
  out.bodies.reserve(frame.bodies.size() + persons.size());

  for (const FusedBody& body : frame.bodies) {
    ++summary.num_bodies;
    auto it = std::lower_bound(
        persons.begin(), persons.end(), body.person_id, [](const PersonTrack& p, std::uint32_t id) {
          return p.person_id < id;
        });
    if (it != persons.end() && it->person_id == body.person_id && it->seen_this_frame) {
      ++summary.num_duplicate_bodies;
      out.bodies.push_back(body);
      continue;
    }
    if (it == persons.end() || it->person_id != body.person_id) {
      it = persons.insert(it, PersonTrack(body.person_id, options_));
      ++summary.num_persons_started;
    }
    PersonTrack& person = *it;
    person.seen_this_frame = true;
    person.last_seen = t;

    FusedBody& result = out.bodies.emplace_back(body);
    for (int j = 0; j < kNumJoints; ++j) {
      const FusedJoint& input = body.joints[static_cast<std::size_t>(j)];
      JointTrack& track = person.joints[static_cast<std::size_t>(j)];
      FusedJoint& output = result.joints[static_cast<std::size_t>(j)];
      if (input.confidence == Confidence::kNone) {
        output =
            PredictJoint(track, input, t, options_.gap, /*fill=*/true, /*count_left=*/true, &summary.gaps);
        continue;
      }
      const std::int64_t restarts = track.position.num_restarts();
      output.position_mm = track.position.Filter(input.position_mm.cast<double>(), t).cast<float>();
      summary.num_filter_restarts += track.position.num_restarts() - restarts;
      if (options_.filter_orientations) {
        output.orientation = track.orientation.Filter(input.orientation.cast<double>(), t).cast<float>();
      }
      track.last_observed = t;
      track.missing_frames = 0;
      track.gap_left_counted = false;
      track.last_output = output;
      ++summary.num_joints_filtered;
    }
    if (options_.bones.enabled) {
      person.bones.Add(result);
      state_->variation.AddAdjustment(AdjustBoneLengths(person.bones.lengths(), options_.bones, &result));
    }
    state_->variation.Add(body, result);
  }

  // Persons absent from this frame: forget them after drop_person_after, else predict briefly.
  for (auto it = persons.begin(); it != persons.end();) {
    if (it->seen_this_frame) {
      ++it;
      continue;
    }
    if (t - it->last_seen > options_.drop_person_after) {
      it = persons.erase(it);
      ++summary.num_persons_dropped;
      continue;
    }
    FusedBody predicted;
    predicted.person_id = it->person_id;
    bool any = false;
    for (int j = 0; j < kNumJoints; ++j) {
      FusedJoint& joint = predicted.joints[static_cast<std::size_t>(j)];
      joint = PredictJoint(it->joints[static_cast<std::size_t>(j)],
                           joint,
                           t,
                           options_.gap,
                           options_.gap.fill_missing_bodies,
                           /*count_left=*/false,
                           &summary.gaps);
      any = any || joint.predicted;
    }
    if (any) {
      out.bodies.push_back(predicted);
      ++summary.gaps.num_bodies_added;
    }
    ++it;
  }
  return out;
}

std::vector<FusedFrame> FilterSequence(const std::vector<FusedFrame>& frames,
                                       const TemporalFilterOptions& options,
                                       TemporalFilterSummary* summary) {
  options.Check();
  TemporalFilterSummary local;
  if (!options.enabled) {
    local.num_frames = static_cast<std::int64_t>(frames.size());
    if (summary != nullptr) *summary = local;
    return frames;
  }

  // 1. Interpolate short gaps (validates order and person ids).
  std::vector<FusedFrame> filled = frames;
  const GapFillSummary gaps = FillGaps(options.gap, &filled);

  // 2. Filter forward (no streaming gap prediction, no streaming bone adjustment).
  TemporalFilterOptions forward = options;
  forward.gap.enabled = false;
  forward.bones.enabled = false;
  TemporalFilter filter(forward);
  std::vector<FusedFrame> out;
  out.reserve(filled.size());
  for (const FusedFrame& frame : filled) out.push_back(filter.Process(frame));
  local = filter.summary();
  local.gaps = gaps;

  // 3. Bone lengths: medians of a centred window per block of update_interval_frames, all estimated
  // before any body is adjusted.
  BoneLengthVariation variation(options.bones.min_confidence);
  if (options.bones.enabled) {
    std::map<std::uint32_t, std::vector<FusedBody*>> tracks;
    for (FusedFrame& frame : out) {
      for (FusedBody& body : frame.bodies) tracks[body.person_id].push_back(&body);
    }
    const int interval = options.bones.update_interval_frames;
    const int half_window = options.bones.window_frames / 2;
    for (auto& [person_id, bodies] : tracks) {
      const int n = static_cast<int>(bodies.size());
      std::vector<BoneLengths> block_lengths;
      std::vector<const FusedBody*> window;
      for (int start = 0; start < n; start += interval) {
        const int centre = std::min(n - 1, start + interval / 2);
        const int from = std::max(0, std::min(centre - half_window, n - options.bones.window_frames));
        const int to = std::min(n, from + options.bones.window_frames);
        window.assign(bodies.begin() + from, bodies.begin() + to);
        block_lengths.push_back(MedianBoneLengths(window, options.bones));
      }
      for (int i = 0; i < n; ++i) {
        variation.AddAdjustment(AdjustBoneLengths(block_lengths[static_cast<std::size_t>(i / interval)],
                                                  options.bones,
                                                  bodies[static_cast<std::size_t>(i)]));
      }
    }
  }
  for (std::size_t i = 0; i < frames.size(); ++i) {
    for (std::size_t b = 0; b < frames[i].bodies.size(); ++b)
      variation.Add(frames[i].bodies[b], out[i].bodies[b]);
  }
  local.bones = variation.Summary();
  if (summary != nullptr) *summary = local;
  return out;
}

}  // namespace kinmocap
