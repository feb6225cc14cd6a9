#include "kinmocap/calib/target_calibration.h"

#include "kinmocap/camera/projection.h"
#include "kinmocap/util/check.h"
#include "kinmocap/util/statistics.h"

#include <Eigen/SVD>
#include <algorithm>
#include <atomic>
#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <sstream>
#include <thread>
#include <utility>

namespace kinmocap {
namespace {

constexpr double kDegPerRad = 180.0 / M_PI;

std::string Quote(const std::string& name) { return "'" + name + "'"; }

std::string Format(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

// ---------------------------------------------------------------------------------------------
// Projection: pinhole with the one distortion model of camera/projection.h (DistortNormalized),
// generic over the scalar for Ceres automatic differentiation.

struct ProjectionModel {
  CameraIntrinsics intrinsics;

  explicit ProjectionModel(const CameraIntrinsics& in) : intrinsics(in) {}

  // Pixel of a point in the camera frame (mm); false if Z <= 1e-6 mm or the distortion is invalid.
  template <typename T>
  bool Project(const T* point, T* pixel) const {
    if (!(point[2] > T(1e-6))) return false;
    T x_distorted, y_distorted;
    if (!DistortNormalized(
            intrinsics, point[0] / point[2], point[1] / point[2], &x_distorted, &y_distorted)) {
      return false;
    }
    pixel[0] = T(intrinsics.fx) * x_distorted + T(intrinsics.cx);
    pixel[1] = T(intrinsics.fy) * y_distorted + T(intrinsics.cy);
    return true;
  }
};

struct CameraMatrices {
  cv::Mat camera_matrix;
  cv::Mat dist_coeffs;
};

CameraMatrices ToOpenCv(const CameraIntrinsics& intrinsics) {
  CameraMatrices m;
  m.camera_matrix =
      (cv::Mat_<double>(3, 3) << intrinsics.fx, 0, intrinsics.cx, 0, intrinsics.fy, intrinsics.cy, 0, 0, 1);
  const std::array<double, 8> d = intrinsics.OpenCvDistortion();
  m.dist_coeffs = cv::Mat(1, 8, CV_64F);
  for (int i = 0; i < 8; ++i) m.dist_coeffs.at<double>(0, i) = d[i];
  return m;
}

// ---------------------------------------------------------------------------------------------
// Rotations

Eigen::Matrix3d ProjectToRotation(const Eigen::Matrix3d& m) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

Eigen::Vector3d LogRotation(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(Eigen::Quaterniond(r).normalized());
  return aa.angle() * aa.axis();
}

Eigen::Matrix3d ExpRotation(const Eigen::Vector3d& v) {
  const double angle = v.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, v / angle).toRotationMatrix();
}

double AngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return LogRotation(a.transpose() * b).norm() * kDegPerRad;
}

Rigid3d MakeRigid(const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
  return Rigid3d(Eigen::Quaterniond(r), t);
}

// ---------------------------------------------------------------------------------------------
// Observations

struct Observation {
  int view = 0;
  int device = 0;
  std::vector<int> ids;
  std::vector<Eigen::Vector2d> pixels;
  Rigid3d device_from_board;  // PnP, then relabeled for turned boards
  double pnp_rms_px = 0.0;
  bool turned = false;
  bool used = true;
};

double ReprojectionSquaredSum(const ProjectionModel& model,
                              const std::vector<Eigen::Vector3d>& corners,
                              const Observation& obs,
                              const Rigid3d& device_from_board,
                              int* count) {
  double sum = 0.0;
  *count = 0;
  for (std::size_t i = 0; i < obs.ids.size(); ++i) {
    const Eigen::Vector3d p = device_from_board * corners[obs.ids[i]];
    double pixel[2];
    if (!model.Project(p.data(), pixel)) return std::numeric_limits<double>::infinity();
    sum += (Eigen::Vector2d(pixel[0], pixel[1]) - obs.pixels[i]).squaredNorm();
    ++*count;
  }
  return sum;
}

double ReprojectionRms(const ProjectionModel& model,
                       const std::vector<Eigen::Vector3d>& corners,
                       const Observation& obs,
                       const Rigid3d& device_from_board) {
  int count = 0;
  const double sum = ReprojectionSquaredSum(model, corners, obs, device_from_board, &count);
  return count > 0 ? std::sqrt(sum / count) : std::numeric_limits<double>::infinity();
}

// Board pose by IPPE + LM refinement; nullopt when OpenCV finds none.
std::optional<Rigid3d> SolveBoardPose(const std::vector<Eigen::Vector3d>& corners,
                                      const Observation& obs,
                                      const CameraMatrices& camera) {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (std::size_t i = 0; i < obs.ids.size(); ++i) {
    const Eigen::Vector3d& c = corners[obs.ids[i]];
    object.emplace_back(c.x(), c.y(), c.z());
    image.emplace_back(obs.pixels[i].x(), obs.pixels[i].y());
  }
  try {
    std::vector<cv::Mat> rvecs, tvecs;
    cv::Mat errors;
    const int solutions = cv::solvePnPGeneric(object,
                                              image,
                                              camera.camera_matrix,
                                              camera.dist_coeffs,
                                              rvecs,
                                              tvecs,
                                              false,
                                              cv::SOLVEPNP_IPPE,
                                              cv::noArray(),
                                              cv::noArray(),
                                              errors);
    if (solutions <= 0) return std::nullopt;
    int best = 0;
    for (int i = 1; i < solutions; ++i) {
      if (errors.at<double>(i) < errors.at<double>(best)) best = i;
    }
    cv::Mat rvec = rvecs[best].clone();
    cv::Mat tvec = tvecs[best].clone();
    cv::solvePnPRefineLM(object, image, camera.camera_matrix, camera.dist_coeffs, rvec, tvec);
    cv::Mat r;
    cv::Rodrigues(rvec, r);
    Eigen::Matrix3d rotation;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) rotation(i, j) = r.at<double>(i, j);
    }
    const Eigen::Vector3d translation(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
    if (!rotation.allFinite() || !translation.allFinite() || translation.z() <= 0.0) return std::nullopt;
    return MakeRigid(ProjectToRotation(rotation), translation);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
}

// ---------------------------------------------------------------------------------------------
// Pairwise relative poses

struct PairSample {
  int view = 0;
  std::array<Rigid3d, 2> candidates;  // a_from_b; [1] = with the turned board labeling
  int num_candidates = 1;
};

struct PairEstimate {
  Rigid3d a_from_b;
  std::vector<int> inlier_views;
  int samples = 0;
};

int ClosestCandidate(const PairSample& sample, const Eigen::Matrix3d& rotation) {
  if (sample.num_candidates == 1) return 0;
  return AngleDeg(rotation, sample.candidates[0].RotationMatrix()) <=
                 AngleDeg(rotation, sample.candidates[1].RotationMatrix())
             ? 0
             : 1;
}

PairEstimate AveragePair(const std::vector<PairSample>& samples, const TargetCalibrationOptions& options) {
  PairEstimate estimate;
  estimate.samples = static_cast<int>(samples.size());
  if (samples.empty()) return estimate;
  // Medoid over all candidates: robust start, picks the consistent labeling of turned boards.
  double best_score = std::numeric_limits<double>::infinity();
  Eigen::Matrix3d rotation = samples[0].candidates[0].RotationMatrix();
  for (const PairSample& s : samples) {
    for (int k = 0; k < s.num_candidates; ++k) {
      const Eigen::Matrix3d r = s.candidates[k].RotationMatrix();
      double score = 0.0;
      for (const PairSample& other : samples) {
        double d = AngleDeg(r, other.candidates[0].RotationMatrix());
        if (other.num_candidates == 2) d = std::min(d, AngleDeg(r, other.candidates[1].RotationMatrix()));
        score += d;
      }
      if (score < best_score) {
        best_score = score;
        rotation = r;
      }
    }
  }
  // Weiszfeld iterations: geodesic L1 mean on SO(3).
  for (int iteration = 0; iteration < 50; ++iteration) {
    Eigen::Vector3d numerator = Eigen::Vector3d::Zero();
    double denominator = 0.0;
    for (const PairSample& s : samples) {
      const Eigen::Matrix3d r = s.candidates[ClosestCandidate(s, rotation)].RotationMatrix();
      const Eigen::Vector3d v = LogRotation(rotation.transpose() * r);
      const double n = v.norm();
      if (n < 1e-12) continue;
      numerator += v / n;
      denominator += 1.0 / n;
    }
    if (denominator <= 0.0) break;
    const Eigen::Vector3d step = numerator / denominator;
    rotation = rotation * ExpRotation(step);
    if (step.norm() < 1e-12) break;
  }
  // Rotation inliers, their chordal L2 mean, then translation inliers around the median.
  std::vector<const Rigid3d*> chosen;
  std::vector<int> views;
  for (const PairSample& s : samples) {
    const Rigid3d& c = s.candidates[ClosestCandidate(s, rotation)];
    if (AngleDeg(rotation, c.RotationMatrix()) <= options.pair_rotation_outlier_deg) {
      chosen.push_back(&c);
      views.push_back(s.view);
    }
  }
  if (chosen.empty()) return estimate;
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const Rigid3d* c : chosen) sum += c->RotationMatrix();
  rotation = ProjectToRotation(sum);
  Eigen::Vector3d median;
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> values;
    for (const Rigid3d* c : chosen) values.push_back(c->translation_mm[axis]);
    median[axis] = Median(values);
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inlier_sum = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < chosen.size(); ++i) {
    if ((chosen[i]->translation_mm - median).norm() <= options.pair_translation_outlier_mm) {
      mean += chosen[i]->translation_mm;
      inlier_sum += chosen[i]->RotationMatrix();
      estimate.inlier_views.push_back(views[i]);
    }
  }
  if (estimate.inlier_views.empty()) return estimate;
  mean /= static_cast<double>(estimate.inlier_views.size());
  estimate.a_from_b = MakeRigid(ProjectToRotation(inlier_sum), mean);
  return estimate;
}

