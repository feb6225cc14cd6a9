#include "kinmocap/calib/depth_offset_refinement.h"

#include "kinmocap/calib/kabsch.h"
#include "kinmocap/skeleton/joints.h"
#include "kinmocap/util/check.h"
#include "kinmocap/util/statistics.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <cmath>
#include <memory>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

namespace kinmocap {
namespace {

// f(P, b) = P + b P/|P|: a joint at P (device depth frame) as the device reports it.
template <typename T>
void Displace(const T* p, const T& offset, T* out) {
  using std::sqrt;
  const T norm = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + T(1e-12));
  const T k = T(1.0) + offset / norm;
  out[0] = p[0] * k;
  out[1] = p[1] * k;
  out[2] = p[2] * k;
}

// One device's observation of X: q − (f(P, b) + beta) with P = X for the master and
// P = T_d⁻¹ X = R_startᵀ exp(−omega) (X − t) for a subordinate, pose = (omega, t); beta is the
// device's constant bias of this joint (device frame; held at 0 when per-joint biases are off).
template <typename T>
void ObservationResidual(const Eigen::Vector3d& q,
                         double weight,
                         const T* in_device,
                         const T* offset,
                         const T* beta,
                         T* residual) {
  T predicted[3];
  Displace(in_device, offset[0], predicted);
  for (int k = 0; k < 3; ++k) residual[k] = (T(q[k]) - predicted[k] - beta[k]) * weight;
}

// The expected cross-device disagreement of k4abt's joint j relative to the trunk's (docs/simulator.md
// §4.5, real two-device takes: trunk 11-19 mm median, hands 41-67 mm, feet up to 80 mm): the tracker
// fits a skeleton, so an error of a bone's direction is carried down the limb and grows towards its
// end. Each observation's residual is weighted by the inverse (weighted least squares).
double ExpectedErrorFactor(int joint) {
  switch (JointFromIndex(joint)) {
    case JointId::kPelvis:
    case JointId::kSpineNavel:
    case JointId::kSpineChest:
    case JointId::kNeck:
    case JointId::kClavicleLeft:
    case JointId::kClavicleRight:
    case JointId::kHipLeft:
    case JointId::kHipRight:
      return 1.0;
    case JointId::kShoulderLeft:
    case JointId::kShoulderRight:
    case JointId::kHead:
    case JointId::kNose:
    case JointId::kEyeLeft:
    case JointId::kEarLeft:
    case JointId::kEyeRight:
    case JointId::kEarRight:
      return 1.3;
    case JointId::kElbowLeft:
    case JointId::kElbowRight:
    case JointId::kKneeLeft:
    case JointId::kKneeRight:
      return 2.0;
    case JointId::kWristLeft:
    case JointId::kWristRight:
    case JointId::kAnkleLeft:
    case JointId::kAnkleRight:
      return 3.0;
    default:  // hands, hand tips, thumbs, feet
      return 3.7;
  }
}

// The master's observation of X_k (P = X_k).
struct MasterCost {
  MasterCost(const Eigen::Vector3d& observed, double w) : q(observed), weight(w) {}
  template <typename T>
  bool operator()(const T* x, const T* offset, const T* beta, T* residual) const {
    ObservationResidual(q, weight, x, offset, beta, residual);
    return true;
  }
  Eigen::Vector3d q;
  double weight;
};

// A subordinate's observation of X_k (P = T_d⁻¹ X_k).
struct DeviceCost {
  DeviceCost(const Eigen::Vector3d& observed, const Eigen::Matrix3d& start_rotation, double w)
      : q(observed), start_transpose(start_rotation.transpose()), weight(w) {}
  template <typename T>
  bool operator()(const T* x, const T* pose, const T* offset, const T* beta, T* residual) const {
    const T shifted[3] = {x[0] - pose[3], x[1] - pose[4], x[2] - pose[5]};
    const T minus_omega[3] = {-pose[0], -pose[1], -pose[2]};
    T rotated[3];
    ceres::AngleAxisRotatePoint(minus_omega, shifted, rotated);
    T in_device[3];
    for (int r = 0; r < 3; ++r) {
      in_device[r] = T(start_transpose(r, 0)) * rotated[0] + T(start_transpose(r, 1)) * rotated[1] +
                     T(start_transpose(r, 2)) * rotated[2];
    }
    ObservationResidual(q, weight, in_device, offset, beta, residual);
    return true;
  }
  Eigen::Vector3d q;
  Eigen::Matrix3d start_transpose;
  double weight;
};

// Zero-mean prior on a per-joint bias: beta · weight.
struct BiasPriorCost {
  explicit BiasPriorCost(double w) : weight(w) {}
  template <typename T>
  bool operator()(const T* beta, T* residual) const {
    for (int k = 0; k < 3; ++k) residual[k] = beta[k] * weight;
    return true;
  }
  double weight;
};

// One observation, for the covariance: its latent point, device, joint and cost.
struct BlockInfo {
  int point = 0;
  int device = 0;
  int joint = 0;
  const ceres::CostFunction* cost = nullptr;
};

// Checks the device indices and list sizes; the number of session devices (1 + the largest index)
// and which of them have pairs.
int CountDevices(const std::vector<DeviceJointPairs>& pairs, std::vector<bool>* seen) {
  int num_devices = 1;
  for (const DeviceJointPairs& p : pairs) {
    THROW_CHECK_GE(p.device, 1, "depth offset refinement: subordinate index must be >= 1");
    THROW_CHECK_EQ(
        p.device_points.size(), p.master_points.size(), "depth offset refinement: point lists differ");
    num_devices = std::max(num_devices, p.device + 1);
  }
  seen->assign(num_devices, false);
  for (const DeviceJointPairs& p : pairs) {
    THROW_CHECK(!(*seen)[p.device], "depth offset refinement: device listed twice");
    (*seen)[p.device] = true;
  }
  return num_devices;
}

// The result before any refinement: identity transforms, zero offsets and statistics.
DepthOffsetResult InitialResult(int num_devices) {
  DepthOffsetResult result;
  result.master_depth_from_device_depth.assign(num_devices, Rigid3d::Identity());
  result.offset_mm.assign(num_devices, 0.0);
  result.offset_sigma_mm.assign(num_devices, 0.0);
  result.offset_data_mm.assign(num_devices, 0.0);
  result.offset_data_sigma_mm.assign(num_devices, 0.0);
  result.residual_rms_mm.assign(num_devices, 0.0);
  result.residual_median_mm.assign(num_devices, 0.0);
  return result;
}

// The synchronized sets that enter the refinement.
struct SetSelection {
  std::unordered_set<std::int64_t> kept_sets;
  // Of the sets used, one in `stride` is kept; the covariance is inflated by the frames that
  // still share an error: max(1, correlated_frames / stride).
  double correlation = 1.0;
};

// Stage 1: at most options.max_sets sets, evenly spread (joint errors of nearby frames are
// correlated; the take's spread of positions is what matters).
SetSelection SelectSets(const std::vector<DeviceJointPairs>& pairs, const DepthOffsetOptions& options) {
  std::vector<std::int64_t> set_ids;
  for (const DeviceJointPairs& p : pairs) {
    THROW_CHECK_EQ(p.keys.size(), p.device_points.size(), "depth offset refinement: keys and points differ");
    for (std::int64_t key : p.keys) {
      THROW_CHECK_GE(key, std::int64_t{0}, "depth offset refinement: keys must not be negative");
      set_ids.push_back(key / kNumJoints);
    }
  }
  std::sort(set_ids.begin(), set_ids.end());
  set_ids.erase(std::unique(set_ids.begin(), set_ids.end()), set_ids.end());
  SetSelection selection;
  const std::size_t num_sets = set_ids.size(), max_sets = static_cast<std::size_t>(options.max_sets);
  for (std::size_t i = 0; i < num_sets; ++i) {
    // Set i is kept when it is the first of its bin of num_sets / max_sets sets (max_sets bins).
    if (num_sets <= max_sets || i == 0 || (i * max_sets) / num_sets != ((i - 1) * max_sets) / num_sets) {
      selection.kept_sets.insert(set_ids[i]);
    }
  }
  const double stride =
      num_sets > max_sets ? static_cast<double>(num_sets) / static_cast<double>(max_sets) : 1.0;
  selection.correlation = std::max(1.0, options.correlated_frames / stride);
  return selection;
}

// Per set: + one per subordinate paired mirror-swapped with the master, - one per direct pairing.
using MirroredVotes = std::unordered_map<std::int64_t, int>;

// Stage 2: the mirrored votes of every set (one vote per device and set).
MirroredVotes CountMirroredVotes(const std::vector<DeviceJointPairs>& pairs) {
  MirroredVotes votes;
  for (const DeviceJointPairs& p : pairs) {
    THROW_CHECK_EQ(
        p.mirrored.size(), p.device_points.size(), "depth offset refinement: mirrored and points differ");
    std::int64_t last_set = -1;
    for (std::size_t i = 0; i < p.keys.size(); ++i) {
      const std::int64_t set = p.keys[i] / kNumJoints;
      if (set == last_set) continue;
      last_set = set;
      votes[set] += p.mirrored[i] ? 1 : -1;
    }
  }
  return votes;
}

// Whether the master is the swapped one in `set`: it votes "direct" for itself, so it is when the
// mirrored subordinates are the majority.
bool MasterSwapped(const MirroredVotes& votes, std::int64_t set) {
  const auto it = votes.find(set);
  return (it == votes.end() ? 0 : it->second) - 1 > 0;
}

// The latent joint positions X_k: one per used key.
struct LatentPoints {
  std::unordered_map<std::int64_t, int> point_of_key;
  std::vector<Eigen::Vector3d> master_observation;  // the start of X_k
  std::vector<int> joint_of_point;                  // the physical joint (for the per-joint biases)
};

// Stage 3: one latent point per key of the kept sets, started at the master's observation.
LatentPoints CollectLatentPoints(const std::vector<DeviceJointPairs>& pairs,
                                 const SetSelection& selection,
                                 const MirroredVotes& votes) {
  LatentPoints latent;
  for (const DeviceJointPairs& p : pairs) {
    for (std::size_t i = 0; i < p.keys.size(); ++i) {
      if (!selection.kept_sets.contains(p.keys[i] / kNumJoints)) continue;
      const auto [it, inserted] =
          latent.point_of_key.emplace(p.keys[i], static_cast<int>(latent.master_observation.size()));
      if (inserted) {
        latent.master_observation.push_back(p.master_points[i]);
        const int master_joint = static_cast<int>(p.keys[i] % kNumJoints);
        latent.joint_of_point.push_back(
            MasterSwapped(votes, p.keys[i] / kNumJoints)
                ? static_cast<int>(JointMirror(static_cast<JointId>(master_joint)))
                : master_joint);
      } else {
        THROW_CHECK(latent.master_observation[it->second] == p.master_points[i],
                    "depth offset refinement: one key with two master points");
      }
    }
  }
  return latent;
}

// The parameter blocks of the bundle adjustment.
struct OffsetParameters {
  std::vector<std::array<double, 3>> points;  // X_k, master depth frame, mm
  std::vector<std::array<double, 6>> poses;   // per device: omega (rad) on the start rotation, t (mm)
  std::vector<double> offsets;                // b_d, mm
  bool biases = false;                        // per-joint biases estimated
  // beta[d * kNumJoints + j]; constant 0 when per-joint biases are off.
  std::vector<std::array<double, 3>> beta;
  std::vector<bool> beta_used;
  double prior_weight = 0.0;                      // of the zero-mean bias prior
  std::array<double, kNumJoints> joint_weight{};  // of each physical joint's observations
};

// Stage 4a: the parameters at their start: X_k at the master's observations, zero offsets and biases.
OffsetParameters InitialParameters(const LatentPoints& latent,
                                   int num_devices,
                                   const DepthOffsetOptions& options) {
  OffsetParameters params;
  params.points.resize(latent.master_observation.size());
  for (std::size_t k = 0; k < params.points.size(); ++k) {
    for (int a = 0; a < 3; ++a) params.points[k][a] = latent.master_observation[k][a];
  }
  params.poses.assign(num_devices, std::array<double, 6>{0, 0, 0, 0, 0, 0});
  params.offsets.assign(num_devices, 0.0);
  params.biases = options.per_joint_bias_prior_mm > 0.0;
  params.beta.assign(num_devices * kNumJoints, std::array<double, 3>{0, 0, 0});
  params.beta_used.assign(params.beta.size(), false);
  const double bias_prior_mm =
      options.offset_prior_sigma_mm > 0.0 ? options.map_bias_prior_mm : options.per_joint_bias_prior_mm;
  params.prior_weight = params.biases ? options.assumed_joint_error_mm / bias_prior_mm : 0.0;
  for (int j = 0; j < kNumJoints; ++j) {
    params.joint_weight[j] = options.weight_joints_by_expected_error ? 1.0 / ExpectedErrorFactor(j) : 1.0;
  }
  return params;
}

// Stage 4b: one residual block per observation (the master's and each subordinate's), each pose
// started at the rigid estimate; the observations' blocks, in the order added.
std::vector<BlockInfo> AddObservationResiduals(const std::vector<DeviceJointPairs>& pairs,
                                               const LatentPoints& latent,
                                               ceres::LossFunction* loss,
                                               OffsetParameters* params,
                                               ceres::Problem* problem) {
  std::vector<BlockInfo> blocks;
  blocks.reserve(latent.master_observation.size() * (1 + pairs.size()));
  for (std::size_t k = 0; k < params->points.size(); ++k) {
    const int j = latent.joint_of_point[k];
    auto* cost = new ceres::AutoDiffCostFunction<MasterCost, 3, 3, 1, 3>(
        new MasterCost(latent.master_observation[k], params->joint_weight[j]));
    problem->AddResidualBlock(
        cost, loss, params->points[k].data(), &params->offsets[0], params->beta[j].data());
    params->beta_used[j] = true;
    blocks.push_back({static_cast<int>(k), 0, j, cost});
  }
  for (const DeviceJointPairs& p : pairs) {
    const Eigen::Matrix3d start_rotation = p.master_depth_from_device_depth.RotationMatrix();
    std::array<double, 6>& pose = params->poses[p.device];
    for (int a = 0; a < 3; ++a) pose[3 + a] = p.master_depth_from_device_depth.translation_mm[a];
    for (std::size_t i = 0; i < p.device_points.size(); ++i) {
      const auto it = latent.point_of_key.find(p.keys[i]);
      if (it == latent.point_of_key.end()) continue;
      const int k = it->second;
      const int j = latent.joint_of_point[k];
      const int b = p.device * kNumJoints + j;
      auto* cost = new ceres::AutoDiffCostFunction<DeviceCost, 3, 3, 6, 1, 3>(
          new DeviceCost(p.device_points[i], start_rotation, params->joint_weight[j]));
      problem->AddResidualBlock(cost,
                                loss,
                                params->points[k].data(),
                                pose.data(),
                                &params->offsets[p.device],
                                params->beta[b].data());
      params->beta_used[b] = true;
      blocks.push_back({k, p.device, j, cost});
    }
  }
  return blocks;
}

// Stage 4c: the zero-mean prior on every used per-joint bias (or the bias held at 0); the number of
// free parameters of the problem.
int AddBiasPriors(const std::vector<DeviceJointPairs>& pairs,
                  OffsetParameters* params,
                  ceres::Problem* problem) {
  int free_parameters = 3 * static_cast<int>(params->points.size()) + 6 * static_cast<int>(pairs.size()) + 1 +
                        static_cast<int>(pairs.size());
  for (std::size_t b = 0; b < params->beta.size(); ++b) {
    if (!params->beta_used[b]) continue;
    if (params->biases) {
      problem->AddResidualBlock(
          new ceres::AutoDiffCostFunction<BiasPriorCost, 3, 3>(new BiasPriorCost(params->prior_weight)),
          nullptr,
          params->beta[b].data());
      free_parameters += 3;
    } else {
      problem->SetParameterBlockConstant(params->beta[b].data());
    }
  }
  return free_parameters;
}

// Stage 5: Levenberg-Marquardt with the latent points eliminated first (Schur complement).
ceres::Solver::Summary SolveOffsetProblem(const std::vector<DeviceJointPairs>& pairs,
                                          const std::vector<bool>& seen,
                                          const DepthOffsetOptions& options,
                                          OffsetParameters* params,
                                          ceres::Problem* problem) {
  // Within a group Ceres orders the blocks by address; poses, offsets and biases live in three vectors,
  // so each gets its own group: otherwise the order of the reduced system (and the last bits of the
  // result) would follow where the heap put the vectors, and differ from run to run.
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (std::array<double, 3>& x : params->points) ordering->AddElementToGroup(x.data(), 0);
  for (const DeviceJointPairs& p : pairs) ordering->AddElementToGroup(params->poses[p.device].data(), 1);
  for (std::size_t d = 0; d < seen.size(); ++d) {
    if (d == 0 || seen[d]) ordering->AddElementToGroup(&params->offsets[d], 2);
  }
  for (std::size_t b = 0; b < params->beta.size(); ++b) {
    if (params->biases && params->beta_used[b]) ordering->AddElementToGroup(params->beta[b].data(), 3);
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.linear_solver_ordering = ordering;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = 1e-6;  // Ceres default: relative cost change
  solver_options.parameter_tolerance = 1e-8;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, problem, &summary);
  return summary;
}

// Stage 6: each subordinate's refined transform and its residuals over all its pairs (offsets
// removed); the offsets.
void StoreRefinedTransforms(const std::vector<DeviceJointPairs>& pairs,
                            const OffsetParameters& params,
                            DepthOffsetResult* result) {
  const std::vector<double>& offsets = params.offsets;
  for (const DeviceJointPairs& p : pairs) {
    const std::array<double, 6>& pose = params.poses[p.device];
    const Eigen::Vector3d omega(pose[0], pose[1], pose[2]);
    const double angle = omega.norm();
    const Eigen::Matrix3d correction = angle > 0.0
                                           ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix()
                                           : Eigen::Matrix3d::Identity();
    const Rigid3d refined =
        Rigid3d::FromRotationMatrix(correction * p.master_depth_from_device_depth.RotationMatrix(),
                                    Eigen::Vector3d(pose[3], pose[4], pose[5]));
    result->master_depth_from_device_depth[p.device] = refined;
    std::vector<double> residuals;
    residuals.reserve(p.device_points.size());
    double squared = 0.0;
    for (std::size_t i = 0; i < p.device_points.size(); ++i) {
      const double r = (refined * RemoveDepthOffset(p.device_points[i], offsets[p.device]) -
                        RemoveDepthOffset(p.master_points[i], offsets[0]))
                           .norm();
      residuals.push_back(r);
      squared += r * r;
    }
    if (!residuals.empty()) {
      result->residual_rms_mm[p.device] = std::sqrt(squared / static_cast<double>(residuals.size()));
      result->residual_median_mm[p.device] = Median(std::move(residuals));
    }
  }
  result->offset_mm = offsets;
}

// Stage 6' (with a prior): each subordinate's transform as the rigid least-squares fit (Arun et al.
// 1987, kabsch.h) of its pairs with the posterior offsets removed, on
// the pairs within rigid_refit_inlier_mm (re-selected under each new fit, 5 rounds at most), unweighted; the
// residual statistics over all pairs. Where the take does not observe the offsets this is the stage-3 rigid
// fit of the shifted points, as repeatable from take to take as it; where it does, the bundle adjustment's
// transform and this agree within their noise.
void RigidRefit(const std::vector<DeviceJointPairs>& pairs,
                const std::vector<double>& offsets,
                const DepthOffsetOptions& options,
                DepthOffsetResult* result) {
  const double threshold2 = options.rigid_refit_inlier_mm * options.rigid_refit_inlier_mm;
  for (const DeviceJointPairs& p : pairs) {
    std::vector<Eigen::Vector3d> device(p.device_points.size()), master(p.device_points.size());
    std::vector<double> weight(p.device_points.size());
    for (std::size_t i = 0; i < p.device_points.size(); ++i) {
      device[i] = RemoveDepthOffset(p.device_points[i], offsets[p.device]);
      master[i] = RemoveDepthOffset(p.master_points[i], offsets[0]);
      // Unweighted: where the person stays in place the hands and feet are the lever arm of the rotation.
      weight[i] = 1.0;
    }
    Rigid3d current = p.master_depth_from_device_depth;
    for (int round = 0; round < 5; ++round) {
      std::vector<Eigen::Vector3d> source, target;
      std::vector<double> w;
      for (std::size_t i = 0; i < device.size(); ++i) {
        if ((current * device[i] - master[i]).squaredNorm() >= threshold2) continue;
        source.push_back(device[i]);
        target.push_back(master[i]);
        w.push_back(weight[i]);
      }
      const StatusOr<RigidFit> fit = FitRigidTransform(source, target, w);
      if (!fit.ok()) break;
      const bool stable = TranslationDistanceMm(fit->target_from_source, current) < 1e-3 &&
                          RotationDistanceDeg(fit->target_from_source, current) < 1e-5;
      current = fit->target_from_source;
      if (stable) break;
    }
    result->master_depth_from_device_depth[p.device] = current;
    std::vector<double> residuals;
    double squared = 0.0;
    for (std::size_t i = 0; i < device.size(); ++i) {
      const double r = (current * device[i] - master[i]).norm();
      residuals.push_back(r);
      squared += r * r;
    }
    if (!residuals.empty()) {
      result->residual_rms_mm[p.device] = std::sqrt(squared / static_cast<double>(residuals.size()));
      result->residual_median_mm[p.device] = Median(std::move(residuals));
    }
  }
  result->offset_mm = offsets;
}

// Columns of the non-eliminated parameters c in the reduced information: poses of the subordinates,
// offsets of all devices, then the used per-joint biases (-1: not a column).
struct ReducedColumns {
  std::vector<int> pose;
  std::vector<int> offset;
  std::vector<int> beta;
  int count = 0;
};

// Stage 7a: the column of each pose, offset and bias in the reduced information.
ReducedColumns AssignReducedColumns(const std::vector<bool>& seen, const OffsetParameters& params) {
  const int num_devices = static_cast<int>(seen.size());
  ReducedColumns columns;
  columns.pose.assign(num_devices, -1);
  columns.offset.assign(num_devices, -1);
  columns.beta.assign(params.beta.size(), -1);
  for (int d = 1; d < num_devices; ++d) {
    if (seen[d]) {
      columns.pose[d] = columns.count;
      columns.count += 6;
    }
  }
  for (int d = 0; d < num_devices; ++d) {
    if (d == 0 || seen[d]) columns.offset[d] = columns.count++;
  }
  for (std::size_t b = 0; b < params.beta.size(); ++b) {
    if (params.biases && params.beta_used[b]) {
      columns.beta[b] = columns.count;
      columns.count += 3;
    }
  }
  return columns;
}

// Stage 7b: adds latent point k's Schur complement H_cc − H_ckᵀ H_kk⁻¹ H_ck (from the unweighted
// Jacobians of its observations) to `reduced`, their squared residuals to `squared_sum` (one running
// sum over all points).
void AddPointToReducedInformation(std::size_t k,
                                  const std::vector<int>& point_blocks,
                                  const std::vector<BlockInfo>& blocks,
                                  const ReducedColumns& columns,
                                  const OffsetParameters& params,
                                  std::vector<int>* local_columns,
                                  Eigen::MatrixXd* reduced,
                                  double* squared_sum) {
  const bool biases = params.biases;
  // Local columns of this point: pose, offset and bias of every device observing it.
  local_columns->clear();
  for (int i : point_blocks) {
    const BlockInfo& block = blocks[i];
    if (block.device != 0) {
      for (int c = 0; c < 6; ++c) local_columns->push_back(columns.pose[block.device] + c);
    }
    local_columns->push_back(columns.offset[block.device]);
    if (biases) {
      for (int c = 0; c < 3; ++c)
        local_columns->push_back(columns.beta[block.device * kNumJoints + block.joint] + c);
    }
  }
  const int local = static_cast<int>(local_columns->size());
  Eigen::Matrix3d h_kk = Eigen::Matrix3d::Zero();
  Eigen::MatrixXd h_kc = Eigen::MatrixXd::Zero(3, local);
  Eigen::MatrixXd h_cc = Eigen::MatrixXd::Zero(local, local);
  int column = 0;
  for (int i : point_blocks) {
    const BlockInfo& block = blocks[i];
    double residual[3];
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> j_x, j_beta;
    Eigen::Matrix<double, 3, 6, Eigen::RowMajor> j_pose;
    Eigen::Matrix<double, 3, 1> j_offset;
    const int b = block.device * kNumJoints + block.joint;
    std::vector<const double*> parameters = {params.points[k].data()};
    std::vector<double*> jacobians = {j_x.data()};
    if (block.device != 0) {
      parameters.push_back(params.poses[block.device].data());
      jacobians.push_back(j_pose.data());
    }
    parameters.push_back(&params.offsets[block.device]);
    jacobians.push_back(j_offset.data());
    parameters.push_back(params.beta[b].data());
    jacobians.push_back(j_beta.data());
    block.cost->Evaluate(parameters.data(), residual, jacobians.data());
    *squared_sum += residual[0] * residual[0] + residual[1] * residual[1] + residual[2] * residual[2];
    // This observation's columns among the local ones, in the order gathered above.
    const int width = (block.device != 0 ? 6 : 0) + 1 + (biases ? 3 : 0);
    Eigen::Matrix<double, 3, Eigen::Dynamic> j_c(3, width);
    int c = 0;
    if (block.device != 0) {
      j_c.middleCols(c, 6) = j_pose;
      c += 6;
    }
    j_c.col(c++) = j_offset;
    if (biases) j_c.middleCols(c, 3) = j_beta;
    h_kk += j_x.transpose() * j_x;
    h_kc.middleCols(column, width) += j_x.transpose() * j_c;
    h_cc.block(column, column, width, width) += j_c.transpose() * j_c;
    column += width;
  }
  h_cc -= h_kc.transpose() * h_kk.ldlt().solve(h_kc);
  for (int a = 0; a < local; ++a) {
    for (int c = 0; c < local; ++c) (*reduced)((*local_columns)[a], (*local_columns)[c]) += h_cc(a, c);
  }
}

// Stage 7: covariance of the non-eliminated parameters: the inverse of the reduced information
// S = H_cc − Σ_k H_ckᵀ H_kk⁻¹ H_ck after eliminating the latent points X_k (each touches at most a few
// columns, gathered per point), scaled by the residual variance and the temporal correlation, plus the
// persistent error: a part f·σ of every residual that persists through the take (not averaged by the m
// residuals) moves the estimate by S⁻¹ Jᵀ e, covariance S⁻¹ · (f σ)² · m.
Eigen::MatrixXd OffsetCovariance(const std::vector<BlockInfo>& blocks,
                                 const ReducedColumns& columns,
                                 const OffsetParameters& params,
                                 long long num_residuals,
                                 int free_parameters,
                                 double correlation,
                                 double persistent_fraction) {
  Eigen::MatrixXd reduced = Eigen::MatrixXd::Zero(columns.count, columns.count);
  for (std::size_t b = 0; b < params.beta.size(); ++b) {
    if (columns.beta[b] >= 0) {
      reduced.block<3, 3>(columns.beta[b], columns.beta[b]) +=
          params.prior_weight * params.prior_weight * Eigen::Matrix3d::Identity();
    }
  }
  std::vector<std::vector<int>> blocks_of_point(params.points.size());
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    blocks_of_point[blocks[i].point].push_back(static_cast<int>(i));
  }
  double squared_sum = 0.0;
  std::vector<int> local_columns;
  for (std::size_t k = 0; k < params.points.size(); ++k) {
    AddPointToReducedInformation(
        k, blocks_of_point[k], blocks, columns, params, &local_columns, &reduced, &squared_sum);
  }
  const long long m = num_residuals;
  const long long n = free_parameters;
  const double variance = m > n ? squared_sum / static_cast<double>(m - n) : 1.0;
  const double observations = 3.0 * static_cast<double>(blocks.size());
  return reduced.ldlt().solve(Eigen::MatrixXd::Identity(columns.count, columns.count)) *
         (variance * (correlation + persistent_fraction * persistent_fraction * observations));
}

