#include "kinmocap/calib/world_frame.h"

#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/sim/observation.h"
#include "kinmocap/sim/simulator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <gtest/gtest.h>
#include <stdexcept>

namespace kinmocap {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
constexpr double kDegToRad = 1.0 / kRadToDeg;
constexpr int kSeeds = 20;

bool IsFoot(JointId j) {
  return j == JointId::kAnkleLeft || j == JointId::kAnkleRight || j == JointId::kFootLeft ||
         j == JointId::kFootRight;
}

// A calibration walk (circle of 1 m radius around the rig centre, 0.8 m/s), `duration_s` long (the
// preset's 30 s for the measurement); `systematic`: the simulator's realistic skeleton-model error model
// (sim/observation.h SystematicTrackerNoise) instead of its default.
SimulatorOptions Walk(std::int64_t seed, bool systematic, double duration_s = 12.0) {
  SimulatorOptions options = CalibrationWalkPreset();
  options.seed = seed;
  options.duration_s = duration_s;
  options.phases = {{"walk", 0.0, duration_s}};
  if (systematic) options.noise = SystematicTrackerNoise();
  return options;
}

Rigid3d TrueMasterColorFromDeviceDepth(const GroundTruth& truth, std::size_t d) {
  return truth.master_color_from_master_depth * truth.devices[0].world_from_device_depth.Inverse() *
         truth.devices[d].world_from_device_depth;
}
Rigid3d TrueWorldFromMasterColor(const GroundTruth& truth) {
  return truth.devices[0].world_from_device_depth * truth.master_color_from_master_depth.Inverse();
}

// Every device's foot joints in the master colour frame through the TRUE extrinsics, with each device's
// true depth offset removed (what DeviceJointMap does with a calibrated rig); the first frame's pelvis.
WorldFrameInput InputFromTake(const SimulationResult& take, bool with_confidences = true) {
  WorldFrameInput input;
  const GroundTruth& truth = take.truth;
  for (std::size_t d = 0; d < take.streams.size(); ++d) {
    const Rigid3d master_color_from_device_depth = TrueMasterColorFromDeviceDepth(truth, d);
    input.device_positions_mm.push_back(master_color_from_device_depth.translation_mm);
    const DeviceJointMap map(master_color_from_device_depth,
                             truth.devices[d].depth_offset_mm + truth.devices[d].depth_scale * 2500.0);
    for (const BodyFrame& frame : take.streams[d].frames) {
      for (const Body& body : frame.bodies) {
        if (d == 0 && !input.pelvis_start_mm &&
            body.joint(JointId::kPelvis).confidence >= Confidence::kMedium)
          input.pelvis_start_mm = map.MasterColorFromDeviceJoint(body.joint(JointId::kPelvis).position_mm);
        for (JointId j : AllJoints()) {
          if (!IsFoot(j)) continue;
          const Joint& joint = body.joint(j);
          FootSample s;
          s.time_s = static_cast<double>(frame.device_timestamp.count()) * 1e-6;
          s.joint = j;
          s.position_mm = map.MasterColorFromDeviceJoint(joint.position_mm);
          if (with_confidences) {
            s.confidence = joint.confidence;
          } else if (joint.confidence == Confidence::kNone) {
            continue;  // an import without confidences reports the joints it tracked, without a level
          }
          s.track = static_cast<int>(d);
          input.feet.push_back(s);
        }
      }
    }
  }
  return input;
}

struct Errors {
  double floor_mm = 0.0;  // |true height of the estimated world origin| (on the estimated floor)
  double floor_signed_mm = 0.0;
  double up_deg = 0.0;       // estimated up vs the true up
  double origin_mm = 0.0;    // horizontal distance of the origin from the true rig centre
  double forward_deg = 0.0;  // estimated forward vs the true direction from the rig centre to the master
};

Errors Measure(const WorldFrameResult& result, const GroundTruth& truth, WorldUpAxis axis = WorldUpAxis::kZ) {
  const Rigid3d true_world_from_master_color = TrueWorldFromMasterColor(truth);
  const Rigid3d true_from_estimated_world =
      true_world_from_master_color * result.world_from_master_color.Inverse();
  Errors e;
  const Eigen::Vector3d origin = true_from_estimated_world * Eigen::Vector3d(Eigen::Vector3d::Zero());
  e.floor_signed_mm = origin.z();
  e.floor_mm = std::abs(origin.z());
  const Eigen::Vector3d up_axis =
      axis == WorldUpAxis::kZ ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d forward_axis =
      axis == WorldUpAxis::kZ ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d up = true_from_estimated_world.rotation * up_axis;
  e.up_deg = std::acos(std::clamp(up.z(), -1.0, 1.0)) * kRadToDeg;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  for (const DeviceGroundTruth& d : truth.devices)
    centre += d.world_from_device_depth.translation_mm.head<2>();
  centre /= static_cast<double>(truth.devices.size());
  e.origin_mm = (origin.head<2>() - centre).norm();
  const Eigen::Vector2d toward_master =
      (truth.devices[0].world_from_device_depth.translation_mm.head<2>() - centre).normalized();
  const Eigen::Vector2d forward = (true_from_estimated_world.rotation * forward_axis).head<2>().normalized();
  e.forward_deg = std::acos(std::clamp(forward.dot(toward_master), -1.0, 1.0)) * kRadToDeg;
  return e;
}

WorldFrameResult Estimate(const WorldFrameInput& input, const WorldFrameOptions& options = {}) {
  StatusOr<WorldFrameResult> result = EstimateWorldFrame(input, options);
  EXPECT_TRUE(result.ok()) << result.status().ToString();
  return result.ok() ? *result : WorldFrameResult{};
}

// The defaults' joint heights on contact are what the simulator's body gives during its walk: per 2 s
// window, the contact percentile of each true ankle / foot height (at rest: ankle 80 mm, foot 40 mm for the
// 1750 mm body).
TEST(WorldFrame, ContactHeightDefaultsMatchTheSimulatedWalk) {
  const SimulationResult take = Simulate(Walk(1, false));
  const WorldFrameOptions defaults;
  std::vector<double> per_joint[2];  // ankle, foot
  const int per_window = static_cast<int>(defaults.contact_window_s * take.truth.fps);
  for (JointId j : defaults.joints) {
    for (std::size_t start = 0; start + per_window <= take.truth.samples.size(); start += per_window) {
      std::vector<double> z;
      for (std::size_t k = start; k < start + per_window; ++k)
        z.push_back(take.truth.samples[k].joints_in_world_mm[0][Index(j)].z());
      std::sort(z.begin(), z.end());
      const bool ankle = j == JointId::kAnkleLeft || j == JointId::kAnkleRight;
      per_joint[ankle ? 0 : 1].push_back(
          z[static_cast<std::size_t>(defaults.contact_percentile / 100.0 * (z.size() - 1))]);
    }
  }
  double mean[2];
  for (int i = 0; i < 2; ++i) {
    mean[i] = 0.0;
    for (double v : per_joint[i]) mean[i] += v;
    mean[i] /= static_cast<double>(per_joint[i].size());
  }
  std::printf(
      "simulated walk, contact percentile per window: ankle %.1f mm, foot %.1f mm\n", mean[0], mean[1]);
  EXPECT_NEAR(defaults.ankle_height_mm, mean[0], 3.0);
  EXPECT_NEAR(defaults.foot_height_mm, mean[1], 3.0);
}

// 20 seeds of 30 s walks. The bounds (floor height 10 mm, up 0.5 degrees) hold for every seed with
// the default error model; with the systematic one each device's skeleton has its own leg length (±2 %,
// plus a ±2 % drift with a 1 s time constant), which moves its feet by up to ~18 mm: there the bounds are
// 20 mm and 1 degree, and the test counts the seeds within the issue's.
void RunSeeds(bool systematic) {
  const double floor_bound_mm = systematic ? 20.0 : 10.0;
  const double up_bound_deg = systematic ? 1.0 : 0.5;
  const double origin_bound_mm = systematic ? 40.0 : 20.0;
  double sum_floor = 0.0, sum_signed_floor = 0.0, worst_floor = 0.0, sum_up = 0.0, worst_up = 0.0;
  int within_floor = 0, within_up = 0;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const SimulationResult take = Simulate(Walk(seed, systematic, 30.0));
    const WorldFrameResult result = Estimate(InputFromTake(take));
    const Errors e = Measure(result, take.truth);
    EXPECT_LE(e.floor_mm, floor_bound_mm) << "seed " << seed;
    EXPECT_LE(e.up_deg, up_bound_deg) << "seed " << seed;
    EXPECT_LE(e.origin_mm, origin_bound_mm) << "seed " << seed;
    EXPECT_LE(e.forward_deg, 1.0) << "seed " << seed;
    EXPECT_EQ(result.up_source, "floor");
    EXPECT_GT(result.inliers, 100);
    within_floor += e.floor_mm <= 10.0 ? 1 : 0;
    within_up += e.up_deg <= 0.5 ? 1 : 0;
    sum_floor += e.floor_mm;
    sum_signed_floor += e.floor_signed_mm;
    sum_up += e.up_deg;
    worst_floor = std::max(worst_floor, e.floor_mm);
    worst_up = std::max(worst_up, e.up_deg);
  }
  std::printf(
      "%s error model, %d seeds: floor height error mean %.1f mm (signed %+.1f), worst %.1f mm, %d within "
      "10 mm; up error mean %.2f deg, worst %.2f deg, %d within 0.5 deg\n",
      systematic ? "systematic" : "default",
      kSeeds,
      sum_floor / kSeeds,
      sum_signed_floor / kSeeds,
      worst_floor,
      within_floor,
      sum_up / kSeeds,
      worst_up,
      within_up);
  if (!systematic) {
    EXPECT_EQ(within_floor, kSeeds);
    EXPECT_EQ(within_up, kSeeds);
  }
}

