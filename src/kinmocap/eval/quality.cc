#include "kinmocap/eval/quality.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>

#include "kinmocap/fusion/body_selection.h"
#include "kinmocap/util/check.h"
#include "kinmocap/util/statistics.h"

namespace kinmocap {
namespace {

// One followed body per frame, in time order.
struct TrackSample {
  double time_us = 0.0;
  bool present = false;
  std::uint32_t id = 0;
  std::array<Eigen::Vector3d, kNumJoints> position{};
  std::array<Confidence, kNumJoints> confidence{};
};

std::vector<TrackSample> TrackFromStream(const DeviceStream& stream, Confidence min_confidence) {
  std::vector<TrackSample> track(stream.frames.size());
  for (std::size_t f = 0; f < stream.frames.size(); ++f) {
    const BodyFrame& frame = stream.frames[f];
    TrackSample& sample = track[f];
    sample.time_us = static_cast<double>(frame.device_timestamp.count());
    const std::optional<std::size_t> b = SelectMostConfidentBody(frame.bodies, min_confidence);
    if (!b) continue;
    const Body& body = frame.bodies[*b];
    sample.present = true;
    sample.id = body.id;
    for (int j = 0; j < kNumJoints; ++j) {
      sample.position[j] = body.joints[j].position_mm.cast<double>();
      sample.confidence[j] = body.joints[j].confidence;
    }
  }
  std::stable_sort(track.begin(), track.end(),
                   [](const TrackSample& a, const TrackSample& b) { return a.time_us < b.time_us; });
  return track;
}

std::vector<TrackSample> TrackFromFused(const std::vector<FusedFrame>& frames, Confidence min_confidence) {
  std::vector<TrackSample> track(frames.size());
  for (std::size_t f = 0; f < frames.size(); ++f) {
    TrackSample& sample = track[f];
    sample.time_us = static_cast<double>(frames[f].timestamp.count());
    const FusedBody* best = nullptr;
    int best_count = 0;
    for (const FusedBody& body : frames[f].bodies) {
      int count = 0;
      for (const FusedJoint& joint : body.joints) count += joint.confidence >= min_confidence ? 1 : 0;
      if (count > best_count) {
        best = &body;
        best_count = count;
      }
    }
    if (!best) continue;
    sample.present = true;
    sample.id = best->person_id;
    for (int j = 0; j < kNumJoints; ++j) {
      sample.position[j] = best->joints[j].position_mm.cast<double>();
      sample.confidence[j] = best->joints[j].confidence;
    }
  }
  std::stable_sort(track.begin(), track.end(),
                   [](const TrackSample& a, const TrackSample& b) { return a.time_us < b.time_us; });
  return track;
}

ResidualStats Stats(const std::vector<double>& values) {
  ResidualStats out;
  out.samples = static_cast<std::int64_t>(values.size());
  if (values.empty()) return out;
  double sum = 0.0;
  double sum_squares = 0.0;
  for (const double v : values) {
    sum += v;
    sum_squares += v * v;
    out.max_mm = std::max(out.max_mm, v);
  }
  const double n = static_cast<double>(values.size());
  out.mean_mm = sum / n;
  out.rms_mm = std::sqrt(sum_squares / n);
  out.median_mm = Median(values);
  return out;
}

BoneLengthReport BonesOfTrack(const std::vector<TrackSample>& track, const QualityOptions& options) {
  BoneLengthReport report;
  std::vector<double> cvs;
  for (std::size_t b = 0; b < Bones().size(); ++b) {
    const Bone bone = Bones()[b];
    BoneLengthStats& stats = report.bones[b];
    stats.bone = bone;
    double sum = 0.0;
    double sum_squares = 0.0;
    for (const TrackSample& sample : track) {
      if (!sample.present || sample.confidence[Index(bone.parent)] < options.min_confidence ||
          sample.confidence[Index(bone.child)] < options.min_confidence) {
        continue;
      }
      const double length = (sample.position[Index(bone.parent)] - sample.position[Index(bone.child)]).norm();
      sum += length;
      sum_squares += length * length;
      ++stats.samples;
    }
    if (stats.samples == 0) continue;
    const double n = static_cast<double>(stats.samples);
    stats.mean_mm = sum / n;
    stats.std_mm = std::sqrt(std::max(0.0, sum_squares / n - stats.mean_mm * stats.mean_mm));
    stats.cv = stats.mean_mm > 0.0 ? stats.std_mm / stats.mean_mm : 0.0;
    if (stats.samples >= options.min_bone_samples) cvs.push_back(stats.cv);
  }
  report.bones_used = static_cast<int>(cvs.size());
  if (!cvs.empty()) {
    report.mean_cv = std::accumulate(cvs.begin(), cvs.end(), 0.0) / static_cast<double>(cvs.size());
    report.median_cv = Median(cvs);
  }
  return report;
}

ConfidenceStats ConfidenceOfTrack(const std::vector<TrackSample>& track) {
  ConfidenceStats stats;
  stats.frames = static_cast<std::int64_t>(track.size());
  std::int64_t medium = 0;
  for (const TrackSample& sample : track) {
    if (!sample.present) continue;
    ++stats.frames_with_body;
    for (const Confidence c : sample.confidence) {
      ++stats.joints_by_confidence[static_cast<int>(c)];
      medium += c >= Confidence::kMedium ? 1 : 0;
    }
  }
  stats.joints = stats.frames_with_body * kNumJoints;
  if (stats.joints > 0) stats.fraction_medium = static_cast<double>(medium) / static_cast<double>(stats.joints);
  return stats;
}

JitterStats JitterOfTrack(const std::vector<TrackSample>& track, const QualityOptions& options) {
  JitterStats stats;
  const int w = options.still_half_window_frames;
  const int n = static_cast<int>(track.size());
  if (n < 2 * w + 1) return stats;
  std::vector<double> spacings;
  for (int k = 1; k < n; ++k) {
    const double dt = track[k].time_us - track[k - 1].time_us;
    if (dt > 0) spacings.push_back(dt);
  }
  if (spacings.empty()) return stats;
  const double max_gap_us = options.max_frame_gap * Median(spacings);
  // Least-squares quadratic on t = -w..w: b = sum t p / S2, c = sum (t^2 - m) p / S4.
  double s2 = 0.0;
  for (int t = -w; t <= w; ++t) s2 += t * t;
  const double m = s2 / (2 * w + 1);
  double s4 = 0.0;
  for (int t = -w; t <= w; ++t) s4 += (t * t - m) * (t * t - m);
  std::vector<double> values;
  for (int k = w; k + w < n; ++k) {
    bool window_ok = true;
    for (int i = k - w; i <= k + w && window_ok; ++i) {
      window_ok = track[i].present && track[i].id == track[k].id &&
                  (i == k - w || (track[i].time_us - track[i - 1].time_us > 0 &&
                                  track[i].time_us - track[i - 1].time_us <= max_gap_us));
    }
    if (!window_ok) continue;
    for (int j = 0; j < kNumJoints; ++j) {
      bool joint_ok = true;
      for (int i = k - w; i <= k + w && joint_ok; ++i) joint_ok = track[i].confidence[j] >= options.min_confidence;
      if (!joint_ok) continue;
      Eigen::Vector3d b = Eigen::Vector3d::Zero();
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (int t = -w; t <= w; ++t) {
        const Eigen::Vector3d& p = track[k + t].position[j];
        b += t * p;
        c += (t * t - m) * p;
      }
      b /= s2;
      c /= s4;
      ++stats.candidates;
      if (b.norm() > options.still_max_speed_mm_per_frame ||
          2.0 * c.norm() > options.still_max_acceleration_mm_per_frame2) {
        continue;
      }
      values.push_back((track[k + 1].position[j] - 2.0 * track[k].position[j] + track[k - 1].position[j]).norm());
    }
  }
  stats.samples = static_cast<std::int64_t>(values.size());
  if (stats.candidates > 0) stats.still_fraction = static_cast<double>(stats.samples) / static_cast<double>(stats.candidates);
  if (!values.empty()) {
    stats.mean_mm_per_frame2 = std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
    stats.median_mm_per_frame2 = Median(values);
  }
  return stats;
}

std::string Format(const char* format, double a, double b = 0.0, double c = 0.0, double d = 0.0) {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), format, a, b, c, d);
  return buffer;
}

