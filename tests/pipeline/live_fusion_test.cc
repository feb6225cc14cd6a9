// The live path's stages (OnlineSynchronizer -> LiveFusion) against the offline fuse with the causal filter:
// on a rig whose frames all arrive, they must give the very same fused stream, bit for bit.
#include "kinmocap/pipeline/live_fusion.h"

#include "kinmocap/io/fused_stream.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"
#include "kinmocap/sync/online_synchronizer.h"

#include "pipeline/live_arrivals.h"

#include <algorithm>
#include <gtest/gtest.h>

namespace kinmocap {
namespace {

TEST(LiveFusion, OnlineSetsFusedLiveEqualTheOfflineCausalFuse) {
  SimulatorOptions options = *PresetByName("two_people");
  options.duration_s = 6.0;
  const SimulationResult sim = Simulate(options);
  const RigCalibration rig = TrueRigCalibration(sim.truth);

  const FuseSessionOptions fuse_options = LiveFuseOptions();
  StatusOr<FuseSessionResult> offline = FuseSession(sim.streams, rig, fuse_options);
  ASSERT_TRUE(offline.ok()) << offline.status().ToString();

  // The same frames as a live rig delivers them: interleaved by host arrival (capture time + a tracker
  // latency that differs per device, with noise).
  std::vector<DeviceInfo> devices;
  for (const DeviceStream& stream : sim.streams) devices.push_back(stream.info);
  const std::vector<testing::LiveArrival> arrivals = testing::LiveArrivals(sim.streams);

  OnlineSynchronizer sync(devices, OnlineSyncOptions());
  StatusOr<std::unique_ptr<LiveFusion>> fusion = LiveFusion::Create(devices, rig, fuse_options);
  ASSERT_TRUE(fusion.ok()) << fusion.status().ToString();
  FusedSession live;
  live.device_serials = offline->fused.device_serials;
  std::vector<AngleRow> live_angles;
  auto take = [&](std::vector<OnlineSet> sets) {
    for (const OnlineSet& set : sets) {
      const LiveFusion::Output& out = (*fusion)->Fuse(set.timestamp_us, set.BodyFrames());
      live.frames.push_back(out.fused);
      live_angles.insert(live_angles.end(), out.angles.begin(), out.angles.end());
    }
  };
  for (const testing::LiveArrival& a : arrivals) {
    sync.Add(a.frame, a.host_us);
    take(sync.Poll(a.host_us));
  }
  take(sync.Flush(arrivals.back().host_us + 1));

  ASSERT_EQ(live.frames.size(), offline->fused.frames.size());
  EXPECT_GT(live.frames.size(), 150u);
  // Both people of the take, fused by kinmocap's rule (not the paper's one-person rule).
  std::size_t bodies = 0;
  for (const FusedFrame& frame : live.frames) bodies += frame.bodies.size();
  EXPECT_GT(static_cast<double>(bodies) / static_cast<double>(live.frames.size()), 1.9);
  EXPECT_EQ(sync.stats().timed_out, 0);
  // Bit for bit: the JSON lines print every float exactly.
  EXPECT_EQ(FusedSessionToJsonLines(live), FusedSessionToJsonLines(offline->fused));
  ASSERT_EQ(live_angles.size(), offline->angles.size());
  for (std::size_t i = 0; i < live_angles.size(); ++i) {
    EXPECT_EQ(live_angles[i].timestamp, offline->angles[i].timestamp);
    EXPECT_EQ(live_angles[i].person_id, offline->angles[i].person_id);
  }
}

TEST(LiveFusion, RefusesTheTwoSidedFilterAndUnknownDevices) {
  SimulatorOptions options = DefaultPreset();
  options.duration_s = 1.0;
  const SimulationResult sim = Simulate(options);
  std::vector<DeviceInfo> devices;
  for (const DeviceStream& stream : sim.streams) devices.push_back(stream.info);
  FuseSessionOptions offline_options;  // two-sided filter
  StatusOr<std::unique_ptr<LiveFusion>> refused =
      LiveFusion::Create(devices, TrueRigCalibration(sim.truth), offline_options);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("causal"), std::string::npos);
  RigCalibration partial = TrueRigCalibration(sim.truth);
  partial.devices.pop_back();
  EXPECT_FALSE(LiveFusion::Create(devices, partial, LiveFuseOptions()).ok());
}

}  // namespace
}  // namespace kinmocap
