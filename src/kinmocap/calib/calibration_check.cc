#include "kinmocap/calib/calibration_check.h"

#include "kinmocap/calib/kabsch.h"
#include "kinmocap/util/check.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

namespace kinmocap {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

// The inlier pairs of one frame: [begin, begin + count) of the device's pair arrays.
struct FrameRange {
  std::size_t begin = 0;
  std::size_t count = 0;
};

struct InlierPairs {
  std::vector<Eigen::Vector3d> device_points;  // subordinate depth frame (depth offset removed)
  std::vector<Eigen::Vector3d> master_points;  // master depth frame (depth offset removed)
  std::vector<FrameRange> frames;              // time order
};

// Step 2: per set, the candidate (device body, labeling) with the most pairs within the inlier threshold
// of `master_from_device`.
InlierPairs CollectInlierPairs(const std::vector<DeviceStream>& streams,
                               const std::vector<SyncedSet>& sets,
                               std::size_t device,
                               const Rigid3d& master_from_device,
                               const JointCalibrationOptions& options) {
  InlierPairs out;
  std::vector<Eigen::Vector3d> device_points, master_points, best_device, best_master;
  for (const SyncedSet& set : sets) {
    if (!set.frame_index[0] || !set.frame_index[device]) continue;
    const BodyFrame& master_frame = streams[0].frames[*set.frame_index[0]];
    const BodyFrame& device_frame = streams[device].frames[*set.frame_index[device]];
    const int master_body = PickMasterBody(master_frame, options.min_confidence);
    if (master_body < 0) continue;
    const Body& master = master_frame.bodies[master_body];
    std::size_t best_inliers = 0;
    std::size_t best_pairs = 0;
    for (const Body& body : device_frame.bodies) {
      for (const bool mirrored : {false, true}) {
        if (mirrored && !options.consider_mirrored_labelings) continue;
        device_points.clear();
        master_points.clear();
        std::size_t pairs = 0;
        for (const JointId j : AllJoints()) {
          const Joint& m = master.joint(j);
          const Joint& s = body.joint(mirrored ? JointMirror(j) : j);
          if (m.confidence < options.min_confidence || s.confidence < options.min_confidence) continue;
          ++pairs;
          const Eigen::Vector3d s_in_device = s.position_mm.cast<double>();
          const Eigen::Vector3d m_in_master = m.position_mm.cast<double>();
          if ((master_from_device * s_in_device - m_in_master).norm() > options.inlier_threshold_mm) continue;
          device_points.push_back(s_in_device);
          master_points.push_back(m_in_master);
        }
        if (device_points.size() > best_inliers) {
          best_inliers = device_points.size();
          best_pairs = pairs;
          best_device.swap(device_points);
          best_master.swap(master_points);
        }
      }
    }
    if (best_inliers < 3 || static_cast<double>(best_inliers) <
                                options.min_frame_inlier_fraction * static_cast<double>(best_pairs)) {
      continue;
    }
    out.frames.push_back({out.device_points.size(), best_inliers});
    out.device_points.insert(out.device_points.end(), best_device.begin(), best_device.end());
    out.master_points.insert(out.master_points.end(), best_master.begin(), best_master.end());
  }
  return out;
}

// Step 3: the moving-block bootstrap of the rigid refit; returns false when no replicate could be fit.
bool BootstrapSigma(const InlierPairs& pairs,
                    const Rigid3d& reference,
                    const Eigen::Vector3d& centre_in_device,
                    const CalibrationCheckOptions& options,
                    std::mt19937_64* random,
                    double* translation_sigma_mm,
                    double* rotation_sigma_deg) {
  const std::size_t n = pairs.frames.size();
  const std::size_t block = std::min<std::size_t>(static_cast<std::size_t>(options.block_frames), n);
  const std::size_t blocks = (n + block - 1) / block;
  std::uniform_int_distribution<std::size_t> start(0, n - block);
  std::vector<Eigen::Vector3d> source, target;
  double translation_sum_sq = 0.0;
  double rotation_sum_sq = 0.0;
  int replicates = 0;
  const Eigen::Quaterniond reference_inverse = reference.rotation.conjugate();
  for (int r = 0; r < options.bootstrap_resamples; ++r) {
    source.clear();
    target.clear();
    for (std::size_t b = 0; b < blocks; ++b) {
      const std::size_t first = start(*random);
      for (std::size_t f = first; f < first + block; ++f) {
        const FrameRange& range = pairs.frames[f];
        source.insert(source.end(),
                      pairs.device_points.begin() + static_cast<std::ptrdiff_t>(range.begin),
                      pairs.device_points.begin() + static_cast<std::ptrdiff_t>(range.begin + range.count));
        target.insert(target.end(),
                      pairs.master_points.begin() + static_cast<std::ptrdiff_t>(range.begin),
                      pairs.master_points.begin() + static_cast<std::ptrdiff_t>(range.begin + range.count));
      }
    }
    const StatusOr<RigidFit> fit = FitRigidTransform(source, target);
    if (!fit.ok()) continue;
    const Rigid3d& replicate = fit->target_from_source;
    translation_sum_sq += (replicate * centre_in_device - reference * centre_in_device).squaredNorm();
    rotation_sum_sq += RotationToRodrigues(reference_inverse * replicate.rotation).squaredNorm();
    ++replicates;
  }
  if (replicates < 2) return false;
  // Spread about the full-sample fit (the bootstrap's centre), the 1-sigma length of the error vector.
  *translation_sigma_mm = std::sqrt(translation_sum_sq / (replicates - 1));
  *rotation_sigma_deg = std::sqrt(rotation_sum_sq / (replicates - 1)) * kRadToDeg;
  return true;
}

std::string Fixed(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

}  // namespace

void CalibrationCheckOptions::Check() const {
  joints.Check();
  THROW_CHECK_GE(bootstrap_resamples, 20, "bootstrap_resamples must be at least 20");
  THROW_CHECK_GE(block_frames, 1, "block_frames must be at least 1");
  THROW_CHECK_GE(random_seed, -1, "random_seed must be -1 (nondeterministic) or a seed >= 0");
  THROW_CHECK(std::isfinite(systematic_translation_mm) && systematic_translation_mm >= 0.0,
              "systematic_translation_mm must be finite and >= 0");
  THROW_CHECK(std::isfinite(systematic_rotation_deg) && systematic_rotation_deg >= 0.0,
              "systematic_rotation_deg must be finite and >= 0");
  THROW_CHECK(std::isfinite(significance_sigmas) && significance_sigmas > 0.0,
              "significance_sigmas must be finite and > 0");
  THROW_CHECK(std::isfinite(min_translation_change_mm) && min_translation_change_mm >= 0.0,
              "min_translation_change_mm must be finite and >= 0");
  THROW_CHECK(std::isfinite(min_rotation_change_deg) && min_rotation_change_deg >= 0.0,
              "min_rotation_change_deg must be finite and >= 0");
  THROW_CHECK(std::isfinite(joint_significance_sigmas) && joint_significance_sigmas > 0.0,
              "joint_significance_sigmas must be finite and > 0");
}

std::string CalibrationCheckResult::Report() const {
  std::string out;
  char buffer[512];
  std::snprintf(buffer,
                sizeof(buffer),
                "%-16s %7s %7s %19s %6s %20s %6s %10s\n",
                "device",
                "frames",
                "pairs",
                "translation mm",
                "sig.",
                "rotation deg",
                "sig.",
                "camera mm");
  out += buffer;
  for (const DeviceCalibrationCheck& d : devices) {
    const std::string translation =
        Fixed(d.translation_difference_mm, 1) + " ± " + Fixed(d.translation_total_sigma_mm, 1);
    const std::string rotation =
        Fixed(d.rotation_difference_deg, 2) + " ± " + Fixed(d.rotation_total_sigma_deg, 2);
    std::snprintf(buffer,
                  sizeof(buffer),
                  "%-16s %7d %7d %20s %6.1f %21s %6.1f %10.1f\n",
                  d.serial.c_str(),
                  d.frames_used,
                  d.joint_pairs_used,
                  translation.c_str(),
                  d.translation_significance,
                  rotation.c_str(),
                  d.rotation_significance,
                  d.camera_translation_difference_mm);
    out += buffer;
  }
  for (const DeviceCalibrationCheck& d : devices) {
    out += "device '" + d.serial + "': ";
    if (!d.moved) {
      out += "ok\n";
      continue;
    }
    out += "MOVED (";
    out += "translation " + Fixed(d.translation_difference_mm, 1) + " mm, " +
           Fixed(d.translation_significance, 1) + " sigma; rotation " + Fixed(d.rotation_difference_deg, 2) +
           " deg, " + Fixed(d.rotation_significance, 1) + " sigma; together " +
           Fixed(d.joint_significance, 1) + " sigma)\n";
  }
  for (const std::string& warning : warnings) out += "warning: " + warning + "\n";
  return out;
}

StatusOr<CalibrationCheckResult> CheckCalibration(const RigCalibration& rig,
                                                  const std::vector<DeviceStream>& streams,
                                                  const std::vector<SyncedSet>& sets,
                                                  const CalibrationCheckOptions& options) {
  options.Check();
  THROW_CHECK(!streams.empty(), "CheckCalibration needs the take's streams");
  if (streams.size() < 2) {
    return InvalidArgumentError(
        "checking a calibration needs at least two device streams (master and a "
        "subordinate), got " +
        std::to_string(streams.size()));
  }
  if (rig.devices.empty() || rig.devices[0].serial != streams[0].info.serial) {
    return InvalidArgumentError("the take's master '" + streams[0].info.serial + "' (" +
                                streams[0].info.source + ") is not the calibration's master" +
                                (rig.devices.empty() ? std::string() : " '" + rig.devices[0].serial + "'"));
  }
  std::vector<const DeviceInfo*> infos;
  for (const DeviceStream& stream : streams) infos.push_back(&stream.info);
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<DeviceJointMap> maps, DeviceJointMaps(rig, infos));

