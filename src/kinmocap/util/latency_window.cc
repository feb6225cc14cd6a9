#include "kinmocap/util/latency_window.h"

#include "kinmocap/util/check.h"
#include "kinmocap/util/statistics.h"

#include <algorithm>

namespace kinmocap {

LatencyWindow::LatencyWindow(std::size_t capacity) : capacity_(capacity) {
  THROW_CHECK(capacity >= 1, "LatencyWindow needs a capacity of at least 1");
  values_.reserve(capacity);
}

void LatencyWindow::Add(double ms) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (values_.size() < capacity_) {
    values_.push_back(ms);
    return;
  }
  values_[next_] = ms;
  next_ = (next_ + 1) % capacity_;
}

LatencyWindow::Summary LatencyWindow::Summarize() const {
  std::vector<double> values;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    values = values_;
  }
  Summary summary;
  summary.count = values.size();
  if (values.empty()) return summary;
  summary.max_ms = *std::max_element(values.begin(), values.end());
  summary.p50_ms = Percentile(values, 0.5);
  summary.p99_ms = Percentile(std::move(values), 0.99);
  return summary;
}

}  // namespace kinmocap
