#include "kinmocap/fusion/robust_fusion.h"

#include "kinmocap/fusion/paper_fusion.h"
#include "kinmocap/sim/motion.h"
#include "kinmocap/sim/rig.h"
#include "kinmocap/sim/simulator.h"

#include "fusion/simulated_take.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <gtest/gtest.h>
#include <iostream>
#include <map>
#include <random>
#include <set>

namespace kinmocap {
namespace {

using std::chrono::microseconds;
using Positions = std::array<Eigen::Vector3f, kNumJoints>;

constexpr int kElbow = Index(JointId::kElbowLeft);
constexpr int kPelvis = Index(JointId::kPelvis);

microseconds FrameTime(int k) { return microseconds(1'000'000 + CaptureTimeUs(k, 30.0)); }

// ---------------------------------------------------------------------------------------------
// Hand-made geometry. The "master colour frame" is the simulator's world frame (Z up, mm); a person
// stands at `offset` facing +X; devices look at the person from a given azimuth and distance.

// True joints of a standing 1.75 m person (the simulator's body model), world frame.
Positions StandingPerson(const Eigen::Vector3f& offset = Eigen::Vector3f::Zero()) {
  PersonOptions person;
  person.motion.sway_mm = 0.0;
  const JointPositions joints = PersonMotion(person).JointsAt(0.0);
  Positions p;
  for (int j = 0; j < kNumJoints; ++j) p[j] = joints[j].cast<float>() + offset;
  return p;
}

// A device at `azimuth_deg` (0 = +X, in front of the person), `distance_mm` from the origin, 1.2 m
// high, looking at (0, 0, 1000).
DeviceGeometry DeviceAt(double azimuth_deg, double distance_mm) {
  const double a = azimuth_deg * M_PI / 180.0;
  DeviceGeometry g;
  g.master_color_from_device_depth =
      LookAtPose(Eigen::Vector3d(distance_mm * std::cos(a), distance_mm * std::sin(a), 1200.0),
                 Eigen::Vector3d(0.0, 0.0, 1000.0));
  return g;
}

// The body device `g` reports for joints `truth` (world), all at `confidence`.
Body Observe(const DeviceGeometry& g, const Positions& truth, Confidence confidence, std::uint32_t id = 1) {
  Body in_world;
  in_world.id = id;
  for (int j = 0; j < kNumJoints; ++j) {
    in_world.joints[j].position_mm = truth[j];
    in_world.joints[j].confidence = confidence;
  }
  return TransformBody(g.master_color_from_device_depth.Inverse(), in_world);
}

// Moves joint j of a body in device frame by `shift_in_world`.
void ShiftJoint(const DeviceGeometry& g, int j, const Eigen::Vector3f& shift_in_world, Body& body) {
  body.joints[j].position_mm +=
      (g.master_color_from_device_depth.rotation.inverse() * shift_in_world.cast<double>()).cast<float>();
}

struct Frames {
  std::vector<BodyFrame> storage;
  std::vector<const BodyFrame*> pointers() const {
    std::vector<const BodyFrame*> out;
    for (const BodyFrame& f : storage) out.push_back(&f);
    return out;
  }
};

Frames OneBodyPerDevice(const std::vector<Body>& bodies) {
  Frames frames;
  for (std::size_t d = 0; d < bodies.size(); ++d) {
    BodyFrame& f = frames.storage.emplace_back();
    f.device_index = static_cast<int>(d);
    f.bodies.push_back(bodies[d]);
  }
  return frames;
}

FusedFrame FuseOnce(const std::vector<DeviceGeometry>& devices,
                    const std::vector<Body>& bodies,
                    const RobustFusionOptions& options = {}) {
  RobustFuser fuser(devices, options);
  const Frames frames = OneBodyPerDevice(bodies);
  return fuser.Fuse(frames.pointers(), FrameTime(0));
}

TEST(RobustFusionOptions, CheckRejectsInvalidFields) {
  RobustFusionOptions options;
  EXPECT_NO_THROW(options.Check());
  options.min_confidence = Confidence::kNone;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = RobustFusionOptions();
  options.association_gate_mm = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = RobustFusionOptions();
  options.axial_factor = 0.5;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = RobustFusionOptions();
  options.velocity_smoothing = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  EXPECT_THROW(RobustFuser({}, RobustFusionOptions()), std::invalid_argument);
}

TEST(RobustFuser, RejectsMismatchedFramesAndTimeGoingBackwards) {
  RobustFuser fuser({DeviceAt(0, 2500), DeviceAt(120, 2500)});
  EXPECT_THROW(fuser.Fuse({nullptr}, FrameTime(0)), std::invalid_argument);
  fuser.Fuse({nullptr, nullptr}, FrameTime(5));
  EXPECT_THROW(fuser.Fuse({nullptr, nullptr}, FrameTime(4)), std::invalid_argument);
}

TEST(RobustFuser, NominalThreeDevicesExactDataGiveTheTruthAndOnePerson) {
  const Positions truth = StandingPerson();
  const std::vector<DeviceGeometry> devices = {DeviceAt(0, 2500), DeviceAt(120, 2500), DeviceAt(240, 2500)};
  std::vector<Body> bodies;
  for (const DeviceGeometry& g : devices) bodies.push_back(Observe(g, truth, Confidence::kMedium));
  bodies[2].joints[kElbow].confidence = Confidence::kNone;
  for (int d = 0; d < 3; ++d) bodies[d].joint(JointId::kHandtipLeft).confidence = Confidence::kNone;

  RobustFuser fuser(devices);
  const Frames frames = OneBodyPerDevice(bodies);
  const FusedFrame fused = fuser.Fuse(frames.pointers(), FrameTime(0));
  EXPECT_EQ(fused.timestamp, FrameTime(0));
  EXPECT_EQ(fused.devices_present, 0b111u);
  ASSERT_EQ(fused.bodies.size(), 1u);
  const FusedBody& body = fused.bodies[0];
  EXPECT_EQ(body.person_id, 1u);
  for (int j = 0; j < kNumJoints; ++j) {
    const FusedJoint& joint = body.joints[j];
    if (j == Index(JointId::kHandtipLeft)) {
      EXPECT_EQ(joint.confidence, Confidence::kNone);
      EXPECT_EQ(joint.contributing_devices, 0u);
      continue;
    }
    EXPECT_EQ(joint.confidence, Confidence::kMedium) << j;
    EXPECT_LT((joint.position_mm - truth[j]).norm(), 0.05f) << j;
    EXPECT_EQ(joint.contributing_devices, j == kElbow ? 0b011u : 0b111u) << j;
    EXPECT_EQ(joint.rejected_devices, 0u);
    EXPECT_GT(joint.sigma_mm, 0.0f);
    EXPECT_FALSE(joint.predicted);
  }
  ASSERT_EQ(fuser.last_report().size(), 1u);
  EXPECT_EQ(fuser.last_report()[0].body_index, (std::vector<int>{0, 0, 0}));
  EXPECT_EQ(fuser.last_report()[0].swapped, (std::vector<bool>{false, false, false}));
  // The fused facing is the person's (+X).
  EXPECT_GT(fuser.last_report()[0].facing.x(), 0.95f);
  EXPECT_EQ(fuser.stats().num_people_created, 1);
  EXPECT_EQ(fuser.stats().num_joints_contributed, (std::vector<std::int64_t>{31, 31, 30}));
}

TEST(RobustFuser, MirroredViewFromBehindIsUndone) {
  // Device 1 is behind the person: its tracker reports the mirrored skeleton.
  const Positions truth = StandingPerson();
  const std::vector<DeviceGeometry> devices = {DeviceAt(20, 2500), DeviceAt(180, 2500), DeviceAt(-60, 2500)};
  std::vector<Body> bodies;
  for (const DeviceGeometry& g : devices) bodies.push_back(Observe(g, truth, Confidence::kMedium));
  bodies[1] = MirrorSwapBody(bodies[1]);
  RobustFuser fuser(devices);
  const Frames frames = OneBodyPerDevice(bodies);
  const FusedFrame fused = fuser.Fuse(frames.pointers(), FrameTime(0));
  ASSERT_EQ(fused.bodies.size(), 1u);
  EXPECT_EQ(fuser.last_report()[0].swapped, (std::vector<bool>{false, true, false}));
  for (int j = 0; j < kNumJoints; ++j)
    EXPECT_LT((fused.bodies[0].joints[j].position_mm - truth[j]).norm(), 0.05f);
  EXPECT_EQ(fuser.stats().num_swapped, (std::vector<std::int64_t>{0, 1, 0}));
}

TEST(RobustFuser, BackViewWithAFaceTurnedTowardsItsCameraIsDecidedByTheOtherDevices) {
  // Worse than the simulator: the back device (180 deg) reports the mirrored skeleton AND puts the
  // face joints on its own side of the head, all MEDIUM, as if the person faced it. The two front
  // devices outvote it.
  const Positions truth = StandingPerson();
  const std::vector<DeviceGeometry> devices = {DeviceAt(30, 2500), DeviceAt(180, 2500), DeviceAt(-60, 2500)};
  std::vector<Body> bodies;
  for (const DeviceGeometry& g : devices) bodies.push_back(Observe(g, truth, Confidence::kMedium));
  Positions face_turned = truth;
  const float head_x = truth[Index(JointId::kHead)].x();
  for (JointId j :
       {JointId::kNose, JointId::kEyeLeft, JointId::kEyeRight, JointId::kEarLeft, JointId::kEarRight}) {
    face_turned[Index(j)].x() =
        2.0f * head_x - truth[Index(j)].x();  // reflected through the head's frontal plane
  }
  bodies[1] = MirrorSwapBody(Observe(devices[1], face_turned, Confidence::kMedium));
  RobustFuser fuser(devices);
  const Frames frames = OneBodyPerDevice(bodies);
  const FusedFrame fused = fuser.Fuse(frames.pointers(), FrameTime(0));
  ASSERT_EQ(fused.bodies.size(), 1u);
  EXPECT_EQ(fuser.last_report()[0].swapped, (std::vector<bool>{false, true, false}));
  EXPECT_GT(fuser.last_report()[0].facing.x(), 0.95f);
  const FusedJoint& shoulder = fused.bodies[0].joint(JointId::kShoulderLeft);
  EXPECT_LT((shoulder.position_mm - truth[Index(JointId::kShoulderLeft)]).norm(), 0.05f);
}

TEST(RobustFuser, DuplicateTracksOfOnePersonAreMerged) {
  // Frame 0: device 0 sees only the legs, device 1 only the upper body: no common joint, so two
  // people are started. From frame 1 both see the whole body: the younger track merges into the older.
  const Positions truth = StandingPerson();
  const std::vector<DeviceGeometry> devices = {DeviceAt(30, 2500), DeviceAt(-30, 2500)};
  RobustFuser fuser(devices);
  const std::uint32_t legs = (1u << Index(JointId::kPelvis)) | (1u << Index(JointId::kHipLeft)) |
                             (1u << Index(JointId::kKneeLeft)) | (1u << Index(JointId::kAnkleLeft)) |
                             (1u << Index(JointId::kFootLeft)) | (1u << Index(JointId::kHipRight)) |
                             (1u << Index(JointId::kKneeRight)) | (1u << Index(JointId::kAnkleRight)) |
                             (1u << Index(JointId::kFootRight));
  std::vector<Body> first = {Observe(devices[0], truth, Confidence::kMedium),
                             Observe(devices[1], truth, Confidence::kMedium)};
  for (int j = 0; j < kNumJoints; ++j) {
    first[((legs >> j) & 1u) ? 1 : 0].joints[j].confidence = Confidence::kNone;
  }
  const Frames frames0 = OneBodyPerDevice(first);
  EXPECT_EQ(fuser.Fuse(frames0.pointers(), FrameTime(0)).bodies.size(), 2u);
  for (int k = 1; k < 10; ++k) {
    const Frames frames = OneBodyPerDevice(
        {Observe(devices[0], truth, Confidence::kMedium), Observe(devices[1], truth, Confidence::kMedium)});
    const FusedFrame fused = fuser.Fuse(frames.pointers(), FrameTime(k));
    ASSERT_EQ(fused.bodies.size(), 1u) << k;
    EXPECT_EQ(fused.bodies[0].person_id, 1u);
    EXPECT_EQ(fused.bodies[0].joints[kPelvis].contributing_devices, 0b11u);
  }
  EXPECT_EQ(fuser.stats().num_duplicate_merges, 1);
  EXPECT_EQ(fuser.stats().num_people_created, 2);
}

// Two front devices at equal distance disagree on the elbow by +-d along Z (lateral for both);
// returns the fused elbow's Z offset from the truth. A symmetric rig gives 0.
double FusedElbowOffset(const DeviceGeometry& a,
                        Confidence confidence_a,
                        const DeviceGeometry& b,
                        Confidence confidence_b,
                        const RobustFusionOptions& options = {}) {
  const Positions truth = StandingPerson();
  Body body_a = Observe(a, truth, Confidence::kMedium);
  Body body_b = Observe(b, truth, Confidence::kMedium);
  body_a.joints[kElbow].confidence = confidence_a;
  body_b.joints[kElbow].confidence = confidence_b;
  ShiftJoint(a, kElbow, Eigen::Vector3f(0, 0, 25), body_a);
  ShiftJoint(b, kElbow, Eigen::Vector3f(0, 0, -25), body_b);
  const FusedFrame fused = FuseOnce({a, b}, {body_a, body_b}, options);
  EXPECT_EQ(fused.bodies.size(), 1u);
  if (fused.bodies.empty()) return 0.0;
  const FusedJoint& elbow = fused.bodies[0].joints[kElbow];
  EXPECT_EQ(elbow.contributing_devices, 0b11u);  // a disagreement of 50 mm is no outlier
  EXPECT_EQ(elbow.rejected_devices, 0u);
  return elbow.position_mm.z() - truth[kElbow].z();
}

TEST(RobustFuser, WeightsMoveTheJointTowardsTheBetterDevice) {
  // Symmetric: the midpoint.
  EXPECT_NEAR(
      FusedElbowOffset(DeviceAt(30, 2500), Confidence::kMedium, DeviceAt(-30, 2500), Confidence::kMedium),
      0.0,
      1.0);
  // Device b far away (4.5 m vs 2 m): towards a (+25).
  EXPECT_GT(
      FusedElbowOffset(DeviceAt(30, 2000), Confidence::kMedium, DeviceAt(-30, 4500), Confidence::kMedium),
      8.0);
  // Device b's elbow LOW (predicted): towards a.
  EXPECT_GT(FusedElbowOffset(DeviceAt(30, 2500), Confidence::kMedium, DeviceAt(-30, 2500), Confidence::kLow),
            15.0);
  // Device b sees the person side-on (grazing view of the body): towards a, more so with a larger
  // view_angle_factor.
  const double side_default =
      FusedElbowOffset(DeviceAt(10, 2500), Confidence::kMedium, DeviceAt(-90, 2500), Confidence::kMedium);
  RobustFusionOptions strong_view;
  strong_view.view_angle_factor = 1.0;
  const double side_strong = FusedElbowOffset(
      DeviceAt(10, 2500), Confidence::kMedium, DeviceAt(-90, 2500), Confidence::kMedium, strong_view);
  EXPECT_GT(side_default, 1.5);
  EXPECT_GT(side_strong, side_default + 3.0);
  // Device b beyond the NFOV unbinned range (3.86 m): towards a, more than distance alone explains.
  DeviceGeometry wide = DeviceAt(-30, 4500);
  wide.depth_mode = DepthMode::kNfov2x2Binned;  // range up to 5.46 m: in range
  const double in_range =
      FusedElbowOffset(DeviceAt(30, 2000), Confidence::kMedium, wide, Confidence::kMedium);
  const double out_of_range =
      FusedElbowOffset(DeviceAt(30, 2000), Confidence::kMedium, DeviceAt(-30, 4500), Confidence::kMedium);
  EXPECT_GT(out_of_range, in_range + 3.0);
}

TEST(RobustFuser, DepthErrorAlongTheRayWeighsLess) {
  // a looks along +X towards the person, b along +Y. a's elbow is off by 40 mm along a's ray (X):
  // b sees X laterally, so the fused X error stays well below the 20 mm of an isotropic mean.
  const DeviceGeometry a = DeviceAt(0, 2500);
  const DeviceGeometry b = DeviceAt(90, 2500);
  const Positions truth = StandingPerson();
  Body body_a = Observe(a, truth, Confidence::kMedium);
  const Body body_b = Observe(b, truth, Confidence::kMedium);
  ShiftJoint(a, kElbow, Eigen::Vector3f(40, 0, 0), body_a);
  RobustFusionOptions options;
  options.view_angle_factor = 0.0;  // b sees the person side-on: isolate the anisotropy
  const FusedFrame fused = FuseOnce({a, b}, {body_a, body_b}, options);
  ASSERT_EQ(fused.bodies.size(), 1u);
  const double error_x = fused.bodies[0].joints[kElbow].position_mm.x() - truth[kElbow].x();
  EXPECT_GT(error_x, 0.0);
  EXPECT_LT(error_x, 0.7 * 20.0);
}

TEST(RobustFuser, OutlierJointIsRejectedAndFlagged) {
  const Positions truth = StandingPerson();
  const std::vector<DeviceGeometry> devices = {DeviceAt(0, 2500), DeviceAt(120, 2500), DeviceAt(240, 2500)};
  std::vector<Body> bodies;
  for (const DeviceGeometry& g : devices) bodies.push_back(Observe(g, truth, Confidence::kMedium));
  ShiftJoint(devices[2], kElbow, Eigen::Vector3f(0, 300, 0), bodies[2]);
  RobustFuser fuser(devices);
  const Frames frames = OneBodyPerDevice(bodies);
  const FusedFrame fused = fuser.Fuse(frames.pointers(), FrameTime(0));
  ASSERT_EQ(fused.bodies.size(), 1u);
  const FusedJoint& elbow = fused.bodies[0].joints[kElbow];
  EXPECT_EQ(elbow.rejected_devices, 0b100u);
  EXPECT_EQ(elbow.contributing_devices, 0b011u);
  EXPECT_LT((elbow.position_mm - truth[kElbow]).norm(), 0.05f);
  EXPECT_EQ(fuser.stats().num_joints_rejected, (std::vector<std::int64_t>{0, 0, 1}));
  // Every other joint untouched.
  EXPECT_EQ(fused.bodies[0].joints[kPelvis].rejected_devices, 0u);
}

TEST(RobustFuser, SigmaDropsWhenMoreDevicesAgree) {
  const Positions truth = StandingPerson();
  const std::vector<DeviceGeometry> all = {DeviceAt(0, 2500), DeviceAt(120, 2500), DeviceAt(240, 2500)};
  std::vector<float> sigma;
  for (int n = 1; n <= 3; ++n) {
    std::vector<DeviceGeometry> devices(all.begin(), all.begin() + n);
    std::vector<Body> bodies;
    for (const DeviceGeometry& g : devices) bodies.push_back(Observe(g, truth, Confidence::kMedium));
    const FusedFrame fused = FuseOnce(devices, bodies);
    ASSERT_EQ(fused.bodies.size(), 1u);
    sigma.push_back(fused.bodies[0].joints[kPelvis].sigma_mm);
  }
  EXPECT_GT(sigma[0], sigma[1] * 1.2f);
  EXPECT_GT(sigma[1], sigma[2] * 1.1f);
  // One MEDIUM joint at 2.5 m: the lateral sigma alone is 20 mm, the axial larger.
  EXPECT_GT(sigma[0], 20.0f);
  EXPECT_LT(sigma[0], 60.0f);
}

TEST(RobustFuser, IsInvariantToDeviceOrder) {
  const Positions truth = StandingPerson();
  std::vector<DeviceGeometry> devices = {DeviceAt(0, 2200), DeviceAt(120, 3000), DeviceAt(240, 2500)};
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 15.0f);
  std::vector<Body> bodies;
  for (const DeviceGeometry& g : devices) {
    bodies.push_back(Observe(g, truth, Confidence::kMedium));
    for (Joint& joint : bodies.back().joints)
      joint.position_mm += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
  }
  bodies[1].joints[kElbow].confidence = Confidence::kLow;
  const FusedFrame forward = FuseOnce(devices, bodies);
  std::reverse(devices.begin(), devices.end());
  std::reverse(bodies.begin(), bodies.end());
  const FusedFrame backward = FuseOnce(devices, bodies);
  ASSERT_EQ(forward.bodies.size(), 1u);
  ASSERT_EQ(backward.bodies.size(), 1u);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_LT((forward.bodies[0].joints[j].position_mm - backward.bodies[0].joints[j].position_mm).norm(),
              1e-2f);
    EXPECT_NEAR(forward.bodies[0].joints[j].sigma_mm, backward.bodies[0].joints[j].sigma_mm, 1e-3f);
  }
}

