#include "kinmocap/calib/depth_offset_refinement.h"

#include "kinmocap/eval/metrics.h"
#include "kinmocap/skeleton/joints.h"

#include <Eigen/Geometry>
#include <cmath>
#include <gtest/gtest.h>
#include <random>
#include <stdexcept>
#include <vector>

namespace kinmocap {
namespace {

// Three devices on a 2.5 m ring around a centre 2.5 m in front of the master, all looking at it; the
// master's depth frame is the reference. A 32-joint point cloud (a body's extent) either walks a 1 m
// circle around the centre or stays at it. Observations follow the refinement's model exactly:
// q = P + b P/|P| (+ a constant per-joint bias, + Gaussian noise).
struct Scene {
  std::vector<Rigid3d> master_from_device;  // [0] identity
  std::vector<double> offset_mm;
};

Scene MakeScene(const std::vector<double>& offsets) {
  Scene scene;
  const Eigen::Vector3d centre(0.0, 0.0, 2500.0);
  for (int d = 0; d < 3; ++d) {
    const double angle = 2.0 * M_PI * d / 3.0;
    // Master at angle 0 = origin; device positions on the ring around the centre (Y down).
    const Eigen::Vector3d position =
        centre + 2500.0 * Eigen::Vector3d(std::sin(angle), 0.0, -std::cos(angle));
    const Eigen::Vector3d z = (centre - position).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d(0.0, 1.0, 0.0).cross(z).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d rotation;
    rotation << x, y, z;
    scene.master_from_device.push_back(d == 0 ? Rigid3d::Identity()
                                              : Rigid3d::FromRotationMatrix(rotation, position));
  }
  scene.offset_mm = offsets;
  return scene;
}

Eigen::Vector3d Observe(const Eigen::Vector3d& p, double offset_mm) { return p + offset_mm * p.normalized(); }

struct Options {
  bool walk = true;
  double noise_mm = 0.0;
  double joint_bias_mm = 0.0;
  int sets = 300;
};

std::vector<DeviceJointPairs> MakePairs(const Scene& scene, const Options& o, const Rigid3d& start_error) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::vector<Eigen::Vector3d> body(kNumJoints);
  for (Eigen::Vector3d& joint : body)
    joint = Eigen::Vector3d(300.0 * uniform(rng), 900.0 * uniform(rng), 150.0 * uniform(rng));
  // Zero-mean per device and joint biases (device frame).
  std::vector<std::vector<Eigen::Vector3d>> bias(3, std::vector<Eigen::Vector3d>(kNumJoints));
  for (auto& device : bias) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (Eigen::Vector3d& b : device) {
      b = o.joint_bias_mm * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
      mean += b / kNumJoints;
    }
    for (Eigen::Vector3d& b : device) b -= mean;
  }
  std::vector<DeviceJointPairs> pairs(2);
  for (int d = 1; d <= 2; ++d) {
    pairs[d - 1].device = d;
    pairs[d - 1].master_depth_from_device_depth = start_error * scene.master_from_device[d];
  }
  const Eigen::Vector3d centre(0.0, 0.0, 2500.0);
  for (int s = 0; s < o.sets; ++s) {
    const double phase = 2.0 * M_PI * s / 100.0;
    const Eigen::Vector3d step =
        o.walk ? Eigen::Vector3d(1000.0 * std::cos(phase), 0.0, 1000.0 * std::sin(phase))
               : Eigen::Vector3d::Zero();
    const Eigen::Vector3d where = centre + step;
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d x = where + body[j];
      auto noise = [&]() -> Eigen::Vector3d {
        const Eigen::Vector3d n(normal(rng), normal(rng), normal(rng));
        return o.noise_mm * n;
      };
      const Eigen::Vector3d q0 = Observe(x, scene.offset_mm[0]) + bias[0][j] + noise();
      for (int d = 1; d <= 2; ++d) {
        const Eigen::Vector3d p = scene.master_from_device[d].Inverse() * x;
        DeviceJointPairs& pair = pairs[d - 1];
        pair.device_points.push_back(Observe(p, scene.offset_mm[d]) + bias[d][j] + noise());
        pair.master_points.push_back(q0);
        pair.keys.push_back(static_cast<std::int64_t>(s) * kNumJoints + j);
        pair.mirrored.push_back(false);
      }
    }
  }
  return pairs;
}

const Rigid3d kStartError(Eigen::Quaterniond(Eigen::AngleAxisd(0.01,
                                                               Eigen::Vector3d(0.3, 1.0, 0.2).normalized())),
                          Eigen::Vector3d(15.0, -10.0, 20.0));

