#include "kinmocap/net/host_clock.h"

#include <gtest/gtest.h>

namespace kinmocap {
namespace {

// A node whose clock is `offset` ahead of the server's, and ways that take `out` and `back` µs.
void Exchange(HostClockEstimator* clock,
              std::int64_t t0,
              std::int64_t offset,
              std::int64_t out,
              std::int64_t hold,
              std::int64_t back) {
  const std::int64_t t1 = t0 + out + offset;
  const std::int64_t t2 = t1 + hold;
  const std::int64_t t3 = t2 - offset + back;
  clock->Add(t0, t1, t2, t3);
}

TEST(HostClockEstimatorTest, SymmetricWaysGiveTheOffsetExactly) {
  HostClockEstimator clock;
  EXPECT_FALSE(clock.valid());
  Exchange(&clock, 1'000'000, 123'456, 80, 5'000, 80);
  ASSERT_TRUE(clock.valid());
  EXPECT_EQ(clock.offset_us(), 123'456);
  EXPECT_EQ(clock.round_trip_us(), 160);  // the node's hold is not part of the round trip
}

TEST(HostClockEstimatorTest, NegativeOffsetToo) {
  HostClockEstimator clock;
  Exchange(&clock, 50'000'000, -7'000'000, 100, 1'000, 100);
  EXPECT_EQ(clock.offset_us(), -7'000'000);
}

TEST(HostClockEstimatorTest, AsymmetryErrsByHalfTheDifferenceAndTheLeastDelayedExchangeWins) {
  HostClockEstimator clock(4);
  // A queued exchange: 5 ms out, 0.1 ms back -> the estimate is off by (5 - 0.1) / 2 ms.
  Exchange(&clock, 1'000'000, 2'000, 5'000, 100, 100);
  EXPECT_EQ(clock.offset_us(), 2'000 + (5'000 - 100) / 2);
  EXPECT_EQ(clock.round_trip_us(), 5'100);
  // A quick one replaces it: the smallest round trip is used.
  Exchange(&clock, 2'000'000, 2'000, 60, 100, 40);
  EXPECT_EQ(clock.offset_us(), 2'010);
  EXPECT_EQ(clock.round_trip_us(), 100);
  // The error bound holds: |estimate - true| <= round trip / 2.
  EXPECT_LE(std::abs(clock.offset_us() - 2'000), clock.round_trip_us() / 2);
  // Once the quick exchange leaves the window (4 newer ones), the best of those is used.
  for (int i = 0; i < 4; ++i) Exchange(&clock, 3'000'000 + i * 1'000'000, 2'000, 300, 100, 300);
  EXPECT_EQ(clock.offset_us(), 2'000);
  EXPECT_EQ(clock.round_trip_us(), 600);
  EXPECT_EQ(clock.exchanges(), 6u);
}

TEST(HostClockEstimatorTest, InconsistentExchangesAreIgnored) {
  HostClockEstimator clock;
  clock.Add(0, 10, 20, 30);               // a time of 0: no probe answered yet
  clock.Add(1'000, 900, 800, 2'000);      // the node answered before it received
  clock.Add(1'000, 2'000, 2'100, 900);    // received back before it was sent
  clock.Add(1'000, 5'000, 9'000, 2'000);  // a hold longer than the round trip
  EXPECT_FALSE(clock.valid());
  EXPECT_EQ(clock.offset_us(), 0);
}

}  // namespace
}  // namespace kinmocap
