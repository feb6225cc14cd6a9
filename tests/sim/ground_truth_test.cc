// GroundTruth of sim/ground_truth.h on a hand-built truth with known rigid poses: FindSample (nearest
// sample within the tolerance, none beyond it), PhaseAt, and the true joints in a device's depth frame,
// the master's colour frame and the world, each expected value worked out by hand from the poses; the
// two TrueJointsInMasterColor overloads agree bit for bit.
#include "kinmocap/sim/ground_truth.h"

#include <cmath>
#include <gtest/gtest.h>
#include <stdexcept>

namespace kinmocap {
namespace {

using std::chrono::microseconds;

// Poses (world: mm):
//   master   world_from_depth: quarter turn about z, (x, y, z) -> (-y, x, z), then + (100, 200, 300).
//            Inverse: depth = ((y - 200), -(x - 100), z - 300).
//   device 1 world_from_depth: half turn about y, (x, y, z) -> (-x, y, -z), then + (0, 0, 5000).
//            Inverse: depth = (-x, y, 5000 - z).
//   master colour_from_depth: half turn about x, (x, y, z) -> (x, -y, -z), then + (-32, -2, 4).
//            Colour from world: (y - 200 - 32, (x - 100) - 2, -(z - 300) + 4) = (y - 232, x - 102, 304 - z).
Eigen::Vector3d ExpectedMasterDepth(const Eigen::Vector3d& w) {
  return {w.y() - 200, -(w.x() - 100), w.z() - 300};
}
Eigen::Vector3d ExpectedDevice1Depth(const Eigen::Vector3d& w) { return {-w.x(), w.y(), 5000 - w.z()}; }
Eigen::Vector3d ExpectedMasterColor(const Eigen::Vector3d& w) {
  return {w.y() - 232, w.x() - 102, 304 - w.z()};
}

// Person p, sample k, joint j: a distinct point per (p, k, j).
Eigen::Vector3d WorldJoint(int person, int sample, int joint) {
  return {
      1100.0 + 10.0 * joint + 1000.0 * person, 2200.0 - 7.0 * joint + 50.0 * sample, 1300.0 + 3.5 * joint};
}

GroundTruth HandBuiltTruth() {
  GroundTruth truth;
  truth.fps = 30.0;
  DeviceGroundTruth master;
  master.serial = "M";
  master.role = DeviceRole::kMaster;
  master.world_from_device_depth =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())), {100, 200, 300});
  DeviceGroundTruth sub;
  sub.serial = "S";
  sub.role = DeviceRole::kSubordinate;
  sub.world_from_device_depth =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY())), {0, 0, 5000});
  truth.devices = {master, sub};
  truth.master_color_from_master_depth =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())), {-32, -2, 4});
  truth.phases = {{"normal", microseconds(0), microseconds(50000)},
                  {"occluded", microseconds(50000), microseconds(100000)}};
  truth.people = {{"standing", 1750.0}, {"walk_circle", 1600.0}};
  const std::int64_t times_us[3] = {0, 33333, 66667};
  for (int k = 0; k < 3; ++k) {
    TruthSample sample;
    sample.frame_index = k;
    sample.master_timestamp = microseconds(times_us[k]);
    for (int p = 0; p < 2; ++p) {
      JointPositions joints;
      for (int j = 0; j < kNumJoints; ++j) joints[j] = WorldJoint(p, k, j);
      sample.joints_in_world_mm.push_back(joints);
    }
    truth.samples.push_back(sample);
  }
  return truth;
}

void ExpectNear(const Eigen::Vector3d& got, const Eigen::Vector3d& want, const std::string& what) {
  EXPECT_NEAR((got - want).norm(), 0.0, 1e-9)
      << what << ": " << got.transpose() << " vs " << want.transpose();
}

// --- FindSample
// ---------------------------------------------------------------------------------------------