// ---------------------------------------------------------------------------------------------
// Association over time with hand-made people.

TEST(RobustFuser, TwoPeopleCrossingKeepTheirIdsAndAreNeverMerged) {
  // Person 0 walks along +Y at x = +200, person 1 along -Y at x = -200 (400 mm apart when they
  // cross), 0.8 m/s, both facing +X; 3 devices; every device reports both, in a random order, with
  // noise; device 1's tracker ids of the two people exchange after the crossing.
  const std::vector<DeviceGeometry> devices = {DeviceAt(0, 2500), DeviceAt(120, 2500), DeviceAt(240, 2500)};
  std::mt19937 rng(11);
  std::normal_distribution<float> noise(0.0f, 15.0f);
  RobustFuser fuser(devices);
  std::map<int, std::uint32_t> id_of_person;
  const int num_frames = 90;
  for (int k = 0; k < num_frames; ++k) {
    const float y = -1200.0f + 2400.0f * static_cast<float>(k) / (num_frames - 1);
    const std::array<Positions, 2> people = {StandingPerson(Eigen::Vector3f(200, y, 0)),
                                             StandingPerson(Eigen::Vector3f(-200, -y, 0))};
    Frames frames;
    std::vector<std::vector<int>> person_of_body(devices.size());
    for (int d = 0; d < 3; ++d) {
      BodyFrame& f = frames.storage.emplace_back();
      f.device_index = d;
      const bool reverse = std::uniform_int_distribution<int>(0, 1)(rng) == 1;
      for (int i = 0; i < 2; ++i) {
        const int p = reverse ? 1 - i : i;
        std::uint32_t id = static_cast<std::uint32_t>(p + 1);
        if (d == 1 && k >= num_frames / 2) id = static_cast<std::uint32_t>(2 - p);
        Body body = Observe(devices[d], people[p], Confidence::kMedium, id);
        for (Joint& joint : body.joints)
          joint.position_mm += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
        f.bodies.push_back(body);
        person_of_body[d].push_back(p);
      }
    }
    const FusedFrame fused = fuser.Fuse(frames.pointers(), FrameTime(k));
    ASSERT_EQ(fused.bodies.size(), 2u) << "frame " << k;
    std::set<int> people_seen;
    for (const RobustFusionBodyReport& report : fuser.last_report()) {
      std::set<int> persons;
      for (int d = 0; d < 3; ++d) {
        ASSERT_GE(report.body_index[d], 0) << "frame " << k;
        persons.insert(person_of_body[d][report.body_index[d]]);
      }
      ASSERT_EQ(persons.size(), 1u) << "two people merged in frame " << k;
      const int p = *persons.begin();
      EXPECT_TRUE(people_seen.insert(p).second) << "person duplicated in frame " << k;
      if (!id_of_person.count(p)) id_of_person[p] = report.person_id;
      EXPECT_EQ(id_of_person[p], report.person_id) << "identity switch in frame " << k;
    }
  }
  EXPECT_EQ(fuser.stats().num_people_created, 2);
  EXPECT_EQ(fuser.stats().num_duplicate_merges, 0);
  EXPECT_NE(id_of_person[0], id_of_person[1]);
}

