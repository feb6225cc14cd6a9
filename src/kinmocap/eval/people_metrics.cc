#include "kinmocap/eval/people_metrics.h"

#include "kinmocap/kinematics/clinical_angles.h"
#include "kinmocap/kinematics/joint_angles.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

namespace kinmocap {
namespace {

// RMSE of the ISB hip flexion, hip adduction and knee flexion, both sides pooled.
class ClinicalAngleErrors {
 public:
  void Add(const ClinicalAngles& predicted, const ClinicalAngles& truth) {
    static constexpr std::array<std::array<ClinicalAngle, 2>, 3> kAngles = {{
        {ClinicalAngle::kHipFlexionLeft, ClinicalAngle::kHipFlexionRight},
        {ClinicalAngle::kHipAdductionLeft, ClinicalAngle::kHipAdductionRight},
        {ClinicalAngle::kKneeFlexionLeft, ClinicalAngle::kKneeFlexionRight},
    }};
    for (std::size_t k = 0; k < kAngles.size(); ++k) {
      for (ClinicalAngle angle : kAngles[k]) {
        const std::optional<double>& a = predicted[Index(angle)];
        const std::optional<double>& b = truth[Index(angle)];
        if (!a || !b) continue;
        const double d = *a - *b;
        sum_squares_[k] += d * d;
        ++count_[k];
      }
    }
  }
  void Store(PeopleEvaluation* out) const {
    auto rmse = [&](int k) -> std::optional<double> {
      if (count_[k] == 0) return std::nullopt;
      return std::sqrt(sum_squares_[k] / static_cast<double>(count_[k]));
    };
    out->hip_flexion_rmse_deg = rmse(0);
    out->hip_adduction_rmse_deg = rmse(1);
    out->knee_flexion_rmse_deg = rmse(2);
    out->clinical_samples = count_[2];
  }

