#include "kinmocap/sync/clock_offset.h"

#include "kinmocap/sync/synchronizer.h"
#include "kinmocap/util/check.h"
#include "kinmocap/util/statistics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <utility>

namespace kinmocap {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;
// Motion signals: reference resampling step as a fraction of its frame period (the golden ratio
// conjugate, whose multiples spread evenly over the unit interval).
constexpr double kGridStepFraction = 0.6180339887498949;

std::string DeviceLabel(const std::vector<DeviceStream>& streams, int d) {
  std::string label = "device " + std::to_string(d);
  if (!streams[d].info.serial.empty()) label += " (" + streams[d].info.serial + ")";
  return label;
}

std::string Format(const char* format, double a, double b = 0.0, double c = 0.0, double d = 0.0) {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), format, a, b, c, d);
  return buffer;
}

double PeriodUs(const DeviceInfo& info) {
  THROW_CHECK_GT(info.fps, 0.0, "stream fps must be positive");
  return 1e6 / info.fps;
}

// Aligned times (µs, delays removed, no clock offset) of a stream's frames, ascending.
std::vector<std::int64_t> SortedAlignedTimes(const DeviceStream& stream) {
  std::vector<std::int64_t> times;
  times.reserve(stream.frames.size());
  for (const BodyFrame& frame : stream.frames)
    times.push_back(AlignedTimestampUs(stream.info, frame.device_timestamp));
  std::sort(times.begin(), times.end());
  return times;
}

// Wraps x into (-period/2, period/2].
double Wrap(double x, double period) {
  double y = std::fmod(x, period);
  if (y > period / 2) y -= period;
  if (y <= -period / 2) y += period;
  return y;
}

DeviceConstantOffset DetectOne(const std::vector<std::int64_t>& reference_times,
                               double period_us,
                               const DeviceStream& stream,
                               const ConstantOffsetOptions& options) {
  DeviceConstantOffset out;
  const std::vector<std::int64_t> times = SortedAlignedTimes(stream);
  if (times.empty() || reference_times.empty()) return out;
  std::vector<double> offsets;
  std::vector<double> at_us;
  const double lo = static_cast<double>(reference_times.front()) - period_us / 2;
  const double hi = static_cast<double>(reference_times.back()) + period_us / 2;
  for (const std::int64_t t : times) {
    if (static_cast<double>(t) < lo || static_cast<double>(t) > hi) continue;
    const auto it = std::lower_bound(reference_times.begin(), reference_times.end(), t);
    std::int64_t best = std::numeric_limits<std::int64_t>::max();
    if (it != reference_times.end()) best = *it - t;
    if (it != reference_times.begin() && t - *(it - 1) < std::llabs(best)) best = *(it - 1) - t;
    offsets.push_back(static_cast<double>(-best));  // this frame minus the nearest reference frame
    at_us.push_back(static_cast<double>(t));
  }
  out.pairs = static_cast<int>(offsets.size());
  out.overlap_fraction = static_cast<double>(offsets.size()) / static_cast<double>(times.size());
  if (out.pairs < options.min_pairs || out.overlap_fraction < options.min_overlap_fraction) return out;

  // Circular mean of the phases, then unwrap every offset around it.
  double sum_sin = 0.0;
  double sum_cos = 0.0;
  for (const double d : offsets) {
    sum_sin += std::sin(2 * kPi * d / period_us);
    sum_cos += std::cos(2 * kPi * d / period_us);
  }
  const double centre = std::atan2(sum_sin, sum_cos) * period_us / (2 * kPi);
  for (double& d : offsets) d = centre + Wrap(d - centre, period_us);
  const double median = Median(offsets);
  std::vector<double> deviations(offsets.size());
  for (std::size_t i = 0; i < offsets.size(); ++i) deviations[i] = std::abs(offsets[i] - median);
  out.spread_us = 1.4826 * Median(deviations);
  out.median_offset_us = static_cast<std::int64_t>(std::llround(Wrap(median, period_us)));

  // Drift: least-squares slope over the inliers.
  const double gate = 5.0 * out.spread_us + 1.0;
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double t0 = at_us.front();
  for (std::size_t i = 0; i < offsets.size(); ++i) {
    if (std::abs(offsets[i] - median) > gate) continue;
    const double x = (at_us[i] - t0) * 1e-6;  // s
    n += 1;
    sx += x;
    sy += offsets[i];
    sxx += x * x;
    sxy += x * offsets[i];
  }
  const double denominator = n * sxx - sx * sx;
  if (n >= 3 && denominator > 1e-12) out.drift_ppm = (n * sxy - sx * sy) / denominator;

  if (out.spread_us > options.max_spread_us) {
    out.outcome = ConstantOffsetOutcome::kNotConstant;
  } else if (std::abs(static_cast<double>(out.median_offset_us)) + 3.0 * out.spread_us >
             static_cast<double>(options.match_tolerance_us)) {
    out.outcome = ConstantOffsetOutcome::kConstantOffset;
  } else {
    out.outcome = ConstantOffsetOutcome::kAligned;
  }
  return out;
}

