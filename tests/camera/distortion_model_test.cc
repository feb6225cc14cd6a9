// The one distortion model of camera/projection.h: the template DistortNormalized is what Distort
// evaluates, bit for bit, in the operation order the committed output digests were made with, and it
// differentiates correctly when instantiated with a dual-number scalar (as ceres::Jet does in the
// board calibration).
#include "kinmocap/camera/calibration.h"
#include "kinmocap/camera/projection.h"

#include "real_calibration.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <gtest/gtest.h>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

const FactoryCalibration& Real() { return test_data::RealFactoryCalibration(); }

// Both cameras of the real unit under both projectable models, with tangential terms and a centre
// of distortion large enough to matter.
std::vector<CameraIntrinsics> TestIntrinsics() {
  std::vector<CameraIntrinsics> cameras;
  for (const CameraIntrinsics& real : {Real().DepthIntrinsics(DepthMode::kNfovUnbinned),
                                       Real().DepthIntrinsics(DepthMode::kWfovUnbinned),
                                       Real().ColorIntrinsics(ColorResolution::k720p)}) {
    for (const DistortionModel model : {DistortionModel::kBrownConrady, DistortionModel::kRational6KT}) {
      CameraIntrinsics k = real;
      k.model = model;
      k.p1 *= 50.0;
      k.p2 *= 50.0;
      k.codx = 0.01;
      k.cody = -0.02;
      cameras.push_back(k);
    }
  }
  return cameras;
}

// A grid of normalized points over [-1.6, 1.6]^2 (some beyond the metric radius).
std::vector<Eigen::Vector2d> NormalizedGrid() {
  std::vector<Eigen::Vector2d> grid;
  for (int i = -40; i <= 40; ++i) {
    for (int j = -40; j <= 40; ++j) grid.emplace_back(0.04 * i + 0.0013, 0.04 * j - 0.0007);
  }
  return grid;
}

// The distortion exactly as camera/projection.cc computed it before the model became a template
// (the operation order of the committed output digests).
std::optional<Eigen::Vector2d> ReferenceDistort(const CameraIntrinsics& intrinsics,
                                                const Eigen::Vector2d& normalized) {
  const double x = normalized.x() - intrinsics.codx;
  const double y = normalized.y() - intrinsics.cody;
  const double x2 = x * x;
  const double y2 = y * y;
  const double xy = x * y;
  const double rs = x2 + y2;
  if (!(rs <= intrinsics.metric_radius * intrinsics.metric_radius)) return std::nullopt;
  const double rss = rs * rs;
  const double rsc = rss * rs;
  const auto& k = intrinsics.k;
  const double a = 1.0 + k[0] * rs + k[1] * rss + k[2] * rsc;
  const double b = 1.0 + k[3] * rs + k[4] * rss + k[5] * rsc;
  if (b == 0.0) return std::nullopt;
  const double d = a / b;
  const double t = intrinsics.model == DistortionModel::kRational6KT ? 1.0 : 2.0;
  const double p1 = intrinsics.p1;
  const double p2 = intrinsics.p2;
  return Eigen::Vector2d(x * d + (rs + 2.0 * x2) * p2 + t * xy * p1 + intrinsics.codx,
                         y * d + (rs + 2.0 * y2) * p1 + t * xy * p2 + intrinsics.cody);
}

// The bits of a double, so that equal means bit-identical (it tells -0 from +0).
std::uint64_t Bits(double value) { return std::bit_cast<std::uint64_t>(value); }

TEST(DistortNormalized, EqualsDistortBitForBitOnAGrid) {
  int valid = 0, invalid = 0;
  for (const CameraIntrinsics& k : TestIntrinsics()) {
    for (const Eigen::Vector2d& x : NormalizedGrid()) {
      double xd = 0.0, yd = 0.0;
      const bool ok = DistortNormalized(k, x.x(), x.y(), &xd, &yd);
      const std::optional<Eigen::Vector2d> distorted = Distort(k, x);
      ASSERT_EQ(ok, distorted.has_value()) << x.transpose();
      if (!ok) {
        ++invalid;
        continue;
      }
      ++valid;
      EXPECT_EQ(Bits(xd), Bits(distorted->x())) << x.transpose();
      EXPECT_EQ(Bits(yd), Bits(distorted->y())) << x.transpose();
    }
  }
  // The grid covers both valid points and points beyond the metric radius.
  EXPECT_GT(valid, 1000);
  EXPECT_GT(invalid, 100);
}

