#include "kinmocap/eval/quality.h"

#include "kinmocap/eval/people_metrics.h"
#include "kinmocap/fusion/body_selection.h"
#include "kinmocap/util/check.h"
#include "kinmocap/util/statistics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <numeric>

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

TrackSample SampleOfFrame(const BodyFrame& frame, Confidence min_confidence) {
  TrackSample sample;
  sample.time_us = static_cast<double>(frame.device_timestamp.count());
  const std::optional<std::size_t> b = SelectMostConfidentBody(frame.bodies, min_confidence);
  if (!b) return sample;
  const Body& body = frame.bodies[*b];
  sample.present = true;
  sample.id = body.id;
  for (int j = 0; j < kNumJoints; ++j) {
    sample.position[j] = body.joints[j].position_mm.cast<double>();
    sample.confidence[j] = body.joints[j].confidence;
  }
  return sample;
}

TrackSample SampleOfFrame(const FusedFrame& frame, Confidence min_confidence) {
  TrackSample sample;
  sample.time_us = static_cast<double>(frame.timestamp.count());
  const FusedBody* best = nullptr;
  int best_count = 0;
  for (const FusedBody& body : frame.bodies) {
    int count = 0;
    for (const FusedJoint& joint : body.joints) count += joint.confidence >= min_confidence ? 1 : 0;
    if (count > best_count) {
      best = &body;
      best_count = count;
    }
  }
  if (!best) return sample;
  sample.present = true;
  sample.id = best->person_id;
  for (int j = 0; j < kNumJoints; ++j) {
    sample.position[j] = best->joints[j].position_mm.cast<double>();
    sample.confidence[j] = best->joints[j].confidence;
  }
  return sample;
}

std::vector<TrackSample> TrackFromStream(const DeviceStream& stream, Confidence min_confidence) {
  std::vector<TrackSample> track;
  track.reserve(stream.frames.size());
  for (const BodyFrame& frame : stream.frames) track.push_back(SampleOfFrame(frame, min_confidence));
  std::stable_sort(track.begin(), track.end(), [](const TrackSample& a, const TrackSample& b) {
    return a.time_us < b.time_us;
  });
  return track;
}

std::vector<TrackSample> TrackFromFused(const std::vector<FusedFrame>& frames, Confidence min_confidence) {
  std::vector<TrackSample> track;
  track.reserve(frames.size());
  for (const FusedFrame& frame : frames) track.push_back(SampleOfFrame(frame, min_confidence));
  std::stable_sort(track.begin(), track.end(), [](const TrackSample& a, const TrackSample& b) {
    return a.time_us < b.time_us;
  });
  return track;
}

// Sums, maximum and a bounded sample of one residual series (exact median up to the sample's capacity).
struct ResidualSeries {
  explicit ResidualSeries(std::size_t capacity) : sample(capacity) {}
  void Add(double v) {
    sum += v;
    sum_squares += v * v;
    max_mm = std::max(max_mm, v);
    sample.Add(v);
  }
  ResidualStats Stats() const {
    ResidualStats out;
    out.samples = sample.count();
    if (out.samples == 0) return out;
    const double n = static_cast<double>(out.samples);
    out.mean_mm = sum / n;
    out.rms_mm = std::sqrt(sum_squares / n);
    out.max_mm = max_mm;
    out.median_mm = sample.Median();
    return out;
  }
  double sum = 0.0;
  double sum_squares = 0.0;
  double max_mm = 0.0;
  BoundedSample sample;
};

// Constants of the least-squares quadratic on t = -w..w: b = sum t p / S2, c = sum (t^2 - m) p / S4.
struct QuadraticFit {
  explicit QuadraticFit(int w) {
    for (int t = -w; t <= w; ++t) s2 += t * t;
    m = s2 / (2 * w + 1);
    for (int t = -w; t <= w; ++t) s4 += (t * t - m) * (t * t - m);
  }
  double s2 = 0.0, m = 0.0, s4 = 0.0;
};