// ---- motion signals ----

constexpr std::array<std::pair<JointId, JointId>, 17> kDistancePairs = {{
    {JointId::kWristLeft, JointId::kWristRight},
    {JointId::kAnkleLeft, JointId::kAnkleRight},
    {JointId::kPelvis, JointId::kWristLeft},
    {JointId::kPelvis, JointId::kWristRight},
    {JointId::kPelvis, JointId::kAnkleLeft},
    {JointId::kPelvis, JointId::kAnkleRight},
    {JointId::kNeck, JointId::kKneeLeft},
    {JointId::kNeck, JointId::kKneeRight},
    {JointId::kShoulderLeft, JointId::kWristLeft},
    {JointId::kShoulderRight, JointId::kWristRight},
    {JointId::kHipLeft, JointId::kAnkleLeft},
    {JointId::kHipRight, JointId::kAnkleRight},
    {JointId::kHead, JointId::kPelvis},
    {JointId::kHead, JointId::kAnkleLeft},
    {JointId::kHead, JointId::kAnkleRight},
    {JointId::kWristLeft, JointId::kAnkleRight},
    {JointId::kWristRight, JointId::kAnkleLeft},
}};

constexpr std::array<JointId, 15> kSpeedJoints = {
    JointId::kPelvis,
    JointId::kSpineChest,
    JointId::kNeck,
    JointId::kHead,
    JointId::kShoulderLeft,
    JointId::kShoulderRight,
    JointId::kElbowLeft,
    JointId::kElbowRight,
    JointId::kWristLeft,
    JointId::kWristRight,
    JointId::kHipLeft,
    JointId::kHipRight,
    JointId::kKneeLeft,
    JointId::kKneeRight,
    JointId::kAnkleLeft,
};

// A multi-channel signal sampled at ascending times; NaN = missing.
struct Signal {
  int channels = 0;
  std::vector<double> time_us;
  std::vector<double> values;  // time-major
  double value(std::size_t k, int c) const { return values[k * static_cast<std::size_t>(channels) + c]; }
};

// The body of a frame with the most joints >= min_confidence (ties: first), or nullptr.
const Body* MainBody(const BodyFrame& frame, Confidence min_confidence) {
  const Body* best = nullptr;
  int best_count = 0;
  for (const Body& body : frame.bodies) {
    const int count = body.CountAtLeast(min_confidence);
    if (count > best_count) {
      best = &body;
      best_count = count;
    }
  }
  return best;
}

