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

bool InWindow(microseconds t, const PhaseWindow& window) { return t >= window.start && t < window.end; }

void CheckWindow(const PhaseWindow& window) {
  THROW_CHECK_GE(window.end.count(), window.start.count(), "phase window '" + window.name + "'");
}

void CheckWindow(const std::optional<PhaseWindow>& window) {
  if (window) CheckWindow(*window);
}

void CheckUniqueNames(const std::vector<std::string>& names) {
  const std::set<std::string> unique(names.begin(), names.end());
  THROW_CHECK_EQ(unique.size(), names.size(), "AngleSeries: angle names must be unique");
}

AngleErrorStats ToAngleStats(const std::string& name, const ErrorSums& a) {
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

MpjpeAccumulator::MpjpeAccumulator(const MpjpeOptions& options, std::vector<PhaseWindow> windows)
    : options_(options), windows_(std::move(windows)) {
  options_.Check();
  for (const PhaseWindow& window : windows_) CheckWindow(window);
  scopes_.resize(1 + windows_.size());
  active_.reserve(scopes_.size());
}

void MpjpeAccumulator::Add(const TruthPose& truth, const PoseSample* matched) {
  active_.clear();
  active_.push_back(0);
  for (std::size_t w = 0; w < windows_.size(); ++w) {
    if (InWindow(truth.timestamp, windows_[w])) active_.push_back(1 + w);
  }
  for (const std::size_t s : active_) {
    ++scopes_[s].num_truth_samples;
    if (matched != nullptr) ++scopes_[s].num_matched_samples;
  }
  for (int j = 0; j < kNumJoints; ++j) {
    if (((options_.joint_mask >> j) & 1u) == 0) continue;
    for (const std::size_t s : active_) {
      ++scopes_[s].per_joint[j].num_truth;
      ++scopes_[s].overall.num_truth;
    }
    if (matched == nullptr) continue;
    if (matched->confidence[j] < options_.min_confidence) continue;
    const double error =
        (matched->position_mm[j].cast<double>() - truth.position_mm[j].cast<double>()).norm();
    for (const std::size_t s : active_) {
      scopes_[s].per_joint[j].Add(error);
      scopes_[s].overall.Add(error);
    }
  }
}

MpjpeSummary MpjpeAccumulator::Summary(const Scope& scope, std::string name) const {
  MpjpeSummary summary;
  summary.name = std::move(name);
  summary.num_truth_samples = scope.num_truth_samples;
  summary.num_matched_samples = scope.num_matched_samples;
  summary.overall = scope.overall.PositionStats();
  for (int j = 0; j < kNumJoints; ++j) summary.per_joint[j] = scope.per_joint[j].PositionStats();
  return summary;
}

MpjpeSummary MpjpeAccumulator::All() const { return Summary(scopes_[0], "all"); }

std::vector<MpjpeSummary> MpjpeAccumulator::Phases() const {
  std::vector<MpjpeSummary> out;
  out.reserve(windows_.size());
  for (std::size_t w = 0; w < windows_.size(); ++w) out.push_back(Summary(scopes_[1 + w], windows_[w].name));
  return out;
}

namespace {

// Feeds `accumulator` every truth sample (in the given order) with its whole-series match; with
// `window`, only the samples inside it.
void AccumulateMpjpe(const std::vector<PoseSample>& predicted,
                     const std::vector<TruthPose>& truth,
                     const MpjpeOptions& options,
                     const std::optional<PhaseWindow>& window,
                     MpjpeAccumulator* accumulator) {
  std::vector<microseconds> truth_times, predicted_times;
  truth_times.reserve(truth.size());
  predicted_times.reserve(predicted.size());
  for (const TruthPose& t : truth) truth_times.push_back(t.timestamp);
  for (const PoseSample& p : predicted) predicted_times.push_back(p.timestamp);
  const std::vector<std::optional<std::size_t>> match =
      MatchNearest(truth_times, predicted_times, options.match_tolerance);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (!InWindow(truth[i].timestamp, window)) continue;
    accumulator->Add(truth[i], match[i] ? &predicted[*match[i]] : nullptr);
  }
}

}  // namespace