// The median of the positive spacings of sorted times; nullopt when there is none.
std::optional<double> MedianPositiveSpacing(const std::vector<double>& times_us) {
  std::vector<double> spacings;
  for (std::size_t k = 1; k < times_us.size(); ++k) {
    const double dt = times_us[k] - times_us[k - 1];
    if (dt > 0) spacings.push_back(dt);
  }
  if (spacings.empty()) return std::nullopt;
  return Median(spacings);
}

}  // namespace

// Bone lengths, confidence counts and jitter of one track, fed one sample at a time in time order;
// memory: the jitter window (2w + 1 samples) and a bounded sample of the jitter values.
struct StreamQualityAccumulator::Impl {
  Impl(const QualityOptions& o, std::optional<double> median_spacing_us)
      : options(o), fit(o.still_half_window_frames), jitter_values(kJitterSampleCapacity) {
    jitter_enabled = median_spacing_us.has_value();
    if (median_spacing_us) max_gap_us = options.max_frame_gap * *median_spacing_us;
  }

  static constexpr std::size_t kJitterSampleCapacity = std::size_t{1} << 16;

  void Add(const TrackSample& sample) {
    AddBones(sample);
    AddConfidence(sample);
    AddJitter(sample);
  }

  // Stage: bone-length sums.
  void AddBones(const TrackSample& sample) {
    if (!sample.present) return;
    for (std::size_t b = 0; b < Bones().size(); ++b) {
      const Bone bone = Bones()[b];
      if (sample.confidence[Index(bone.parent)] < options.min_confidence ||
          sample.confidence[Index(bone.child)] < options.min_confidence) {
        continue;
      }
      const double length = (sample.position[Index(bone.parent)] - sample.position[Index(bone.child)]).norm();
      bone_sum[b] += length;
      bone_sum_squares[b] += length * length;
      ++bone_samples[b];
    }
  }

  // Stage: confidence counts.
  void AddConfidence(const TrackSample& sample) {
    ++confidence.frames;
    if (!sample.present) return;
    ++confidence.frames_with_body;
    for (const Confidence c : sample.confidence) {
      ++confidence.joints_by_confidence[static_cast<int>(c)];
      medium += c >= Confidence::kMedium ? 1 : 0;
    }
  }

  // Stage: the stillness window centred on the sample w frames back.
  void AddJitter(const TrackSample& sample) {
    if (!jitter_enabled) return;
    const int w = options.still_half_window_frames;
    window.push_back(sample);
    if (static_cast<int>(window.size()) > 2 * w + 1) window.pop_front();
    if (static_cast<int>(window.size()) < 2 * w + 1) return;
    const TrackSample& centre = window[w];
    for (int i = 0; i <= 2 * w; ++i) {
      const bool ok = window[i].present && window[i].id == centre.id &&
                      (i == 0 || (window[i].time_us - window[i - 1].time_us > 0 &&
                                  window[i].time_us - window[i - 1].time_us <= max_gap_us));
      if (!ok) return;
    }
    for (int j = 0; j < kNumJoints; ++j) {
      bool joint_ok = true;
      for (int i = 0; i <= 2 * w && joint_ok; ++i)
        joint_ok = window[i].confidence[j] >= options.min_confidence;
      if (!joint_ok) continue;
      Eigen::Vector3d b = Eigen::Vector3d::Zero();
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (int t = -w; t <= w; ++t) {
        const Eigen::Vector3d& p = window[w + t].position[j];
        b += t * p;
        c += (t * t - fit.m) * p;
      }
      b /= fit.s2;
      c /= fit.s4;
      ++jitter_candidates;
      if (b.norm() > options.still_max_speed_mm_per_frame ||
          2.0 * c.norm() > options.still_max_acceleration_mm_per_frame2) {
        continue;
      }
      const double value =
          (window[w + 1].position[j] - 2.0 * centre.position[j] + window[w - 1].position[j]).norm();
      jitter_sum += value;
      jitter_values.Add(value);
    }
  }

