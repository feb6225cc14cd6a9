// Throughput of Project / Unproject with the real Azure Kinect lens models (unit 001514394512,
// docs/azure-kinect.md §4.6): colour 720P and depth NFOV_UNBINNED. Items = points.
#include "kinmocap/camera/calibration.h"
#include "kinmocap/camera/projection.h"

#include <benchmark/benchmark.h>
#include <random>
#include <vector>

namespace kinmocap {
namespace {

constexpr int kPointCount = 4096;

CameraIntrinsics Color720p() {
  CameraIntrinsics k;
  k.width = 1280;
  k.height = 720;
  k.fx = 611.7953491210938;
  k.fy = 611.9269752502441;
  k.cx = 639.3043441772461;
  k.cy = 365.85290145874023;
  k.k = {0.33012130856513977,
         -2.4893965721130371,
         1.453670859336853,
         0.20891207456588745,
         -2.302915096282959,
         1.3751275539398193};
  k.p1 = -0.00016178244550246745;
  k.p2 = -0.00012944525224156678;
  k.metric_radius = 1.7;
  return k;
}

CameraIntrinsics DepthNfovUnbinned() {
  CameraIntrinsics k;
  k.width = 640;
  k.height = 576;
  k.fx = 504.6076354980469;
  k.fy = 504.7325134277344;
  k.cx = 332.78106689453125;
  k.cy = 348.8297119140625;
  k.k = {0.54793977737426758,
         -0.020971370860934258,
         -0.0026522316038608551,
         0.88967907428741455,
         0.086130209267139435,
         -0.013910384848713875};
  k.p1 = 2.0557534298859537E-5;
  k.p2 = -7.2104157879948616E-5;
  k.metric_radius = 1.7399997711181641;
  return k;
}

// Points that project into the image, 0.5-4.5 m away (a body-tracking workload).
std::vector<Eigen::Vector3d> PointsInView(const CameraIntrinsics& k) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> normalized(-1.5, 1.5);
  std::uniform_real_distribution<double> depth_mm(500.0, 4500.0);
  std::vector<Eigen::Vector3d> points;
  while (static_cast<int>(points.size()) < kPointCount) {
    const double z = depth_mm(rng);
    const Eigen::Vector3d p(normalized(rng) * z, normalized(rng) * z, z);
    const std::optional<Eigen::Vector2d> pixel = Project(k, p);
    if (pixel && IsInImage(k, *pixel)) points.push_back(p);
  }
  return points;
}

void RunProject(benchmark::State& state, const CameraIntrinsics& k) {
  const std::vector<Eigen::Vector3d> points = PointsInView(k);
  for (auto _ : state) {
    for (const Eigen::Vector3d& p : points) benchmark::DoNotOptimize(Project(k, p));
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(points.size()));
}

void RunUnproject(benchmark::State& state, const CameraIntrinsics& k) {
  const std::vector<Eigen::Vector3d> points = PointsInView(k);
  std::vector<std::pair<Eigen::Vector2d, double>> pixels;
  for (const Eigen::Vector3d& p : points) pixels.emplace_back(*Project(k, p), p.z());
  for (auto _ : state) {
    for (const auto& [pixel, depth_mm] : pixels) benchmark::DoNotOptimize(Unproject(k, pixel, depth_mm));
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(pixels.size()));
}

void BM_ProjectColor720p(benchmark::State& state) { RunProject(state, Color720p()); }
void BM_UnprojectColor720p(benchmark::State& state) { RunUnproject(state, Color720p()); }
void BM_ProjectDepthNfovUnbinned(benchmark::State& state) { RunProject(state, DepthNfovUnbinned()); }
void BM_UnprojectDepthNfovUnbinned(benchmark::State& state) { RunUnproject(state, DepthNfovUnbinned()); }

BENCHMARK(BM_ProjectColor720p);
BENCHMARK(BM_UnprojectColor720p);
BENCHMARK(BM_ProjectDepthNfovUnbinned);
BENCHMARK(BM_UnprojectDepthNfovUnbinned);

}  // namespace
}  // namespace kinmocap
