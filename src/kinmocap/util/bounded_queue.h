// File: bounded_queue.h
// -----------------------------------------------------------------------------
// BoundedQueue: a thread-safe FIFO of at most `capacity` items between one
// producer that must never wait (a capture thread) and a consumer that may
// (the synchronizer, a writer, a network client). Push never blocks: when the
// queue is full the oldest item is dropped and counted, so a slow consumer
// costs old frames, never a blocked capture and never unbounded memory. Close()
// wakes the consumer; it then gets what is left and then nothing.
//
// Example:
//   BoundedQueue<LiveBodyFrame> queue(/*capacity=*/8);
//   producer:  queue.Push(std::move(frame));            // never waits
//   consumer:  LiveBodyFrame frame;
//              while (queue.Pop(&frame, std::chrono::milliseconds(100)) != PopResult::kClosed) { ... }
#pragma once

#include "kinmocap/util/check.h"

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <utility>

namespace kinmocap {

enum class PopResult { kItem, kTimeout, kClosed };

template <typename T>
class BoundedQueue {
 public:
  explicit BoundedQueue(std::size_t capacity) : capacity_(capacity) {
    THROW_CHECK(capacity >= 1, "BoundedQueue needs a capacity of at least 1");
  }
  BoundedQueue(const BoundedQueue&) = delete;
  BoundedQueue& operator=(const BoundedQueue&) = delete;

  // Appends `item`, dropping the oldest item when full. Returns false (and keeps nothing) once closed.
  bool Push(T item) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (closed_) return false;
      if (items_.size() >= capacity_) {
        items_.pop_front();
        ++dropped_;
      }
      items_.push_back(std::move(item));
      ++pushed_;
      if (items_.size() > high_water_) high_water_ = items_.size();
    }
    ready_.notify_one();
    return true;
  }

  // Waits up to `timeout` for an item. kClosed only when closed and empty.
  template <typename Rep, typename Period>
  PopResult Pop(T* item, std::chrono::duration<Rep, Period> timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!ready_.wait_for(lock, timeout, [&] { return closed_ || !items_.empty(); }))
      return PopResult::kTimeout;
    if (items_.empty()) return PopResult::kClosed;
    *item = std::move(items_.front());
    items_.pop_front();
    return PopResult::kItem;
  }

  // Takes an item if one is there, without waiting.
  bool TryPop(T* item) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (items_.empty()) return false;
    *item = std::move(items_.front());
    items_.pop_front();
    return true;
  }

  // No more pushes; the consumer drains what is left.
  void Close() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
    }
    ready_.notify_all();
  }

  std::size_t capacity() const { return capacity_; }
  std::size_t size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return items_.size();
  }
  bool closed() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return closed_;
  }
  // Items accepted by Push, and items dropped because the queue was full (oldest first).
  std::int64_t pushed() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return pushed_;
  }
  std::int64_t dropped() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return dropped_;
  }
  // The most items ever held at once (at most capacity()).
  std::size_t high_water() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return high_water_;
  }

 private:
  const std::size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<T> items_;
  bool closed_ = false;
  std::int64_t pushed_ = 0, dropped_ = 0;
  std::size_t high_water_ = 0;
};

}  // namespace kinmocap