Signal MakeSignal(const DeviceStream& stream, const MotionOffsetOptions& options) {
  // Frames in aligned-time order.
  std::vector<std::pair<std::int64_t, const BodyFrame*>> frames;
  frames.reserve(stream.frames.size());
  for (const BodyFrame& frame : stream.frames) {
    frames.emplace_back(AlignedTimestampUs(stream.info, frame.device_timestamp), &frame);
  }
  std::stable_sort(
      frames.begin(), frames.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  Signal signal;
  const Confidence min_confidence = options.min_confidence;
  auto usable = [min_confidence](const Body* body, JointId j) {
    return body != nullptr && body->joint(j).confidence >= min_confidence;
  };
  if (options.signal == MotionSignal::kJointDistances) {
    signal.channels = static_cast<int>(kDistancePairs.size());
    for (const auto& [time_us, frame] : frames) {
      const Body* body = MainBody(*frame, min_confidence);
      signal.time_us.push_back(static_cast<double>(time_us));
      for (const auto& [a, b] : kDistancePairs) {
        signal.values.push_back(
            usable(body, a) && usable(body, b)
                ? static_cast<double>((body->joint(a).position_mm - body->joint(b).position_mm).norm())
                : kNaN);
      }
    }
    return signal;
  }
  // Mean joint speed by central differences, at the middle frame's time.
  signal.channels = 1;
  const double max_gap_us = options.max_gap_frames * PeriodUs(stream.info);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    signal.time_us.push_back(static_cast<double>(frames[k].first));
    double value = kNaN;
    if (k > 0 && k + 1 < frames.size()) {
      const double dt = static_cast<double>(frames[k + 1].first - frames[k - 1].first);
      const Body* before = MainBody(*frames[k - 1].second, min_confidence);
      const Body* after = MainBody(*frames[k + 1].second, min_confidence);
      if (dt > 0 && dt <= 2 * max_gap_us && before && after && before->id == after->id) {
        double sum = 0.0;
        int count = 0;
        for (const JointId j : kSpeedJoints) {
          if (!usable(before, j) || !usable(after, j)) continue;
          sum += static_cast<double>((after->joint(j).position_mm - before->joint(j).position_mm).norm());
          ++count;
        }
        if (count >= 5) value = sum / count / (dt * 1e-6);
      }
    }
    signal.values.push_back(value);
  }
  return signal;
}

struct Correlation {
  double value = 0.0;  // Pearson of the stacked, per-channel centred pairs; 0 if undefined
  int samples = 0;     // reference samples with at least one valid pair
  bool defined = false;
};

// Correlation between the reference signal and the subordinate signal shifted by tau: reference
// sample i is paired with the subordinate interpolated at time_i + tau.
Correlation Correlate(const Signal& reference, const Signal& sub, double tau_us, double max_gap_us) {
  const int channels = reference.channels;
  struct Sums {
    double n = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  };
  std::vector<Sums> sums(static_cast<std::size_t>(channels));
  Correlation out;
  std::size_t k = 0;  // sub.time_us[k] <= t < sub.time_us[k + 1]
  const std::size_t n_sub = sub.time_us.size();
  if (n_sub < 2) return out;
  for (std::size_t i = 0; i < reference.time_us.size(); ++i) {
    const double t = reference.time_us[i] + tau_us;
    if (t < sub.time_us.front() || t > sub.time_us.back()) continue;
    while (k + 2 < n_sub && sub.time_us[k + 1] <= t) ++k;
    const double t0 = sub.time_us[k];
    const double t1 = sub.time_us[k + 1];
    if (t1 - t0 > max_gap_us || t1 <= t0) continue;
    const double w = (t - t0) / (t1 - t0);
    bool any = false;
    for (int c = 0; c < channels; ++c) {
      const double x = reference.value(i, c);
      const double y0 = sub.value(k, c);
      const double y1 = sub.value(k + 1, c);
      if (std::isnan(x) || std::isnan(y0) || std::isnan(y1)) continue;
      const double y = y0 + w * (y1 - y0);
      Sums& s = sums[static_cast<std::size_t>(c)];
      s.n += 1;
      s.sx += x;
      s.sy += y;
      s.sxx += x * x;
      s.syy += y * y;
      s.sxy += x * y;
      any = true;
    }
    out.samples += any ? 1 : 0;
  }
  double cov = 0.0, var_x = 0.0, var_y = 0.0;
  for (const Sums& s : sums) {
    if (s.n < 2) continue;
    cov += s.sxy - s.sx * s.sy / s.n;
    var_x += s.sxx - s.sx * s.sx / s.n;
    var_y += s.syy - s.sy * s.sy / s.n;
  }
  if (var_x > 1e-9 && var_y > 1e-9) {
    out.value = cov / std::sqrt(var_x * var_y);
    out.defined = true;
  }
  return out;
}