 private:
  std::array<double, 3> sum_squares_{};
  std::array<std::int64_t, 3> count_{};
};

// Index of the truth sample nearest `timestamp` within the tolerance, or -1.
std::ptrdiff_t NearestTruth(const std::vector<TruthPeopleSample>& truth,
                            std::chrono::microseconds timestamp,
                            std::chrono::microseconds tolerance) {
  const auto it = std::lower_bound(
      truth.begin(), truth.end(), timestamp, [](const TruthPeopleSample& s, std::chrono::microseconds t) {
        return s.timestamp < t;
      });
  std::ptrdiff_t best = -1;
  std::chrono::microseconds best_distance = tolerance;
  for (auto candidate : {it, it == truth.begin() ? truth.end() : std::prev(it)}) {
    if (candidate == truth.end()) continue;
    const std::chrono::microseconds distance = candidate->timestamp > timestamp
                                                   ? candidate->timestamp - timestamp
                                                   : timestamp - candidate->timestamp;
    if (distance <= best_distance) {
      best_distance = distance;
      best = candidate - truth.begin();
    }
  }
  return best;
}

struct JitterHistory {
  int count = 0;  // valid entries, newest last (at most 2)
  std::array<std::chrono::microseconds, 2> timestamp{};
  std::array<std::array<Eigen::Vector3f, kNumJoints>, 2> error{};
  std::array<std::uint32_t, 2> mask{};
};

}  // namespace

std::string_view JointGroupName(JointGroup group) {
  switch (group) {
    case JointGroup::kTorso:
      return "torso";
    case JointGroup::kHead:
      return "head";
    case JointGroup::kArms:
      return "arms";
    case JointGroup::kHands:
      return "hands";
    case JointGroup::kLegs:
      return "legs";
    case JointGroup::kFeet:
      return "feet";
  }
  return "?";
}

JointGroup GroupOf(JointId joint) {
  switch (joint) {
    case JointId::kShoulderLeft:
    case JointId::kElbowLeft:
    case JointId::kWristLeft:
    case JointId::kShoulderRight:
    case JointId::kElbowRight:
    case JointId::kWristRight:
      return JointGroup::kArms;
    case JointId::kHandLeft:
    case JointId::kHandtipLeft:
    case JointId::kThumbLeft:
    case JointId::kHandRight:
    case JointId::kHandtipRight:
    case JointId::kThumbRight:
      return JointGroup::kHands;
    case JointId::kKneeLeft:
    case JointId::kAnkleLeft:
    case JointId::kKneeRight:
    case JointId::kAnkleRight:
      return JointGroup::kLegs;
    case JointId::kFootLeft:
    case JointId::kFootRight:
      return JointGroup::kFeet;
    case JointId::kHead:
    case JointId::kNose:
    case JointId::kEyeLeft:
    case JointId::kEarLeft:
    case JointId::kEyeRight:
    case JointId::kEarRight:
      return JointGroup::kHead;
    default:
      return JointGroup::kTorso;
  }
}

std::vector<TruthPeopleSample> TruthPeopleSamples(const GroundTruth& truth,
                                                  std::int64_t master_depth_delay_us) {
  std::vector<TruthPeopleSample> out;
  out.reserve(truth.samples.size());
  for (std::size_t i = 0; i < truth.samples.size(); ++i) {
    const TruthSample& sample = truth.samples[i];
    TruthPeopleSample s;
    s.timestamp = sample.master_timestamp - std::chrono::microseconds(master_depth_delay_us);
    for (std::size_t p = 0; p < sample.joints_in_world_mm.size(); ++p) {
      const JointPositions joints = TrueJointsInMasterColor(truth, i, static_cast<int>(p));
      std::array<Eigen::Vector3f, kNumJoints> position{};
      for (int j = 0; j < kNumJoints; ++j) position[j] = joints[j].cast<float>();
      s.position_mm.push_back(position);
      bool tracked = false;
      for (const DeviceFrameLabel& device : sample.devices) {
        if (p < device.people.size() && device.people[p].tracked && !device.dropped) tracked = true;
      }
      s.tracked.push_back(tracked);
    }
    out.push_back(std::move(s));
  }
  std::stable_sort(out.begin(), out.end(), [](const TruthPeopleSample& a, const TruthPeopleSample& b) {
    return a.timestamp < b.timestamp;
  });
  return out;
}

std::vector<PredictedFrame> PredictedFramesFromFused(const std::vector<FusedFrame>& frames) {
  std::vector<PredictedFrame> out;
  out.reserve(frames.size());
  for (const FusedFrame& frame : frames) {
    PredictedFrame f;
    f.timestamp = frame.timestamp;
    for (const FusedBody& body : frame.bodies) {
      PredictedBody b;
      b.id = body.person_id;
      for (int j = 0; j < kNumJoints; ++j) {
        b.position_mm[j] = body.joints[j].position_mm;
        b.confidence[j] = body.joints[j].confidence;
      }
      f.bodies.push_back(b);
    }
    out.push_back(std::move(f));
  }
  return out;
}

void PeopleMetricsOptions::Check() const {
  THROW_CHECK(match_tolerance.count() >= 0, "match_tolerance must be >= 0");
  THROW_CHECK(gate_mm > 0.0, "gate_mm must be positive");
  THROW_CHECK_GE(min_joints, 1, "min_joints must be in [1, 32]");
  THROW_CHECK_LE(min_joints, kNumJoints, "min_joints must be in [1, 32]");
  THROW_CHECK(duplicate_radius_mm > 0.0, "duplicate_radius_mm must be positive");
  THROW_CHECK(jitter_max_span.count() > 0, "jitter_max_span must be positive");
  THROW_CHECK_GE(lag_min_speed_mm_per_s, 0.0, "lag_min_speed_mm_per_s must be >= 0");
}

PeopleEvaluation EvaluatePeople(const std::vector<PredictedFrame>& predicted,
                                const std::vector<TruthPeopleSample>& truth,
                                const PeopleMetricsOptions& options) {
  options.Check();
  PeopleEvaluation out;
  ErrorSums overall;
  std::array<ErrorSums, kNumJointGroups> groups{};
  double angle_sum_squares = 0.0;
  ClinicalAngleErrors clinical;
  double jitter_sum = 0.0;
  double lag_dot = 0.0, lag_speed2 = 0.0;
  std::vector<std::optional<std::uint32_t>> last_id;
  std::vector<JitterHistory> history;
  std::array<int, kNumJointGroups> group_size{};
  for (JointId j : AllJoints()) ++group_size[static_cast<int>(GroupOf(j))];

  for (const PredictedFrame& frame : predicted) {
    const std::ptrdiff_t k = NearestTruth(truth, frame.timestamp, options.match_tolerance);
    if (k < 0) continue;
    const TruthPeopleSample& sample = truth[static_cast<std::size_t>(k)];
    const std::size_t num_people = sample.position_mm.size();
    if (last_id.size() < num_people) {
      last_id.resize(num_people);
      history.resize(num_people);
    }
    ++out.num_frames;

    // Matching: every (person, body) cost, then greedy in increasing cost.
    std::vector<std::tuple<double, std::size_t, std::size_t>> pairs;
    for (std::size_t b = 0; b < frame.bodies.size(); ++b) {
      const PredictedBody& body = frame.bodies[b];
      for (std::size_t p = 0; p < num_people; ++p) {
        double sum = 0.0;
        int n = 0;
        for (int j = 0; j < kNumJoints; ++j) {
          if (body.confidence[j] < options.min_confidence || body.confidence[j] == Confidence::kNone)
            continue;
          sum += (body.position_mm[j] - sample.position_mm[p][j]).norm();
          ++n;
        }
        if (n < options.min_joints) continue;
        const double cost = sum / n;
        if (cost < options.gate_mm) pairs.emplace_back(cost, p, b);
      }
    }
    std::sort(pairs.begin(), pairs.end());
    std::vector<std::optional<std::size_t>> body_of(num_people);
    std::vector<bool> body_used(frame.bodies.size(), false);
    for (const auto& [cost, p, b] : pairs) {
      if (body_of[p] || body_used[b]) continue;
      body_of[p] = b;
      body_used[b] = true;
    }

    // Unmatched bodies: duplicates when near a true person.
    bool duplicate = false;
    for (std::size_t b = 0; b < frame.bodies.size(); ++b) {
      if (body_used[b]) continue;
      ++out.unmatched_bodies;
      const PredictedBody& body = frame.bodies[b];
      if (body.confidence[Index(JointId::kPelvis)] == Confidence::kNone) continue;
      for (std::size_t p = 0; p < num_people; ++p) {
        if ((body.position_mm[Index(JointId::kPelvis)] - sample.position_mm[p][Index(JointId::kPelvis)])
                .norm() < options.duplicate_radius_mm) {
          duplicate = true;
        }
      }
    }
    if (duplicate) ++out.duplicate_frames;

    static const std::array<Confidence, kNumJoints> kAllMedium = [] {
      std::array<Confidence, kNumJoints> c{};
      c.fill(Confidence::kMedium);
      return c;
    }();
    for (std::size_t p = 0; p < num_people; ++p) {
      const bool tracked = sample.tracked[p];
      if (tracked) {
        ++out.person_frames_tracked;
        overall.num_truth += kNumJoints;
        for (int g = 0; g < kNumJointGroups; ++g) groups[g].num_truth += group_size[g];
      }
      if (!body_of[p]) {
        if (tracked) ++out.missed_person_frames;
        history[p].count = 0;
        continue;
      }
      const PredictedBody& body = frame.bodies[*body_of[p]];
      if (last_id[p] && *last_id[p] != body.id) ++out.id_switches;
      last_id[p] = body.id;

      std::array<Eigen::Vector3f, kNumJoints> error{};
      std::uint32_t mask = 0;
      for (JointId joint : AllJoints()) {
        const int j = Index(joint);
        if (body.confidence[j] < options.min_confidence || body.confidence[j] == Confidence::kNone) continue;
        error[j] = body.position_mm[j] - sample.position_mm[p][j];
        mask |= 1u << j;
        if (!tracked) continue;  // coverage and errors only where some device reported the person
        const double e = error[j].norm();
        overall.Add(e);
        groups[static_cast<int>(GroupOf(joint))].Add(e);
      }
      if (tracked) {
        const JointAngles predicted_angles =
            ComputeJointAngles(BodyFromPose(body.position_mm, body.confidence));
        const JointAngles truth_angles = ComputeJointAngles(BodyFromPose(sample.position_mm[p], kAllMedium));
        for (int a = 0; a < kNumJointAngles; ++a) {
          if (!predicted_angles[a] || !truth_angles[a]) continue;
          const double d = *predicted_angles[a] - *truth_angles[a];
          angle_sum_squares += d * d;
          ++out.angle_samples;
        }
        clinical.Add(ComputeClinicalAnglesOf(BodyFromPose(body.position_mm, body.confidence)),
                     ComputeClinicalAnglesOf(BodyFromPose(sample.position_mm[p], kAllMedium)));
      }

      // Lag along the true pelvis velocity (central difference of neighbouring truth samples).
      const int pelvis = Index(JointId::kPelvis);
      if (((mask >> pelvis) & 1u) && k > 0 && static_cast<std::size_t>(k) + 1 < truth.size()) {
        const TruthPeopleSample& before = truth[static_cast<std::size_t>(k) - 1];
        const TruthPeopleSample& after = truth[static_cast<std::size_t>(k) + 1];
        const double dt_s = std::chrono::duration<double>(after.timestamp - before.timestamp).count();
        if (p < before.position_mm.size() && p < after.position_mm.size() && dt_s > 0.0 &&
            dt_s <= 2.0 * std::chrono::duration<double>(options.jitter_max_span).count()) {
          const Eigen::Vector3d v =
              (after.position_mm[p][pelvis] - before.position_mm[p][pelvis]).cast<double>() / dt_s;
          if (v.norm() > options.lag_min_speed_mm_per_s) {
            lag_dot += error[pelvis].cast<double>().dot(v);
            lag_speed2 += v.squaredNorm();
            ++out.lag_samples;
          }
        }
      }

      JitterHistory& h = history[p];
      if (h.count == 2 && frame.timestamp - h.timestamp[0] <= options.jitter_max_span &&
          frame.timestamp > h.timestamp[1]) {
        const std::uint32_t all = mask & h.mask[0] & h.mask[1];
        for (int j = 0; j < kNumJoints; ++j) {
          if (!((all >> j) & 1u)) continue;
          jitter_sum += (error[j] - 2.0f * h.error[1][j] + h.error[0][j]).norm();
          ++out.jitter_samples;
        }
      }
      if (h.count == 2) {
        h.timestamp[0] = h.timestamp[1];
        h.error[0] = h.error[1];
        h.mask[0] = h.mask[1];
        h.count = 1;
      }
      h.timestamp[h.count] = frame.timestamp;
      h.error[h.count] = error;
      h.mask[h.count] = mask;
      ++h.count;
    }
  }
  out.overall = overall.PositionStats();
  for (int g = 0; g < kNumJointGroups; ++g) out.per_group[g] = groups[g].PositionStats();
  if (out.angle_samples > 0)
    out.angle_rmse_deg = std::sqrt(angle_sum_squares / static_cast<double>(out.angle_samples));
  clinical.Store(&out);
  if (out.jitter_samples > 0) out.jitter_mm_per_frame2 = jitter_sum / static_cast<double>(out.jitter_samples);
  if (out.lag_samples > 0 && lag_speed2 > 0.0) out.lag_ms = -1000.0 * lag_dot / lag_speed2;
  return out;
}

}  // namespace kinmocap