TEST(RobustFuser, SurvivesTrackerIdChangesAndShortLossesButNotLongOnes) {
  const Positions truth = StandingPerson();
  const std::vector<DeviceGeometry> devices = {DeviceAt(0, 2500), DeviceAt(120, 2500), DeviceAt(240, 2500)};
  RobustFuser fuser(devices);
  auto fuse = [&](int k, bool visible, std::uint32_t device1_id) {
    Frames frames;
    for (int d = 0; d < 3; ++d) {
      BodyFrame& f = frames.storage.emplace_back();
      f.device_index = d;
      if (visible)
        f.bodies.push_back(Observe(devices[d], truth, Confidence::kMedium, d == 1 ? device1_id : 1));
    }
    return fuser.Fuse(frames.pointers(), FrameTime(k));
  };
  int k = 0;
  for (; k < 30; ++k) ASSERT_EQ(fuse(k, true, 1).bodies.at(0).person_id, 1u);
  for (; k < 60; ++k) ASSERT_EQ(fuse(k, true, 7).bodies.at(0).person_id, 1u);  // device 1's id changed
  EXPECT_EQ(fuser.stats().num_id_hint_changes, 1);
  for (; k < 75; ++k) EXPECT_TRUE(fuse(k, false, 7).bodies.empty());  // 0.5 s lost everywhere
  for (; k < 90; ++k) ASSERT_EQ(fuse(k, true, 8).bodies.at(0).person_id, 1u);
  EXPECT_EQ(fuser.stats().num_people_created, 1);
  for (; k < 140; ++k) EXPECT_TRUE(fuse(k, false, 8).bodies.empty());  // 1.67 s: dropped
  EXPECT_EQ(fuser.stats().num_people_dropped, 1);
  ASSERT_EQ(fuse(k, true, 9).bodies.at(0).person_id, 2u);  // a new id, never a reused one
  EXPECT_EQ(fuser.stats().num_people_created, 2);
}

