// Target-based extrinsic calibration (calib/target_calibration.h) of the default-like 3-device
// rig (tests/calib/board_rig.h) from 100 synchronized 720P views per device, rendered once in the
// set-up (sim/board_renderer.h; not timed): board detection on 2 threads (every (view, device)
// image; each view shows the board to 2 of the 3 cameras) + PnP, pairwise averaging and the joint
// Ceres refinement with covariance. Goal (issue 5 §7): < 20 s on this 2-core machine.
// Items = images. Counters: worst device error against the truth (mm, deg).
#include "kinmocap/calib/target_calibration.h"

#include "../tests/calib/board_rig.h"

#include <benchmark/benchmark.h>
#include <memory>
#include <opencv2/core.hpp>

namespace kinmocap {
namespace {

constexpr int kViews = 100;

struct Scene {
  testing::BoardRig rig;
  BoardSpec spec;
  BoardSequence sequence;
};

std::unique_ptr<Scene> MakeScene(const std::string& spec_text, double min_visible_fraction) {
  auto scene = std::make_unique<Scene>();
  scene->rig = testing::MakeBoardRig({});
  scene->spec = *ParseBoardSpec(spec_text);
  BoardMotionOptions motion;
  motion.min_visible_fraction = min_visible_fraction;
  motion.random_seed = 5;
  const StatusOr<std::vector<Rigid3d>> poses =
      GenerateBoardPoses(scene->rig.render_cameras, scene->spec.CornerPositions(), kViews, motion);
  if (!poses.ok()) return nullptr;
  const BoardRenderer renderer(testing::BoardTextureFor(scene->spec), scene->rig.render_cameras, {});
  scene->sequence = RenderBoardSequence(renderer, *poses, {});
  return scene;
}

void Calibrate(benchmark::State& state, const Scene* scene) {
  if (scene == nullptr) {
    state.SkipWithError("could not generate the board poses");
    return;
  }
  const BoardDetector detector(scene->spec);
  double worst_mm = 0.0, worst_deg = 0.0;
  for (auto _ : state) {
    StatusOr<TargetCalibrationResult> result = CalibrateRigFromImages(
        detector, scene->rig.cameras, kViews, testing::LoaderFor(scene->sequence, scene->rig), {}, 2);
    if (!result.ok()) {
      state.SkipWithError(result.status().ToString().c_str());
      return;
    }
    for (int d = 1; d < 3; ++d) {
      const Rigid3d& estimate = result->rig.devices[d].master_depth_from_device_depth;
      worst_mm =
          std::max(worst_mm, TranslationDistanceMm(estimate, scene->rig.master_depth_from_device_depth[d]));
      worst_deg =
          std::max(worst_deg, RotationDistanceDeg(estimate, scene->rig.master_depth_from_device_depth[d]));
    }
    benchmark::DoNotOptimize(result);
  }
  state.SetItemsProcessed(state.iterations() * kViews * 3);
  state.counters["error_mm"] = worst_mm;
  state.counters["error_deg"] = worst_deg;
}

void BM_TargetCalibrationCharuco(benchmark::State& state) {
  static const std::unique_ptr<Scene> scene = MakeScene("charuco:5x7:150mm:90mm:DICT_4X4_50", 0.6);
  Calibrate(state, scene.get());
}
BENCHMARK(BM_TargetCalibrationCharuco)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

void BM_TargetCalibrationChessboard(benchmark::State& state) {
  static const std::unique_ptr<Scene> scene = MakeScene("chessboard:9x6:80mm", 1.0);
  Calibrate(state, scene.get());
}
BENCHMARK(BM_TargetCalibrationChessboard)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

}  // namespace
}  // namespace kinmocap