TEST(WorldFrame, TwentySeedsDefaultErrorModel) { RunSeeds(false); }
TEST(WorldFrame, TwentySeedsSystematicErrorModel) { RunSeeds(true); }

// Gravity, when given, is "up" exactly, even 1 degree off the floor; the floor still gives the height and
// the diagnostic angle.
TEST(WorldFrame, UpFromGravity) {
  const SimulationResult take = Simulate(Walk(3, false));
  WorldFrameInput input = InputFromTake(take);
  const Rigid3d master_color_from_world = TrueWorldFromMasterColor(take.truth).Inverse();
  const Eigen::Vector3d true_up = master_color_from_world.rotation * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d axis = true_up.cross(Eigen::Vector3d::UnitX()).normalized();
  input.gravity_up = 9.81 * (Eigen::AngleAxisd(1.0 * kDegToRad, axis) * true_up);
  const WorldFrameResult result = Estimate(input);
  EXPECT_EQ(result.up_source, "gravity");
  EXPECT_LT(std::acos(std::min(1.0, result.up_in_master_color.dot(input.gravity_up->normalized()))), 1e-9);
  ASSERT_TRUE(result.floor_gravity_angle_deg.has_value());
  EXPECT_NEAR(*result.floor_gravity_angle_deg, 1.0, 0.4);
  const Errors e = Measure(result, take.truth);
  EXPECT_NEAR(e.up_deg, 1.0, 1e-6);
  EXPECT_LE(e.floor_mm, 10.0);
  // up_source kFloor ignores it (but reports the angle).
  WorldFrameOptions floor;
  floor.up_source = UpSource::kFloor;
  const WorldFrameResult from_floor = Estimate(input, floor);
  EXPECT_EQ(from_floor.up_source, "floor");
  EXPECT_LE(Measure(from_floor, take.truth).up_deg, 0.5);
  ASSERT_TRUE(from_floor.floor_gravity_angle_deg.has_value());
  EXPECT_NEAR(*from_floor.floor_gravity_angle_deg, 1.0, 0.4);
}