TEST(RobustFuser, OnePersonSeenByThreeDevicesStartingAtDifferentTimesIsOnePerson) {
  const Positions truth = StandingPerson();
  const std::vector<DeviceGeometry> devices = {DeviceAt(0, 2500), DeviceAt(120, 2500), DeviceAt(240, 2500)};
  RobustFuser fuser(devices);
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 20.0f);
  for (int k = 0; k < 30; ++k) {
    Frames frames;
    for (int d = 0; d < 3; ++d) {
      BodyFrame& f = frames.storage.emplace_back();
      f.device_index = d;
      if (k < 5 * d) continue;  // device d starts seeing the person at frame 5 d
      Body body = Observe(devices[d], truth, Confidence::kMedium, 1);
      for (Joint& joint : body.joints)
        joint.position_mm += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
      f.bodies.push_back(body);
    }
    const FusedFrame fused = fuser.Fuse(frames.pointers(), FrameTime(k));
    ASSERT_EQ(fused.bodies.size(), 1u) << k;
    EXPECT_EQ(fused.bodies[0].person_id, 1u);
  }
  EXPECT_EQ(fuser.stats().num_people_created, 1);
}

// ---------------------------------------------------------------------------------------------
// Simulated takes against ground truth.

using testing::SimulatedTake;
using testing::SimulateTake;