  BoneLengthReport BonesResult() const {
    BoneLengthReport report;
    std::vector<double> cvs;
    for (std::size_t b = 0; b < Bones().size(); ++b) {
      BoneLengthStats& stats = report.bones[b];
      stats.bone = Bones()[b];
      stats.samples = bone_samples[b];
      if (stats.samples == 0) continue;
      const double n = static_cast<double>(stats.samples);
      stats.mean_mm = bone_sum[b] / n;
      stats.std_mm = std::sqrt(std::max(0.0, bone_sum_squares[b] / n - stats.mean_mm * stats.mean_mm));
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

  ConfidenceStats ConfidenceResult() const {
    ConfidenceStats stats = confidence;
    stats.joints = stats.frames_with_body * kNumJoints;
    if (stats.joints > 0)
      stats.fraction_medium = static_cast<double>(medium) / static_cast<double>(stats.joints);
    return stats;
  }

  JitterStats JitterResult() const {
    JitterStats stats;
    stats.candidates = jitter_candidates;
    stats.samples = jitter_values.count();
    if (stats.candidates > 0) {
      stats.still_fraction = static_cast<double>(stats.samples) / static_cast<double>(stats.candidates);
    }
    if (stats.samples > 0) {
      stats.mean_mm_per_frame2 = jitter_sum / static_cast<double>(stats.samples);
      stats.median_mm_per_frame2 = jitter_values.Median();
    }
    return stats;
  }

  QualityOptions options;
  QuadraticFit fit;
  std::array<double, kNumJoints - 1> bone_sum{}, bone_sum_squares{};
  std::array<std::int64_t, kNumJoints - 1> bone_samples{};
  ConfidenceStats confidence;
  std::int64_t medium = 0;
  bool jitter_enabled = false;
  double max_gap_us = 0.0;
  std::deque<TrackSample> window;
  std::int64_t jitter_candidates = 0;
  double jitter_sum = 0.0;
  BoundedSample jitter_values;
};

StreamQualityAccumulator::StreamQualityAccumulator(const QualityOptions& options,
                                                   std::optional<double> median_spacing_us) {
  options.Check();
  impl_ = std::make_unique<Impl>(options, median_spacing_us);
}
StreamQualityAccumulator::~StreamQualityAccumulator() = default;
StreamQualityAccumulator::StreamQualityAccumulator(StreamQualityAccumulator&&) noexcept = default;
StreamQualityAccumulator& StreamQualityAccumulator::operator=(StreamQualityAccumulator&&) noexcept = default;

void StreamQualityAccumulator::Add(const BodyFrame& frame) {
  impl_->Add(SampleOfFrame(frame, impl_->options.min_confidence));
}
void StreamQualityAccumulator::Add(const FusedFrame& frame) {
  impl_->Add(SampleOfFrame(frame, impl_->options.min_confidence));
}
StreamQuality StreamQualityAccumulator::Result() const {
  return {impl_->BonesResult(), impl_->ConfidenceResult(), impl_->JitterResult()};
}

std::optional<double> MedianFrameSpacingUs(const std::vector<std::int64_t>& sorted_times_us) {
  std::vector<double> times(sorted_times_us.begin(), sorted_times_us.end());
  return MedianPositiveSpacing(times);
}

namespace {

// Every measure of a whole track (sorted by time), through the streaming accumulator.
StreamQuality QualityOfTrack(const std::vector<TrackSample>& track, const QualityOptions& options) {
  std::vector<double> times;
  times.reserve(track.size());
  for (const TrackSample& sample : track) times.push_back(sample.time_us);
  StreamQualityAccumulator::Impl accumulator(options, MedianPositiveSpacing(times));
  for (const TrackSample& sample : track) accumulator.Add(sample);
  return {accumulator.BonesResult(), accumulator.ConfidenceResult(), accumulator.JitterResult()};
}

std::string Format(const char* format, double a, double b = 0.0, double c = 0.0, double d = 0.0) {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), format, a, b, c, d);
  return buffer;
}

std::string StreamLine(const std::string& label, const StreamQuality& quality) {
  return label +
         Format(": MEDIUM %.1f %% of joints (%.0f frames with a body of %.0f)",
                100.0 * quality.confidence.fraction_medium,
                static_cast<double>(quality.confidence.frames_with_body),
                static_cast<double>(quality.confidence.frames)) +
         Format("; bone-length CV mean %.4f, median %.4f over %.0f bones",
                quality.bones.mean_cv,
                quality.bones.median_cv,
                quality.bones.bones_used) +
         Format("; jitter %.2f mm/frame^2 (median %.2f) over %.0f still joint samples",
                quality.jitter.mean_mm_per_frame2,
                quality.jitter.median_mm_per_frame2,
                static_cast<double>(quality.jitter.samples)) +
         Format(" (%.1f %% of %.0f)",
                100.0 * quality.jitter.still_fraction,
                static_cast<double>(quality.jitter.candidates));
}

}  // namespace