// The data's estimate alone, behind the separability gate (no prior on the offsets, unweighted joints).
DepthOffsetOptions DataOnly() {
  DepthOffsetOptions options;
  options.offset_prior_sigma_mm = 0.0;
  options.weight_joints_by_expected_error = false;
  return options;
}

TEST(DepthOffsetRefinement, RecoversOffsetsAndTransformsFromAWalkWithoutNoise) {
  const Scene scene = MakeScene({-10.0, -5.0, -25.0});
  const DepthOffsetResult r =
      RefineWithDepthOffsets(MakePairs(scene, Options{}, kStartError), DepthOffsetOptions{});
  ASSERT_TRUE(r.solved) << r.report;
  EXPECT_TRUE(r.well_conditioned) << r.report;
  for (int d = 0; d < 3; ++d) EXPECT_NEAR(r.offset_mm[d], scene.offset_mm[d], 0.05) << d;
  for (int d = 1; d < 3; ++d) {
    const ExtrinsicError e =
        ComputeExtrinsicError(r.master_depth_from_device_depth[d], scene.master_from_device[d]);
    EXPECT_LT(e.translation_mm, 0.05) << d;
    EXPECT_LT(e.rotation_deg, 0.001) << d;
    EXPECT_LT(r.residual_rms_mm[d], 0.05) << d;
  }
}

TEST(DepthOffsetRefinement, PerJointBiasesAndNoiseDoNotLeakIntoTheOffsets) {
  const Scene scene = MakeScene({-10.0, -5.0, -25.0});
  Options options;
  options.noise_mm = 10.0;
  options.joint_bias_mm = 6.0;
  const DepthOffsetResult r = RefineWithDepthOffsets(MakePairs(scene, options, kStartError), DataOnly());
  ASSERT_TRUE(r.solved) << r.report;
  EXPECT_TRUE(r.well_conditioned) << r.report;
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(r.offset_mm[d], scene.offset_mm[d], 1.5) << d;
    EXPECT_GT(r.offset_sigma_mm[d], 0.0) << d;
    EXPECT_LT(r.offset_sigma_mm[d], DepthOffsetOptions{}.max_offset_sigma_mm) << d;
  }
  for (int d = 1; d < 3; ++d) {
    const ExtrinsicError e =
        ComputeExtrinsicError(r.master_depth_from_device_depth[d], scene.master_from_device[d]);
    EXPECT_LT(e.translation_mm, 3.0) << d;
  }
  // Without the per-joint bias terms the biases leak: the offsets are worse.
  DepthOffsetOptions no_biases = DataOnly();
  no_biases.per_joint_bias_prior_mm = 0.0;
  const DepthOffsetResult plain = RefineWithDepthOffsets(MakePairs(scene, options, kStartError), no_biases);
  double worst = 0.0, worst_plain = 0.0;
  for (int d = 0; d < 3; ++d) {
    worst = std::max(worst, std::abs(r.offset_mm[d] - scene.offset_mm[d]));
    worst_plain = std::max(worst_plain, std::abs(plain.offset_mm[d] - scene.offset_mm[d]));
  }
  EXPECT_LT(worst, worst_plain);
}

TEST(DepthOffsetRefinement, APersonStayingAtTheCentreIsNotWellConditioned) {
  const Scene scene = MakeScene({-10.0, -5.0, -25.0});
  Options options;
  options.walk = false;
  options.noise_mm = 10.0;
  options.joint_bias_mm = 6.0;
  const DepthOffsetResult r = RefineWithDepthOffsets(MakePairs(scene, options, kStartError), DataOnly());
  EXPECT_FALSE(r.well_conditioned);
  EXPECT_NE(r.report.find("not separable"), std::string::npos) << r.report;
  EXPECT_GT(*std::max_element(r.offset_sigma_mm.begin(), r.offset_sigma_mm.end()),
            DepthOffsetOptions{}.max_offset_sigma_mm);
}