// Standing on one spot: the contacts do not span the floor. Without gravity that is an error naming the
// cause; with gravity (the IMU alone gives up) the floor height still comes from the feet — within 15 mm
// here: the defaults' contact heights are the walk's, and standing feet are 5 mm higher.
TEST(WorldFrame, StandingStillNeedsGravity) {
  StatusOr<SimulatorOptions> standing = PresetByName("turning");
  ASSERT_TRUE(standing.ok());
  standing->duration_s = 8.0;
  standing->phases = {{"turn", 0.0, 8.0}};
  standing->seed = 4;
  const SimulationResult take = Simulate(*standing);
  WorldFrameInput input = InputFromTake(take);
  const StatusOr<WorldFrameResult> no_gravity = EstimateWorldFrame(input, {});
  ASSERT_FALSE(no_gravity.ok());
  EXPECT_EQ(no_gravity.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(no_gravity.status().message().find("span only"), std::string::npos)
      << no_gravity.status().ToString();
  const Rigid3d master_color_from_world = TrueWorldFromMasterColor(take.truth).Inverse();
  input.gravity_up = master_color_from_world.rotation * Eigen::Vector3d(0.0, 0.0, 9.81);
  const WorldFrameResult result = Estimate(input);
  EXPECT_EQ(result.up_source, "gravity");
  EXPECT_FALSE(result.floor_gravity_angle_deg.has_value());
  EXPECT_FALSE(result.notes.empty());
  const Errors e = Measure(result, take.truth);
  EXPECT_LE(e.floor_mm, 15.0);
  EXPECT_LT(e.up_deg, 1e-6);
}

// A master rolled 12 degrees and pitched down 20 degrees: the up hint (its -Y) is 23 degrees off, the fit
// still finds the floor.
TEST(WorldFrame, TiltedMaster) {
  SimulatorOptions options = Walk(6, false);
  std::vector<Rigid3d> poses = DevicePoses(options.rig);
  const Rigid3d tilt(Eigen::Quaterniond(Eigen::AngleAxisd(12.0 * kDegToRad, Eigen::Vector3d::UnitZ()) *
                                        Eigen::AngleAxisd(-20.0 * kDegToRad, Eigen::Vector3d::UnitX())),
                     Eigen::Vector3d::Zero());
  poses[0] = poses[0] * tilt;
  options.rig.placement = PlacementPreset::kExplicit;
  options.rig.world_from_device_depth = poses;
  const SimulationResult take = Simulate(options);
  const WorldFrameResult result = Estimate(InputFromTake(take));
  const Errors e = Measure(result, take.truth);
  EXPECT_LE(e.floor_mm, 10.0);
  EXPECT_LE(e.up_deg, 0.5);
  EXPECT_LE(e.forward_deg, 1.0);
}

TEST(WorldFrame, FeetNeverSeen) {
  const SimulationResult take = Simulate(Walk(2, false));
  WorldFrameInput input = InputFromTake(take);
  for (FootSample& s : input.feet) s.confidence = Confidence::kLow;  // never observed
  StatusOr<WorldFrameResult> result = EstimateWorldFrame(input, {});
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(result.status().message().find("never seen with confidence MEDIUM"), std::string::npos)
      << result.status().ToString();
  input.feet.clear();
  input.gravity_up = Eigen::Vector3d(0.0, -1.0, 0.0);  // gravity alone does not give the floor height
  result = EstimateWorldFrame(input, {});
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("never seen"), std::string::npos);
  // Lowering the bar to LOW (predicted joints) is the caller's choice.
  input = InputFromTake(take);
  for (FootSample& s : input.feet) s.confidence = Confidence::kLow;
  WorldFrameOptions low;
  low.min_confidence = Confidence::kLow;
  EXPECT_TRUE(EstimateWorldFrame(input, low).ok());
}

