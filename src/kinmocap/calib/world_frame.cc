#include "kinmocap/calib/world_frame.h"

#include "kinmocap/util/check.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

namespace kinmocap {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

bool IsFootJoint(JointId joint) {
  return joint == JointId::kAnkleLeft || joint == JointId::kAnkleRight || joint == JointId::kFootLeft ||
         joint == JointId::kFootRight;
}

bool IsAnkle(JointId joint) { return joint == JointId::kAnkleLeft || joint == JointId::kAnkleRight; }

// A unit vector perpendicular to `n` (unit).
Eigen::Vector3d Perpendicular(const Eigen::Vector3d& n) {
  const Eigen::Vector3d other = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return n.cross(other).normalized();
}

struct Contact {
  Eigen::Vector3d position_mm;
  double height_above_floor_mm = 0.0;  // the joint's height on contact
  int track = 0;                       // index into the tracks (own floor offset)
};

// A track's joint, in time order, smoothed (centred moving average of `smoothing_s`).
struct JointSeries {
  int track = 0;
  JointId joint = JointId::kAnkleLeft;
  std::vector<double> time_s;
  std::vector<Eigen::Vector3d> position_mm;
};

std::vector<JointSeries> SmoothedSeries(const std::vector<const FootSample*>& samples, double smoothing_s) {
  std::map<std::pair<int, int>, std::vector<const FootSample*>> groups;
  for (const FootSample* s : samples) groups[{s->track, static_cast<int>(Index(s->joint))}].push_back(s);
  std::vector<JointSeries> series;
  std::map<int, int> track_index;
  for (auto& [key, members] : groups) {
    std::stable_sort(members.begin(), members.end(), [](const FootSample* a, const FootSample* b) {
      return a->time_s < b->time_s;
    });
    JointSeries& out = series.emplace_back();
    out.track = track_index.emplace(key.first, static_cast<int>(track_index.size())).first->second;
    out.joint = members.front()->joint;
    const double half = 0.5 * smoothing_s;
    std::size_t lo = 0, hi = 0;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < members.size(); ++i) {
      const double t = members[i]->time_s;
      while (hi < members.size() && members[hi]->time_s <= t + half) sum += members[hi++]->position_mm;
      while (members[lo]->time_s < t - half) sum -= members[lo++]->position_mm;
      out.time_s.push_back(t);
      out.position_mm.push_back(sum / static_cast<double>(hi - lo));
    }
  }
  return series;
}

// Step 2: per track and joint, per window, the samples at or below the percentile of heights along `up`.
std::vector<Contact> SelectContacts(const std::vector<JointSeries>& series,
                                    const Eigen::Vector3d& up,
                                    const WorldFrameOptions& options) {
  std::vector<Contact> contacts;
  for (const JointSeries& joint : series) {
    const double height_mm = IsAnkle(joint.joint) ? options.ankle_height_mm : options.foot_height_mm;
    std::size_t begin = 0;
    while (begin < joint.time_s.size()) {
      const long long window =
          static_cast<long long>(std::floor(joint.time_s[begin] / options.contact_window_s));
      std::size_t end = begin;
      while (end < joint.time_s.size() &&
             static_cast<long long>(std::floor(joint.time_s[end] / options.contact_window_s)) == window)
        ++end;
      if (static_cast<int>(end - begin) >= options.min_window_samples) {
        std::vector<double> heights;
        for (std::size_t i = begin; i < end; ++i) heights.push_back(up.dot(joint.position_mm[i]));
        std::vector<double> sorted = heights;
        const std::size_t k = std::min(sorted.size() - 1,
                                       static_cast<std::size_t>(std::floor(
                                           options.contact_percentile / 100.0 * (sorted.size() - 1) + 1e-9)));
        std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k), sorted.end());
        for (std::size_t i = begin; i < end; ++i) {
          if (heights[i - begin] <= sorted[k])
            contacts.push_back({joint.position_mm[i], height_mm, joint.track});
        }
      }
      begin = end;
    }
  }
  return contacts;
}

