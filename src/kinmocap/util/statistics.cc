#include "kinmocap/util/statistics.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace kinmocap {

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  double median = *mid;
  if (values.size() % 2 == 0) median = 0.5 * (median + *std::max_element(values.begin(), mid));
  return median;
}

double Percentile(std::vector<double> values, double fraction) {
  THROW_CHECK(fraction > 0.0 && fraction <= 1.0, "a percentile's fraction must be in (0, 1]");
  if (values.empty()) return 0.0;
  const auto rank = static_cast<std::size_t>(std::ceil(fraction * static_cast<double>(values.size())));
  const auto k = static_cast<std::ptrdiff_t>(std::min(values.size(), std::max<std::size_t>(rank, 1)) - 1);
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[static_cast<std::size_t>(k)];
}

BoundedSample::BoundedSample(std::size_t capacity) : capacity_(std::max<std::size_t>(capacity, 1)) {}

void BoundedSample::Add(double value) {
  if (count_++ % stride_ != 0) return;
  if (kept_.empty()) kept_.reserve(capacity_ + 1);  // never more than this, and no growth by doubling
  kept_.push_back(value);
  if (kept_.size() <= capacity_) return;
  // Keep the values at even positions (indices that are multiples of the doubled stride).
  std::size_t out = 0;
  for (std::size_t i = 0; i < kept_.size(); i += 2) kept_[out++] = kept_[i];
  kept_.resize(out);
  stride_ *= 2;
}

double BoundedSample::Median() const { return kinmocap::Median(kept_); }

}  // namespace kinmocap
