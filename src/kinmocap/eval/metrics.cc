#include "kinmocap/eval/metrics.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>

namespace kinmocap {
namespace {

using std::chrono::microseconds;

// For every truth time, the index of the prediction nearest in time within `tolerance` (ties: the
// earlier prediction, then the lower index), or nullopt.
std::vector<std::optional<std::size_t>> MatchNearest(const std::vector<microseconds>& truth_times,
                                                     const std::vector<microseconds>& predicted_times,
                                                     microseconds tolerance) {
  std::vector<std::size_t> order(predicted_times.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return predicted_times[a] < predicted_times[b];
  });
  std::vector<std::optional<std::size_t>> match(truth_times.size());
  for (std::size_t i = 0; i < truth_times.size(); ++i) {
    const microseconds t = truth_times[i];
    const auto it = std::lower_bound(order.begin(), order.end(), t, [&](std::size_t p, microseconds value) {
      return predicted_times[p] < value;
    });
    std::optional<std::size_t> best;
    microseconds best_dt{0};
    const auto consider = [&](std::size_t p) {
      const microseconds dt = predicted_times[p] > t ? predicted_times[p] - t : t - predicted_times[p];
      if (dt > tolerance) return;
      if (!best || dt < best_dt) {
        best = p;
        best_dt = dt;
      }
    };
    // The predecessor (first of its equal-time run) and the successor.
    if (it != order.begin()) {
      auto prev = std::prev(it);
      while (prev != order.begin() && predicted_times[*std::prev(prev)] == predicted_times[*prev]) --prev;
      consider(*prev);
    }
    if (it != order.end()) consider(*it);
    match[i] = best;
  }
  return match;
}

bool InWindow(microseconds t, const std::optional<PhaseWindow>& window) {
  return !window || (t >= window->start && t < window->end);
}

void CheckWindow(const std::optional<PhaseWindow>& window) {
  if (window)
    THROW_CHECK_GE(window->end.count(), window->start.count(), "phase window '" + window->name + "'");
}

using ErrorAccumulator = ErrorSums;

PositionErrorStats ToPositionStats(const ErrorSums& a) { return a.PositionStats(); }

AngleErrorStats ToAngleStats(const std::string& name, const ErrorAccumulator& a) {
  AngleErrorStats out;
  out.name = name;
  out.num_truth = a.num_truth;
  out.num_evaluated = a.num_evaluated;
  out.coverage =
      a.num_truth > 0 ? static_cast<double>(a.num_evaluated) / static_cast<double>(a.num_truth) : 0.0;
  if (a.num_evaluated > 0) {
    const double n = static_cast<double>(a.num_evaluated);
    out.rmse_deg = std::sqrt(a.sum_sq / n);
    out.mean_abs_deg = a.sum / n;
    out.max_abs_deg = a.max;
  }
  return out;
}

}  // namespace

void ErrorSums::Add(double error) {
  ++num_evaluated;
  sum += error;
  sum_sq += error * error;
  max = std::max(max, error);
}

PositionErrorStats ErrorSums::PositionStats() const {
  PositionErrorStats out;
  out.num_truth = num_truth;
  out.num_evaluated = num_evaluated;
  out.coverage = num_truth > 0 ? static_cast<double>(num_evaluated) / static_cast<double>(num_truth) : 0.0;
  if (num_evaluated > 0) {
    const double n = static_cast<double>(num_evaluated);
    out.mean_mm = sum / n;
    out.rms_mm = std::sqrt(sum_sq / n);
    out.max_mm = max;
  }
  return out;
}

PoseSample PoseSampleFromFused(const FusedBody& body, std::chrono::microseconds timestamp) {
  PoseSample sample;
  sample.timestamp = timestamp;
  for (int j = 0; j < kNumJoints; ++j) {
    sample.position_mm[j] = body.joints[j].position_mm;
    sample.confidence[j] = body.joints[j].confidence;
  }
  return sample;
}

std::vector<PoseSample> PoseSamplesFromFused(const std::vector<FusedFrame>& frames) {
  std::vector<PoseSample> out;
  out.reserve(frames.size());
  for (const FusedFrame& frame : frames) {
    if (!frame.bodies.empty()) out.push_back(PoseSampleFromFused(frame.bodies.front(), frame.timestamp));
  }
  return out;
}

Body BodyFromPose(const std::array<Eigen::Vector3f, kNumJoints>& position_mm,
                  const std::array<Confidence, kNumJoints>& confidence) {
  Body body;
  for (int j = 0; j < kNumJoints; ++j) {
    body.joints[j].position_mm = position_mm[j];
    body.joints[j].confidence = confidence[j];
  }
  return body;
}

PoseSample PoseSampleFromBody(const Body& body_in_device_depth,
                              const Rigid3d& master_color_from_device_depth,
                              std::chrono::microseconds timestamp) {
  PoseSample sample;
  sample.timestamp = timestamp;
  for (int j = 0; j < kNumJoints; ++j) {
    sample.position_mm[j] = master_color_from_device_depth * body_in_device_depth.joints[j].position_mm;
    sample.confidence[j] = body_in_device_depth.joints[j].confidence;
  }
  return sample;
}

void MpjpeOptions::Check() const {
  THROW_CHECK_LE(static_cast<int>(min_confidence), static_cast<int>(Confidence::kHigh), "min_confidence");
  THROW_CHECK_GE(match_tolerance.count(), 0, "match_tolerance must not be negative");
  THROW_CHECK_NE(joint_mask, 0u, "joint_mask selects no joint");
}