struct PlaneFit {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset_mm = 0.0;  // floor: normal · x = offset_mm
  int inliers = 0;
  double rms_mm = 0.0;
  double extent_mm[2] = {0.0, 0.0};
  bool spans_floor = false;
};

// Huber weight of a residual.
double HuberWeight(double residual_mm, double threshold_mm) {
  const double a = std::abs(residual_mm);
  return a <= threshold_mm ? 1.0 : threshold_mm / a;
}

// Step 3: IRLS plane fit of the contacts moved down by their joint heights, one offset per track. With
// `fixed_normal` only the offsets are fitted. `normal_hint` orients the normal (and starts the iteration).
PlaneFit FitFloor(const std::vector<Contact>& contacts,
                  int num_tracks,
                  const Eigen::Vector3d& normal_hint,
                  bool fixed_normal,
                  const WorldFrameOptions& options) {
  PlaneFit fit;
  fit.normal = normal_hint.normalized();
  const std::size_t n = contacts.size();
  std::vector<double> weights(n, 1.0);
  std::vector<Eigen::Vector3d> points(n);
  std::vector<double> track_offset(static_cast<std::size_t>(num_tracks), 0.0);
  auto shifted = [&](const Eigen::Vector3d& normal) {
    for (std::size_t i = 0; i < n; ++i)
      points[i] = contacts[i].position_mm - contacts[i].height_above_floor_mm * normal;
  };
  auto residual = [&](std::size_t i) { return fit.normal.dot(points[i]) - track_offset[contacts[i].track]; };
  // Start: each track's median offset along the hint.
  shifted(fit.normal);
  for (int t = 0; t < num_tracks; ++t) {
    std::vector<double> offsets;
    for (std::size_t i = 0; i < n; ++i)
      if (contacts[i].track == t) offsets.push_back(fit.normal.dot(points[i]));
    if (offsets.empty()) continue;
    std::nth_element(
        offsets.begin(), offsets.begin() + static_cast<std::ptrdiff_t>(offsets.size() / 2), offsets.end());
    track_offset[t] = offsets[offsets.size() / 2];
  }
  std::vector<double> track_weight(static_cast<std::size_t>(num_tracks), 0.0);
  for (int iteration = 0; iteration < options.irls_iterations; ++iteration) {
    shifted(fit.normal);
    std::vector<Eigen::Vector3d> centroid(static_cast<std::size_t>(num_tracks), Eigen::Vector3d::Zero());
    std::fill(track_weight.begin(), track_weight.end(), 0.0);
    for (std::size_t i = 0; i < n; ++i) {
      weights[i] = HuberWeight(residual(i), options.inlier_threshold_mm);
      track_weight[contacts[i].track] += weights[i];
      centroid[contacts[i].track] += weights[i] * points[i];
    }
    for (int t = 0; t < num_tracks; ++t)
      if (track_weight[t] > 0.0) centroid[t] /= track_weight[t];
    if (!fixed_normal) {
      Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
      double weight_sum = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d d = points[i] - centroid[contacts[i].track];
        scatter += weights[i] * d * d.transpose();
        weight_sum += weights[i];
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter / weight_sum);
      Eigen::Vector3d normal = solver.eigenvectors().col(0);  // smallest eigenvalue
      if (normal.dot(normal_hint) < 0.0) normal = -normal;
      fit.normal = normal.normalized();
    }
    for (int t = 0; t < num_tracks; ++t) track_offset[t] = fit.normal.dot(centroid[t]);
  }
  // The floor: the contact-weighted mean of the tracks' offsets; inliers, RMS and extent.
  shifted(fit.normal);
  double weight_sum = 0.0;
  fit.offset_mm = 0.0;
  for (int t = 0; t < num_tracks; ++t) {
    fit.offset_mm += track_weight[t] * track_offset[t];
    weight_sum += track_weight[t];
  }
  if (weight_sum > 0.0) fit.offset_mm /= weight_sum;
  const Eigen::Vector3d a = Perpendicular(fit.normal);
  const Eigen::Vector3d b = fit.normal.cross(a);
  double sum_sq = 0.0;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  std::vector<Eigen::Vector2d> in_plane;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = residual(i);
    if (std::abs(r) > options.inlier_threshold_mm) continue;
    ++fit.inliers;
    sum_sq += r * r;
    in_plane.emplace_back(a.dot(points[i]), b.dot(points[i]));
    mean += in_plane.back();
  }
  if (fit.inliers > 0) {
    fit.rms_mm = std::sqrt(sum_sq / fit.inliers);
    mean /= fit.inliers;
    Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
    for (const Eigen::Vector2d& q : in_plane) covariance += (q - mean) * (q - mean).transpose();
    covariance /= fit.inliers;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> solver(covariance);
    fit.extent_mm[0] = 4.0 * std::sqrt(std::max(0.0, solver.eigenvalues()(1)));  // 2-sigma each side
    fit.extent_mm[1] = 4.0 * std::sqrt(std::max(0.0, solver.eigenvalues()(0)));
  }
  fit.spans_floor = fit.extent_mm[1] >= options.min_floor_extent_mm;
  return fit;
}