// ---------------------------------------------------------------------------------------------
// Joint refinement

// Parameters of a pose as a rotation increment on a fixed base: R = exp(omega) * base; one
// 6-vector (omega, translation mm) so that the board poses form an independent set for the
// Schur elimination.
struct PoseParameters {
  Eigen::Matrix3d base = Eigen::Matrix3d::Identity();
  std::array<double, 6> values{};  // omega (rad), translation (mm)

  static PoseParameters From(const Rigid3d& pose) {
    PoseParameters p;
    p.base = pose.RotationMatrix();
    for (int i = 0; i < 3; ++i) p.values[3 + i] = pose.translation_mm[i];
    return p;
  }
  Rigid3d ToRigid() const {
    const Eigen::Matrix3d r = ExpRotation(Eigen::Vector3d(values[0], values[1], values[2])) * base;
    return MakeRigid(ProjectToRotation(r), Eigen::Vector3d(values[3], values[4], values[5]));
  }
};

// Residual of one corner seen by the master: pixel(master_from_board * X) − observed.
struct MasterCornerCost {
  MasterCornerCost(const ProjectionModel& model,
                   const Eigen::Vector3d& rotated_corner,
                   const Eigen::Vector2d& observed)
      : model_(model), rotated_corner_(rotated_corner), observed_(observed) {}

  template <typename T>
  bool operator()(const T* board, T* residual) const {
    const T corner[3] = {T(rotated_corner_.x()), T(rotated_corner_.y()), T(rotated_corner_.z())};
    T p[3];
    ceres::AngleAxisRotatePoint(board, corner, p);
    for (int i = 0; i < 3; ++i) p[i] += board[3 + i];
    T pixel[2];
    if (!model_.Project(p, pixel)) return false;
    residual[0] = pixel[0] - T(observed_.x());
    residual[1] = pixel[1] - T(observed_.y());
    return true;
  }

  ProjectionModel model_;
  Eigen::Vector3d rotated_corner_;  // board base rotation * X
  Eigen::Vector2d observed_;
};

// Residual of one corner seen by device d: pixel(device_from_master * master_from_board * X).
struct DeviceCornerCost {
  DeviceCornerCost(const ProjectionModel& model,
                   const Eigen::Vector3d& rotated_corner,
                   const Eigen::Vector2d& observed,
                   const Eigen::Matrix3d& device_base)
      : model_(model),
        rotated_corner_(rotated_corner),
        observed_(observed),
        base_transposed_(device_base.transpose()) {}

  template <typename T>
  bool operator()(const T* board, const T* device, T* residual) const {
    const T corner[3] = {T(rotated_corner_.x()), T(rotated_corner_.y()), T(rotated_corner_.z())};
    T in_master[3];
    ceres::AngleAxisRotatePoint(board, corner, in_master);
    for (int i = 0; i < 3; ++i) in_master[i] += board[3 + i] - device[3 + i];
    const T inverse_omega[3] = {-device[0], -device[1], -device[2]};
    T q[3];
    ceres::AngleAxisRotatePoint(inverse_omega, in_master, q);
    T p[3];
    for (int i = 0; i < 3; ++i) {
      p[i] = T(base_transposed_(i, 0)) * q[0] + T(base_transposed_(i, 1)) * q[1] +
             T(base_transposed_(i, 2)) * q[2];
    }
    T pixel[2];
    if (!model_.Project(p, pixel)) return false;
    residual[0] = pixel[0] - T(observed_.x());
    residual[1] = pixel[1] - T(observed_.y());
    return true;
  }

  ProjectionModel model_;
  Eigen::Vector3d rotated_corner_;
  Eigen::Vector2d observed_;
  Eigen::Matrix3d base_transposed_;  // (master_from_device base rotation)^T
};

struct RefinementOutcome {
  std::string report;
  bool usable = false;
  std::vector<Eigen::Matrix<double, 6, 6>> device_covariance;  // (omega, t) per device, scaled
  bool covariance_ok = false;
  std::string covariance_message;
};

RefinementOutcome Refine(const std::vector<Eigen::Vector3d>& corners,
                         const std::vector<ProjectionModel>& models,
                         const std::vector<Observation*>& observations,
                         std::vector<PoseParameters>* devices,
                         std::vector<PoseParameters>* views,
                         const TargetCalibrationOptions& options,
                         bool compute_covariance) {
  RefinementOutcome outcome;
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::HuberLoss loss(options.huber_loss_px);
  std::vector<bool> view_used(views->size(), false);
  std::vector<bool> device_used(devices->size(), false);
  for (Observation* obs : observations) {
    PoseParameters& view = (*views)[obs->view];
    view_used[obs->view] = true;
    for (std::size_t i = 0; i < obs->ids.size(); ++i) {
      const Eigen::Vector3d rotated = view.base * corners[obs->ids[i]];
      if (obs->device == 0) {
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<MasterCornerCost, 2, 6>(
                                     new MasterCornerCost(models[0], rotated, obs->pixels[i])),
                                 &loss,
                                 view.values.data());
      } else {
        PoseParameters& device = (*devices)[obs->device];
        device_used[obs->device] = true;
        problem.AddResidualBlock(
            new ceres::AutoDiffCostFunction<DeviceCornerCost, 2, 6, 6>(
                new DeviceCornerCost(models[obs->device], rotated, obs->pixels[i], device.base)),
            &loss,
            view.values.data(),
            device.values.data());
      }
    }
  }
  if (problem.NumResidualBlocks() == 0) return outcome;
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (std::size_t v = 0; v < views->size(); ++v) {
    if (view_used[v]) ordering->AddElementToGroup((*views)[v].values.data(), 0);
  }
  for (std::size_t d = 1; d < devices->size(); ++d) {
    if (device_used[d]) ordering->AddElementToGroup((*devices)[d].values.data(), 1);
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.linear_solver_ordering = ordering;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.num_threads = options.num_threads;
  solver_options.function_tolerance = 1e-10;
  solver_options.parameter_tolerance = 1e-10;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  outcome.report = summary.BriefReport();
  if (summary.termination_type == ceres::FAILURE) outcome.report += " (" + summary.message + ")";
  outcome.usable = summary.IsSolutionUsable();
  if (!compute_covariance || !outcome.usable) return outcome;

  outcome.device_covariance.assign(devices->size(), Eigen::Matrix<double, 6, 6>::Zero());
  std::vector<std::pair<const double*, const double*>> blocks;
  for (std::size_t d = 1; d < devices->size(); ++d) {
    if (device_used[d]) blocks.emplace_back((*devices)[d].values.data(), (*devices)[d].values.data());
  }
  if (blocks.empty()) {
    outcome.covariance_ok = true;
    return outcome;
  }
  ceres::Covariance::Options covariance_options;
  covariance_options.num_threads = options.num_threads;
  ceres::Covariance covariance(covariance_options);
  if (!covariance.Compute(blocks, &problem)) {
    outcome.covariance_message = "the covariance could not be computed (rank-deficient Jacobian)";
    return outcome;
  }
  const int m = problem.NumResiduals();
  const int n = problem.NumParameters();
  const double variance = m > n ? 2.0 * summary.final_cost / (m - n) : 1.0;
  for (std::size_t d = 1; d < devices->size(); ++d) {
    if (!device_used[d]) continue;
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> c;
    covariance.GetCovarianceBlock((*devices)[d].values.data(), (*devices)[d].values.data(), c.data());
    outcome.device_covariance[d] = variance * c;
  }
  outcome.covariance_ok = true;
  return outcome;
}

