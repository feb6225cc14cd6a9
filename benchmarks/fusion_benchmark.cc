// Per-synchronized-set cost of the paper's fusion (fusion/paper_fusion.h) and of fusion + the 12
// joint angles (kinematics/joint_angles.h): 3 devices x 1 body, goal < 10 us per set on one core
// (issue 3 §8; the 30 fps budget is 33,333 us). Inputs: 16 different sets cycled, each device's
// body a noisy view of one person with ~80% MEDIUM / 15% LOW / 5% NONE joints, so that the rule
// averages, picks single devices and emits NONE joints. Items = synchronized sets.
#include "kinmocap/fusion/paper_fusion.h"
#include "kinmocap/kinematics/joint_angles.h"

#include <benchmark/benchmark.h>
#include <random>
#include <vector>

namespace kinmocap {
namespace {

constexpr int kNumSets = 16;

struct Workload {
  std::vector<Rigid3d> master_color_from_device_depth;
  std::vector<std::vector<BodyFrame>> frames;  // [set][device]
  std::vector<std::vector<const BodyFrame*>> frame_pointers;
};

Workload MakeWorkload(int num_devices, int bodies_per_device) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Workload w;
  for (int d = 0; d < num_devices; ++d) {
    const double yaw = d == 0 ? 0.0 : (d % 2 == 1 ? 1.0 : -1.0) * 0.9;
    w.master_color_from_device_depth.emplace_back(
        Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY())),
        Eigen::Vector3d(d == 0 ? -32.0 : (d % 2 == 1 ? -2000.0 : 2000.0), 0.0, d == 0 ? 0.0 : 800.0));
  }
  w.frames.resize(kNumSets);
  for (int s = 0; s < kNumSets; ++s) {
    std::vector<Body> people_in_master_color(bodies_per_device);
    for (int b = 0; b < bodies_per_device; ++b) {
      for (Joint& joint : people_in_master_color[b].joints) {
        joint.position_mm =
            Eigen::Vector3f(300 * uniform(rng) + 1500 * b, 800 * uniform(rng), 2600 + 200 * uniform(rng));
        joint.orientation =
            Eigen::Quaternionf(Eigen::AngleAxisf(static_cast<float>(uniform(rng)), Eigen::Vector3f::UnitY()));
      }
    }
    for (int d = 0; d < num_devices; ++d) {
      BodyFrame& frame = w.frames[s].emplace_back();
      frame.device_index = d;
      for (int b = 0; b < bodies_per_device; ++b) {
        Body body = TransformBody(w.master_color_from_device_depth[d].Inverse(), people_in_master_color[b]);
        body.id = static_cast<std::uint32_t>(b + 1);
        for (Joint& joint : body.joints) {
          joint.position_mm += Eigen::Vector3f(15 * uniform(rng), 15 * uniform(rng), 15 * uniform(rng));
          const double r = unit(rng);
          joint.confidence =
              r < 0.80 ? Confidence::kMedium : (r < 0.95 ? Confidence::kLow : Confidence::kNone);
        }
        body.joint(JointId::kPelvis).confidence = Confidence::kMedium;
        frame.bodies.push_back(body);
      }
    }
  }
  for (const std::vector<BodyFrame>& set : w.frames) {
    std::vector<const BodyFrame*>& pointers = w.frame_pointers.emplace_back();
    for (const BodyFrame& frame : set) pointers.push_back(&frame);
  }
  return w;
}

void BM_FusePaper(benchmark::State& state) {
  const Workload w = MakeWorkload(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  const FusionOptions options;
  std::size_t i = 0;
  for (auto _ : state) {
    FusedFrame fused =
        Fuse(w.frame_pointers[i], w.master_color_from_device_depth, std::chrono::microseconds(0), options);
    benchmark::DoNotOptimize(fused);
    i = (i + 1) % kNumSets;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FusePaper)->ArgNames({"devices", "bodies"})->Args({3, 1})->Args({3, 2})->Args({4, 2});

void BM_FusePaperWithStats(benchmark::State& state) {
  const Workload w = MakeWorkload(3, 1);
  const FusionOptions options;
  FusionStats stats;
  std::size_t i = 0;
  for (auto _ : state) {
    FusedFrame fused = Fuse(
        w.frame_pointers[i], w.master_color_from_device_depth, std::chrono::microseconds(0), options, &stats);
    benchmark::DoNotOptimize(fused);
    i = (i + 1) % kNumSets;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FusePaperWithStats);

// The issue-3 goal: fusion + the 12 angles per set, 3 devices x 1 body, < 10 us.
void BM_FusePaperAndAngles(benchmark::State& state) {
  const Workload w = MakeWorkload(3, 1);
  const FusionOptions options;
  std::size_t i = 0;
  for (auto _ : state) {
    const FusedFrame fused =
        Fuse(w.frame_pointers[i], w.master_color_from_device_depth, std::chrono::microseconds(0), options);
    JointAngles angles = ComputeJointAngles(fused.bodies.front());
    benchmark::DoNotOptimize(angles);
    i = (i + 1) % kNumSets;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FusePaperAndAngles);

}  // namespace
}  // namespace kinmocap
