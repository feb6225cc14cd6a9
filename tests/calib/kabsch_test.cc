#include "kinmocap/calib/kabsch.h"

#include <algorithm>
#include <gtest/gtest.h>
#include <numeric>
#include <random>
#include <vector>

namespace kinmocap {
namespace {

Rigid3d RandomRigid(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return Rigid3d(q.normalized(), Eigen::Vector3d(n(rng), n(rng), n(rng)) * 2000.0);
}

std::vector<Eigen::Vector3d> RandomPoints(std::mt19937& rng, int count, double spread_mm = 800.0) {
  std::uniform_real_distribution<double> u(-spread_mm, spread_mm);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < count; ++i) points.emplace_back(u(rng), u(rng), u(rng) + 2500.0);
  return points;
}

std::vector<Eigen::Vector3d> Apply(const Rigid3d& t, const std::vector<Eigen::Vector3d>& points) {
  std::vector<Eigen::Vector3d> out;
  for (const Eigen::Vector3d& p : points) out.push_back(t * p);
  return out;
}

double Rms(const Rigid3d& t,
           const std::vector<Eigen::Vector3d>& source,
           const std::vector<Eigen::Vector3d>& target) {
  double sum = 0.0;
  for (std::size_t i = 0; i < source.size(); ++i) sum += (t * source[i] - target[i]).squaredNorm();
  return std::sqrt(sum / static_cast<double>(source.size()));
}

TEST(FitRigidTransform, RecoversRandomRigidTransformExactly) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 50; ++trial) {
    const Rigid3d truth = RandomRigid(rng);
    const std::vector<Eigen::Vector3d> source = RandomPoints(rng, 3 + trial);
    const StatusOr<RigidFit> fit = FitRigidTransform(source, Apply(truth, source));
    ASSERT_TRUE(fit.ok()) << fit.status().ToString();
    EXPECT_LT(TranslationDistanceMm(fit->target_from_source, truth), 1e-6) << "trial " << trial;
    EXPECT_LT((fit->target_from_source.RotationMatrix() - truth.RotationMatrix()).norm(), 1e-9)
        << "trial " << trial;
    EXPECT_LT(fit->rms_mm, 1e-6);
    if (source.size() > 3) {
      EXPECT_FALSE(fit->reflection_fixed);  // 3 points are always coplanar
    }
  }
}

TEST(FitRigidTransform, IgnoresPointOrder) {
  std::mt19937 rng(2);
  std::normal_distribution<double> noise(0.0, 5.0);
  const Rigid3d truth = RandomRigid(rng);
  std::vector<Eigen::Vector3d> source = RandomPoints(rng, 40);
  std::vector<Eigen::Vector3d> target = Apply(truth, source);
  for (Eigen::Vector3d& p : target) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  const StatusOr<RigidFit> fit = FitRigidTransform(source, target);
  ASSERT_TRUE(fit.ok());
  std::vector<int> order(source.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<Eigen::Vector3d> shuffled_source;
  std::vector<Eigen::Vector3d> shuffled_target;
  for (int i : order) {
    shuffled_source.push_back(source[i]);
    shuffled_target.push_back(target[i]);
  }
  const StatusOr<RigidFit> shuffled = FitRigidTransform(shuffled_source, shuffled_target);
  ASSERT_TRUE(shuffled.ok());
  EXPECT_LT(TranslationDistanceMm(fit->target_from_source, shuffled->target_from_source), 1e-6);
  EXPECT_LT((fit->target_from_source.RotationMatrix() - shuffled->target_from_source.RotationMatrix()).norm(),
            1e-9);
  EXPECT_NEAR(fit->rms_mm, shuffled->rms_mm, 1e-9);
  // With noise the fit is close to the truth, and no worse than the truth on its own data.
  EXPECT_LT(TranslationDistanceMm(fit->target_from_source, truth), 20.0);
  EXPECT_LE(fit->rms_mm, Rms(truth, source, target) + 1e-9);
}

TEST(FitRigidTransform, ZeroWeightsIgnoreOutliersAndWeightsActLikeRepeats) {
  std::mt19937 rng(3);
  const Rigid3d truth = RandomRigid(rng);
  std::vector<Eigen::Vector3d> source = RandomPoints(rng, 20);
  std::vector<Eigen::Vector3d> target = Apply(truth, source);
  std::vector<double> weights(source.size(), 1.0);
  for (int i = 0; i < 5; ++i) {
    target[i] += Eigen::Vector3d(300, -200, 500);
    weights[i] = 0.0;
  }
  const StatusOr<RigidFit> fit = FitRigidTransform(source, target, weights);
  ASSERT_TRUE(fit.ok());
  EXPECT_LT(TranslationDistanceMm(fit->target_from_source, truth), 1e-6);
  EXPECT_LT((fit->target_from_source.RotationMatrix() - truth.RotationMatrix()).norm(), 1e-9);

  // Weight 3 on a point equals that point three times.
  std::vector<double> three(source.size(), 1.0);
  three[0] = 3.0;
  std::vector<Eigen::Vector3d> repeated_source = source;
  std::vector<Eigen::Vector3d> repeated_target = target;
  for (int k = 0; k < 2; ++k) {
    repeated_source.push_back(source[0]);
    repeated_target.push_back(target[0]);
  }
  const StatusOr<RigidFit> weighted = FitRigidTransform(source, target, three);
  const StatusOr<RigidFit> repeated = FitRigidTransform(repeated_source, repeated_target);
  ASSERT_TRUE(weighted.ok() && repeated.ok());
  EXPECT_LT(TranslationDistanceMm(weighted->target_from_source, repeated->target_from_source), 1e-6);
  EXPECT_LT(
      (weighted->target_from_source.RotationMatrix() - repeated->target_from_source.RotationMatrix()).norm(),
      1e-9);
  EXPECT_NEAR(weighted->rms_mm, repeated->rms_mm, 1e-9);
}

TEST(FitRigidTransform, CoplanarPointsGiveAProperRotation) {
  // Exactly coplanar points: the third singular value is zero and the raw SVD solution may be a
  // reflection; the fix must still recover the rotation exactly.
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-500.0, 500.0);
  for (int trial = 0; trial < 50; ++trial) {
    const Rigid3d truth = RandomRigid(rng);
    std::vector<Eigen::Vector3d> source;
    for (int i = 0; i < 6; ++i) source.emplace_back(u(rng), u(rng), 1000.0);
    const StatusOr<RigidFit> fit = FitRigidTransform(source, Apply(truth, source));
    ASSERT_TRUE(fit.ok());
    EXPECT_NEAR(fit->target_from_source.RotationMatrix().determinant(), 1.0, 1e-9);
    EXPECT_LT((fit->target_from_source.RotationMatrix() - truth.RotationMatrix()).norm(), 1e-9)
        << "trial " << trial;
    EXPECT_LT(TranslationDistanceMm(fit->target_from_source, truth), 1e-6) << "trial " << trial;
  }
}

