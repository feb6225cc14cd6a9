// File: timestamp_matcher.h
// -----------------------------------------------------------------------------
// The one timestamp-matching rule of kinmocap (issue 12), used by the synchronizer (sync/synchronizer.h),
// the recording views of board calibration (apps/kinmocap/commands/board_commands.cc) and the timestamp
// matching of image folders (io/image_folder.h):
//
//   A query time matches the reference time nearest to it among the references i that are within the
//   tolerance (|reference[i] - query| <= tolerance, both ends included) and that the caller still
//   allows (available(i), e.g. "no frame of this device yet"). Several equally near references are a
//   tie: it goes to the first of them (lowest index; on a sorted timeline the earlier time) or the
//   last (highest index; the later time), as the caller asks.
//
// Three forms of the same rule:
//   - NearestTimestamp: references in any order (e.g. views in creation order), linear.
//   - SortedTimestamps::Nearest: a non-decreasing timeline (checked once, at construction), O(log n +
//     the references within the tolerance); gives exactly what NearestTimestamp gives on it.
//   - SlotAssigner / AssignToSlots: queries one by one to the slots of a timeline, at most one
//     query per slot: each query goes to its nearest slot and keeps it unless a later query comes nearer
//     (at equal distance the earlier query keeps it); a query whose nearest slot is held by a nearer
//     one is dropped (it does not move on to another slot).
// Time is an integer (µs) or floating-point type; distances are computed as |a - b| in Time.
//
// Example:
//   const SortedTimestamps<std::int64_t> master(master_times_us);  // throws unless sorted
//   const std::optional<std::size_t> view =
//       master.Nearest(frame_time_us, tolerance_us, TimestampTie::kFirst,
//                      [&](std::size_t v) { return !taken[v]; });
#pragma once

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cstddef>
#include <optional>
#include <span>
#include <type_traits>
#include <vector>

namespace kinmocap {

// Which of several equally near references a query matches.
enum class TimestampTie {
  kFirst,  // the lowest index (sorted timeline: the earlier time, the first of equal times)
  kLast,   // the highest index (sorted timeline: the later time, the last of equal times)
};

// The `available` of a match that allows every reference.
struct AnyTimestamp {
  constexpr bool operator()(std::size_t /*index*/) const { return true; }
};

namespace internal {

// |a - b| in Time.
template <typename Time>
Time TimeDistance(Time a, Time b) {
  return a > b ? a - b : b - a;
}

// The rule on reference[begin, end): the nearest available index within the tolerance, by `tie`.
template <typename Time, typename Available>
std::optional<std::size_t> NearestInRange(std::span<const Time> reference,
                                          std::size_t begin,
                                          std::size_t end,
                                          Time query,
                                          Time tolerance,
                                          TimestampTie tie,
                                          Available& available) {
  std::optional<std::size_t> best;
  Time best_distance{};
  for (std::size_t i = begin; i < end; ++i) {
    const Time distance = TimeDistance(reference[i], query);
    if (!(distance <= tolerance)) continue;
    const bool nearer =
        !best || distance < best_distance || (tie == TimestampTie::kLast && distance == best_distance);
    if (nearer && available(i)) {
      best = i;
      best_distance = distance;
    }
  }
  return best;
}

}  // namespace internal

// Matches `query` against `reference` (any order) by the rule above: the index of the nearest reference
// within `tolerance` (>= 0) that `available(index)` allows, nullopt if none. O(reference.size()).
template <typename Time, typename Available = AnyTimestamp>
std::optional<std::size_t> NearestTimestamp(const std::vector<Time>& reference,
                                            std::type_identity_t<Time> query,
                                            std::type_identity_t<Time> tolerance,
                                            TimestampTie tie = TimestampTie::kFirst,
                                            Available available = {}) {
  return internal::NearestInRange<Time>(reference, 0, reference.size(), query, tolerance, tie, available);
}

// A non-decreasing timeline (equal times allowed) to match queries against; refers to the vector it
// is built from, which must outlive it and not change.
template <typename Time>
class SortedTimestamps {
 public:
  // Throws std::invalid_argument when `times` is not in non-decreasing order.
  explicit SortedTimestamps(const std::vector<Time>& times) : times_(times) {
    THROW_CHECK(std::is_sorted(times.begin(), times.end()),
                "timestamps to match against must be sorted (non-decreasing)");
  }