void QualityOptions::Check() const {
  THROW_CHECK_GE(static_cast<int>(min_confidence),
                 static_cast<int>(Confidence::kLow),
                 "min_confidence must be LOW..HIGH");
  THROW_CHECK_GE(min_bone_samples, 2, "min_bone_samples must be >= 2");
  THROW_CHECK_GE(still_half_window_frames, 2, "still_half_window_frames must be in 2..30");
  THROW_CHECK_LE(still_half_window_frames, 30, "still_half_window_frames must be in 2..30");
  THROW_CHECK_GT(still_max_speed_mm_per_frame, 0.0, "still_max_speed_mm_per_frame must be positive");
  THROW_CHECK_GT(
      still_max_acceleration_mm_per_frame2, 0.0, "still_max_acceleration_mm_per_frame2 must be positive");
  THROW_CHECK_GE(max_frame_gap, 1.0, "max_frame_gap must be >= 1");
}

struct ResidualAccumulator::Impl {
  Impl(int devices, const QualityOptions& o) : num_devices(devices), options(o) {
    report.devices.resize(static_cast<std::size_t>(devices));
    for (int d = 0; d < devices; ++d) {
      overall.emplace_back(kOverallCapacity);
      per_joint.emplace_back();
      for (int j = 0; j < kNumJoints; ++j) per_joint.back().emplace_back(kPerJointCapacity);
    }
  }
  // Exact medians up to 2^16 pairs per device and 2^12 per joint (≈ 1 minute of one person at
  // 30 fps); longer takes use a uniform subsample of that size for the median only.
  static constexpr std::size_t kOverallCapacity = std::size_t{1} << 16;
  static constexpr std::size_t kPerJointCapacity = std::size_t{1} << 12;

  int num_devices;
  QualityOptions options;
  CalibrationResidualReport report;
  std::vector<ResidualSeries> overall;
  std::vector<std::vector<ResidualSeries>> per_joint;
};

ResidualAccumulator::ResidualAccumulator(int num_devices, const QualityOptions& options) {
  options.Check();
  impl_ = std::make_unique<Impl>(num_devices, options);
}
ResidualAccumulator::~ResidualAccumulator() = default;
ResidualAccumulator::ResidualAccumulator(ResidualAccumulator&&) noexcept = default;
ResidualAccumulator& ResidualAccumulator::operator=(ResidualAccumulator&&) noexcept = default;