// Imports without confidences: every sample is used, with a note; the result stays within the bounds.
TEST(WorldFrame, NoConfidences) {
  const SimulationResult take = Simulate(Walk(7, false));
  const WorldFrameResult result = Estimate(InputFromTake(take, /*with_confidences=*/false));
  ASSERT_FALSE(result.notes.empty());
  EXPECT_NE(result.notes[0].find("no confidences"), std::string::npos);
  const Errors e = Measure(result, take.truth);
  EXPECT_LE(e.floor_mm, 10.0);
  EXPECT_LE(e.up_deg, 0.5);
}

// Y up: +Y is up, +Z forward toward the master, right-handed; the same floor as Z up. Origin below the
// first frames' pelvis.
TEST(WorldFrame, YUpAndPelvisOrigin) {
  const SimulationResult take = Simulate(Walk(8, false));
  const WorldFrameInput input = InputFromTake(take);
  WorldFrameOptions y_up;
  y_up.up_axis = WorldUpAxis::kY;
  const WorldFrameResult y = Estimate(input, y_up);
  const WorldFrameResult z = Estimate(input);
  const Eigen::Matrix3d ry = y.world_from_master_color.RotationMatrix();
  EXPECT_NEAR(ry.determinant(), 1.0, 1e-9);
  EXPECT_LT((ry * y.up_in_master_color - Eigen::Vector3d::UnitY()).norm(), 1e-9);
  const Eigen::Matrix3d rz = z.world_from_master_color.RotationMatrix();
  // Same forward (Y-up +Z == Z-up +X) and same origin.
  EXPECT_LT((ry.row(2) - rz.row(0)).norm(), 1e-9);
  EXPECT_LT((y.world_from_master_color.Inverse().translation_mm -
             z.world_from_master_color.Inverse().translation_mm)
                .norm(),
            1e-6);
  EXPECT_LE(Measure(y, take.truth, WorldUpAxis::kY).up_deg, 0.5);

  WorldFrameOptions pelvis;
  pelvis.origin = WorldOrigin::kPelvis;
  const WorldFrameResult p = Estimate(input, pelvis);
  EXPECT_EQ(p.origin, "pelvis");
  const Eigen::Vector3d origin_in_world =
      TrueWorldFromMasterColor(take.truth) * p.world_from_master_color.Inverse().translation_mm;
  const Eigen::Vector3d pelvis_in_world = TrueWorldFromMasterColor(take.truth) * *input.pelvis_start_mm;
  EXPECT_LT((origin_in_world.head<2>() - pelvis_in_world.head<2>()).norm(), 30.0);
  EXPECT_LE(origin_in_world.z(), 10.0);
}