// ---------------------------------------------------------------------------------------------
// Messages

std::string NoBoardAdvice(const BoardSpec& board) {
  if (board.type == BoardType::kChessboard) {
    return "Check that the spec matches the printed board (W x H counts INNER corners: a board of " +
           std::to_string(board.columns + 1) + "x" + std::to_string(board.rows + 1) + " squares is " +
           std::to_string(board.columns) + "x" + std::to_string(board.rows) +
           "), that this camera sees the whole board (a chessboard must be fully visible; a ChArUco board "
           "may be "
           "partly hidden), evenly lit, in focus and not too small or oblique in its image (less than ~60 "
           "deg "
           "from facing the camera); or try the exhaustive sector-based detector (kinmocap calibrate "
           "--chessboard-detector sector)";
  }
  return "Check that the spec matches the printed board (X x Y counts SQUARES, the dictionary " +
         board.dictionary +
         " and the marker/square sizes), that this camera sees at least part of the board well lit, in focus "
         "and "
         "with markers of several pixels per bit";
}

Status ValidateInputs(const BoardSpec& board,
                      const std::vector<TargetCamera>& cameras,
                      const BoardDetectionTable& detections) {
  board.Check();
  if (cameras.empty()) return InvalidArgumentError("target calibration: no cameras");
  for (std::size_t d = 0; d < cameras.size(); ++d) {
    const CameraIntrinsics& in = cameras[d].intrinsics;
    if (!(in.fx > 0.0) || !(in.fy > 0.0) || in.width <= 0 || in.height <= 0) {
      return InvalidArgumentError(
          "device " + Quote(cameras[d].name) +
          ": colour intrinsics are missing or invalid (fx, fy, width, height must be positive)");
    }
    if (in.model != DistortionModel::kBrownConrady && in.model != DistortionModel::kRational6KT) {
      return InvalidArgumentError("device " + Quote(cameras[d].name) + ": distortion model " +
                                  std::string(DistortionModelName(in.model)) + " cannot be projected");
    }
  }
  for (std::size_t v = 0; v < detections.size(); ++v) {
    if (detections[v].size() != cameras.size()) {
      return InvalidArgumentError("target calibration: view " + std::to_string(v) + " has " +
                                  std::to_string(detections[v].size()) + " detections for " +
                                  std::to_string(cameras.size()) + " devices");
    }
    for (std::size_t d = 0; d < cameras.size(); ++d) {
      const BoardDetection& det = detections[v][d];
      if (det.corner_ids.size() != det.corners_px.size()) {
        return InvalidArgumentError("target calibration: view " + std::to_string(v) + ", device " +
                                    Quote(cameras[d].name) + ": corner ids and pixels differ in number");
      }
      for (int id : det.corner_ids) {
        if (id < 0 || id >= board.NumCorners()) {
          return InvalidArgumentError("target calibration: view " + std::to_string(v) + ", device " +
                                      Quote(cameras[d].name) + ": corner id " + std::to_string(id) +
                                      " is not on the board " + board.ToString());
        }
      }
    }
  }
  return Status::Ok();
}

}  // namespace

// ---------------------------------------------------------------------------------------------

void TargetCalibrationOptions::Check() const {
  THROW_CHECK(max_view_rms_px > 0.0, "max_view_rms_px must be positive");
  THROW_CHECK_GE(min_corners, 4, "min_corners must be >= 4");
  THROW_CHECK(max_corner_error_px > 0.0, "max_corner_error_px must be positive");
  THROW_CHECK_GE(min_shared_views, 1, "min_shared_views must be >= 1");
  THROW_CHECK(pair_rotation_outlier_deg > 0.0, "pair_rotation_outlier_deg must be positive");
  THROW_CHECK(pair_translation_outlier_mm > 0.0, "pair_translation_outlier_mm must be positive");
  THROW_CHECK(huber_loss_px > 0.0, "huber_loss_px must be positive");
  THROW_CHECK_GE(max_iterations, 1, "max_iterations must be >= 1");
  THROW_CHECK_GE(num_threads, 1, "num_threads must be >= 1");
}

void IntrinsicsCalibrationOptions::Check() const {
  THROW_CHECK(max_view_rms_px > 0.0, "max_view_rms_px must be positive");
  THROW_CHECK_GE(min_views, 2, "min_views must be >= 2");
}

std::string TargetCalibrationSummary::Report() const {
  std::ostringstream out;
  out << "board " << board << ": " << views_total << " views, " << views_shared
      << " seen by two or more devices, corner RMS " << Format("%.3f", reprojection_rms_px) << " px";
  if (turned_labelings > 0) out << ", " << turned_labelings << " turned labelings resolved";
  out << "\n";
  for (std::size_t d = 0; d < devices.size(); ++d) {
    const TargetDeviceSummary& s = devices[d];
    out << "  device " << Quote(s.name) << (d == 0 ? " (master)" : "") << ": views detected "
        << s.views_detected << "/" << s.views_total << ", used " << s.views_used << ", rejected "
        << s.views_rejected;
    if (s.corners_rejected > 0) out << " (+" << s.corners_rejected << " single corners)";
    out << ", RMS " << Format("%.3f", s.reprojection_rms_px) << " px";
    if (d > 0) {
      if (std::isfinite(s.rotation_sigma_deg)) {
        out << ", sigma " << Format("%.4f", s.rotation_sigma_deg) << " deg / "
            << Format("%.2f", s.translation_sigma_mm) << " mm";
      }
      if (s.parent >= 0 && s.parent < static_cast<int>(devices.size())) {
        out << ", linked to " << Quote(devices[s.parent].name) << " by " << s.shared_views_with_parent
            << " views";
      }
    }
    out << "\n";
  }
  if (!uncertainty_message.empty()) out << "  uncertainty: " << uncertainty_message << "\n";
  if (!solver_report.empty()) out << "  solver: " << solver_report << "\n";
  return out.str();
}

std::optional<Rigid3d> TargetCalibrationResult::DeviceColorFromBoard(int view, int device) const {
  if (view < 0 || view >= static_cast<int>(master_color_from_board.size())) return std::nullopt;
  if (device < 0 || device >= static_cast<int>(master_color_from_device_color.size())) return std::nullopt;
  if (!master_color_from_board[view]) return std::nullopt;
  return master_color_from_device_color[device].Inverse() * *master_color_from_board[view];
}

Rigid3d MasterDepthFromDeviceDepth(const Rigid3d& master_color_from_master_depth,
                                   const Rigid3d& master_color_from_device_color,
                                   const Rigid3d& device_color_from_device_depth) {
  return master_color_from_master_depth.Inverse() * master_color_from_device_color *
         device_color_from_device_depth;
}

// ---------------------------------------------------------------------------------------------
// Detection over all views