void ResidualAccumulator::AddSet(const std::vector<const BodyFrame*>& frames,
                                 const std::vector<Rigid3d>& common_from_device) {
  Impl& a = *impl_;
  const int num_devices = a.num_devices;
  THROW_CHECK_EQ(frames.size(), static_cast<std::size_t>(num_devices), "a set needs one entry per stream");
  THROW_CHECK_EQ(common_from_device.size(), frames.size(), "one transform per stream");
  const QualityOptions& options = a.options;
  CalibrationResidualReport& report = a.report;
  ++report.sets_evaluated;
  const BodySelection selection = SelectOneBodyPerDevice(frames, common_from_device, options.min_confidence);
  if (num_devices == 0 || !selection.body_index[0]) return;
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
        const Eigen::Vector3d p = common_from_device[0] * reference.joints[j].position_mm.cast<double>();
        const Eigen::Vector3d q = common_from_device[d] * body.joints[j].position_mm.cast<double>();
        out.emplace_back(j, (p - q).norm());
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
      a.overall[d].Add(v);
      a.per_joint[d][j].Add(v);
    }
  }
}

CalibrationResidualReport ResidualAccumulator::Result() const {
  CalibrationResidualReport report = impl_->report;
  for (int d = 0; d < impl_->num_devices; ++d) {
    report.devices[d].overall = impl_->overall[d].Stats();
    for (int j = 0; j < kNumJoints; ++j) report.devices[d].per_joint[j] = impl_->per_joint[d][j].Stats();
  }
  return report;
}

CalibrationResidualReport CalibrationResidual(const std::vector<DeviceStream>& streams,
                                              const std::vector<SyncedSet>& sets,
                                              const std::vector<Rigid3d>& common_from_device,
                                              const std::vector<std::size_t>& set_indices,
                                              const QualityOptions& options) {
  options.Check();
  THROW_CHECK_EQ(common_from_device.size(), streams.size(), "one transform per stream");
  const int num_devices = static_cast<int>(streams.size());
  ResidualAccumulator accumulator(num_devices, options);
  std::vector<std::size_t> indices = set_indices;
  if (indices.empty()) {
    indices.resize(sets.size());
    std::iota(indices.begin(), indices.end(), std::size_t{0});
  }
  for (const std::size_t s : indices) {
    THROW_CHECK_LT(s, sets.size(), "set index out of range");
    const SyncedSet& set = sets[s];
    THROW_CHECK_EQ(set.frame_index.size(), streams.size(), "a set needs one entry per stream");
    std::vector<const BodyFrame*> frames(streams.size(), nullptr);
    for (int d = 0; d < num_devices; ++d) {
      if (!set.frame_index[d]) continue;
      THROW_CHECK_LT(*set.frame_index[d], streams[d].frames.size(), "frame index out of range");
      frames[d] = &streams[d].frames[*set.frame_index[d]];
    }
    accumulator.AddSet(frames, common_from_device);
  }
  return accumulator.Result();
}

BoneLengthReport MeasureBoneLengthVariation(const DeviceStream& stream, const QualityOptions& options) {
  options.Check();
  return QualityOfTrack(TrackFromStream(stream, options.min_confidence), options).bones;
}

BoneLengthReport MeasureBoneLengthVariation(const std::vector<FusedFrame>& frames,
                                            const QualityOptions& options) {
  options.Check();
  return QualityOfTrack(TrackFromFused(frames, options.min_confidence), options).bones;
}

ConfidenceStats ConfidenceFractions(const DeviceStream& stream, const QualityOptions& options) {
  options.Check();
  return QualityOfTrack(TrackFromStream(stream, options.min_confidence), options).confidence;
}

ConfidenceStats ConfidenceFractions(const std::vector<FusedFrame>& frames, const QualityOptions& options) {
  options.Check();
  return QualityOfTrack(TrackFromFused(frames, options.min_confidence), options).confidence;
}

JitterStats Jitter(const DeviceStream& stream, const QualityOptions& options) {
  options.Check();
  return QualityOfTrack(TrackFromStream(stream, options.min_confidence), options).jitter;
}

