// Synthetic test signals and figures shared by the filter tests.
//
// Noise model: per axis, white Gaussian noise averaged over 3 consecutive frames and scaled to the
// requested std. Its autocorrelation (2/3, 1/3, 0 at lags 1, 2, 3 frames) matches what the real
// Azure Kinect body-tracking recording in tests/data/pymocapviewer-azure-vicon shows for still
// joints (ANKLE_LEFT / FOOT_LEFT horizontal axes, high-passed: ~0.67, ~0.36, ~0.03).
#pragma once

#include "kinmocap/model/fused_body.h"
#include "kinmocap/skeleton/joints.h"

#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

namespace kinmocap::testing {

inline constexpr double kFrameRateHz = 30.0;

// Timestamp of frame i at 30 fps (µs, rounded).
inline std::chrono::microseconds FrameTime(int i) {
  return std::chrono::microseconds(static_cast<std::int64_t>(std::llround(i * 1e6 / kFrameRateHz)));
}
inline double Seconds(std::chrono::microseconds t) { return static_cast<double>(t.count()) * 1e-6; }

// n samples of temporally correlated noise, std sigma_mm per axis.
inline std::vector<Eigen::Vector3d> CorrelatedNoise(int n, double sigma_mm, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<Eigen::Vector3d> white(static_cast<std::size_t>(n) + 2);
  for (Eigen::Vector3d& w : white) w = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
  std::vector<Eigen::Vector3d> noise(static_cast<std::size_t>(n));
  const double scale = sigma_mm / std::sqrt(3.0);
  for (std::size_t i = 0; i < noise.size(); ++i) noise[i] = (white[i] + white[i + 1] + white[i + 2]) * scale;
  return noise;
}

// sqrt(mean |p - mean(p)|^2) over samples [from, end): the 3-D position std, mm.
inline double PositionStd(const std::vector<Eigen::Vector3d>& p, std::size_t from) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t i = from; i < p.size(); ++i) mean += p[i];
  mean /= static_cast<double>(p.size() - from);
  double sum_sq = 0.0;
  for (std::size_t i = from; i < p.size(); ++i) sum_sq += (p[i] - mean).squaredNorm();
  return std::sqrt(sum_sq / static_cast<double>(p.size() - from));
}

// Mean |p[i+1] - 2 p[i] + p[i-1]| over samples [from, end): jitter, mm/frame^2.
inline double MeanAcceleration(const std::vector<Eigen::Vector3d>& p, std::size_t from) {
  double sum = 0.0;
  int n = 0;
  for (std::size_t i = std::max<std::size_t>(from, 1); i + 1 < p.size(); ++i, ++n) {
    sum += (p[i + 1] - 2.0 * p[i] + p[i - 1]).norm();
  }
  return sum / n;
}

// The time shift (s, in [0, max_shift_s]) that best aligns `filtered` with the true trajectory
// delayed by it: argmin over tau of sum |filtered[i] - truth(t_i - tau)|^2, over samples [from, end),
// on a 0.1 ms grid.
inline double BestAlignmentLag(const std::vector<Eigen::Vector3d>& filtered,
                               const std::vector<double>& times_s,
                               const std::function<Eigen::Vector3d(double)>& truth,
                               std::size_t from,
                               double max_shift_s = 0.1) {
  double best_tau = 0.0;
  double best_cost = INFINITY;
  for (double tau = 0.0; tau <= max_shift_s; tau += 1e-4) {
    double cost = 0.0;
    for (std::size_t i = from; i < filtered.size(); ++i)
      cost += (filtered[i] - truth(times_s[i] - tau)).squaredNorm();
    if (cost < best_cost) {
      best_cost = cost;
      best_tau = tau;
    }
  }
  return best_tau;
}

// Offset of every joint from its parent in a standing pose (mm, +Y up, facing +Z; left = +X).
inline Eigen::Vector3d OffsetFromParent(JointId joint) {
  switch (joint) {
    case JointId::kPelvis:
      return {0, 0, 0};
    case JointId::kSpineNavel:
      return {0, 200, 0};
    case JointId::kSpineChest:
      return {0, 180, 10};
    case JointId::kNeck:
      return {0, 220, 0};
    case JointId::kClavicleLeft:
      return {40, 150, 0};
    case JointId::kShoulderLeft:
      return {150, 0, 0};
    case JointId::kElbowLeft:
      return {20, -280, 0};
    case JointId::kWristLeft:
      return {0, -250, 30};
    case JointId::kHandLeft:
      return {0, -80, 0};
    case JointId::kHandtipLeft:
      return {0, -90, 0};
    case JointId::kThumbLeft:
      return {-30, -60, 20};
    case JointId::kClavicleRight:
      return {-40, 150, 0};
    case JointId::kShoulderRight:
      return {-150, 0, 0};
    case JointId::kElbowRight:
      return {-20, -280, 0};
    case JointId::kWristRight:
      return {0, -250, 30};
    case JointId::kHandRight:
      return {0, -80, 0};
    case JointId::kHandtipRight:
      return {0, -90, 0};
    case JointId::kThumbRight:
      return {30, -60, 20};
    case JointId::kHipLeft:
      return {90, -20, 0};
    case JointId::kKneeLeft:
      return {0, -420, 10};
    case JointId::kAnkleLeft:
      return {0, -400, -20};
    case JointId::kFootLeft:
      return {0, -60, 140};
    case JointId::kHipRight:
      return {-90, -20, 0};
    case JointId::kKneeRight:
      return {0, -420, 10};
    case JointId::kAnkleRight:
      return {0, -400, -20};
    case JointId::kFootRight:
      return {0, -60, 140};
    case JointId::kHead:
      return {0, 160, 20};
    case JointId::kNose:
      return {0, 20, 100};
    case JointId::kEyeLeft:
      return {35, 40, 80};
    case JointId::kEarLeft:
      return {75, 10, -10};
    case JointId::kEyeRight:
      return {-35, 40, 80};
    case JointId::kEarRight:
      return {-75, 10, -10};
  }
  return {0, 0, 0};
}

// The standing skeleton, rotated by `rotation` about the pelvis and placed at `pelvis_mm`; every
// joint at `confidence`, identity orientation.
inline FusedBody StandingBody(const Eigen::Vector3d& pelvis_mm,
                              const Eigen::Matrix3d& rotation = Eigen::Matrix3d::Identity(),
                              std::uint32_t person_id = 0,
                              Confidence confidence = Confidence::kMedium) {
  FusedBody body;
  body.person_id = person_id;
  std::array<Eigen::Vector3d, kNumJoints> local{};
  for (JointId j : AllJoints()) {
    const std::optional<JointId> parent = JointParent(j);
    local[Index(j)] = (parent ? local[Index(*parent)] : Eigen::Vector3d::Zero()) + OffsetFromParent(j);
  }
  for (JointId j : AllJoints()) {
    FusedJoint& joint = body.joint(j);
    joint.position_mm = (pelvis_mm + rotation * local[Index(j)]).cast<float>();
    joint.confidence = confidence;
    joint.contributing_devices = 0b11;
    joint.sigma_mm = 8.0f;
  }
  return body;
}

}  // namespace kinmocap::testing