StatusOr<BoardDetectionTable> DetectBoardsInViews(const BoardDetector& detector,
                                                  const std::vector<TargetCamera>& cameras,
                                                  int num_views,
                                                  const ViewImageLoader& load,
                                                  int num_threads) {
  THROW_CHECK_GE(num_views, 0, "num_views must be >= 0");
  THROW_CHECK_GE(num_threads, 1, "num_threads must be >= 1");
  THROW_CHECK(static_cast<bool>(load), "no image loader");
  const int num_devices = static_cast<int>(cameras.size());
  BoardDetectionTable table(num_views, std::vector<BoardDetection>(num_devices));
  const int items = num_views * num_devices;
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::mutex mutex;
  Status first_error;
  int first_error_item = std::numeric_limits<int>::max();
  auto record_error = [&](int item, Status status) {
    std::lock_guard<std::mutex> lock(mutex);
    // Keep the error of the earliest item so the message does not depend on thread timing.
    if (item < first_error_item) {
      first_error_item = item;
      first_error = std::move(status);
    }
    failed = true;
  };
  auto worker = [&]() {
    while (!failed) {
      const int item = next++;
      if (item >= items) return;
      // Device-major interleaving: consecutive items belong to different devices.
      const int view = item / num_devices;
      const int device = item % num_devices;
      const TargetCamera& camera = cameras[device];
      try {
        StatusOr<ViewImage> loaded = load(view, device);
        if (!loaded.ok()) {
          record_error(
              item,
              loaded.status().WithPrefix("device " + Quote(camera.name) + ", view " + std::to_string(view)));
          return;
        }
        BoardDetection& detection = table[view][device];
        detection.source = loaded->source;
        if (loaded->image.empty()) {
          detection.message = "no image";
          continue;
        }
        const cv::Mat& image = loaded->image;
        if (image.cols != camera.intrinsics.width || image.rows != camera.intrinsics.height) {
          record_error(
              item,
              InvalidArgumentError(
                  "device " + Quote(camera.name) + ": image " +
                  Quote(loaded->source.empty() ? "view " + std::to_string(view) : loaded->source) + " is " +
                  std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                  " but the calibration expects " + std::to_string(camera.intrinsics.width) + "x" +
                  std::to_string(camera.intrinsics.height) + " (the colour resolution of its intrinsics)"));
          return;
        }
        if (image.depth() != CV_8U) {
          record_error(item,
                       InvalidArgumentError("device " + Quote(camera.name) + ": image " +
                                            Quote(loaded->source) + " is not 8-bit"));
          return;
        }
        detection = detector.Detect(image, &camera.intrinsics);
        detection.source = loaded->source;
      } catch (const std::exception& e) {
        record_error(item,
                     InternalError("device " + Quote(camera.name) + ", view " + std::to_string(view) + ": " +
                                   e.what()));
        return;
      }
    }
  };
  const int threads = std::max(1, std::min(num_threads, items));
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  if (failed) return first_error;
  return table;
}

// ---------------------------------------------------------------------------------------------
// Calibration stages, in the order CalibrateRigFromDetections runs them

namespace {

// The fixed inputs of one rig calibration, shared by its stages.
struct RigInputs {
  const BoardSpec& board;
  const std::vector<TargetCamera>& cameras;
  const TargetCalibrationOptions& options;
  int num_devices = 0;
  int num_views = 0;
  std::vector<Eigen::Vector3d> corners;  // board frame, mm
  std::vector<ProjectionModel> models;   // per device
  std::vector<CameraMatrices> matrices;  // per device, for OpenCV's PnP
};

// Used observations of each view: pointers into the list of all observations.
using ViewIndex = std::vector<std::vector<Observation*>>;

// Board corners and per-device projection models of the calibration's inputs.
RigInputs MakeRigInputs(const BoardSpec& board,
                        const std::vector<TargetCamera>& cameras,
                        const TargetCalibrationOptions& options,
                        int num_views) {
  RigInputs in{
      board, cameras, options, static_cast<int>(cameras.size()), num_views, board.CornerPositions(), {}, {}};
  for (const TargetCamera& camera : cameras) {
    in.models.emplace_back(camera.intrinsics);
    in.matrices.push_back(ToOpenCv(camera.intrinsics));
  }
  return in;
}

// The summary before any stage ran: names and counts; sigmas NaN (0 for the master) until estimated.
void InitializeSummary(const RigInputs& in, TargetCalibrationSummary* summary) {
  summary->board = in.board.ToString();
  summary->views_total = in.num_views;
  summary->devices.resize(in.num_devices);
  for (int d = 0; d < in.num_devices; ++d) {
    summary->devices[d].name = in.cameras[d].name;
    summary->devices[d].views_total = in.num_views;
    summary->devices[d].rotation_sigma_deg = d == 0 ? 0.0 : std::numeric_limits<double>::quiet_NaN();
    summary->devices[d].translation_sigma_mm = d == 0 ? 0.0 : std::numeric_limits<double>::quiet_NaN();
  }
}

// Stage 1: detections with enough corners become observations; errors when a device sees no board
// or the chessboard continues beyond the spec in most of its views.
Status CollectObservations(const RigInputs& in,
                           const BoardDetectionTable& detections,
                           std::vector<Observation>* observations,
                           TargetCalibrationSummary* summary) {
  const BoardSpec& board = in.board;
  for (int d = 0; d < in.num_devices; ++d) {
    int found = 0, larger = 0;
    std::string example_source, example_message, larger_source;
    for (int v = 0; v < in.num_views; ++v) {
      const BoardDetection& det = detections[v][d];
      if (!det.found || static_cast<int>(det.corner_ids.size()) < in.options.min_corners) {
        if (example_message.empty() && !det.source.empty() && det.message != "no image") {
          example_source = det.source;
          example_message = det.message.empty() ? "too few corners" : det.message;
        }
        continue;
      }
      ++found;
      if (det.board_larger_than_spec) {
        ++larger;
        if (larger_source.empty()) larger_source = det.source;
      }
      Observation obs;
      obs.view = v;
      obs.device = d;
      obs.ids = det.corner_ids;
      obs.pixels = det.corners_px;
      observations->push_back(std::move(obs));
    }
    summary->devices[d].views_detected = found;
    if (found == 0) {
      std::string message = "no " + board.ToString() + " found in any of the " +
                            std::to_string(in.num_views) + " views of device " + Quote(in.cameras[d].name);
      if (!example_source.empty())
        message += " (e.g. " + Quote(example_source) + ": " + example_message + ")";
      return NotFoundError(message + ". " + NoBoardAdvice(board));
    }
    if (board.type == BoardType::kChessboard && 2 * larger > found) {
      return InvalidArgumentError(
          "board spec " + Quote(board.ToString()) + " does not match the board seen by device " +
          Quote(in.cameras[d].name) + ": the checker pattern continues beyond " +
          std::to_string(board.columns) + "x" + std::to_string(board.rows) + " inner corners in " +
          std::to_string(larger) + " of " + std::to_string(found) + " views (e.g. " + Quote(larger_source) +
          "); count the INNER corners of the printed board (a board of 10x7 squares has 9x6 inner corners)");
    }
  }
  return Status::Ok();
}

// PnP pose of one observation; single corners that a refinement sent astray (farther than
// max_corner_error_px from the reprojection) are dropped from it and the pose solved again.
std::optional<Rigid3d> SolveBoardPoseDroppingStrayCorners(const RigInputs& in,
                                                          Observation* obs,
                                                          int* corners_rejected) {
  std::optional<Rigid3d> pose = SolveBoardPose(in.corners, *obs, in.matrices[obs->device]);
  if (!pose) return pose;
  Observation kept = *obs;
  kept.ids.clear();
  kept.pixels.clear();
  for (std::size_t i = 0; i < obs->ids.size(); ++i) {
    const Eigen::Vector3d p = *pose * in.corners[obs->ids[i]];
    double pixel[2];
    if (in.models[obs->device].Project(p.data(), pixel) &&
        (Eigen::Vector2d(pixel[0], pixel[1]) - obs->pixels[i]).norm() <= in.options.max_corner_error_px) {
      kept.ids.push_back(obs->ids[i]);
      kept.pixels.push_back(obs->pixels[i]);
    }
  }
  const int dropped = static_cast<int>(obs->ids.size() - kept.ids.size());
  if (dropped > 0 && static_cast<int>(kept.ids.size()) >= in.options.min_corners) {
    const std::optional<Rigid3d> again = SolveBoardPose(in.corners, kept, in.matrices[obs->device]);
    if (again) {
      obs->ids = std::move(kept.ids);
      obs->pixels = std::move(kept.pixels);
      pose = again;
      *corners_rejected += dropped;
    }
  }
  return pose;
}

// Stage 2: board pose of every observation by PnP; observations without one or with a high
// reprojection RMS are rejected. Error when every detected view of a device is rejected.
Status EstimateBoardPosesByPnp(const RigInputs& in,
                               std::vector<Observation>* observations,
                               TargetCalibrationSummary* summary) {
  std::vector<std::vector<double>> pnp_rms(in.num_devices);
  for (Observation& obs : *observations) {
    const std::optional<Rigid3d> pose =
        SolveBoardPoseDroppingStrayCorners(in, &obs, &summary->devices[obs.device].corners_rejected);
    if (!pose) {
      obs.used = false;
      obs.pnp_rms_px = std::numeric_limits<double>::infinity();
    } else {
      obs.device_from_board = *pose;
      obs.pnp_rms_px = ReprojectionRms(in.models[obs.device], in.corners, obs, *pose);
      obs.used = obs.pnp_rms_px <= in.options.max_view_rms_px;
    }
    pnp_rms[obs.device].push_back(obs.pnp_rms_px);
    if (!obs.used) ++summary->devices[obs.device].views_rejected;
  }
  for (int d = 0; d < in.num_devices; ++d) {
    TargetDeviceSummary& device = summary->devices[d];
    device.median_pnp_rms_px = Median(pnp_rms[d]);
    if (device.views_rejected == device.views_detected) {
      return InvalidArgumentError(
          "device " + Quote(in.cameras[d].name) + ": all " + std::to_string(device.views_detected) +
          " views with a detected board have a reprojection RMS above " +
          Format("%.2f", in.options.max_view_rms_px) + " px (median " +
          Format("%.2f", device.median_pnp_rms_px) + " px): the board spec " + Quote(in.board.ToString()) +
          " probably does not match the printed board (counts, square/marker sizes, " +
          "dictionary) or the colour intrinsics do not belong to these images");
    }
  }
  return Status::Ok();
}

// The used observations of each view, in the order of `observations`.
ViewIndex IndexUsedObservationsByView(std::vector<Observation>* observations, int num_views) {
  ViewIndex by_view(num_views);
  for (Observation& obs : *observations) {
    if (obs.used) by_view[obs.view].push_back(&obs);
  }
  return by_view;
}

// Robust relative pose of every device pair and the raw number of views each pair shares.
struct PairwisePoses {
  std::vector<std::vector<PairEstimate>> pairs;  // [a][b] for a < b
  std::vector<std::vector<int>> raw_shared;      // [a][b] = [b][a]