// Stage 8: the offsets' 1-sigma uncertainties and the separability gate: well conditioned when
// every sigma <= max_offset_sigma_mm and every |b| <= max_offset_mm; the report says why not.
void ApplySeparabilityGate(const std::vector<bool>& seen,
                           const Eigen::MatrixXd& covariance,
                           const ReducedColumns& columns,
                           const std::string& solver_report,
                           const DepthOffsetOptions& options,
                           DepthOffsetResult* result) {
  double worst_sigma = 0.0, worst_offset = 0.0;
  for (std::size_t d = 0; d < seen.size(); ++d) {
    if (d != 0 && !seen[d]) continue;
    result->offset_sigma_mm[d] = std::sqrt(std::max(0.0, covariance(columns.offset[d], columns.offset[d])));
    worst_sigma = std::max(worst_sigma, result->offset_sigma_mm[d]);
    worst_offset = std::max(worst_offset, std::abs(result->offset_mm[d]));
  }
  result->well_conditioned =
      worst_sigma <= options.max_offset_sigma_mm && worst_offset <= options.max_offset_mm;
  std::ostringstream report;
  report.precision(3);
  if (worst_sigma > options.max_offset_sigma_mm) {
    report << "depth offsets not separable from the translations (1-sigma up to " << worst_sigma << " mm > "
           << options.max_offset_sigma_mm << " mm): the person must move through the capture volume";
  } else if (worst_offset > options.max_offset_mm) {
    report << "implausible depth offset " << worst_offset << " mm (> " << options.max_offset_mm << " mm)";
  } else {
    report << solver_report;
  }
  result->report = report.str();
}