  // The take's joints as the rig sees them: each device's depth offset removed.
  std::vector<DeviceStream> corrected = streams;
  for (std::size_t d = 0; d < corrected.size(); ++d) {
    for (BodyFrame& frame : corrected[d].frames) maps[d].CorrectFrame(&frame);
  }
  JointCalibrationOptions joints = options.joints;
  joints.depth_offsets = DepthOffsetMode::kOff;
  JointCalibrationSummary summary;
  KINMOCAP_ASSIGN_OR_RETURN(const RigCalibration take,
                            CalibrateFromJoints(corrected, sets, joints, &summary));

  CalibrationCheckResult out;
  out.warnings = summary.warnings;
  std::mt19937_64 random(options.random_seed >= 0 ? static_cast<std::uint64_t>(options.random_seed)
                                                  : std::random_device{}());
  for (std::size_t d = 1; d < streams.size(); ++d) {
    DeviceCalibrationCheck& check = out.devices.emplace_back();
    check.serial = streams[d].info.serial;
    const DeviceExtrinsics& in_rig = rig.devices[static_cast<std::size_t>(*rig.FindSerial(check.serial))];
    check.rig_master_depth_from_device_depth = in_rig.master_depth_from_device_depth;
    check.take_master_depth_from_device_depth = take.devices[d].master_depth_from_device_depth;
    const Rigid3d& a = check.rig_master_depth_from_device_depth;
    const Rigid3d& b = check.take_master_depth_from_device_depth;
    check.camera_translation_difference_mm = TranslationDistanceMm(a, b);
    check.rotation_difference_deg = RotationDistanceDeg(a, b);

    const InlierPairs pairs = CollectInlierPairs(corrected, sets, d, b, joints);
    check.frames_used = static_cast<int>(pairs.frames.size());
    check.joint_pairs_used = static_cast<int>(pairs.device_points.size());
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& p : pairs.device_points) centre += p;
    if (!pairs.device_points.empty()) centre /= static_cast<double>(pairs.device_points.size());
    check.centre_in_device_mm = centre;
    check.translation_difference_mm = (b * centre - a * centre).norm();
    if (pairs.frames.size() < 2 ||
        !BootstrapSigma(
            pairs, b, centre, options, &random, &check.translation_sigma_mm, &check.rotation_sigma_deg)) {
      return FailedPreconditionError("device '" + check.serial + "': too few frames with joint pairs (" +
                                     std::to_string(pairs.frames.size()) +
                                     ") to estimate the uncertainty of this take's calibration");
    }
    const auto total = [](double a_sigma, double b_sigma, double c_sigma) {
      return std::sqrt(a_sigma * a_sigma + b_sigma * b_sigma + c_sigma * c_sigma);
    };
    check.translation_total_sigma_mm =
        total(check.translation_sigma_mm, in_rig.translation_sigma_mm, options.systematic_translation_mm);
    check.rotation_total_sigma_deg =
        total(check.rotation_sigma_deg, in_rig.rotation_sigma_deg, options.systematic_rotation_deg);
    const auto ratio = [](double difference, double sigma) {
      return sigma > 0.0 ? difference / sigma
                         : (difference > 0.0 ? std::numeric_limits<double>::infinity() : 0.0);
    };
    check.translation_significance = ratio(check.translation_difference_mm, check.translation_total_sigma_mm);
    check.rotation_significance = ratio(check.rotation_difference_deg, check.rotation_total_sigma_deg);
    const bool translation_moved = check.translation_significance >= options.significance_sigmas &&
                                   check.translation_difference_mm >= options.min_translation_change_mm;
    const bool rotation_moved = check.rotation_significance >= options.significance_sigmas &&
                                check.rotation_difference_deg >= options.min_rotation_change_deg;
    check.joint_significance = std::hypot(check.translation_significance, check.rotation_significance);
    const bool jointly_moved = check.joint_significance >= options.joint_significance_sigmas &&
                               (check.translation_difference_mm >= options.min_translation_change_mm ||
                                check.rotation_difference_deg >= options.min_rotation_change_deg);
    check.moved = translation_moved || rotation_moved || jointly_moved;
    out.any_moved = out.any_moved || check.moved;
  }
  return out;
}

}  // namespace kinmocap