  // Weight of edge (a, b) of the device graph: its inlier views, 0 below min_shared_views.
  int EdgeWeight(int a, int b, int min_shared_views) const {
    const int lo = std::min(a, b), hi = std::max(a, b);
    const int w = static_cast<int>(pairs[lo][hi].inlier_views.size());
    return w >= min_shared_views ? w : 0;
  }
  // a_from_b.
  Rigid3d AFromB(int a, int b) const { return a < b ? pairs[a][b].a_from_b : pairs[b][a].a_from_b.Inverse(); }
};

// Relative-pose samples a_from_b of two devices from the views both see (with the turned labeling
// of a symmetric board as a second candidate).
std::vector<PairSample> PairSamples(const RigInputs& in, const ViewIndex& by_view, int a, int b) {
  const Rigid3d board_from_turned = in.board.BoardFromTurnedBoard();
  const bool symmetric = in.board.IsSymmetric();
  std::vector<PairSample> samples;
  for (int v = 0; v < in.num_views; ++v) {
    const Observation* oa = nullptr;
    const Observation* ob = nullptr;
    for (const Observation* o : by_view[v]) {
      if (o->device == a) oa = o;
      if (o->device == b) ob = o;
    }
    if (oa == nullptr || ob == nullptr) continue;
    PairSample s;
    s.view = v;
    s.candidates[0] = oa->device_from_board * ob->device_from_board.Inverse();
    if (symmetric) {
      s.candidates[1] = oa->device_from_board * board_from_turned * ob->device_from_board.Inverse();
      s.num_candidates = 2;
    }
    samples.push_back(s);
  }
  return samples;
}

// Stage 3: robust relative pose of every device pair (AveragePair over its samples).
PairwisePoses EstimatePairwisePoses(const RigInputs& in, const ViewIndex& by_view) {
  PairwisePoses poses;
  poses.pairs.assign(in.num_devices, std::vector<PairEstimate>(in.num_devices));
  poses.raw_shared.assign(in.num_devices, std::vector<int>(in.num_devices, 0));
  for (int a = 0; a < in.num_devices; ++a) {
    for (int b = a + 1; b < in.num_devices; ++b) {
      const std::vector<PairSample> samples = PairSamples(in, by_view, a, b);
      poses.raw_shared[a][b] = poses.raw_shared[b][a] = static_cast<int>(samples.size());
      poses.pairs[a][b] = AveragePair(samples, in.options);
    }
  }
  return poses;
}

// The device graph's maximum spanning tree from the master and the initial poses along it.
struct DeviceTree {
  std::vector<Rigid3d> master_from_device;  // colour frames
  std::vector<int> depth;                   // edges to the master
  std::vector<bool> in_tree;
};

// Stage 4: maximum spanning tree from the master (Prim), composing the pair poses along it.
DeviceTree BuildMaximumSpanningTree(const RigInputs& in,
                                    const PairwisePoses& poses,
                                    TargetCalibrationSummary* summary) {
  DeviceTree tree;
  tree.master_from_device.resize(in.num_devices);
  tree.depth.assign(in.num_devices, 0);
  tree.in_tree.assign(in.num_devices, false);
  tree.in_tree[0] = true;
  while (true) {
    int best_u = -1, best_v = -1, best_w = 0;
    for (int u = 0; u < in.num_devices; ++u) {
      if (!tree.in_tree[u]) continue;
      for (int v = 0; v < in.num_devices; ++v) {
        if (tree.in_tree[v]) continue;
        const int w = poses.EdgeWeight(u, v, in.options.min_shared_views);
        if (w > best_w) {
          best_w = w;
          best_u = u;
          best_v = v;
        }
      }
    }
    if (best_v < 0) break;
    tree.in_tree[best_v] = true;
    tree.depth[best_v] = tree.depth[best_u] + 1;
    tree.master_from_device[best_v] = tree.master_from_device[best_u] * poses.AFromB(best_u, best_v);
    summary->devices[best_v].parent = best_u;
    summary->devices[best_v].shared_views_with_parent = best_w;
  }
  return tree;
}

// Why device d has no path to the master: too few shared views, or shared views that disagree.
std::string UnlinkedDeviceMessage(const RigInputs& in,
                                  const std::vector<Observation>& observations,
                                  const PairwisePoses& poses,
                                  int d) {
  const TargetCalibrationOptions& options = in.options;
  const std::vector<TargetCamera>& cameras = in.cameras;
  int best_raw = 0, best_other = -1;
  for (int o = 0; o < in.num_devices; ++o) {
    if (o != d && poses.raw_shared[d][o] > best_raw) {
      best_raw = poses.raw_shared[d][o];
      best_other = o;
    }
  }
  const int usable =
      static_cast<int>(std::count_if(observations.begin(), observations.end(), [&](const Observation& o) {
        return o.device == d && o.used;
      }));
  std::string text =
      "device " + Quote(cameras[d].name) + " has no path to the master " + Quote(cameras[0].name) + ": ";
  if (best_raw < options.min_shared_views) {
    text += "it has " + std::to_string(usable) + " usable board views but shares at most " +
            std::to_string(best_raw) + " with another camera" +
            (best_other >= 0 ? " (" + Quote(cameras[best_other].name) + ")" : "") + "; at least " +
            std::to_string(options.min_shared_views) +
            " simultaneous views with a linked camera are needed, so record more views in which " +
            Quote(cameras[d].name) + " and another camera see the board at the same time";
  } else {
    text += "its " + std::to_string(best_raw) + " views shared with " + Quote(cameras[best_other].name) +
            " do not agree on one relative pose (fewer than " + std::to_string(options.min_shared_views) +
            " inliers within " + Format("%.1f", options.pair_rotation_outlier_deg) + " deg / " +
            Format("%.0f", options.pair_translation_outlier_mm) +
            " mm), or that camera is not linked either; check the synchronization of the views";
  }
  return text;
}

// FailedPrecondition naming every device the spanning tree does not reach; Ok when it reaches all.
Status CheckAllDevicesLinked(const RigInputs& in,
                             const std::vector<Observation>& observations,
                             const PairwisePoses& poses,
                             const DeviceTree& tree) {
  std::string message;
  for (int d = 0; d < in.num_devices; ++d) {
    if (tree.in_tree[d]) continue;
    message += (message.empty() ? "" : "; ") + UnlinkedDeviceMessage(in, observations, poses, d);
  }
  return message.empty() ? Status::Ok() : FailedPreconditionError(message);
}

// Pose of the board of observation o in the master frame; k = 1: with the turned labeling.
Rigid3d CandidateMasterFromBoard(const RigInputs& in, const DeviceTree& tree, const Observation& o, int k) {
  Rigid3d pose = tree.master_from_device[o.device] * o.device_from_board;
  return k == 0 ? pose : pose * in.board.BoardFromTurnedBoard();
}

// Index in `list` of the view's reference observation: the one most others agree with (ties:
// nearer the master in the tree, then more corners).
int ChooseReferenceObservation(const RigInputs& in,
                               const DeviceTree& tree,
                               const std::vector<Observation*>& list) {
  const double consistency_deg = 5.0 * in.options.pair_rotation_outlier_deg;
  const double consistency_mm = 5.0 * in.options.pair_translation_outlier_mm;
  const bool symmetric = in.board.IsSymmetric();
  const std::vector<int>& depth = tree.depth;
  int best_ref = -1, best_agree = -1;
  for (std::size_t r = 0; r < list.size(); ++r) {
    const Rigid3d ref = CandidateMasterFromBoard(in, tree, *list[r], 0);
    int agree = 0;
    for (std::size_t o = 0; o < list.size(); ++o) {
      if (o == r) continue;
      for (int k = 0; k < (symmetric ? 2 : 1); ++k) {
        const Rigid3d c = CandidateMasterFromBoard(in, tree, *list[o], k);
        if (RotationDistanceDeg(ref, c) <= consistency_deg &&
            TranslationDistanceMm(ref, c) <= consistency_mm) {
          ++agree;
          break;
        }
      }
    }
    const bool better = agree > best_agree ||
                        (agree == best_agree && (depth[list[r]->device] < depth[list[best_ref]->device] ||
                                                 (depth[list[r]->device] == depth[list[best_ref]->device] &&
                                                  list[r]->ids.size() > list[best_ref]->ids.size())));
    if (better) {
      best_agree = agree;
      best_ref = static_cast<int>(r);
    }
  }
  return best_ref;
}

// Stage 5: per view seen by >= 2 devices, the board pose in the master frame (its reference
// observation's); the others are relabeled when turned, or rejected when inconsistent with it.
std::vector<std::optional<Rigid3d>> ResolveBoardPosesInMaster(const RigInputs& in,
                                                              const DeviceTree& tree,
                                                              const ViewIndex& by_view,
                                                              TargetCalibrationSummary* summary) {
  const Rigid3d board_from_turned = in.board.BoardFromTurnedBoard();
  const bool symmetric = in.board.IsSymmetric();
  const double consistency_deg = 5.0 * in.options.pair_rotation_outlier_deg;
  const double consistency_mm = 5.0 * in.options.pair_translation_outlier_mm;
  std::vector<std::optional<Rigid3d>> master_from_board(in.num_views);
  for (int v = 0; v < in.num_views; ++v) {
    const std::vector<Observation*>& list = by_view[v];
    if (list.size() < 2) continue;
    const int best_ref = ChooseReferenceObservation(in, tree, list);
    const Rigid3d ref = CandidateMasterFromBoard(in, tree, *list[best_ref], 0);
    for (std::size_t o = 0; o < list.size(); ++o) {
      if (static_cast<int>(o) == best_ref) continue;
      Observation& obs = *list[o];
      int k = 0;
      if (symmetric && RotationDistanceDeg(ref, CandidateMasterFromBoard(in, tree, obs, 1)) <
                           RotationDistanceDeg(ref, CandidateMasterFromBoard(in, tree, obs, 0))) {
        k = 1;
      }
      const Rigid3d c = CandidateMasterFromBoard(in, tree, obs, k);
      if (RotationDistanceDeg(ref, c) > consistency_deg || TranslationDistanceMm(ref, c) > consistency_mm) {
        obs.used = false;
        ++summary->devices[obs.device].views_rejected;
        continue;
      }
      if (k == 1) {
        obs.turned = true;
        for (int& id : obs.ids) id = in.board.RotatedCornerId(id);
        obs.device_from_board = obs.device_from_board * board_from_turned;
        ++summary->turned_labelings;
      }
    }
    master_from_board[v] = ref;
  }
  return master_from_board;
}

// The used observations of the views seen by >= 2 devices that have a board pose.
std::vector<Observation*> SharedObservations(const ViewIndex& by_view,
                                             const std::vector<std::optional<Rigid3d>>& master_from_board) {
  std::vector<Observation*> list;
  for (std::size_t v = 0; v < by_view.size(); ++v) {
    if (by_view[v].size() < 2 || !master_from_board[v]) continue;
    for (Observation* o : by_view[v]) list.push_back(o);
  }
  return list;
}

// The poses being refined: all devices' and the boards' of the views that have one.
struct RigPoses {
  std::vector<Rigid3d>* master_from_device;
  std::vector<std::optional<Rigid3d>>* master_from_board;
};

// Solver parameters of every device and view pose, allocated once for all solves (Ceres orders the
// covariance's blocks by their addresses).
struct PoseParameterSet {
  std::vector<PoseParameters> devices;
  std::vector<PoseParameters> views;
};

// Solver parameters started at the current poses.
void LoadPoseParameters(const RigPoses& poses, PoseParameterSet* parameters) {
  for (std::size_t d = 0; d < poses.master_from_device->size(); ++d) {
    parameters->devices[d] = PoseParameters::From((*poses.master_from_device)[d]);
  }
  for (std::size_t v = 0; v < poses.master_from_board->size(); ++v) {
    if ((*poses.master_from_board)[v])
      parameters->views[v] = PoseParameters::From(*(*poses.master_from_board)[v]);
  }
}

// The poses from solved parameters (the master stays the identity).
void StorePoseParameters(const PoseParameterSet& parameters, const RigPoses& poses) {
  for (std::size_t d = 1; d < poses.master_from_device->size(); ++d) {
    (*poses.master_from_device)[d] = parameters.devices[d].ToRigid();
  }
  for (std::size_t v = 0; v < poses.master_from_board->size(); ++v) {
    if ((*poses.master_from_board)[v]) (*poses.master_from_board)[v] = parameters.views[v].ToRigid();
  }
}

// Stage 6: joint refinement in up to 3 rounds, each rejecting the observations whose RMS stays
// above max_view_rms_px (and re-indexing the views); the outcome of the last round.
RefinementOutcome RefineRejectingPoorViews(const RigInputs& in,
                                           std::vector<Observation>* observations,
                                           ViewIndex* by_view,
                                           const RigPoses& poses,
                                           PoseParameterSet* parameters,
                                           TargetCalibrationSummary* summary) {
  RefinementOutcome outcome;
  for (int round = 0; round < 3; ++round) {
    LoadPoseParameters(poses, parameters);
    const std::vector<Observation*> list = SharedObservations(*by_view, *poses.master_from_board);
    outcome =
        Refine(in.corners, in.models, list, &parameters->devices, &parameters->views, in.options, false);
    if (!outcome.usable) break;
    StorePoseParameters(*parameters, poses);
    bool rejected = false;
    for (Observation* o : list) {
      const Rigid3d device_from_board =
          (*poses.master_from_device)[o->device].Inverse() * *(*poses.master_from_board)[o->view];
      if (ReprojectionRms(in.models[o->device], in.corners, *o, device_from_board) >
          in.options.max_view_rms_px) {
        o->used = false;
        ++summary->devices[o->device].views_rejected;
        rejected = true;
      }
    }
    *by_view = IndexUsedObservationsByView(observations, in.num_views);
    summary->refined = true;
    if (!rejected) break;
  }
  summary->solver_report = outcome.report;
  return outcome;
}

// Stage 6b: one more solve from the final poses (it converges at once) that also evaluates the
// device covariances; summary->uncertainty_message says why when they are not available.
RefinementOutcome EstimateUncertainty(const RigInputs& in,
                                      const ViewIndex& by_view,
                                      const RigPoses& poses,
                                      PoseParameterSet* parameters,
                                      TargetCalibrationSummary* summary) {
  LoadPoseParameters(poses, parameters);
  const RefinementOutcome outcome = Refine(in.corners,
                                           in.models,
                                           SharedObservations(by_view, *poses.master_from_board),
                                           &parameters->devices,
                                           &parameters->views,
                                           in.options,
                                           true);
  if (outcome.usable) StorePoseParameters(*parameters, poses);
  if (!outcome.covariance_ok) {
    summary->uncertainty_message =
        outcome.covariance_message.empty() ? "not estimated (solver failed)" : outcome.covariance_message;
  }
  return outcome;
}

// Stage 7: corner reprojection RMS per device and overall over the shared views, which views are
// used; the board poses of the other views are dropped. Error when a device has no used view left.
Status ComputeReprojectionStatistics(const RigInputs& in,
                                     const ViewIndex& by_view,
                                     const std::vector<Rigid3d>& master_from_device,
                                     std::vector<std::optional<Rigid3d>>* master_from_board,
                                     TargetCalibrationSummary* summary) {
  std::vector<double> device_sum(in.num_devices, 0.0);
  std::vector<int> device_count(in.num_devices, 0);
  double total_sum = 0.0;
  int total_count = 0;
  std::vector<bool> view_shared(in.num_views, false);
  for (Observation* o : SharedObservations(by_view, *master_from_board)) {
    const Rigid3d device_from_board =
        master_from_device[o->device].Inverse() * *(*master_from_board)[o->view];
    int count = 0;
    const double sum =
        ReprojectionSquaredSum(in.models[o->device], in.corners, *o, device_from_board, &count);
    device_sum[o->device] += sum;
    device_count[o->device] += count;
    total_sum += sum;
    total_count += count;
    ++summary->devices[o->device].views_used;
    view_shared[o->view] = true;
  }
  for (int d = 0; d < in.num_devices; ++d) {
    if (in.num_devices > 1 && summary->devices[d].views_used == 0) {
      return FailedPreconditionError(
          "device " + Quote(in.cameras[d].name) +
          ": no board view shared with another device is left after rejecting poor views; "
          "record more views in which it and another camera see the board at once");
    }
    summary->devices[d].reprojection_rms_px =
        device_count[d] > 0 ? std::sqrt(device_sum[d] / device_count[d]) : 0.0;
  }
  summary->reprojection_rms_px = total_count > 0 ? std::sqrt(total_sum / total_count) : 0.0;
  summary->views_shared = static_cast<int>(std::count(view_shared.begin(), view_shared.end(), true));
  for (int v = 0; v < in.num_views; ++v) {
    if (!view_shared[v]) (*master_from_board)[v].reset();
  }
  return Status::Ok();
}

// 1-sigma lengths of the rotation (deg) and translation (mm) errors of master_depth_from_device_depth
// from the (omega, t) covariance of master_color_from_device_color.
void PropagateDeviceCovariance(const Eigen::Matrix<double, 6, 6>& c,
                               const Rigid3d& master_color_from_master_depth,
                               const Rigid3d& master_color_from_device_color,
                               const Rigid3d& device_color_from_device_depth,
                               double* rotation_sigma_deg,
                               double* translation_sigma_mm) {
  // Rotation: a left increment in master colour maps to R_cm^T omega in master depth (same
  // length). Translation of master_depth_from_device_depth:
  //   t = R_cm^T (R_mc t_cd + t_mc − t_cm), dt = R_cm^T (−[R_mc t_cd]x domega + dt_mc).
  const Eigen::Matrix3d r_cm = master_color_from_master_depth.RotationMatrix();
  const Eigen::Vector3d lever =
      master_color_from_device_color.RotationMatrix() * device_color_from_device_depth.translation_mm;
  Eigen::Matrix3d skew;
  skew << 0, -lever.z(), lever.y(), lever.z(), 0, -lever.x(), -lever.y(), lever.x(), 0;
  Eigen::Matrix<double, 3, 6> j;
  j.leftCols<3>() = -r_cm.transpose() * skew;
  j.rightCols<3>() = r_cm.transpose();
  const Eigen::Matrix3d translation_covariance = j * c * j.transpose();
  *rotation_sigma_deg = std::sqrt(std::max(0.0, c.topLeftCorner<3, 3>().trace())) * kDegPerRad;
  *translation_sigma_mm = std::sqrt(std::max(0.0, translation_covariance.trace()));
}

// Stage 8: the rig in depth space (the P5 composition) with each device's statistics and, where
// estimated, its uncertainty (also written to the summary).
RigCalibration AssembleRig(const RigInputs& in,
                           const std::vector<Rigid3d>& master_from_device,
                           const RefinementOutcome& outcome,
                           TargetCalibrationSummary* summary) {
  const std::vector<TargetCamera>& cameras = in.cameras;
  const Rigid3d& master_color_from_master_depth = cameras[0].color_from_depth;
  RigCalibration rig;
  rig.master_color_from_master_depth = master_color_from_master_depth;
  rig.master_factory = cameras[0].factory;
  for (int d = 0; d < in.num_devices; ++d) {
    TargetDeviceSummary& s = summary->devices[d];
    DeviceExtrinsics e;
    e.serial = cameras[d].name;
    e.role = d == 0 ? DeviceRole::kMaster : cameras[d].role;
    e.master_depth_from_device_depth =
        d == 0 ? Rigid3d::Identity()
               : MasterDepthFromDeviceDepth(
                     master_color_from_master_depth, master_from_device[d], cameras[d].color_from_depth);
    e.method = d == 0 ? "identity" : std::string(BoardTypeName(in.board.type));
    e.frames_used = s.views_used;
    e.views_used = s.views_used;
    e.views_rejected = s.views_rejected;
    e.reprojection_rms_px = s.reprojection_rms_px;
    if (d > 0 && outcome.covariance_ok && d < static_cast<int>(outcome.device_covariance.size())) {
      PropagateDeviceCovariance(outcome.device_covariance[d],
                                master_color_from_master_depth,
                                master_from_device[d],
                                cameras[d].color_from_depth,
                                &s.rotation_sigma_deg,
                                &s.translation_sigma_mm);
      e.rotation_sigma_deg = s.rotation_sigma_deg;
      e.translation_sigma_mm = s.translation_sigma_mm;
    }
    rig.devices.push_back(e);
  }
  return rig;
}

}  // namespace