TEST(GroundTruthFindSample, ExactAndNearestWithinTolerance) {
  const GroundTruth truth = HandBuiltTruth();
  EXPECT_EQ(truth.FindSample(microseconds(0)), 0u);
  EXPECT_EQ(truth.FindSample(microseconds(33333)), 1u);
  EXPECT_EQ(truth.FindSample(microseconds(66667)), 2u);
  // Within the default 1000 us on either side.
  EXPECT_EQ(truth.FindSample(microseconds(33333 + 999)), 1u);
  EXPECT_EQ(truth.FindSample(microseconds(33333 - 999)), 1u);
  EXPECT_EQ(truth.FindSample(microseconds(-999)), 0u);         // before the first sample
  EXPECT_EQ(truth.FindSample(microseconds(66667 + 999)), 2u);  // after the last
  // With a tolerance wide enough for two samples, the nearer one: 17000 is 17000 from sample 0 and
  // 16333 from sample 1; 16000 is 16000 from 0 and 17333 from 1.
  EXPECT_EQ(truth.FindSample(microseconds(17000), microseconds(20000)), 1u);
  EXPECT_EQ(truth.FindSample(microseconds(16000), microseconds(20000)), 0u);
  EXPECT_EQ(truth.FindSample(microseconds(60000), microseconds(40000)), 2u);  // 6667 vs 26667
}

TEST(GroundTruthFindSample, NoneBeyondTolerance) {
  const GroundTruth truth = HandBuiltTruth();
  EXPECT_EQ(truth.FindSample(microseconds(33333 + 1001)), std::nullopt);
  EXPECT_EQ(truth.FindSample(microseconds(33333 - 1001)), std::nullopt);
  EXPECT_EQ(truth.FindSample(microseconds(16667)), std::nullopt);  // half way: far from both
  EXPECT_EQ(truth.FindSample(microseconds(-1001)), std::nullopt);
  EXPECT_EQ(truth.FindSample(microseconds(66667 + 1001)), std::nullopt);
  EXPECT_EQ(truth.FindSample(microseconds(1000000)), std::nullopt);
  EXPECT_EQ(truth.FindSample(microseconds(10), microseconds(5)), std::nullopt);
  EXPECT_EQ(truth.FindSample(microseconds(5), microseconds(0)), std::nullopt);
  EXPECT_EQ(truth.FindSample(microseconds(0), microseconds(0)), 0u);
  EXPECT_EQ(GroundTruth().FindSample(microseconds(0)), std::nullopt);  // no samples
}

TEST(GroundTruthPhaseAt, StartInclusiveEndExclusive) {
  const GroundTruth truth = HandBuiltTruth();
  ASSERT_NE(truth.PhaseAt(microseconds(0)), nullptr);
  EXPECT_EQ(truth.PhaseAt(microseconds(0))->name, "normal");
  EXPECT_EQ(truth.PhaseAt(microseconds(49999))->name, "normal");
  ASSERT_NE(truth.PhaseAt(microseconds(50000)), nullptr);
  EXPECT_EQ(truth.PhaseAt(microseconds(50000))->name, "occluded");
  EXPECT_EQ(truth.PhaseAt(microseconds(100000)), nullptr);
  EXPECT_EQ(truth.PhaseAt(microseconds(-1)), nullptr);
}

// --- True joints in the frames
// ------------------------------------------------------------------------------

TEST(TrueJoints, InWorldIsTheStoredRow) {
  const GroundTruth truth = HandBuiltTruth();
  const JointPositions& world = TrueJointsInWorld(truth, 1, 1);
  EXPECT_EQ(&world, &truth.samples[1].joints_in_world_mm[1]);  // a reference, not a copy
  for (int j = 0; j < kNumJoints; ++j) EXPECT_EQ(world[j], WorldJoint(1, 1, j)) << j;
}