// Centres each channel over the whole signal (numerical hygiene for the running sums).
void CentreChannels(Signal* signal) {
  for (int c = 0; c < signal->channels; ++c) {
    double sum = 0.0;
    int n = 0;
    for (std::size_t k = 0; k < signal->time_us.size(); ++k) {
      const double v = signal->value(k, c);
      if (!std::isnan(v)) {
        sum += v;
        ++n;
      }
    }
    if (n == 0) continue;
    const double mean = sum / n;
    for (std::size_t k = 0; k < signal->time_us.size(); ++k) {
      signal->values[k * static_cast<std::size_t>(signal->channels) + c] -= mean;
    }
  }
}

// The signal linearly interpolated at start, start + step, ... <= end (NaN where a sample pair is
// missing or farther apart than max_gap_us).
Signal Resample(const Signal& signal, double step_us, double max_gap_us) {
  Signal out;
  out.channels = signal.channels;
  if (signal.time_us.size() < 2) return out;
  const double start = signal.time_us.front();
  const double end = signal.time_us.back();
  std::size_t k = 0;
  for (double t = start; t <= end; t += step_us) {
    while (k + 2 < signal.time_us.size() && signal.time_us[k + 1] <= t) ++k;
    const double t0 = signal.time_us[k];
    const double t1 = signal.time_us[k + 1];
    out.time_us.push_back(t);
    const bool bridged = t1 > t0 && t1 - t0 <= max_gap_us;
    const double w = bridged ? (t - t0) / (t1 - t0) : 0.0;
    for (int c = 0; c < signal.channels; ++c) {
      const double y0 = signal.value(k, c);
      const double y1 = signal.value(k + 1, c);
      out.values.push_back(bridged ? y0 + w * (y1 - y0) : kNaN);
    }
  }
  return out;
}

std::string Seconds(double us) { return Format("%+.6f s", us * 1e-6); }

}  // namespace

void ConstantOffsetOptions::Check() const {
  THROW_CHECK_GT(match_tolerance_us, 0, "match_tolerance_us must be positive");
  THROW_CHECK_GT(max_spread_us, 0.0, "max_spread_us must be positive");
  THROW_CHECK_GT(min_overlap_fraction, 0.0, "min_overlap_fraction must be in (0, 1]");
  THROW_CHECK_LE(min_overlap_fraction, 1.0, "min_overlap_fraction must be in (0, 1]");
  THROW_CHECK_GE(min_pairs, 3, "min_pairs must be >= 3");
}

std::string_view ConstantOffsetOutcomeName(ConstantOffsetOutcome outcome) {
  switch (outcome) {
    case ConstantOffsetOutcome::kReference:
      return "reference";
    case ConstantOffsetOutcome::kAligned:
      return "aligned";
    case ConstantOffsetOutcome::kConstantOffset:
      return "constant_offset";
    case ConstantOffsetOutcome::kNotConstant:
      return "not_constant";
    case ConstantOffsetOutcome::kNoOverlap:
      return "no_overlap";
  }
  return "no_overlap";
}