TEST(DistortNormalized, KeepsTheOperationOrderOfTheDigests) {
  for (const CameraIntrinsics& k : TestIntrinsics()) {
    for (const Eigen::Vector2d& x : NormalizedGrid()) {
      const std::optional<Eigen::Vector2d> reference = ReferenceDistort(k, x);
      const std::optional<Eigen::Vector2d> distorted = Distort(k, x);
      ASSERT_EQ(reference.has_value(), distorted.has_value()) << x.transpose();
      if (!reference) continue;
      EXPECT_EQ(Bits(reference->x()), Bits(distorted->x())) << x.transpose();
      EXPECT_EQ(Bits(reference->y()), Bits(distorted->y())) << x.transpose();
    }
  }
}

TEST(DistortNormalized, InvalidBeyondTheMetricRadiusAndForNaN) {
  const CameraIntrinsics k = Real().ColorIntrinsics(ColorResolution::k720p);
  double xd = 7.0, yd = 7.0;
  EXPECT_FALSE(DistortNormalized(k, k.metric_radius + 0.01, 0.0, &xd, &yd));
  EXPECT_FALSE(DistortNormalized(k, std::nan(""), 0.0, &xd, &yd));
  EXPECT_EQ(xd, 7.0);  // untouched
  EXPECT_EQ(yd, 7.0);
}

// Forward-mode dual number a + b·ε with two derivative components: the operations the model uses.
struct Dual {
  double a = 0.0;
  Eigen::Vector2d v = Eigen::Vector2d::Zero();

  Dual() = default;
  explicit Dual(double value) : a(value) {}
  Dual(double value, const Eigen::Vector2d& derivative) : a(value), v(derivative) {}
};
Dual operator+(const Dual& f, const Dual& g) { return Dual(f.a + g.a, f.v + g.v); }
Dual operator-(const Dual& f, const Dual& g) { return Dual(f.a - g.a, f.v - g.v); }
Dual operator*(const Dual& f, const Dual& g) { return Dual(f.a * g.a, f.a * g.v + f.v * g.a); }
Dual operator/(const Dual& f, const Dual& g) {
  return Dual(f.a / g.a, (f.v * g.a - f.a * g.v) / (g.a * g.a));
}
bool operator<=(const Dual& f, const Dual& g) { return f.a <= g.a; }
bool operator==(const Dual& f, const Dual& g) { return f.a == g.a; }

TEST(DistortNormalized, DifferentiatesLikeTheAnalyticJacobian) {
  for (const CameraIntrinsics& k : TestIntrinsics()) {
    for (const Eigen::Vector2d& x : NormalizedGrid()) {
      Eigen::Matrix2d jacobian;
      const std::optional<Eigen::Vector2d> distorted = DistortWithJacobian(k, x, &jacobian);
      Dual xd, yd;
      const bool ok = DistortNormalized(
          k, Dual(x.x(), Eigen::Vector2d(1, 0)), Dual(x.y(), Eigen::Vector2d(0, 1)), &xd, &yd);
      ASSERT_EQ(ok, distorted.has_value()) << x.transpose();
      if (!ok) continue;
      EXPECT_EQ(Bits(xd.a), Bits(distorted->x())) << x.transpose();
      EXPECT_EQ(Bits(yd.a), Bits(distorted->y())) << x.transpose();
      Eigen::Matrix2d automatic;
      automatic.row(0) = xd.v.transpose();
      automatic.row(1) = yd.v.transpose();
      EXPECT_LT((automatic - jacobian).norm(), 1e-9 * (1.0 + jacobian.norm())) << x.transpose();
    }
  }
}

}  // namespace
}  // namespace kinmocap
