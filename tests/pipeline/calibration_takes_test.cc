#include "kinmocap/pipeline/calibration_takes.h"

#include "kinmocap/sim/simulator.h"

#include "calib/rig_takes.h"

#include <algorithm>
#include <cstdio>
#include <gtest/gtest.h>
#include <memory>
#include <random>

namespace kinmocap {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

SessionSources SourcesOf(const std::vector<DeviceStream>& streams) {
  SessionSources sources;
  for (const DeviceStream& stream : streams)
    sources.sources.push_back(std::make_unique<DeviceStreamSource>(stream));
  return sources;
}

// Worst translation (mm) and rotation (degrees) error of the rig's subordinates against the truth.
std::pair<double, double> WorstError(const RigCalibration& rig, const GroundTruth& truth) {
  double mm = 0.0, deg = 0.0;
  for (std::size_t d = 1; d < rig.devices.size(); ++d) {
    mm = std::max(mm,
                  TranslationDistanceMm(rig.devices[d].master_depth_from_device_depth,
                                        truth.devices[d].master_depth_from_device_depth));
    deg = std::max(deg,
                   RotationDistanceDeg(rig.devices[d].master_depth_from_device_depth,
                                       truth.devices[d].master_depth_from_device_depth));
  }
  return {mm, deg};
}

StatusOr<CalibrateTakesResult> Calibrate(const std::vector<const SimulationResult*>& results) {
  std::vector<CalibrationTake> takes;
  for (std::size_t k = 0; k < results.size(); ++k) {
    takes.push_back({"take" + std::to_string(k), SourcesOf(results[k]->streams)});
  }
  return CalibrateTakes(takes, CalibrateSessionOptions());
}

TEST(CalibrationTakes, TwoTakesMakeOneRigCloserToTheTruth) {
  const SimulationResult a = Simulate(testing::RigTake(7, 0));
  const SimulationResult b = Simulate(testing::RigTake(7, 1));
  StatusOr<CalibrateTakesResult> single_a = Calibrate({&a});
  StatusOr<CalibrateTakesResult> single_b = Calibrate({&b});
  StatusOr<CalibrateTakesResult> both = Calibrate({&a, &b});
  ASSERT_TRUE(single_a.ok()) << single_a.status().ToString();
  ASSERT_TRUE(single_b.ok()) << single_b.status().ToString();
  ASSERT_TRUE(both.ok()) << both.status().ToString();

  ASSERT_EQ(both->takes.size(), 2u);
  EXPECT_EQ(both->takes[0].name, "take0");
  EXPECT_EQ(both->takes[0].sets, single_a->calibration.sync.result.sets.size());
  EXPECT_EQ(both->takes[0].sets_used, both->takes[0].sets);
  EXPECT_EQ(both->takes[1].sets, single_b->calibration.sync.result.sets.size());
  EXPECT_TRUE(both->note.empty());
  EXPECT_EQ(both->calibration.sync.result.sets.size(), both->takes[0].sets + both->takes[1].sets);
  ASSERT_EQ(both->calibration.rig.devices.size(), 3u);
  // The combined fit used the frames of both takes.
  for (std::size_t d = 1; d < 3; ++d) {
    EXPECT_GT(both->calibration.rig.devices[d].frames_used, single_a->calibration.rig.devices[d].frames_used);
    EXPECT_GT(both->calibration.rig.devices[d].frames_used, single_b->calibration.rig.devices[d].frames_used);
  }
  const auto [mm_a, deg_a] = WorstError(single_a->calibration.rig, a.truth);
  const auto [mm_b, deg_b] = WorstError(single_b->calibration.rig, b.truth);
  const auto [mm_both, deg_both] = WorstError(both->calibration.rig, a.truth);
  std::printf("worst error: take A %.2f mm %.3f deg, take B %.2f mm %.3f deg, both %.2f mm %.3f deg\n",
              mm_a,
              deg_a,
              mm_b,
              deg_b,
              mm_both,
              deg_both);
  EXPECT_LT(mm_both, std::max(mm_a, mm_b));
  EXPECT_LT(deg_both, std::max(deg_a, deg_b) + 0.02);

  // The combined rig checked against a third take of the same rig: it agrees.
  const SimulationResult c = Simulate(testing::RigTake(7, 2));
  StatusOr<CalibrationCheckResult> check =
      CheckCalibrationSources(SourcesOf(c.streams), both->calibration.rig, SessionSyncOptions(), {});
  ASSERT_TRUE(check.ok()) << check.status().ToString();
  EXPECT_FALSE(check->any_moved) << check->Report();
}

TEST(CalibrationTakes, MismatchedTakesAreRefusedNamingTheTake) {
  const SimulationResult a = Simulate(testing::RigTake(7, 0, std::nullopt, 2.0));
  // A take without device 2.
  {
    std::vector<CalibrationTake> takes;
    takes.push_back({"monday", SourcesOf(a.streams)});
    takes.push_back({"tuesday", SourcesOf({a.streams[0], a.streams[1]})});
    const StatusOr<CalibrateTakesResult> result = CalibrateTakes(takes, CalibrateSessionOptions());
    ASSERT_FALSE(result.ok());
    EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(result.status().message().find("take 'tuesday'"), std::string::npos)
        << result.status().message();
    EXPECT_NE(result.status().message().find("SIM000000002"), std::string::npos) << result.status().message();
  }
  // A take with a device the first one lacks.
  {
    std::vector<DeviceStream> streams = a.streams;
    streams[2].info.serial = "STRANGER";
    std::vector<CalibrationTake> takes;
    takes.push_back({"monday", SourcesOf(a.streams)});
    takes.push_back({"tuesday", SourcesOf(streams)});
    const StatusOr<CalibrateTakesResult> result = CalibrateTakes(takes, CalibrateSessionOptions());
    ASSERT_FALSE(result.ok());
    EXPECT_NE(result.status().message().find("take 'tuesday': device 'STRANGER'"), std::string::npos)
        << result.status().message();
  }
  // A take with another master.
  {
    std::vector<DeviceStream> streams = {a.streams[1], a.streams[0], a.streams[2]};
    std::swap(streams[0].info.role, streams[1].info.role);
    std::vector<CalibrationTake> takes;
    takes.push_back({"monday", SourcesOf(a.streams)});
    takes.push_back({"tuesday", SourcesOf(streams)});
    const StatusOr<CalibrateTakesResult> result = CalibrateTakes(takes, CalibrateSessionOptions());
    ASSERT_FALSE(result.ok());
    EXPECT_NE(result.status().message().find("take 'tuesday': the master is 'SIM000000001'"),
              std::string::npos)
        << result.status().message();
  }
  EXPECT_FALSE(CalibrateTakes({}, CalibrateSessionOptions()).ok());
}

// The goals over 20 seeds (issue 13 item 3), printed; minutes, so not run by default:
//   build/tests/pipeline_calibration_takes_test --gtest_also_run_disabled_tests --gtest_filter='*Measure*'
// Per seed s: the rig from take 0 (10 s walk); take 1 of the same rig checked (false alarms); take 2 with a
// subordinate translated 20 mm in a random direction, take 3 with it turned 1 degree about a random axis
// (detections); take 4 of the rig with another seed (other tracker errors) checked too; the rig from takes
// 0 and 1 together against each take alone (worst device error against the truth).
TEST(CalibrationTakes, DISABLED_MeasureGoals) {
  const int seeds = 20;
  int false_alarms = 0, false_alarms_other_seed = 0, detected_20mm = 0, detected_1deg = 0;
  int combined_beats_best = 0, combined_beats_worse = 0;
  double max_unmoved_mm = 0.0, max_unmoved_deg = 0.0, max_unmoved_other_mm = 0.0, max_unmoved_other_deg = 0.0;
  double min_moved_sig_20 = 1e9, min_moved_sig_1 = 1e9;
  double sum_single = 0.0, sum_best = 0.0, sum_both = 0.0;
  std::mt19937_64 random(11);
  std::normal_distribution<double> normal;
  const auto random_unit = [&]() {
    Eigen::Vector3d v(normal(random), normal(random), normal(random));
    return Eigen::Vector3d(v.normalized());
  };
  for (int s = 1; s <= seeds; ++s) {
    const SimulationResult t0 = Simulate(testing::RigTake(s, 0, std::nullopt, 10.0));
    const SimulationResult t1 = Simulate(testing::RigTake(s, 1, std::nullopt, 10.0));
    StatusOr<CalibrateTakesResult> rig0 = Calibrate({&t0});
    StatusOr<CalibrateTakesResult> rig1 = Calibrate({&t1});
    StatusOr<CalibrateTakesResult> both = Calibrate({&t0, &t1});
    ASSERT_TRUE(rig0.ok() && rig1.ok() && both.ok());
    const RigCalibration& rig = rig0->calibration.rig;
    const auto check = [&](const SimulationResult& take) {
      StatusOr<CalibrationCheckResult> result =
          CheckCalibrationSources(SourcesOf(take.streams), rig, SessionSyncOptions(), {});
      EXPECT_TRUE(result.ok()) << result.status().ToString();
      return result.ok() ? *result : CalibrationCheckResult{};
    };
    const CalibrationCheckResult unmoved = check(t1);
    if (unmoved.any_moved) ++false_alarms;
    for (const DeviceCalibrationCheck& d : unmoved.devices) {
      max_unmoved_mm = std::max(max_unmoved_mm, d.translation_difference_mm);
      max_unmoved_deg = std::max(max_unmoved_deg, d.rotation_difference_deg);
      std::printf("seed %2d unmoved %s: %5.1f mm (stat %4.1f) sig %4.1f, %5.3f deg (stat %5.3f) sig %4.1f\n",
                  s,
                  d.serial.c_str(),
                  d.translation_difference_mm,
                  d.translation_sigma_mm,
                  d.translation_significance,
                  d.rotation_difference_deg,
                  d.rotation_sigma_deg,
                  d.rotation_significance);
    }
    const CalibrationCheckResult other = check(Simulate(testing::RigTake(s + 1000, 4, std::nullopt, 10.0)));
    if (other.any_moved) ++false_alarms_other_seed;
    for (const DeviceCalibrationCheck& d : other.devices) {
      max_unmoved_other_mm = std::max(max_unmoved_other_mm, d.translation_difference_mm);
      max_unmoved_other_deg = std::max(max_unmoved_other_deg, d.rotation_difference_deg);
    }
    testing::Move shift;
    shift.device = 1 + s % 2;
    shift.world_translation_mm = 20.0 * random_unit();
    const CalibrationCheckResult shifted = check(Simulate(testing::RigTake(s, 2, shift, 10.0)));
    const DeviceCalibrationCheck& sd = shifted.devices.at(static_cast<std::size_t>(shift.device - 1));
    const bool only_it = shifted.devices.at(static_cast<std::size_t>(2 - shift.device)).moved == false;
    if (sd.moved && only_it) ++detected_20mm;
    min_moved_sig_20 = std::min(min_moved_sig_20, sd.translation_significance);
    std::printf("seed %2d moved 20 mm: %5.1f mm sig %4.1f %s\n",
                s,
                sd.translation_difference_mm,
                sd.translation_significance,
                sd.moved ? (only_it ? "detected" : "detected (+ false alarm)") : "MISSED");
    testing::Move turn;
    turn.device = 2 - s % 2;
    turn.rotation_in_device = random_unit() * kDegToRad;
    const CalibrationCheckResult turned = check(Simulate(testing::RigTake(s, 3, turn, 10.0)));
    const DeviceCalibrationCheck& td = turned.devices.at(static_cast<std::size_t>(turn.device - 1));
    const bool only_turned = turned.devices.at(static_cast<std::size_t>(2 - turn.device)).moved == false;
    if (td.moved && only_turned) ++detected_1deg;
    min_moved_sig_1 = std::min(min_moved_sig_1, td.rotation_significance);
    std::printf("seed %2d turned 1 deg: %5.3f deg sig %4.1f, %5.1f mm sig %4.1f %s\n",
                s,
                td.rotation_difference_deg,
                td.rotation_significance,
                td.translation_difference_mm,
                td.translation_significance,
                td.moved ? (only_turned ? "detected" : "detected (+ false alarm)") : "MISSED");

    const auto [mm0, deg0] = WorstError(rig0->calibration.rig, t0.truth);
    const auto [mm1, deg1] = WorstError(rig1->calibration.rig, t1.truth);
    const auto [mmb, degb] = WorstError(both->calibration.rig, t0.truth);
    if (mmb < std::min(mm0, mm1)) ++combined_beats_best;
    if (mmb < std::max(mm0, mm1)) ++combined_beats_worse;
    sum_single += 0.5 * (mm0 + mm1);
    sum_best += std::min(mm0, mm1);
    sum_both += mmb;
    std::printf(
        "seed %2d worst error: take0 %5.1f mm %5.3f deg, take1 %5.1f mm %5.3f deg, both %5.1f mm %5.3f deg\n",
        s,
        mm0,
        deg0,
        mm1,
        deg1,
        mmb,
        degb);
  }
  std::printf("false alarms (unmoved, same devices): %d of %d takes\n", false_alarms, seeds);
  std::printf("false alarms (unmoved, other seed = other tracker errors): %d of %d takes\n",
              false_alarms_other_seed,
              seeds);
  std::printf("largest unmoved difference: same devices %.1f mm %.3f deg, other seed %.1f mm %.3f deg\n",
              max_unmoved_mm,
              max_unmoved_deg,
              max_unmoved_other_mm,
              max_unmoved_other_deg);
  std::printf("20 mm moves detected (only the moved device): %d of %d (lowest significance %.1f)\n",
              detected_20mm,
              seeds,
              min_moved_sig_20);
  std::printf("1 deg turns detected (only the turned device): %d of %d (lowest significance %.1f)\n",
              detected_1deg,
              seeds,
              min_moved_sig_1);
  std::printf(
      "combined (2 takes) beats the best single take in %d of %d, the worse in %d; mean worst error "
      "single %.1f mm, best single %.1f mm, combined %.1f mm\n",
      combined_beats_best,
      seeds,
      combined_beats_worse,
      sum_single / seeds,
      sum_best / seeds,
      sum_both / seeds);
}

}  // namespace
}  // namespace kinmocap