  std::span<const Time> times() const { return times_; }
  std::size_t size() const { return times_.size(); }

  // The rule above on this timeline (what NearestTimestamp gives on it), scanning only the references
  // within the tolerance: outwards from the query's position, stopping at the first one beyond it.
  template <typename Available = AnyTimestamp>
  std::optional<std::size_t> Nearest(Time query,
                                     Time tolerance,
                                     TimestampTie tie = TimestampTie::kFirst,
                                     Available available = {}) const {
    const std::size_t position =
        static_cast<std::size_t>(std::lower_bound(times_.begin(), times_.end(), query) - times_.begin());
    std::size_t begin = position;
    while (begin > 0 && internal::TimeDistance(times_[begin - 1], query) <= tolerance) --begin;
    std::size_t end = position;
    while (end < times_.size() && internal::TimeDistance(times_[end], query) <= tolerance) ++end;
    return internal::NearestInRange<Time>(times_, begin, end, query, tolerance, tie, available);
  }

 private:
  std::span<const Time> times_;
};

// Assigns queries, one at a time, to the slots of a timeline, at most one query per slot (the third
// form of the rule above): Offer(query) matches the query to its nearest slot (every slot allowed) and
// takes the slot when the query is nearer to it than the slot's holder. Slots in any order; sorted ones
// are matched in O(log n) (SortedTimestamps), others linearly (NearestTimestamp), with the same result.
template <typename Time>
class SlotAssigner {
 public:
  // `slots` must outlive the assigner and not change; tolerance >= 0.
  SlotAssigner(const std::vector<Time>& slots, Time tolerance, TimestampTie tie = TimestampTie::kFirst)
      : slots_(slots), tolerance_(tolerance), tie_(tie), holder_distance_(slots.size()) {
    if (std::is_sorted(slots.begin(), slots.end())) sorted_.emplace(slots);
  }

  // The slot `query` now holds (its previous holder, if any, lost it), or nullopt when no slot lies
  // within the tolerance or the nearest one is held by a query at most as far from it.
  std::optional<std::size_t> Offer(Time query) {
    const std::optional<std::size_t> slot = sorted_ ? sorted_->Nearest(query, tolerance_, tie_)
                                                    : NearestTimestamp(slots_, query, tolerance_, tie_);
    if (!slot) return std::nullopt;
    const Time distance = internal::TimeDistance(slots_[*slot], query);
    std::optional<Time>& holder = holder_distance_[*slot];
    if (holder && !(distance < *holder)) return std::nullopt;
    holder = distance;
    return slot;
  }

  // |slot time - holder's time| of the slot's holder, nullopt while it has none.
  std::optional<Time> holder_distance(std::size_t slot) const { return holder_distance_.at(slot); }

 private:
  const std::vector<Time>& slots_;
  std::optional<SortedTimestamps<Time>> sorted_;  // set when the slots are sorted
  Time tolerance_;
  TimestampTie tie_;
  std::vector<std::optional<Time>> holder_distance_;
};

// The queries (in the given order) offered to a SlotAssigner over `slots`: per slot, the index of the
// query that holds it at the end, nullopt if none.
template <typename Time>
std::vector<std::optional<std::size_t>> AssignToSlots(const std::vector<Time>& slots,
                                                      const std::vector<Time>& queries,
                                                      std::type_identity_t<Time> tolerance,
                                                      TimestampTie tie = TimestampTie::kFirst) {
  SlotAssigner<Time> assigner(slots, tolerance, tie);
  std::vector<std::optional<std::size_t>> holder(slots.size());
  for (std::size_t q = 0; q < queries.size(); ++q) {
    if (const std::optional<std::size_t> slot = assigner.Offer(queries[q])) holder[*slot] = q;
  }
  return holder;
}

}  // namespace kinmocap
