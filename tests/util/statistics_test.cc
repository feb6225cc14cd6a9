#include "kinmocap/util/statistics.h"

#include <gtest/gtest.h>

#include <vector>

namespace kinmocap {
namespace {

TEST(Median, OddCountIsTheMiddleValue) { EXPECT_EQ(Median({5.0, -1.0, 3.0}), 3.0); }

TEST(Median, EvenCountIsTheMeanOfTheTwoMiddleValues) { EXPECT_EQ(Median({4.0, 1.0, 10.0, 2.0}), 3.0); }

TEST(Median, RobustToOneOutlierAndLeavesTheInputUntouched) {
  const std::vector<double> values = {1.0, 2.0, 1e9, 3.0, 2.5};
  EXPECT_EQ(Median(values), 2.5);
  EXPECT_EQ(values[2], 1e9);
}

TEST(Median, NoValuesIsZero) { EXPECT_EQ(Median({}), 0.0); }

}  // namespace
}  // namespace kinmocap