int ReferenceDeviceIndex(const std::vector<DeviceStream>& streams) {
  THROW_CHECK(!streams.empty(), "no streams");
  int master = -1;
  int masters = 0;
  for (std::size_t d = 0; d < streams.size(); ++d) {
    if (streams[d].info.role == DeviceRole::kMaster) {
      master = static_cast<int>(d);
      ++masters;
    }
  }
  return masters == 1 ? master : 0;
}

ConstantOffsetSummary DetectConstantClockOffsets(const std::vector<DeviceStream>& streams,
                                                 const ConstantOffsetOptions& options) {
  options.Check();
  ConstantOffsetSummary summary;
  if (streams.empty()) return summary;
  for (const DeviceStream& stream : streams) (void)PeriodUs(stream.info);
  summary.reference_device = ReferenceDeviceIndex(streams);
  const int ref = summary.reference_device;
  const std::vector<std::int64_t> reference_times = SortedAlignedTimes(streams[ref]);
  const double period_us = PeriodUs(streams[ref].info);
  summary.devices.resize(streams.size());
  summary.clock_offset_us.assign(streams.size(), 0);
  for (int d = 0; d < static_cast<int>(streams.size()); ++d) {
    DeviceConstantOffset& device = summary.devices[d];
    const std::string label = DeviceLabel(streams, d);
    if (d == ref) {
      device.outcome = ConstantOffsetOutcome::kReference;
      device.message = label + ": reference clock";
      continue;
    }
    device = DetectOne(reference_times, period_us, streams[d], options);
    const std::string stats = Format("median %+.0f us, spread %.1f us, drift %+.1f ppm",
                                     static_cast<double>(device.median_offset_us),
                                     device.spread_us,
                                     device.drift_ppm) +
                              ", " + std::to_string(device.pairs) + " frames";
    switch (device.outcome) {
      case ConstantOffsetOutcome::kConstantOffset:
        summary.clock_offset_us[d] = device.median_offset_us;
        device.message = label + ": constant clock offset " +
                         Format("%+.0f us", static_cast<double>(device.median_offset_us)) +
                         " beyond the match tolerance detected from the timestamps (" + stats +
                         "); synchronizing with it";
        break;
      case ConstantOffsetOutcome::kAligned:
        device.message = label + ": timestamps aligned with the reference within tolerance (" + stats + ")";
        break;
      case ConstantOffsetOutcome::kNotConstant:
        summary.motion_sync_recommended = true;
        device.message = label + ": nearest-frame offsets are not constant (" + stats +
                         "); the clocks do not tick together, use motion-based sync";
        break;
      case ConstantOffsetOutcome::kNoOverlap:
        summary.motion_sync_recommended = true;
        device.message = label + ": only " + std::to_string(device.pairs) +
                         " frames inside the reference's time span" +
                         Format(" (%.0f %%)", 100.0 * device.overlap_fraction) +
                         "; the clocks may not share a base, use motion-based sync";
        break;
      case ConstantOffsetOutcome::kReference:
        break;
    }
    summary.report.push_back(device.message);
  }
  return summary;
}

std::string_view MotionSignalName(MotionSignal signal) {
  switch (signal) {
    case MotionSignal::kJointDistances:
      return "joint_distances";
    case MotionSignal::kJointSpeed:
      return "joint_speed";
  }
  return "joint_distances";
}

std::optional<MotionSignal> MotionSignalFromName(std::string_view name) {
  if (name == "joint_distances") return MotionSignal::kJointDistances;
  if (name == "joint_speed") return MotionSignal::kJointSpeed;
  return std::nullopt;
}