TEST(TrueJoints, InDeviceDepthByHand) {
  const GroundTruth truth = HandBuiltTruth();
  // Person 0, sample 0, pelvis: world (1100, 2200, 1300): master depth (2000, -1000, 1000), device 1
  // depth (-1100, 2200, 3700).
  ExpectNear(TrueJointsInDeviceDepth(truth, 0, 0, 0)[0], {2000, -1000, 1000}, "master pelvis");
  ExpectNear(TrueJointsInDeviceDepth(truth, 0, 0, 1)[0], {-1100, 2200, 3700}, "device 1 pelvis");
  for (int k = 0; k < 3; ++k) {
    for (int p = 0; p < 2; ++p) {
      const JointPositions master = TrueJointsInDeviceDepth(truth, k, p, 0);
      const JointPositions sub = TrueJointsInDeviceDepth(truth, k, p, 1);
      for (int j = 0; j < kNumJoints; ++j) {
        const std::string what =
            "sample " + std::to_string(k) + " person " + std::to_string(p) + " joint " + std::to_string(j);
        ExpectNear(master[j], ExpectedMasterDepth(WorldJoint(p, k, j)), "master " + what);
        ExpectNear(sub[j], ExpectedDevice1Depth(WorldJoint(p, k, j)), "device 1 " + what);
      }
    }
  }
}

TEST(TrueJoints, InMasterColorByHand) {
  const GroundTruth truth = HandBuiltTruth();
  // Pelvis of person 0 at sample 0: master depth (2000, -1000, 1000) -> half turn about x (2000, 1000,
  // -1000) -> + (-32, -2, 4) = (1968, 998, -996).
  ExpectNear(TrueJointsInMasterColor(truth, 0, 0)[0], {1968, 998, -996}, "pelvis");
  for (int k = 0; k < 3; ++k) {
    for (int p = 0; p < 2; ++p) {
      const JointPositions color = TrueJointsInMasterColor(truth, k, p);
      for (int j = 0; j < kNumJoints; ++j) {
        ExpectNear(
            color[j],
            ExpectedMasterColor(WorldJoint(p, k, j)),
            "sample " + std::to_string(k) + " person " + std::to_string(p) + " joint " + std::to_string(j));
      }
    }
  }
}

TEST(TrueJoints, MasterColorOverloadsAgreeExactly) {
  const GroundTruth truth = HandBuiltTruth();
  for (int k = 0; k < 3; ++k) {
    for (int p = 0; p < 2; ++p) {
      const JointPositions by_index = TrueJointsInMasterColor(truth, k, p);
      // A copy of the row, as read on its own from a truth file.
      const JointPositions row = truth.samples[k].joints_in_world_mm[p];
      const JointPositions from_world = TrueJointsInMasterColor(truth, row);
      for (int j = 0; j < kNumJoints; ++j) {
        EXPECT_EQ(by_index[j], from_world[j]) << "sample " << k << " person " << p << " joint " << j;
      }
    }
  }
  // The world overload needs only the devices and the colour extrinsic, not the samples.
  GroundTruth no_samples = HandBuiltTruth();
  no_samples.samples.clear();
  JointPositions row;
  for (int j = 0; j < kNumJoints; ++j) row[j] = WorldJoint(0, 0, j);
  EXPECT_EQ(TrueJointsInMasterColor(no_samples, row)[5], TrueJointsInMasterColor(truth, 0, 0)[5]);
}

TEST(TrueJoints, OutOfRangeIndicesThrow) {
  const GroundTruth truth = HandBuiltTruth();
  EXPECT_THROW((void)TrueJointsInWorld(truth, 3, 0), std::invalid_argument);
  EXPECT_THROW((void)TrueJointsInWorld(truth, 0, 2), std::invalid_argument);
  EXPECT_THROW((void)TrueJointsInWorld(truth, 0, -1), std::invalid_argument);
  EXPECT_THROW((void)TrueJointsInDeviceDepth(truth, 0, 0, 2), std::invalid_argument);
  EXPECT_THROW((void)TrueJointsInDeviceDepth(truth, 0, 0, -1), std::invalid_argument);
  EXPECT_THROW((void)TrueJointsInMasterColor(truth, 3, 0), std::invalid_argument);
  GroundTruth no_devices = HandBuiltTruth();
  no_devices.devices.clear();
  EXPECT_THROW((void)TrueJointsInMasterColor(no_devices, truth.samples[0].joints_in_world_mm[0]),
               std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