Eigen::Vector3d ProjectOnFloor(const Eigen::Vector3d& point, const Eigen::Vector3d& up, double offset_mm) {
  return point - (up.dot(point) - offset_mm) * up;
}

}  // namespace

std::string_view WorldUpAxisName(WorldUpAxis axis) { return axis == WorldUpAxis::kY ? "y" : "z"; }
std::optional<WorldUpAxis> WorldUpAxisFromName(std::string_view name) {
  if (name == "z") return WorldUpAxis::kZ;
  if (name == "y") return WorldUpAxis::kY;
  return std::nullopt;
}
std::string_view UpSourceName(UpSource source) {
  switch (source) {
    case UpSource::kGravity:
      return "gravity";
    case UpSource::kFloor:
      return "floor";
    case UpSource::kAuto:
      break;
  }
  return "auto";
}
std::string_view WorldOriginName(WorldOrigin origin) {
  return origin == WorldOrigin::kPelvis ? "pelvis" : "rig_centre";
}

void WorldFrameOptions::Check() const {
  THROW_CHECK(!joints.empty(), "world frame: no foot joints");
  for (JointId joint : joints)
    THROW_CHECK(IsFootJoint(joint),
                "world frame: joints must be ANKLE_* or FOOT_*, got " + std::string(JointName(joint)));
  THROW_CHECK_GT(contact_window_s, 0.0, "contact_window_s");
  THROW_CHECK_LE(contact_window_s, 600.0, "contact_window_s");
  THROW_CHECK_GT(contact_percentile, 0.0, "contact_percentile");
  THROW_CHECK_LE(contact_percentile, 100.0, "contact_percentile");
  THROW_CHECK_GE(min_window_samples, 1, "min_window_samples");
  THROW_CHECK_GE(smoothing_s, 0.0, "smoothing_s");
  THROW_CHECK_LE(smoothing_s, 10.0, "smoothing_s");
  THROW_CHECK_GE(contact_iterations, 1, "contact_iterations");
  THROW_CHECK_GT(inlier_threshold_mm, 0.0, "inlier_threshold_mm");
  THROW_CHECK_LE(inlier_threshold_mm, 1000.0, "inlier_threshold_mm");
  THROW_CHECK_GE(irls_iterations, 1, "irls_iterations");
  THROW_CHECK_GE(ankle_height_mm, 0.0, "ankle_height_mm");
  THROW_CHECK_LE(ankle_height_mm, 300.0, "ankle_height_mm");
  THROW_CHECK_GE(foot_height_mm, 0.0, "foot_height_mm");
  THROW_CHECK_LE(foot_height_mm, 300.0, "foot_height_mm");
  THROW_CHECK_GT(min_floor_extent_mm, 0.0, "min_floor_extent_mm");
  THROW_CHECK_GE(min_contacts, 3, "min_contacts");
}