JitterStats Jitter(const std::vector<FusedFrame>& frames, const QualityOptions& options) {
  options.Check();
  return QualityOfTrack(TrackFromFused(frames, options.min_confidence), options).jitter;
}

StreamQuality EvaluateStreamQuality(const DeviceStream& stream, const QualityOptions& options) {
  options.Check();
  return QualityOfTrack(TrackFromStream(stream, options.min_confidence), options);
}

StreamQuality EvaluateStreamQuality(const std::vector<FusedFrame>& frames, const QualityOptions& options) {
  options.Check();
  return QualityOfTrack(TrackFromFused(frames, options.min_confidence), options);
}

QualityReport EvaluateQuality(const std::vector<DeviceStream>& streams,
                              const std::vector<SyncedSet>& sets,
                              const std::vector<Rigid3d>& common_from_device,
                              const std::vector<std::size_t>& set_indices,
                              const std::vector<FusedFrame>* fused,
                              const QualityOptions& options) {
  QualityReport report;
  report.residual = CalibrationResidual(streams, sets, common_from_device, set_indices, options);
  for (const DeviceStream& stream : streams) report.devices.push_back(EvaluateStreamQuality(stream, options));
  if (fused != nullptr) report.fused = EvaluateStreamQuality(*fused, options);
  return report;
}

std::vector<std::pair<std::string, double>> JointGroupMedianResidualsMm(const DeviceResidual& residual) {
  std::array<std::vector<double>, kNumJointGroups> medians;
  for (int j = 0; j < kNumJoints; ++j) {
    const ResidualStats& stats = residual.per_joint[static_cast<std::size_t>(j)];
    if (stats.samples > 0)
      medians[static_cast<std::size_t>(GroupOf(JointFromIndex(j)))].push_back(stats.median_mm);
  }
  std::vector<std::pair<std::string, double>> out;
  for (int g = 0; g < kNumJointGroups; ++g) {
    std::vector<double>& values = medians[static_cast<std::size_t>(g)];
    if (values.empty()) continue;
    out.emplace_back(std::string(JointGroupName(static_cast<JointGroup>(g))), Median(std::move(values)));
  }
  return out;
}

std::vector<std::string> FormatQualityReport(const QualityReport& report) {
  std::vector<std::string> lines;
  for (std::size_t d = 0; d < report.residual.devices.size(); ++d) {
    if (static_cast<int>(d) == report.residual.reference_device) continue;
    const DeviceResidual& residual = report.residual.devices[d];
    lines.push_back("calibration residual device " + std::to_string(d) + " vs device " +
                    std::to_string(report.residual.reference_device) +
                    Format(": RMS %.1f mm, median %.1f mm, max %.1f mm",
                           residual.overall.rms_mm,
                           residual.overall.median_mm,
                           residual.overall.max_mm) +
                    Format(" over %.0f joint pairs in %.0f of %.0f sets",
                           static_cast<double>(residual.overall.samples),
                           residual.sets_used,
                           report.residual.sets_evaluated) +
                    (residual.sets_mirror_swapped > 0
                         ? Format(" (%.0f scored mirror-swapped)", residual.sets_mirror_swapped)
                         : std::string()));
    // Per joint group (where the devices disagree: the trunk little, hands and feet most, on real trackers).
    std::string groups;
    for (const auto& [name, median_mm] : JointGroupMedianResidualsMm(residual)) {
      groups += (groups.empty() ? "" : ", ") + name + Format(" %.1f", median_mm);
    }
    if (!groups.empty()) lines.push_back("  median residual by joint group (mm): " + groups);
  }
  for (std::size_t d = 0; d < report.devices.size(); ++d) {
    lines.push_back(StreamLine("device " + std::to_string(d), report.devices[d]));
  }
  if (report.fused) lines.push_back(StreamLine("fused", *report.fused));
  return lines;
}

}  // namespace kinmocap
