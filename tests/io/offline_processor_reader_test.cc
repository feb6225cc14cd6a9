#include "kinmocap/io/offline_processor_reader.h"

#include "kinmocap/camera/stream_sanitizer.h"
#include "kinmocap/io/file_util.h"

#include <filesystem>
#include <functional>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

namespace kinmocap {
namespace {

using ::testing::Contains;
using ::testing::HasSubstr;
using Json = nlohmann::json;

// A small offline_processor document: 3 frames (frame_id 0, 1, 4), bodies 0 / 1 / 2.
Json MakeDocument() {
  Json root;
  root["k4abt_sdk_version"] = "1.1.2";
  root["source_file"] = "C:/data/sub1.mkv";
  Json names = Json::array();
  for (JointId j : AllJoints()) names.push_back(std::string(JointName(j)));
  root["joint_names"] = names;
  root["bone_list"] = Json::array({Json::array({"PELVIS", "SPINE_NAVEL"})});
  Json frames = Json::array();
  const int frame_ids[3] = {0, 1, 4};
  for (int f = 0; f < 3; ++f) {
    Json frame;
    frame["timestamp_usec"] = 500000 + 33333 * frame_ids[f];
    frame["frame_id"] = frame_ids[f];
    frame["num_bodies"] = f;
    Json bodies = Json::array();
    for (int b = 0; b < f; ++b) {
      Json positions = Json::array();
      Json orientations = Json::array();
      for (int j = 0; j < kNumJoints; ++j) {
        positions.push_back({10.5 * j + b, -2.25 * f, 2000.0 + j});
        const Eigen::Quaterniond q(Eigen::AngleAxisd(0.05 * j + b, Eigen::Vector3d::UnitX()));
        orientations.push_back({q.w(), q.x(), q.y(), q.z()});
      }
      bodies.push_back(
          {{"body_id", 3 + b}, {"joint_positions", positions}, {"joint_orientations", orientations}});
    }
    frame["bodies"] = bodies;
    frames.push_back(frame);
  }
  root["frames"] = frames;
  return root;
}

Status Parse(const Json& document) {
  return ParseOfflineProcessorJson(document.dump(), "run1.json").status();
}

TEST(OfflineProcessorJson, Nominal) {
  const StatusOr<DeviceStream> stream = ParseOfflineProcessorJson(MakeDocument().dump(4), "run1.json");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  ASSERT_EQ(stream->frames.size(), 3u);
  EXPECT_EQ(stream->frames[0].device_timestamp.count(), 500000);
  EXPECT_EQ(stream->frames[2].device_timestamp.count(), 500000 + 4 * 33333);
  EXPECT_TRUE(stream->frames[0].bodies.empty());
  ASSERT_EQ(stream->frames[2].bodies.size(), 2u);
  const Body& body = stream->frames[2].bodies[1];
  EXPECT_EQ(body.id, 4u);
  EXPECT_EQ(body.joint(JointId::kEarRight).position_mm, Eigen::Vector3f(10.5f * 31 + 1, -4.5f, 2031.0f));
  const Eigen::Quaternionf expected(Eigen::AngleAxisf(0.05f * 31 + 1, Eigen::Vector3f::UnitX()));
  EXPECT_LT(body.joint(JointId::kEarRight).orientation.angularDistance(expected), 1e-5f);
  for (const Joint& joint : body.joints) EXPECT_EQ(joint.confidence, Confidence::kMedium);
  EXPECT_EQ(stream->info.source, "run1.json");
  EXPECT_DOUBLE_EQ(stream->info.fps, 30.0);
  EXPECT_THAT(stream->info.notes, Contains(HasSubstr("no joint confidence, every joint is set to MEDIUM")));
  EXPECT_THAT(stream->info.notes, Contains("k4abt_sdk_version: 1.1.2"));
  EXPECT_THAT(stream->info.notes, Contains("source_file: C:/data/sub1.mkv"));
  EXPECT_THAT(stream->info.notes, Contains(HasSubstr("2 frame_id values skipped")));
}

TEST(OfflineProcessorJson, JointNamesGiveTheOrder) {
  Json document = MakeDocument();
  // Swap the first two names: entry 0 now holds SPINE_NAVEL.
  std::swap(document["joint_names"][0], document["joint_names"][1]);
  document["joint_names"][1] = "PELVIS";
  document["joint_names"][0] = "SPINE_NAVAL";  // the Docs' spelling
  const StatusOr<DeviceStream> stream = ParseOfflineProcessorJson(document.dump(), "run1.json");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  const Body& body = stream->frames[1].bodies[0];
  EXPECT_EQ(body.joint(JointId::kSpineNavel).position_mm.x(), 0.0f);  // entry 0
  EXPECT_EQ(body.joint(JointId::kPelvis).position_mm.x(), 10.5f);     // entry 1
}

TEST(OfflineProcessorJson, OptionalKeys) {
  Json document = MakeDocument();
  document.erase("joint_names");
  document["frames"][1]["bodies"][0].erase("joint_orientations");
  document["frames"][0].erase("bodies");  // num_bodies 0
  document["frames"][2].erase("num_bodies");
  const StatusOr<DeviceStream> stream = ParseOfflineProcessorJson(document.dump(), "run1.json");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  EXPECT_TRUE(
      stream->frames[1].bodies[0].joint(JointId::kHead).orientation.isApprox(Eigen::Quaternionf::Identity()));
  EXPECT_THAT(stream->info.notes, Contains(HasSubstr("1 bodies without joint_orientations")));
}

TEST(OfflineProcessorJson, RoundTripFromAStream) {
  DeviceStream original;
  original.info.source = "cam2";
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 300.0f);
  for (int f = 0; f < 20; ++f) {
    BodyFrame& frame = original.frames.emplace_back();
    frame.device_timestamp = std::chrono::microseconds(1234567 + 66667 * f);  // 15 fps
    for (int b = 0; b < f % 3; ++b) {
      Body& body = frame.bodies.emplace_back();
      body.id = 100 + b;
      for (Joint& joint : body.joints) {
        joint.position_mm = Eigen::Vector3f(noise(rng), noise(rng), 2500.0f + noise(rng));
        joint.orientation = Eigen::Quaternionf(
            Eigen::AngleAxisf(noise(rng) / 300.0f, Eigen::Vector3f(noise(rng), 1.0f, 2.0f).normalized()));
        joint.confidence = Confidence::kMedium;
      }
    }
  }
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / "kinmocap_offline_processor_test.json";
  ASSERT_TRUE(WriteFileAtomically(path, FormatOfflineProcessorJson(original)).ok());
  const StatusOr<DeviceStream> back = ReadOfflineProcessorJson(path);
  std::filesystem::remove(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->frames.size(), original.frames.size());
  EXPECT_DOUBLE_EQ(back->info.fps, 15.0);
  EXPECT_THAT(back->info.notes, Contains("source_file: cam2"));
  for (std::size_t f = 0; f < original.frames.size(); ++f) {
    ASSERT_EQ(back->frames[f].device_timestamp, original.frames[f].device_timestamp);
    ASSERT_EQ(back->frames[f].bodies.size(), original.frames[f].bodies.size());
    for (std::size_t b = 0; b < original.frames[f].bodies.size(); ++b) {
      EXPECT_EQ(back->frames[f].bodies[b].id, original.frames[f].bodies[b].id);
      for (int j = 0; j < kNumJoints; ++j) {
        const Joint& a = original.frames[f].bodies[b].joints[j];
        const Joint& c = back->frames[f].bodies[b].joints[j];
        EXPECT_EQ(a.position_mm, c.position_mm);  // floats survive the JSON round trip exactly
        EXPECT_LT(a.orientation.angularDistance(c.orientation), 1e-5f);
      }
    }
  }
}

TEST(OfflineProcessorJson, WrongJointCountNamesFrameAndBody) {
  Json document = MakeDocument();
  document["frames"][2]["bodies"][1]["joint_positions"].erase(31);
  EXPECT_EQ(
      Parse(document).message(),
      "run1.json: frames[2] (frame_id 4) bodies[1] (body_id 4): joint_positions: expected 32 joints, got 31");
  document = MakeDocument();
  document["frames"][1]["bodies"][0]["joint_orientations"].push_back({1, 0, 0, 0});
  EXPECT_EQ(Parse(document).message(),
            "run1.json: frames[1] (frame_id 1) bodies[0] (body_id 3): joint_orientations: expected 32 "
            "joints, got 33");
}

TEST(OfflineProcessorJson, BadValues) {
  struct Case {
    std::function<void(Json&)> edit;
    std::string message;
  };
  const std::vector<Case> cases = {
      {[](Json& d) {
         d["frames"][1]["bodies"][0]["joint_positions"][5] = {1, 2};
       },
       "run1.json: frames[1] (frame_id 1) bodies[0] (body_id 3): joint_positions[5]: expected an array of 3 "
       "numbers, got 2 entries"},
      {[](Json& d) { d["frames"][1]["bodies"][0]["joint_positions"][5][2] = "abc"; },
       "run1.json: frames[1] (frame_id 1) bodies[0] (body_id 3): joint_positions[5][2]: expected a number, "
       "got "
       "string"},
      {[](Json& d) { d["frames"][1]["bodies"][0].erase("joint_positions"); },
       "run1.json: frames[1] (frame_id 1) bodies[0] (body_id 3): missing 'joint_positions'"},
      {[](Json& d) { d["frames"][1]["bodies"][0]["body_id"] = -2; },
       "run1.json: frames[1] (frame_id 1) bodies[0]: body_id: expected an integer in 0..4294967295"},
      {[](Json& d) { d["frames"][2]["num_bodies"] = 3; },
       "run1.json: frames[2] (frame_id 4): num_bodies is 3 but 'bodies' has 2 entries"},
      {[](Json& d) { d["frames"][0].erase("timestamp_usec"); },
       "run1.json: frames[0] (frame_id 0): missing 'timestamp_usec'"},
      {[](Json& d) { d["frames"][0]["timestamp_usec"] = 12.5; },
       "run1.json: frames[0] (frame_id 0): timestamp_usec: expected a non-negative integer (µs)"},
      {[](Json& d) { d["frames"][1] = 5; }, "run1.json: frames[1]: expected an object, got number"},
      {[](Json& d) { d.erase("frames"); }, "run1.json: missing 'frames'"},
      {[](Json& d) { d["frames"] = Json::object(); }, "run1.json: frames: expected an array, got object"},
      {[](Json& d) { d["joint_names"].erase(3); }, "run1.json: joint_names: expected 32 names, got 31"},
      {[](Json& d) { d["joint_names"][3] = "NECKLACE"; },
       "run1.json: joint_names[3]: unknown joint 'NECKLACE'"},
      {[](Json& d) { d["joint_names"][3] = "HEAD"; }, "run1.json: joint_names[26]: duplicate joint 'HEAD'"},
  };
  for (const Case& c : cases) {
    Json document = MakeDocument();
    c.edit(document);
    const Status status = Parse(document);
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(status.message(), c.message);
  }
}

// A zero quaternion is one impossible sample, not a broken file: read as it is, and SanitizeDeviceStream
// (run by LoadDeviceStream) makes that joint NONE.
TEST(OfflineProcessorJson, ZeroQuaternionIsLeftToTheSanitizer) {
  Json document = MakeDocument();
  document["frames"][1]["bodies"][0]["joint_orientations"][7] = {0, 0, 0, 0};
  StatusOr<DeviceStream> stream = ParseOfflineProcessorJson(document.dump(), "run1.json");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&*stream, {});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->orientations_dropped, 1);
  EXPECT_EQ(report->total_dropped(), 1);
  EXPECT_THAT(report->warnings.at(0), ::testing::HasSubstr("(first: frame 1 at "));
  EXPECT_THAT(report->warnings.at(0), ::testing::HasSubstr(", body 3, "));
  int none = 0;
  for (const Joint& joint : stream->frames[1].bodies[0].joints)
    none += joint.confidence == Confidence::kNone ? 1 : 0;
  EXPECT_EQ(none, 1);
}