StatusOr<TargetCalibrationResult> CalibrateRigFromDetections(const BoardSpec& board,
                                                             const std::vector<TargetCamera>& cameras,
                                                             const BoardDetectionTable& detections,
                                                             const TargetCalibrationOptions& options) {
  options.Check();
  KINMOCAP_RETURN_IF_ERROR(ValidateInputs(board, cameras, detections));
  const RigInputs in = MakeRigInputs(board, cameras, options, static_cast<int>(detections.size()));
  TargetCalibrationResult result;
  TargetCalibrationSummary& summary = result.summary;
  InitializeSummary(in, &summary);
  if (in.num_views == 0) {
    return FailedPreconditionError("target calibration: no views (at least " +
                                   std::to_string(options.min_shared_views) +
                                   " views shared by each device with another camera are needed)");
  }

  std::vector<Observation> observations;
  KINMOCAP_RETURN_IF_ERROR(CollectObservations(in, detections, &observations, &summary));
  KINMOCAP_RETURN_IF_ERROR(EstimateBoardPosesByPnp(in, &observations, &summary));
  ViewIndex by_view = IndexUsedObservationsByView(&observations, in.num_views);
  const PairwisePoses pair_poses = EstimatePairwisePoses(in, by_view);
  DeviceTree tree = BuildMaximumSpanningTree(in, pair_poses, &summary);
  KINMOCAP_RETURN_IF_ERROR(CheckAllDevicesLinked(in, observations, pair_poses, tree));
  std::vector<Rigid3d>& master_from_device = tree.master_from_device;
  std::vector<std::optional<Rigid3d>> master_from_board =
      ResolveBoardPosesInMaster(in, tree, by_view, &summary);
  by_view = IndexUsedObservationsByView(&observations, in.num_views);

  const RigPoses poses{&master_from_device, &master_from_board};
  PoseParameterSet parameters{std::vector<PoseParameters>(in.num_devices),
                              std::vector<PoseParameters>(in.num_views)};
  RefinementOutcome outcome;
  if (options.refine && in.num_devices > 1) {
    outcome = RefineRejectingPoorViews(in, &observations, &by_view, poses, &parameters, &summary);
    if (options.estimate_uncertainty && summary.refined) {
      outcome = EstimateUncertainty(in, by_view, poses, &parameters, &summary);
    }
  }

  KINMOCAP_RETURN_IF_ERROR(
      ComputeReprojectionStatistics(in, by_view, master_from_device, &master_from_board, &summary));
  result.master_color_from_device_color = master_from_device;
  result.master_color_from_board = master_from_board;
  result.rig = AssembleRig(in, master_from_device, outcome, &summary);
  if (!options.estimate_uncertainty) summary.uncertainty_message = "not requested";
  if (!options.refine) summary.uncertainty_message = "not estimated without refinement";
  return result;
}