std::string StreamLine(const std::string& label, const StreamQuality& quality) {
  return label + Format(": MEDIUM %.1f %% of joints (%.0f frames with a body of %.0f)",
                        100.0 * quality.confidence.fraction_medium,
                        static_cast<double>(quality.confidence.frames_with_body),
                        static_cast<double>(quality.confidence.frames)) +
         Format("; bone-length CV mean %.4f, median %.4f over %.0f bones", quality.bones.mean_cv,
                quality.bones.median_cv, quality.bones.bones_used) +
         Format("; jitter %.2f mm/frame^2 (median %.2f) over %.0f still joint samples", quality.jitter.mean_mm_per_frame2,
                quality.jitter.median_mm_per_frame2, static_cast<double>(quality.jitter.samples)) +
         Format(" (%.1f %% of %.0f)", 100.0 * quality.jitter.still_fraction, static_cast<double>(quality.jitter.candidates));
}

}  // namespace

void QualityOptions::Check() const {
  THROW_CHECK_GE(static_cast<int>(min_confidence), static_cast<int>(Confidence::kLow), "min_confidence must be LOW..HIGH");
  THROW_CHECK_GE(min_bone_samples, 2, "min_bone_samples must be >= 2");
  THROW_CHECK_GE(still_half_window_frames, 2, "still_half_window_frames must be in 2..30");
  THROW_CHECK_LE(still_half_window_frames, 30, "still_half_window_frames must be in 2..30");
  THROW_CHECK_GT(still_max_speed_mm_per_frame, 0.0, "still_max_speed_mm_per_frame must be positive");
  THROW_CHECK_GT(still_max_acceleration_mm_per_frame2, 0.0, "still_max_acceleration_mm_per_frame2 must be positive");
  THROW_CHECK_GE(max_frame_gap, 1.0, "max_frame_gap must be >= 1");
}