void MotionOffsetOptions::Check() const {
  THROW_CHECK_GE(static_cast<int>(min_confidence),
                 static_cast<int>(Confidence::kLow),
                 "min_confidence must be LOW..HIGH");
  THROW_CHECK_GE(search_half_range_us, 0, "search_half_range_us must be >= 0");
  THROW_CHECK_GT(min_overlap_fraction, 0.0, "min_overlap_fraction must be in (0, 1]");
  THROW_CHECK_LE(min_overlap_fraction, 1.0, "min_overlap_fraction must be in (0, 1]");
  THROW_CHECK_GE(coarse_step_us, 0, "coarse_step_us must be >= 0");
  THROW_CHECK_GE(max_coarse_offsets, 100, "max_coarse_offsets must be >= 100");
  THROW_CHECK_GT(fine_step_us, 0, "fine_step_us must be positive");
  THROW_CHECK_GE(max_gap_frames, 1.0, "max_gap_frames must be >= 1");
  THROW_CHECK_GE(min_lobe_half_width_us, 0, "min_lobe_half_width_us must be >= 0");
  THROW_CHECK_GE(min_peak_correlation, 0.0, "min_peak_correlation must be in [0, 1]");
  THROW_CHECK_LE(min_peak_correlation, 1.0, "min_peak_correlation must be in [0, 1]");
  THROW_CHECK_GE(min_peak_margin, 0.0, "min_peak_margin must be in [0, 2]");
  THROW_CHECK_LE(min_peak_margin, 2.0, "min_peak_margin must be in [0, 2]");
  THROW_CHECK_GE(min_samples, 10, "min_samples must be >= 10");
}