MpjpeSummary ComputeMpjpe(const std::vector<PoseSample>& predicted,
                          const std::vector<TruthPose>& truth,
                          const MpjpeOptions& options,
                          const std::optional<PhaseWindow>& window) {
  options.Check();
  CheckWindow(window);
  std::vector<PhaseWindow> windows;
  if (window) windows.push_back(*window);
  MpjpeAccumulator accumulator(options, std::move(windows));
  AccumulateMpjpe(predicted, truth, options, window, &accumulator);
  return window ? accumulator.Phases().front() : accumulator.All();
}

std::vector<MpjpeSummary> ComputeMpjpePerPhase(const std::vector<PoseSample>& predicted,
                                               const std::vector<TruthPose>& truth,
                                               const std::vector<PhaseWindow>& windows,
                                               const MpjpeOptions& options) {
  if (windows.empty()) return {};  // as before: nothing to compute, nothing checked
  MpjpeAccumulator accumulator(options, windows);
  AccumulateMpjpe(predicted, truth, options, std::nullopt, &accumulator);
  return accumulator.Phases();
}

void AngleSeries::Check() const {
  THROW_CHECK_EQ(values_deg.size(), names.size(), "AngleSeries: one row of values per angle name");
  for (std::size_t a = 0; a < values_deg.size(); ++a) {
    THROW_CHECK_EQ(values_deg[a].size(),
                   timestamps.size(),
                   "AngleSeries: angle '" + names[a] + "' needs one value per timestamp");
  }
  CheckUniqueNames(names);
}

void AngleErrorOptions::Check() const {
  THROW_CHECK_GE(match_tolerance.count(), 0, "match_tolerance must not be negative");
}

AngleErrorAccumulator::AngleErrorAccumulator(std::vector<std::string> truth_names,
                                             const std::vector<std::string>& predicted_names,
                                             const AngleErrorOptions& options,
                                             std::vector<PhaseWindow> windows)
    : truth_names_(std::move(truth_names)),
      num_predicted_(predicted_names.size()),
      windows_(std::move(windows)) {
  options.Check();
  CheckUniqueNames(predicted_names);
  CheckUniqueNames(truth_names_);
  for (const PhaseWindow& window : windows_) CheckWindow(window);
  for (const std::string& name : truth_names_) {
    const auto found = std::find(predicted_names.begin(), predicted_names.end(), name);
    predicted_index_.push_back(found == predicted_names.end() ? -1 : found - predicted_names.begin());
  }
  scopes_.assign(1 + windows_.size(), std::vector<ErrorSums>(truth_names_.size()));
  active_.reserve(scopes_.size());
  pooled_.assign(scopes_.size(), ErrorSums());
}

void AngleErrorAccumulator::Add(std::chrono::microseconds truth_time,
                                const std::vector<std::optional<double>>& truth_values,
                                const std::vector<std::optional<double>>* matched_values) {
  THROW_CHECK_EQ(
      truth_values.size(), truth_names_.size(), "AngleErrorAccumulator: one truth value per truth angle");
  if (matched_values != nullptr) {
    THROW_CHECK_EQ(matched_values->size(),
                   num_predicted_,
                   "AngleErrorAccumulator: one matched value per predicted angle");
  }
  active_.clear();
  active_.push_back(0);
  for (std::size_t w = 0; w < windows_.size(); ++w) {
    if (InWindow(truth_time, windows_[w])) active_.push_back(1 + w);
  }
  for (std::size_t a = 0; a < truth_names_.size(); ++a) {
    if (!truth_values[a]) continue;
    for (const std::size_t s : active_) {
      ++scopes_[s][a].num_truth;
      ++pooled_[s].num_truth;
    }
    if (matched_values == nullptr || predicted_index_[a] < 0) continue;
    const std::optional<double>& value = (*matched_values)[static_cast<std::size_t>(predicted_index_[a])];
    if (!value) continue;
    const double error = std::abs(*value - *truth_values[a]);
    for (const std::size_t s : active_) {
      scopes_[s][a].Add(error);
      pooled_[s].Add(error);
    }
  }
}

