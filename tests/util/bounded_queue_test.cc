#include "kinmocap/util/bounded_queue.h"

#include <atomic>
#include <chrono>
#include <gtest/gtest.h>
#include <thread>
#include <vector>

namespace kinmocap {
namespace {

using std::chrono::milliseconds;

TEST(BoundedQueue, KeepsOrderWithinItsCapacity) {
  BoundedQueue<int> queue(3);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(queue.Push(i));
  int item = -1;
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(queue.Pop(&item, milliseconds(0)), PopResult::kItem);
    EXPECT_EQ(item, i);
  }
  EXPECT_EQ(queue.Pop(&item, milliseconds(1)), PopResult::kTimeout);
  EXPECT_EQ(queue.dropped(), 0);
}

TEST(BoundedQueue, WhenFullDropsTheOldestAndCountsIt) {
  BoundedQueue<int> queue(2);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(queue.Push(i));  // never refuses, never waits
  EXPECT_EQ(queue.size(), 2u);
  EXPECT_EQ(queue.pushed(), 5);
  EXPECT_EQ(queue.dropped(), 3);
  EXPECT_EQ(queue.high_water(), 2u);
  int item = -1;
  ASSERT_TRUE(queue.TryPop(&item));
  EXPECT_EQ(item, 3);
  ASSERT_TRUE(queue.TryPop(&item));
  EXPECT_EQ(item, 4);
  EXPECT_FALSE(queue.TryPop(&item));
}

TEST(BoundedQueue, CloseDrainsWhatIsLeftThenSaysClosed) {
  BoundedQueue<int> queue(4);
  queue.Push(7);
  queue.Close();
  EXPECT_FALSE(queue.Push(8));
  int item = -1;
  EXPECT_EQ(queue.Pop(&item, milliseconds(0)), PopResult::kItem);
  EXPECT_EQ(item, 7);
  EXPECT_EQ(queue.Pop(&item, milliseconds(1000)), PopResult::kClosed);  // at once, not after the timeout
}

TEST(BoundedQueue, CloseWakesAWaitingConsumer) {
  BoundedQueue<int> queue(1);
  std::atomic<bool> woke{false};
  std::thread consumer([&] {
    int item = 0;
    EXPECT_EQ(queue.Pop(&item, std::chrono::seconds(30)), PopResult::kClosed);
    woke = true;
  });
  std::this_thread::sleep_for(milliseconds(20));
  queue.Close();
  consumer.join();
  EXPECT_TRUE(woke);
}

// A producer that never waits and a slow consumer: every item is either received (in order) or counted as
// dropped, and the queue never holds more than its capacity.
TEST(BoundedQueue, SlowConsumerLosesOnlyCountedItemsInOrder) {
  constexpr int kItems = 20000;
  BoundedQueue<int> queue(16);
  std::vector<int> received;
  std::thread consumer([&] {
    int item = 0;
    while (queue.Pop(&item, milliseconds(100)) != PopResult::kClosed) {
      received.push_back(item);
      if (received.size() % 64 == 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  });
  for (int i = 0; i < kItems; ++i) queue.Push(i);
  queue.Close();
  consumer.join();
  EXPECT_EQ(static_cast<std::int64_t>(received.size()) + queue.dropped(), kItems);
  for (std::size_t i = 1; i < received.size(); ++i) ASSERT_LT(received[i - 1], received[i]);
  EXPECT_LE(queue.high_water(), 16u);
  EXPECT_EQ(received.back(), kItems - 1);  // the newest item is never the one dropped
}

}  // namespace
}  // namespace kinmocap
