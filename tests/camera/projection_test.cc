#include "kinmocap/camera/projection.h"

#include "kinmocap/camera/calibration.h"

#include "real_calibration.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <gtest/gtest.h>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

constexpr unsigned kSeed = 20240611;

const FactoryCalibration& Real() { return test_data::RealFactoryCalibration(); }

struct NamedIntrinsics {
  std::string name;
  CameraIntrinsics intrinsics;
};

// Both cameras of the real unit, in the modes kinmocap uses plus the widest ones.
std::vector<NamedIntrinsics> RealCameras() {
  return {{"depth NFOV_UNBINNED", Real().DepthIntrinsics(DepthMode::kNfovUnbinned)},
          {"depth WFOV_UNBINNED", Real().DepthIntrinsics(DepthMode::kWfovUnbinned)},
          {"depth WFOV_2X2BINNED", Real().DepthIntrinsics(DepthMode::kWfov2x2Binned)},
          {"colour 720P", Real().ColorIntrinsics(ColorResolution::k720p)},
          {"colour 3072P", Real().ColorIntrinsics(ColorResolution::k3072p)}};
}

// Random 3-D points (mm) whose projection is valid and inside the image.
std::vector<Eigen::Vector3d> RandomPointsInView(const CameraIntrinsics& intrinsics,
                                                int count,
                                                std::mt19937& rng) {
  std::uniform_real_distribution<double> normalized(-2.0, 2.0);
  std::uniform_real_distribution<double> depth_mm(250.0, 5000.0);
  std::vector<Eigen::Vector3d> points;
  while (static_cast<int>(points.size()) < count) {
    const double z = depth_mm(rng);
    const Eigen::Vector3d point(normalized(rng) * z, normalized(rng) * z, z);
    const std::optional<Eigen::Vector2d> pixel = Project(intrinsics, point);
    if (pixel && IsInImage(intrinsics, *pixel)) points.push_back(point);
  }
  return points;
}

TEST(Project, AgreesWithOpenCvRationalModel) {
  std::mt19937 rng(kSeed);
  for (const NamedIntrinsics& camera : RealCameras()) {
    SCOPED_TRACE(camera.name + ", seed " + std::to_string(kSeed));
    const CameraIntrinsics& k = camera.intrinsics;
    const std::vector<Eigen::Vector3d> points = RandomPointsInView(k, 2000, rng);

    std::vector<cv::Point3d> object_points;
    for (const Eigen::Vector3d& p : points) object_points.emplace_back(p.x(), p.y(), p.z());
    const cv::Matx33d camera_matrix(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
    const std::array<double, 8> coefficients = k.OpenCvDistortion();
    const std::vector<double> distortion(coefficients.begin(), coefficients.end());
    std::vector<cv::Point2d> image_points;
    cv::projectPoints(
        object_points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), camera_matrix, distortion, image_points);

    double max_error_px = 0.0;
    Eigen::Vector2d min_pixel = Eigen::Vector2d::Constant(std::numeric_limits<double>::max());
    Eigen::Vector2d max_pixel = -min_pixel;
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector2d pixel = *Project(k, points[i]);
      max_error_px =
          std::max(max_error_px, (pixel - Eigen::Vector2d(image_points[i].x, image_points[i].y)).norm());
      min_pixel = min_pixel.cwiseMin(pixel);
      max_pixel = max_pixel.cwiseMax(pixel);
    }
    EXPECT_LT(max_error_px, 1e-3);
    // The sample covers the image, so the distortion far from the centre is compared too.
    EXPECT_GT(max_pixel.x() - min_pixel.x(), 0.9 * k.width);
    EXPECT_GT(max_pixel.y() - min_pixel.y(), 0.9 * k.height);
  }
}