void GravityOptions::Check() const {
  THROW_CHECK_GT(window_s, 0.0, "gravity window_s");
  THROW_CHECK_LE(window_s, 60.0, "gravity window_s");
  THROW_CHECK_GT(max_gyro_radps, 0.0, "max_gyro_radps");
  THROW_CHECK_LE(max_gyro_radps, 10.0, "max_gyro_radps");
  THROW_CHECK_GT(max_accel_std_mps2, 0.0, "max_accel_std_mps2");
  THROW_CHECK_LE(max_accel_std_mps2, 10.0, "max_accel_std_mps2");
  THROW_CHECK_GE(min_window_samples, 1, "gravity min_window_samples");
  THROW_CHECK_GT(min_magnitude_mps2, 0.0, "min_magnitude_mps2");
  THROW_CHECK_GT(max_magnitude_mps2, min_magnitude_mps2, "max_magnitude_mps2");
}

WorldFrame WorldFrameResult::ToWorldFrame(WorldUpAxis up_axis) const {
  WorldFrame frame;
  frame.world_from_master_color = world_from_master_color;
  frame.up_axis = up_axis;
  frame.up_source = up_source;
  frame.origin = origin;
  frame.floor_rms_mm = floor_rms_mm;
  frame.floor_contacts = inliers;
  return frame;
}

Rigid3d WorldFromMasterColor(const Eigen::Vector3d& up_in,
                             double floor_offset_mm,
                             const Eigen::Vector3d& origin_in,
                             const Eigen::Vector3d& master_position_mm,
                             WorldUpAxis up_axis) {
  const Eigen::Vector3d up = up_in.normalized();
  const Eigen::Vector3d origin = ProjectOnFloor(origin_in, up, floor_offset_mm);
  Eigen::Vector3d toward_master = master_position_mm - origin;
  toward_master -= up.dot(toward_master) * up;
  if (toward_master.norm() < 100.0) {
    // The origin is (nearly) below the master: forward is the master's optical axis (+Z), reversed.
    toward_master = -Eigen::Vector3d::UnitZ();
    toward_master -= up.dot(toward_master) * up;
    if (toward_master.norm() < 1e-6) toward_master = Perpendicular(up);  // master looking straight down
  }
  const Eigen::Vector3d forward = toward_master.normalized();
  const Eigen::Vector3d left = up.cross(forward);
  Eigen::Matrix3d world_from_master_color_rotation;
  if (up_axis == WorldUpAxis::kZ) {
    world_from_master_color_rotation.row(0) = forward.transpose();
    world_from_master_color_rotation.row(1) = left.transpose();
    world_from_master_color_rotation.row(2) = up.transpose();
  } else {
    world_from_master_color_rotation.row(0) = left.transpose();
    world_from_master_color_rotation.row(1) = up.transpose();
    world_from_master_color_rotation.row(2) = forward.transpose();
  }
  return Rigid3d::FromRotationMatrix(world_from_master_color_rotation,
                                     -(world_from_master_color_rotation * origin));
}

