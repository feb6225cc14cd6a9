#include "kinmocap/skeleton/rigid.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace kinmocap {

Rigid3d Rigid3d::FromRotationMatrix(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation_mm) {
  // Project onto SO(3) so that small numerical drift in stored matrices does not leak in.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(rotation, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1.0;
    r = u * svd.matrixV().transpose();
  }
  return Rigid3d(Eigen::Quaterniond(r), translation_mm);
}

Rigid3d Rigid3d::FromMatrix4(const Eigen::Matrix4d& target_from_source) {
  return FromRotationMatrix(target_from_source.block<3, 3>(0, 0), target_from_source.block<3, 1>(0, 3));
}

Eigen::Matrix4d Rigid3d::ToMatrix4() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.block<3, 3>(0, 0) = rotation.toRotationMatrix();
  m.block<3, 1>(0, 3) = translation_mm;
  return m;
}

Rigid3d Rigid3d::Inverse() const {
  const Eigen::Quaterniond inverse_rotation = rotation.conjugate();
  return Rigid3d(inverse_rotation, -(inverse_rotation * translation_mm));
}

Rigid3d operator*(const Rigid3d& a_from_b, const Rigid3d& b_from_c) {
  return Rigid3d(a_from_b.rotation * b_from_c.rotation,
                 a_from_b.rotation * b_from_c.translation_mm + a_from_b.translation_mm);
}

double RotationDistanceDeg(const Rigid3d& a, const Rigid3d& b) {
  const double dot = std::clamp(std::abs(a.rotation.normalized().dot(b.rotation.normalized())), 0.0, 1.0);
  return 2.0 * std::acos(dot) * 180.0 / M_PI;
}

double TranslationDistanceMm(const Rigid3d& a, const Rigid3d& b) {
  return (a.translation_mm - b.translation_mm).norm();
}

Eigen::Vector3d RotationToRodrigues(const Eigen::Quaterniond& rotation) {
  const Eigen::AngleAxisd angle_axis(rotation.normalized());
  return angle_axis.axis() * angle_axis.angle();
}

Eigen::Quaterniond RodriguesToRotation(const Eigen::Vector3d& rodrigues) {
  const double angle = rodrigues.norm();
  if (angle < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, rodrigues / angle));
}

}  // namespace kinmocap