StatusOr<TargetCalibrationResult> CalibrateRigFromImages(const BoardDetector& detector,
                                                         const std::vector<TargetCamera>& cameras,
                                                         int num_views,
                                                         const ViewImageLoader& load,
                                                         const TargetCalibrationOptions& options,
                                                         int detection_threads) {
  options.Check();
  KINMOCAP_ASSIGN_OR_RETURN(BoardDetectionTable table,
                            DetectBoardsInViews(detector, cameras, num_views, load, detection_threads));
  const BoardSpec& board = detector.spec();
  if (board.type == BoardType::kChessboard) {
    for (std::size_t d = 0; d < cameras.size(); ++d) {
      bool any = false;
      for (const auto& view : table) any = any || view[d].found;
      if (any) continue;
      // Nothing found for this device: look for a chessboard of another size in a few images.
      int tried = 0;
      for (int v = 0; v < num_views && tried < 3; ++v) {
        if (table[v][d].message == "no image") continue;
        StatusOr<ViewImage> loaded = load(v, static_cast<int>(d));
        if (!loaded.ok() || loaded->image.empty()) continue;
        ++tried;
        const std::optional<BoardSpec> guess = GuessChessboardSize(loaded->image, board);
        if (guess) {
          return InvalidArgumentError("board spec " + Quote(board.ToString()) + " does not match: no " +
                                      std::to_string(board.columns) + "x" + std::to_string(board.rows) +
                                      " chessboard in any view of device " + Quote(cameras[d].name) +
                                      ", but a " + std::to_string(guess->columns) + "x" +
                                      std::to_string(guess->rows) +
                                      " chessboard (inner corners) is found in " + Quote(loaded->source) +
                                      "; use --board " + guess->ToString() + " if that is the printed board");
        }
      }
    }
  }
  KINMOCAP_ASSIGN_OR_RETURN(TargetCalibrationResult result,
                            CalibrateRigFromDetections(board, cameras, table, options));
  result.detections = std::move(table);
  return result;
}