StatusOr<WorldFrameResult> EstimateWorldFrame(const WorldFrameInput& input,
                                              const WorldFrameOptions& options) {
  options.Check();
  if (input.device_positions_mm.empty()) return InvalidArgumentError("world frame: no device positions");
  for (const Eigen::Vector3d& p : input.device_positions_mm)
    if (!p.allFinite()) return InvalidArgumentError("world frame: a device position is not finite");
  if (options.up_source == UpSource::kGravity && !input.gravity_up) {
    return InvalidArgumentError(
        "world frame: up from gravity was asked for, but the input has no IMU gravity");
  }
  if (input.gravity_up && (!input.gravity_up->allFinite() || input.gravity_up->norm() <= 0.0)) {
    return InvalidArgumentError("world frame: the gravity direction is zero or not finite");
  }
  if (options.origin == WorldOrigin::kPelvis && !input.pelvis_start_mm) {
    return InvalidArgumentError("world frame: origin below the pelvis, but no pelvis was seen");
  }
  WorldFrameResult result;
  // Foot samples used.
  bool any_confidence = false;
  for (const FootSample& s : input.feet) any_confidence = any_confidence || s.confidence.has_value();
  std::vector<const FootSample*> samples;
  for (const FootSample& s : input.feet) {
    if (std::find(options.joints.begin(), options.joints.end(), s.joint) == options.joints.end()) continue;
    if (!s.position_mm.allFinite()) continue;
    if (any_confidence && (!s.confidence || *s.confidence < options.min_confidence)) continue;
    samples.push_back(&s);
  }
  if (!input.feet.empty() && !any_confidence)
    result.notes.push_back("no confidences given: every foot sample used");
  if (samples.empty()) {
    return FailedPreconditionError(
        "world frame: the feet were never seen" +
        std::string(any_confidence ? " with confidence " +
                                         std::string(ConfidenceName(options.min_confidence)) + " or higher"
                                   : "") +
        " (" + std::to_string(input.feet.size()) +
        " foot samples); the floor needs a take where the person walks with the feet in view");
  }

  const bool up_from_gravity = input.gravity_up && options.up_source != UpSource::kFloor;
  // Step 1: the up hint; the normal is oriented toward the devices' side.
  Eigen::Vector3d up = input.gravity_up ? input.gravity_up->normalized() : Eigen::Vector3d(0.0, -1.0, 0.0);
  Eigen::Vector3d device_mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : input.device_positions_mm) device_mean += p;
  device_mean /= static_cast<double>(input.device_positions_mm.size());

  PlaneFit floor;
  PlaneFit free_floor;  // the floor's own normal (for up from the floor, and the diagnostic)
  std::vector<Contact> contacts;
  const std::vector<JointSeries> series = SmoothedSeries(samples, options.smoothing_s);
  int num_tracks = 0;
  for (const JointSeries& joint : series) num_tracks = std::max(num_tracks, joint.track + 1);
  for (int iteration = 0; iteration < options.contact_iterations; ++iteration) {
    contacts = SelectContacts(series, up, options);
    if (static_cast<int>(contacts.size()) < options.min_contacts) break;
    free_floor = FitFloor(contacts, num_tracks, up, /*fixed_normal=*/false, options);
    if (up_from_gravity) {
      floor = FitFloor(contacts, num_tracks, up, /*fixed_normal=*/true, options);
    } else {
      floor = free_floor;
      if (!floor.spans_floor) break;
      up = floor.normal;
    }
  }
  result.contacts = static_cast<int>(contacts.size());
  if (static_cast<int>(contacts.size()) < options.min_contacts || floor.inliers < options.min_contacts) {
    return FailedPreconditionError("world frame: only " + std::to_string(std::max(floor.inliers, 0)) +
                                   " floor contacts (at least " + std::to_string(options.min_contacts) +
                                   " needed) from " + std::to_string(samples.size()) + " foot samples");
  }
  if (!up_from_gravity && !floor.spans_floor) {
    return FailedPreconditionError(
        "world frame: the foot contacts span only " + std::to_string(static_cast<int>(floor.extent_mm[1])) +
        " mm (at least " + std::to_string(static_cast<int>(options.min_floor_extent_mm)) +
        " needed to fit the floor's tilt); walk around the capture volume, or give gravity (IMU)");
  }
  up = floor.normal;
  if (up.dot(device_mean) - floor.offset_mm < 0.0) {
    // The devices stand above the floor: flip a normal that points down.
    up = -up;
    floor.offset_mm = -floor.offset_mm;
  }
  result.up_in_master_color = up;
  result.floor_offset_mm = floor.offset_mm;
  result.up_source = up_from_gravity ? "gravity" : "floor";
  result.inliers = floor.inliers;
  result.floor_rms_mm = floor.rms_mm;
  result.floor_extent_mm[0] = floor.extent_mm[0];
  result.floor_extent_mm[1] = floor.extent_mm[1];
  if (free_floor.spans_floor) {
    Eigen::Vector3d normal = free_floor.normal;
    if (normal.dot(up) < 0.0) normal = -normal;
    result.floor_normal_in_master_color = normal;
    if (input.gravity_up) {
      result.floor_gravity_angle_deg =
          std::acos(std::clamp(normal.dot(input.gravity_up->normalized()), -1.0, 1.0)) * kRadToDeg;
    }
  } else if (up_from_gravity) {
    result.notes.push_back(
        "the foot contacts do not span the floor: the floor's tilt was not checked against gravity");
  }
  // Step 4-5.
  const Eigen::Vector3d origin =
      options.origin == WorldOrigin::kPelvis ? *input.pelvis_start_mm : device_mean;
  result.origin = std::string(WorldOriginName(options.origin));
  result.world_from_master_color =
      WorldFromMasterColor(up, floor.offset_mm, origin, input.device_positions_mm[0], options.up_axis);
  return result;
}

