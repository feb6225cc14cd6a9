#include "kinmocap/util/statistics.h"

#include <algorithm>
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

}  // namespace kinmocap
