#include "kinmocap/skeleton/body.h"

namespace kinmocap {

int Body::CountAtLeast(Confidence min_confidence) const {
  int count = 0;
  for (const Joint& j : joints) count += (j.confidence >= min_confidence) ? 1 : 0;
  return count;
}

Body TransformBody(const Rigid3d& target_from_source, const Body& body_in_source) {
  Body out = body_in_source;
  const Eigen::Quaternionf rotation = target_from_source.rotation.cast<float>();
  for (Joint& j : out.joints) {
    j.position_mm = target_from_source * j.position_mm;
    j.orientation = (rotation * j.orientation).normalized();
  }
  return out;
}

Body MirrorSwapBody(const Body& body) {
  Body out = body;
  for (JointId j : AllJoints()) out.joint(j) = body.joint(JointMirror(j));
  return out;
}

}  // namespace kinmocap
