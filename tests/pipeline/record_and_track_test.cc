// The no-hardware chain of the live rig end to end: a simulated two-person rig played by the stand-in SDK
// libraries (device/standin) is captured by LiveRig with raw recording on (--record-raw: the stand-in
// libk4arecord writes Matroska), and each device's recording is then tracked offline (TrackRecording,
// `kinmocap track`): every body frame the live tracker delivered must come back from its recording with the
// same bodies, at the same device timestamp within the stand-in recorder's whole-ms rounding (0.5 ms).
#include "kinmocap/device/live_rig.h"
#include "kinmocap/pipeline/offline_tracking.h"
#include "kinmocap/pipeline/standin_rig_of_simulation.h"

#include "io/synthetic_recording.h"

#include <cstdlib>
#include <gtest/gtest.h>
#include <map>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

TEST(RecordAndTrack, TheRecordingsTrackToTheLiveBodies) {
  testing::TempDir dir("kinmocap_record_track_");
  SimulatorOptions simulation = *PresetByName("two_people");
  simulation.duration_s = 3.0;
  simulation.rig.num_devices = 2;
  StandinRig rig = StandinRigOfSimulation(Simulate(simulation));
  for (StandinDevice& device : rig.devices) device.imu_rate_hz = 0;
  const fs::path script = dir.path() / "rig.kmsr";
  ASSERT_TRUE(WriteStandinRig(script, rig).ok());
  setenv(kStandinRigVariable, script.c_str(), 1);
  auto k4a = K4aLibrary::Load(KINMOCAP_K4A_STANDIN);
  ASSERT_TRUE(k4a.ok()) << k4a.status().message();
  auto k4abt = K4abtLibrary::Load(*k4a, KINMOCAP_K4ABT_STANDIN);
  ASSERT_TRUE(k4abt.ok()) << k4abt.status().message();
  auto record = K4aRecordLibrary::Load(*k4a, KINMOCAP_K4ARECORD_STANDIN);
  ASSERT_TRUE(record.ok()) << record.status().message();

  // Live: 1.5 s of the chain, every body frame the trackers deliver kept by device.
  LiveRigOptions options;
  options.depth_mode = DepthMode::kNfov2x2Binned;
  options.imu = false;
  fs::create_directories(dir.path() / "raw");
  options.record_raw_dir = (dir.path() / "raw").string();
  auto live = LiveRig::Open(*k4a, *k4abt, options, *record);
  ASSERT_TRUE(live.ok()) << live.status().message();
  ASSERT_TRUE((*live)->Start().ok());
  std::vector<std::map<std::int64_t, BodyFrame>> live_frames(rig.devices.size());
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(1500);
  LiveBodyFrame frame;
  while (std::chrono::steady_clock::now() < until) {
    if ((*live)->frames().Pop(&frame, std::chrono::milliseconds(50)) != PopResult::kItem) continue;
    live_frames[static_cast<std::size_t>(frame.frame.device_index)][frame.frame.device_timestamp.count()] =
        frame.frame;
  }
  (*live)->Stop();
  const std::vector<LiveRig::RawRecording> recordings = (*live)->raw_recordings();
  ASSERT_EQ(recordings.size(), rig.devices.size());

  // Offline: each recording tracked against the same script.
  for (const LiveRig::RawRecording& raw : recordings) {
    const auto& by_time = live_frames[static_cast<std::size_t>(raw.device_index)];
    ASSERT_GT(by_time.size(), 20u) << raw.path;
    auto tracked = TrackRecording(raw.path, *k4abt, {}, {});
    ASSERT_TRUE(tracked.ok()) << tracked.status().message();
    EXPECT_EQ(tracked->stream.info.serial, rig.devices[static_cast<std::size_t>(raw.device_index)].serial);
    EXPECT_EQ(static_cast<std::int64_t>(tracked->stream.frames.size()), raw.captures);
    std::size_t matched = 0;
    for (const BodyFrame& offline : tracked->stream.frames) {
      const std::int64_t t = offline.device_timestamp.count();
      auto it = by_time.lower_bound(t - 500);
      if (it == by_time.end() || it->first > t + 500) continue;  // a capture the live tracker dropped
      ++matched;
      const BodyFrame& online = it->second;
      ASSERT_EQ(offline.bodies.size(), online.bodies.size()) << raw.path << " at " << t;
      for (std::size_t b = 0; b < online.bodies.size(); ++b) {
        EXPECT_EQ(offline.bodies[b].id, online.bodies[b].id);
        for (std::size_t j = 0; j < online.bodies[b].joints.size(); ++j) {
          EXPECT_EQ(offline.bodies[b].joints[j].position_mm, online.bodies[b].joints[j].position_mm);
          EXPECT_EQ(offline.bodies[b].joints[j].confidence, online.bodies[b].joints[j].confidence);
        }
      }
    }
    // Every live frame is in its recording (a capture is recorded before the tracker sees it).
    EXPECT_EQ(matched, by_time.size()) << raw.path;
  }
  unsetenv(kStandinRigVariable);
}

}  // namespace
}  // namespace kinmocap