Positions TruthInMasterColor(const GroundTruth& truth, std::size_t k, int person) {
  const JointPositions joints = TrueJointsInMasterColor(truth, k, person);
  Positions p;
  for (int j = 0; j < kNumJoints; ++j) p[j] = joints[j].cast<float>();
  return p;
}

// Mean error over the joints >= LOW; nullopt when none.
std::optional<double> MeanError(const FusedBody& body, const Positions& truth) {
  double sum = 0.0;
  int n = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    if (body.joints[j].confidence < Confidence::kLow) continue;
    sum += (body.joints[j].position_mm - truth[j]).norm();
    ++n;
  }
  if (n == 0) return std::nullopt;
  return sum / n;
}

// The fused lateral joints are nearer the truth than the mirrored truth.
bool LabellingIsTrue(const FusedBody& body, const Positions& truth) {
  double straight = 0.0;
  double mirrored = 0.0;
  for (int j = 0; j < kNumJoints; ++j) {
    const JointId id = JointFromIndex(j);
    if (IsCentreLine(id) || body.joints[j].confidence < Confidence::kLow) continue;
    straight += (body.joints[j].position_mm - truth[j]).norm();
    mirrored += (body.joints[j].position_mm - truth[Index(JointMirror(id))]).norm();
  }
  return straight < mirrored;
}

