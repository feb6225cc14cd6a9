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

TEST(Percentile, IsTheNearestRank) {
  std::vector<double> values;
  for (int i = 100; i >= 1; --i) values.push_back(i);
  EXPECT_EQ(Percentile(values, 0.99), 99.0);
  EXPECT_EQ(Percentile(values, 1.0), 100.0);
  EXPECT_EQ(Percentile(values, 0.001), 1.0);
  EXPECT_EQ(Percentile({4.0, 1.0, 3.0, 2.0}, 0.5), 2.0);  // the lower middle, not the mean
  EXPECT_EQ(Percentile({}, 0.5), 0.0);
  EXPECT_EQ(values.front(), 100.0);  // the input is untouched
  EXPECT_THROW(Percentile(values, 0.0), std::invalid_argument);
}

TEST(BoundedSample, KeepsEveryValueUpToItsCapacity) {
  BoundedSample sample(100);
  std::vector<double> all;
  for (int i = 0; i < 100; ++i) {
    const double v = static_cast<double>((i * 37) % 101);
    sample.Add(v);
    all.push_back(v);
  }
  EXPECT_TRUE(sample.exact());
  EXPECT_EQ(sample.count(), 100);
  EXPECT_EQ(sample.kept(), all);
  EXPECT_EQ(sample.Median(), Median(all));
}

TEST(BoundedSample, BeyondItsCapacityKeepsAUniformSubsampleAndStaysBounded) {
  BoundedSample sample(1000);
  for (int i = 0; i < 1'000'000; ++i) sample.Add(static_cast<double>(i));
  EXPECT_FALSE(sample.exact());
  EXPECT_EQ(sample.count(), 1'000'000);
  EXPECT_LE(sample.kept().size(), 1000u);
  EXPECT_GE(sample.kept().size(), 500u);
  // Every 1024th value (stride doubled ten times): uniform, so the median is near the true one.
  EXPECT_EQ(sample.kept()[0], 0.0);
  EXPECT_EQ(sample.kept()[1] - sample.kept()[0], 1024.0);
  EXPECT_NEAR(sample.Median(), 499'999.5, 1024.0);
}

}  // namespace
}  // namespace kinmocap
