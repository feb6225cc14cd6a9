#include "kinmocap/calib/joint_calibration.h"

#include "kinmocap/calib/kabsch.h"
#include "kinmocap/util/check.h"
#include "kinmocap/util/statistics.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <span>
#include <sstream>

namespace kinmocap {
namespace {

// One way to pair a frame: a body of the subordinate under one labeling.
struct Candidate {
  int body = 0;
  bool mirrored = false;
  int begin = 0;  // first pair in PairData's arrays
  int count = 0;  // number of pairs
};

// One synchronized set holding both devices with at least one candidate.
struct FramePairs {
  int first_candidate = 0;
  int num_candidates = 0;
  int max_pairs = 0;  // most pairs of any candidate: what an outlier-free frame offers
};

struct PairData {
  std::vector<Eigen::Vector3d> device_points;  // source (subordinate depth frame)
  std::vector<Eigen::Vector3d> master_points;  // target (master depth frame)
  std::vector<std::int64_t> keys;  // the master observation: set index · kNumJoints + master joint
  std::vector<Candidate> candidates;
  std::vector<FramePairs> frames;
};

struct FrameScore {
  double cost = std::numeric_limits<double>::infinity();  // MSAC cost of the best candidate
  int candidate = -1;                                     // index into PairData::candidates
  int inliers = 0;
};

struct Hypothesis {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  // |rotation * source + translation - target|^2, written out: this is the inner loop of RANSAC
  // and of every refit.
  double SquaredResidual(const Eigen::Vector3d& source, const Eigen::Vector3d& target) const {
    const double* r = rotation.data();  // column-major
    const double x = source.x(), y = source.y(), z = source.z();
    const double dx = r[0] * x + r[3] * y + r[6] * z + translation.x() - target.x();
    const double dy = r[1] * x + r[4] * y + r[7] * z + translation.y() - target.y();
    const double dz = r[2] * x + r[5] * y + r[8] * z + translation.z() - target.z();
    return dx * dx + dy * dy + dz * dz;
  }
};

std::string DeviceLabel(const std::vector<DeviceStream>& streams, int device) {
  std::ostringstream out;
  out << "device " << device;
  if (!streams[device].info.serial.empty()) out << " (serial " << streams[device].info.serial << ")";
  return out.str();
}

PairData CollectPairs(const std::vector<DeviceStream>& streams,
                      const std::vector<SyncedSet>& sets,
                      int device,
                      const JointCalibrationOptions& options,
                      JointCalibrationDeviceSummary* stats) {
  PairData data;
  for (std::size_t set_index = 0; set_index < sets.size(); ++set_index) {
    const SyncedSet& set = sets[set_index];
    if (!set.Has(0) || !set.Has(device)) continue;
    ++stats->sets_with_master;
    const BodyFrame& master_frame = streams[0].frames[*set.frame_index[0]];
    const BodyFrame& device_frame = streams[device].frames[*set.frame_index[device]];
    const int master_body_index = PickMasterBody(master_frame, options.min_confidence);
    if (master_body_index < 0) continue;
    const Body& master_body = master_frame.bodies[master_body_index];
    FramePairs frame;
    frame.first_candidate = static_cast<int>(data.candidates.size());
    for (std::size_t b = 0; b < device_frame.bodies.size(); ++b) {
      const Body& body = device_frame.bodies[b];
      for (const bool mirrored : {false, true}) {
        if (mirrored && !options.consider_mirrored_labelings) continue;
        Candidate candidate;
        candidate.body = static_cast<int>(b);
        candidate.mirrored = mirrored;
        candidate.begin = static_cast<int>(data.device_points.size());
        for (JointId j : AllJoints()) {
          const Joint& master_joint = master_body.joint(j);
          const Joint& device_joint = body.joint(mirrored ? JointMirror(j) : j);
          if (master_joint.confidence < options.min_confidence ||
              device_joint.confidence < options.min_confidence) {
            continue;
          }
          data.device_points.push_back(device_joint.position_mm.cast<double>());
          data.master_points.push_back(master_joint.position_mm.cast<double>());
          data.keys.push_back(static_cast<std::int64_t>(set_index) * kNumJoints + static_cast<int>(j));
        }
        candidate.count = static_cast<int>(data.device_points.size()) - candidate.begin;
        if (candidate.count < 3) {
          data.device_points.resize(candidate.begin);
          data.master_points.resize(candidate.begin);
          data.keys.resize(candidate.begin);
          continue;
        }
        data.candidates.push_back(candidate);
        frame.max_pairs = std::max(frame.max_pairs, candidate.count);
      }
    }
    frame.num_candidates = static_cast<int>(data.candidates.size()) - frame.first_candidate;
    if (frame.num_candidates > 0) data.frames.push_back(frame);
  }
  stats->frames_with_pairs = static_cast<int>(data.frames.size());
  for (const FramePairs& frame : data.frames) stats->candidate_pairs += frame.max_pairs;
  return data;
}

// The best candidate of `frame` under the hypothesis: lowest MSAC cost, where pairs a candidate
// lacks against the frame's best-populated candidate count as outliers.
FrameScore ScoreFrame(const PairData& data, const FramePairs& frame, const Hypothesis& h, double threshold2) {
  FrameScore best;
  for (int c = frame.first_candidate; c < frame.first_candidate + frame.num_candidates; ++c) {
    const Candidate& candidate = data.candidates[c];
    double cost = static_cast<double>(frame.max_pairs - candidate.count) * threshold2;
    int inliers = 0;
    for (int i = candidate.begin; i < candidate.begin + candidate.count && cost < best.cost; ++i) {
      const double r2 = h.SquaredResidual(data.device_points[i], data.master_points[i]);
      if (r2 < threshold2) {
        cost += r2;
        ++inliers;
      } else {
        cost += threshold2;
      }
    }
    if (cost < best.cost) best = {cost, c, inliers};
  }
  return best;
}

bool FrameAccepted(const FrameScore& score, const PairData& data, double min_fraction) {
  if (score.candidate < 0 || score.inliers == 0) return false;
  return static_cast<double>(score.inliers) >=
         min_fraction * static_cast<double>(data.candidates[score.candidate].count);
}

Hypothesis FromRigid(const Rigid3d& t) { return {t.RotationMatrix(), t.translation_mm}; }

struct Evaluation {
  double cost = 0.0;
  int good_frames = 0;
  bool complete = false;  // false when stopped early because the cost exceeded the bound
};

Evaluation Evaluate(const PairData& data,
                    const std::vector<int>& frames,
                    const Hypothesis& h,
                    double threshold2,
                    double min_fraction,
                    double bound) {
  Evaluation evaluation;
  for (int f : frames) {
    const FrameScore score = ScoreFrame(data, data.frames[f], h, threshold2);
    evaluation.cost += score.cost;
    evaluation.good_frames += FrameAccepted(score, data, min_fraction) ? 1 : 0;
    if (evaluation.cost >= bound) return evaluation;
  }
  evaluation.complete = true;
  return evaluation;
}

// Inlier pairs of the accepted frames among `frames` under `h`.
struct InlierSet {
  std::vector<Eigen::Vector3d> device_points;
  std::vector<Eigen::Vector3d> master_points;
  int frames_used = 0;
  int frames_mirrored = 0;
  std::vector<int> signature;  // per frame: chosen candidate and inlier count (-1 if rejected)
  double cost = 0.0;           // MSAC cost over `frames`
};

InlierSet CollectInliers(const PairData& data,
                         const std::vector<int>& frames,
                         const Hypothesis& h,
                         double threshold2,
                         double min_fraction) {
  InlierSet set;
  set.signature.reserve(2 * frames.size());
  for (int f : frames) {
    const FrameScore score = ScoreFrame(data, data.frames[f], h, threshold2);
    set.cost += score.cost;
    if (!FrameAccepted(score, data, min_fraction)) {
      set.signature.push_back(-1);
      set.signature.push_back(0);
      continue;
    }
    const Candidate& candidate = data.candidates[score.candidate];
    set.signature.push_back(score.candidate);
    set.signature.push_back(score.inliers);
    ++set.frames_used;
    set.frames_mirrored += candidate.mirrored ? 1 : 0;
    for (int i = candidate.begin; i < candidate.begin + candidate.count; ++i) {
      const double r2 = h.SquaredResidual(data.device_points[i], data.master_points[i]);
      if (r2 < threshold2) {
        set.device_points.push_back(data.device_points[i]);
        set.master_points.push_back(data.master_points[i]);
      }
    }
  }
  return set;
}

std::string NeedText(const JointCalibrationOptions& options) {
  return "joint calibration needs at least " + std::to_string(options.min_joint_pairs) +
         " pairs in at least " + std::to_string(options.min_frames) + " frames";
}

std::string ConfidenceText(const JointCalibrationOptions& options) {
  return std::string(ConfidenceName(options.min_confidence));
}

struct DeviceFit {
  Rigid3d master_from_device;
  // Stage 4's pairs (see CalibrateDevice's end).
  std::vector<Eigen::Vector3d> device_points;
  std::vector<Eigen::Vector3d> master_points;
  std::vector<std::int64_t> keys;
  std::vector<bool> mirrored;
};

// Calibrates one subordinate; fills `stats` as far as it gets.
StatusOr<DeviceFit> CalibrateDevice(const std::vector<DeviceStream>& streams,
                                    const std::vector<SyncedSet>& sets,
                                    int device,
                                    const JointCalibrationOptions& options,
                                    JointCalibrationDeviceSummary* stats) {
  const PairData data = CollectPairs(streams, sets, device, options, stats);
  if (stats->candidate_pairs < options.min_joint_pairs || stats->frames_with_pairs < options.min_frames) {
    return FailedPreconditionError(
        DeviceLabel(streams, device) + ": found " + std::to_string(stats->candidate_pairs) +
        " joint pairs with " + ConfidenceText(options) + " confidence on both devices in " +
        std::to_string(stats->frames_with_pairs) + " frames (of " + std::to_string(stats->sets_with_master) +
        " synchronized sets holding it and the master); " + NeedText(options));
  }
  const double threshold2 = options.inlier_threshold_mm * options.inlier_threshold_mm;
  const double min_fraction = options.min_frame_inlier_fraction;
  const int num_frames = static_cast<int>(data.frames.size());

  // Frames that may seed a hypothesis, and the frames hypotheses are scored on.
  std::vector<int> seed_frames;
  for (int f = 0; f < num_frames; ++f) {
    if (data.frames[f].max_pairs >= options.min_pairs_per_hypothesis) seed_frames.push_back(f);
  }
  if (seed_frames.empty()) {
    return FailedPreconditionError(
        DeviceLabel(streams, device) + ": no frame has " + std::to_string(options.min_pairs_per_hypothesis) +
        " or more joint pairs with " + ConfidenceText(options) + " confidence on both devices");
  }
  std::vector<int> scoring_frames;
  if (num_frames <= options.max_scoring_frames) {
    for (int f = 0; f < num_frames; ++f) scoring_frames.push_back(f);
  } else {
    for (int k = 0; k < options.max_scoring_frames; ++k) {
      scoring_frames.push_back(
          static_cast<int>(static_cast<long long>(k) * num_frames / options.max_scoring_frames));
    }
  }

  // The same seed for every device: a device's result does not depend on its position in the session.
  std::mt19937 rng(options.random_seed < 0 ? std::random_device{}()
                                           : static_cast<unsigned>(options.random_seed));
  std::uniform_int_distribution<std::size_t> pick(0, seed_frames.size() - 1);
  Hypothesis best;
  double best_cost = std::numeric_limits<double>::infinity();
  double good_fraction = 0.0;
  int iterations = 0;
  auto consider = [&](const Hypothesis& h) {
    const Evaluation evaluation = Evaluate(data, scoring_frames, h, threshold2, min_fraction, best_cost);
    if (!evaluation.complete || evaluation.cost >= best_cost) return false;
    best = h;
    best_cost = evaluation.cost;
    good_fraction = static_cast<double>(evaluation.good_frames) / static_cast<double>(scoring_frames.size());
    return true;
  };
  while (iterations < options.ransac_max_iterations) {
    ++iterations;
    const FramePairs& frame = data.frames[seed_frames[pick(rng)]];
    for (int c = frame.first_candidate; c < frame.first_candidate + frame.num_candidates; ++c) {
      const Candidate& candidate = data.candidates[c];
      if (candidate.count < options.min_pairs_per_hypothesis) continue;
      const StatusOr<RigidFit> fit =
          FitRigidTransform(std::span(data.device_points).subspan(candidate.begin, candidate.count),
                            std::span(data.master_points).subspan(candidate.begin, candidate.count));
      if (!fit.ok() || !consider(FromRigid(fit->target_from_source))) continue;
      // Local optimization: refit on the new best's inliers while that lowers the cost.
      for (int round = 0; round < 4; ++round) {
        const InlierSet inliers = CollectInliers(data, scoring_frames, best, threshold2, min_fraction);
        const StatusOr<RigidFit> refit = FitRigidTransform(inliers.device_points, inliers.master_points);
        if (!refit.ok() || !consider(FromRigid(refit->target_from_source))) break;
      }
    }
    if (iterations >= options.ransac_min_iterations) {
      if (good_fraction >= 1.0) break;
      if (good_fraction > 0.0) {
        const double needed = std::log(1.0 - options.ransac_confidence) / std::log(1.0 - good_fraction);
        if (static_cast<double>(iterations) >= needed) break;
      }
    }
  }
  stats->ransac_iterations = iterations;
  if (!std::isfinite(best_cost)) {
    return FailedPreconditionError(DeviceLabel(streams, device) +
                                   ": no frame's joint pairs gave a rigid fit (all degenerate)");
  }

  // Refit on all frames until the inlier set is stable (or a refit would raise the cost).
  std::vector<int> all_frames(num_frames);
  for (int f = 0; f < num_frames; ++f) all_frames[f] = f;
  InlierSet inliers = CollectInliers(data, all_frames, best, threshold2, min_fraction);
  for (int round = 0; round < options.refit_iterations; ++round) {
    const StatusOr<RigidFit> refit = FitRigidTransform(inliers.device_points, inliers.master_points);
    if (!refit.ok()) break;
    InlierSet next =
        CollectInliers(data, all_frames, FromRigid(refit->target_from_source), threshold2, min_fraction);
    if (next.cost > inliers.cost) break;
    const bool stable = next.signature == inliers.signature;
    inliers = std::move(next);
    if (stable) break;
  }
  // The final transform is the least-squares fit of the final inlier pairs.
  const StatusOr<RigidFit> final_fit = FitRigidTransform(inliers.device_points, inliers.master_points);
  const int used = static_cast<int>(inliers.device_points.size());
  stats->frames_used = inliers.frames_used;
  stats->frames_mirrored = inliers.frames_mirrored;
  stats->frames_rejected = num_frames - inliers.frames_used;
  stats->joint_pairs_used = used;
  stats->joint_pairs_rejected = stats->candidate_pairs - used;
  const double used_fraction = static_cast<double>(inliers.frames_used) / static_cast<double>(num_frames);
  if (!final_fit.ok() || used < options.min_joint_pairs || inliers.frames_used < options.min_frames ||
      used_fraction < options.min_used_frame_fraction) {
    std::ostringstream out;
    out << DeviceLabel(streams, device) << ": only " << used << " of the " << stats->candidate_pairs << " "
        << ConfidenceText(options) << " joint pairs (in " << inliers.frames_used << " of " << num_frames
        << " frames) agree with one rigid transform within " << options.inlier_threshold_mm << " mm; "
        << NeedText(options) << ", and at least " << 100.0 * options.min_used_frame_fraction
        << " % of the frames (same person in view of both devices? synchronized sets?)";
    return FailedPreconditionError(out.str());
  }
  const Rigid3d master_from_device = final_fit->target_from_source;
  std::vector<double> residuals;
  residuals.reserve(used);
  double squared_sum = 0.0;
  for (int i = 0; i < used; ++i) {
    const double r = (master_from_device * inliers.device_points[i] - inliers.master_points[i]).norm();
    residuals.push_back(r);
    squared_sum += r * r;
  }
  stats->residual_rms_mm = std::sqrt(squared_sum / used);
  stats->residual_median_mm = Median(std::move(residuals));
  stats->ok = true;
  // Stage 4's pairs: every pair of the accepted frames' chosen candidates within the wider
  // depth_offset.outlier_threshold_mm (the 50 mm inlier cut would truncate the error distribution
  // around the rigid fit and pull the offsets towards it).
  DeviceFit fit{master_from_device, {}, {}, {}, {}};
  const double wide2 = options.depth_offset.outlier_threshold_mm * options.depth_offset.outlier_threshold_mm;
  const Hypothesis final_h = FromRigid(master_from_device);
  for (std::size_t k = 0; k + 1 < inliers.signature.size(); k += 2) {
    if (inliers.signature[k] < 0) continue;
    const Candidate& candidate = data.candidates[inliers.signature[k]];
    for (int i = candidate.begin; i < candidate.begin + candidate.count; ++i) {
      if (final_h.SquaredResidual(data.device_points[i], data.master_points[i]) >= wide2) continue;
      fit.device_points.push_back(data.device_points[i]);
      fit.master_points.push_back(data.master_points[i]);
      fit.keys.push_back(data.keys[i]);
      fit.mirrored.push_back(candidate.mirrored);
    }
  }
  return fit;
}

}  // namespace

std::string_view DepthOffsetModeName(DepthOffsetMode mode) {
  switch (mode) {
    case DepthOffsetMode::kAuto:
      return "auto";
    case DepthOffsetMode::kOn:
      return "on";
    case DepthOffsetMode::kOff:
      return "off";
  }
  return "auto";
}

std::optional<DepthOffsetMode> DepthOffsetModeFromName(std::string_view name) {
  if (name == "auto") return DepthOffsetMode::kAuto;
  if (name == "on") return DepthOffsetMode::kOn;
  if (name == "off") return DepthOffsetMode::kOff;
  return std::nullopt;
}

void JointCalibrationOptions::Check() const {
  THROW_CHECK(min_confidence >= Confidence::kLow, "min_confidence must be LOW, MEDIUM or HIGH");
  THROW_CHECK_GT(inlier_threshold_mm, 0.0, "inlier_threshold_mm must be positive");
  THROW_CHECK_GE(min_frame_inlier_fraction, 0.0, "min_frame_inlier_fraction must be in [0, 1]");
  THROW_CHECK_LE(min_frame_inlier_fraction, 1.0, "min_frame_inlier_fraction must be in [0, 1]");
  THROW_CHECK_GE(ransac_min_iterations, 1, "ransac_min_iterations must be at least 1");
  THROW_CHECK_LE(
      ransac_min_iterations, ransac_max_iterations, "ransac_min_iterations must not exceed the max");
  THROW_CHECK_GT(ransac_confidence, 0.0, "ransac_confidence must be in (0, 1)");
  THROW_CHECK_LT(ransac_confidence, 1.0, "ransac_confidence must be in (0, 1)");
  THROW_CHECK_GE(max_scoring_frames, 1, "max_scoring_frames must be at least 1");
  THROW_CHECK_GE(min_pairs_per_hypothesis, 3, "min_pairs_per_hypothesis must be at least 3");
  THROW_CHECK_GE(refit_iterations, 1, "refit_iterations must be at least 1");
  THROW_CHECK_GE(min_joint_pairs, 3, "min_joint_pairs must be at least 3");
  THROW_CHECK_GE(min_frames, 1, "min_frames must be at least 1");
  THROW_CHECK_GE(min_used_frame_fraction, 0.0, "min_used_frame_fraction must be in [0, 1]");
  THROW_CHECK_LE(min_used_frame_fraction, 1.0, "min_used_frame_fraction must be in [0, 1]");
  THROW_CHECK_GE(random_seed, -1, "random_seed must be -1 (nondeterministic) or a seed >= 0");
  depth_offset.Check();
}

int PickMasterBody(const BodyFrame& frame, Confidence min_confidence) {
  int best = -1;
  int best_count = 0;
  for (std::size_t b = 0; b < frame.bodies.size(); ++b) {
    const int count = frame.bodies[b].CountAtLeast(min_confidence);
    if (count > best_count) {
      best = static_cast<int>(b);
      best_count = count;
    }
  }
  return best;
}

StatusOr<RigCalibration> CalibrateFromJoints(const std::vector<DeviceStream>& streams,
                                             const std::vector<SyncedSet>& sets,
                                             const JointCalibrationOptions& options,
                                             JointCalibrationSummary* summary) {
  options.Check();
  THROW_CHECK(!streams.empty(), "joint calibration needs at least the master stream");
  const int num_devices = static_cast<int>(streams.size());
  for (const SyncedSet& set : sets) {
    THROW_CHECK_EQ(
        set.num_devices(), num_devices, "synchronized set and streams disagree on the device count");
    for (int d = 0; d < num_devices; ++d) {
      if (set.Has(d))
        THROW_CHECK_LT(*set.frame_index[d], streams[d].frames.size(), "frame index out of range");
    }
  }
  JointCalibrationSummary local_summary;
  JointCalibrationSummary& out = summary != nullptr ? *summary : local_summary;
  out = JointCalibrationSummary();
  out.devices.resize(num_devices);
  for (int d = 0; d < num_devices; ++d) out.devices[d].serial = streams[d].info.serial;

  RigCalibration rig;
  rig.master_factory = streams[0].info.calibration;
  if (streams[0].info.calibration) {
    rig.master_color_from_master_depth = streams[0].info.calibration->color_from_depth;
  } else {
    out.warnings.push_back(
        DeviceLabel(streams, 0) +
        " (master) has no factory calibration: master_color_from_master_depth set to identity");
  }
  DeviceExtrinsics& master = rig.devices.emplace_back();
  master.serial = streams[0].info.serial;
  master.role = streams[0].info.role;
  master.method = "identity";
  out.devices[0].ok = true;

  std::vector<DeviceJointPairs> fits;
  for (int d = 1; d < num_devices; ++d) {
    JointCalibrationDeviceSummary& stats = out.devices[d];
    KINMOCAP_ASSIGN_OR_RETURN(DeviceFit fit, CalibrateDevice(streams, sets, d, options, &stats));
    DeviceExtrinsics& extrinsics = rig.devices.emplace_back();
    extrinsics.serial = streams[d].info.serial;
    extrinsics.role = streams[d].info.role;
    extrinsics.master_depth_from_device_depth = fit.master_from_device;
    extrinsics.residual_rms_mm = stats.residual_rms_mm;
    extrinsics.residual_median_mm = stats.residual_median_mm;
    extrinsics.frames_used = stats.frames_used;
    extrinsics.joint_pairs_used = stats.joint_pairs_used;
    extrinsics.joint_pairs_rejected = stats.joint_pairs_rejected;
    extrinsics.method = "joints";
    fits.push_back(DeviceJointPairs{d,
                                    fit.master_from_device,
                                    std::move(fit.device_points),
                                    std::move(fit.master_points),
                                    std::move(fit.keys),
                                    std::move(fit.mirrored)});
  }
  if (options.depth_offsets != DepthOffsetMode::kOff && !fits.empty()) {
    const DepthOffsetResult refined = RefineWithDepthOffsets(fits, options.depth_offset);
    out.depth_offset_report = refined.report;
    // With a prior the posterior is used whenever it is plausible: where the take does not observe the
    // offsets (the data's 1-sigma, persistent errors included, above the prior's) it stays near the prior
    // mean, and the transforms are the rigid fits of the shifted pairs (docs/calibration.md). Without a
    // prior, the data's estimate only when well conditioned (the 2 mm gate).
    const bool plausible = refined.report.find("implausible") == std::string::npos;
    out.depth_offsets_estimated =
        refined.solved && (options.depth_offsets == DepthOffsetMode::kOn ||
                           (refined.prior_used ? plausible : refined.well_conditioned));
    for (int d = 0; d < num_devices; ++d) {
      out.devices[d].depth_offset_mm = refined.offset_mm[d];
      out.devices[d].depth_offset_sigma_mm = refined.offset_sigma_mm[d];
      out.devices[d].depth_offset_data_mm = refined.offset_data_mm[d];
      out.devices[d].depth_offset_data_sigma_mm = refined.offset_data_sigma_mm[d];
    }
    if (out.depth_offsets_estimated) {
      for (int d = 0; d < num_devices; ++d) {
        DeviceExtrinsics& extrinsics = rig.devices[d];
        extrinsics.depth_offset_mm = refined.offset_mm[d];
        extrinsics.depth_offset_sigma_mm = refined.offset_sigma_mm[d];
        if (d == 0) continue;
        extrinsics.master_depth_from_device_depth = refined.master_depth_from_device_depth[d];
        extrinsics.residual_rms_mm = out.devices[d].residual_rms_mm = refined.residual_rms_mm[d];
        extrinsics.residual_median_mm = out.devices[d].residual_median_mm = refined.residual_median_mm[d];
      }
      if (refined.prior_used && !refined.offsets_observed) {
        out.warnings.push_back(refined.report +
                               "; translations carry each device's depth bias minus the prior's");
      }
    } else {
      out.warnings.push_back("depth offsets not estimated, rigid fit kept (" + refined.report +
                             "); translations carry each device's depth bias (typically 10-30 mm)");
    }
  }
  return rig;
}

}  // namespace kinmocap
