// The paper's 12 joint angles (kinematics/joint_angles.h) per body: a tracker Body and a
// FusedBody with every joint MEDIUM. Items = bodies.
#include "kinmocap/kinematics/joint_angles.h"

#include <benchmark/benchmark.h>
#include <random>

namespace kinmocap {
namespace {

template <typename BodyT>
std::vector<BodyT> RandomBodies(int count) {
  std::mt19937 rng(1);
  std::normal_distribution<float> n(0.0f, 300.0f);
  std::vector<BodyT> bodies(count);
  for (BodyT& body : bodies) {
    for (auto& joint : body.joints) {
      joint.position_mm = Eigen::Vector3f(n(rng), n(rng), 2500.0f + n(rng));
      joint.confidence = Confidence::kMedium;
    }
  }
  return bodies;
}

template <typename BodyT>
void BM_ComputeJointAngles(benchmark::State& state) {
  const std::vector<BodyT> bodies = RandomBodies<BodyT>(256);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ComputeJointAngles(bodies[i]));
    i = (i + 1) % bodies.size();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ComputeJointAngles<Body>);
BENCHMARK(BM_ComputeJointAngles<FusedBody>);

}  // namespace
}  // namespace kinmocap