CalibrationResidualReport CalibrationResidual(const std::vector<DeviceStream>& streams,
                                              const std::vector<SyncedSet>& sets,
                                              const std::vector<Rigid3d>& common_from_device,
                                              const std::vector<std::size_t>& set_indices,
                                              const QualityOptions& options) {
  options.Check();
  THROW_CHECK_EQ(common_from_device.size(), streams.size(), "one transform per stream");
  const int num_devices = static_cast<int>(streams.size());
  CalibrationResidualReport report;
  report.devices.resize(streams.size());
  std::vector<std::vector<double>> overall(streams.size());
  std::vector<std::array<std::vector<double>, kNumJoints>> per_joint(streams.size());
  std::vector<std::size_t> indices = set_indices;
  if (indices.empty()) {
    indices.resize(sets.size());
    std::iota(indices.begin(), indices.end(), std::size_t{0});
  }
  for (const std::size_t s : indices) {
    THROW_CHECK_LT(s, sets.size(), "set index out of range");
    const SyncedSet& set = sets[s];
    THROW_CHECK_EQ(set.frame_index.size(), streams.size(), "a set needs one entry per stream");
    ++report.sets_evaluated;
    std::vector<const BodyFrame*> frames(streams.size(), nullptr);
    for (int d = 0; d < num_devices; ++d) {
      if (!set.frame_index[d]) continue;
      THROW_CHECK_LT(*set.frame_index[d], streams[d].frames.size(), "frame index out of range");
      frames[d] = &streams[d].frames[*set.frame_index[d]];
    }
    const BodySelection selection = SelectOneBodyPerDevice(frames, common_from_device, options.min_confidence);
    if (num_devices == 0 || !selection.body_index[0]) continue;
    const Body& reference = frames[0]->bodies[*selection.body_index[0]];
    for (int d = 1; d < num_devices; ++d) {
      if (!selection.body_index[d]) continue;
      const Body& direct = frames[d]->bodies[*selection.body_index[d]];
      auto residuals = [&](const Body& body) {
        std::vector<std::pair<int, double>> out;
        for (int j = 0; j < kNumJoints; ++j) {
          if (reference.joints[j].confidence < options.min_confidence ||
              body.joints[j].confidence < options.min_confidence) {
            continue;
          }
          const Eigen::Vector3d a = common_from_device[0] * reference.joints[j].position_mm.cast<double>();
          const Eigen::Vector3d b = common_from_device[d] * body.joints[j].position_mm.cast<double>();
          out.emplace_back(j, (a - b).norm());
        }
        return out;
      };
      auto mean_square = [](const std::vector<std::pair<int, double>>& r) {
        double sum = 0.0;
        for (const auto& [j, v] : r) sum += v * v;
        return r.empty() ? std::numeric_limits<double>::infinity() : sum / static_cast<double>(r.size());
      };
      std::vector<std::pair<int, double>> chosen = residuals(direct);
      if (options.allow_mirror_swap) {
        std::vector<std::pair<int, double>> swapped = residuals(MirrorSwapBody(direct));
        if (mean_square(swapped) < mean_square(chosen)) {
          chosen = std::move(swapped);
          ++report.devices[d].sets_mirror_swapped;
        }
      }
      if (chosen.empty()) continue;
      ++report.devices[d].sets_used;
      for (const auto& [j, v] : chosen) {
        overall[d].push_back(v);
        per_joint[d][j].push_back(v);
      }
    }
  }
  for (int d = 0; d < num_devices; ++d) {
    report.devices[d].overall = Stats(overall[d]);
    for (int j = 0; j < kNumJoints; ++j) report.devices[d].per_joint[j] = Stats(per_joint[d][j]);
  }
  return report;
}