// k4a extrinsics follow OpenCV's rvec/tvec convention: a depth-frame joint drawn on the colour image.
TEST(Project, DepthPointOnColorImageAgreesWithOpenCv) {
  const CameraIntrinsics color = Real().ColorIntrinsics(ColorResolution::k720p);
  const Rigid3d& color_from_depth = Real().color_from_depth;
  cv::Matx33d rotation;
  const Eigen::Matrix3d r = color_from_depth.RotationMatrix();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rotation(i, j) = r(i, j);
  }
  cv::Vec3d rvec;
  cv::Rodrigues(rotation, rvec);
  const cv::Vec3d tvec(color_from_depth.translation_mm.x(),
                       color_from_depth.translation_mm.y(),
                       color_from_depth.translation_mm.z());
  const cv::Matx33d camera_matrix(color.fx, 0, color.cx, 0, color.fy, color.cy, 0, 0, 1);
  const std::array<double, 8> coefficients = color.OpenCvDistortion();
  const std::vector<double> distortion(coefficients.begin(), coefficients.end());

  const std::vector<Eigen::Vector3d> joints_in_depth = {{0, 0, 2000}, {-400, -700, 2500}, {350, 600, 1800}};
  std::vector<cv::Point3d> object_points;
  for (const Eigen::Vector3d& p : joints_in_depth) object_points.emplace_back(p.x(), p.y(), p.z());
  std::vector<cv::Point2d> image_points;
  cv::projectPoints(object_points, rvec, tvec, camera_matrix, distortion, image_points);
  for (size_t i = 0; i < joints_in_depth.size(); ++i) {
    const std::optional<Eigen::Vector2d> pixel = Project(color, color_from_depth * joints_in_depth[i]);
    ASSERT_TRUE(pixel.has_value());
    EXPECT_LT((*pixel - Eigen::Vector2d(image_points[i].x, image_points[i].y)).norm(), 1e-3);
    // Ignoring the extrinsic (pitfall P4) is visibly wrong: tens of pixels at 2 m.
    const Eigen::Vector2d wrong = *Project(color, joints_in_depth[i]);
    EXPECT_GT((*pixel - wrong).norm(), 10.0);
  }
}

TEST(Unproject, InvertsProject) {
  std::mt19937 rng(kSeed + 1);
  for (const NamedIntrinsics& camera : RealCameras()) {
    SCOPED_TRACE(camera.name + ", seed " + std::to_string(kSeed + 1));
    const CameraIntrinsics& k = camera.intrinsics;
    double max_error_mm = 0.0;
    for (const Eigen::Vector3d& point : RandomPointsInView(k, 2000, rng)) {
      const Eigen::Vector2d pixel = *Project(k, point);
      const std::optional<Eigen::Vector3d> back = Unproject(k, pixel, point.z());
      ASSERT_TRUE(back.has_value()) << "pixel " << pixel.transpose();
      max_error_mm = std::max(max_error_mm, (*back - point).norm());
    }
    EXPECT_LT(max_error_mm, 1e-3);
  }
}

TEST(Unproject, ProjectInvertsUnprojectOnAPixelGrid) {
  for (const NamedIntrinsics& camera : RealCameras()) {
    SCOPED_TRACE(camera.name);
    const CameraIntrinsics& k = camera.intrinsics;
    int valid = 0, total = 0;
    for (double v = -0.5; v < k.height - 0.5; v += k.height / 23.0) {
      for (double u = -0.5; u < k.width - 0.5; u += k.width / 31.0) {
        ++total;
        const std::optional<Eigen::Vector3d> point = Unproject(k, Eigen::Vector2d(u, v), 1500.0);
        if (!point) continue;
        ++valid;
        EXPECT_DOUBLE_EQ(point->z(), 1500.0);
        const std::optional<Eigen::Vector2d> pixel = Project(k, *point);
        ASSERT_TRUE(pixel.has_value());
        EXPECT_LT((*pixel - Eigen::Vector2d(u, v)).norm(), 1e-6);
      }
    }
    // Only the WFOV image is wider than the lens' valid radius (a circle in a square: ~pi/4 valid).
    if (camera.name.find("WFOV") == std::string::npos) {
      EXPECT_EQ(valid, total);
    } else {
      EXPECT_GT(valid, total * 7 / 10);
      EXPECT_LT(valid, total * 9 / 10);
    }
  }
}