struct TakeFigures {
  double robust_mpjpe_mm = 0.0;
  double paper_mpjpe_mm = 0.0;
  double labelling_true = 0.0;  // fraction of output frames
  std::vector<double>
      swap_decision_true;  // per device: fraction of its bodies whose swap decision matches the truth
  std::vector<std::int64_t> swaps_true;  // per device: truth swapped bodies
  int frames_with_output = 0;
  int frames = 0;
};

// Single-person take: robust vs paper, labelling and per-device swap decisions against the labels.
TakeFigures EvaluateSinglePerson(const SimulatedTake& take) {
  const GroundTruth& truth = take.result.truth;
  const int num_devices = static_cast<int>(take.devices.size());
  RobustFuser fuser(take.devices);
  TakeFigures figures;
  figures.swap_decision_true.assign(num_devices, 0.0);
  figures.swaps_true.assign(num_devices, 0);
  std::vector<int> decisions(num_devices, 0);
  double robust_sum = 0.0;
  double paper_sum = 0.0;
  int robust_n = 0;
  int paper_n = 0;
  int labelling_ok = 0;
  for (std::size_t k = 0; k < take.frames.size(); ++k) {
    const microseconds t = truth.samples[k].master_timestamp;
    const Positions joints = TruthInMasterColor(truth, k, 0);
    ++figures.frames;
    const FusedFrame robust = fuser.Fuse(take.frames[k], t);
    const FusedFrame paper =
        FusePaper(take.frames[k], take.master_color_from_device_depth, t, FusionOptions());
    if (!paper.bodies.empty()) {
      if (auto e = MeanError(paper.bodies[0], joints)) {
        paper_sum += *e;
        ++paper_n;
      }
    }
    if (robust.bodies.empty()) continue;
    EXPECT_EQ(robust.bodies.size(), 1u) << "duplicated person at sample " << k;
    ++figures.frames_with_output;
    if (auto e = MeanError(robust.bodies[0], joints)) {
      robust_sum += *e;
      ++robust_n;
    }
    labelling_ok += LabellingIsTrue(robust.bodies[0], joints) ? 1 : 0;
    const RobustFusionBodyReport& report = fuser.last_report()[0];
    for (int d = 0; d < num_devices; ++d) {
      if (report.body_index[d] < 0) continue;
      const PersonFrameLabel& label = truth.samples[k].devices[d].people[0];
      ++decisions[d];
      figures.swap_decision_true[d] += report.swapped[d] == label.swapped ? 1.0 : 0.0;
      figures.swaps_true[d] += label.swapped ? 1 : 0;
    }
  }
  for (int d = 0; d < num_devices; ++d) {
    if (decisions[d] > 0) figures.swap_decision_true[d] /= decisions[d];
  }
  figures.robust_mpjpe_mm = robust_n > 0 ? robust_sum / robust_n : 1e9;
  figures.paper_mpjpe_mm = paper_n > 0 ? paper_sum / paper_n : 1e9;
  figures.labelling_true =
      figures.frames_with_output > 0 ? static_cast<double>(labelling_ok) / figures.frames_with_output : 0.0;
  return figures;
}