MotionOffsetEstimate EstimateMotionOffset(const DeviceStream& reference,
                                          const DeviceStream& subordinate,
                                          const MotionOffsetOptions& options) {
  options.Check();
  const double reference_period_us = PeriodUs(reference.info);
  const double max_gap_us =
      options.max_gap_frames * std::max(reference_period_us, PeriodUs(subordinate.info));
  MotionOffsetEstimate out;
  Signal ref_signal = MakeSignal(reference, options);
  Signal sub_signal = MakeSignal(subordinate, options);
  CentreChannels(&ref_signal);
  CentreChannels(&sub_signal);
  if (ref_signal.time_us.size() < 2 || sub_signal.time_us.size() < 2) {
    out.warnings.push_back("too few frames for a motion estimate");
    return out;
  }
  // The reference goes on a grid incommensurate with the frame period: the subordinate is then
  // interpolated at every fractional position for any tau, so the noise smoothing of linear
  // interpolation does not depend on tau (sample-to-sample pairs bias the peak toward half-frame
  // offsets, where interpolation averages two noisy samples).
  ref_signal = Resample(ref_signal, kGridStepFraction * reference_period_us, max_gap_us);
  // Offsets with enough overlap: tau in [sub_start - ref_end + f D, sub_end - ref_start - f D].
  const double ref_start = ref_signal.time_us.front();
  const double ref_end = ref_signal.time_us.back();
  const double sub_start = sub_signal.time_us.front();
  const double sub_end = sub_signal.time_us.back();
  const double shorter = std::min(ref_end - ref_start, sub_end - sub_start);
  double lo = sub_start - ref_end + options.min_overlap_fraction * shorter;
  double hi = sub_end - ref_start - options.min_overlap_fraction * shorter;
  if (options.search_half_range_us > 0) {
    lo = std::max(lo, static_cast<double>(options.search_center_us - options.search_half_range_us));
    hi = std::min(hi, static_cast<double>(options.search_center_us + options.search_half_range_us));
  }
  if (!(hi >= lo)) {
    out.warnings.push_back("the streams cannot overlap by " +
                           Format("%.0f %%", 100 * options.min_overlap_fraction) +
                           " of the shorter one within the search range");
    return out;
  }
  const double frame_step =
      options.coarse_step_us > 0 ? static_cast<double>(options.coarse_step_us) : reference_period_us;
  // Long searches: a larger coarse step on a reference decimated to match, then frame steps.
  const double step = std::max(frame_step, (hi - lo) / static_cast<double>(options.max_coarse_offsets));
  const Signal coarse_ref =
      step > frame_step ? Resample(ref_signal, kGridStepFraction * step / 2, max_gap_us) : Signal();
  const Signal& coarse_signal = step > frame_step ? coarse_ref : ref_signal;
  const int coarse_min_samples =
      step > frame_step ? std::max(10,
                                   static_cast<int>(options.min_samples * coarse_signal.time_us.size() /
                                                    std::max<std::size_t>(1, ref_signal.time_us.size())))
                        : options.min_samples;
  // Coarse grid anchored at the search centre, so a known offset is on the grid.
  const double centre = static_cast<double>(options.search_center_us);
  const long first = static_cast<long>(std::ceil((lo - centre) / step));
  const long last = static_cast<long>(std::floor((hi - centre) / step));
  std::vector<double> taus;
  std::vector<double> values;
  for (long k = first; k <= last; ++k) {
    const double tau = centre + static_cast<double>(k) * step;
    const Correlation c = Correlate(coarse_signal, sub_signal, tau, max_gap_us);
    taus.push_back(tau);
    values.push_back(c.defined && c.samples >= coarse_min_samples ? c.value : -1.0);
  }
  out.offsets_tested = static_cast<int>(taus.size());
  if (taus.empty()) {
    out.warnings.push_back("empty search range");
    return out;
  }
  const std::size_t peak =
      static_cast<std::size_t>(std::max_element(values.begin(), values.end()) - values.begin());
  if (values[peak] <= -1.0) {
    out.warnings.push_back(
        "no offset pairs enough samples with signal (no usable joints, or a body that never moves)");
    return out;
  }
  // With an enlarged coarse step: frame steps within one coarse step of its best offset.
  double best_coarse = taus[peak];
  if (step > frame_step) {
    double best_value = -2.0;
    const int half = static_cast<int>(std::ceil(step / frame_step));
    for (int k = -half; k <= half; ++k) {
      const double tau = taus[peak] + k * frame_step;
      if (tau < lo || tau > hi) continue;
      const Correlation c = Correlate(ref_signal, sub_signal, tau, max_gap_us);
      ++out.offsets_tested;
      const double v = c.defined && c.samples >= options.min_samples ? c.value : -1.0;
      if (v > best_value) {
        best_value = v;
        best_coarse = tau;
      }
    }
  }
  out.coarse_offset_us = std::llround(best_coarse);

  // Main lobe: from the peak down each flank to its trough (the walk stops once the values climb
  // kWiggle above the lowest value seen), and at least min_lobe_half_width_us wide.
  constexpr double kWiggle = 0.02;
  const double min_half_width = static_cast<double>(options.min_lobe_half_width_us);
  std::size_t left = peak;  // farthest of: the left trough, the minimum width
  {
    std::size_t trough = peak;
    for (std::size_t i = peak; i > 0;) {
      --i;
      const bool inside_width = taus[peak] - taus[i] <= min_half_width;
      if (!inside_width && values[i] > values[trough] + kWiggle) break;
      if (values[i] < values[trough]) trough = i;
      if (inside_width) left = i;
    }
    left = std::min(left, trough);
  }
  std::size_t right = peak;
  {
    std::size_t trough = peak;
    for (std::size_t i = peak; i + 1 < values.size();) {
      ++i;
      const bool inside_width = taus[i] - taus[peak] <= min_half_width;
      if (!inside_width && values[i] > values[trough] + kWiggle) break;
      if (values[i] < values[trough]) trough = i;
      if (inside_width) right = i;
    }
    right = std::max(right, trough);
  }
  std::optional<std::size_t> second;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i >= left && i <= right) continue;
    if (!second || values[i] > values[*second]) second = i;
  }

  // Refinement: fine steps within one frame step of the best offset, then a parabola.
  const double fine = static_cast<double>(options.fine_step_us);
  const int half = static_cast<int>(std::ceil(frame_step / fine));
  std::vector<double> fine_values;
  std::vector<int> fine_samples;
  for (int k = -half; k <= half; ++k) {
    const Correlation c = Correlate(ref_signal, sub_signal, best_coarse + k * fine, max_gap_us);
    fine_values.push_back(c.defined && c.samples >= options.min_samples ? c.value : -1.0);
    fine_samples.push_back(c.samples);
  }
  out.offsets_tested += static_cast<int>(fine_values.size());
  const std::size_t best = static_cast<std::size_t>(std::max_element(fine_values.begin(), fine_values.end()) -
                                                    fine_values.begin());
  double delta = 0.0;
  if (best > 0 && best + 1 < fine_values.size()) {
    const double a = fine_values[best - 1];
    const double b = fine_values[best];
    const double c = fine_values[best + 1];
    const double curvature = a - 2 * b + c;
    if (curvature < 0) delta = std::clamp(0.5 * (a - c) / curvature, -0.5, 0.5);
  }
  const double refined = best_coarse + (static_cast<double>(best) - half + delta) * fine;
  out.offset_us = std::llround(refined);
  out.peak_correlation = fine_values[best];
  out.overlap_samples = fine_samples[best];
  if (second) {
    out.second_peak_correlation = values[*second];
    out.second_peak_offset_us = std::llround(taus[*second]);
    out.margin = out.peak_correlation - values[*second];
  } else {
    out.margin = out.peak_correlation;
  }

  out.confident = true;
  if (out.peak_correlation < options.min_peak_correlation) {
    out.confident = false;
    out.warnings.push_back(
        Format("peak correlation %.3f is below %.2f: the motion does not determine the offset "
               "(too little movement, or different people?)",
               out.peak_correlation,
               options.min_peak_correlation));
  }
  if (out.margin < options.min_peak_margin) {
    out.confident = false;
    out.warnings.push_back(Format("ambiguous: the correlation %.3f at ", out.peak_correlation) +
                           Seconds(refined) +
                           Format(" is only %.3f above %.3f at ", out.margin, values[second.value_or(peak)]) +
                           Seconds(taus[second.value_or(peak)]) + " (repetitive or too little motion)");
  }
  if (peak == 0 || peak + 1 == values.size()) {
    out.warnings.push_back("the best offset " + Seconds(taus[peak]) +
                           " lies at the edge of the search range; widen it");
    out.confident = false;
  }
  return out;
}

