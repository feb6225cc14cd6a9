#include "kinmocap/kinematics/skeleton_fit.h"

#include "kinmocap/util/check.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <string>

namespace kinmocap {
namespace {

using Eigen::Quaterniond;
using Eigen::Vector3d;

constexpr int kNoJoint = -1;

int ParentIndex(int joint) {
  const std::optional<JointId> parent = JointParent(AllJoints()[joint]);
  return parent ? Index(*parent) : kNoJoint;
}

struct Tree {
  std::array<int, kNumJoints> parent{};
  std::array<std::vector<int>, kNumJoints> children;
};

const Tree& SdkTree() {
  static const Tree tree = [] {
    Tree t;
    for (int j = 0; j < kNumJoints; ++j) {
      t.parent[j] = ParentIndex(j);
      if (t.parent[j] != kNoJoint) t.children[t.parent[j]].push_back(j);
    }
    return t;
  }();
  return tree;
}

int Side(JointId joint) {  // +1 left, -1 right, 0 centre line
  if (IsCentreLine(joint)) return 0;
  return JointName(joint).ends_with("LEFT") ? 1 : -1;
}

// The T-pose direction of the bone ending at `joint`, for joints whose parent has a single child.
Vector3d TPoseDirection(JointId joint) {
  const double side = Side(joint);
  switch (joint) {
    case JointId::kShoulderLeft:
    case JointId::kShoulderRight:
    case JointId::kElbowLeft:
    case JointId::kElbowRight:
    case JointId::kWristLeft:
    case JointId::kWristRight:
    case JointId::kHandtipLeft:
    case JointId::kHandtipRight:
      return Vector3d(side, 0.0, 0.0);
    case JointId::kKneeLeft:
    case JointId::kKneeRight:
    case JointId::kAnkleLeft:
    case JointId::kAnkleRight:
      return Vector3d(0.0, -1.0, 0.0);
    case JointId::kFootLeft:
    case JointId::kFootRight:
      return Vector3d(0.0, -1.0, 2.0).normalized();  // forward and down, about 27 degrees
    default:
      return Vector3d(0.0, 1.0, 0.0);  // the spine and the neck: up
  }
}

// A right-handed frame (columns X, Y, Z) with X along x_hint and Y in the plane of x_hint and y_hint;
// nullopt when the hints are degenerate.
std::optional<Eigen::Matrix3d> FrameFromHints(const Vector3d& x_hint, const Vector3d& y_hint) {
  if (x_hint.norm() < 1e-6) return std::nullopt;
  const Vector3d x = x_hint.normalized();
  const Vector3d y_orth = y_hint - y_hint.dot(x) * x;
  if (y_orth.norm() < 1e-6 * std::max(1.0, y_hint.norm())) return std::nullopt;
  Eigen::Matrix3d frame;
  frame.col(0) = x;
  frame.col(1) = y_orth.normalized();
  frame.col(2) = frame.col(0).cross(frame.col(1));
  return frame;
}

// The segment frame of a joint with several children (rest frame axes: X left, Y up, Z forward),
// measured from observed positions; nullopt when a needed joint is unobserved or degenerate.
std::optional<Eigen::Matrix3d> SegmentFrame(JointId joint, const SkeletonTargets& t) {
  auto have = [&](JointId j) { return t.observed[Index(j)]; };
  auto p = [&](JointId j) -> const Vector3d& { return t.position_mm[Index(j)]; };
  auto frame = [&](JointId a, JointId b, JointId c, JointId d) -> std::optional<Eigen::Matrix3d> {
    if (!have(a) || !have(b) || !have(c) || !have(d)) return std::nullopt;
    return FrameFromHints(p(a) - p(b), p(c) - p(d));
  };
  switch (joint) {
    case JointId::kPelvis:
      return frame(JointId::kHipLeft, JointId::kHipRight, JointId::kSpineNavel, JointId::kPelvis);
    case JointId::kSpineChest:
      return frame(JointId::kClavicleLeft, JointId::kClavicleRight, JointId::kNeck, JointId::kSpineChest);
    case JointId::kHead:
      if (have(JointId::kEarLeft) && have(JointId::kEarRight)) {
        return frame(JointId::kEarLeft, JointId::kEarRight, JointId::kHead, JointId::kNeck);
      }
      return frame(JointId::kEyeLeft, JointId::kEyeRight, JointId::kHead, JointId::kNeck);
    case JointId::kWristLeft:
    case JointId::kWristRight: {
      const bool left = joint == JointId::kWristLeft;
      const JointId hand = left ? JointId::kHandLeft : JointId::kHandRight;
      const JointId thumb = left ? JointId::kThumbLeft : JointId::kThumbRight;
      if (!have(joint) || !have(hand) || !have(thumb)) return std::nullopt;
      // X along the arm as it points in the T-pose (+X left, -X right: the rest X axis), Z toward the
      // thumb (forward, palms down), Y = Z x X.
      const Vector3d along = (left ? 1.0 : -1.0) * (p(hand) - p(joint));
      return FrameFromHints(along, (p(thumb) - p(joint)).cross(along));
    }
    default:
      return std::nullopt;
  }
}

double Median(std::vector<double> values) {
  THROW_CHECK(!values.empty());
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  if (values.size() % 2 == 1) return *middle;
  const double upper = *middle;
  return 0.5 * (upper + *std::max_element(values.begin(), middle));
}

// Stage 1: every bone's median length.
StatusOr<std::array<double, kNumJoints>> MeasureBoneLengths(const std::vector<SkeletonTargets>& frames,
                                                            const SkeletonFitOptions& options) {
  const Tree& tree = SdkTree();
  std::array<double, kNumJoints> length{};
  for (int j = 0; j < kNumJoints; ++j) {
    const int parent = tree.parent[j];
    if (parent == kNoJoint) continue;
    std::vector<double> samples;
    for (const SkeletonTargets& t : frames) {
      if (t.observed[j] && t.observed[parent])
        samples.push_back((t.position_mm[j] - t.position_mm[parent]).norm());
    }
    if (static_cast<int>(samples.size()) < options.min_frames_per_bone) {
      return InvalidArgumentError("bone " + std::string(JointName(AllJoints()[parent])) + " -> " +
                                  std::string(JointName(AllJoints()[j])) + " is observed in " +
                                  std::to_string(samples.size()) + " frames, need " +
                                  std::to_string(options.min_frames_per_bone));
    }
    length[j] = std::max(Median(std::move(samples)), options.min_bone_length_mm);
  }
  return length;
}

// Stage 2: the rest pose (T-pose, measured geometry of the multi-child segments).
std::array<Vector3d, kNumJoints> RestOffsets(const std::vector<SkeletonTargets>& frames,
                                             const std::array<double, kNumJoints>& length) {
  const Tree& tree = SdkTree();
  std::array<Vector3d, kNumJoints> offset{};
  offset.fill(Vector3d::Zero());
  for (int n = 0; n < kNumJoints; ++n) {
    const std::vector<int>& children = tree.children[n];
    if (children.size() == 1) {
      offset[children[0]] = length[children[0]] * TPoseDirection(AllJoints()[children[0]]);
      continue;
    }
    if (children.empty()) continue;
    std::vector<std::array<std::vector<double>, 3>> samples(children.size());
    for (const SkeletonTargets& t : frames) {
      const std::optional<Eigen::Matrix3d> frame = SegmentFrame(AllJoints()[n], t);
      if (!frame) continue;
      for (std::size_t k = 0; k < children.size(); ++k) {
        if (!t.observed[children[k]]) continue;
        const Vector3d local = frame->transpose() * (t.position_mm[children[k]] - t.position_mm[n]);
        for (int axis = 0; axis < 3; ++axis) samples[k][axis].push_back(local[axis]);
      }
    }
    for (std::size_t k = 0; k < children.size(); ++k) {
      const int c = children[k];
      Vector3d direction = TPoseDirection(AllJoints()[c]);
      if (!samples[k][0].empty()) {
        const Vector3d median(Median(samples[k][0]), Median(samples[k][1]), Median(samples[k][2]));
        if (median.norm() > 1e-9) direction = median.normalized();
      }
      offset[c] = length[c] * direction;
    }
  }
  return offset;
}

// The rotation R minimising sum |R a_i - b_i|^2 (Kabsch; a proper rotation).
Quaterniond FitRotation(const std::vector<Vector3d>& a, const std::vector<Vector3d>& b) {
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < a.size(); ++i) covariance += b[i] * a[i].transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(covariance, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d correction = Eigen::Matrix3d::Identity();
  correction(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  return Quaterniond(svd.matrixU() * correction * svd.matrixV().transpose()).normalized();
}

// Stage 3 for one joint: its global rotation from its children's observed positions, given its own
// fitted position; nullopt when no child is observed.
std::optional<Quaterniond> FitJointRotation(int n,
                                            const Vector3d& fitted_position_mm,
                                            const Quaterniond& parent_rotation,
                                            const SkeletonTargets& t,
                                            const std::array<Vector3d, kNumJoints>& offset) {
  std::vector<Vector3d> rest;
  std::vector<Vector3d> observed;
  for (int c : SdkTree().children[n]) {
    if (!t.observed[c]) continue;
    rest.push_back(offset[c]);
    observed.push_back(t.position_mm[c] - fitted_position_mm);
  }
  if (rest.empty()) return std::nullopt;
  if (rest.size() == 1) {
    // Swing only: the twist follows the parent's.
    const Vector3d from = parent_rotation * rest[0];
    if (observed[0].norm() < 1e-9) return parent_rotation;
    return (Quaterniond::FromTwoVectors(from, observed[0]) * parent_rotation).normalized();
  }
  return FitRotation(rest, observed);
}

}  // namespace

void SkeletonFitOptions::Check() const {
  THROW_CHECK_GE(min_frames_per_bone, 1);
  THROW_CHECK(min_bone_length_mm > 0.0 && min_bone_length_mm <= 100.0,
              "min_bone_length_mm must be in (0, 100]");
}

StatusOr<SkeletonAnimation> FitSkeletonAnimation(const std::vector<SkeletonTargets>& frames,
                                                 const SkeletonFitOptions& options) {
  options.Check();
  if (frames.empty()) return InvalidArgumentError("no frames to fit a skeleton to");
  if (!frames[0].observed[Index(JointId::kPelvis)]) {
    return InvalidArgumentError("the first frame has no PELVIS");
  }
  SkeletonAnimation animation;
  KINMOCAP_ASSIGN_OR_RETURN(animation.bone_length_mm, MeasureBoneLengths(frames, options));
  animation.rest_offset_mm = RestOffsets(frames, animation.bone_length_mm);

  const Tree& tree = SdkTree();
  SkeletonAnimation::Pose previous;
  previous.root_position_mm = frames[0].position_mm[Index(JointId::kPelvis)];
  previous.local_rotation.fill(Quaterniond::Identity());
  animation.frames.reserve(frames.size());
  for (const SkeletonTargets& t : frames) {
    SkeletonAnimation::Pose pose = previous;
    if (t.observed[Index(JointId::kPelvis)]) pose.root_position_mm = t.position_mm[Index(JointId::kPelvis)];
    std::array<Quaterniond, kNumJoints> global;
    std::array<Vector3d, kNumJoints> position;
    for (int n = 0; n < kNumJoints; ++n) {  // index order is topological
      const int parent = tree.parent[n];
      const Quaterniond parent_rotation = parent == kNoJoint ? Quaterniond::Identity() : global[parent];
      position[n] = parent == kNoJoint
                        ? pose.root_position_mm
                        : Vector3d(position[parent] + global[parent] * animation.rest_offset_mm[n]);
      if (tree.children[n].empty()) {
        pose.local_rotation[n] = Quaterniond::Identity();
      } else if (const std::optional<Quaterniond> rotation =
                     FitJointRotation(n, position[n], parent_rotation, t, animation.rest_offset_mm)) {
        pose.local_rotation[n] = (parent_rotation.conjugate() * *rotation).normalized();
      }
      global[n] = (parent_rotation * pose.local_rotation[n]).normalized();
    }
    animation.frames.push_back(pose);
    previous = pose;
  }
  return animation;
}

std::vector<JointPositionsMm> SkeletonForwardKinematics(const SkeletonAnimation& animation) {
  const Tree& tree = SdkTree();
  std::vector<JointPositionsMm> out;
  out.reserve(animation.frames.size());
  for (const SkeletonAnimation::Pose& pose : animation.frames) {
    JointPositionsMm position;
    std::array<Quaterniond, kNumJoints> global;
    for (int n = 0; n < kNumJoints; ++n) {
      const int parent = tree.parent[n];
      if (parent == kNoJoint) {
        position[n] = pose.root_position_mm;
        global[n] = pose.local_rotation[n];
      } else {
        position[n] = position[parent] + global[parent] * animation.rest_offset_mm[n];
        global[n] = global[parent] * pose.local_rotation[n];
      }
    }
    out.push_back(position);
  }
  return out;
}

SkeletonFitResidual MeasureSkeletonFit(const SkeletonAnimation& animation,
                                       const std::vector<SkeletonTargets>& frames) {
  THROW_CHECK_EQ(animation.frames.size(), frames.size());
  const std::vector<JointPositionsMm> fitted = SkeletonForwardKinematics(animation);
  SkeletonFitResidual residual;
  std::array<int, kNumJoints> count{};
  double total_squared = 0.0;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    for (int j = 0; j < kNumJoints; ++j) {
      if (!frames[f].observed[j]) continue;
      const double error = (fitted[f][j] - frames[f].position_mm[j]).norm();
      residual.rms_mm[j] += error * error;
      residual.max_mm[j] = std::max(residual.max_mm[j], error);
      residual.overall_max_mm = std::max(residual.overall_max_mm, error);
      total_squared += error * error;
      ++count[j];
      ++residual.joints_compared;
    }
  }
  for (int j = 0; j < kNumJoints; ++j) {
    residual.rms_mm[j] = count[j] > 0 ? std::sqrt(residual.rms_mm[j] / count[j]) : 0.0;
  }
  residual.overall_rms_mm =
      residual.joints_compared > 0 ? std::sqrt(total_squared / residual.joints_compared) : 0.0;
  return residual;
}

}  // namespace kinmocap
