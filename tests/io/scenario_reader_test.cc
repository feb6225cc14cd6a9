#include "kinmocap/io/scenario_reader.h"

#include "kinmocap/io/file_util.h"

#include <filesystem>
#include <fstream>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <random>
#include <string>

namespace kinmocap {
namespace {

using testing::HasSubstr;

const std::filesystem::path kScenarioDir = std::filesystem::path(KINMOCAP_SOURCE_DIR) / "scenarios";
const std::filesystem::path kBvhDir = std::filesystem::path(KINMOCAP_TEST_DATA_DIR) / "cmu-bvh-131";

std::filesystem::path CreateTestDir(const std::string& name) {
  std::random_device random;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("kinmocap_scenario_test_" + name + "_" + std::to_string(random()));
  std::filesystem::create_directories(dir);
  return dir;
}

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

StatusOr<SimulatorOptions> Parse(const std::string& text) { return ParseScenarioJson(text, ".", "s.json"); }

void ExpectError(const std::string& text, const std::string& expected) {
  const StatusOr<SimulatorOptions> options = Parse(text);
  ASSERT_FALSE(options.ok()) << text;
  EXPECT_EQ(options.status().code(), StatusCode::kInvalidArgument) << options.status().ToString();
  EXPECT_THAT(options.status().message(), HasSubstr(expected)) << text;
  EXPECT_THAT(options.status().message(), testing::StartsWith("s.json: "));
}

TEST(ScenarioReaderTest, Nominal) {
  const StatusOr<SimulatorOptions> options = Parse(R"({
    "seed": 5,
    "duration_s": 12.5,
    "rig": {"devices": 4, "placement": "arc", "arc_deg": 90, "radius_mm": 3000, "fps": 15,
            "depth_mode": "WFOV_2X2BINNED", "clock_offsets_us": [0, 1, 2, 3]},
    "people": [{"height_mm": 1600, "motion": {"type": "walk_circle", "walk_radius_mm": 800}},
               {"motion": {"type": "squats", "period_s": 3, "position_mm": [500, -200]}}],
    "phases": [{"name": "a", "start_s": 0, "end_s": 5}],
    "effects": {"occluders": [{"device": 2, "start_s": 1, "end_s": 2, "width_mm": 500}],
                "strong_light": [{"device": 3, "start_s": 4, "end_s": 6}],
                "frame_drops": {"probability": 0.01}, "left_right_swap": {"enter_deg": 140, "exit_deg": 100},
                "id_changes": {"min_lost_frames": 3}, "min_visible_joints": 6},
    "noise": {"base_std_mm": 2, "strong_light_extra_std_mm": 40}
  })");
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  EXPECT_EQ(options->seed, 5);
  EXPECT_DOUBLE_EQ(options->duration_s, 12.5);
  EXPECT_EQ(options->rig.num_devices, 4);
  EXPECT_EQ(options->rig.placement, PlacementPreset::kArc);
  EXPECT_DOUBLE_EQ(options->rig.arc_deg, 90.0);
  EXPECT_DOUBLE_EQ(options->rig.fps, 15.0);
  EXPECT_EQ(options->rig.depth_mode, DepthMode::kWfov2x2Binned);
  EXPECT_EQ(options->rig.clock_offset_us, (std::vector<std::int64_t>{0, 1, 2, 3}));
  ASSERT_EQ(options->people.size(), 2u);
  EXPECT_DOUBLE_EQ(options->people[0].height_mm, 1600.0);
  EXPECT_EQ(options->people[0].motion.type, MotionType::kWalkCircle);
  EXPECT_DOUBLE_EQ(options->people[0].motion.walk_radius_mm, 800.0);
  EXPECT_EQ(options->people[1].motion.type, MotionType::kSquats);
  EXPECT_DOUBLE_EQ(options->people[1].height_mm, 1750.0);  // element defaults
  EXPECT_TRUE(options->people[1].motion.position_mm.isApprox(Eigen::Vector2d(500, -200)));
  ASSERT_EQ(options->effects.occluders.size(), 1u);
  EXPECT_EQ(options->effects.occluders[0].device, 2);
  EXPECT_DOUBLE_EQ(options->effects.occluders[0].width_mm, 500.0);
  EXPECT_DOUBLE_EQ(options->effects.occluders[0].height_mm, OccluderOptions{}.height_mm);
  EXPECT_EQ(options->effects.strong_light[0].device, 3);
  EXPECT_DOUBLE_EQ(options->effects.frame_drops.probability, 0.01);
  EXPECT_TRUE(options->effects.frame_drops.enabled);
  EXPECT_DOUBLE_EQ(options->effects.left_right_swap.enter_deg, 140.0);
  EXPECT_EQ(options->effects.id_changes.min_lost_frames, 3);
  EXPECT_EQ(options->effects.min_visible_joints, 6);
  EXPECT_DOUBLE_EQ(options->noise.base_std_mm, 2.0);
  EXPECT_DOUBLE_EQ(options->noise.std_per_m_mm, SimulatorNoiseOptions{}.std_per_m_mm);
}

TEST(ScenarioReaderTest, ExampleFilesParse) {
  const StatusOr<SimulatorOptions> from_file = ReadScenarioFile(kScenarioDir / "default.json");
  ASSERT_TRUE(from_file.ok()) << from_file.status().ToString();
  EXPECT_EQ(SimulatorOptionsToJson(*from_file), SimulatorOptionsToJson(DefaultPreset()));
  const StatusOr<SimulatorOptions> two = ReadScenarioFile(kScenarioDir / "two_people.json");
  ASSERT_TRUE(two.ok()) << two.status().ToString();
  EXPECT_EQ(two->people.size(), 2u);
  EXPECT_EQ(two->seed, 3);
  const StatusOr<SimulatorOptions> walk = ReadScenarioFile(kScenarioDir / "cmu_walk.json");
  ASSERT_TRUE(walk.ok()) << walk.status().ToString();
  ASSERT_EQ(walk->people.size(), 1u);
  const BvhMotionOptions& bvh = walk->people[0].motion.bvh;
  ASSERT_NE(bvh.clip, nullptr);
  EXPECT_EQ(bvh.clip->num_frames(), 1247);
  EXPECT_TRUE(std::filesystem::equivalent(bvh.source_path, kBvhDir / "131_02.bvh"));
}

TEST(ScenarioReaderTest, PresetPlusOverrides) {
  const StatusOr<SimulatorOptions> options = Parse(
      R"({"preset": "default", "seed": 9, "rig": {"radius_mm": 2000}, "effects": {"strong_light": []}})");
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  const SimulatorOptions preset = DefaultPreset();
  EXPECT_EQ(options->seed, 9);
  EXPECT_DOUBLE_EQ(options->rig.radius_mm, 2000.0);
  EXPECT_EQ(options->phases.size(), preset.phases.size());  // kept from the preset
  EXPECT_EQ(options->effects.occluders.size(), 2u);         // kept
  EXPECT_TRUE(options->effects.strong_light.empty());       // replaced
  EXPECT_EQ(options->people[0].motion.type, MotionType::kArmRaises);
  ExpectError(R"({"preset": "nope"})", "preset: unknown preset 'nope'");
  // The preset's occluder on device 2 does not exist in a 2-device rig.
  ExpectError(R"({"preset": "default", "rig": {"devices": 2}})",
              "effects.occluders[1].device: no such device");
}

TEST(ScenarioReaderTest, WriterRoundTripsEveryPreset) {
  for (const std::string& name : PresetNames()) {
    SimulatorOptions options = *PresetByName(name);
    options.seed = 77;
    options.rig.clock_drift_ppm = std::vector<double>(options.rig.num_devices, 12.5);
    const std::string json = SimulatorOptionsToJson(options);
    const StatusOr<SimulatorOptions> back = Parse(json);
    ASSERT_TRUE(back.ok()) << name << ": " << back.status().ToString();
    EXPECT_EQ(SimulatorOptionsToJson(*back), json) << name;
  }
  // Explicit poses survive too.
  SimulatorOptions options;
  options.rig.num_devices = 2;
  options.rig.placement = PlacementPreset::kExplicit;
  options.rig.world_from_device_depth = {LookAtPose({2000, 0, 1000}, {0, 0, 900}),
                                         LookAtPose({0, 2500, 1500}, {0, 0, 900})};
  const StatusOr<SimulatorOptions> back = Parse(SimulatorOptionsToJson(options));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->rig.world_from_device_depth.size(), 2u);
  EXPECT_LT(RotationDistanceDeg(back->rig.world_from_device_depth[1], options.rig.world_from_device_depth[1]),
            1e-9);
  EXPECT_TRUE(back->rig.world_from_device_depth[1].translation_mm.isApprox(Eigen::Vector3d(0, 2500, 1500)));
}

