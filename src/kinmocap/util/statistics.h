// File: statistics.h
// -----------------------------------------------------------------------------
// Small order statistics shared by the modules (residual summaries, robust
// offsets and spreads, latency percentiles).
//
// Example:
//   const double median_mm = Median(residuals_mm);  // residuals_mm unchanged (taken by value)
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace kinmocap {

// The median of `values`: the middle value, or the mean of the two middle values for an even count;
// 0 for no values. O(n) (std::nth_element on the copy).
double Median(std::vector<double> values);

// The nearest-rank percentile of `values`: the smallest value that at least `fraction` of the values are at
// or below (fraction in (0, 1]; 0.99 for p99); 0 for no values. O(n) (std::nth_element on the copy).
double Percentile(std::vector<double> values, double fraction);

// A bounded, deterministic sample of a stream of values, for medians over takes of any length: it
// keeps every value while at most `capacity` have been added (the median is then exact), and beyond
// that every 2nd, 4th, 8th ... value in the order added (a uniform subsample of at most `capacity`
// values), so its memory never exceeds `capacity` doubles.
class BoundedSample {
 public:
  explicit BoundedSample(std::size_t capacity);
  void Add(double value);
  std::int64_t count() const { return count_; }  // values added
  bool exact() const { return stride_ == 1; }    // every value kept
  double Median() const;                         // of the kept values; 0 for none
  const std::vector<double>& kept() const { return kept_; }

 private:
  std::size_t capacity_;
  std::int64_t count_ = 0;
  std::int64_t stride_ = 1;
  std::vector<double> kept_;
};

}  // namespace kinmocap