TEST(OfflineProcessorJson, EmptyAndMalformedText) {
  EXPECT_EQ(ParseOfflineProcessorJson("", "run1.json").status().message(), "run1.json: empty file");
  EXPECT_EQ(ParseOfflineProcessorJson("[1, 2]", "run1.json").status().message(),
            "run1.json: expected a JSON object, got array");
  const Status truncated =
      ParseOfflineProcessorJson(MakeDocument().dump().substr(0, 300), "run1.json").status();
  EXPECT_THAT(truncated.message(), ::testing::StartsWith("run1.json: JSON syntax error at byte "));
  // No frames at all is a valid, empty stream.
  const StatusOr<DeviceStream> empty = ParseOfflineProcessorJson(R"({"frames": []})", "run1.json");
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->frames.empty());
  EXPECT_EQ(ReadOfflineProcessorJson("/nonexistent/run1.json").status().code(), StatusCode::kNotFound);
}

TEST(OfflineProcessorJson, TruncatedAndCorruptedInputNeverCrashes) {
  const std::string text = MakeDocument().dump(4);
  std::mt19937 rng(99);
  for (int trial = 0; trial < 80; ++trial) {
    std::string corrupted = text.substr(0, std::uniform_int_distribution<std::size_t>(0, text.size())(rng));
    for (int k = 0; k < 3 && !corrupted.empty(); ++k) {
      const std::size_t at = std::uniform_int_distribution<std::size_t>(0, corrupted.size() - 1)(rng);
      corrupted[at] = "{}[],:0-e\"x"[std::uniform_int_distribution<int>(0, 10)(rng)];
    }
    const StatusOr<DeviceStream> stream = ParseOfflineProcessorJson(corrupted, "bad.json");
    if (!stream.ok()) {
      EXPECT_THAT(stream.status().message(), ::testing::StartsWith("bad.json"));
    }
  }
}

}  // namespace
}  // namespace kinmocap