StatusOr<RigDisagreement> CompareRigCalibrations(const RigCalibration& a, const RigCalibration& b) {
  RigDisagreement out;
  for (const DeviceExtrinsics& da : a.devices) {
    const std::optional<int> index = b.FindSerial(da.serial);
    if (!index) continue;
    const DeviceExtrinsics& db = b.devices[*index];
    RigDisagreement::Device d;
    d.serial = da.serial;
    d.rotation_deg =
        RotationDistanceDeg(da.master_depth_from_device_depth, db.master_depth_from_device_depth);
    d.translation_mm =
        TranslationDistanceMm(da.master_depth_from_device_depth, db.master_depth_from_device_depth);
    out.max_rotation_deg = std::max(out.max_rotation_deg, d.rotation_deg);
    out.max_translation_mm = std::max(out.max_translation_mm, d.translation_mm);
    out.devices.push_back(d);
  }
  if (out.devices.empty()) return NotFoundError("the two rig calibrations share no device serial");
  return out;
}

// ---------------------------------------------------------------------------------------------
// Intrinsics-estimation mode

StatusOr<IntrinsicsCalibrationResult> EstimateIntrinsics(const BoardSpec& board,
                                                         const std::string& camera_name,
                                                         ImageSize image_size,
                                                         const std::vector<BoardDetection>& detections,
                                                         const IntrinsicsCalibrationOptions& options) {
  options.Check();
  board.Check();
  THROW_CHECK(image_size.width > 0 && image_size.height > 0, "image size must be positive");
  const std::vector<Eigen::Vector3d> corners = board.CornerPositions();
  std::vector<std::vector<cv::Point3f>> object;
  std::vector<std::vector<cv::Point2f>> image;
  for (const BoardDetection& det : detections) {
    if (!det.found || det.corner_ids.size() < 6) continue;
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> p;
    for (std::size_t i = 0; i < det.corner_ids.size(); ++i) {
      const Eigen::Vector3d& c = corners[det.corner_ids[i]];
      o.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()), static_cast<float>(c.z()));
      p.emplace_back(static_cast<float>(det.corners_px[i].x()), static_cast<float>(det.corners_px[i].y()));
    }
    object.push_back(std::move(o));
    image.push_back(std::move(p));
  }
  if (static_cast<int>(object.size()) < options.min_views) {
    return FailedPreconditionError(
        "camera " + Quote(camera_name) + ": the board was found in " + std::to_string(object.size()) +
        " views; estimating intrinsics needs at least " + std::to_string(options.min_views) +
        " (more, at varied angles, are better)");
  }
  int flags = 0;
  if (options.rational_model) flags |= cv::CALIB_RATIONAL_MODEL;
  if (options.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (options.zero_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (options.fix_aspect_ratio) flags |= cv::CALIB_FIX_ASPECT_RATIO;
  const cv::Size size(image_size.width, image_size.height);
  cv::Mat camera_matrix = cv::Mat::eye(3, 3, CV_64F), dist;
  IntrinsicsCalibrationResult result;
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12);
  for (int round = 0; round < 2; ++round) {
    std::vector<cv::Mat> rvecs, tvecs;
    cv::Mat std_intrinsics, std_extrinsics, per_view;
    try {
      result.rms_px = cv::calibrateCamera(object,
                                          image,
                                          size,
                                          camera_matrix,
                                          dist,
                                          rvecs,
                                          tvecs,
                                          std_intrinsics,
                                          std_extrinsics,
                                          per_view,
                                          flags,
                                          criteria);
    } catch (const cv::Exception& e) {
      return FailedPreconditionError("camera " + Quote(camera_name) +
                                     ": intrinsics calibration failed: " + e.what());
    }
    if (round == 1) break;
    std::vector<std::vector<cv::Point3f>> kept_object;
    std::vector<std::vector<cv::Point2f>> kept_image;
    for (std::size_t i = 0; i < object.size(); ++i) {
      if (per_view.at<double>(static_cast<int>(i)) <= options.max_view_rms_px) {
        kept_object.push_back(object[i]);
        kept_image.push_back(image[i]);
      }
    }
    if (kept_object.size() == object.size()) break;
    if (static_cast<int>(kept_object.size()) < options.min_views) break;  // keep all rather than fail
    result.views_rejected = static_cast<int>(object.size() - kept_object.size());
    object = std::move(kept_object);
    image = std::move(kept_image);
  }
  result.views_used = static_cast<int>(object.size());
  CameraIntrinsics& in = result.intrinsics;
  in.width = image_size.width;
  in.height = image_size.height;
  in.fx = camera_matrix.at<double>(0, 0);
  in.fy = camera_matrix.at<double>(1, 1);
  in.cx = camera_matrix.at<double>(0, 2);
  in.cy = camera_matrix.at<double>(1, 2);
  std::vector<double> d(dist.begin<double>(), dist.end<double>());
  d.resize(8, 0.0);
  in.k = {d[0], d[1], d[4], d[5], d[6], d[7]};
  in.p1 = d[2];
  in.p2 = d[3];
  in.model = DistortionModel::kBrownConrady;
  // Valid radius: beyond the image corners the fitted polynomial is unconstrained.
  std::vector<cv::Point2f> image_corners = {
      {0.f, 0.f},
      {static_cast<float>(in.width - 1), 0.f},
      {0.f, static_cast<float>(in.height - 1)},
      {static_cast<float>(in.width - 1), static_cast<float>(in.height - 1)}};
  std::vector<cv::Point2f> normalized;
  cv::undistortPoints(image_corners, normalized, camera_matrix, dist);
  double max_radius = 0.0;
  for (const cv::Point2f& p : normalized) max_radius = std::max<double>(max_radius, std::hypot(p.x, p.y));
  in.metric_radius = std::max(1.7, 1.25 * max_radius);
  return result;
}

StatusOr<TargetCalibrationResult> CalibrateRigWithIntrinsics(
    const BoardSpec& board,
    const std::vector<std::string>& camera_names,
    const std::vector<ImageSize>& image_sizes,
    const BoardDetectionTable& detections,
    const IntrinsicsCalibrationOptions& intrinsics_options,
    const TargetCalibrationOptions& options,
    std::vector<IntrinsicsCalibrationResult>* intrinsics_out) {
  THROW_CHECK_EQ(camera_names.size(), image_sizes.size(), "one image size per camera");
  std::vector<TargetCamera> cameras;
  if (intrinsics_out != nullptr) intrinsics_out->clear();
  for (std::size_t d = 0; d < camera_names.size(); ++d) {
    std::vector<BoardDetection> column;
    for (const auto& view : detections) {
      if (view.size() != camera_names.size()) {
        return InvalidArgumentError("target calibration: a view has " + std::to_string(view.size()) +
                                    " detections for " + std::to_string(camera_names.size()) + " cameras");
      }
      column.push_back(view[d]);
    }
    KINMOCAP_ASSIGN_OR_RETURN(
        IntrinsicsCalibrationResult estimate,
        EstimateIntrinsics(board, camera_names[d], image_sizes[d], column, intrinsics_options));
    TargetCamera camera;
    camera.name = camera_names[d];
    camera.role = d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate;
    camera.intrinsics = estimate.intrinsics;
    cameras.push_back(camera);
    if (intrinsics_out != nullptr) intrinsics_out->push_back(estimate);
  }
  return CalibrateRigFromDetections(board, cameras, detections, options);
}

}  // namespace kinmocap
