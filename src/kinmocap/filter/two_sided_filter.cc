#include "kinmocap/filter/two_sided_filter.h"

#include "kinmocap/util/check.h"

namespace kinmocap {
namespace {

TemporalFilterOptions WithoutBones(TemporalFilterOptions options) {
  options.bones.enabled = false;
  return options;
}

const FusedBody* FindPerson(const FusedFrame& frame, std::uint32_t person_id) {
  for (const FusedBody& body : frame.bodies) {
    if (body.person_id == person_id) return &body;
  }
  return nullptr;
}

}  // namespace

void TwoSidedFilterOptions::Check() const {
  filter.Check();
  THROW_CHECK_GE(block_frames, 1, "TwoSidedFilterOptions.block_frames must be >= 1");
  THROW_CHECK_GE(overlap_frames, 0, "TwoSidedFilterOptions.overlap_frames must be >= 0");
}

FusedBody MergePasses(const FusedBody& forward, const FusedBody& backward) {
  FusedBody out = forward;
  for (int j = 0; j < kNumJoints; ++j) {
    const FusedJoint& f = forward.joints[static_cast<std::size_t>(j)];
    const FusedJoint& b = backward.joints[static_cast<std::size_t>(j)];
    FusedJoint& o = out.joints[static_cast<std::size_t>(j)];
    if (b.confidence == Confidence::kNone) continue;
    if (f.confidence == Confidence::kNone) {
      o = b;
      continue;
    }
    o.position_mm = 0.5f * (f.position_mm + b.position_mm);
    Eigen::Vector4f q = f.orientation.coeffs();
    const Eigen::Vector4f qb = b.orientation.coeffs();
    q += q.dot(qb) < 0.0f ? -qb : qb;
    if (q.squaredNorm() > 1e-12f) o.orientation = Eigen::Quaternionf(q.normalized());
  }
  return out;
}

TwoSidedFilter::TwoSidedFilter(const TwoSidedFilterOptions& options)
    : options_(options),
      pass_options_(WithoutBones(options.filter)),
      forward_(pass_options_),
      bones_(options.filter.bones, options.filter.drop_person_after) {
  options_.Check();
}

std::vector<FusedFrame> TwoSidedFilter::Process(const FusedFrame& frame) {
  if (!options_.filter.enabled) return {frame};
  held_.push_back({frame, forward_.Process(frame)});
  const std::size_t block = static_cast<std::size_t>(options_.block_frames);
  const std::size_t window = block + static_cast<std::size_t>(options_.overlap_frames);
  if (held_.size() < window) return {};
  return Emit(block, window);
}

std::vector<FusedFrame> TwoSidedFilter::Flush() { return Emit(held_.size(), held_.size()); }

std::vector<FusedFrame> TwoSidedFilter::Emit(std::size_t count, std::size_t end) {
  std::vector<FusedFrame> out;
  if (count == 0) return out;
  // Backward over held_[0, end): time reversed, so the filter sees non-decreasing timestamps.
  TemporalFilter backward(pass_options_);
  std::vector<FusedFrame> backward_out(end);
  const std::chrono::microseconds last = held_[end - 1].input.timestamp;
  for (std::size_t i = end; i-- > 0;) {
    FusedFrame reversed = held_[i].input;
    reversed.timestamp = last - held_[i].input.timestamp;
    backward_out[i] = backward.Process(reversed);
  }
  out.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    FusedFrame merged = held_[i].forward;
    for (FusedBody& body : merged.bodies) {
      if (const FusedBody* b = FindPerson(backward_out[i], body.person_id)) body = MergePasses(body, *b);
    }
    bones_.Process(&merged);
    out.push_back(std::move(merged));
  }
  held_.erase(held_.begin(), held_.begin() + static_cast<std::ptrdiff_t>(count));
  return out;
}

TemporalFilterSummary TwoSidedFilter::summary() const {
  TemporalFilterSummary s = forward_.summary();
  s.bones = bones_.Summary();
  return s;
}

}  // namespace kinmocap
