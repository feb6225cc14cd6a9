// File: synthetic_joint_rig.h
// -----------------------------------------------------------------------------
// A small self-contained fixture for the joint-calibration tests and benchmark
// (independent of the sim/ module): one person walking a figure-eight in front
// of a rig, arms and legs swinging, turning left and right, seen by N devices
// with known extrinsics. Per device: Gaussian joint noise, gross outlier joints
// (still MEDIUM), LOW/NONE joints, frames where the tracker swapped left and
// right, distractor bodies, dropped frames.
//
// Example:
//   SyntheticJointRigOptions options;
//   SyntheticJointRig rig = MakeSyntheticJointRig(options);
//   SyncResult sync = Synchronize(rig.streams, SyncOptions{});
//   // rig.master_depth_from_device_depth[d] is the truth for device d.
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/skeleton/body.h"
#include "kinmocap/skeleton/rigid.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <random>
#include <span>
#include <vector>

namespace kinmocap::testing {

struct SyntheticDevice {
  Eigen::Vector3d position_mm;       // camera centre in the room (X right, Y up, Z away from the master)
  double mirrored_fraction = 0.0;    // fraction of frames whose skeleton comes out left/right swapped
  double noise_sigma_mm = 10.0;      // per axis
  double outlier_fraction = 0.04;    // MEDIUM joints displaced by 150..400 mm
  double low_fraction = 0.10;        // joints reported LOW
  double none_fraction = 0.03;       // joints reported NONE
  double distractor_fraction = 0.0;  // frames with a second person inserted before the real one
  double drop_fraction = 0.0;        // frames the device drops
  bool other_person = false;         // the device tracks a different person (calibration must fail)
};

struct SyntheticJointRigOptions {
  int num_frames = 600;
  std::vector<SyntheticDevice> devices = DefaultDevices();
  unsigned seed = 1;