// Stage 9 (with a prior): the data's estimate b_ML with its marginal covariance C (the offsets' block
// of the covariance above) and the prior N(mu, sigma² I) combined as two Gaussian measurements of the
// offsets: information C⁻¹ + I/sigma², mean (C⁻¹ + I/sigma²)⁻¹ (C⁻¹ b_ML + mu/sigma²). A direction the
// take does not observe (C large) stays at the prior; one it observes follows the data. Returns the
// posterior mean and covariance over the used devices' offsets (in device order).
void CombineWithPrior(const std::vector<bool>& seen,
                      const Eigen::MatrixXd& covariance,
                      const ReducedColumns& columns,
                      const DepthOffsetOptions& options,
                      std::vector<double>* offsets,
                      Eigen::MatrixXd* posterior) {
  std::vector<int> used;
  for (std::size_t d = 0; d < seen.size(); ++d) {
    if (d == 0 || seen[d]) used.push_back(static_cast<int>(d));
  }
  const int n = static_cast<int>(used.size());
  Eigen::MatrixXd data_covariance(n, n);
  Eigen::VectorXd data_mean(n);
  for (int a = 0; a < n; ++a) {
    data_mean[a] = (*offsets)[used[a]];
    for (int c = 0; c < n; ++c) {
      data_covariance(a, c) = covariance(columns.offset[used[a]], columns.offset[used[c]]);
    }
  }
  // In covariance form (Kalman update), valid for a take without noise (C = 0: the data) and for an
  // unobserved direction (C huge: the prior): mean mu + S (C + S)⁻¹ (b_ML − mu), covariance
  // S − S (C + S)⁻¹ S, S = sigma² I.
  const double prior_variance = options.offset_prior_sigma_mm * options.offset_prior_sigma_mm;
  const Eigen::MatrixXd prior = prior_variance * Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd gain =
      prior * (data_covariance + prior).ldlt().solve(Eigen::MatrixXd::Identity(n, n));
  *posterior = prior - gain * prior;
  const Eigen::VectorXd prior_mean = options.offset_prior_mean_mm * Eigen::VectorXd::Ones(n);
  const Eigen::VectorXd mean = prior_mean + gain * (data_mean - prior_mean);
  for (int a = 0; a < n; ++a) (*offsets)[used[a]] = mean[a];
}

