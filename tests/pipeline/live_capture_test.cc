// The live capture end to end in one process, through the real threads: the stand-in SDK libraries
// (device/standin) play a simulated two-person rig in real time, LiveRig captures it, RunLiveCapture stores,
// synchronizes and fuses it into a session file, and ReplaySession fuses the stored sets again: the replay
// must equal the live output bit for bit. Also: a device unplugged and plugged back, a stalled tracker, a
// stop in the middle. This is the test the ThreadSanitizer job runs (scripts/run-tests).
#include "kinmocap/pipeline/live_capture.h"

#include "kinmocap/device/live_rig.h"
#include "kinmocap/device/standin_rig.h"
#include "kinmocap/io/session_store.h"
#include "kinmocap/pipeline/standin_rig_of_simulation.h"
#include "kinmocap/sim/reference_calibration.h"
#include "kinmocap/sim/simulator.h"

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <gtest/gtest.h>
#include <thread>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

const std::string kK4aStandin = KINMOCAP_K4A_STANDIN;
const std::string kK4abtStandin = KINMOCAP_K4ABT_STANDIN;

class LiveCapture : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("kinmocap_live_capture_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    unsetenv(kStandinRigVariable);
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  // A simulated two-person rig of 3 devices for `seconds`, as the stand-in plays it.
  StandinRig SimulatedRig(double seconds) {
    SimulatorOptions options = *PresetByName("two_people");
    options.duration_s = seconds;
    SimulationResult sim = Simulate(options);
    rig_ = TrueRigCalibration(sim.truth);
    StandinRig rig = StandinRigOfSimulation(std::move(sim));
    for (StandinDevice& device : rig.devices) device.imu_rate_hz = 400;
    return rig;
  }

  struct Run {
    LiveCaptureResult result;
    std::vector<RigEvent> events;
  };

  // Captures `rig` for `seconds` into session.kmsession (fused with the true rig).
  Run Capture(const StandinRig& rig, double seconds) {
    const fs::path script = dir_ / "rig.kmsr";
    EXPECT_TRUE(WriteStandinRig(script, rig).ok());
    setenv(kStandinRigVariable, script.c_str(), 1);
    auto k4a = K4aLibrary::Load(kK4aStandin);
    EXPECT_TRUE(k4a.ok()) << k4a.status().message();
    auto k4abt = K4abtLibrary::Load(*k4a, kK4abtStandin);
    EXPECT_TRUE(k4abt.ok()) << k4abt.status().message();
    auto live = LiveRig::Open(*k4a, *k4abt, LiveRigOptions());
    EXPECT_TRUE(live.ok()) << live.status().message();
    auto session = SessionWriter::Create(path(), {"test", "", "", "standin", "{}"}, (*live)->devices());
    EXPECT_TRUE(session.ok()) << session.status().message();
    EXPECT_TRUE((*live)->Start().ok());
    LiveInputs inputs{&(*live)->frames(), &(*live)->imu(), &(*live)->events(), {}};
    LiveCaptureOptions options;
    options.duration_s = seconds;
    std::atomic<bool> stop{false};
    StatusOr<LiveCaptureResult> result =
        RunLiveCapture((*live)->devices(), inputs, &rig_, session->get(), nullptr, options, stop, {}, [&] {
          (*live)->Stop();
        });
    EXPECT_TRUE(result.ok()) << result.status().message();
    EXPECT_TRUE((*session)->Finish().ok());
    Run run;
    if (result.ok()) run.result = *result;
    auto reader = SessionReader::Open(path());
    EXPECT_TRUE(reader.ok());
    if (reader.ok()) run.events = *(*reader)->ReadEvents();
    return run;
  }

  fs::path path() const { return dir_ / "session.kmsession"; }

  fs::path dir_;
  RigCalibration rig_;
};