MotionOffsetSummary EstimateMotionClockOffsets(const std::vector<DeviceStream>& streams,
                                               const MotionOffsetOptions& options) {
  options.Check();
  MotionOffsetSummary summary;
  if (streams.empty()) return summary;
  summary.reference_device = ReferenceDeviceIndex(streams);
  const int ref = summary.reference_device;
  summary.devices.resize(streams.size());
  summary.clock_offset_us.assign(streams.size(), 0);
  for (int d = 0; d < static_cast<int>(streams.size()); ++d) {
    const std::string label = DeviceLabel(streams, d);
    if (d == ref) {
      summary.devices[d].confident = true;
      summary.devices[d].peak_correlation = 1.0;
      continue;
    }
    MotionOffsetEstimate& estimate = summary.devices[d];
    estimate = EstimateMotionOffset(streams[ref], streams[d], options);
    std::string line =
        label + ": motion-based clock offset " + Seconds(static_cast<double>(estimate.offset_us)) +
        Format(" (peak correlation %.3f, margin %.3f", estimate.peak_correlation, estimate.margin);
    if (estimate.second_peak_correlation) {
      line += " over the next peak at " + Seconds(static_cast<double>(estimate.second_peak_offset_us));
    }
    line += ", " + std::to_string(estimate.overlap_samples) + " samples)";
    if (estimate.confident) {
      summary.clock_offset_us[d] = estimate.offset_us;
      line += "; synchronizing with it";
    } else {
      summary.all_confident = false;
      line += "; NOT confident, not applied";
    }
    summary.report.push_back(line);
    for (const std::string& warning : estimate.warnings) summary.warnings.push_back(label + ": " + warning);
  }
  return summary;
}

}  // namespace kinmocap
