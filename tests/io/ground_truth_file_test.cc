#include "kinmocap/io/ground_truth_file.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/sim/simulator.h"

#include <filesystem>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <random>
#include <string>

namespace kinmocap {
namespace {

using testing::HasSubstr;

std::filesystem::path CreateTestDir(const std::string& name) {
  std::random_device random;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("kinmocap_truth_test_" + name + "_" + std::to_string(random()));
  std::filesystem::create_directories(dir);
  return dir;
}

GroundTruth SimulatedTruth() {
  SimulatorOptions options = *PresetByName("two_people");
  options.duration_s = 2.0;
  options.phases = {{"first", 0.0, 1.0}, {"second", 1.0, 2.0}};
  options.effects.frame_drops.probability = 0.05;
  options.effects.strong_light = {{1, 0.5, 1.5}};
  return Simulate(options).truth;
}

void ExpectSameTruth(const GroundTruth& a, const GroundTruth& b) {
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.fps, b.fps);
  ASSERT_EQ(a.devices.size(), b.devices.size());
  for (size_t d = 0; d < a.devices.size(); ++d) {
    EXPECT_EQ(a.devices[d].serial, b.devices[d].serial);
    EXPECT_EQ(a.devices[d].role, b.devices[d].role);
    EXPECT_LT(RotationDistanceDeg(a.devices[d].world_from_device_depth, b.devices[d].world_from_device_depth),
              1e-9);
    EXPECT_LT(
        TranslationDistanceMm(a.devices[d].world_from_device_depth, b.devices[d].world_from_device_depth),
        1e-9);
    EXPECT_LT(TranslationDistanceMm(a.devices[d].master_depth_from_device_depth,
                                    b.devices[d].master_depth_from_device_depth),
              1e-9);
  }
  EXPECT_LT(TranslationDistanceMm(a.master_color_from_master_depth, b.master_color_from_master_depth), 1e-12);
  ASSERT_EQ(a.phases.size(), b.phases.size());
  for (size_t p = 0; p < a.phases.size(); ++p) {
    EXPECT_EQ(a.phases[p].name, b.phases[p].name);
    EXPECT_EQ(a.phases[p].start, b.phases[p].start);
    EXPECT_EQ(a.phases[p].end, b.phases[p].end);
  }
  ASSERT_EQ(a.people.size(), b.people.size());
  for (size_t p = 0; p < a.people.size(); ++p) {
    EXPECT_EQ(a.people[p].motion, b.people[p].motion);
    EXPECT_DOUBLE_EQ(a.people[p].height_mm, b.people[p].height_mm);
  }
  ASSERT_EQ(a.samples.size(), b.samples.size());
  for (size_t k = 0; k < a.samples.size(); ++k) {
    const TruthSample& x = a.samples[k];
    const TruthSample& y = b.samples[k];
    EXPECT_EQ(x.frame_index, y.frame_index);
    EXPECT_EQ(x.master_timestamp, y.master_timestamp);
    ASSERT_EQ(x.joints_in_world_mm.size(), y.joints_in_world_mm.size());
    for (size_t p = 0; p < x.joints_in_world_mm.size(); ++p) {
      for (int j = 0; j < kNumJoints; ++j) {
        EXPECT_LT((x.joints_in_world_mm[p][j] - y.joints_in_world_mm[p][j]).cwiseAbs().maxCoeff(), 0.0006);
      }
    }
    ASSERT_EQ(x.devices.size(), y.devices.size());
    for (size_t d = 0; d < x.devices.size(); ++d) {
      EXPECT_EQ(x.devices[d].device_timestamp, y.devices[d].device_timestamp);
      EXPECT_EQ(x.devices[d].dropped, y.devices[d].dropped);
      EXPECT_EQ(x.devices[d].strong_light, y.devices[d].strong_light);
      EXPECT_EQ(x.devices[d].scene_occluder, y.devices[d].scene_occluder);
      ASSERT_EQ(x.devices[d].people.size(), y.devices[d].people.size());
      for (size_t p = 0; p < x.devices[d].people.size(); ++p) {
        const PersonFrameLabel& l = x.devices[d].people[p];
        const PersonFrameLabel& m = y.devices[d].people[p];
        EXPECT_EQ(l.tracked, m.tracked);
        EXPECT_EQ(l.body_id, m.body_id);
        EXPECT_EQ(l.swapped, m.swapped);
        EXPECT_EQ(l.out_of_view_mask, m.out_of_view_mask);
        EXPECT_EQ(l.self_occluded_mask, m.self_occluded_mask);
        EXPECT_EQ(l.scene_occluded_mask, m.scene_occluded_mask);
        EXPECT_NEAR(l.facing_angle_deg, m.facing_angle_deg, 0.006);
      }
    }
  }
}

TEST(GroundTruthFileTest, Nominal) {
  const GroundTruth truth = SimulatedTruth();
  const std::filesystem::path dir = CreateTestDir("nominal");
  ASSERT_TRUE(WriteGroundTruth(dir, truth).ok());
  EXPECT_TRUE(std::filesystem::exists(dir / kGroundTruthJsonName));
  EXPECT_TRUE(std::filesystem::exists(dir / kGroundTruthJointsName));
  const StatusOr<GroundTruth> back = ReadGroundTruth(dir);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameTruth(truth, *back);
  // Only the two files, no temporaries left behind.
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 2);
  std::filesystem::remove_all(dir);
}

