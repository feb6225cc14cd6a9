// File: statistics.h
// -----------------------------------------------------------------------------
// Small order statistics shared by the modules (residual summaries, robust
// offsets and spreads).
//
// Example:
//   const double median_mm = Median(residuals_mm);  // residuals_mm unchanged (taken by value)
#pragma once

#include <vector>

namespace kinmocap {

// The median of `values`: the middle value, or the mean of the two middle values for an even count;
// 0 for no values. O(n) (std::nth_element on the copy).
double Median(std::vector<double> values);

}  // namespace kinmocap