void Print(const std::string& name, const TakeFigures& f) {
  std::cout << name << ": robust MPJPE " << f.robust_mpjpe_mm << " mm, paper " << f.paper_mpjpe_mm
            << " mm, labelling true " << 100.0 * f.labelling_true << " % of " << f.frames_with_output << "/"
            << f.frames << " frames; swap decisions true per device:";
  for (std::size_t d = 0; d < f.swap_decision_true.size(); ++d) {
    std::cout << " " << 100.0 * f.swap_decision_true[d] << " % (" << f.swaps_true[d] << " swapped)";
  }
  std::cout << "\n";
}

TEST(RobustFuserSimulated, TurningPersonIsUnswappedAndBeatsThePaperRule) {
  SimulatorOptions options = *PresetByName("turning");
  options.duration_s = 20.0;  // 600 sets: 10 turns of 60 degrees... 600 degrees in all
  options.phases = {{"normal", 0.0, 20.0}};
  options.seed = 3;
  const TakeFigures f = EvaluateSinglePerson(SimulateTake(options));
  Print("turning", f);
  EXPECT_EQ(f.frames_with_output, f.frames);
  EXPECT_GT(f.labelling_true, 0.99);
  for (std::size_t d = 0; d < f.swap_decision_true.size(); ++d) {
    EXPECT_GT(f.swaps_true[d], 50) << "the take should swap every device at times";
    EXPECT_GT(f.swap_decision_true[d], 0.99) << "device " << d;
  }
  EXPECT_LT(f.robust_mpjpe_mm, 0.5 * f.paper_mpjpe_mm);
}

TEST(RobustFuserSimulated, DeviceThatSeesOnlyTheBackIsUnswappedAllTheTake) {
  // 4 devices on a ring; the person faces device 0 and raises the arms; device 2 sees only the back.
  SimulatorOptions options = *PresetByName("arm_raises");
  options.rig.num_devices = 4;
  options.duration_s = 15.0;
  options.phases = {{"normal", 0.0, 15.0}};
  options.seed = 5;
  const SimulatedTake take = SimulateTake(options);
  const TakeFigures f = EvaluateSinglePerson(take);
  Print("back_only", f);
  ASSERT_EQ(f.swap_decision_true.size(), 4u);
  EXPECT_GT(f.swaps_true[2], 400) << "device 2 should see (nearly) only the back";
  EXPECT_EQ(f.swaps_true[0], 0);
  EXPECT_GT(f.swap_decision_true[2], 0.99);
  for (int d = 0; d < 4; ++d) EXPECT_GT(f.swap_decision_true[d], 0.99) << "device " << d;
  EXPECT_GT(f.labelling_true, 0.99);
  EXPECT_LT(f.robust_mpjpe_mm, f.paper_mpjpe_mm);
}

