// Clocks that disagree, on the simulator with a known offset: a subordinate whose device clock runs
// 2,345,678 µs ahead of the master's (not a whole number of frames). Device-timestamp matching then pairs
// frames 70 captures apart; the motion-based estimate must recover the offset within one frame period and
// refine it to < 5 ms, and the synchronized sets must then hold the right captures.
#include "kinmocap/io/scenario_reader.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"

#include <cstdlib>
#include <gtest/gtest.h>

namespace kinmocap {
namespace {

constexpr std::int64_t kOffsetUs = 2'345'678;

// Real CMU walking (not periodic like the procedural motions, whose period makes offsets ambiguous).
void SimulateWithOffset(SimulationResult* sim) {
  StatusOr<SimulatorOptions> options = ReadScenarioFile(KINMOCAP_SOURCE_DIR "/scenarios/cmu_walk.json");
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  options->rig.clock_offset_us = {0, kOffsetUs, 0};
  *sim = Simulate(*options);
}

// device2_tolerance_us: the motion estimate for the device without an offset is only within one frame
// (measured 11.9 ms); in auto mode that device's timestamps line up and it keeps offset 0.
void ExpectRecovered(const SessionSync& sync,
                     const SimulationResult& sim,
                     std::int64_t device2_tolerance_us) {
  ASSERT_EQ(sync.clock.clock_offset_us.size(), 3u);
  EXPECT_EQ(sync.clock.method, "motion");
  EXPECT_LT(std::abs(sync.clock.clock_offset_us[1] - kOffsetUs), 5000) << sync.clock.clock_offset_us[1];
  EXPECT_LE(std::abs(sync.clock.clock_offset_us[2]), device2_tolerance_us) << sync.clock.clock_offset_us[2];
  // Every set must pair captures of the same instant: compare with the truth labels' capture index.
  int checked = 0;
  for (const SyncedSet& set : sync.result.sets) {
    if (!set.Has(0) || !set.Has(1)) continue;
    const auto t0 = sim.streams[0].frames[*set.frame_index[0]].device_timestamp;
    const auto t1 = sim.streams[1].frames[*set.frame_index[1]].device_timestamp;
    const std::int64_t apart_us =
        (t1 - t0).count() - kOffsetUs - sim.streams[1].info.subordinate_delay_off_master_us;
    EXPECT_LT(std::abs(apart_us), 1000) << "set pairs captures " << apart_us << " us apart";
    ++checked;
  }
  EXPECT_GT(checked, 200);
}

TEST(ClockOffset, MotionModeRecoversAKnownOffset) {
  SimulationResult sim;
  ASSERT_NO_FATAL_FAILURE(SimulateWithOffset(&sim));
  SessionSyncOptions options;
  options.clock = ClockMode::kMotion;
  StatusOr<SessionSync> sync = SynchronizeSession(sim.streams, options);
  ASSERT_TRUE(sync.ok()) << sync.status().ToString();
  ExpectRecovered(*sync, sim, 33333);
}

TEST(ClockOffset, AutoModeFallsBackToMotionForAnImplausibleOffset) {
  SimulationResult sim;
  ASSERT_NO_FATAL_FAILURE(SimulateWithOffset(&sim));
  StatusOr<SessionSync> sync = SynchronizeSession(sim.streams, SessionSyncOptions());
  ASSERT_TRUE(sync.ok()) << sync.status().ToString();
  ExpectRecovered(*sync, sim, 0);
}

TEST(ClockOffset, PeriodicMotionIsReportedAsAmbiguousNotApplied) {
  SimulatorOptions options = DefaultPreset();  // arm raises every 6 s: shifts by a period look alike
  options.duration_s = 20.0;
  options.phases.clear();
  options.rig.clock_offset_us = {0, kOffsetUs, 0};
  const SimulationResult sim = Simulate(options);
  SessionSyncOptions sync_options;
  sync_options.clock = ClockMode::kMotion;
  StatusOr<SessionSync> sync = SynchronizeSession(sim.streams, sync_options);
  // The session is still synchronized (master and device 2 share their clock) ...
  ASSERT_TRUE(sync.ok()) << sync.status().ToString();
  ASSERT_EQ(sync->clock.clock_offset_us.size(), 3u);
  // ... and device 1's estimate is either right, or flagged as ambiguous and not applied; never a silent
  // wrong offset.
  const bool right = std::abs(sync->clock.clock_offset_us[1] - kOffsetUs) < 5000;
  bool warned = false;
  for (const std::string& line : sync->clock.lines)
    warned = warned || line.find("ambiguous") != std::string::npos;
  EXPECT_TRUE(right || (warned && sync->clock.clock_offset_us[1] == 0)) << sync->clock.clock_offset_us[1];
  EXPECT_TRUE(warned) << "a 6 s periodic motion makes shifts by a period look alike: the report must say so";
}

TEST(ClockOffset, DeviceModeTrustsTheTimestamps) {
  SimulationResult sim;
  ASSERT_NO_FATAL_FAILURE(SimulateWithOffset(&sim));
  SessionSyncOptions options;
  options.clock = ClockMode::kDevice;
  StatusOr<SessionSync> sync = SynchronizeSession(sim.streams, options);
  // With the offset not a whole number of frames, no frame of device 1 matches within 100 µs; the
  // session is still usable for devices 0 and 2, and the clock method says nothing was corrected.
  ASSERT_TRUE(sync.ok()) << sync.status().ToString();
  EXPECT_EQ(sync->clock.method, "device");
  EXPECT_EQ(sync->result.report.frames_matched_per_device[1], 0);
}

}  // namespace
}  // namespace kinmocap