TEST(Undistort, InvertsDistort) {
  std::mt19937 rng(kSeed + 2);
  std::uniform_real_distribution<double> coordinate(-1.2, 1.2);
  for (const NamedIntrinsics& camera : RealCameras()) {
    SCOPED_TRACE(camera.name);
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector2d normalized(coordinate(rng), coordinate(rng));
      const std::optional<Eigen::Vector2d> distorted = Distort(camera.intrinsics, normalized);
      ASSERT_TRUE(distorted.has_value());
      const std::optional<Eigen::Vector2d> back = Undistort(camera.intrinsics, *distorted);
      ASSERT_TRUE(back.has_value()) << normalized.transpose();
      EXPECT_LT((*back - normalized).norm(), 1e-9);
    }
  }
}

TEST(Project, BehindTheCameraOrBeyondTheMetricRadiusIsInvalid) {
  const CameraIntrinsics depth = Real().DepthIntrinsics(DepthMode::kWfovUnbinned);  // radius 1.74
  const CameraIntrinsics color = Real().ColorIntrinsics(ColorResolution::k720p);    // radius 1.7
  EXPECT_FALSE(Project(depth, Eigen::Vector3d(0, 0, 0)).has_value());
  EXPECT_FALSE(Project(depth, Eigen::Vector3d(10, 20, -1000)).has_value());
  EXPECT_FALSE(Project(depth, Eigen::Vector3d(10, 20, std::nan(""))).has_value());
  EXPECT_TRUE(Project(depth, Eigen::Vector3d(0, 0, 1e-3)).has_value());
  // Normalized radius just inside / outside the limit, in several directions.
  for (const double angle : {0.0, 0.7, 2.0, 4.0}) {
    const Eigen::Vector2d direction(std::cos(angle), std::sin(angle));
    const auto at_radius = [&](double radius) {
      return Eigen::Vector3d(direction.x() * radius * 1000.0, direction.y() * radius * 1000.0, 1000.0);
    };
    EXPECT_TRUE(Project(depth, at_radius(1.73)).has_value());
    EXPECT_FALSE(Project(depth, at_radius(1.75)).has_value());
    EXPECT_TRUE(Project(color, at_radius(1.69)).has_value());
    EXPECT_FALSE(Project(color, at_radius(1.71)).has_value());
    EXPECT_FALSE(Distort(color, direction * 1.71).has_value());
  }
  // Unproject: no depth, or a pixel outside the lens (WFOV image corner) gives nothing.
  EXPECT_FALSE(Unproject(depth, Eigen::Vector2d(512, 512), 0.0).has_value());
  EXPECT_FALSE(Unproject(depth, Eigen::Vector2d(512, 512), -100.0).has_value());
  EXPECT_TRUE(Unproject(depth, Eigen::Vector2d(512, 512), 100.0).has_value());
  EXPECT_FALSE(Unproject(depth, Eigen::Vector2d(-0.5, -0.5), 1000.0).has_value());
  // A distorted point farther out than the edge of the valid radius has no preimage.
  const Eigen::Vector2d edge = *Distort(depth, Eigen::Vector2d(1.739, 0.0));
  EXPECT_TRUE(Undistort(depth, edge * 0.999).has_value());
  EXPECT_FALSE(Undistort(depth, edge * 1.01).has_value());
}

TEST(IsInImage, UsesThePixelCentreConvention) {
  const CameraIntrinsics k = Real().DepthIntrinsics(DepthMode::kNfovUnbinned);  // 640 x 576
  EXPECT_TRUE(IsInImage(k, Eigen::Vector2d(-0.5, -0.5)));
  EXPECT_TRUE(IsInImage(k, Eigen::Vector2d(639.49, 575.49)));
  EXPECT_FALSE(IsInImage(k, Eigen::Vector2d(-0.51, 100)));
  EXPECT_FALSE(IsInImage(k, Eigen::Vector2d(100, -0.51)));
  EXPECT_FALSE(IsInImage(k, Eigen::Vector2d(639.5, 100)));
  EXPECT_FALSE(IsInImage(k, Eigen::Vector2d(100, 575.5)));
}

