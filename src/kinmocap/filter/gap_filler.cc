#include "kinmocap/filter/gap_filler.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <map>

namespace kinmocap {
namespace {

using std::chrono::microseconds;

double Seconds(microseconds duration) { return static_cast<double>(duration.count()) * 1e-6; }

// One person's track over its frame span [first_frame, first_frame + body_index.size()).
struct PersonSpan {
  int first_frame = 0;
  std::vector<int> body_index;  // per frame of the span: index into frames[f].bodies, -1 when absent
};

// One observation of a joint inside a span.
struct Observation {
  int frame = 0;  // global frame index
  const FusedJoint* joint = nullptr;
};

// Velocity (mm/s) at observation `i` of `obs` from its preceding (direction < 0) or following
// (direction > 0) observations in directly adjacent frames: the two-frame difference when both
// neighbours exist, else the one-frame difference; nullopt without an adjacent neighbour.
std::optional<Eigen::Vector3d> NeighbourTangent(const std::vector<Observation>& obs,
                                                const std::vector<FusedFrame>& frames,
                                                std::size_t i,
                                                int direction) {
  int reach = 0;
  for (int k = 1; k <= 2; ++k) {
    const long n = static_cast<long>(i) + direction * k;
    if (n < 0 || n >= static_cast<long>(obs.size())) break;
    if (obs[static_cast<std::size_t>(n)].frame != obs[i].frame + direction * k) break;
    reach = k;
  }
  if (reach == 0) return std::nullopt;
  const Observation& other = obs[static_cast<std::size_t>(static_cast<long>(i) + direction * reach)];
  const double dt_s = Seconds(frames[static_cast<std::size_t>(other.frame)].timestamp -
                              frames[static_cast<std::size_t>(obs[i].frame)].timestamp);
  if (dt_s == 0.0) return std::nullopt;
  return Eigen::Vector3d((other.joint->position_mm - obs[i].joint->position_mm).cast<double>() / dt_s);
}

FusedJoint Interpolate(const FusedJoint& a,
                       const FusedJoint& b,
                       double t_s,
                       double h_s,
                       const std::optional<Eigen::Vector3d>& tangent_a,
                       const std::optional<Eigen::Vector3d>& tangent_b,
                       GapInterpolation interpolation) {
  const double s = h_s > 0.0 ? std::clamp(t_s / h_s, 0.0, 1.0) : 0.0;
  const Eigen::Vector3d pa = a.position_mm.cast<double>();
  const Eigen::Vector3d pb = b.position_mm.cast<double>();
  Eigen::Vector3d p = pa + s * (pb - pa);
  if (interpolation == GapInterpolation::kCubic && h_s > 0.0) {
    const Eigen::Vector3d secant = (pb - pa) / h_s;
    const Eigen::Vector3d ma = tangent_a.value_or(secant);
    const Eigen::Vector3d mb = tangent_b.value_or(secant);
    const double s2 = s * s;
    const double s3 = s2 * s;
    const double h00 = 2 * s3 - 3 * s2 + 1;
    const double h10 = s3 - 2 * s2 + s;
    const double h01 = -2 * s3 + 3 * s2;
    const double h11 = s3 - s2;
    p = h00 * pa + h10 * h_s * ma + h01 * pb + h11 * h_s * mb;
  }
  FusedJoint out;
  out.position_mm = p.cast<float>();
  out.orientation = a.orientation.slerp(static_cast<float>(s), b.orientation).normalized();
  out.confidence = Confidence::kLow;
  out.contributing_devices = 0;
  out.rejected_devices = 0;
  out.sigma_mm = std::max(a.sigma_mm, b.sigma_mm);
  out.predicted = true;
  return out;
}

}  // namespace

std::string_view GapInterpolationName(GapInterpolation interpolation) {
  switch (interpolation) {
    case GapInterpolation::kLinear:
      return "linear";
    case GapInterpolation::kCubic:
      return "cubic";
  }
  return "unknown";
}

void GapFillOptions::Check() const {
  THROW_CHECK_GE(max_gap.count(), 0, "GapFillOptions.max_gap must be >= 0");
  THROW_CHECK_GE(max_gap_frames, 1, "GapFillOptions.max_gap_frames must be >= 1");
  THROW_CHECK(interpolation == GapInterpolation::kLinear || interpolation == GapInterpolation::kCubic,
              "GapFillOptions.interpolation is not a known GapInterpolation");
}

GapFillSummary FillGaps(const GapFillOptions& options, std::vector<FusedFrame>* frames) {
  options.Check();
  THROW_CHECK(frames != nullptr, "FillGaps: frames must not be null");
  GapFillSummary summary;
  std::vector<FusedFrame>& f = *frames;
  for (std::size_t i = 1; i < f.size(); ++i) {
    THROW_CHECK_GE(f[i].timestamp.count(),
                   f[i - 1].timestamp.count(),
                   "FillGaps: frames must be in non-decreasing timestamp order");
  }

  std::map<std::uint32_t, PersonSpan> spans;
  for (std::size_t fi = 0; fi < f.size(); ++fi) {
    for (std::size_t bi = 0; bi < f[fi].bodies.size(); ++bi) {
      const std::uint32_t id = f[fi].bodies[bi].person_id;
      auto [it, inserted] = spans.try_emplace(id);
      PersonSpan& span = it->second;
      if (inserted) span.first_frame = static_cast<int>(fi);
      const std::size_t offset = fi - static_cast<std::size_t>(span.first_frame);
      if (span.body_index.size() < offset + 1) span.body_index.resize(offset + 1, -1);
      THROW_CHECK_EQ(span.body_index[offset], -1, "FillGaps: a person_id appears twice in one frame");
      span.body_index[offset] = static_cast<int>(bi);
    }
  }
  if (!options.enabled) return summary;

  // Filled joints of absent bodies: (frame, person) -> body, added after the scan.
  std::map<std::pair<int, std::uint32_t>, FusedBody> added;
  // Filled joints of present bodies, applied after the scan so that every interpolation reads the
  // original observations: (frame, body index, joint).
  struct PendingJoint {
    int frame;
    int body;
    int joint;
    FusedJoint value;
  };
  std::vector<PendingJoint> pending;

  for (const auto& [person_id, span] : spans) {
    const int span_frames = static_cast<int>(span.body_index.size());
    auto body_at = [&](int frame) -> const FusedBody* {
      const int index = span.body_index[static_cast<std::size_t>(frame - span.first_frame)];
      return index < 0 ? nullptr
                       : &f[static_cast<std::size_t>(frame)].bodies[static_cast<std::size_t>(index)];
    };
    for (int j = 0; j < kNumJoints; ++j) {
      std::vector<Observation> obs;
      int present_frames = 0;
      for (int k = 0; k < span_frames; ++k) {
        const int frame = span.first_frame + k;
        const FusedBody* body = body_at(frame);
        if (body == nullptr) continue;
        ++present_frames;
        const FusedJoint& joint = body->joints[static_cast<std::size_t>(j)];
        if (joint.confidence != Confidence::kNone) obs.push_back({frame, &joint});
      }
      // Present frames before the first / after the last observation (or all, if never observed).
      auto count_present = [&](int from, int to) {  // frames [from, to)
        int n = 0;
        for (int frame = from; frame < to; ++frame) n += body_at(frame) != nullptr ? 1 : 0;
        return n;
      };
      if (obs.empty()) {
        if (present_frames > 0) {
          ++summary.num_gaps_left;
          summary.num_joints_left += present_frames;
        }
        continue;
      }
      const int lead = count_present(span.first_frame, obs.front().frame);
      const int trail = count_present(obs.back().frame + 1, span.first_frame + span_frames);
      for (int edge : {lead, trail}) {
        if (edge > 0) {
          ++summary.num_gaps_left;
          summary.num_joints_left += edge;
        }
      }
      for (std::size_t i = 0; i + 1 < obs.size(); ++i) {
        const int a = obs[i].frame;
        const int b = obs[i + 1].frame;
        const int missing = b - a - 1;
        if (missing == 0) continue;
        const microseconds t_a = f[static_cast<std::size_t>(a)].timestamp;
        const microseconds t_b = f[static_cast<std::size_t>(b)].timestamp;
        const bool fill = missing <= options.max_gap_frames &&
                          f[static_cast<std::size_t>(b - 1)].timestamp - t_a <= options.max_gap;
        if (!fill) {
          ++summary.num_gaps_left;
          summary.num_joints_left += count_present(a + 1, b);
          continue;
        }
        const std::optional<Eigen::Vector3d> tangent_a = NeighbourTangent(obs, f, i, -1);
        const std::optional<Eigen::Vector3d> tangent_b = NeighbourTangent(obs, f, i + 1, +1);
        const double h_s = Seconds(t_b - t_a);
        bool any = false;
        for (int frame = a + 1; frame < b; ++frame) {
          const double t_s = Seconds(f[static_cast<std::size_t>(frame)].timestamp - t_a);
          const FusedJoint value = Interpolate(
              *obs[i].joint, *obs[i + 1].joint, t_s, h_s, tangent_a, tangent_b, options.interpolation);
          const int body_index = span.body_index[static_cast<std::size_t>(frame - span.first_frame)];
          if (body_index >= 0) {
            pending.push_back({frame, body_index, j, value});
          } else if (options.fill_missing_bodies) {
            auto [it, inserted] = added.try_emplace({frame, person_id});
            if (inserted) it->second.person_id = person_id;
            it->second.joints[static_cast<std::size_t>(j)] = value;
          } else {
            continue;
          }
          ++summary.num_joints_filled;
          any = true;
        }
        if (any) ++summary.num_gaps_filled;
      }
    }
  }

  for (const PendingJoint& p : pending) {
    f[static_cast<std::size_t>(p.frame)]
        .bodies[static_cast<std::size_t>(p.body)]
        .joints[static_cast<std::size_t>(p.joint)] = p.value;
  }
  // std::map order: by frame, then person_id.
  for (auto& [key, body] : added) {
    f[static_cast<std::size_t>(key.first)].bodies.push_back(body);
    ++summary.num_bodies_added;
  }
  return summary;
}

}  // namespace kinmocap
