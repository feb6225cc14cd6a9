// Cost of the temporal stage after fusion (filter/temporal_filter.h) per fused frame, 2 people x 32
// joints (issue 6 §7: the whole per-set budget is < 50 µs; the filter's share should be well under
// 10 µs). Items = frames. The people walk periodic circles with 10 mm joint noise, so every iteration
// is a realistic, continuous frame (timestamps keep increasing across the repeated motion).
// Variants: the default stage (positions, orientations, streaming gap fill, bone lengths), positions
// only, and the single building blocks per call.
#include "kinmocap/filter/one_euro.h"
#include "kinmocap/filter/temporal_filter.h"
#include "kinmocap/fusion/bone_length.h"

#include <benchmark/benchmark.h>
#include <cmath>
#include <random>
#include <vector>

namespace kinmocap {
namespace {

constexpr int kFrames = 900;  // 30 s at 30 fps, one lap of the circle
constexpr int kPeople = 2;

std::chrono::microseconds FrameTime(std::int64_t i) {
  return std::chrono::microseconds(
      static_cast<std::int64_t>(std::llround(static_cast<double>(i) * 1e6 / 30.0)));
}

// A crude standing skeleton: each joint a fixed offset from its parent (mm).
std::array<Eigen::Vector3f, kNumJoints> Skeleton() {
  std::array<Eigen::Vector3f, kNumJoints> local{};
  for (JointId j : AllJoints()) {
    const std::optional<JointId> parent = JointParent(j);
    const int i = Index(j);
    const Eigen::Vector3f offset(static_cast<float>((i % 5) * 30 - 60),
                                 parent ? -120.0f - 5.0f * static_cast<float>(i % 7) : 0.0f,
                                 static_cast<float>((i % 3) * 20));
    local[static_cast<std::size_t>(i)] =
        (parent ? local[static_cast<std::size_t>(Index(*parent))] : Eigen::Vector3f::Zero()) + offset;
  }
  return local;
}

std::vector<FusedFrame> Frames() {
  const std::array<Eigen::Vector3f, kNumJoints> local = Skeleton();
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0.0f, 10.0f);
  std::vector<FusedFrame> frames(kFrames);
  for (int i = 0; i < kFrames; ++i) {
    FusedFrame& frame = frames[static_cast<std::size_t>(i)];
    frame.devices_present = 0b1111;
    for (int p = 0; p < kPeople; ++p) {
      FusedBody& body = frame.bodies.emplace_back();
      body.person_id = static_cast<std::uint32_t>(p + 1);
      const double angle = 2.0 * M_PI * i / kFrames + p * M_PI;
      const Eigen::Vector3f pelvis(static_cast<float>(1500.0 * std::cos(angle)),
                                   0.0f,
                                   static_cast<float>(3000.0 + 1500.0 * std::sin(angle)));
      const Eigen::Quaternionf heading(
          Eigen::AngleAxisf(static_cast<float>(angle), Eigen::Vector3f::UnitY()));
      for (int j = 0; j < kNumJoints; ++j) {
        FusedJoint& joint = body.joints[static_cast<std::size_t>(j)];
        joint.position_mm = pelvis + heading * local[static_cast<std::size_t>(j)] +
                            Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
        joint.orientation = heading;
        joint.confidence = Confidence::kMedium;
        joint.contributing_devices = 0b1011;
        joint.sigma_mm = 9.0f;
      }
    }
  }
  return frames;
}

void RunProcess(benchmark::State& state, const TemporalFilterOptions& options) {
  std::vector<FusedFrame> frames = Frames();
  TemporalFilter filter(options);
  std::int64_t k = 0;
  for (auto _ : state) {
    FusedFrame& frame = frames[static_cast<std::size_t>(k % kFrames)];
    frame.timestamp = FrameTime(k);
    benchmark::DoNotOptimize(filter.Process(frame));
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_TemporalFilterDefault(benchmark::State& state) { RunProcess(state, TemporalFilterOptions()); }

void BM_TemporalFilterPositionsOnly(benchmark::State& state) {
  TemporalFilterOptions options;
  options.filter_orientations = false;
  options.bones.enabled = false;
  RunProcess(state, options);
}

void BM_TemporalFilterNoBones(benchmark::State& state) {
  TemporalFilterOptions options;
  options.bones.enabled = false;
  RunProcess(state, options);
}

void BM_FilterSequencePerFrame(benchmark::State& state) {
  const std::vector<FusedFrame> frames = Frames();
  std::vector<FusedFrame> timed = frames;
  for (int i = 0; i < kFrames; ++i) timed[static_cast<std::size_t>(i)].timestamp = FrameTime(i);
  for (auto _ : state) benchmark::DoNotOptimize(FilterSequence(timed, TemporalFilterOptions()));
  state.SetItemsProcessed(state.iterations() * kFrames);
}

void BM_OneEuroVectorFilter(benchmark::State& state) {
  OneEuroVectorFilter filter;
  std::mt19937 rng(2);
  std::normal_distribution<double> noise(0.0, 10.0);
  std::vector<Eigen::Vector3d> samples(1024);
  for (Eigen::Vector3d& s : samples) s = Eigen::Vector3d(noise(rng), noise(rng), 2000.0 + noise(rng));
  std::int64_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(filter.Filter(samples[static_cast<std::size_t>(k & 1023)], FrameTime(k)));
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_OneEuroQuaternionFilter(benchmark::State& state) {
  OneEuroQuaternionFilter filter;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<Eigen::Quaterniond> samples(1024);
  for (Eigen::Quaterniond& q : samples)
    q = Eigen::Quaterniond(1.0, noise(rng), noise(rng), noise(rng)).normalized();
  std::int64_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(filter.Filter(samples[static_cast<std::size_t>(k & 1023)], FrameTime(k)));
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_AdjustBoneLengths(benchmark::State& state) {
  const std::vector<FusedFrame> frames = Frames();
  std::vector<const FusedBody*> bodies;
  for (const FusedFrame& f : frames) bodies.push_back(&f.bodies[0]);
  const BoneLengthOptions options;
  const BoneLengths lengths = MedianBoneLengths(bodies, options);
  std::int64_t k = 0;
  for (auto _ : state) {
    FusedBody body = *bodies[static_cast<std::size_t>(k % kFrames)];
    benchmark::DoNotOptimize(AdjustBoneLengths(lengths, options, &body));
    benchmark::DoNotOptimize(body);
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_BoneLengthWindowAdd(benchmark::State& state) {
  const std::vector<FusedFrame> frames = Frames();
  BoneLengthWindow window;
  std::int64_t k = 0;
  for (auto _ : state) {
    window.Add(frames[static_cast<std::size_t>(k % kFrames)].bodies[0]);
    benchmark::DoNotOptimize(window.lengths());
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_BoneLengthVariationAdd(benchmark::State& state) {
  const std::vector<FusedFrame> frames = Frames();
  BoneLengthVariation variation;
  std::int64_t k = 0;
  for (auto _ : state) {
    const FusedFrame& frame = frames[static_cast<std::size_t>(k % kFrames)];
    variation.Add(frame.bodies[0], frame.bodies[1]);
    ++k;
  }
  benchmark::DoNotOptimize(variation.Summary());
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK(BM_TemporalFilterDefault);
BENCHMARK(BM_TemporalFilterNoBones);
BENCHMARK(BM_TemporalFilterPositionsOnly);
BENCHMARK(BM_FilterSequencePerFrame)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OneEuroVectorFilter);
BENCHMARK(BM_OneEuroQuaternionFilter);
BENCHMARK(BM_AdjustBoneLengths);
BENCHMARK(BM_BoneLengthWindowAdd);
BENCHMARK(BM_BoneLengthVariationAdd);

}  // namespace
}  // namespace kinmocap
