#include "kinmocap/net/host_clock.h"

namespace kinmocap {

void HostClockEstimator::Add(std::int64_t t0, std::int64_t t1, std::int64_t t2, std::int64_t t3) {
  if (t0 <= 0 || t1 <= 0 || t2 <= 0 || t3 <= 0) return;
  const std::int64_t round_trip = (t3 - t0) - (t2 - t1);
  if (round_trip < 0 || t3 < t0 || t2 < t1) return;
  Sample sample;
  sample.round_trip_us = round_trip;
  // Halved after adding: (a + b) / 2 without overflow for clock values far below 2^62.
  sample.offset_us = ((t1 - t0) + (t2 - t3)) / 2;
  samples_.push_back(sample);
  if (samples_.size() > window_) samples_.pop_front();
  ++exchanges_;
}

const HostClockEstimator::Sample* HostClockEstimator::Best() const {
  const Sample* best = nullptr;
  for (const Sample& s : samples_) {
    if (best == nullptr || s.round_trip_us < best->round_trip_us) best = &s;
  }
  return best;
}

std::int64_t HostClockEstimator::offset_us() const {
  const Sample* best = Best();
  return best != nullptr ? best->offset_us : 0;
}

std::int64_t HostClockEstimator::round_trip_us() const {
  const Sample* best = Best();
  return best != nullptr ? best->round_trip_us : 0;
}

}  // namespace kinmocap
