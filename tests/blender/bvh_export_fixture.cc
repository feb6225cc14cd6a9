// bvh_export_fixture: a BVH written by kinmocap's exporter from simulator truth, and the truth beside it,
// for the Blender check of the writer (tests/blender/CMakeLists.txt, blender/kinmocap_bvh).
//
//   bvh_export_fixture OUT.bvh OUT.csv
//
// The simulator's body (sim/body_model.h: fixed bones, rigid segments, the trunk upright) walks, turns
// through +-180 degrees and raises its arms for 10 s at 30 fps; the take is fitted with
// kinematics/skeleton_fit.h and written with io/bvh_writer.h in centimetres, exactly as `kinmocap export`
// does. OUT.csv (tests/blender/compare_positions.py's layout, cm, the BVH's axes) holds the TRUE joint
// positions, and for the End Sites (not part of the truth) where the fitted skeleton puts them.
// Errors: one line "bvh_export_fixture: error: ..." on stderr, exit status 1.
#include "kinmocap/io/bvh_writer.h"
#include "kinmocap/kinematics/skeleton_fit.h"
#include "kinmocap/sim/body_model.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <numbers>
#include <string>

namespace {

using namespace kinmocap;

void WriteRow(std::ostream& out, int frame, std::string_view name, const Eigen::Vector3d& p_cm) {
  char xyz[96];
  std::snprintf(xyz, sizeof(xyz), "%.9g,%.9g,%.9g", p_cm.x(), p_cm.y(), p_cm.z());
  out << frame << ',' << name << ',' << xyz << '\n';
}

int Fail(const std::string& message) {
  std::cerr << "bvh_export_fixture: error: " << message << '\n';
  return 1;
}

std::vector<SkeletonTargets> Take() {
  const BodyModel body(1720.0);
  std::vector<SkeletonTargets> take;
  for (int f = 0; f < 300; ++f) {
    const double t = f / 30.0;
    ArticulatedPose pose;
    pose.pelvis_mm = Eigen::Vector3d(300.0 * t - 1500.0, 400.0 * std::sin(0.5 * t), 0.0);
    pose.heading_rad = 3.0 * std::sin(0.4 * t) + 1.0;
    for (int side = 0; side < 2; ++side) {
      const double phase = 2.5 * t + side * std::numbers::pi;
      pose.hip_flexion_rad[side] = 0.5 * std::sin(phase);
      pose.hip_abduction_rad[side] = 0.1 + 0.1 * std::sin(0.3 * t);
      pose.knee_flexion_rad[side] = 0.6 * (1.0 + std::sin(phase + 0.5));
      pose.shoulder_flexion_rad[side] = 1.2 * (1.0 + std::sin(0.7 * t + side));
      pose.shoulder_abduction_rad[side] = 0.8 * (1.0 + std::cos(0.9 * t));
      pose.elbow_flexion_rad[side] = 0.8 + 0.7 * std::sin(phase);
    }
    const JointPositions joints = body.Joints(pose);
    SkeletonTargets target;
    for (int j = 0; j < kNumJoints; ++j) {
      target.position_mm[j] =
          Eigen::Vector3d(joints[j].y(), joints[j].z(), joints[j].x());  // world -> BVH axes
      target.observed[j] = true;
    }
    take.push_back(target);
  }
  return take;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) return Fail("usage: bvh_export_fixture OUT.bvh OUT.csv");
  const std::vector<SkeletonTargets> take = Take();
  StatusOr<SkeletonAnimation> animation = FitSkeletonAnimation(take, {});
  if (!animation.ok()) return Fail(animation.status().message());
  const BvhWriteOptions options{.frame_time_s = 1.0 / 30.0, .length_unit = BvhLengthUnit::kCentimetre};
  if (Status status = WriteBvhFile(argv[1], *animation, options); !status.ok()) return Fail(status.message());
  const double cm_per_mm = 1.0 / MillimetresPerUnit(options.length_unit);
  const std::vector<JointPositionsMm> fitted = SkeletonForwardKinematics(*animation);
  std::ofstream out(argv[2]);
  if (!out) return Fail(std::string("cannot write ") + argv[2]);
  out << "frame,joint,x,y,z\n";
  for (std::size_t f = 0; f < take.size(); ++f) {
    // Global rotations of the leaves' parents, for the End Sites (a leaf turns with its parent).
    std::array<Eigen::Quaterniond, kNumJoints> global;
    for (JointId joint : AllJoints()) {
      const int j = Index(joint);
      const std::optional<JointId> parent = JointParent(joint);
      global[j] = (parent ? global[Index(*parent)] : Eigen::Quaterniond::Identity()) *
                  animation->frames[f].local_rotation[j];
      WriteRow(out, static_cast<int>(f), JointName(joint), take[f].position_mm[j] * cm_per_mm);
    }
    for (JointId joint : AllJoints()) {
      const int j = Index(joint);
      const bool leaf = std::none_of(
          AllJoints().begin(), AllJoints().end(), [&](JointId c) { return JointParent(c) == joint; });
      if (!leaf) continue;
      const Eigen::Vector3d end_mm = BvhEndSiteOffsetMm(animation->rest_offset_mm[j]);
      WriteRow(out,
               static_cast<int>(f),
               std::string(JointName(joint)) + "/EndSite",
               (fitted[f][j] + global[j] * end_mm) * cm_per_mm);
    }
  }
  out.close();
  if (!out) return Fail(std::string("writing ") + argv[2] + " failed");
  const SkeletonFitResidual residual = MeasureSkeletonFit(*animation, take);
  std::cout << "bvh_export_fixture: " << take.size() << " frames -> " << argv[1] << " and " << argv[2]
            << "; fit vs truth: max " << residual.overall_max_mm << " mm\n";
  return 0;
}
