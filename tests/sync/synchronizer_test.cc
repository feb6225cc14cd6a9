#include "kinmocap/sync/synchronizer.h"

#include <algorithm>
#include <array>
#include <functional>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <map>
#include <numeric>
#include <random>
#include <set>
#include <string>

namespace kinmocap {
namespace {

constexpr std::int64_t kPeriodUs = 33333;  // 30 fps
constexpr int kNumDevices = 3;

// How one device of a scenario behaves. Frames are generated for capture ticks [first_tick, end_tick)
// except `dropped_ticks`; each frame carries its true tick as the body id so tests can check grouping.
struct DeviceScenario {
  int first_tick = 0;
  int end_tick = 100;
  std::set<int> dropped_ticks;
  std::map<int, std::int64_t> jitter_us;  // per tick, added to the timestamp
  std::int64_t clock_ahead_us = 0;        // the device clock reads this much ahead of the master's
};

struct Expected {
  int sets_made = 0;
  int sets_with_all_devices = 0;
  std::array<int, kNumDevices> matched{};
  std::array<int, kNumDevices> dropped{};
  std::array<int, kNumDevices> unmatched{};
  bool expect_warning = false;
};

struct Scenario {
  std::string name;
  std::array<DeviceScenario, kNumDevices> devices;
  SyncOptions options;
  Expected expected;
};

void PrintTo(const Scenario& scenario, std::ostream* out) { *out << scenario.name; }

// Device 0 master (depth delay -80 µs), devices 1 and 2 subordinates at 160 / 320 µs (+80 µs depth).
std::vector<DeviceStream> MakeStreams(const Scenario& scenario) {
  std::vector<DeviceStream> streams(kNumDevices);
  for (int d = 0; d < kNumDevices; ++d) {
    DeviceInfo& info = streams[d].info;
    info.serial = "serial-" + std::to_string(d);
    info.role = d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate;
    info.subordinate_delay_off_master_us = 160 * d;
    info.depth_delay_off_color_us = d == 0 ? -80 : 80;
    info.fps = 30.0;
    const DeviceScenario& device = scenario.devices[d];
    for (int tick = device.first_tick; tick < device.end_tick; ++tick) {
      if (device.dropped_ticks.count(tick)) continue;
      BodyFrame frame;
      frame.device_index = d;
      const auto jitter = device.jitter_us.find(tick);
      const std::int64_t jitter_us = jitter == device.jitter_us.end() ? 0 : jitter->second;
      frame.device_timestamp =
          std::chrono::microseconds(1000000 + tick * kPeriodUs + info.subordinate_delay_off_master_us +
                                    info.depth_delay_off_color_us + jitter_us + device.clock_ahead_us);
      frame.bodies.emplace_back().id = static_cast<std::uint32_t>(tick + 1000);
      streams[d].frames.push_back(frame);
    }
  }
  return streams;
}

int TickOf(const std::vector<DeviceStream>& streams, int device, std::size_t frame) {
  return static_cast<int>(streams[device].frames[frame].bodies[0].id) - 1000;
}

// Every set holds frames of one capture tick, and every tick seen by >= 2 devices is in one set.
void ExpectGroupedByTick(const std::vector<DeviceStream>& streams, const SyncResult& result) {
  std::map<int, int> devices_per_tick;
  for (int d = 0; d < static_cast<int>(streams.size()); ++d) {
    for (std::size_t i = 0; i < streams[d].frames.size(); ++i) ++devices_per_tick[TickOf(streams, d, i)];
  }
  std::map<int, int> sets_per_tick;
  for (const SyncedSet& set : result.sets) {
    std::optional<int> tick;
    for (int d = 0; d < set.num_devices(); ++d) {
      if (!set.Has(d)) continue;
      const int t = TickOf(streams, d, *set.frame_index[d]);
      if (tick) {
        EXPECT_EQ(t, *tick) << "set at " << set.timestamp.count() << " us mixes capture ticks";
      }
      tick = t;
    }
    ASSERT_TRUE(tick.has_value());
    if (set.NumPresent() >= 2) ++sets_per_tick[*tick];
  }
  for (const auto& [tick, count] : sets_per_tick) EXPECT_EQ(count, 1) << "tick " << tick << " split";
}

Scenario Named(std::string name) {
  Scenario scenario;
  scenario.name = std::move(name);
  return scenario;
}

std::vector<Scenario> Scenarios() {
  std::vector<Scenario> scenarios;
  {
    Scenario s = Named("Nominal");
    s.expected = {100, 100, {100, 100, 100}, {0, 0, 0}, {0, 0, 0}, false};
    scenarios.push_back(s);
  }
  {
    Scenario s = Named("SubordinateDropsOneFrame");
    s.devices[1].dropped_ticks = {50};
    s.expected = {100, 99, {100, 99, 100}, {0, 1, 0}, {0, 0, 0}, false};
    scenarios.push_back(s);
  }
  {
    Scenario s = Named("MasterDropsOneFrame");
    s.devices[0].dropped_ticks = {30};
    s.expected = {100, 99, {99, 100, 100}, {1, 0, 0}, {0, 0, 0}, false};
    scenarios.push_back(s);
  }
  {
    // Device 2 started 5 frames before the others, device 1 three frames after: frame k of one
    // device is not frame k of another (P17).
    Scenario s = Named("DevicesStartSeveralFramesApart");
    s.devices[2].first_tick = -5;
    s.devices[1].first_tick = 3;
    s.expected = {105, 97, {100, 97, 100}, {0, 0, 0}, {0, 0, 5}, false};
    scenarios.push_back(s);
  }
  {
    // Device 1's clock reads 3 frames + 5 ms ahead; the configured clock offset re-aligns it.
    Scenario s = Named("ClockSeveralFramesAheadRealigned");
    s.devices[1].clock_ahead_us = 3 * kPeriodUs + 5000;
    s.options.clock_offset_us = {0, 3 * kPeriodUs + 5000, 0};
    s.expected = {100, 100, {100, 100, 100}, {0, 0, 0}, {0, 0, 0}, false};
    scenarios.push_back(s);
  }
  {
    // Without the offset, device 1 matches nothing (it is 3 frames + 5 ms off; never matched by
    // index): its frames form sets of their own and the report names it.
    Scenario s = Named("ClockSeveralFramesAheadNotRealigned");
    s.devices[1].clock_ahead_us = 3 * kPeriodUs + 5000;
    s.expected = {200, 0, {100, 0, 100}, {0, 0, 0}, {0, 100, 0}, true};
    scenarios.push_back(s);
  }
  {
    Scenario s = Named("JitterJustInsideTolerance");
    s.devices[1].jitter_us = {{10, 100}, {11, -100}, {12, 99}};
    s.devices[2].jitter_us = {{10, -100}, {20, 100}};
    s.expected = {100, 100, {100, 100, 100}, {0, 0, 0}, {0, 0, 0}, false};
    scenarios.push_back(s);
  }
  {
    // 101 µs late: not in the master's set; it forms its own set in the same capture slot.
    Scenario s = Named("JitterJustOutsideTolerance");
    s.devices[1].jitter_us = {{10, 101}};
    s.devices[2].jitter_us = {{20, -101}};
    s.expected = {102, 98, {100, 99, 99}, {0, 0, 0}, {0, 1, 1}, false};
    scenarios.push_back(s);
  }
  {
    Scenario s = Named("DeviceStops");
    s.devices[2].end_tick = 60;
    s.expected = {100, 60, {100, 100, 60}, {0, 0, 0}, {0, 0, 0}, false};
    scenarios.push_back(s);
  }
  {
    Scenario s = Named("MasterStopsOthersContinue");
    s.devices[0].end_tick = 40;
    s.expected = {100, 40, {40, 100, 100}, {0, 0, 0}, {0, 0, 0}, false};
    scenarios.push_back(s);
  }
  {
    // Dropped frames on two devices in the same tick, plus a stop: what is left still groups.
    Scenario s = Named("DropsAndStopCombined");
    s.devices[0].dropped_ticks = {5, 6};
    s.devices[1].dropped_ticks = {6, 70};
    s.devices[2].end_tick = 50;
    s.expected = {100, 48, {97, 98, 49}, {2, 2, 0}, {1, 0, 1}, false};
    scenarios.push_back(s);
  }
  {
    // Streams from different sessions: 10 s apart, nothing overlaps -> no sets and a warning.
    Scenario s = Named("NoOverlap");
    s.devices[1].first_tick = 300;
    s.devices[1].end_tick = 400;
    s.devices[2].first_tick = 600;
    s.devices[2].end_tick = 700;
    s.expected = {0, 0, {0, 0, 0}, {0, 0, 0}, {100, 100, 100}, true};
    scenarios.push_back(s);
  }
  {
    Scenario s = Named("TighterToleranceFifty");
    s.options.match_tolerance_us = 50;
    s.devices[1].jitter_us = {{10, 50}, {11, 51}};
    s.expected = {101, 99, {100, 99, 100}, {0, 0, 0}, {0, 1, 0}, false};
    scenarios.push_back(s);
  }
  return scenarios;
}

class SynchronizerScenarioTest : public ::testing::TestWithParam<Scenario> {};

TEST_P(SynchronizerScenarioTest, GroupsByTimeForEveryDeviceOrder) {
  const Scenario& scenario = GetParam();
  const std::vector<DeviceStream> base_streams = MakeStreams(scenario);
  const SyncResult base = Synchronize(base_streams, scenario.options);
  const Expected& e = scenario.expected;
  EXPECT_EQ(base.report.sets_made, e.sets_made);
  EXPECT_EQ(static_cast<int>(base.sets.size()), e.sets_made);
  EXPECT_EQ(base.report.sets_with_all_devices, e.sets_with_all_devices);
  EXPECT_THAT(base.report.frames_matched_per_device, ::testing::ElementsAreArray(e.matched));
  EXPECT_THAT(base.report.frames_dropped_per_device, ::testing::ElementsAreArray(e.dropped));
  EXPECT_THAT(base.report.frames_unmatched_per_device, ::testing::ElementsAreArray(e.unmatched));
  EXPECT_EQ(!base.report.warnings.empty(), e.expect_warning)
      << (base.report.warnings.empty() ? "" : base.report.warnings[0]);
  EXPECT_LE(base.report.max_residual_us, scenario.options.match_tolerance_us);
  ExpectGroupedByTick(base_streams, base);
  for (std::size_t i = 1; i < base.sets.size(); ++i)
    EXPECT_LE(base.sets[i - 1].timestamp, base.sets[i].timestamp);

  // Every permutation of the device order gives the same sets, devices permuted.
  std::array<int, kNumDevices> permutation{0, 1, 2};
  do {
    std::vector<DeviceStream> streams(kNumDevices);
    SyncOptions options = scenario.options;
    for (int i = 0; i < kNumDevices; ++i) {
      streams[i] = base_streams[permutation[i]];
      if (!options.clock_offset_us.empty())
        options.clock_offset_us[i] = scenario.options.clock_offset_us[permutation[i]];
    }
    const SyncResult result = Synchronize(streams, options);
    SCOPED_TRACE("permutation " + std::to_string(permutation[0]) + std::to_string(permutation[1]) +
                 std::to_string(permutation[2]));
    ASSERT_EQ(result.sets.size(), base.sets.size());
    for (std::size_t k = 0; k < base.sets.size(); ++k) {
      EXPECT_EQ(result.sets[k].timestamp, base.sets[k].timestamp);
      EXPECT_EQ(result.sets[k].max_residual_us, base.sets[k].max_residual_us);
      for (int i = 0; i < kNumDevices; ++i)
        EXPECT_EQ(result.sets[k].frame_index[i], base.sets[k].frame_index[permutation[i]]);
    }
    for (int i = 0; i < kNumDevices; ++i) {
      EXPECT_EQ(result.report.frames_matched_per_device[i], e.matched[permutation[i]]);
      EXPECT_EQ(result.report.frames_dropped_per_device[i], e.dropped[permutation[i]]);
      EXPECT_EQ(result.report.frames_unmatched_per_device[i], e.unmatched[permutation[i]]);
    }
    EXPECT_EQ(result.report.warnings.size(), base.report.warnings.size());
  } while (std::next_permutation(permutation.begin(), permutation.end()));
}

INSTANTIATE_TEST_SUITE_P(Scenarios,
                         SynchronizerScenarioTest,
                         ::testing::ValuesIn(Scenarios()),
                         [](const ::testing::TestParamInfo<Scenario>& param_info) {
                           return param_info.param.name;
                         });

TEST(Synchronizer, NominalSetTimestampIsMasterColourTime) {
  Scenario scenario;
  scenario.devices[0].end_tick = 3;
  scenario.devices[1].end_tick = 3;
  scenario.devices[2].end_tick = 3;
  const SyncResult result = Synchronize(MakeStreams(scenario), SyncOptions{});
  ASSERT_EQ(result.sets.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(result.sets[k].timestamp.count(), 1000000 + k * kPeriodUs);
    EXPECT_EQ(result.sets[k].max_residual_us, 0);
    EXPECT_EQ(result.sets[k].NumPresent(), 3);
  }
}

TEST(Synchronizer, RandomJitterWellInsideToleranceKeepsEverySet) {
  Scenario scenario;
  std::mt19937 rng(3);
  std::uniform_int_distribution<std::int64_t> jitter(-45, 45);
  for (auto& device : scenario.devices) {
    for (int tick = 0; tick < 100; ++tick) device.jitter_us[tick] = jitter(rng);
  }
  scenario.devices[0].jitter_us.clear();  // the master defines the set time
  const std::vector<DeviceStream> streams = MakeStreams(scenario);
  const SyncResult result = Synchronize(streams, SyncOptions{});
  EXPECT_EQ(result.report.sets_with_all_devices, 100);
  EXPECT_LE(result.report.max_residual_us, 45);
  ExpectGroupedByTick(streams, result);
}

TEST(Synchronizer, UnsortedInputIsMatchedInTimeOrderWithAWarning) {
  Scenario scenario;
  const std::vector<DeviceStream> sorted = MakeStreams(scenario);
  std::vector<DeviceStream> shuffled = sorted;
  std::mt19937 rng(5);
  std::shuffle(shuffled[1].frames.begin(), shuffled[1].frames.end(), rng);
  const SyncResult result = Synchronize(shuffled, SyncOptions{});
  EXPECT_EQ(result.report.sets_with_all_devices, 100);
  EXPECT_GT(result.report.frames_out_of_order_per_device[1], 0);
  EXPECT_EQ(result.report.frames_out_of_order_per_device[0], 0);
  ASSERT_FALSE(result.report.warnings.empty());
  EXPECT_THAT(result.report.warnings[0], ::testing::HasSubstr("serial-1"));
  EXPECT_THAT(result.report.warnings[0], ::testing::HasSubstr("out of device-timestamp order"));
  ExpectGroupedByTick(shuffled, result);  // frame_index refers to the shuffled vector
}

TEST(Synchronizer, DuplicateTimestampsCannotShareASet) {
  Scenario scenario;
  std::vector<DeviceStream> streams = MakeStreams(scenario);
  streams[1].frames.insert(streams[1].frames.begin() + 11, streams[1].frames[10]);
  const SyncResult result = Synchronize(streams, SyncOptions{});
  EXPECT_EQ(result.report.sets_with_all_devices, 100);
  EXPECT_EQ(result.report.frames_unmatched_per_device[1], 1);
  ASSERT_FALSE(result.report.warnings.empty());
  EXPECT_THAT(result.report.warnings[0], ::testing::HasSubstr("duplicate"));
}

TEST(Synchronizer, OneDeviceFromAnotherSessionIsNamed) {
  Scenario scenario;
  scenario.devices[2].first_tick = 500;
  scenario.devices[2].end_tick = 600;
  const SyncResult result = Synchronize(MakeStreams(scenario), SyncOptions{});
  EXPECT_EQ(result.report.frames_matched_per_device[0], 100);
  EXPECT_EQ(result.report.frames_matched_per_device[2], 0);
  ASSERT_EQ(result.report.warnings.size(), 1u);
  EXPECT_THAT(result.report.warnings[0], ::testing::HasSubstr("serial-2"));
  EXPECT_THAT(result.report.warnings[0], ::testing::HasSubstr("none of its 100 frames"));
}

TEST(Synchronizer, MinDevicesPerSetDropsSingletons) {
  Scenario scenario;
  scenario.devices[2].first_tick = -5;
  SyncOptions options;
  options.min_devices_per_set = 2;
  const SyncResult result = Synchronize(MakeStreams(scenario), options);
  EXPECT_EQ(result.report.sets_made, 100);
  EXPECT_EQ(result.report.frames_unmatched_per_device[2], 5);
}

TEST(Synchronizer, EmptyInputsGiveNoSets) {
  EXPECT_TRUE(Synchronize({}, SyncOptions{}).sets.empty());
  std::vector<DeviceStream> streams(2);
  const SyncResult result = Synchronize(streams, SyncOptions{});
  EXPECT_TRUE(result.sets.empty());
  EXPECT_EQ(result.report.warnings.size(), 2u);  // both streams have no frames
}

TEST(Synchronizer, BadOptionsThrow) {
  const std::vector<DeviceStream> streams = MakeStreams(Scenario{});
  SyncOptions one_frame;
  one_frame.match_tolerance_us = 33000;  // the original system's tolerance (P1)
  EXPECT_THROW(Synchronize(streams, one_frame), std::invalid_argument);
  SyncOptions zero;
  zero.match_tolerance_us = 0;
  EXPECT_THROW(zero.Check(), std::invalid_argument);
  SyncOptions offsets;
  offsets.clock_offset_us = {0, 0};
  EXPECT_THROW(Synchronize(streams, offsets), std::invalid_argument);
  SyncOptions too_many;
  too_many.min_devices_per_set = 4;
  EXPECT_THROW(Synchronize(streams, too_many), std::invalid_argument);
  std::vector<DeviceStream> bad_fps = streams;
  bad_fps[1].info.fps = 0.0;
  EXPECT_THROW(Synchronize(bad_fps, SyncOptions{}), std::invalid_argument);
  // 100 µs is fine at 5 fps; 20 ms is not (half of 33.3 ms at 30 fps is 16.7 ms).
  SyncOptions wide;
  wide.match_tolerance_us = 20000;
  EXPECT_THROW(Synchronize(streams, wide), std::invalid_argument);
}

TEST(Synchronizer, AlignedTimestampRemovesConfiguredDelays) {
  DeviceInfo info;
  info.subordinate_delay_off_master_us = 320;
  info.depth_delay_off_color_us = 80;
  EXPECT_EQ(AlignedTimestampUs(info, std::chrono::microseconds(10400)), 10000);
  EXPECT_EQ(AlignedTimestampUs(info, std::chrono::microseconds(10400), 400), 9600);
}

}  // namespace
}  // namespace kinmocap