BoneLengthReport MeasureBoneLengthVariation(const DeviceStream& stream, const QualityOptions& options) {
  options.Check();
  return BonesOfTrack(TrackFromStream(stream, options.min_confidence), options);
}

BoneLengthReport MeasureBoneLengthVariation(const std::vector<FusedFrame>& frames, const QualityOptions& options) {
  options.Check();
  return BonesOfTrack(TrackFromFused(frames, options.min_confidence), options);
}

ConfidenceStats ConfidenceFractions(const DeviceStream& stream, const QualityOptions& options) {
  options.Check();
  return ConfidenceOfTrack(TrackFromStream(stream, options.min_confidence));
}

ConfidenceStats ConfidenceFractions(const std::vector<FusedFrame>& frames, const QualityOptions& options) {
  options.Check();
  return ConfidenceOfTrack(TrackFromFused(frames, options.min_confidence));
}

JitterStats Jitter(const DeviceStream& stream, const QualityOptions& options) {
  options.Check();
  return JitterOfTrack(TrackFromStream(stream, options.min_confidence), options);
}

JitterStats Jitter(const std::vector<FusedFrame>& frames, const QualityOptions& options) {
  options.Check();
  return JitterOfTrack(TrackFromFused(frames, options.min_confidence), options);
}

StreamQuality EvaluateStreamQuality(const DeviceStream& stream, const QualityOptions& options) {
  options.Check();
  const std::vector<TrackSample> track = TrackFromStream(stream, options.min_confidence);
  return {BonesOfTrack(track, options), ConfidenceOfTrack(track), JitterOfTrack(track, options)};
}

StreamQuality EvaluateStreamQuality(const std::vector<FusedFrame>& frames, const QualityOptions& options) {
  options.Check();
  const std::vector<TrackSample> track = TrackFromFused(frames, options.min_confidence);
  return {BonesOfTrack(track, options), ConfidenceOfTrack(track), JitterOfTrack(track, options)};
}

QualityReport EvaluateQuality(const std::vector<DeviceStream>& streams, const std::vector<SyncedSet>& sets,
                              const std::vector<Rigid3d>& common_from_device,
                              const std::vector<std::size_t>& set_indices, const std::vector<FusedFrame>* fused,
                              const QualityOptions& options) {
  QualityReport report;
  report.residual = CalibrationResidual(streams, sets, common_from_device, set_indices, options);
  for (const DeviceStream& stream : streams) report.devices.push_back(EvaluateStreamQuality(stream, options));
  if (fused != nullptr) report.fused = EvaluateStreamQuality(*fused, options);
  return report;
}

std::vector<std::string> FormatQualityReport(const QualityReport& report) {
  std::vector<std::string> lines;
  for (std::size_t d = 0; d < report.residual.devices.size(); ++d) {
    if (static_cast<int>(d) == report.residual.reference_device) continue;
    const DeviceResidual& residual = report.residual.devices[d];
    lines.push_back("calibration residual device " + std::to_string(d) + " vs device " +
                    std::to_string(report.residual.reference_device) +
                    Format(": RMS %.1f mm, median %.1f mm, max %.1f mm", residual.overall.rms_mm,
                           residual.overall.median_mm, residual.overall.max_mm) +
                    Format(" over %.0f joint pairs in %.0f of %.0f sets", static_cast<double>(residual.overall.samples),
                           residual.sets_used, report.residual.sets_evaluated) +
                    (residual.sets_mirror_swapped > 0
                         ? Format(" (%.0f scored mirror-swapped)", residual.sets_mirror_swapped)
                         : std::string()));
  }
  for (std::size_t d = 0; d < report.devices.size(); ++d) {
    lines.push_back(StreamLine("device " + std::to_string(d), report.devices[d]));
  }
  if (report.fused) lines.push_back(StreamLine("fused", *report.fused));
  return lines;
}

}  // namespace kinmocap
