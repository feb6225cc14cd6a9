// File: host_clock.h
// -----------------------------------------------------------------------------
// How far a node's host clock is from the server's, for latency figures only
// (device timestamps, never host clocks, are what synchronization uses). The
// method is NTP's on-wire exchange (RFC 5905, 8): the server sends a probe at
// t0 (its clock), the node receives it at t1 and answers at t2 (its clock), the
// server receives the answer at t3. Then
//   offset (node - server) = ((t1 - t0) + (t2 - t3)) / 2
//   round trip             = (t3 - t0) - (t2 - t1)
// and the offset is exact when both ways take equally long; its error is at most
// half the round trip. Of the last `window` exchanges the one with the smallest
// round trip is used (NTP's clock filter, simplified): queueing delays only add
// to a round trip. On one host both clocks are the same CLOCK_MONOTONIC and the
// estimate is the asymmetry of the two ways, a few µs over loopback.
//
// Example:
//   HostClockEstimator clock;
//   clock.Add(t0, t1, t2, t3);
//   if (clock.valid()) arrival_on_server = node_time - clock.offset_us();
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>

namespace kinmocap {

class HostClockEstimator {
 public:
  explicit HostClockEstimator(std::size_t window = 16) : window_(window < 1 ? 1 : window) {}

  // One exchange (µs). Ignored when inconsistent (a negative round trip, a time of 0).
  void Add(std::int64_t t0_server_send,
           std::int64_t t1_node_receive,
           std::int64_t t2_node_send,
           std::int64_t t3_server_receive);

  bool valid() const { return !samples_.empty(); }
  // Node clock minus server clock, µs (0 before any exchange).
  std::int64_t offset_us() const;
  // The round trip of the exchange used, µs: twice the bound on the offset's error.
  std::int64_t round_trip_us() const;
  std::size_t exchanges() const { return exchanges_; }

 private:
  struct Sample {
    std::int64_t offset_us = 0, round_trip_us = 0;
  };
  const Sample* Best() const;
  std::size_t window_;
  std::deque<Sample> samples_;
  std::size_t exchanges_ = 0;
};

}  // namespace kinmocap
