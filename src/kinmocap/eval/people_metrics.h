// File: people_metrics.h
// -----------------------------------------------------------------------------
// Accuracy of a multi-person output against simulator ground truth, as used by
// `kinmocap bench-accuracy` (issue 6 §5): per frame, the predicted bodies are
// matched to the true people, then
//   - MPJPE (mm) overall and per joint group, with coverage;
//   - joint-angle RMSE (the paper's angles A-L, degrees; and the ISB hip flexion, hip adduction and knee
//     flexion, both sides pooled);
//   - jitter: mean |second difference of the error| (prediction - truth) over three
//     consecutive matched frames of one person, mm/frame^2. The true motion cancels,
//     so this measures the noise the output adds, not the motion;
//   - identity switches: a true person matched to a different output id than the
//     last time it was matched (the CLEAR-MOT "IDSW" count, Bernardin & Stiefelhagen,
//     EURASIP JIVP 2008);
//   - duplicates: frames with an output body left unmatched whose pelvis lies within
//     duplicate_radius_mm of a true person (the same person twice);
//   - misses: (frame, person) pairs where the person was tracked by some device but
//     no output body was matched;
//   - lag (ms): how far the output trails the truth along the direction of motion,
//     -sum(e·v) / sum(|v|^2) over the pelvis error e and the true pelvis velocity v
//     (central difference of the truth) of matched frames moving faster than
//     lag_min_speed_mm_per_s. A causal filter delaying by tau gives e ≈ -v·tau.
// Matching per frame: cost = mean distance over the body's joints >= min_confidence
// (at least min_joints of them), pairs above gate_mm are never matched; the pairs
// are taken in increasing cost (greedy; optimal for the one- or two-person scenes of
// the suite, and never assigns a body or a person twice).
//
// Example:
//   std::vector<TruthPeopleSample> truth = TruthPeopleSamples(ground_truth, 0);
//   PeopleEvaluation e = EvaluatePeople(PredictedFramesFromFused(fused_frames), truth, {});
//   std::cout << *e.overall.mean_mm << " mm, " << e.id_switches << " id switches\n";
#pragma once

#include "kinmocap/eval/metrics.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/sim/ground_truth.h"

#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

namespace kinmocap {

// Joint groups reported separately (SDK joint ranges).
enum class JointGroup { kTorso, kHead, kArms, kHands, kLegs, kFeet };
inline constexpr int kNumJointGroups = 6;
std::string_view JointGroupName(JointGroup group);  // "torso", "head", "arms", "hands", "legs", "feet"
JointGroup GroupOf(JointId joint);

// The true people at one capture, master colour frame (mm), on the set clock.
struct TruthPeopleSample {
  std::chrono::microseconds timestamp{0};
  std::vector<std::array<Eigen::Vector3f, kNumJoints>> position_mm;  // per true person
  std::vector<bool> tracked;  // per true person: reported as a body by at least one device
};

// Every truth sample with every person (master colour frame; timestamps minus the master's
// depth delay, as TruthPoses in pipeline/evaluation.h).
std::vector<TruthPeopleSample> TruthPeopleSamples(const GroundTruth& truth,
                                                  std::int64_t master_depth_delay_us);

struct PredictedBody {
  std::uint32_t id = 0;  // output person id (fused) or tracker id (one device)
  std::array<Eigen::Vector3f, kNumJoints> position_mm{};
  std::array<Confidence, kNumJoints> confidence{};
};
struct PredictedFrame {
  std::chrono::microseconds timestamp{0};
  std::vector<PredictedBody> bodies;
};
std::vector<PredictedFrame> PredictedFramesFromFused(const std::vector<FusedFrame>& frames);

struct PeopleMetricsOptions {
  // Predicted joints below this are not evaluated (they lower coverage). NONE..HIGH.
  Confidence min_confidence = Confidence::kLow;
  // Largest |prediction time - truth time| for a frame to be compared, µs; >= 0.
  std::chrono::microseconds match_tolerance{1000};
  // A body and a true person are matched only if their mean joint distance is below this, mm; > 0.
  double gate_mm = 400.0;
  // A body needs this many joints >= min_confidence to be matched; [1, 32].
  int min_joints = 4;
  // An unmatched body whose pelvis is this close to a true person's pelvis is a duplicate, mm; > 0.
  double duplicate_radius_mm = 300.0;
  // Jitter uses three matched frames of one person at most this far apart in total, µs; > 0.
  std::chrono::microseconds jitter_max_span{80'000};
  // Lag is measured on frames whose true pelvis speed exceeds this, mm/s; >= 0.
  double lag_min_speed_mm_per_s = 300.0;

  void Check() const;
};

struct PeopleEvaluation {
  std::int64_t num_frames = 0;  // predicted frames compared with a truth sample
  PositionErrorStats overall;   // over matched (frame, person) pairs; coverage over tracked pairs
  std::array<PositionErrorStats, kNumJointGroups> per_group{};
  std::int64_t angle_samples = 0;        // (pair, angle) values compared
  std::optional<double> angle_rmse_deg;  // pooled over angles A-L
  // Signed ISB angles (kinematics/clinical_angles.h), RMSE pooled over both sides, degrees.
  std::int64_t clinical_samples = 0;  // (pair, side) values of knee flexion compared
  std::optional<double> hip_flexion_rmse_deg;
  std::optional<double> hip_adduction_rmse_deg;
  std::optional<double> knee_flexion_rmse_deg;
  std::int64_t jitter_samples = 0;
  std::optional<double> jitter_mm_per_frame2;  // mean |Δ² error| over joints and samples
  std::int64_t id_switches = 0;
  std::int64_t duplicate_frames = 0;       // frames with at least one duplicate body
  std::int64_t missed_person_frames = 0;   // tracked true person without a matched body
  std::int64_t unmatched_bodies = 0;       // bodies matched to nobody (duplicates included)
  std::int64_t person_frames_tracked = 0;  // (frame, person) pairs tracked by some device
  std::int64_t lag_samples = 0;
  std::optional<double> lag_ms;  // see the file comment; nullopt without moving samples
};

// Throws std::invalid_argument for invalid options.
PeopleEvaluation EvaluatePeople(const std::vector<PredictedFrame>& predicted,
                                const std::vector<TruthPeopleSample>& truth,
                                const PeopleMetricsOptions& options);

}  // namespace kinmocap
