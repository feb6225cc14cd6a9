#include "kinmocap/skeleton/body.h"

namespace kinmocap {

int Body::CountAtLeast(Confidence min_confidence) const {
  int count = 0;
  for (const Joint& j : joints) count += (j.confidence >= min_confidence) ? 1 : 0;
  return count;
}

Body TransformBody(const Rigid3d& target_from_source, const Body& body_in_source) {
  Body out = body_in_source;
  // The rotation matrix once per body (a quaternion-vector product per joint costs about twice as much).
  const Eigen::Matrix3d rotation_matrix = target_from_source.rotation.toRotationMatrix();
  const Eigen::Quaternionf rotation = target_from_source.rotation.cast<float>();
  for (Joint& j : out.joints) {
    j.position_mm =
        (rotation_matrix * j.position_mm.cast<double>() + target_from_source.translation_mm).cast<float>();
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