TEST(RobustFuserSimulated, NoWorseThanThePaperRuleOnTheDefaultPreset) {
  SimulatorOptions options = DefaultPreset();
  options.seed = 1;
  const TakeFigures f = EvaluateSinglePerson(SimulateTake(options));
  Print("default", f);
  EXPECT_EQ(f.frames_with_output, f.frames);
  EXPECT_GT(f.labelling_true, 0.99);
  EXPECT_LE(f.robust_mpjpe_mm, f.paper_mpjpe_mm);
}

// Two people through the multi-person checks: never merged, duplicated or switched.
void ExpectTwoPeopleTracked(const std::string& name, const SimulatorOptions& options) {
  SCOPED_TRACE(name);
  const SimulatedTake take = SimulateTake(options);
  const GroundTruth& truth = take.result.truth;
  RobustFuser fuser(take.devices);
  std::map<int, std::uint32_t> id_of_person;
  int id_switches = 0;
  int merged = 0;
  int duplicated = 0;
  int frames_both_seen = 0;
  double error_sum = 0.0;
  int error_n = 0;
  for (std::size_t k = 0; k < take.frames.size(); ++k) {
    const FusedFrame fused = fuser.Fuse(take.frames[k], truth.samples[k].master_timestamp);
    std::set<int> people_seen;
    for (std::size_t b = 0; b < fused.bodies.size(); ++b) {
      const RobustFusionBodyReport& report = fuser.last_report()[b];
      std::set<int> persons;
      for (int d = 0; d < static_cast<int>(take.devices.size()); ++d) {
        if (report.body_index[d] < 0) continue;
        const std::uint32_t id = take.frames[k][d]->bodies[report.body_index[d]].id;
        const std::vector<PersonFrameLabel>& labels = truth.samples[k].devices[d].people;
        for (int p = 0; p < static_cast<int>(labels.size()); ++p) {
          if (labels[p].tracked && labels[p].body_id == id) persons.insert(p);
        }
      }
      if (persons.size() > 1) {
        ++merged;
        continue;
      }
      if (persons.empty()) continue;
      const int p = *persons.begin();
      if (!people_seen.insert(p).second) ++duplicated;
      if (id_of_person.count(p) && id_of_person[p] != report.person_id) ++id_switches;
      id_of_person[p] = report.person_id;
      if (auto e = MeanError(fused.bodies[b], TruthInMasterColor(truth, k, p))) {
        error_sum += *e;
        ++error_n;
      }
    }
    frames_both_seen += people_seen.size() == 2 ? 1 : 0;
  }
  double closest_mm = 1e9;  // nearest approach of the two pelvises
  for (std::size_t k = 0; k < truth.samples.size(); ++k) {
    closest_mm = std::min(
        closest_mm,
        static_cast<double>(
            (TruthInMasterColor(truth, k, 0)[kPelvis] - TruthInMasterColor(truth, k, 1)[kPelvis]).norm()));
  }
  std::cout << name << ": closest approach " << closest_mm << " mm, " << frames_both_seen << "/"
            << take.frames.size() << " frames with both, MPJPE " << error_sum / std::max(1, error_n)
            << " mm, " << fuser.stats().num_people_created << " ids, " << fuser.stats().num_duplicate_merges
            << " merges\n";
  EXPECT_EQ(merged, 0);
  EXPECT_EQ(duplicated, 0);
  EXPECT_EQ(id_switches, 0);
  EXPECT_GT(frames_both_seen, static_cast<int>(take.frames.size()) * 9 / 10);
  EXPECT_EQ(fuser.stats().num_people_created, 2);
  EXPECT_LT(error_sum / std::max(1, error_n), 60.0);
}

TEST(RobustFuserSimulated, TwoPeoplePresetIsNeverMergedDuplicatedOrSwitched) {
  SimulatorOptions options = *PresetByName("two_people");
  options.duration_s = 20.0;
  options.phases = {{"normal", 0.0, 20.0}};
  options.seed = 2;
  ExpectTwoPeopleTracked("two_people", options);
}

TEST(RobustFuserSimulated, TwoPeopleWalkingPastEachOtherAreNeverMergedDuplicatedOrSwitched) {
  // Concentric circles of 0.7 m and 1.0 m walked in opposite directions: the two pass each other
  // 0.3 m apart (pelvis to pelvis) every few seconds, occluding each other.
  SimulatorOptions options = *PresetByName("walk_circle");
  options.duration_s = 20.0;
  options.phases = {{"normal", 0.0, 20.0}};
  options.seed = 6;
  options.people[0].motion.walk_radius_mm = 1000.0;
  PersonOptions second = options.people[0];
  second.height_mm = 1650.0;
  second.motion.walk_radius_mm = 700.0;
  second.motion.walk_counter_clockwise = false;
  second.motion.heading_deg = 180.0;
  options.people.push_back(second);
  ExpectTwoPeopleTracked("crossing", options);
}

}  // namespace
}  // namespace kinmocap