TEST(GroundTruthFileTest, FormatIsReadable) {
  const GroundTruth truth = SimulatedTruth();
  const std::string json = GroundTruthToJson(truth);
  EXPECT_THAT(json, HasSubstr("\"format\": \"kinmocap ground truth\""));
  EXPECT_THAT(json, HasSubstr("\"master_depth_from_device_depth\""));
  EXPECT_THAT(json, HasSubstr("\"columns\": [\"frame\", \"device\", \"device_timestamp_us\""));
  const std::string csv = GroundTruthJointsToCsv(truth);
  EXPECT_THAT(
      csv, testing::StartsWith("frame,master_timestamp_us,person,PELVIS_x,PELVIS_y,PELVIS_z,SPINE_NAVEL_x"));
  // One header + samples x people rows.
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 60 * 2);
}

TEST(GroundTruthFileTest, CorruptFilesAreErrorsNamingTheFileAndField) {
  const GroundTruth truth = SimulatedTruth();
  const std::string json = GroundTruthToJson(truth);
  const std::string csv = GroundTruthJointsToCsv(truth);
  auto parse_error = [&](const std::string& j, const std::string& c) {
    const StatusOr<GroundTruth> parsed = ParseGroundTruth(j, c, "t.json", "t.csv");
    EXPECT_FALSE(parsed.ok());
    return parsed.status().message();
  };
  auto replace = [](std::string text, const std::string& from, const std::string& to) {
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return text.replace(at, from.size(), to);
  };
  EXPECT_THAT(parse_error(json.substr(0, json.size() / 2), csv), HasSubstr("t.json: JSON syntax error"));
  EXPECT_THAT(parse_error(replace(json, "\"fps\": 30.0", "\"fps\": \"x\""), csv),
              HasSubstr("t.json: fps: expected a number"));
  EXPECT_THAT(parse_error(replace(json, "\"role\": \"MASTER\"", "\"role\": \"BOSS\""), csv),
              HasSubstr("t.json: devices[0].role: unknown role 'BOSS'"));
  EXPECT_THAT(parse_error(replace(json, "\"rotation_wxyz\": [", "\"rotation_wxyz\": [7, "), csv),
              HasSubstr("rotation_wxyz: expected 4 numbers"));
  EXPECT_THAT(parse_error(replace(json, "\"num_samples\": 60", "\"num_samples\": 61"), csv),
              HasSubstr("t.json: labels.rows: expected 366 rows"));
  // CSV: a short row, a bad number, a missing row.
  const size_t second_line = csv.find('\n') + 1;
  const size_t second_end = csv.find('\n', second_line);
  std::string short_row = csv;
  short_row.erase(short_row.rfind(',', second_end), second_end - short_row.rfind(',', second_end));
  EXPECT_THAT(parse_error(json, short_row), HasSubstr("t.csv:2: expected 99 fields, got 98"));
  std::string bad_number = csv;
  bad_number.replace(bad_number.rfind(',', second_end) + 1, 1, "x");
  EXPECT_THAT(parse_error(json, bad_number), HasSubstr("t.csv:2: field 99 is not a number"));
  std::string missing_row = csv;
  missing_row.erase(second_line, second_end + 1 - second_line);
  EXPECT_THAT(parse_error(json, missing_row),
              HasSubstr("t.csv: expected 120 rows (samples x people), got 119"));
  EXPECT_THAT(parse_error(json, ""), HasSubstr("t.csv: empty file"));
  EXPECT_THAT(parse_error(json, "a,b\n"), HasSubstr("t.csv:1: expected the header"));
}

TEST(GroundTruthFileTest, MissingOrUnwritableFolders) {
  const std::filesystem::path dir = CreateTestDir("missing");
  const StatusOr<GroundTruth> missing = ReadGroundTruth(dir);
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("ground_truth.json"));
  const Status unwritable = WriteGroundTruth(dir / "no" / "such" / "folder", SimulatedTruth());
  EXPECT_FALSE(unwritable.ok());
  EXPECT_THAT(unwritable.message(), HasSubstr("ground_truth_joints.csv"));
  EXPECT_FALSE(std::filesystem::exists(dir / "no"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace kinmocap
