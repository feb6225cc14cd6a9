// File: rigid.h
// -----------------------------------------------------------------------------
// Rigid3d: a rigid transform target_from_source, in millimetres. Name every
// instance after the frames it maps, so composition order is visible:
//
//   Rigid3d master_color_from_device_depth =
//       master_color_from_master_depth * master_depth_from_device_depth;
//   Eigen::Vector3d joint_in_master_color = master_color_from_device_depth * joint_in_device_depth;
//
// (a * b) applies b first, then a — the order the green_screen sample got wrong
// (docs/azure-kinect.md pitfall P5).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace kinmocap {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // unit quaternion
  Eigen::Vector3d translation_mm = Eigen::Vector3d::Zero();      // mm

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& rotation_in, const Eigen::Vector3d& translation_mm_in)
      : rotation(rotation_in.normalized()), translation_mm(translation_mm_in) {}

  static Rigid3d Identity() { return Rigid3d(); }
  // From a 4x4 homogeneous matrix (translation in mm); the rotation block is re-orthonormalized.
  static Rigid3d FromMatrix4(const Eigen::Matrix4d& target_from_source);
  static Rigid3d FromRotationMatrix(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation_mm);

  Eigen::Matrix4d ToMatrix4() const;
  Eigen::Matrix3d RotationMatrix() const { return rotation.toRotationMatrix(); }
  // source_from_target.
  Rigid3d Inverse() const;

  // Maps a point (double or float, mm) from the source frame to the target frame; the result has
  // the point's scalar type.
  template <typename Derived>
  Eigen::Matrix<typename Derived::Scalar, 3, 1> operator*(
      const Eigen::MatrixBase<Derived>& point_in_source) const {
    using Scalar = typename Derived::Scalar;
    const Eigen::Vector3d p = point_in_source.template cast<double>();
    return (rotation * p + translation_mm).template cast<Scalar>();
  }
};

// a_from_c = a_from_b * b_from_c.
Rigid3d operator*(const Rigid3d& a_from_b, const Rigid3d& b_from_c);

// Rotation angle between two transforms' rotations, degrees.
double RotationDistanceDeg(const Rigid3d& a, const Rigid3d& b);
// Translation distance, mm.
double TranslationDistanceMm(const Rigid3d& a, const Rigid3d& b);

// Rodrigues (axis * angle in radians) vector of the rotation (paper Equation 2).
Eigen::Vector3d RotationToRodrigues(const Eigen::Quaterniond& rotation);
Eigen::Quaterniond RodriguesToRotation(const Eigen::Vector3d& rodrigues);

}  // namespace kinmocap