TEST(ScenarioReaderTest, ExplicitPosesByLookAt) {
  const StatusOr<SimulatorOptions> options = Parse(R"({"rig": {"poses": [
      {"position_mm": [2000, 0, 1200], "look_at_mm": [0, 0, 1000]},
      {"position_mm": [-2000, 0, 1200], "look_at_mm": [0, 0, 1000]}]}})");
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  EXPECT_EQ(options->rig.placement, PlacementPreset::kExplicit);
  EXPECT_EQ(options->rig.num_devices, 2);
  ExpectError(R"({"rig": {"poses": [{"position_mm": [1, 2, 3]}]}})", "rig.poses[0]: give exactly one of");
  ExpectError(R"({"rig": {"devices": 3, "poses": [{"position_mm": [1, 2, 3], "look_at_mm": [0, 0, 0]}]}})",
              "rig.poses: explicit placement needs one pose per device (3), got 1");
  ExpectError(R"({"rig": {"poses": [{"position_mm": [0, 0, 3], "rotation_wxyz": [2, 0, 0, 0]}]}})",
              "rig.poses[0].rotation_wxyz: must be a unit quaternion");
}

TEST(ScenarioReaderTest, UnknownKeysAreErrorsNamingTheKeyPath) {
  ExpectError(R"({"sede": 1})", "sede: unknown key");
  ExpectError(R"({"rig": {"devicez": 3}})", "rig.devicez: unknown key");
  ExpectError(R"({"people": [{"motion": {"type": "squats", "perod_s": 2}}]})",
              "people[0].motion.perod_s: unknown key");
  ExpectError(R"({"effects": {"frame_drops": {"enable": false}}})",
              "effects.frame_drops.enable: unknown key");
  ExpectError(R"({"effects": {"occluders": [{"device": 1, "colour": "red"}]}})",
              "effects.occluders[0].colour: unknown key");
  ExpectError(R"({"noise": {"sigma": 3}})", "noise.sigma: unknown key");
}

