// File: live_arrivals.h
// -----------------------------------------------------------------------------
// Test and benchmark helper (tests/pipeline/live_fusion_test.cc, benchmarks/live_pipeline_benchmark.cc):
// the frames of simulated device streams as a live rig delivers them to the pipeline — each device's
// tracker latency 15 + 3·d ms plus 0–6 ms of noise (std::mt19937 seed 3), the arrival on the host clock
// = device timestamp + that, all devices interleaved by arrival. Sequence numbers count each device's
// frames from 0.
//
// Example:
//   for (const LiveArrival& a : LiveArrivals(sim.streams)) { sync.Add(a.frame, a.host_us); ... }
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/model/live_frame.h"

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

namespace kinmocap::testing {

struct LiveArrival {
  LiveBodyFrame frame;
  std::int64_t host_us = 0;  // arrival, host clock (also frame.host_timestamp_us)
};

inline std::vector<LiveArrival> LiveArrivals(const std::vector<DeviceStream>& streams) {
  std::vector<LiveArrival> arrivals;
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> noise(0, 6000);
  for (std::size_t d = 0; d < streams.size(); ++d) {
    std::int64_t sequence = 0;
    for (const BodyFrame& frame : streams[d].frames) {
      LiveArrival a;
      a.frame.frame = frame;
      a.frame.frame.device_index = static_cast<int>(d);
      a.frame.sequence = sequence++;
      a.frame.tracker_latency_us = 15000 + 3000 * static_cast<std::int64_t>(d);
      a.host_us = frame.device_timestamp.count() + a.frame.tracker_latency_us + noise(rng);
      a.frame.host_timestamp_us = a.host_us;
      arrivals.push_back(std::move(a));
    }
  }
  std::stable_sort(arrivals.begin(), arrivals.end(), [](const LiveArrival& a, const LiveArrival& b) {
    return a.host_us < b.host_us;
  });
  return arrivals;
}

}  // namespace kinmocap::testing
