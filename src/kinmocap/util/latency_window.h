// File: latency_window.h
// -----------------------------------------------------------------------------
// The latencies of the last N events of a stream (a ring), and their nearest-rank
// percentiles (util/statistics.h Percentile), for the live outputs' and the rig
// server's figures: the WebSocket endpoints, the VMC sender, the DDS fused
// publisher, each node's transport. Thread-safe: Add from the sending thread,
// Summary from any.
//
// Example:
//   LatencyWindow window(1024);
//   window.Add(0.21);
//   const LatencyWindow::Summary s = window.Summarize();  // s.p99_ms
#pragma once

#include <cstddef>
#include <mutex>
#include <vector>

namespace kinmocap {

class LatencyWindow {
 public:
  explicit LatencyWindow(std::size_t capacity);  // >= 1
  void Add(double ms);

  struct Summary {
    std::size_t count = 0;                            // values held (<= capacity)
    double p50_ms = 0.0, p99_ms = 0.0, max_ms = 0.0;  // 0 when empty
  };
  Summary Summarize() const;

 private:
  const std::size_t capacity_;
  mutable std::mutex mutex_;
  std::vector<double> values_;
  std::size_t next_ = 0;  // where the next value goes once the ring is full
};

}  // namespace kinmocap