TEST(ScenarioReaderTest, ImpossibleValuesAreErrorsNamingTheField) {
  ExpectError(R"({"rig": {"fps": -30}})", "rig.fps: must be 5, 15 or 30, got -30");
  ExpectError(R"({"rig": {"devices": 0}})", "rig.devices: must be >= 1 and <= 9, got 0");
  ExpectError(R"({"rig": {"devices": 2.5}})", "rig.devices: expected an integer, got 2.5");
  ExpectError(R"({"duration_s": 0})", "duration_s: must be > 0 and <= 3600, got 0");
  ExpectError(R"({"duration_s": -4})", "duration_s: must be > 0");
  ExpectError(R"({"duration_s": "long"})", "duration_s: expected a number, got a string");
  ExpectError(R"({"rig": {"radius_mm": 20}})", "rig.radius_mm: must be >= 500 and <= 10000, got 20");
  ExpectError(R"({"rig": {"depth_mode": "PASSIVE_IR"}})", "rig.depth_mode: body tracking needs depth");
  ExpectError(R"({"rig": {"depth_mode": "FOO"}})", "rig.depth_mode: unknown value 'FOO'");
  ExpectError(R"({"rig": {"depth_mode": "WFOV_UNBINNED"}})", "rig.fps: WFOV_UNBINNED depth and 3072P colour");
  ExpectError(R"({"rig": {"clock_offsets_us": [1, 2]}})",
              "rig.clock_offsets_us: needs one entry per device (3), got 2");
  ExpectError(R"({"people": []})", "people: needs at least one person");
  ExpectError(R"({"people": [{"height_mm": 100}]})", "people[0].height_mm: must be >= 500");
  ExpectError(R"({"people": [{"motion": {"type": "fly"}}]})", "people[0].motion.type: unknown value 'fly'");
  ExpectError(R"({"people": [{"motion": {"type": "bvh"}}]})",
              "people[0].motion.file: required for motion type bvh");
  ExpectError(R"({"people": [{"motion": {"type": "squats", "file": "a.bvh"}}]})",
              "people[0].motion.file: only allowed for motion type bvh");
  ExpectError(R"({"phases": [{"name": "x", "start_s": 5, "end_s": 2}]})",
              "phases[0].end_s: must be after start_s");
  ExpectError(R"({"effects": {"occluders": [{"device": 3}]}})",
              "effects.occluders[0].device: no such device");
  ExpectError(R"({"effects": {"occluders": [{"center_in_device_mm": [0, 0, -5]}]}})",
              "effects.occluders[0].center_in_device_mm: the panel must be in front");
  ExpectError(R"({"effects": {"frame_drops": {"probability": 2}}})",
              "effects.frame_drops.probability: must be");
  ExpectError(R"({"effects": {"left_right_swap": {"enter_deg": 120, "exit_deg": 150}}})",
              "effects.left_right_swap.exit_deg: must not exceed enter_deg");
  ExpectError(R"({"seed": -2})", "seed: must be >= -1");
  ExpectError(R"({"version": 2})", "version: unsupported scenario version");
  ExpectError(R"([1, 2])", "scenario: expected an object");
  ExpectError(R"({"rig": 3})", "rig: expected an object, got a number");
  ExpectError(R"({"seed": 1,})", "JSON syntax error at byte");
  ExpectError(R"({"duration_s": 1e99999})",
              "invalid JSON: [json.exception.out_of_range.406] number overflow");
}