TEST(DistortWithJacobian, MatchesFiniteDifferences) {
  std::mt19937 rng(kSeed + 3);
  std::uniform_real_distribution<double> coordinate(-1.1, 1.1);
  for (const DistortionModel model : {DistortionModel::kBrownConrady, DistortionModel::kRational6KT}) {
    for (const NamedIntrinsics& camera : RealCameras()) {
      CameraIntrinsics k = camera.intrinsics;
      k.model = model;
      k.p1 *= 50.0;  // make the tangential terms matter
      k.p2 *= 50.0;
      k.codx = 0.01;
      k.cody = -0.02;
      for (int i = 0; i < 100; ++i) {
        const Eigen::Vector2d x(coordinate(rng), coordinate(rng));
        Eigen::Matrix2d jacobian;
        ASSERT_TRUE(DistortWithJacobian(k, x, &jacobian).has_value());
        constexpr double kStep = 1e-6;
        Eigen::Matrix2d numeric;
        for (int j = 0; j < 2; ++j) {
          const Eigen::Vector2d step = Eigen::Vector2d::Unit(j) * kStep;
          numeric.col(j) = (*Distort(k, x + step) - *Distort(k, x - step)) / (2.0 * kStep);
        }
        EXPECT_LT((jacobian - numeric).norm(), 1e-6) << camera.name << " at " << x.transpose();
      }
    }
  }
}

TEST(Distort, Rational6KTDropsTheFactorTwoOnTheCrossTerms) {
  CameraIntrinsics brown_conrady = Real().ColorIntrinsics(ColorResolution::k720p);
  brown_conrady.p1 = 0.01;
  brown_conrady.p2 = -0.02;
  CameraIntrinsics rational_6kt = brown_conrady;
  rational_6kt.model = DistortionModel::kRational6KT;
  for (const Eigen::Vector2d& x :
       {Eigen::Vector2d(0.3, -0.4), Eigen::Vector2d(-0.7, -0.2), Eigen::Vector2d(0.5, 0.0)}) {
    const Eigen::Vector2d difference = *Distort(brown_conrady, x) - *Distort(rational_6kt, x);
    const double xy = x.x() * x.y();
    EXPECT_NEAR(difference.x(), xy * brown_conrady.p1, 1e-15);
    EXPECT_NEAR(difference.y(), xy * brown_conrady.p2, 1e-15);
  }
  // And Unproject inverts the 6KT model as well.
  const Eigen::Vector3d point(300, -200, 1000);
  const Eigen::Vector2d pixel = *Project(rational_6kt, point);
  EXPECT_LT((*Unproject(rational_6kt, pixel, 1000) - point).norm(), 1e-6);
}

TEST(Distort, CentreOfDistortion) {
  CameraIntrinsics k = Real().DepthIntrinsics(DepthMode::kNfovUnbinned);
  k.codx = 0.02;
  k.cody = -0.01;
  // The centre of distortion is a fixed point: the model distorts around it.
  const Eigen::Vector2d centre(k.codx, k.cody);
  EXPECT_LT((*Distort(k, centre) - centre).norm(), 1e-15);
  std::mt19937 rng(kSeed + 4);
  for (const Eigen::Vector3d& point : RandomPointsInView(k, 200, rng)) {
    EXPECT_LT((*Unproject(k, *Project(k, point), point.z()) - point).norm(), 1e-6);
  }
  // Without distortion coefficients the centre is irrelevant.
  CameraIntrinsics pinhole = k.WithoutDistortion();
  pinhole.codx = 0.3;
  EXPECT_LT((*Distort(pinhole, Eigen::Vector2d(0.4, -0.1)) - Eigen::Vector2d(0.4, -0.1)).norm(), 1e-15);
}