AngleErrorSummary AngleErrorAccumulator::Summary(std::size_t scope, std::string name) const {
  const std::vector<ErrorSums>& per_angle = scopes_[scope];
  AngleErrorSummary summary;
  summary.name = std::move(name);
  for (std::size_t a = 0; a < truth_names_.size(); ++a)
    summary.per_angle.push_back(ToAngleStats(truth_names_[a], per_angle[a]));
  // Pooled sample by sample, each sample's angles in order (bounded memory; the whole-series functions
  // pool the same way).
  summary.overall = ToAngleStats("all", pooled_[scope]);
  return summary;
}

AngleErrorSummary AngleErrorAccumulator::All() const { return Summary(0, "all"); }

std::vector<AngleErrorSummary> AngleErrorAccumulator::Phases() const {
  std::vector<AngleErrorSummary> out;
  out.reserve(windows_.size());
  for (std::size_t w = 0; w < windows_.size(); ++w) out.push_back(Summary(1 + w, windows_[w].name));
  return out;
}

namespace {

// Feeds `accumulator` every truth sample (in the series' order) with its whole-series match; with
// `window`, only the samples inside it.
void AccumulateAngleError(const AngleSeries& predicted,
                          const AngleSeries& truth,
                          const AngleErrorOptions& options,
                          const std::optional<PhaseWindow>& window,
                          AngleErrorAccumulator* accumulator) {
  const std::vector<std::optional<std::size_t>> match =
      MatchNearest(truth.timestamps, predicted.timestamps, options.match_tolerance);
  std::vector<std::optional<double>> truth_values(truth.names.size());
  std::vector<std::optional<double>> matched_values(predicted.names.size());
  for (std::size_t i = 0; i < truth.timestamps.size(); ++i) {
    if (!InWindow(truth.timestamps[i], window)) continue;
    for (std::size_t a = 0; a < truth.names.size(); ++a) truth_values[a] = truth.values_deg[a][i];
    if (match[i]) {
      for (std::size_t a = 0; a < predicted.names.size(); ++a)
        matched_values[a] = predicted.values_deg[a][*match[i]];
    }
    accumulator->Add(truth.timestamps[i], truth_values, match[i] ? &matched_values : nullptr);
  }
}

}  // namespace

AngleErrorSummary ComputeAngleError(const AngleSeries& predicted,
                                    const AngleSeries& truth,
                                    const AngleErrorOptions& options,
                                    const std::optional<PhaseWindow>& window) {
  options.Check();
  predicted.Check();
  truth.Check();
  CheckWindow(window);
  std::vector<PhaseWindow> windows;
  if (window) windows.push_back(*window);
  AngleErrorAccumulator accumulator(truth.names, predicted.names, options, std::move(windows));
  AccumulateAngleError(predicted, truth, options, window, &accumulator);
  return window ? accumulator.Phases().front() : accumulator.All();
}

std::vector<AngleErrorSummary> ComputeAngleErrorPerPhase(const AngleSeries& predicted,
                                                         const AngleSeries& truth,
                                                         const std::vector<PhaseWindow>& windows,
                                                         const AngleErrorOptions& options) {
  if (windows.empty()) return {};  // as before: nothing to compute, nothing checked
  options.Check();
  predicted.Check();
  truth.Check();
  AngleErrorAccumulator accumulator(truth.names, predicted.names, options, windows);
  AccumulateAngleError(predicted, truth, options, std::nullopt, &accumulator);
  return accumulator.Phases();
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