// With the prior (the default): a walk observes the offsets, and the posterior is the data's estimate
// (the prior's 15 mm against the data's ~4 mm moves it by about a millimetre). The joints here
// have equal, independent errors, for which the evidence's weighting by the tracker's expected per-joint
// error is not made: the offsets' bound is looser than the data-only test's.
TEST(DepthOffsetRefinement, TheWalksPosteriorFollowsTheData) {
  const Scene scene = MakeScene({-10.0, -5.0, -25.0});
  Options options;
  options.noise_mm = 10.0;
  options.joint_bias_mm = 6.0;
  const DepthOffsetResult r =
      RefineWithDepthOffsets(MakePairs(scene, options, kStartError), DepthOffsetOptions{});
  ASSERT_TRUE(r.solved) << r.report;
  EXPECT_TRUE(r.prior_used);
  EXPECT_TRUE(r.offsets_observed) << r.report;
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(r.offset_mm[d], scene.offset_mm[d], 2.0) << d;
    // ~1 mm from the noise, ~3.5 from the persistent errors (persistent_error_fraction).
    EXPECT_LT(r.offset_data_sigma_mm[d], 5.0) << d;
    EXPECT_LE(r.offset_sigma_mm[d], r.offset_data_sigma_mm[d] + 1e-9) << d;  // the prior adds information
    // The prior moves it by σ_d² / (σ_d² + σ_p²) of the way to its mean, ≈ 6 % here (measured 0.6-0.85 mm).
    EXPECT_NEAR(r.offset_mm[d], r.offset_data_mm[d], 1.5) << d;
  }
  for (int d = 1; d < 3; ++d) {
    const ExtrinsicError e =
        ComputeExtrinsicError(r.master_depth_from_device_depth[d], scene.master_from_device[d]);
    EXPECT_LT(e.translation_mm, 8.0) << d;
  }
}

// A person staying at the centre: with per-joint biases as wide as the tracker's, nothing in the data
// separates an offset from a constant bias of every joint, the data's 1-sigma exceeds the prior's, and
// the posterior stays at the prior mean with the prior's 1-sigma.
TEST(DepthOffsetRefinement, AStaticTakeIsHeldAtThePrior) {
  const Scene scene = MakeScene({-10.0, -5.0, -25.0});
  Options options;
  options.walk = false;
  options.noise_mm = 10.0;
  options.joint_bias_mm = 6.0;
  const DepthOffsetOptions defaults;
  const DepthOffsetResult r = RefineWithDepthOffsets(MakePairs(scene, options, kStartError), defaults);
  ASSERT_TRUE(r.solved) << r.report;
  EXPECT_TRUE(r.prior_used);
  EXPECT_FALSE(r.offsets_observed);
  EXPECT_NE(r.report.find("not observable"), std::string::npos) << r.report;
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(r.offset_mm[d], defaults.offset_prior_mean_mm, 0.5) << d;
    EXPECT_NEAR(r.offset_sigma_mm[d], defaults.offset_prior_sigma_mm, 0.3) << d;
    EXPECT_GT(r.offset_data_sigma_mm[d], defaults.offset_prior_sigma_mm) << d;
  }
}

TEST(DepthOffsetRefinement, RemoveDepthOffsetInvertsTheModel) {
  const Eigen::Vector3d p(300.0, -200.0, 2400.0);
  EXPECT_LT((RemoveDepthOffset(Observe(p, -17.0), -17.0) - p).norm(), 1e-9);
  EXPECT_EQ(RemoveDepthOffset(Eigen::Vector3d::Zero(), 5.0), Eigen::Vector3d::Zero());
}

TEST(DepthOffsetRefinement, RejectsInconsistentInput) {
  const Scene scene = MakeScene({0.0, 0.0, 0.0});
  std::vector<DeviceJointPairs> pairs = MakePairs(scene, Options{}, Rigid3d::Identity());
  std::vector<DeviceJointPairs> bad = pairs;
  bad[0].device = 0;
  EXPECT_THROW(RefineWithDepthOffsets(bad, DepthOffsetOptions{}), std::invalid_argument);
  bad = pairs;
  bad[1].device = 1;
  EXPECT_THROW(RefineWithDepthOffsets(bad, DepthOffsetOptions{}), std::invalid_argument);
  bad = pairs;
  bad[0].keys.pop_back();
  EXPECT_THROW(RefineWithDepthOffsets(bad, DepthOffsetOptions{}), std::invalid_argument);
  bad = pairs;
  bad[1].master_points[0].x() += 1.0;  // the same key with another master point
  EXPECT_THROW(RefineWithDepthOffsets(bad, DepthOffsetOptions{}), std::invalid_argument);
  bad = pairs;
  bad[0].keys[0] = -1;
  EXPECT_THROW(RefineWithDepthOffsets(bad, DepthOffsetOptions{}), std::invalid_argument);
  DepthOffsetOptions options;
  options.max_sets = 3;
  EXPECT_THROW(RefineWithDepthOffsets(pairs, options), std::invalid_argument);
  options = DepthOffsetOptions{};
  options.offset_prior_sigma_mm = -1.0;
  EXPECT_THROW(RefineWithDepthOffsets(pairs, options), std::invalid_argument);
  options = DepthOffsetOptions{};
  options.map_bias_prior_mm = 0.0;
  EXPECT_THROW(RefineWithDepthOffsets(pairs, options), std::invalid_argument);
  EXPECT_FALSE(RefineWithDepthOffsets({}, DepthOffsetOptions{}).solved);
}

}  // namespace
}  // namespace kinmocap