TEST_F(LiveCapture, ReplayOfTheSessionEqualsTheLiveOutputBitForBit) {
  const Run run = Capture(SimulatedRig(4.0), 3.0);
  EXPECT_GT(run.result.sets, 70);
  EXPECT_EQ(run.result.fused, run.result.sets);
  EXPECT_GT(run.result.imu_samples, 3 * 400);
  EXPECT_EQ(run.result.queue_dropped, 0);
  EXPECT_GT(run.result.sync.complete, run.result.sets - 5);
  EXPECT_EQ(run.result.stop_reason, "duration reached");

  auto reader = SessionReader::Open(path());
  ASSERT_TRUE(reader.ok()) << reader.status().message();
  EXPECT_EQ((*reader)->state(), "complete");
  ASSERT_TRUE((*reader)->rig_calibration().has_value());
  MemoryFuseSink sink;
  StatusOr<ReplayResult> replay =
      ReplaySession(**reader, *(*reader)->rig_calibration(), LiveFuseOptions(), &sink);
  ASSERT_TRUE(replay.ok()) << replay.status().message();
  EXPECT_TRUE(replay->live_output_compared);
  EXPECT_EQ(replay->sets, run.result.sets);
  EXPECT_EQ(replay->stored_fused, run.result.fused);
  EXPECT_EQ(replay->identical, replay->sets);
  EXPECT_EQ(replay->missing_frames, 0);
  // Both people, as the take has them.
  std::size_t bodies = 0;
  for (const FusedFrame& frame : sink.fused.frames) bodies += frame.bodies.size();
  EXPECT_GT(static_cast<double>(bodies) / static_cast<double>(sink.fused.frames.size()), 1.8);
  // Another calibration gives another output, which the comparison must see.
  RigCalibration moved = *(*reader)->rig_calibration();
  moved.devices[1].master_depth_from_device_depth.translation_mm.x() += 30.0;
  MemoryFuseSink other;
  StatusOr<ReplayResult> different = ReplaySession(**reader, moved, LiveFuseOptions(), &other);
  ASSERT_TRUE(different.ok());
  EXPECT_LT(different->identical, different->sets / 2);
}

TEST_F(LiveCapture, AnUnpluggedDeviceRejoinsWithItsClockReEstimatedAndTheOthersGoOn) {
  StandinRig rig = SimulatedRig(6.0);
  rig.devices[2].unplug_at_s = 1.0;
  rig.devices[2].replug_at_s = 2.5;
  rig.devices[2].replug_clock_jump_us = 5'000'000;
  const Run run = Capture(rig, 5.0);
  bool lost = false, rejoined = false;
  for (const RigEvent& event : run.events) {
    lost = lost || (event.kind == RigEventKind::kLost && event.device_index == 2);
    rejoined = rejoined || (event.kind == RigEventKind::kRejoined && event.device_index == 2);
  }
  EXPECT_TRUE(lost);
  EXPECT_TRUE(rejoined);
  // The clock offset in force for device 2 is the jump (the chain's timestamps share a base otherwise).
  EXPECT_NEAR(static_cast<double>(run.result.sync.clock_offset_us[2]), 5'000'000.0, 100.0);
  EXPECT_EQ(run.result.sync.held_per_device[2], OnlineSyncOptions().clock_estimate_frames);
  ASSERT_EQ(run.result.notes.size(), 1u);
  // The master kept delivering all along: about 5 s at 30 fps.
  EXPECT_GT(run.result.sync.frames_per_device[0], 130);
  // Replay makes the same decisions.
  auto reader = SessionReader::Open(path());
  ASSERT_TRUE(reader.ok());
  MemoryFuseSink sink;
  StatusOr<ReplayResult> replay = ReplaySession(**reader, rig_, LiveFuseOptions(), &sink);
  ASSERT_TRUE(replay.ok()) << replay.status().message();
  EXPECT_EQ(replay->identical, replay->sets);
  // Device 2 is back in the late sets.
  ASSERT_GT(sink.fused.frames.size(), 30u);
  int with_device2 = 0;
  for (std::size_t i = sink.fused.frames.size() - 30; i < sink.fused.frames.size(); ++i) {
    with_device2 += (sink.fused.frames[i].devices_present >> 2) & 1u;
  }
  EXPECT_GT(with_device2, 25);
}

TEST_F(LiveCapture, AStalledTrackerCostsFramesNeverTheCapture) {
  StandinRig rig = SimulatedRig(5.0);
  rig.devices[1].tracker_stall_at_s = 1.0;
  rig.devices[1].tracker_stall_s = 1.5;
  const Run run = Capture(rig, 4.0);
  // The others went on at 30 fps; the stalled device lost frames (counted as tracker drops by the rig,
  // gaps in its sequence) but came back.
  EXPECT_GT(run.result.sync.frames_per_device[0], 105);
  EXPECT_LT(run.result.sync.frames_per_device[1], run.result.sync.frames_per_device[0] - 20);
  EXPECT_GT(run.result.sync.frames_per_device[1], 40);
  bool warned = false;
  for (const RigEvent& event : run.events)
    warned = warned || (event.device_index == 1 && event.kind == RigEventKind::kWarning);
  EXPECT_TRUE(warned);
  EXPECT_EQ(run.result.queue_dropped, 0);
}

}  // namespace
}  // namespace kinmocap
