#include "kinmocap/sync/timestamp_matcher.h"

#include <cstdint>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <optional>
#include <random>
#include <stdexcept>
#include <vector>

namespace kinmocap {
namespace {

using ::testing::ElementsAre;
using ::testing::Optional;

constexpr std::optional<std::size_t> kNone = std::nullopt;

// The rule of timestamp_matcher.h written out the slow way: every index, nearest first, ties by `tie`.
std::optional<std::size_t> BruteForceNearest(const std::vector<std::int64_t>& reference,
                                             std::int64_t query,
                                             std::int64_t tolerance,
                                             TimestampTie tie,
                                             const std::vector<bool>& available) {
  std::optional<std::size_t> best;
  for (std::size_t i = 0; i < reference.size(); ++i) {
    const std::int64_t distance = reference[i] > query ? reference[i] - query : query - reference[i];
    if (distance > tolerance || !available[i]) continue;
    const std::int64_t best_distance =
        best ? (reference[*best] > query ? reference[*best] - query : query - reference[*best]) : 0;
    if (!best || distance < best_distance || (distance == best_distance && tie == TimestampTie::kLast))
      best = i;
  }
  return best;
}

TEST(NearestTimestamp, NearestWithinTolerance) {
  const std::vector<std::int64_t> reference = {100, 200, 300};
  EXPECT_THAT(NearestTimestamp(reference, 190, 50), Optional(1u));
  EXPECT_THAT(NearestTimestamp(reference, 260, 50), Optional(2u));
  EXPECT_EQ(NearestTimestamp(reference, 150 + 1000, 50), kNone);
  EXPECT_EQ(NearestTimestamp(reference, 40, 50), kNone);
}

TEST(NearestTimestamp, ToleranceBoundaryIsIncluded) {
  const std::vector<std::int64_t> reference = {1000};
  EXPECT_THAT(NearestTimestamp(reference, 1100, 100), Optional(0u));
  EXPECT_THAT(NearestTimestamp(reference, 900, 100), Optional(0u));
  EXPECT_EQ(NearestTimestamp(reference, 1101, 100), kNone);
  EXPECT_EQ(NearestTimestamp(reference, 899, 100), kNone);
  EXPECT_THAT(NearestTimestamp(reference, 1000, 0), Optional(0u));  // tolerance 0: exact matches only
  EXPECT_EQ(NearestTimestamp(reference, 1001, 0), kNone);
  const std::vector<double> seconds = {1.0};
  EXPECT_THAT(NearestTimestamp(seconds, 1.25, 0.25), Optional(0u));
  EXPECT_EQ(NearestTimestamp(seconds, 1.2500001, 0.25), kNone);
}

TEST(NearestTimestamp, TiesGoToTheFirstOrTheLast) {
  const std::vector<std::int64_t> reference = {100, 200};
  EXPECT_THAT(NearestTimestamp(reference, 150, 50, TimestampTie::kFirst), Optional(0u));
  EXPECT_THAT(NearestTimestamp(reference, 150, 50, TimestampTie::kLast), Optional(1u));
  // In any order the tie is by index, not by time.
  const std::vector<std::int64_t> unsorted = {200, 100};
  EXPECT_THAT(NearestTimestamp(unsorted, 150, 50, TimestampTie::kFirst), Optional(0u));
  EXPECT_THAT(NearestTimestamp(unsorted, 150, 50, TimestampTie::kLast), Optional(1u));
  // A strictly nearer reference beats the tie rule.
  EXPECT_THAT(NearestTimestamp(reference, 151, 50, TimestampTie::kFirst), Optional(1u));
  EXPECT_THAT(NearestTimestamp(reference, 149, 50, TimestampTie::kLast), Optional(0u));
}

TEST(NearestTimestamp, DuplicatesAndAvailability) {
  const std::vector<std::int64_t> reference = {100, 200, 200, 200, 300};
  EXPECT_THAT(NearestTimestamp(reference, 210, 20, TimestampTie::kFirst), Optional(1u));
  EXPECT_THAT(NearestTimestamp(reference, 210, 20, TimestampTie::kLast), Optional(3u));
  // The caller's filter: the first duplicate taken, the next one matches; all taken, none.
  std::vector<bool> taken(reference.size(), false);
  auto free = [&](std::size_t i) { return !taken[i]; };
  taken[1] = true;
  EXPECT_THAT(NearestTimestamp(reference, 210, 20, TimestampTie::kFirst, free), Optional(2u));
  taken[2] = taken[3] = true;
  EXPECT_EQ(NearestTimestamp(reference, 210, 20, TimestampTie::kFirst, free), kNone);
  // ... or a farther one within the tolerance.
  EXPECT_THAT(NearestTimestamp(reference, 210, 100, TimestampTie::kFirst, free), Optional(4u));
}

TEST(NearestTimestamp, Empty) {
  const std::vector<std::int64_t> none;
  EXPECT_EQ(NearestTimestamp(none, 0, 1000), kNone);
  const SortedTimestamps<std::int64_t> sorted(none);
  EXPECT_EQ(sorted.Nearest(0, 1000), kNone);
  EXPECT_THAT(AssignToSlots(none, std::vector<std::int64_t>{1, 2}, 10), ElementsAre());
  const std::vector<std::int64_t> slots = {5};
  EXPECT_THAT(AssignToSlots(slots, none, 10), ElementsAre(kNone));
}

TEST(SortedTimestamps, UnsortedInputIsRefused) {
  const std::vector<std::int64_t> unsorted = {100, 300, 200};
  EXPECT_THROW(SortedTimestamps<std::int64_t>{unsorted}, std::invalid_argument);
  const std::vector<std::int64_t> equal = {100, 100, 200};  // non-decreasing is fine
  EXPECT_NO_THROW(SortedTimestamps<std::int64_t>{equal});
  // The slot assigner takes any order (linear search then) with the same result.
  SlotAssigner<std::int64_t> assigner(unsorted, 30);
  EXPECT_THAT(assigner.Offer(210), Optional(2u));
  EXPECT_THAT(assigner.Offer(95), Optional(0u));
}

TEST(SortedTimestamps, SameAsTheLinearRuleOnRandomTimelines) {
  std::mt19937 random(12);
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<std::int64_t> reference(random() % 12);
    std::int64_t t = static_cast<std::int64_t>(random() % 50) - 25;
    for (std::int64_t& x : reference)
      x = t += random() % 4 == 0 ? 0 : static_cast<std::int64_t>(random() % 30);
    std::vector<bool> available(reference.size());
    for (std::size_t i = 0; i < available.size(); ++i) available[i] = random() % 3 != 0;
    const SortedTimestamps<std::int64_t> sorted(reference);
    const std::int64_t query = static_cast<std::int64_t>(random() % 400) - 50;
    const std::int64_t tolerance = static_cast<std::int64_t>(random() % 40);
    for (TimestampTie tie : {TimestampTie::kFirst, TimestampTie::kLast}) {
      auto allowed = [&](std::size_t i) { return static_cast<bool>(available[i]); };
      const std::optional<std::size_t> expected =
          BruteForceNearest(reference, query, tolerance, tie, available);
      EXPECT_EQ(sorted.Nearest(query, tolerance, tie, allowed), expected) << "trial " << trial;
      EXPECT_EQ(NearestTimestamp(reference, query, tolerance, tie, allowed), expected) << "trial " << trial;
    }
  }
}

TEST(AssignToSlots, AtMostOneQueryPerSlotNearestWins) {
  const std::vector<std::int64_t> slots = {0, 100, 200};
  // 5 and 98 / 103 compete: the nearer one of each pair holds the slot; 150 is out of tolerance.
  const std::vector<std::int64_t> queries = {5, 2, 98, 103, 150, 199};
  EXPECT_THAT(AssignToSlots(slots, queries, 25), ElementsAre(Optional(1u), Optional(2u), Optional(5u)));
  // At equal distance the earlier query keeps the slot.
  EXPECT_THAT(AssignToSlots(slots, std::vector<std::int64_t>{90, 110}, 25),
              ElementsAre(kNone, Optional(0u), kNone));
  // A query whose nearest slot is held by a nearer one is dropped, not moved to another slot.
  EXPECT_THAT(AssignToSlots(slots, std::vector<std::int64_t>{100, 140}, 50),
              ElementsAre(kNone, Optional(0u), kNone));
}

TEST(SlotAssigner, OfferReportsTheSlotAndHolderDistance) {
  const std::vector<std::int64_t> slots = {1000, 2000};
  SlotAssigner<std::int64_t> assigner(slots, 100, TimestampTie::kLast);
  EXPECT_EQ(assigner.holder_distance(0), std::nullopt);
  EXPECT_THAT(assigner.Offer(1040), Optional(0u));
  EXPECT_THAT(assigner.holder_distance(0), Optional(40));
  EXPECT_EQ(assigner.Offer(960), kNone);  // as far: the holder keeps it
  EXPECT_THAT(assigner.Offer(1010), Optional(0u));
  EXPECT_THAT(assigner.holder_distance(0), Optional(10));
  EXPECT_EQ(assigner.Offer(1500), kNone);  // out of tolerance of both
  // A tie between the two slots (tolerance 500) goes to the later one (kLast).
  SlotAssigner<std::int64_t> wide(slots, 500, TimestampTie::kLast);
  EXPECT_THAT(wide.Offer(1500), Optional(1u));
}

}  // namespace
}  // namespace kinmocap