  // Master in front, one subordinate at the side (30 % of its frames swapped), one behind the
  // person (sees only the back: every frame swapped).
  static std::vector<SyntheticDevice> DefaultDevices() {
    std::vector<SyntheticDevice> devices(3);
    devices[0].position_mm = {0.0, 1000.0, 0.0};
    devices[1].position_mm = {2600.0, 1300.0, 2400.0};
    devices[1].mirrored_fraction = 0.3;
    devices[1].distractor_fraction = 0.1;
    devices[1].drop_fraction = 0.02;
    devices[2].position_mm = {-1200.0, 1100.0, 5600.0};
    devices[2].mirrored_fraction = 1.0;
    devices[2].drop_fraction = 0.02;
    return devices;
  }
};

struct SyntheticJointRig {
  std::vector<DeviceStream> streams;
  std::vector<Rigid3d> master_depth_from_device_depth;  // truth, per device (identity for 0)
  std::vector<int> outliers_injected;                   // per device, on MEDIUM joints
  std::vector<int> frames_mirrored;                     // per device
};

namespace internal {

// Rest pose in the person frame (mm): x = the person's left, y = up, z = forward.
inline std::array<Eigen::Vector3d, kNumJoints> RestPose() {
  std::array<Eigen::Vector3d, kNumJoints> p;
  auto set = [&](JointId j, double x, double y, double z) { p[Index(j)] = Eigen::Vector3d(x, y, z); };
  set(JointId::kPelvis, 0, 1000, 0);
  set(JointId::kSpineNavel, 0, 1200, 10);
  set(JointId::kSpineChest, 0, 1380, 0);
  set(JointId::kNeck, 0, 1540, -10);
  set(JointId::kHead, 0, 1640, 10);
  set(JointId::kNose, 0, 1650, 110);
  set(JointId::kEyeLeft, 32, 1690, 90);
  set(JointId::kEyeRight, -32, 1690, 90);
  set(JointId::kEarLeft, 75, 1670, 0);
  set(JointId::kEarRight, -75, 1670, 0);
  for (const double side : {1.0, -1.0}) {
    const bool left = side > 0;
    set(left ? JointId::kClavicleLeft : JointId::kClavicleRight, side * 40, 1490, 0);
    set(left ? JointId::kShoulderLeft : JointId::kShoulderRight, side * 180, 1470, -10);
    set(left ? JointId::kElbowLeft : JointId::kElbowRight, side * 200, 1190, -10);
    set(left ? JointId::kWristLeft : JointId::kWristRight, side * 210, 940, 10);
    set(left ? JointId::kHandLeft : JointId::kHandRight, side * 212, 870, 15);
    set(left ? JointId::kHandtipLeft : JointId::kHandtipRight, side * 214, 790, 20);
    set(left ? JointId::kThumbLeft : JointId::kThumbRight, side * 200, 880, 60);
    set(left ? JointId::kHipLeft : JointId::kHipRight, side * 95, 950, 0);
    set(left ? JointId::kKneeLeft : JointId::kKneeRight, side * 105, 530, 20);
    set(left ? JointId::kAnkleLeft : JointId::kAnkleRight, side * 110, 90, -10);
    set(left ? JointId::kFootLeft : JointId::kFootRight, side * 110, 30, 130);
  }
  return p;
}

inline Eigen::Matrix3d Rx(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
}
inline Eigen::Matrix3d Ry(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
inline Eigen::Matrix3d Rz(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// Rotates joints `chain` of `pose` by `rotation` about `pivot`.
inline void RotateChain(std::array<Eigen::Vector3d, kNumJoints>& pose,
                        std::span<const JointId> chain,
                        const Eigen::Vector3d& pivot,
                        const Eigen::Matrix3d& rotation) {
  for (JointId j : chain) pose[Index(j)] = pivot + rotation * (pose[Index(j)] - pivot);
}

// The person's joints in the room at time t (s); `phase` varies the person (for distractors).
inline std::array<Eigen::Vector3d, kNumJoints> PoseInRoom(double t,
                                                          double phase,
                                                          const Eigen::Vector3d& offset) {
  std::array<Eigen::Vector3d, kNumJoints> pose = RestPose();
  const double gait = 2.0 * M_PI * 0.9 * t + phase;
  for (const double side : {1.0, -1.0}) {
    const bool left = side > 0;
    const double swing = side * 0.6 * std::sin(gait);
    const double raise = 0.7 + 0.6 * std::sin(0.23 * t + phase + (left ? 0.0 : 1.7));  // abduction
    using J = JointId;
    const Eigen::Vector3d shoulder = pose[Index(left ? J::kShoulderLeft : J::kShoulderRight)];
    const Eigen::Vector3d elbow = pose[Index(left ? J::kElbowLeft : J::kElbowRight)];
    const Eigen::Vector3d hip = pose[Index(left ? J::kHipLeft : J::kHipRight)];
    const Eigen::Vector3d knee = pose[Index(left ? J::kKneeLeft : J::kKneeRight)];
    // Distal joints first, so that a limb's chain is a prefix-extended version of the hand/foot one.
    static constexpr std::array<J, 5> kLeftArm = {
        J::kWristLeft, J::kHandLeft, J::kHandtipLeft, J::kThumbLeft, J::kElbowLeft};
    static constexpr std::array<J, 5> kRightArm = {
        J::kWristRight, J::kHandRight, J::kHandtipRight, J::kThumbRight, J::kElbowRight};
    static constexpr std::array<J, 3> kLeftLeg = {J::kAnkleLeft, J::kFootLeft, J::kKneeLeft};
    static constexpr std::array<J, 3> kRightLeg = {J::kAnkleRight, J::kFootRight, J::kKneeRight};
    const std::span<const J> arm = left ? std::span<const J>(kLeftArm) : std::span<const J>(kRightArm);
    const std::span<const J> leg = left ? std::span<const J>(kLeftLeg) : std::span<const J>(kRightLeg);
    const std::span<const J> hand = arm.first(4);
    const std::span<const J> foot = leg.first(2);
    RotateChain(pose, hand, elbow, Rx(-0.4 - 0.5 * (1.0 + std::sin(gait + 1.0))));  // elbow flex
    RotateChain(pose, arm, shoulder, Rz(side * raise) * Rx(-swing));                // arm swing, abduction
    RotateChain(pose, foot, knee, Rx(0.6 * (1.0 + std::sin(gait + side))));         // knee flex
    RotateChain(pose, leg, hip, Rx(swing));                                         // leg swing
  }
  // Trunk lean, then place in the room: a figure-eight in front of the master, facing it +-45 deg.
  const Eigen::Matrix3d lean = Rx(0.15 * std::sin(0.31 * t + phase));
  const double w = 2.0 * M_PI / 20.0;
  const Eigen::Vector3d root(
      700.0 * std::sin(w * t + phase), 0.0, 2800.0 + 500.0 * std::sin(2.0 * w * t + phase));
  const Eigen::Matrix3d yaw = Ry(M_PI + 0.8 * std::sin(0.37 * t + phase));
  const Eigen::Vector3d pelvis = pose[Index(JointId::kPelvis)];
  for (Eigen::Vector3d& p : pose) p = root + offset + yaw * (pelvis + lean * (p - pelvis));
  return pose;
}

// camera_from_room for a camera at `position` looking at `target` (camera +X right, +Y down, +Z forward).
inline Rigid3d CameraFromRoom(const Eigen::Vector3d& position, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - position).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitY()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.row(0) = x.transpose();
  r.row(1) = y.transpose();
  r.row(2) = z.transpose();
  return Rigid3d::FromRotationMatrix(r, -(r * position));
}

}  // namespace internal

inline SyntheticJointRig MakeSyntheticJointRig(const SyntheticJointRigOptions& options) {
  const int num_devices = static_cast<int>(options.devices.size());
  std::mt19937 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  SyntheticJointRig rig;
  rig.streams.resize(num_devices);
  rig.outliers_injected.assign(num_devices, 0);
  rig.frames_mirrored.assign(num_devices, 0);
  std::vector<Rigid3d> camera_from_room;
  const Eigen::Vector3d look_at(0.0, 900.0, 2800.0);
  for (int d = 0; d < num_devices; ++d) {
    camera_from_room.push_back(internal::CameraFromRoom(options.devices[d].position_mm, look_at));
    DeviceInfo& info = rig.streams[d].info;
    info.serial = "00000" + std::to_string(d + 1);
    info.role = d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate;
    info.subordinate_delay_off_master_us = 160 * d;
    info.source = "synthetic_joint_rig";
  }
  for (int d = 0; d < num_devices; ++d) {
    rig.master_depth_from_device_depth.push_back(camera_from_room[0] * camera_from_room[d].Inverse());
  }
  const double period_s = 1.0 / 30.0;
  for (int f = 0; f < options.num_frames; ++f) {
    const double t = f * period_s;
    const std::array<Eigen::Vector3d, kNumJoints> person =
        internal::PoseInRoom(t, 0.0, Eigen::Vector3d::Zero());
    auto stranger = [t] { return internal::PoseInRoom(t, 2.0, Eigen::Vector3d(1500.0, 0.0, 800.0)); };
    auto impostor = [t] { return internal::PoseInRoom(t + 7.3, 4.0, Eigen::Vector3d::Zero()); };
    for (int d = 0; d < num_devices; ++d) {
      const SyntheticDevice& device = options.devices[d];
      if (uniform(rng) < device.drop_fraction) continue;
      auto observe = [&](const std::array<Eigen::Vector3d, kNumJoints>& joints, bool count_outliers) {
        Body body;
        body.id = 1;
        for (JointId j : AllJoints()) {
          Joint& joint = body.joint(j);
          Eigen::Vector3d p = camera_from_room[d] * joints[Index(j)];
          p += device.noise_sigma_mm * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
          const double u = uniform(rng);
          joint.confidence = u < device.none_fraction                         ? Confidence::kNone
                             : u < device.none_fraction + device.low_fraction ? Confidence::kLow
                                                                              : Confidence::kMedium;
          if (joint.confidence == Confidence::kMedium && uniform(rng) < device.outlier_fraction) {
            const Eigen::Vector3d direction =
                Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
            p += (150.0 + 250.0 * uniform(rng)) * direction;
            if (count_outliers) ++rig.outliers_injected[d];
          }
          joint.position_mm = p.cast<float>();
        }
        return body;
      };
      BodyFrame frame;
      frame.device_index = d;
      frame.device_timestamp = std::chrono::microseconds(static_cast<std::int64_t>(std::llround(t * 1e6)) +
                                                         rig.streams[d].info.subordinate_delay_off_master_us);
      if (uniform(rng) < device.distractor_fraction) frame.bodies.push_back(observe(stranger(), false));
      Body body = observe(device.other_person ? impostor() : person, true);
      if (uniform(rng) < device.mirrored_fraction) {
        body = MirrorSwapBody(body);
        ++rig.frames_mirrored[d];
      }
      frame.bodies.push_back(body);
      rig.streams[d].frames.push_back(std::move(frame));
    }
  }
  return rig;
}

}  // namespace kinmocap::testing