// Stage 10 (with a prior, the take observes the offsets): the transforms from the bundle adjustment of the
// gate's model (per-joint bias prior per_joint_bias_prior_mm, joints unweighted) with the offsets held at
// the posterior. The wide biases and the weights serve the evidence; with the offsets fixed, the tighter
// model pins the transforms better (30 s calibration walks: 6.7 against 3.2 mm mean error with the
// evidence's model). Returns "" or the solver's message when it failed.
std::string RefitAtPosteriorOffsets(const std::vector<DeviceJointPairs>& pairs,
                                    const LatentPoints& latent,
                                    const std::vector<bool>& seen,
                                    int num_devices,
                                    const std::vector<double>& offsets,
                                    const DepthOffsetOptions& options,
                                    DepthOffsetResult* result) {
  DepthOffsetOptions transform_options = options;
  transform_options.offset_prior_sigma_mm = 0.0;
  transform_options.weight_joints_by_expected_error = false;
  OffsetParameters params = InitialParameters(latent, num_devices, transform_options);
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::HuberLoss loss(options.huber_loss_mm);
  AddObservationResiduals(pairs, latent, &loss, &params, &problem);
  AddBiasPriors(pairs, &params, &problem);
  params.offsets = offsets;
  for (std::size_t d = 0; d < seen.size(); ++d) {
    if (d == 0 || seen[d]) problem.SetParameterBlockConstant(&params.offsets[d]);
  }
  const ceres::Solver::Summary summary =
      SolveOffsetProblem(pairs, seen, transform_options, &params, &problem);
  if (!summary.IsSolutionUsable()) return summary.message.empty() ? "no usable solution" : summary.message;
  StoreRefinedTransforms(pairs, params, result);
  return "";
}

}  // namespace

