#include "kinmocap/fusion/body_selection.h"

#include "kinmocap/util/check.h"

#include <limits>

namespace kinmocap {
namespace {

// True when body a should be preferred over body b on a tie (lowest id, then lowest index).
bool PreferOnTie(const Body& a, std::size_t a_index, const Body& b, std::size_t b_index) {
  if (a.id != b.id) return a.id < b.id;
  return a_index < b_index;
}

}  // namespace

std::optional<Eigen::Vector3f> BodyAnchor(const Body& body, Confidence min_confidence) {
  const Joint& pelvis = body.joint(JointId::kPelvis);
  if (pelvis.confidence >= min_confidence) return pelvis.position_mm;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (const Joint& joint : body.joints) {
    if (joint.confidence < min_confidence) continue;
    sum += joint.position_mm.cast<double>();
    ++count;
  }
  if (count == 0) return std::nullopt;
  return (sum / count).cast<float>();
}

std::optional<std::size_t> SelectMostConfidentBody(const std::vector<Body>& bodies,
                                                   Confidence min_confidence) {
  std::optional<std::size_t> best;
  int best_count = 0;
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const int count = bodies[i].CountAtLeast(min_confidence);
    if (count == 0) continue;
    if (!best || count > best_count ||
        (count == best_count && PreferOnTie(bodies[i], i, bodies[*best], *best))) {
      best = i;
      best_count = count;
    }
  }
  return best;
}

std::optional<std::size_t> SelectNearestBody(const std::vector<Body>& bodies,
                                             const Rigid3d& master_color_from_device_depth,
                                             const Eigen::Vector3f& reference_anchor_in_master_color,
                                             Confidence min_confidence) {
  std::optional<std::size_t> best;
  double best_distance_sq = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d reference = reference_anchor_in_master_color.cast<double>();
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const std::optional<Eigen::Vector3f> anchor = BodyAnchor(bodies[i], min_confidence);
    if (!anchor) continue;
    const Eigen::Vector3d anchor_in_master_color = master_color_from_device_depth * anchor->cast<double>();
    const double distance_sq = (anchor_in_master_color - reference).squaredNorm();
    if (!best || distance_sq < best_distance_sq ||
        (distance_sq == best_distance_sq && PreferOnTie(bodies[i], i, bodies[*best], *best))) {
      best = i;
      best_distance_sq = distance_sq;
    }
  }
  return best;
}

BodySelection SelectOneBodyPerDevice(const std::vector<const BodyFrame*>& frames,
                                     const std::vector<Rigid3d>& master_color_from_device_depth,
                                     Confidence min_confidence) {
  THROW_CHECK_EQ(frames.size(),
                 master_color_from_device_depth.size(),
                 "one master_color_from_device_depth transform per device");
  BodySelection selection;
  selection.body_index.assign(frames.size(), std::nullopt);

  // Reference: the first device (master first) that holds a usable body.
  Eigen::Vector3f reference_anchor = Eigen::Vector3f::Zero();
  for (std::size_t d = 0; d < frames.size(); ++d) {
    if (frames[d] == nullptr) continue;
    const std::optional<std::size_t> body = SelectMostConfidentBody(frames[d]->bodies, min_confidence);
    if (!body) continue;
    selection.reference_device = static_cast<int>(d);
    selection.body_index[d] = body;
    // Non-empty: the body has at least one joint >= min_confidence.
    const Eigen::Vector3f anchor = *BodyAnchor(frames[d]->bodies[*body], min_confidence);
    reference_anchor = master_color_from_device_depth[d] * anchor;
    break;
  }
  if (selection.reference_device < 0) return selection;

  for (std::size_t d = 0; d < frames.size(); ++d) {
    if (frames[d] == nullptr || static_cast<int>(d) == selection.reference_device) continue;
    selection.body_index[d] = SelectNearestBody(
        frames[d]->bodies, master_color_from_device_depth[d], reference_anchor, min_confidence);
  }
  return selection;
}

}  // namespace kinmocap