TEST(Project, WithoutDistortionIsThePinholeModel) {
  const CameraIntrinsics k = Real().ColorIntrinsics(ColorResolution::k720p).WithoutDistortion();
  const Eigen::Vector3d point(900, -600, 1500);
  const Eigen::Vector2d pixel = *Project(k, point);
  EXPECT_NEAR(pixel.x(), k.fx * 900 / 1500 + k.cx, 1e-9);
  EXPECT_NEAR(pixel.y(), k.fy * -600 / 1500 + k.cy, 1e-9);
  // The real lens moves that point by pixels.
  EXPECT_GT((*Project(Real().ColorIntrinsics(ColorResolution::k720p), point) - pixel).norm(), 1.0);
}

TEST(Project, RejectsUnsupportedModelsAndFocalLengths) {
  CameraIntrinsics k = Real().DepthIntrinsics(DepthMode::kNfovUnbinned);
  k.model = DistortionModel::kTheta;
  EXPECT_THROW(Project(k, Eigen::Vector3d(0, 0, 1000)), std::invalid_argument);
  EXPECT_THROW(Undistort(k, Eigen::Vector2d(0, 0)), std::invalid_argument);
  k.model = DistortionModel::kPolynomial3K;
  EXPECT_THROW(Distort(k, Eigen::Vector2d(0, 0)), std::invalid_argument);
  k.model = DistortionModel::kBrownConrady;
  k.fx = 0.0;
  EXPECT_THROW(Project(k, Eigen::Vector3d(0, 0, 1000)), std::invalid_argument);
  EXPECT_THROW(Unproject(k, Eigen::Vector2d(0, 0), 1000), std::invalid_argument);
}

// Angle between the rays through two pixels.
double RayAngleDeg(const CameraIntrinsics& k, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector3d ray_a = Unproject(k, a, 1.0)->normalized();
  const Eigen::Vector3d ray_b = Unproject(k, b, 1.0)->normalized();
  return std::acos(std::clamp(ray_a.dot(ray_b), -1.0, 1.0)) * 180.0 / M_PI;
}

// The real lens reproduces the nominal fields of view of docs/azure-kinect.md §1.1 (within a few degrees:
// the nominal numbers are rounded and the NFOV image is a tilted hexagon, not a rectangle).
TEST(Unproject, RealDepthLensMatchesTheNominalFieldOfView) {
  const CameraIntrinsics nfov = Real().DepthIntrinsics(DepthMode::kNfovUnbinned);
  const double horizontal = RayAngleDeg(nfov, {-0.5, nfov.cy}, {nfov.width - 0.5, nfov.cy});
  const double vertical = RayAngleDeg(nfov, {nfov.cx, -0.5}, {nfov.cx, nfov.height - 0.5});
  RecordProperty("nfov_horizontal_deg", std::to_string(horizontal));
  RecordProperty("nfov_vertical_deg", std::to_string(vertical));
  EXPECT_NEAR(horizontal, DepthModeFov(DepthMode::kNfovUnbinned).horizontal_deg, 3.0);
  EXPECT_NEAR(vertical, DepthModeFov(DepthMode::kNfovUnbinned).vertical_deg, 3.0);
  // WFOV: the widest valid rays through the centre row span about 120 degrees.
  const CameraIntrinsics wfov = Real().DepthIntrinsics(DepthMode::kWfovUnbinned);
  double left = wfov.cx, right = wfov.cx;
  while (Unproject(wfov, Eigen::Vector2d(left - 1.0, wfov.cy), 1.0)) left -= 1.0;
  while (Unproject(wfov, Eigen::Vector2d(right + 1.0, wfov.cy), 1.0)) right += 1.0;
  EXPECT_NEAR(RayAngleDeg(wfov, {left, wfov.cy}, {right, wfov.cy}),
              DepthModeFov(DepthMode::kWfovUnbinned).horizontal_deg,
              5.0);
}

}  // namespace
}  // namespace kinmocap