void DepthOffsetOptions::Check() const {
  THROW_CHECK_GT(outlier_threshold_mm, 0.0, "depth offset outlier_threshold_mm must be positive");
  THROW_CHECK_GT(huber_loss_mm, 0.0, "depth offset huber_loss_mm must be positive");
  THROW_CHECK_GT(max_offset_sigma_mm, 0.0, "depth offset max_offset_sigma_mm must be positive");
  THROW_CHECK_GT(max_offset_mm, 0.0, "depth offset max_offset_mm must be positive");
  THROW_CHECK_GE(correlated_frames, 1.0, "depth offset correlated_frames must be at least 1");
  THROW_CHECK_GE(per_joint_bias_prior_mm, 0.0, "depth offset per_joint_bias_prior_mm must not be negative");
  THROW_CHECK_GT(assumed_joint_error_mm, 0.0, "depth offset assumed_joint_error_mm must be positive");
  THROW_CHECK_GE(max_sets, 10, "depth offset max_sets must be at least 10");
  THROW_CHECK_GE(max_iterations, 1, "depth offset max_iterations must be at least 1");
  THROW_CHECK(std::isfinite(offset_prior_mean_mm), "depth offset offset_prior_mean_mm must be finite");
  THROW_CHECK_GE(offset_prior_sigma_mm, 0.0, "depth offset offset_prior_sigma_mm must not be negative");
  THROW_CHECK_GE(
      persistent_error_fraction, 0.0, "depth offset persistent_error_fraction must not be negative");
  THROW_CHECK_LE(persistent_error_fraction, 1.0, "depth offset persistent_error_fraction must be at most 1");
  THROW_CHECK_GT(map_bias_prior_mm, 0.0, "depth offset map_bias_prior_mm must be positive");
  THROW_CHECK_GT(rigid_refit_inlier_mm, 0.0, "depth offset rigid_refit_inlier_mm must be positive");
}