TEST(WorldFrame, InputErrors) {
  WorldFrameInput input;
  EXPECT_EQ(EstimateWorldFrame(input, {}).status().code(), StatusCode::kInvalidArgument);  // no devices
  input.device_positions_mm = {Eigen::Vector3d::Zero()};
  WorldFrameOptions gravity;
  gravity.up_source = UpSource::kGravity;
  EXPECT_EQ(EstimateWorldFrame(input, gravity).status().code(), StatusCode::kInvalidArgument);
  WorldFrameOptions pelvis;
  pelvis.origin = WorldOrigin::kPelvis;
  EXPECT_EQ(EstimateWorldFrame(input, pelvis).status().code(), StatusCode::kInvalidArgument);
  WorldFrameOptions bad;
  bad.joints = {JointId::kHead};
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = WorldFrameOptions{};
  bad.inlier_threshold_mm = 0.0;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  EXPECT_NO_THROW(WorldFrameOptions{}.Check());
  EXPECT_EQ(WorldUpAxisFromName("y"), WorldUpAxis::kY);
  EXPECT_EQ(WorldUpAxisFromName("z"), WorldUpAxis::kZ);
  EXPECT_FALSE(WorldUpAxisFromName("x").has_value());
}

// Gravity from IMU samples: still windows averaged, moving windows rejected; the reading points up.
TEST(WorldFrame, GravityFromImu) {
  std::vector<ImuReading> samples;
  const Eigen::Vector3d up = Eigen::Vector3d(0.1, 0.05, -0.99).normalized();
  for (int i = 0; i < 1600; ++i) {
    ImuReading r;
    r.time_s = i / 1600.0 * 2.0;  // 2 s at 800 Hz
    r.accel_mps2 =
        9.81 * up + 0.01 * Eigen::Vector3d(std::sin(i * 1.3), std::cos(i * 0.7), std::sin(i * 2.1));
    if (r.time_s >= 1.0 && r.time_s < 1.5) {  // picked up and shaken
      r.gyro_radps = Eigen::Vector3d(0.5, 0.0, 0.0);
      r.accel_mps2 += Eigen::Vector3d(2.0 * std::sin(i * 0.3), 0.0, 0.0);
    }
    samples.push_back(r);
  }
  StatusOr<GravityEstimate> g = EstimateGravityFromImu(samples, {});
  ASSERT_TRUE(g.ok()) << g.status().ToString();
  EXPECT_EQ(g->windows_used, 3);
  EXPECT_EQ(g->windows_rejected, 1);
  EXPECT_NEAR(g->magnitude_mps2, 9.81, 0.01);
  EXPECT_LT((g->up_in_accelerometer - up).norm(), 1e-3);
  for (ImuReading& r : samples) r.gyro_radps = Eigen::Vector3d(0.3, 0.0, 0.0);
  EXPECT_EQ(EstimateGravityFromImu(samples, {}).status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(EstimateGravityFromImu({}, {}).status().code(), StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace kinmocap
