// bvh_dump: kinmocap's side of the Blender BVH check (tests/blender/bvh_blender_test.sh).
//
//   bvh_dump IN.bvh OUT.csv
//
// Reads IN.bvh with kinmocap's reader (io/bvh_reader.h: ReadBvhFile), runs its forward kinematics
// (sim/bvh_motion.h: BvhForwardKinematics) on every frame and writes every joint's and End Site's world
// position in the layout of tests/blender/compare_positions.py: "frame,joint,x,y,z", frame 0-based, End
// Sites as "<joint>/EndSite", positions in the file's own axes and length units (no mapping, no mm).
// Errors: one line "bvh_dump: error: ..." on stderr, exit status 1.
#include "kinmocap/io/bvh_reader.h"
#include "kinmocap/sim/bvh_motion.h"

#include <Eigen/Core>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

namespace {

void WriteRow(std::ostream& out, int frame, const std::string& name, const Eigen::Vector3d& p) {
  char xyz[96];
  std::snprintf(xyz, sizeof(xyz), "%.9g,%.9g,%.9g", p.x(), p.y(), p.z());
  out << frame << ',' << name << ',' << xyz << '\n';
}

int Fail(const std::string& message) {
  std::cerr << "bvh_dump: error: " << message << '\n';
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) return Fail("usage: bvh_dump IN.bvh OUT.csv");
  const std::string out_path = argv[2];
  kinmocap::StatusOr<kinmocap::BvhMotion> motion = kinmocap::ReadBvhFile(argv[1]);
  if (!motion.ok()) return Fail(motion.status().message());
  if (motion->num_frames() < 1) return Fail(std::string(argv[1]) + ": no frames");
  std::ofstream out(out_path);
  if (!out) return Fail("cannot write " + out_path);
  out << "frame,joint,x,y,z\n";
  for (int frame = 0; frame < motion->num_frames(); ++frame) {
    const std::vector<kinmocap::BvhJointPose> poses = kinmocap::BvhForwardKinematics(*motion, frame);
    for (size_t i = 0; i < motion->joints.size(); ++i) {
      const kinmocap::BvhJoint& joint = motion->joints[i];
      WriteRow(out, frame, joint.name, poses[i].position);
      if (joint.end_site) {
        WriteRow(
            out, frame, joint.name + "/EndSite", poses[i].position + poses[i].rotation * *joint.end_site);
      }
    }
  }
  out.close();
  if (!out) return Fail("writing " + out_path + " failed");
  std::cout << "bvh_dump: " << argv[1] << ": " << motion->joints.size() << " joints, " << motion->num_frames()
            << " frames -> " << out_path << '\n';
  return 0;
}
