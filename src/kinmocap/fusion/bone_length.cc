#include "kinmocap/fusion/bone_length.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <utility>

namespace kinmocap {
namespace {

// Mobility of a joint in the projection (inverse mass) by confidence: confident joints move little.
float ConfidenceMobility(const FusedJoint& joint) {
  if (joint.predicted || joint.confidence <= Confidence::kLow) return 1.0f;
  return 0.25f;
}

// Shares of a bone's correction taken by its parent and child joint.
std::pair<float, float> CorrectionShares(const FusedJoint& parent,
                                         const FusedJoint& child,
                                         BoneMobility mobility) {
  float mp = ConfidenceMobility(parent);
  float mc = ConfidenceMobility(child);
  if (mobility == BoneMobility::kSigma && parent.sigma_mm > 0.0f && child.sigma_mm > 0.0f) {
    mp = parent.sigma_mm * parent.sigma_mm;
    mc = child.sigma_mm * child.sigma_mm;
  }
  return {mp / (mp + mc), mc / (mp + mc)};
}

// Upper median of `values` (reordered); values must not be empty.
float Median(std::vector<float>* values) {
  const auto middle = values->begin() + static_cast<std::ptrdiff_t>(values->size() / 2);
  std::nth_element(values->begin(), middle, values->end());
  return *middle;
}

}  // namespace

void BoneLengthOptions::Check() const {
  THROW_CHECK(min_confidence >= Confidence::kLow && min_confidence <= Confidence::kHigh,
              "BoneLengthOptions.min_confidence must be LOW..HIGH");
  THROW_CHECK_GE(window_frames, 1, "BoneLengthOptions.window_frames must be >= 1");
  THROW_CHECK_GE(min_samples, 1, "BoneLengthOptions.min_samples must be >= 1");
  THROW_CHECK_LE(min_samples, window_frames, "BoneLengthOptions.min_samples must be <= window_frames");
  THROW_CHECK_GE(update_interval_frames, 1, "BoneLengthOptions.update_interval_frames must be >= 1");
  THROW_CHECK_GE(iterations, 1, "BoneLengthOptions.iterations must be >= 1");
  THROW_CHECK_GT(max_relative_correction, 0.0, "BoneLengthOptions.max_relative_correction must be positive");
}

std::optional<float> BoneLengthSample(const FusedBody& body, int bone, Confidence min_confidence) {
  THROW_CHECK(bone >= 0 && bone < kNumBones, "BoneLengthSample: bone index out of range");
  const Bone& b = Bones()[static_cast<std::size_t>(bone)];
  const FusedJoint& parent = body.joint(b.parent);
  const FusedJoint& child = body.joint(b.child);
  if (parent.confidence < min_confidence || child.confidence < min_confidence) return std::nullopt;
  return (child.position_mm - parent.position_mm).norm();
}

BoneLengths MedianBoneLengths(const std::vector<const FusedBody*>& bodies, const BoneLengthOptions& options) {
  options.Check();
  BoneLengths lengths{};
  std::vector<float> samples;
  samples.reserve(bodies.size());
  for (int b = 0; b < kNumBones; ++b) {
    samples.clear();
    for (const FusedBody* body : bodies) {
      if (body == nullptr) continue;
      if (const std::optional<float> length = BoneLengthSample(*body, b, options.min_confidence)) {
        samples.push_back(*length);
      }
    }
    if (static_cast<int>(samples.size()) >= options.min_samples) {
      lengths[static_cast<std::size_t>(b)] = Median(&samples);
    }
  }
  return lengths;
}

BoneLengthWindow::BoneLengthWindow(const BoneLengthOptions& options) : options_(options) {
  options_.Check();
  for (std::vector<float>& s : samples_) s.reserve(static_cast<std::size_t>(options_.window_frames));
  scratch_.reserve(static_cast<std::size_t>(options_.window_frames));
}

void BoneLengthWindow::Add(const FusedBody& body) {
  const std::size_t capacity = static_cast<std::size_t>(options_.window_frames);
  for (int b = 0; b < kNumBones; ++b) {
    const std::optional<float> length = BoneLengthSample(body, b, options_.min_confidence);
    if (!length) continue;
    std::vector<float>& s = samples_[static_cast<std::size_t>(b)];
    if (s.size() < capacity) {
      s.push_back(*length);
    } else {
      std::size_t& next = next_[static_cast<std::size_t>(b)];
      s[next] = *length;
      next = (next + 1) % capacity;
    }
  }
  ++num_bodies_;
  for (int b = 0; b < kNumBones; ++b) {
    if ((num_bodies_ + b) % options_.update_interval_frames != 0) continue;
    const std::vector<float>& s = samples_[static_cast<std::size_t>(b)];
    if (static_cast<int>(s.size()) < options_.min_samples) {
      lengths_[static_cast<std::size_t>(b)] = 0.0f;
      continue;
    }
    scratch_.assign(s.begin(), s.end());
    lengths_[static_cast<std::size_t>(b)] = Median(&scratch_);
  }
}

BoneAdjustResult AdjustBoneLengths(const BoneLengths& lengths,
                                   const BoneLengthOptions& options,
                                   FusedBody* body) {
  options.Check();
  THROW_CHECK(body != nullptr, "AdjustBoneLengths: body must not be null");
  BoneAdjustResult result;
  const auto& bones = Bones();

  // Single precision is ample here (float positions; 2e-4 mm resolution at 3 m).
  std::array<Eigen::Vector3f, kNumJoints> x;
  for (int j = 0; j < kNumJoints; ++j)
    x[static_cast<std::size_t>(j)] = body->joints[static_cast<std::size_t>(j)].position_mm;

  // The constrained bones, with their joint indices, target lengths and correction shares.
  struct Constraint {
    int parent;
    int child;
    float length;
    float parent_share;
    float child_share;
  };
  std::array<Constraint, kNumBones> active{};
  int num_active = 0;
  for (int b = 0; b < kNumBones; ++b) {
    const float target = lengths[static_cast<std::size_t>(b)];
    if (!(target > 0.0f)) continue;
    const Bone& bone = bones[static_cast<std::size_t>(b)];
    if (body->joint(bone.parent).confidence == Confidence::kNone ||
        body->joint(bone.child).confidence == Confidence::kNone) {
      continue;
    }
    const int p = Index(bone.parent);
    const int c = Index(bone.child);
    const float length = (x[static_cast<std::size_t>(c)] - x[static_cast<std::size_t>(p)]).norm();
    if (std::abs(length - target) > options.max_relative_correction * target) {
      ++result.num_skipped;
      continue;
    }
    const auto [parent_share, child_share] =
        CorrectionShares(body->joint(bone.parent), body->joint(bone.child), options.mobility);
    active[static_cast<std::size_t>(num_active++)] = {p, c, target, parent_share, child_share};
  }
  result.num_adjusted = num_active;
  if (num_active == 0) return result;

  auto project = [&x](const Constraint& k) {
    Eigen::Vector3f& xp = x[static_cast<std::size_t>(k.parent)];
    Eigen::Vector3f& xc = x[static_cast<std::size_t>(k.child)];
    const Eigen::Vector3f d = xc - xp;
    const float length_sq = d.squaredNorm();
    if (length_sq < 1e-12f) return;  // direction undefined
    // d * (|d| - L) / |d|: the length error along the bone.
    const Eigen::Vector3f correction = d * (1.0f - k.length / std::sqrt(length_sq));
    xp += k.parent_share * correction;
    xc -= k.child_share * correction;
  };
  // Bones() is in child index order and every parent index is below its child's: forward sweeps go
  // pelvis->leaves, backward sweeps leaves->pelvis.
  for (int it = 0; it < options.iterations; ++it) {
    if (it % 2 == 0) {
      for (int k = 0; k < num_active; ++k) project(active[static_cast<std::size_t>(k)]);
    } else {
      for (int k = num_active - 1; k >= 0; --k) project(active[static_cast<std::size_t>(k)]);
    }
  }
  for (int j = 0; j < kNumJoints; ++j) {
    FusedJoint& joint = body->joints[static_cast<std::size_t>(j)];
    if (joint.confidence == Confidence::kNone) continue;
    joint.position_mm = x[static_cast<std::size_t>(j)];
  }
  return result;
}

BoneLengthKeeper::BoneLengthKeeper(const BoneLengthOptions& options, std::chrono::microseconds forget_after)
    : options_(options), forget_after_(forget_after), variation_(options.min_confidence) {
  options_.Check();
  THROW_CHECK_GT(forget_after_.count(), 0, "BoneLengthKeeper: forget_after must be positive");
}

void BoneLengthKeeper::Process(FusedFrame* frame) {
  THROW_CHECK(frame != nullptr, "BoneLengthKeeper::Process: frame must not be null");
  if (!options_.enabled) return;
  if (has_timestamp_ && frame->timestamp < last_timestamp_) persons_.clear();
  has_timestamp_ = true;
  last_timestamp_ = frame->timestamp;
  for (auto it = persons_.begin(); it != persons_.end();) {
    it = frame->timestamp - it->second.last_seen > forget_after_ ? persons_.erase(it) : std::next(it);
  }
  for (FusedBody& body : frame->bodies) {
    auto it = persons_.find(body.person_id);
    if (it == persons_.end()) {
      it = persons_.emplace(body.person_id, Person{BoneLengthWindow(options_), frame->timestamp}).first;
    }
    Person& person = it->second;
    person.last_seen = frame->timestamp;
    person.window.Add(body);
    const FusedBody before = body;
    variation_.AddAdjustment(AdjustBoneLengths(person.window.lengths(), options_, &body));
    variation_.Add(before, body);
  }
}

void BoneLengthVariation::Moments::Add(double value) {
  if (n == 0) shift = value;
  ++n;
  const double d = value - shift;
  sum += d;
  sum_sq += d * d;
}

double BoneLengthVariation::Moments::Mean() const {
  return n > 0 ? shift + sum / static_cast<double>(n) : 0.0;
}

double BoneLengthVariation::Moments::Cv() const {
  const double mean = Mean();
  if (n < 2 || mean <= 0.0) return 0.0;
  const double count = static_cast<double>(n);
  const double variance = std::max(0.0, (sum_sq - sum * sum / count) / (count - 1.0));
  return std::sqrt(variance) / mean;
}

BoneLengthVariation::BoneLengthVariation(Confidence min_confidence) : min_confidence_(min_confidence) {}

void BoneLengthVariation::Add(const FusedBody& before, const FusedBody& after) {
  const auto& bones = Bones();
  for (int b = 0; b < kNumBones; ++b) {
    const std::optional<float> length = BoneLengthSample(before, b, min_confidence_);
    if (!length) continue;
    const Bone& bone = bones[static_cast<std::size_t>(b)];
    before_[static_cast<std::size_t>(b)].Add(*length);
    after_[static_cast<std::size_t>(b)].Add(
        (after.joint(bone.child).position_mm - after.joint(bone.parent).position_mm).norm());
  }
}

void BoneLengthVariation::AddAdjustment(const BoneAdjustResult& result) {
  num_adjusted_ += result.num_adjusted;
  num_skipped_ += result.num_skipped;
}

BoneLengthSummary BoneLengthVariation::Summary() const {
  BoneLengthSummary summary;
  int counted = 0;
  for (int b = 0; b < kNumBones; ++b) {
    const auto i = static_cast<std::size_t>(b);
    summary.num_samples[i] = before_[i].n;
    summary.mean_mm[i] = before_[i].Mean();
    summary.cv_before[i] = before_[i].Cv();
    summary.cv_after[i] = after_[i].Cv();
    if (before_[i].n >= 2) {
      summary.mean_cv_before += summary.cv_before[i];
      summary.mean_cv_after += summary.cv_after[i];
      ++counted;
    }
  }
  if (counted > 0) {
    summary.mean_cv_before /= counted;
    summary.mean_cv_after /= counted;
  }
  summary.num_bones_adjusted = num_adjusted_;
  summary.num_bones_skipped = num_skipped_;
  return summary;
}

}  // namespace kinmocap
