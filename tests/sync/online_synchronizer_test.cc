#include "kinmocap/sync/online_synchronizer.h"

#include "kinmocap/sync/synchronizer.h"

#include <algorithm>
#include <gtest/gtest.h>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

constexpr std::int64_t kPeriodUs = 33333;  // 30 fps
constexpr std::int64_t kStartUs = 1'000'000;

DeviceInfo Device(int index) {
  DeviceInfo info;
  info.serial = "D" + std::to_string(index);
  info.role = index == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate;
  info.depth_delay_off_color_us = 160 * index;  // the 160 µs laser interleave
  info.fps = 30.0;
  return info;
}

// One frame as a device would deliver it: the capture's tick is kept as the body id.
struct Arrival {
  LiveBodyFrame frame;
  std::int64_t host_us = 0;
};

// Frames of `num_devices` devices for ticks [0, ticks): jitter ±20 µs, per-device tracker latency, the
// listed drops, host arrival = capture time + latency + noise. Sorted by arrival.
std::vector<Arrival> Arrivals(int num_devices,
                              int ticks,
                              const std::set<std::pair<int, int>>& dropped,
                              std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> jitter(-20, 20);
  std::uniform_int_distribution<int> noise(0, 4000);
  const std::vector<std::int64_t> latency_us = {15000, 22000, 18000, 25000};
  std::vector<Arrival> out;
  for (int d = 0; d < num_devices; ++d) {
    std::int64_t sequence = 0;
    for (int t = 0; t < ticks; ++t) {
      if (dropped.count({d, t}) > 0) continue;
      Arrival a;
      a.frame.frame.device_index = d;
      a.frame.frame.device_timestamp =
          std::chrono::microseconds(kStartUs + t * kPeriodUs + 160 * d + jitter(rng));
      Body body;
      body.id = static_cast<std::uint32_t>(t);
      a.frame.frame.bodies.push_back(body);
      a.frame.sequence = sequence++;
      a.frame.tracker_latency_us = latency_us[d];
      a.host_us = t * kPeriodUs + latency_us[d] + noise(rng);
      a.frame.host_timestamp_us = a.host_us;
      out.push_back(a);
    }
  }
  std::stable_sort(
      out.begin(), out.end(), [](const Arrival& a, const Arrival& b) { return a.host_us < b.host_us; });
  return out;
}

std::vector<OnlineSet> RunAll(OnlineSynchronizer& sync, const std::vector<Arrival>& arrivals) {
  std::vector<OnlineSet> sets;
  for (const Arrival& a : arrivals) {
    sync.Add(a.frame, a.host_us);
    for (OnlineSet& set : sync.Poll(a.host_us)) sets.push_back(std::move(set));
  }
  for (OnlineSet& set : sync.Flush(arrivals.back().host_us + 1)) sets.push_back(std::move(set));
  return sets;
}

// The tick of device d's frame in the set, or -1.
int TickOf(const OnlineSet& set, int d) {
  return set.frames[d] ? static_cast<int>(set.frames[d]->frame.bodies[0].id) : -1;
}

TEST(OnlineSynchronizer, FormsTheSameSetsAsTheOfflineSynchronizer) {
  const int kDevices = 3, kTicks = 300;
  const std::set<std::pair<int, int>> dropped = {{1, 40}, {2, 41}, {0, 100}, {1, 200}, {2, 200}};
  const std::vector<Arrival> arrivals = Arrivals(kDevices, kTicks, dropped, 7);
  std::vector<DeviceInfo> devices;
  std::vector<DeviceStream> streams(kDevices);
  for (int d = 0; d < kDevices; ++d) {
    devices.push_back(Device(d));
    streams[d].info = Device(d);
  }
  for (const Arrival& a : arrivals) streams[a.frame.frame.device_index].frames.push_back(a.frame.frame);
  for (DeviceStream& s : streams) {
    std::sort(s.frames.begin(), s.frames.end(), [](const BodyFrame& a, const BodyFrame& b) {
      return a.device_timestamp < b.device_timestamp;
    });
  }
  const SyncResult offline = Synchronize(streams, SyncOptions());

  OnlineSynchronizer sync(devices, OnlineSyncOptions());
  const std::vector<OnlineSet> online = RunAll(sync, arrivals);
  ASSERT_EQ(online.size(), offline.sets.size());
  for (std::size_t i = 0; i < online.size(); ++i) {
    EXPECT_EQ(online[i].set_index, static_cast<std::int64_t>(i));
    EXPECT_EQ(online[i].timestamp_us, offline.sets[i].timestamp.count()) << "set " << i;
    for (int d = 0; d < kDevices; ++d) {
      const auto& index = offline.sets[i].frame_index[d];
      const int offline_tick = index ? static_cast<int>(streams[d].frames[*index].bodies[0].id) : -1;
      EXPECT_EQ(TickOf(online[i], d), offline_tick) << "set " << i << " device " << d;
    }
    EXPECT_LE(online[i].max_residual_us, kDefaultMatchToleranceUs);
  }
  // Every set with a dropped frame left as soon as the others moved on, none by timeout.
  EXPECT_EQ(sync.stats().timed_out, 0);
  // Ticks 40, 41, 100 and 200 each lack a device (200 two): they left "passed", the moment every missing
  // device had delivered its next frame.
  EXPECT_EQ(sync.stats().complete, kTicks - 4);
  EXPECT_EQ(sync.stats().passed, 4);
  for (int d = 0; d < kDevices; ++d) EXPECT_EQ(sync.stats().late_per_device[d], 0);
}