TEST(FitRigidTransform, MirroredTargetGivesTheBestProperRotation) {
  // The target is the source mirrored (x -> -x): no rotation fits, the unconstrained SVD answer
  // is a reflection. The fit must be the best proper rotation: no small perturbation improves it.
  std::mt19937 rng(5);
  for (int trial = 0; trial < 10; ++trial) {
    const Rigid3d truth = RandomRigid(rng);
    const std::vector<Eigen::Vector3d> source = RandomPoints(rng, 30);
    std::vector<Eigen::Vector3d> target;
    for (const Eigen::Vector3d& p : source) target.push_back(truth * Eigen::Vector3d(-p.x(), p.y(), p.z()));
    const StatusOr<RigidFit> fit = FitRigidTransform(source, target);
    ASSERT_TRUE(fit.ok());
    EXPECT_TRUE(fit->reflection_fixed);
    EXPECT_GT(fit->rms_mm, 10.0);
    EXPECT_NEAR(fit->rms_mm, Rms(fit->target_from_source, source, target), 1e-6);
    for (int axis = 0; axis < 3; ++axis) {
      for (double angle : {-1e-3, 1e-3}) {
        const Rigid3d rotate(Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d::Unit(axis))),
                             Eigen::Vector3d::Zero());
        // Rotate about the target centroid so the translation stays optimal.
        Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
        for (const Eigen::Vector3d& p : target) centroid += p / static_cast<double>(target.size());
        const Rigid3d about_centroid = Rigid3d(Eigen::Quaterniond::Identity(), centroid) * rotate *
                                       Rigid3d(Eigen::Quaterniond::Identity(), -centroid);
        EXPECT_GE(Rms(about_centroid * fit->target_from_source, source, target), fit->rms_mm - 1e-9);
      }
    }
  }
}

TEST(FitRigidTransform, DegenerateInputIsAnError) {
  std::mt19937 rng(6);
  const Rigid3d truth = RandomRigid(rng);
  const std::vector<Eigen::Vector3d> two = RandomPoints(rng, 2);
  const StatusOr<RigidFit> too_few = FitRigidTransform(two, Apply(truth, two));
  ASSERT_FALSE(too_few.ok());
  EXPECT_EQ(too_few.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_FALSE(FitRigidTransform({}, {}).ok());

  std::vector<Eigen::Vector3d> collinear;
  for (int i = 0; i < 10; ++i) collinear.emplace_back(10.0 * i, 20.0 * i + 5.0, -30.0 * i + 2500.0);
  const StatusOr<RigidFit> line = FitRigidTransform(collinear, Apply(truth, collinear));
  ASSERT_FALSE(line.ok());
  EXPECT_EQ(line.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(line.status().message().find("collinear"), std::string::npos);

  const std::vector<Eigen::Vector3d> same(5, Eigen::Vector3d(1, 2, 3));
  const StatusOr<RigidFit> coincident = FitRigidTransform(same, Apply(truth, same));
  ASSERT_FALSE(coincident.ok());
  EXPECT_NE(coincident.status().message().find("coincident"), std::string::npos);

  // Good source, collinear target.
  const std::vector<Eigen::Vector3d> spread = RandomPoints(rng, 10);
  const StatusOr<RigidFit> bad_target = FitRigidTransform(spread, collinear);
  ASSERT_FALSE(bad_target.ok());
  EXPECT_NE(bad_target.status().message().find("target"), std::string::npos);

  // Only two points carry weight.
  std::vector<double> weights(spread.size(), 0.0);
  weights[0] = weights[1] = 1.0;
  EXPECT_FALSE(FitRigidTransform(spread, Apply(truth, spread), weights).ok());
}

TEST(FitRigidTransform, BadArgumentsThrow) {
  std::mt19937 rng(7);
  const std::vector<Eigen::Vector3d> a = RandomPoints(rng, 5);
  const std::vector<Eigen::Vector3d> b = RandomPoints(rng, 4);
  EXPECT_THROW((void)FitRigidTransform(a, b), std::invalid_argument);
  const std::vector<double> short_weights(3, 1.0);
  EXPECT_THROW((void)FitRigidTransform(a, a, short_weights), std::invalid_argument);
  std::vector<double> negative(5, 1.0);
  negative[2] = -1.0;
  EXPECT_THROW((void)FitRigidTransform(a, a, negative), std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
