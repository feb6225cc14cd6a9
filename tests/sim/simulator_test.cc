#include "kinmocap/sim/simulator.h"

#include "kinmocap/camera/projection.h"
#include "kinmocap/sim/reference_calibration.h"

#include <cmath>
#include <cstring>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <map>
#include <set>

namespace kinmocap {
namespace {

using std::chrono::microseconds;

// Every bit of every stream, in a fixed order: identical strings <=> identical streams.
std::string SerializeStreams(const std::vector<DeviceStream>& streams) {
  std::string out;
  auto put = [&out](const void* data, size_t size) { out.append(static_cast<const char*>(data), size); };
  for (const DeviceStream& stream : streams) {
    out += stream.info.serial;
    for (const BodyFrame& frame : stream.frames) {
      const std::int64_t ts = frame.device_timestamp.count();
      put(&ts, sizeof(ts));
      for (const Body& body : frame.bodies) {
        put(&body.id, sizeof(body.id));
        for (const Joint& joint : body.joints) {
          put(joint.position_mm.data(), 3 * sizeof(float));
          put(joint.orientation.coeffs().data(), 4 * sizeof(float));
          put(&joint.confidence, sizeof(joint.confidence));
        }
      }
    }
  }
  return out;
}

// A short scenario with every effect switched on.
SimulatorOptions ShortScenario(double duration_s = 4.0) {
  SimulatorOptions options = DefaultPreset();
  options.duration_s = duration_s;
  options.phases = {{"normal", 0.0, 1.0}, {"sub1_occluded", 1.0, 3.0}, {"master_strong_light", 3.0, 4.0}};
  options.effects.occluders.resize(1);
  options.effects.occluders[0].device = 1;
  options.effects.occluders[0].start_s = 1.0;
  options.effects.occluders[0].end_s = 3.0;
  options.effects.strong_light = {{0, 3.0, 4.0}};
  options.effects.frame_drops.probability = 0.02;
  return options;
}

// The device stream frame with this capture's timestamp, or nullptr (dropped).
const BodyFrame* FrameAt(const DeviceStream& stream, microseconds timestamp) {
  for (const BodyFrame& frame : stream.frames) {
    if (frame.device_timestamp == timestamp) return &frame;
  }
  return nullptr;
}

// Error vectors (reported - truth, device frame) of one person's joints in every reported frame of a
// device, by capture index. Only unswapped bodies.
struct JointError {
  int frame;
  int joint;
  Confidence confidence;
  Eigen::Vector3d error;
  double distance_mm;
};
std::vector<JointError> Errors(const SimulationResult& result, int device) {
  std::vector<JointError> out;
  const GroundTruth& truth = result.truth;
  for (size_t k = 0; k < truth.samples.size(); ++k) {
    const DeviceFrameLabel& label = truth.samples[k].devices[device];
    if (label.dropped || !label.people[0].tracked || label.people[0].swapped) continue;
    const BodyFrame* frame = FrameAt(result.streams[device], label.device_timestamp);
    if (frame == nullptr || frame->bodies.empty()) continue;
    const JointPositions joints = TrueJointsInDeviceDepth(truth, k, 0, device);
    for (int j = 0; j < kNumJoints; ++j) {
      const Joint& reported = frame->bodies[0].joints[j];
      out.push_back({static_cast<int>(k),
                     j,
                     reported.confidence,
                     reported.position_mm.cast<double>() - joints[j],
                     joints[j].norm()});
    }
  }
  return out;
}

TEST(SimulatorTest, Nominal) {
  const SimulatorOptions options = ShortScenario();
  const SimulationResult result = Simulate(options);
  ASSERT_EQ(result.streams.size(), 3u);
  ASSERT_EQ(result.truth.samples.size(), 120u);  // 4 s at 30 fps
  EXPECT_EQ(result.streams[0].info.role, DeviceRole::kMaster);
  EXPECT_EQ(result.streams[1].info.role, DeviceRole::kSubordinate);
  EXPECT_EQ(result.streams[2].info.role, DeviceRole::kSubordinate);
  EXPECT_EQ(result.streams[0].info.subordinate_delay_off_master_us, 0);
  EXPECT_EQ(result.streams[1].info.subordinate_delay_off_master_us, 160);
  EXPECT_EQ(result.streams[2].info.subordinate_delay_off_master_us, 320);
  std::set<std::string> serials;
  for (const DeviceStream& stream : result.streams) {
    serials.insert(stream.info.serial);
    EXPECT_EQ(stream.info.depth_mode, DepthMode::kNfovUnbinned);
    EXPECT_DOUBLE_EQ(stream.info.fps, 30.0);
    ASSERT_TRUE(stream.info.calibration.has_value());
    EXPECT_EQ(stream.info.calibration->serial, stream.info.serial);
    EXPECT_GT(stream.frames.size(), 100u);
    for (size_t f = 1; f < stream.frames.size(); ++f) {
      EXPECT_GT(stream.frames[f].device_timestamp, stream.frames[f - 1].device_timestamp);
    }
  }
  EXPECT_EQ(serials.size(), 3u);
  EXPECT_EQ(result.truth.phases.size(), 3u);
  EXPECT_EQ(result.truth.phases[1].name, "sub1_occluded");
  // Each capture's master timestamp lies in the phase of its nominal time (boundaries included).
  for (const TruthSample& sample : result.truth.samples) {
    const double t = sample.frame_index / 30.0;
    const PhaseGroundTruth* phase = result.truth.PhaseAt(sample.master_timestamp);
    ASSERT_NE(phase, nullptr) << sample.frame_index;
    EXPECT_EQ(phase->name,
              t < 1.0 - 1e-9   ? "normal"
              : t < 3.0 - 1e-9 ? "sub1_occluded"
                               : "master_strong_light");
    EXPECT_EQ(sample.devices[0].strong_light, t >= 3.0 - 1e-9);
    EXPECT_EQ(sample.devices[1].scene_occluder, t >= 1.0 - 1e-9 && t < 3.0 - 1e-9);
  }
  EXPECT_EQ(result.truth.devices.size(), 3u);
}

TEST(SimulatorTest, SameSeedGivesIdenticalStreamsDifferentSeedDoesNot) {
  SimulatorOptions options = ShortScenario(2.0);
  options.seed = 1234;
  const SimulationResult a = Simulate(options);
  const SimulationResult b = Simulate(options);
  EXPECT_EQ(SerializeStreams(a.streams), SerializeStreams(b.streams));
  ASSERT_EQ(a.truth.samples.size(), b.truth.samples.size());
  for (size_t k = 0; k < a.truth.samples.size(); ++k) {
    EXPECT_EQ(a.truth.samples[k].master_timestamp, b.truth.samples[k].master_timestamp);
    EXPECT_EQ(a.truth.samples[k].joints_in_world_mm[0][0], b.truth.samples[k].joints_in_world_mm[0][0]);
  }
  options.seed = 1235;
  const SimulationResult c = Simulate(options);
  EXPECT_NE(SerializeStreams(a.streams), SerializeStreams(c.streams));
  EXPECT_EQ(c.truth.seed, 1235u);
}

TEST(SimulatorTest, NeverReportsHighConfidence) {
  for (const std::string& name : PresetNames()) {
    SimulatorOptions options = *PresetByName(name);
    options.duration_s = 1.0;
    const SimulationResult result = Simulate(options);
    int medium = 0;
    for (const DeviceStream& stream : result.streams) {
      for (const BodyFrame& frame : stream.frames) {
        for (const Body& body : frame.bodies) {
          for (const Joint& joint : body.joints) {
            EXPECT_NE(joint.confidence, Confidence::kHigh) << name;
            medium += joint.confidence == Confidence::kMedium;
          }
        }
      }
    }
    EXPECT_GT(medium, 0) << name;
  }
}

TEST(SimulatorTest, TimestampsFollowConfiguredDelays) {
  SimulatorOptions options = ShortScenario(3.0);
  options.effects.frame_drops.enabled = false;
  options.rig.timestamp_jitter_us = 3.0;
  options.rig.master_depth_delay_off_color_us = -80;
  options.rig.clock_offset_us = {0, 0, 5000};
  const SimulationResult result = Simulate(options);
  const std::int64_t start = options.rig.device_clock_start_us;
  double sum_sub1 = 0.0;
  double sum_sub2 = 0.0;
  for (size_t k = 0; k < result.truth.samples.size(); ++k) {
    const std::int64_t master = result.streams[0].frames[k].device_timestamp.count();
    const std::int64_t sub1 = result.streams[1].frames[k].device_timestamp.count();
    const std::int64_t sub2 = result.streams[2].frames[k].device_timestamp.count();
    const std::int64_t nominal = start + CaptureTimeUs(static_cast<std::int64_t>(k), 30.0);
    // Master: common clock + its depth delay (-80 µs) + jitter.
    EXPECT_NEAR(master, nominal - 80, 20);
    // Subordinate i: common clock + 160·i µs (+ clock offset) + jitter; relative to the master's
    // depth capture that is 160·i + 80 µs.
    EXPECT_NEAR(sub1 - nominal, 160, 20);
    EXPECT_NEAR(sub2 - nominal, 320 + 5000, 20);
    sum_sub1 += static_cast<double>(sub1 - nominal);
    sum_sub2 += static_cast<double>(sub2 - nominal - 5000);
    EXPECT_EQ(result.truth.samples[k].master_timestamp.count(), master);
  }
  const double n = static_cast<double>(result.truth.samples.size());
  EXPECT_NEAR(sum_sub1 / n, 160.0, 1.5);
  EXPECT_NEAR(sum_sub2 / n, 320.0, 1.5);
  // Frame period 33333/33334 µs.
  const std::int64_t period = result.streams[1].frames[31].device_timestamp.count() -
                              result.streams[1].frames[1].device_timestamp.count();
  EXPECT_NEAR(period, 1'000'000, 20);
}

TEST(SimulatorTest, JitterIsAFewMicroseconds) {
  SimulatorOptions options = ShortScenario(3.0);
  options.effects.frame_drops.enabled = false;
  options.rig.timestamp_jitter_us = 0.0;
  const SimulationResult exact = Simulate(options);
  for (size_t k = 0; k < exact.truth.samples.size(); ++k) {
    EXPECT_EQ(exact.streams[2].frames[k].device_timestamp.count(),
              options.rig.device_clock_start_us + CaptureTimeUs(static_cast<std::int64_t>(k), 30.0) + 320);
  }
  options.rig.timestamp_jitter_us = 3.0;
  const SimulationResult jittered = Simulate(options);
  int differing = 0;
  for (size_t k = 0; k < jittered.truth.samples.size(); ++k) {
    differing +=
        jittered.streams[2].frames[k].device_timestamp != exact.streams[2].frames[k].device_timestamp;
  }
  EXPECT_GT(differing, 30);
}

// Independent re-implementation of the panel test: does the line of sight from the device origin to
// the point cross the rectangle?
bool BehindPanel(const OccluderOptions& panel, const Eigen::Vector3d& p) {
  if (p.z() <= panel.center_in_device_mm.z()) return false;
  const Eigen::Vector3d on_plane = p * (panel.center_in_device_mm.z() / p.z());
  return std::abs(on_plane.x() - panel.center_in_device_mm.x()) <= panel.width_mm / 2 &&
         std::abs(on_plane.y() - panel.center_in_device_mm.y()) <= panel.height_mm / 2;
}

TEST(SimulatorTest, OccluderMakesHiddenJointsLowOnlyDuringItsWindow) {
  SimulatorOptions options = ShortScenario(4.0);
  options.effects.frame_drops.enabled = false;
  const OccluderOptions panel = options.effects.occluders[0];  // device 1, [1 s, 3 s)
  const SimulationResult result = Simulate(options);
  int hidden_low = 0;
  int hidden_outside_window_not_low = 0;
  int hidden_in_window = 0;
  for (size_t k = 0; k < result.truth.samples.size(); ++k) {
    const double t = static_cast<double>(k) / 30.0;
    const bool in_window = t >= 1.0 + 0.001 && t < 3.0 - 0.001;
    const bool outside = t < 1.0 - 0.001 || t >= 3.0 + 0.001;
    const JointPositions truth = TrueJointsInDeviceDepth(result.truth, k, 0, 1);
    const PersonFrameLabel& label = result.truth.samples[k].devices[1].people[0];
    ASSERT_TRUE(label.tracked) << "the upper body stays visible";
    const Body& body = result.streams[1].frames[k].bodies.at(0);
    if (in_window || outside) {
      EXPECT_EQ(result.truth.samples[k].devices[1].scene_occluder, in_window);
    }
    for (int j = 0; j < kNumJoints; ++j) {
      if (!BehindPanel(panel, truth[j]) || body.joints[j].confidence == Confidence::kNone) continue;
      const bool self_hidden = (label.self_occluded_mask >> j) & 1u;
      if (in_window) {
        ++hidden_in_window;
        hidden_low += body.joints[j].confidence == Confidence::kLow;
        EXPECT_TRUE((label.scene_occluded_mask >> j) & 1u);
      } else if (outside && !self_hidden) {
        hidden_outside_window_not_low += body.joints[j].confidence == Confidence::kMedium;
        EXPECT_FALSE((label.scene_occluded_mask >> j) & 1u);
      }
    }
  }
  EXPECT_GT(hidden_in_window, 60 * 8) << "the waist-high panel hides the legs for 2 s";
  EXPECT_EQ(hidden_low, hidden_in_window);
  EXPECT_GT(hidden_outside_window_not_low, 30 * 8);
  // The other subordinate sees no panel at all.
  for (const TruthSample& sample : result.truth.samples)
    EXPECT_EQ(sample.devices[2].people[0].scene_occluded_mask, 0u);
}

TEST(SimulatorTest, OccludedJointsHaveLargerTemporallySmoothError) {
  SimulatorOptions options = ShortScenario(4.0);
  options.effects.frame_drops.enabled = false;
  options.effects.strong_light.clear();
  const SimulationResult result = Simulate(options);
  const std::vector<JointError> errors = Errors(result, 1);
  double low_sum = 0.0, medium_sum = 0.0;
  int low_n = 0, medium_n = 0;
  std::map<std::pair<int, int>, Eigen::Vector3d> by_frame_joint;
  for (const JointError& e : errors) {
    by_frame_joint[{e.frame, e.joint}] = e.error;
    if (e.confidence == Confidence::kLow) {
      low_sum += e.error.norm();
      ++low_n;
    } else if (e.confidence == Confidence::kMedium) {
      medium_sum += e.error.norm();
      ++medium_n;
    }
  }
  ASSERT_GT(low_n, 200);
  ASSERT_GT(medium_n, 200);
  EXPECT_GT(low_sum / low_n, 1.5 * medium_sum / medium_n);
  // Smooth: a LOW joint's error changes far less from frame to frame than its size.
  double step_sum = 0.0;
  double size_sum = 0.0;
  for (const JointError& e : errors) {
    if (e.confidence != Confidence::kLow) continue;
    auto previous = by_frame_joint.find({e.frame - 1, e.joint});
    if (previous == by_frame_joint.end()) continue;
    step_sum += (e.error - previous->second).norm();
    size_sum += e.error.norm();
  }
  // (White noise of the same size would give ~1.4.)
  EXPECT_LT(step_sum, 0.6 * size_sum);
}

TEST(SimulatorTest, JointsOutsideTheDepthFieldOfViewAreNone) {
  // One device 1.2 m in front of a standing person: the feet are below the depth image.
  SimulatorOptions options;
  options.rig.num_devices = 1;
  options.rig.radius_mm = 1200.0;
  options.duration_s = 1.0;
  options.effects.frame_drops.enabled = false;
  const SimulationResult result = Simulate(options);
  const CameraIntrinsics depth =
      result.streams[0].info.calibration->DepthIntrinsics(DepthMode::kNfovUnbinned);
  int none = 0;
  for (size_t k = 0; k < result.truth.samples.size(); ++k) {
    const JointPositions truth = TrueJointsInDeviceDepth(result.truth, k, 0, 0);
    ASSERT_EQ(result.streams[0].frames[k].bodies.size(), 1u);
    const Body& body = result.streams[0].frames[k].bodies[0];
    for (int j = 0; j < kNumJoints; ++j) {
      // Where the true joint falls on the device's depth image (its own factory intrinsics).
      const std::optional<Eigen::Vector2d> pixel = Project(depth, truth[j]);
      const bool well_inside = pixel && pixel->x() > 10 && pixel->x() < depth.width - 10 && pixel->y() > 10 &&
                               pixel->y() < depth.height - 10;
      const bool well_outside = !pixel || pixel->x() < -10 || pixel->x() > depth.width + 10 ||
                                pixel->y() < -10 || pixel->y() > depth.height + 10;
      if (well_outside) {
        EXPECT_EQ(body.joints[j].confidence, Confidence::kNone) << JointName(JointFromIndex(j));
        ++none;
      } else if (well_inside) {
        EXPECT_NE(body.joints[j].confidence, Confidence::kNone) << JointName(JointFromIndex(j));
      }
    }
    for (JointId foot :
         {JointId::kFootLeft, JointId::kFootRight, JointId::kAnkleLeft, JointId::kAnkleRight}) {
      EXPECT_EQ(body.joint(foot).confidence, Confidence::kNone);
    }
  }
  EXPECT_GE(none, 4 * 30) << "ankles and feet";
  // Beyond the NFOV range (3.86 m) no body is reported at all.
  options.rig.radius_mm = 4500.0;
  const SimulationResult far = Simulate(options);
  for (const BodyFrame& frame : far.streams[0].frames) EXPECT_TRUE(frame.bodies.empty());
  for (const TruthSample& sample : far.truth.samples) {
    EXPECT_FALSE(sample.devices[0].people[0].tracked);
    EXPECT_EQ(sample.devices[0].people[0].out_of_view_mask, 0xFFFFFFFFu);
  }
}

// A person facing device 0 with the back to device 1 (2 devices on a ring, no noise).
SimulationResult FacingAwayTake(bool face_towards_camera) {
  SimulatorOptions options;
  options.duration_s = 1.0;
  options.noise.enabled = false;
  options.effects.frame_drops.enabled = false;
  options.effects.self_occlusion = false;
  options.effects.left_right_swap.face_towards_camera = face_towards_camera;
  options.rig.num_devices = 2;  // ring: device 0 at +X, device 1 at -X
  options.people[0].motion.type = MotionType::kTPose;
  options.people[0].motion.heading_deg = 0.0;
  return Simulate(options);
}

bool IsFace(JointId j) {
  return j == JointId::kNose || j == JointId::kEyeLeft || j == JointId::kEyeRight || j == JointId::kEarLeft ||
         j == JointId::kEarRight;
}

TEST(SimulatorTest, FacingAwaySkeletonHasItsFaceTurnedToTheCamera) {
  const SimulationResult result = FacingAwayTake(true);
  for (size_t k = 0; k < result.truth.samples.size(); ++k) {
    ASSERT_TRUE(result.truth.samples[k].devices[1].people[0].swapped);
    const JointPositions truth = TrueJointsInDeviceDepth(result.truth, k, 0, 1);
    const Body& body = result.streams[1].frames[k].bodies.at(0);
    // Everything but the face is the pure relabelling.
    for (JointId j : AllJoints()) {
      if (IsFace(j)) continue;
      EXPECT_LT((body.joint(j).position_mm.cast<double>() - truth[Index(JointMirror(j))]).norm(), 0.01)
          << JointName(j);
    }
    // The nose is on the camera's side of the ears (nearer the device than the ears' midpoint), as for
    // a person facing it, while the true nose is on the far side; the ears stay where they are.
    const Eigen::Vector3d ears = 0.5 * (truth[Index(JointId::kEarLeft)] + truth[Index(JointId::kEarRight)]);
    EXPECT_LT(body.joint(JointId::kNose).position_mm.cast<double>().z(), ears.z() - 50.0);
    EXPECT_GT(truth[Index(JointId::kNose)].z(), ears.z() + 50.0);
    EXPECT_LT(
        (body.joint(JointId::kEarLeft).position_mm.cast<double>() - truth[Index(JointId::kEarRight)]).norm(),
        5.0);
  }
}

TEST(SimulatorTest, PersonFacingAwayIsMirrorSwapped) {
  const SimulationResult result = FacingAwayTake(/*face_towards_camera=*/false);  // the pure relabelling
  for (size_t k = 0; k < result.truth.samples.size(); ++k) {
    EXPECT_FALSE(result.truth.samples[k].devices[0].people[0].swapped);
    EXPECT_TRUE(result.truth.samples[k].devices[1].people[0].swapped);
    EXPECT_NEAR(result.truth.samples[k].devices[1].people[0].facing_angle_deg, 180.0, 1.0);
    for (int device = 0; device < 2; ++device) {
      const JointPositions truth = TrueJointsInDeviceDepth(result.truth, k, 0, device);
      const Body& body = result.streams[device].frames[k].bodies.at(0);
      const bool swapped = device == 1;
      for (JointId j : AllJoints()) {
        const JointId source = swapped ? JointMirror(j) : j;
        EXPECT_LT((body.joint(j).position_mm.cast<double>() - truth[Index(source)]).norm(), 0.01)
            << "device " << device << " " << JointName(j);
      }
      // The swap is visible: the reported LEFT hand is where the true RIGHT hand is.
      const double left_hand_error =
          (body.joint(JointId::kHandLeft).position_mm.cast<double>() - truth[Index(JointId::kHandLeft)])
              .norm();
      if (swapped) {
        EXPECT_GT(left_hand_error, 1000.0);
      }
    }
  }
}

TEST(SimulatorTest, LeftRightSwapHasHysteresis) {
  SimulatorOptions options = *PresetByName("turning");
  options.people[0].motion.turn_rate_deg_per_s = 60.0;
  options.duration_s = 12.0;  // two full turns
  options.rig.num_devices = 1;
  const SimulationResult result = Simulate(options);
  const LeftRightSwapOptions& swap = options.effects.left_right_swap;
  bool saw_swapped_between = false;
  bool saw_unswapped_between = false;
  int transitions = 0;
  for (size_t k = 1; k < result.truth.samples.size(); ++k) {
    const PersonFrameLabel& now = result.truth.samples[k].devices[0].people[0];
    const PersonFrameLabel& before = result.truth.samples[k - 1].devices[0].people[0];
    if (now.swapped && !before.swapped) {
      EXPECT_GT(now.facing_angle_deg, swap.enter_deg);
    }
    if (!now.swapped && before.swapped) {
      EXPECT_LT(now.facing_angle_deg, swap.exit_deg);
    }
    transitions += now.swapped != before.swapped;
    if (now.facing_angle_deg > swap.exit_deg + 2 && now.facing_angle_deg < swap.enter_deg - 2) {
      (now.swapped ? saw_swapped_between : saw_unswapped_between) = true;
    }
  }
  EXPECT_TRUE(saw_swapped_between);
  EXPECT_TRUE(saw_unswapped_between);
  EXPECT_GE(transitions, 3);
  options.effects.left_right_swap.enabled = false;
  const SimulationResult off = Simulate(options);
  for (const TruthSample& sample : off.truth.samples) EXPECT_FALSE(sample.devices[0].people[0].swapped);
}

TEST(SimulatorTest, StrongLightRaisesError) {
  SimulatorOptions options;
  options.duration_s = 6.0;
  options.effects.frame_drops.enabled = false;
  options.effects.strong_light = {{0, 2.0, 4.0}};
  const SimulationResult result = Simulate(options);
  // Error about its own mean per joint (removes the constant biases): the random part.
  const std::vector<JointError> errors = Errors(result, 0);
  std::map<int, Eigen::Vector3d> mean;
  std::map<int, int> count;
  for (const JointError& e : errors) {
    if (e.confidence != Confidence::kMedium) continue;
    mean.try_emplace(e.joint, Eigen::Vector3d::Zero()).first->second += e.error;
    ++count[e.joint];
  }
  for (auto& [joint, sum] : mean) sum /= count[joint];
  double lit = 0.0, normal = 0.0;
  int lit_n = 0, normal_n = 0;
  for (const JointError& e : errors) {
    if (e.confidence != Confidence::kMedium) continue;
    const double t = e.frame / 30.0;
    const double squared = (e.error - mean[e.joint]).squaredNorm();
    if (t >= 2.0 && t < 4.0) {
      lit += squared;
      ++lit_n;
    } else {
      normal += squared;
      ++normal_n;
    }
    if (std::abs(t - 2.0) > 0.01 && std::abs(t - 4.0) > 0.01) {
      EXPECT_EQ(result.truth.samples[e.frame].devices[0].strong_light, t > 2.0 && t < 4.0);
    }
  }
  ASSERT_GT(lit_n, 1000);
  ASSERT_GT(normal_n, 1000);
  EXPECT_GT(std::sqrt(lit / lit_n), 1.8 * std::sqrt(normal / normal_n));
  // The other devices are unaffected.
  for (const TruthSample& sample : result.truth.samples) EXPECT_FALSE(sample.devices[1].strong_light);
}

TEST(SimulatorTest, NoiseGrowsWithDistanceAndIsCorrelatedInTime) {
  SimulatorOptions options;
  options.duration_s = 10.0;
  options.effects.frame_drops.enabled = false;
  options.effects.self_occlusion = false;
  options.rig.num_devices = 2;
  options.rig.placement = PlacementPreset::kExplicit;
  options.rig.world_from_device_depth = {LookAtPose({1500, 0, 1200}, {0, 0, 1000}),
                                         LookAtPose({3400, 500, 1200}, {0, 0, 1000})};
  options.people[0].motion.type = MotionType::kTPose;
  options.people[0].motion.heading_deg = 4.0;
  options.people[0].motion.sway_mm = 0.0;
  const SimulationResult result = Simulate(options);
  double std_by_device[2];
  for (int device = 0; device < 2; ++device) {
    const std::vector<JointError> errors = Errors(result, device);
    std::map<int, Eigen::Vector3d> mean;
    std::map<int, int> count;
    for (const JointError& e : errors) {
      if (e.confidence != Confidence::kMedium) continue;
      mean.try_emplace(e.joint, Eigen::Vector3d::Zero()).first->second += e.error;
      ++count[e.joint];
    }
    for (auto& [joint, sum] : mean) sum /= count[joint];
    double sum = 0.0;
    int n = 0;
    double lag_product = 0.0;
    double lag_norm = 0.0;
    std::map<std::pair<int, int>, Eigen::Vector3d> residual;
    for (const JointError& e : errors) {
      if (e.confidence != Confidence::kMedium) continue;
      const Eigen::Vector3d r = e.error - mean[e.joint];
      residual[{e.frame, e.joint}] = r;
      sum += r.squaredNorm();
      ++n;
      auto previous = residual.find({e.frame - 1, e.joint});
      if (previous != residual.end()) {
        lag_product += r.dot(previous->second);
        lag_norm += r.squaredNorm();
      }
    }
    ASSERT_GT(n, 3000);
    std_by_device[device] = std::sqrt(sum / n);
    // Ornstein-Uhlenbeck with tau = 0.15 s at 30 fps: lag-1 correlation exp(-1/4.5) ~ 0.80; white
    // noise would give ~0.
    EXPECT_GT(lag_product / lag_norm, 0.6) << "device " << device;
  }
  // Lateral std 3 + 2.5/m: 6.75 mm at 1.5 m vs 11.5 mm at 3.4 m.
  EXPECT_GT(std_by_device[1], 1.4 * std_by_device[0]);
}

// Mean coefficient of variation of the bone lengths of one device's first body, MEDIUM joints only.
double MeanBoneCv(const DeviceStream& stream) {
  double sum_cv = 0.0;
  int bones = 0;
  for (const Bone& bone : Bones()) {
    double sum = 0.0, sum_sq = 0.0;
    int n = 0;
    for (const BodyFrame& frame : stream.frames) {
      if (frame.bodies.empty()) continue;
      const Joint& a = frame.bodies[0].joint(bone.parent);
      const Joint& b = frame.bodies[0].joint(bone.child);
      if (a.confidence != Confidence::kMedium || b.confidence != Confidence::kMedium) continue;
      const double length = (a.position_mm - b.position_mm).cast<double>().norm();
      sum += length;
      sum_sq += length * length;
      ++n;
    }
    if (n < 10) continue;
    const double mean = sum / n;
    sum_cv += std::sqrt(std::max(0.0, sum_sq / n - mean * mean)) / mean;
    ++bones;
  }
  return bones > 0 ? sum_cv / bones : 0.0;
}

// The systematic model (issue 13): errors carried down the limbs, bone lengths steady per device. Against
// the independent-joint defaults on the same take: steadier bones (real k4abt: CV 0.026-0.034), and hands
// and feet that err more than the trunk relative to the body.
TEST(SimulatorTest, SystematicModelKeepsBoneLengthsAndCarriesErrorsDownTheLimbs) {
  SimulatorOptions options;
  options.duration_s = 10.0;
  options.effects.frame_drops.enabled = false;
  options.rig.num_devices = 2;  // 90 degrees apart, the person facing between them (no mirrored bodies)
  options.rig.placement = PlacementPreset::kArc;
  options.rig.arc_deg = 90.0;
  options.people[0].motion.type = MotionType::kSquats;
  options.people[0].motion.heading_deg = 45.0;
  EXPECT_FALSE(options.noise.HasSkeletonErrors());
  const SimulationResult independent = Simulate(options);
  options.noise = SystematicTrackerNoise();
  EXPECT_TRUE(options.noise.HasSkeletonErrors());
  const SimulationResult systematic = Simulate(options);
  for (int device = 0; device < 2; ++device) {
    const double cv_independent = MeanBoneCv(independent.streams[device]);
    const double cv_systematic = MeanBoneCv(systematic.streams[device]);
    std::printf("[figures] device %d bone-length CV: independent %.4f, systematic %.4f\n",
                device,
                cv_independent,
                cv_systematic);
    EXPECT_GT(cv_independent, 0.06) << device;
    EXPECT_GT(cv_systematic, 0.01) << device;
    EXPECT_LT(cv_systematic, 0.04) << device;
    // Mean error per joint relative to the pelvis's (the ray bias and the body's common noise move every
    // joint alike): the limb ends against the spine.
    std::map<int, Eigen::Vector3d> pelvis_error;
    const std::vector<JointError> errors = Errors(systematic, device);
    for (const JointError& e : errors) {
      if (e.joint == Index(JointId::kPelvis)) pelvis_error[e.frame] = e.error;
    }
    std::map<int, double> sum;
    std::map<int, int> count;
    for (const JointError& e : errors) {
      if (e.confidence != Confidence::kMedium || pelvis_error.count(e.frame) == 0) continue;
      sum[e.joint] += (e.error - pelvis_error[e.frame]).norm();
      ++count[e.joint];
    }
    auto mean_error = [&](JointId j) { return sum[Index(j)] / std::max(1, count[Index(j)]); };
    const double trunk = 0.5 * (mean_error(JointId::kSpineNavel) + mean_error(JointId::kSpineChest));
    const double ends = 0.25 * (mean_error(JointId::kHandLeft) + mean_error(JointId::kHandRight) +
                                mean_error(JointId::kFootLeft) + mean_error(JointId::kFootRight));
    std::printf(
        "[figures] device %d mean error relative to the pelvis: trunk %.1f mm, hands and feet %.1f mm\n",
        device,
        trunk,
        ends);
    EXPECT_GT(ends, 1.3 * trunk) << device;
  }
  // Noise off: the skeleton model is off too (reported positions exact).
  options.noise.enabled = false;
  const SimulationResult exact = Simulate(options);
  for (const JointError& e : Errors(exact, 0)) EXPECT_LT(e.error.norm(), 1.0);
}

TEST(SimulatorTest, FrameDropsRemoveFrames) {
  SimulatorOptions options = ShortScenario(6.0);
  options.effects.frame_drops.probability = 0.15;
  const SimulationResult result = Simulate(options);
  for (int device = 0; device < 3; ++device) {
    int dropped = 0;
    for (const TruthSample& sample : result.truth.samples) {
      const DeviceFrameLabel& label = sample.devices[device];
      dropped += label.dropped;
      EXPECT_EQ(FrameAt(result.streams[device], label.device_timestamp) == nullptr, label.dropped);
    }
    EXPECT_EQ(result.streams[device].frames.size() + dropped, result.truth.samples.size());
    EXPECT_NEAR(dropped / 180.0, 0.15, 0.07);
  }
  options.effects.frame_drops.enabled = false;
  const SimulationResult none = Simulate(options);
  for (const DeviceStream& stream : none.streams) EXPECT_EQ(stream.frames.size(), 180u);
}

TEST(SimulatorTest, TrackerIdChangesAfterLoss) {
  SimulatorOptions options = ShortScenario(4.0);
  options.effects.frame_drops.enabled = false;
  // A panel covering device 1's whole view from 1 s to 2 s: the person is lost there.
  options.effects.occluders[0].end_s = 2.0;
  options.effects.occluders[0].center_in_device_mm = {0, 0, 600};
  options.effects.occluders[0].width_mm = 3000;
  options.effects.occluders[0].height_mm = 3000;
  const SimulationResult result = Simulate(options);
  std::vector<std::uint32_t> ids_before, ids_after;
  int lost = 0;
  for (size_t k = 0; k < result.truth.samples.size(); ++k) {
    const double t = k / 30.0;
    const PersonFrameLabel& label = result.truth.samples[k].devices[1].people[0];
    const BodyFrame* frame = FrameAt(result.streams[1], result.truth.samples[k].devices[1].device_timestamp);
    ASSERT_NE(frame, nullptr);
    if (t > 1.01 && t < 1.99) {
      EXPECT_FALSE(label.tracked);
      EXPECT_TRUE(frame->bodies.empty());
      ++lost;
    } else if (t < 0.99) {
      ASSERT_EQ(frame->bodies.size(), 1u);
      ids_before.push_back(frame->bodies[0].id);
    } else if (t > 2.01) {
      ASSERT_EQ(frame->bodies.size(), 1u);
      ids_after.push_back(frame->bodies[0].id);
      EXPECT_EQ(label.body_id, frame->bodies[0].id);
    }
    // Device 0 never loses the person: one id throughout.
    EXPECT_EQ(result.streams[0].frames[k].bodies.at(0).id, result.streams[0].frames[0].bodies.at(0).id);
  }
  EXPECT_GT(lost, 25);
  ASSERT_FALSE(ids_before.empty());
  ASSERT_FALSE(ids_after.empty());
  EXPECT_THAT(ids_before, testing::Each(ids_before[0]));
  EXPECT_THAT(ids_after, testing::Each(ids_after[0]));
  EXPECT_NE(ids_before[0], ids_after[0]);

  options.effects.id_changes.enabled = false;
  const SimulationResult same = Simulate(options);
  EXPECT_EQ(same.streams[1].frames.front().bodies.at(0).id, same.streams[1].frames.back().bodies.at(0).id);
}

TEST(SimulatorTest, NoiseFreeObservationsEqualTruthInEachDepthFrame) {
  SimulatorOptions options = ShortScenario(1.0);
  options.noise.enabled = false;
  options.effects.frame_drops.enabled = false;
  // Truth is sampled at the master's capture instant; with no delays and no jitter every device
  // captures at that instant (otherwise the hands move up to ~0.6 mm in 320 µs).
  options.rig.subordinate_delay_step_us = 0;
  options.rig.timestamp_jitter_us = 0.0;
  const SimulationResult result = Simulate(options);
  for (size_t k = 0; k < result.truth.samples.size(); ++k) {
    const JointPositions world = TrueJointsInWorld(result.truth, k, 0);
    const JointPositions in_master = TrueJointsInDeviceDepth(result.truth, k, 0, 0);
    for (int device = 0; device < 3; ++device) {
      const JointPositions truth = TrueJointsInDeviceDepth(result.truth, k, 0, device);
      const Body& body = result.streams[device].frames[k].bodies.at(0);
      for (int j = 0; j < kNumJoints; ++j) {
        EXPECT_LT((body.joints[j].position_mm.cast<double>() - truth[j]).norm(), 0.01);
        EXPECT_NEAR(body.joints[j].orientation.norm(), 1.0f, 1e-5f);
        // Extrinsics are consistent: master_depth_from_device maps device joints onto master joints.
        const Eigen::Vector3d in_master_via_device =
            result.truth.devices[device].master_depth_from_device_depth * truth[j];
        EXPECT_LT((in_master_via_device - in_master[j]).norm(), 1e-6);
        EXPECT_LT((result.truth.devices[device].world_from_device_depth * truth[j] - world[j]).norm(), 1e-6);
      }
    }
    const JointPositions color = TrueJointsInMasterColor(result.truth, k, 0);
    const Rigid3d& color_from_depth = result.streams[0].info.calibration->color_from_depth;
    EXPECT_LT((color[0] - color_from_depth * in_master[0]).norm(), 1e-6);
  }
  EXPECT_TRUE(result.truth.devices[0].master_depth_from_device_depth.translation_mm.isZero(1e-9));
}

TEST(SimulatorTest, DevicesHavePerturbedFactoryCalibrations) {
  const SimulationResult result = Simulate(ShortScenario(0.5));
  const FactoryCalibration& reference = ReferenceFactoryCalibration();
  for (const DeviceStream& stream : result.streams) {
    const FactoryCalibration& c = *stream.info.calibration;
    EXPECT_NE(c.depth.fx, reference.depth.fx);
    EXPECT_NEAR(c.depth.fx / reference.depth.fx, 1.0, 0.02);
    EXPECT_LT(RotationDistanceDeg(c.color_from_depth, reference.color_from_depth), 1.0);
    EXPECT_LT(TranslationDistanceMm(c.color_from_depth, reference.color_from_depth), 3.0);
  }
  EXPECT_NE(result.streams[1].info.calibration->depth.fx, result.streams[2].info.calibration->depth.fx);
  EXPECT_EQ(result.truth.master_color_from_master_depth.translation_mm,
            result.streams[0].info.calibration->color_from_depth.translation_mm);
}

TEST(SimulatorTest, TwoPeopleGetDistinctIdsAndBothAppear) {
  SimulatorOptions options = *PresetByName("two_people");
  options.duration_s = 2.0;
  const SimulationResult result = Simulate(options);
  ASSERT_EQ(result.truth.people.size(), 2u);
  int frames_with_two = 0;
  for (const DeviceStream& stream : result.streams) {
    for (const BodyFrame& frame : stream.frames) {
      if (frame.bodies.size() == 2) {
        ++frames_with_two;
        EXPECT_NE(frame.bodies[0].id, frame.bodies[1].id);
        EXPECT_LT(frame.bodies[0].id, frame.bodies[1].id) << "bodies sorted by id";
      }
    }
  }
  EXPECT_GT(frames_with_two, 60);
  EXPECT_EQ(result.truth.samples[0].joints_in_world_mm.size(), 2u);
}

TEST(SimulatorTest, ReportsProgress) {
  std::vector<double> fractions;
  Simulate(ShortScenario(2.0), [&](double f) { fractions.push_back(f); });
  ASSERT_GE(fractions.size(), 2u);
  EXPECT_DOUBLE_EQ(fractions.front(), 0.0);
  EXPECT_DOUBLE_EQ(fractions.back(), 1.0);
  EXPECT_TRUE(std::is_sorted(fractions.begin(), fractions.end()));
  EXPECT_LE(fractions.size(), 102u);
}

TEST(SimulatorTest, DefaultPresetIsThePapersExperiment) {
  const SimulatorOptions options = DefaultPreset();
  EXPECT_EQ(options.rig.num_devices, 3);
  EXPECT_DOUBLE_EQ(options.duration_s, 60.0);
  ASSERT_EQ(options.phases.size(), 4u);
  const char* names[] = {"normal", "sub1_occluded", "sub2_occluded", "master_strong_light"};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(options.phases[i].name, names[i]);
    EXPECT_DOUBLE_EQ(options.phases[i].start_s, 15.0 * i);
    EXPECT_DOUBLE_EQ(options.phases[i].end_s, 15.0 * (i + 1));
  }
  ASSERT_EQ(options.effects.occluders.size(), 2u);
  EXPECT_EQ(options.effects.occluders[0].device, 1);
  EXPECT_EQ(options.effects.occluders[1].device, 2);
  ASSERT_EQ(options.effects.strong_light.size(), 1u);
  EXPECT_EQ(options.effects.strong_light[0].device, 0);
  EXPECT_NO_THROW(options.Check());
  EXPECT_TRUE(PresetByName("default").ok());
  const StatusOr<SimulatorOptions> unknown = PresetByName("nope");
  EXPECT_EQ(unknown.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(unknown.status().message(), testing::HasSubstr("two_people"));
}

TEST(SimulatorTest, CheckRejectsImpossibleOptions) {
  SimulatorOptions options;
  options.rig.num_devices = 0;
  EXPECT_THROW(Simulate(options), std::invalid_argument);
  options = SimulatorOptions{};
  options.rig.fps = -30.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = SimulatorOptions{};
  options.duration_s = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = SimulatorOptions{};
  options.people.clear();
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = SimulatorOptions{};
  options.effects.occluders.push_back(OccluderOptions{});
  options.effects.occluders.back().device = 5;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = SimulatorOptions{};
  options.people[0].motion.type = MotionType::kBvh;  // no clip
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