MpjpeSummary ComputeMpjpe(const std::vector<PoseSample>& predicted,
                          const std::vector<TruthPose>& truth,
                          const MpjpeOptions& options,
                          const std::optional<PhaseWindow>& window) {
  options.Check();
  CheckWindow(window);
  std::vector<microseconds> truth_times, predicted_times;
  truth_times.reserve(truth.size());
  predicted_times.reserve(predicted.size());
  for (const TruthPose& t : truth) truth_times.push_back(t.timestamp);
  for (const PoseSample& p : predicted) predicted_times.push_back(p.timestamp);
  const std::vector<std::optional<std::size_t>> match =
      MatchNearest(truth_times, predicted_times, options.match_tolerance);

  MpjpeSummary summary;
  summary.name = window ? window->name : "all";
  ErrorAccumulator overall;
  std::array<ErrorAccumulator, kNumJoints> per_joint{};
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (!InWindow(truth[i].timestamp, window)) continue;
    ++summary.num_truth_samples;
    if (match[i]) ++summary.num_matched_samples;
    for (int j = 0; j < kNumJoints; ++j) {
      if (((options.joint_mask >> j) & 1u) == 0) continue;
      ++per_joint[j].num_truth;
      ++overall.num_truth;
      if (!match[i]) continue;
      const PoseSample& p = predicted[*match[i]];
      if (p.confidence[j] < options.min_confidence) continue;
      const double error = (p.position_mm[j].cast<double>() - truth[i].position_mm[j].cast<double>()).norm();
      per_joint[j].Add(error);
      overall.Add(error);
    }
  }
  summary.overall = ToPositionStats(overall);
  for (int j = 0; j < kNumJoints; ++j) summary.per_joint[j] = ToPositionStats(per_joint[j]);
  return summary;
}

std::vector<MpjpeSummary> ComputeMpjpePerPhase(const std::vector<PoseSample>& predicted,
                                               const std::vector<TruthPose>& truth,
                                               const std::vector<PhaseWindow>& windows,
                                               const MpjpeOptions& options) {
  std::vector<MpjpeSummary> out;
  out.reserve(windows.size());
  for (const PhaseWindow& window : windows) out.push_back(ComputeMpjpe(predicted, truth, options, window));
  return out;
}

void AngleSeries::Check() const {
  THROW_CHECK_EQ(values_deg.size(), names.size(), "AngleSeries: one row of values per angle name");
  for (std::size_t a = 0; a < values_deg.size(); ++a) {
    THROW_CHECK_EQ(values_deg[a].size(),
                   timestamps.size(),
                   "AngleSeries: angle '" + names[a] + "' needs one value per timestamp");
  }
  const std::set<std::string> unique(names.begin(), names.end());
  THROW_CHECK_EQ(unique.size(), names.size(), "AngleSeries: angle names must be unique");
}

void AngleErrorOptions::Check() const {
  THROW_CHECK_GE(match_tolerance.count(), 0, "match_tolerance must not be negative");
}

AngleErrorSummary ComputeAngleError(const AngleSeries& predicted,
                                    const AngleSeries& truth,
                                    const AngleErrorOptions& options,
                                    const std::optional<PhaseWindow>& window) {
  options.Check();
  predicted.Check();
  truth.Check();
  CheckWindow(window);
  const std::vector<std::optional<std::size_t>> match =
      MatchNearest(truth.timestamps, predicted.timestamps, options.match_tolerance);

  AngleErrorSummary summary;
  summary.name = window ? window->name : "all";
  ErrorAccumulator overall;
  for (std::size_t a = 0; a < truth.names.size(); ++a) {
    const auto found = std::find(predicted.names.begin(), predicted.names.end(), truth.names[a]);
    const std::vector<std::optional<double>>* predicted_values =
        found == predicted.names.end() ? nullptr : &predicted.values_deg[found - predicted.names.begin()];
    ErrorAccumulator angle;
    for (std::size_t i = 0; i < truth.timestamps.size(); ++i) {
      if (!InWindow(truth.timestamps[i], window) || !truth.values_deg[a][i]) continue;
      ++angle.num_truth;
      ++overall.num_truth;
      if (predicted_values == nullptr || !match[i]) continue;
      const std::optional<double>& value = (*predicted_values)[*match[i]];
      if (!value) continue;
      const double error = std::abs(*value - *truth.values_deg[a][i]);
      angle.Add(error);
      overall.Add(error);
    }
    summary.per_angle.push_back(ToAngleStats(truth.names[a], angle));
  }
  summary.overall = ToAngleStats("all", overall);
  return summary;
}

std::vector<AngleErrorSummary> ComputeAngleErrorPerPhase(const AngleSeries& predicted,
                                                         const AngleSeries& truth,
                                                         const std::vector<PhaseWindow>& windows,
                                                         const AngleErrorOptions& options) {
  std::vector<AngleErrorSummary> out;
  out.reserve(windows.size());
  for (const PhaseWindow& window : windows)
    out.push_back(ComputeAngleError(predicted, truth, options, window));
  return out;
}

ExtrinsicError ComputeExtrinsicError(const Rigid3d& estimated, const Rigid3d& truth) {
  ExtrinsicError error;
  error.translation_mm = (estimated.translation_mm - truth.translation_mm).norm();
  const Eigen::Quaterniond relative =
      estimated.rotation.normalized() * truth.rotation.normalized().conjugate();
  // atan2 keeps small angles exact (acos loses them near 1).
  error.rotation_deg = 2.0 * std::atan2(relative.vec().norm(), std::abs(relative.w())) * 180.0 / M_PI;
  return error;
}

}  // namespace kinmocap