DepthOffsetResult RefineWithDepthOffsets(const std::vector<DeviceJointPairs>& pairs,
                                         const DepthOffsetOptions& options) {
  options.Check();
  std::vector<bool> seen;
  const int num_devices = CountDevices(pairs, &seen);
  DepthOffsetResult result = InitialResult(num_devices);
  if (pairs.empty()) {
    result.report = "no subordinate to refine";
    return result;
  }
  const SetSelection selection = SelectSets(pairs, options);
  const MirroredVotes votes = CountMirroredVotes(pairs);
  const LatentPoints latent = CollectLatentPoints(pairs, selection, votes);
  if (latent.master_observation.empty()) {
    result.report = "no joint pairs";
    return result;
  }

  OffsetParameters params = InitialParameters(latent, num_devices, options);
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::HuberLoss loss(options.huber_loss_mm);
  const std::vector<BlockInfo> blocks = AddObservationResiduals(pairs, latent, &loss, &params, &problem);
  const int free_parameters = AddBiasPriors(pairs, &params, &problem);
  const ceres::Solver::Summary summary = SolveOffsetProblem(pairs, seen, options, &params, &problem);
  if (!summary.IsSolutionUsable()) {
    result.report = "depth-offset refinement failed: " + summary.message;
    return result;
  }
  result.solved = true;
  StoreRefinedTransforms(pairs, params, &result);

  const ReducedColumns columns = AssignReducedColumns(seen, params);
  const Eigen::MatrixXd covariance =
      OffsetCovariance(blocks,
                       columns,
                       params,
                       problem.NumResiduals(),
                       free_parameters,
                       selection.correlation,
                       options.offset_prior_sigma_mm > 0.0 ? options.persistent_error_fraction : 0.0);
  ApplySeparabilityGate(seen, covariance, columns, summary.BriefReport(), options, &result);
  result.offset_data_mm = result.offset_mm;
  result.offset_data_sigma_mm = result.offset_sigma_mm;
  if (options.offset_prior_sigma_mm <= 0.0) return result;

  // With the prior (two stages). The posterior of every offset from the data's estimate and its
  // covariance, persistent errors included (CombineWithPrior). Where the data's 1-sigma of some offset
  // exceeds the prior's, the take does not observe it (hundreds of mm on a standing take, 30-60 mm on
  // squats in place): the posterior stays near the prior mean, and the transforms are the rigid fits of
  // the pairs shifted by the posterior offsets (RigidRefit), as repeatable take to take as the stage-3
  // fit. Otherwise the offsets are held at the posterior and the bundle adjustment refits the
  // transforms.
  Eigen::MatrixXd posterior;
  std::vector<double> offsets = params.offsets;
  CombineWithPrior(seen, covariance, columns, options, &offsets, &posterior);
  double worst_data_sigma = 0.0;
  int a = 0;
  bool observed = true;
  for (std::size_t d = 0; d < seen.size(); ++d) {
    if (d != 0 && !seen[d]) continue;
    worst_data_sigma = std::max(worst_data_sigma, result.offset_data_sigma_mm[d]);
    result.offset_sigma_mm[d] = std::sqrt(std::max(0.0, posterior(a, a)));
    if (result.offset_data_sigma_mm[d] > options.offset_prior_sigma_mm) observed = false;
    ++a;
  }
  result.prior_used = true;
  result.offsets_observed = observed;
  std::ostringstream report;
  report.precision(3);
  if (observed) {
    const std::string failure =
        RefitAtPosteriorOffsets(pairs, latent, seen, num_devices, offsets, options, &result);
    if (!failure.empty()) {
      result.solved = false;
      result.report = "depth-offset refinement (offsets held at the posterior) failed: " + failure;
      return result;
    }
    report << "depth offsets from this take (data 1-sigma up to " << worst_data_sigma << " mm, prior "
           << options.offset_prior_mean_mm << " ± " << options.offset_prior_sigma_mm << " mm)";
  } else {
    RigidRefit(pairs, offsets, options, &result);
    report << "depth offsets not observable from this take (data 1-sigma up to " << worst_data_sigma
           << " mm > the prior's " << options.offset_prior_sigma_mm << " mm), held near the prior "
           << options.offset_prior_mean_mm
           << " mm (to estimate them, the person must move through the capture "
           << "volume)";
  }
  double worst_offset = 0.0;
  for (std::size_t d = 0; d < seen.size(); ++d)
    worst_offset = std::max(worst_offset, std::abs(result.offset_mm[d]));
  if (worst_offset > options.max_offset_mm) {
    report.str("");
    report << "implausible depth offset " << worst_offset << " mm (> " << options.max_offset_mm << " mm)";
  }
  result.report = report.str();
  return result;
}

}  // namespace kinmocap
