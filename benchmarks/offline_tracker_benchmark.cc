// kinmocap's own cost per capture in `kinmocap track` (device/body_tracker.h OfflineTracker), without the
// tracker's: a 640 x 576 DEPTH16 + IR16 capture (NFOV unbinned, what the body tracker is usually run on) made
// with k4a_capture_create and k4a_image_create_from_buffer over the caller's pixels (or k4a_image_create and
// a copy), enqueued and its result popped, against kinmocap's stand-in SDK (device/standin, zero tracker
// latency, no body). The real tracker's own time (tens of ms per capture on a GPU) comes on top; reading the
// capture from the recording is mkv_reader_benchmark's BM_NextCaptureColorDepth. items = captures.
#include "kinmocap/device/body_tracker.h"
#include "kinmocap/sim/reference_calibration.h"

#include <benchmark/benchmark.h>
#include <vector>

namespace kinmocap {
namespace {

// state.range(0): 1 = the pixels handed over without a copy (Image16View::owner, what track does), 0 =
// copied.
void BM_OfflineTrackerCapture(benchmark::State& state) {
  auto k4a = K4aLibrary::Load(KINMOCAP_K4A_STANDIN);
  if (!k4a.ok()) return state.SkipWithError(k4a.status().ToString().c_str());
  auto k4abt = K4abtLibrary::Load(*k4a, KINMOCAP_K4ABT_STANDIN);
  if (!k4abt.ok()) return state.SkipWithError(k4abt.status().ToString().c_str());
  auto tracker = OfflineTracker::Create(*k4abt,
                                        std::string(ReferenceFactoryCalibrationJson()),
                                        DepthMode::kNfovUnbinned,
                                        ColorResolution::kOff,
                                        {},
                                        "benchmark");
  if (!tracker.ok()) return state.SkipWithError(tracker.status().ToString().c_str());
  constexpr int kWidth = 640, kHeight = 576;
  std::vector<std::uint16_t> depth(kWidth * kHeight), ir(kWidth * kHeight);
  for (std::size_t i = 0; i < depth.size(); ++i) {
    depth[i] = static_cast<std::uint16_t>(1000 + i % 3000);
    ir[i] = static_cast<std::uint16_t>(i % 1024);
  }
  Image16View depth_view{depth.data(), kWidth, kHeight, 2 * kWidth, std::chrono::microseconds(0), nullptr};
  Image16View ir_view = depth_view;
  ir_view.pixels = ir.data();
  if (state.range(0) == 1) {
    depth_view.owner = std::make_shared<int>(0);  // the vectors outlive the tracker here
    ir_view.owner = depth_view.owner;
  }
  std::vector<BodyFrame> frames;
  std::int64_t captures = 0;
  for (auto _ : state) {
    depth_view.device_timestamp = ir_view.device_timestamp = std::chrono::microseconds(33333 * captures);
    if (Status status = (*tracker)->Enqueue(depth_view, &ir_view, &frames); !status.ok()) {
      return state.SkipWithError(status.ToString().c_str());
    }
    ++captures;
    if (frames.size() > 64) frames.clear();
  }
  if (Status status = (*tracker)->Finish(&frames); !status.ok())
    state.SkipWithError(status.ToString().c_str());
  state.SetItemsProcessed(captures);
  state.counters["realtime_x_30fps"] =
      benchmark::Counter(static_cast<double>(captures) / 30.0, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_OfflineTrackerCapture)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace kinmocap