TEST(ScenarioReaderTest, BvhPathsAreRelativeToTheScenarioFile) {
  const std::filesystem::path dir = CreateTestDir("bvh");
  std::filesystem::create_directories(dir / "motions");
  std::filesystem::copy_file(kBvhDir / "131_03.bvh", dir / "motions" / "hop.bvh");
  std::filesystem::create_directories(dir / "scenarios");
  WriteText(
      dir / "scenarios" / "hop.json",
      R"({"duration_s": 2, "people": [{"motion": {"type": "bvh", "file": "../motions/hop.bvh", "yaw_deg": 90}}]})");
  const StatusOr<SimulatorOptions> options = ReadScenarioFile(dir / "scenarios" / "hop.json");
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  ASSERT_NE(options->people[0].motion.bvh.clip, nullptr);
  EXPECT_EQ(options->people[0].motion.bvh.clip->num_frames(), 1102);
  EXPECT_DOUBLE_EQ(options->people[0].motion.bvh.mapping.yaw_deg, 90.0);
  // The effective options name the clip so that they can be read back.
  const std::string json = SimulatorOptionsToJson(*options);
  EXPECT_THAT(json, HasSubstr("hop.bvh"));
  const StatusOr<SimulatorOptions> again = ParseScenarioJson(json, "/nonexistent", "effective.json");
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ(SimulatorOptionsToJson(*again), json);
  // And the simulation runs on it.
  const SimulationResult result = Simulate(*options);
  EXPECT_EQ(result.truth.samples.size(), 60u);

  // A BVH that does not parse: the error names the scenario key, the BVH file and its line.
  std::string broken =
      "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\n"
      "Frame Time: 0.1\nabc\n";
  WriteText(dir / "motions" / "broken.bvh", broken);
  WriteText(dir / "scenarios" / "broken.json",
            R"({"people": [{"motion": {"type": "bvh", "file": "../motions/broken.bvh"}}]})");
  const StatusOr<SimulatorOptions> bad = ReadScenarioFile(dir / "scenarios" / "broken.json");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("broken.json: people[0].motion.file: "));
  EXPECT_THAT(bad.status().message(), HasSubstr("broken.bvh:10: frame 1: expected a number, got 'abc'"));
  // A BVH that parses but is not a CMU skeleton.
  WriteText(dir / "motions" / "tiny.bvh",
            "HIERARCHY\nROOT Root\n{\n  OFFSET 0 0 0\n  CHANNELS 1 Xrotation\n}\nMOTION\n"
            "Frames: 1\nFrame Time: 0.1\n0\n");
  WriteText(dir / "scenarios" / "tiny.json",
            R"({"people": [{"motion": {"type": "bvh", "file": "../motions/tiny.bvh"}}]})");
  const StatusOr<SimulatorOptions> tiny = ReadScenarioFile(dir / "scenarios" / "tiny.json");
  ASSERT_FALSE(tiny.ok());
  EXPECT_THAT(tiny.status().message(), HasSubstr("tiny.bvh: BVH has no joint 'Hips'"));
  // A missing BVH file.
  WriteText(dir / "scenarios" / "missing.json",
            R"({"people": [{"motion": {"type": "bvh", "file": "nope.bvh"}}]})");
  const StatusOr<SimulatorOptions> missing = ReadScenarioFile(dir / "scenarios" / "missing.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("people[0].motion.file: "));
  EXPECT_THAT(missing.status().message(), HasSubstr("nope.bvh"));
  // A missing scenario file.
  EXPECT_EQ(ReadScenarioFile(dir / "none.json").status().code(), StatusCode::kNotFound);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace kinmocap