StatusOr<GravityEstimate> EstimateGravityFromImu(const std::vector<ImuReading>& samples,
                                                 const GravityOptions& options) {
  options.Check();
  if (samples.empty()) return FailedPreconditionError("gravity: no IMU samples");
  GravityEstimate estimate;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  const double t0 = samples.front().time_s;
  std::size_t begin = 0;
  while (begin < samples.size()) {
    const long long window =
        static_cast<long long>(std::floor((samples[begin].time_s - t0) / options.window_s));
    std::size_t end = begin;
    while (end < samples.size() &&
           static_cast<long long>(std::floor((samples[end].time_s - t0) / options.window_s)) == window)
      ++end;
    const std::size_t n = end - begin;
    bool still = static_cast<int>(n) >= options.min_window_samples;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (std::size_t i = begin; i < end; ++i) {
      mean += samples[i].accel_mps2;
      still = still && samples[i].accel_mps2.allFinite() && samples[i].gyro_radps.allFinite() &&
              samples[i].gyro_radps.norm() < options.max_gyro_radps;
    }
    if (still) {
      mean /= static_cast<double>(n);
      Eigen::Vector3d variance = Eigen::Vector3d::Zero();
      for (std::size_t i = begin; i < end; ++i) variance += (samples[i].accel_mps2 - mean).cwiseAbs2();
      variance /= static_cast<double>(n);
      still = variance.cwiseSqrt().maxCoeff() < options.max_accel_std_mps2;
    }
    if (still) {
      for (std::size_t i = begin; i < end; ++i) sum += samples[i].accel_mps2;
      estimate.samples_used += static_cast<int>(n);
      ++estimate.windows_used;
    } else {
      ++estimate.windows_rejected;
    }
    begin = end;
  }
  if (estimate.windows_used == 0) {
    return FailedPreconditionError("gravity: the IMU was never still (" +
                                   std::to_string(estimate.windows_rejected) + " windows of " +
                                   std::to_string(options.window_s) + " s rejected)");
  }
  const Eigen::Vector3d mean = sum / estimate.samples_used;
  estimate.magnitude_mps2 = mean.norm();
  if (estimate.magnitude_mps2 < options.min_magnitude_mps2 ||
      estimate.magnitude_mps2 > options.max_magnitude_mps2) {
    return FailedPreconditionError("gravity: the still accelerometer reads " +
                                   std::to_string(estimate.magnitude_mps2) + " m/s² (expected " +
                                   std::to_string(options.min_magnitude_mps2) + "-" +
                                   std::to_string(options.max_magnitude_mps2) + ")");
  }
  estimate.up_in_accelerometer = mean / estimate.magnitude_mps2;
  return estimate;
}

}  // namespace kinmocap
