#include "kinmocap/skeleton/rigid.h"

#include <gtest/gtest.h>
#include <random>

namespace kinmocap {
namespace {

Rigid3d RandomRigid(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return Rigid3d(q.normalized(), Eigen::Vector3d(n(rng), n(rng), n(rng)) * 1000.0);
}

TEST(Rigid3d, CompositionAppliesRightOperandFirst) {
  // b_from_c translates by +x, a_from_b rotates 90 deg about z.
  const Rigid3d b_from_c(Eigen::Quaterniond::Identity(), Eigen::Vector3d(100, 0, 0));
  const Rigid3d a_from_b(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
                         Eigen::Vector3d::Zero());
  const Eigen::Vector3d p_in_a = (a_from_b * b_from_c) * Eigen::Vector3d(0, 0, 0);
  EXPECT_NEAR(p_in_a.x(), 0.0, 1e-9);
  EXPECT_NEAR(p_in_a.y(), 100.0, 1e-9);
  const Eigen::Vector3d wrong_order = (b_from_c * a_from_b) * Eigen::Vector3d(0, 0, 0);
  EXPECT_NEAR(wrong_order.x(), 100.0, 1e-9);
}

TEST(Rigid3d, InverseAndMatrixRoundTrip) {
  std::mt19937 rng(7);
  for (int i = 0; i < 50; ++i) {
    const Rigid3d t = RandomRigid(rng);
    const Rigid3d identity = t * t.Inverse();
    EXPECT_LT(identity.translation_mm.norm(), 1e-9);
    EXPECT_LT(RotationDistanceDeg(identity, Rigid3d::Identity()), 1e-6);
    const Rigid3d back = Rigid3d::FromMatrix4(t.ToMatrix4());
    EXPECT_LT(TranslationDistanceMm(back, t), 1e-9);
    EXPECT_LT(RotationDistanceDeg(back, t), 1e-6);
    const Eigen::Vector3d p(1, 2, 3);
    EXPECT_LT(((t.ToMatrix4() * p.homogeneous()).head<3>() - t * p).norm(), 1e-9);
  }
}

TEST(Rigid3d, RodriguesRoundTrip) {
  std::mt19937 rng(11);
  for (int i = 0; i < 50; ++i) {
    const Rigid3d t = RandomRigid(rng);
    const Eigen::Vector3d r = RotationToRodrigues(t.rotation);
    EXPECT_LE(r.norm(), M_PI + 1e-9);
    EXPECT_LT(RotationDistanceDeg(Rigid3d(RodriguesToRotation(r), Eigen::Vector3d::Zero()),
                                  Rigid3d(t.rotation, Eigen::Vector3d::Zero())),
              1e-6);
  }
  const Eigen::Vector3d r =
      RotationToRodrigues(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX())));
  EXPECT_NEAR(r.x(), 0.3, 1e-12);
}

TEST(Rigid3d, RotationDistanceIgnoresQuaternionSign) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()));
  const Eigen::Quaterniond minus_q(-q.w(), -q.x(), -q.y(), -q.z());
  EXPECT_NEAR(
      RotationDistanceDeg(Rigid3d(q, Eigen::Vector3d::Zero()), Rigid3d(minus_q, Eigen::Vector3d::Zero())),
      0.0,
      1e-6);
  EXPECT_NEAR(RotationDistanceDeg(Rigid3d(q, Eigen::Vector3d::Zero()), Rigid3d()), 0.5 * 180 / M_PI, 1e-6);
}

}  // namespace
}  // namespace kinmocap