TEST(OnlineSynchronizer, ASetLeavesTheMomentItsLastFrameArrives) {
  std::vector<DeviceInfo> devices = {Device(0), Device(1)};
  OnlineSynchronizer sync(devices, OnlineSyncOptions());
  const std::vector<Arrival> arrivals = Arrivals(2, 10, {}, 3);
  int left = 0;
  for (const Arrival& a : arrivals) {
    sync.Add(a.frame, a.host_us);
    const std::vector<OnlineSet> sets = sync.Poll(a.host_us);
    // Device 1's tracker is slower: its frame completes each set, and the set leaves on that very call.
    if (a.frame.frame.device_index == 1 && a.frame.sequence > 0) {
      ASSERT_EQ(sets.size(), 1u);
      EXPECT_EQ(sets[0].decision, "complete");
      EXPECT_EQ(TickOf(sets[0], 1), static_cast<int>(a.frame.sequence));
    }
    left += static_cast<int>(sets.size());
  }
  EXPECT_GE(left, 9);
}

TEST(OnlineSynchronizer, AStalledDeviceIsWaitedForUntilTheTimeoutThenNotAtAll) {
  std::vector<DeviceInfo> devices = {Device(0), Device(1)};
  OnlineSyncOptions options;
  options.wait_timeout_us = 100'000;
  options.inactive_after_us = 400'000;
  OnlineSynchronizer sync(devices, options);
  std::vector<Arrival> arrivals = Arrivals(2, 60, {}, 5);
  // Device 1 stops after tick 19.
  arrivals.erase(std::remove_if(arrivals.begin(),
                                arrivals.end(),
                                [](const Arrival& a) {
                                  return a.frame.frame.device_index == 1 && a.frame.frame.bodies[0].id >= 20;
                                }),
                 arrivals.end());
  std::vector<OnlineSet> sets;
  std::map<int, std::int64_t> left_at;  // tick -> host time it left
  for (const Arrival& a : arrivals) {
    sync.Add(a.frame, a.host_us);
    for (OnlineSet& set : sync.Poll(a.host_us)) {
      left_at[TickOf(set, 0)] = set.host_timestamp_us;
      sets.push_back(std::move(set));
    }
  }
  // Tick 20: device 1 was active, so the set waited its timeout (host time of opening + 100 ms at most one
  // frame late) and left as "timeout".
  const OnlineSet& first_missing = sets[20];
  EXPECT_EQ(TickOf(first_missing, 0), 20);
  EXPECT_EQ(TickOf(first_missing, 1), -1);
  EXPECT_EQ(first_missing.decision, "timeout");
  const std::int64_t opened_us = 20 * kPeriodUs + 15000;
  EXPECT_GE(left_at[20] - opened_us, 100'000);
  EXPECT_LE(left_at[20] - opened_us, 100'000 + kPeriodUs + 5000);
  // Once device 1 has been silent for inactive_after_us, sets leave at once ("passed").
  const OnlineSet& later = sets[40];
  EXPECT_EQ(later.decision, "passed");
  EXPECT_LE(left_at[40] - (40 * kPeriodUs + 15000), 5000);
}

TEST(OnlineSynchronizer, AFrameOlderThanTheLastSetThatLeftIsCountedLate) {
  std::vector<DeviceInfo> devices = {Device(0), Device(1)};
  OnlineSyncOptions options;
  options.wait_timeout_us = 50'000;
  OnlineSynchronizer sync(devices, options);
  std::vector<Arrival> arrivals = Arrivals(2, 30, {}, 9);
  // Device 1's frame of tick 10 arrives 200 ms late.
  for (Arrival& a : arrivals) {
    if (a.frame.frame.device_index == 1 && a.frame.frame.bodies[0].id == 10) a.host_us += 200'000;
  }
  std::stable_sort(arrivals.begin(), arrivals.end(), [](const Arrival& a, const Arrival& b) {
    return a.host_us < b.host_us;
  });
  const std::vector<OnlineSet> sets = RunAll(sync, arrivals);
  // Device 1's frames of ticks 11.. arrive after its late frame would be in order: they all come before it,
  // so the late frame is older than its predecessor and is refused.
  EXPECT_EQ(sync.stats().late_per_device[1], 1);
  EXPECT_EQ(TickOf(sets[10], 1), -1);
  EXPECT_EQ(sets[10].decision, "passed");  // device 1 had delivered tick 11 already
}

TEST(OnlineSynchronizer, ARejoinedDeviceIsHeldOutUntilItsNewClockOffsetIsEstimated) {
  std::vector<DeviceInfo> devices = {Device(0), Device(1), Device(2)};
  OnlineSyncOptions options;
  options.clock_estimate_frames = 15;
  OnlineSynchronizer sync(devices, options);
  std::vector<Arrival> arrivals = Arrivals(3, 200, {}, 11);
  constexpr std::int64_t kJumpUs = 12'345'678;  // the restarted device's clock
  // Device 2 is unplugged for ticks 50..79 and comes back with its clock restarted.
  arrivals.erase(std::remove_if(arrivals.begin(),
                                arrivals.end(),
                                [](const Arrival& a) {
                                  const auto tick = a.frame.frame.bodies[0].id;
                                  return a.frame.frame.device_index == 2 && tick >= 50 && tick < 80;
                                }),
                 arrivals.end());
  for (Arrival& a : arrivals) {
    if (a.frame.frame.device_index == 2 && a.frame.frame.bodies[0].id >= 80) {
      a.frame.frame.device_timestamp += std::chrono::microseconds(kJumpUs);
    }
  }
  std::vector<OnlineSet> sets;
  bool reset = false;
  for (const Arrival& a : arrivals) {
    if (!reset && a.frame.frame.device_index == 2 && a.frame.frame.bodies[0].id >= 80) {
      sync.ResetClock(2);  // what the live pipeline does on the rig's "rejoined" event
      reset = true;
    }
    sync.Add(a.frame, a.host_us);
    for (OnlineSet& set : sync.Poll(a.host_us)) sets.push_back(std::move(set));
  }
  for (OnlineSet& set : sync.Flush(arrivals.back().host_us + 1)) sets.push_back(std::move(set));
  ASSERT_EQ(sets.size(), 200u);
  EXPECT_EQ(sync.stats().held_per_device[2], 15);
  EXPECT_NEAR(static_cast<double>(sync.stats().clock_offset_us[2]), static_cast<double>(kJumpUs), 30.0);
  for (int t = 0; t < 200; ++t) {
    EXPECT_EQ(TickOf(sets[t], 0), t);
    EXPECT_EQ(TickOf(sets[t], 1), t);
    const bool device2_expected = t < 50 || t >= 95;  // 15 frames held after the rejoin
    EXPECT_EQ(TickOf(sets[t], 2), device2_expected ? t : -1) << "tick " << t;
  }
  const std::vector<std::string> notes = sync.TakeNotes();
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("device D2: clock re-estimated from 15 frames"), std::string::npos) << notes[0];
}

TEST(OnlineSynchronizer, RejectsOptionsThatCannotWork) {
  OnlineSyncOptions options;
  options.match_tolerance_us = 20'000;  // more than half a frame at 30 fps
  EXPECT_THROW(OnlineSynchronizer({Device(0)}, options), std::invalid_argument);
  EXPECT_THROW(OnlineSynchronizer({}, OnlineSyncOptions()), std::invalid_argument);
  options = OnlineSyncOptions();
  options.clock_estimate_frames = 2;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
