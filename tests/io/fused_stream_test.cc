#include "kinmocap/io/fused_stream.h"

#include "kinmocap/io/file_util.h"

#include <cmath>
#include <filesystem>
#include <functional>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using Json = nlohmann::json;

// bodies_per_frame < 0: 0..2 bodies at random.
FusedSession MakeSession(int num_frames, unsigned seed, int bodies_per_frame = -1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> position(-4000.0f, 4000.0f);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  std::uniform_real_distribution<float> sigma(0.0f, 30.0f);
  FusedSession session;
  session.device_serials = {"000111", "000222", "000333"};
  for (int f = 0; f < num_frames; ++f) {
    FusedFrame& frame = session.frames.emplace_back();
    frame.timestamp = std::chrono::microseconds(800222 + 33333LL * f);
    frame.devices_present = 1u + (rng() % 7u);  // 1..7: some subset of the 3 devices
    const int num_bodies = bodies_per_frame >= 0 ? bodies_per_frame : static_cast<int>(rng() % 3);
    for (int b = 0; b < num_bodies; ++b) {
      FusedBody& body = frame.bodies.emplace_back();
      body.person_id = b == 1 ? 4000000000u : static_cast<std::uint32_t>(b);
      for (int j = 0; j < kNumJoints; ++j) {
        FusedJoint& joint = body.joints[j];
        joint.position_mm = Eigen::Vector3f(position(rng), position(rng), position(rng));
        joint.orientation = Eigen::Quaternionf(unit(rng), unit(rng), unit(rng), unit(rng)).normalized();
        joint.confidence = static_cast<Confidence>(rng() % 4);
        joint.contributing_devices = rng() % 8u;
        joint.rejected_devices = rng() % 8u;
        joint.sigma_mm = sigma(rng);
        joint.predicted = rng() % 5 == 0;
      }
      // Awkward values: negative zero, integer-valued, tiny, huge.
      body.joints[0].position_mm = Eigen::Vector3f(-0.0f, 12.0f, std::numeric_limits<float>::denorm_min());
      body.joints[1].position_mm.x() = std::numeric_limits<float>::max();
      body.joints[1].position_mm.y() = 123456792.0f;
      body.joints[2].sigma_mm = 0.0f;
    }
  }
  return session;
}

// Written to 0.001 mm and 1e-7: read back within half a step (plus the float's own rounding).
::testing::AssertionResult Near(float expected, float actual, double step) {
  if (std::isnan(expected) && std::isnan(actual)) return ::testing::AssertionSuccess();
  const double tolerance = 0.5 * step + std::abs(static_cast<double>(expected)) * 1.2e-7;
  if (std::abs(static_cast<double>(expected) - static_cast<double>(actual)) <= tolerance) {
    return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure() << expected << " read back as " << actual;
}
constexpr double kMmStep = 1e-3;
constexpr double kQuaternionStep = 1e-7;

void ExpectSameSession(const FusedSession& a, const FusedSession& b) {
  EXPECT_EQ(a.device_serials, b.device_serials);
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (std::size_t f = 0; f < a.frames.size(); ++f) {
    ASSERT_EQ(a.frames[f].timestamp, b.frames[f].timestamp);
    ASSERT_EQ(a.frames[f].devices_present, b.frames[f].devices_present);
    ASSERT_EQ(a.frames[f].bodies.size(), b.frames[f].bodies.size());
    for (std::size_t k = 0; k < a.frames[f].bodies.size(); ++k) {
      const FusedBody& x = a.frames[f].bodies[k];
      const FusedBody& y = b.frames[f].bodies[k];
      ASSERT_EQ(x.person_id, y.person_id);
      for (int j = 0; j < kNumJoints; ++j) {
        const FusedJoint& p = x.joints[j];
        const FusedJoint& q = y.joints[j];
        for (int i = 0; i < 3; ++i) {
          ASSERT_TRUE(Near(p.position_mm[i], q.position_mm[i], kMmStep)) << "frame " << f << " joint " << j;
        }
        ASSERT_TRUE(Near(p.orientation.w(), q.orientation.w(), kQuaternionStep));
        ASSERT_TRUE(Near(p.orientation.x(), q.orientation.x(), kQuaternionStep));
        ASSERT_TRUE(Near(p.orientation.y(), q.orientation.y(), kQuaternionStep));
        ASSERT_TRUE(Near(p.orientation.z(), q.orientation.z(), kQuaternionStep));
        ASSERT_EQ(p.confidence, q.confidence);
        ASSERT_EQ(p.contributing_devices, q.contributing_devices);
        ASSERT_EQ(p.rejected_devices, q.rejected_devices);
        ASSERT_TRUE(Near(p.sigma_mm, q.sigma_mm, kMmStep));
        ASSERT_EQ(p.predicted, q.predicted);
      }
    }
  }
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) return fields;
    start = comma + 1;
  }
}

// The JSONL text of a session with line `line_index` (0 = header) edited as JSON.
std::string EditLine(const FusedSession& session,
                     std::size_t line_index,
                     const std::function<void(Json&)>& edit) {
  std::vector<std::string> lines = Lines(FusedSessionToJsonLines(session));
  Json json = Json::parse(lines.at(line_index));
  edit(json);
  lines[line_index] = json.dump();
  std::string out;
  for (const std::string& line : lines) out += line + "\n";
  return out;
}

// A session whose frames each hold exactly one body (line 2 = frame 0 with bodies[0]).
FusedSession OneBodySession(int num_frames) { return MakeSession(num_frames, 5, 1); }

TEST(FusedStreamTest, Nominal) {
  const FusedSession session = MakeSession(60, 1);
  ASSERT_TRUE(ValidateFusedSession(session).ok());
  const std::string text = FusedSessionToJsonLines(session);
  const std::vector<std::string> lines = Lines(text);
  ASSERT_EQ(lines.size(), 61u);  // header + one line per frame
  EXPECT_EQ(text.back(), '\n');
  StatusOr<FusedSession> back = ParseFusedStream(text, "fused.jsonl");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameSession(session, *back);
  EXPECT_EQ(FusedSessionToJsonLines(*back), text);
}

TEST(FusedStreamTest, HeaderStatesConventions) {
  const std::string text = FusedSessionToJsonLines(MakeSession(2, 2));
  const Json header = Json::parse(Lines(text)[0]);
  EXPECT_EQ(header["format"], "kinmocap fused stream");
  EXPECT_EQ(header["format_version"], 1);
  EXPECT_EQ(header["frame"], "master_color");
  EXPECT_EQ(header["units"], "mm");
  EXPECT_EQ(header["quaternion_order"], "w,x,y,z");
  EXPECT_EQ(header["frame_count"], 2);
  ASSERT_EQ(header["joint_names"].size(), 32u);
  EXPECT_EQ(header["joint_names"][0], "PELVIS");
  EXPECT_EQ(header["joint_names"][31], "EAR_RIGHT");
  EXPECT_EQ(header["device_serials"], Json({"000111", "000222", "000333"}));
}

TEST(FusedStreamTest, FrameLineLayout) {
  FusedSession session;
  session.device_serials = {"A", "B", "C"};
  FusedFrame& frame = session.frames.emplace_back();
  frame.timestamp = std::chrono::microseconds(1000);
  frame.devices_present = 0b101;
  FusedBody& body = frame.bodies.emplace_back();
  body.person_id = 7;
  FusedJoint& pelvis = body.joint(JointId::kPelvis);
  pelvis.position_mm = Eigen::Vector3f(1.5f, -2.0f, 2500.25f);
  pelvis.orientation = Eigen::Quaternionf(0.5f, -0.5f, 0.5f, -0.5f);
  pelvis.confidence = Confidence::kMedium;
  pelvis.contributing_devices = 0b101;
  pelvis.rejected_devices = 0b010;
  pelvis.sigma_mm = 0.1f;
  pelvis.predicted = true;
  const Json line = Json::parse(Lines(FusedSessionToJsonLines(session))[1]);
  EXPECT_EQ(line["timestamp_us"], 1000);
  EXPECT_EQ(line["devices_present"], Json({0, 2}));
  const Json& b = line["bodies"][0];
  EXPECT_EQ(b["person_id"], 7);
  EXPECT_EQ(b["position_mm"][0], Json({1.5, -2.0, 2500.25}));
  EXPECT_EQ(b["orientation_wxyz"][0], Json({0.5, -0.5, 0.5, -0.5}));
  EXPECT_EQ(b["confidence"][0], 2);
  EXPECT_EQ(b["confidence"][1], 0);
  EXPECT_EQ(b["contributing_devices"][0], Json({0, 2}));
  EXPECT_EQ(b["rejected_devices"][0], Json({1}));
  EXPECT_EQ(b["contributing_devices"][1], Json::array());
  EXPECT_NEAR(b["sigma_mm"][0].get<double>(), 0.1, 1e-7);
  EXPECT_EQ(b["predicted"][0], true);
  EXPECT_EQ(b["predicted"][1], false);
}

TEST(FusedStreamTest, NumbersReadBackWithinHalfAStep) {
  // Magnitudes from 1e-9 to 1e18 (beyond int64 fixed point the shortest float text is used).
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> exponent(-9.0f, 18.0f);
  FusedSession session;
  session.device_serials = {"A"};
  for (int f = 0; f < 200; ++f) {
    FusedFrame& frame = session.frames.emplace_back();
    frame.timestamp = std::chrono::microseconds(33333 * f);  // increasing: the reader drops repeats
    FusedBody& body = frame.bodies.emplace_back();
    for (FusedJoint& joint : body.joints) {
      float values[8];
      for (float& v : values) v = (rng() % 2 ? -1.0f : 1.0f) * std::pow(10.0f, exponent(rng));
      joint.position_mm = Eigen::Vector3f(values[0], values[1], values[2]);
      joint.orientation = Eigen::Quaternionf(values[3], values[4], values[5], values[6]);
      joint.sigma_mm = std::abs(values[7]);
    }
  }
  StatusOr<FusedSession> back = ParseFusedStream(FusedSessionToJsonLines(session), "f.jsonl");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameSession(session, *back);
}

TEST(FusedStreamTest, NumberFormat) {
  FusedSession session;
  session.device_serials = {"A"};
  FusedJoint& joint = session.frames.emplace_back().bodies.emplace_back().joints[0];
  joint.position_mm = Eigen::Vector3f(2500.25f, -0.0001f, -12.0f);
  joint.orientation = Eigen::Quaternionf(0.70710678f, -0.5f, 1e-9f, -0.12345678f);
  joint.sigma_mm = 1.23456f;
  const std::string text = Lines(FusedSessionToJsonLines(session))[1];
  EXPECT_THAT(text, HasSubstr("\"position_mm\":[[2500.25,0,-12],"));
  EXPECT_THAT(text, HasSubstr("\"orientation_wxyz\":[[0.7071068,-0.5,0,-0.1234568],"));
  EXPECT_THAT(text, HasSubstr("\"sigma_mm\":[1.235,0,"));
}

TEST(FusedStreamTest, NonFiniteBecomesNullAndNaN) {
  FusedSession session = OneBodySession(1);
  session.frames[0].bodies[0].joints[4].position_mm.y() = std::numeric_limits<float>::quiet_NaN();
  session.frames[0].bodies[0].joints[4].sigma_mm = std::numeric_limits<float>::infinity();
  const std::string text = FusedSessionToJsonLines(session);
  const Json line = Json::parse(Lines(text)[1]);
  EXPECT_TRUE(line["bodies"][0]["position_mm"][4][1].is_null());
  StatusOr<FusedSession> back = ParseFusedStream(text, "f.jsonl");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(std::isnan(back->frames[0].bodies[0].joints[4].position_mm.y()));
  EXPECT_TRUE(std::isnan(back->frames[0].bodies[0].joints[4].sigma_mm));
}

// Nothing is written with confidence >= LOW and a null position: such a joint is written as NONE.
TEST(FusedStreamTest, ConfidentJointWithoutPositionIsWrittenAsNone) {
  FusedSession session = OneBodySession(2);
  FusedJoint& joint = session.frames[0].bodies[0].joints[Index(JointId::kPelvis)];
  joint.confidence = Confidence::kMedium;
  joint.position_mm.x() = std::numeric_limits<float>::quiet_NaN();
  FusedJoint& other = session.frames[0].bodies[0].joints[Index(JointId::kNeck)];
  other.confidence = Confidence::kLow;
  other.position_mm.z() = std::numeric_limits<float>::infinity();
  FusedJoint& fine = session.frames[0].bodies[0].joints[Index(JointId::kHead)];
  fine.confidence = Confidence::kMedium;

  const std::string text = FusedSessionToJsonLines(session);
  const Json line = Json::parse(Lines(text)[1]);
  EXPECT_EQ(line["bodies"][0]["confidence"][Index(JointId::kPelvis)], 0);
  EXPECT_TRUE(line["bodies"][0]["position_mm"][Index(JointId::kPelvis)][0].is_null());
  EXPECT_EQ(line["bodies"][0]["confidence"][Index(JointId::kNeck)], 0);
  EXPECT_EQ(line["bodies"][0]["confidence"][Index(JointId::kHead)], 2);
  std::vector<std::string> warnings;
  StatusOr<FusedSession> back = ParseFusedStream(text, "f.jsonl", {}, &warnings);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(warnings.empty());
  EXPECT_EQ(back->frames[0].bodies[0].joints[Index(JointId::kPelvis)].confidence, Confidence::kNone);

  // CSV: x, y, z empty and c = 0 (the "PELVIS confidence 2 but empty x/y/z").
  const std::vector<std::string> row = Split(Lines(FusedSessionToCsv(session))[2]);
  EXPECT_EQ(row[2], "");
  EXPECT_EQ(row[5], "0");  // PELVIS_c
  const std::size_t neck = 2 + 4 * static_cast<std::size_t>(Index(JointId::kNeck));
  EXPECT_EQ(row[neck + 2], "");
  EXPECT_EQ(row[neck + 3], "0");
  const std::size_t head = 2 + 4 * static_cast<std::size_t>(Index(JointId::kHead));
  EXPECT_EQ(row[head + 3], "2");
  EXPECT_NE(row[head], "");
}

// A hand-edited or foreign stream with a confident null: read as NONE, counted.
TEST(FusedStreamTest, ReaderDemotesConfidentNullsToNone) {
  const FusedSession session = OneBodySession(3);
  const std::string text = EditLine(session, 2, [](Json& l) {
    l["bodies"][0]["position_mm"][7] = {nullptr, 1.0, 2.0};
    l["bodies"][0]["confidence"][7] = 2;
  });
  std::vector<std::string> warnings;
  StatusOr<FusedSession> back = ParseFusedStream(text, "f.jsonl", {}, &warnings);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->frames[1].bodies[0].joints[7].confidence, Confidence::kNone);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0],
            "f.jsonl: joints with a confidence but a null position: 1 joint sample set to NONE (first: frame "
            "1 (line "
            "3) at " +
                std::to_string(session.frames[1].timestamp.count()) + " us, person 0, " +
                std::string(JointName(JointFromIndex(7))) + ")");
  EXPECT_FALSE(ParseFusedStream(text, "f.jsonl", FusedStreamReadOptions{.strict = true}).ok());
}

// The reproduction of issue 11: negative and swapped (backwards) timestamps used to be accepted.
TEST(FusedStreamTest, NegativeAndBackwardsTimestampsAreDropped) {
  const FusedSession session = OneBodySession(6);  // 800222 + 33333 f
  // Swap frames 2 and 3 (lines 4 and 5) and make frame 5 (line 7) negative.
  std::vector<std::string> lines = Lines(FusedSessionToJsonLines(session));
  std::swap(lines[3], lines[4]);
  Json last = Json::parse(lines[6]);
  last["timestamp_us"] = -5;
  lines[6] = last.dump();
  std::string text;
  for (const std::string& line : lines) text += line + "\n";

  std::vector<std::string> warnings;
  StatusOr<FusedSession> back = ParseFusedStream(text, "f.jsonl", {}, &warnings);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->frames.size(), 4u);
  const auto t = [&](int f) { return session.frames[f].timestamp; };
  EXPECT_EQ(back->frames[0].timestamp, t(0));
  EXPECT_EQ(back->frames[1].timestamp, t(1));
  EXPECT_EQ(back->frames[2].timestamp,
            t(3));  // the frame that jumped ahead is kept, the one after it dropped
  EXPECT_EQ(back->frames[3].timestamp, t(4));
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_EQ(warnings[0], "f.jsonl: negative timestamps: 1 frame dropped (first: frame 5 (line 7) at -5 us)");
  EXPECT_EQ(warnings[1],
            "f.jsonl: timestamps not increasing: 1 frame dropped (first: frame 3 (line 5) at " +
                std::to_string(t(2).count()) + " us, after " + std::to_string(t(3).count()) + " us)");

  // Equal timestamps: the later frame is dropped.
  std::vector<std::string> repeated = Lines(FusedSessionToJsonLines(session));
  repeated[3] = repeated[2];
  text.clear();
  for (const std::string& line : repeated) text += line + "\n";
  warnings.clear();
  back = ParseFusedStream(text, "f.jsonl", {}, &warnings);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->frames.size(), 5u);
  EXPECT_THAT(warnings,
              ::testing::ElementsAre(HasSubstr("timestamps not increasing: 1 frame dropped (first: frame 2 "
                                               "(line 4)")));

  // Strict: an error naming the file, line and count; the default ParseFusedStream(text, name) drops silently
  // for callers that pass no warnings vector.
  const StatusOr<FusedSession> strict =
      ParseFusedStream(text, "f.jsonl", FusedStreamReadOptions{.strict = true});
  EXPECT_EQ(strict.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(
      strict.status().message(),
      HasSubstr("f.jsonl: impossible frames (strict): timestamps not increasing: 1 frame dropped (first: "
                "frame 2 (line 4)"));
  EXPECT_TRUE(
      ParseFusedStream(FusedSessionToJsonLines(session), "f.jsonl", FusedStreamReadOptions{.strict = true})
          .ok());
}

// The frame-by-frame reader keeps, drops and warns exactly as ParseFusedStream, on a file with swapped,
// negative frames, a blank line and CRLF line ends.
TEST(FusedStreamReaderTest, SameFramesAndWarningsAsTheWholeFileParser) {
  FusedSession session = MakeSession(40, 9);
  session.frames[7].bodies.emplace_back();
  session.frames[7].bodies.back().joints[4].confidence = Confidence::kMedium;
  session.frames[7].bodies.back().joints[4].position_mm.x() = std::numeric_limits<float>::quiet_NaN();
  std::vector<std::string> lines = Lines(FusedSessionToJsonLines(session));
  std::swap(lines[10], lines[11]);
  Json negative = Json::parse(lines[20]);
  negative["timestamp_us"] = -1;
  lines[20] = negative.dump();
  std::string text;
  for (std::size_t i = 0; i < lines.size(); ++i)
    text += lines[i] + (i % 3 == 0 ? "\r\n" : "\n") + (i == 5 ? "\n" : "");
  const fs::path path =
      fs::temp_directory_path() / ("kinmocap_fused_reader_" + std::to_string(::getpid()) + ".jsonl");
  ASSERT_TRUE(WriteFileAtomically(path, text).ok());

  std::vector<std::string> whole_warnings, reader_warnings;
  StatusOr<FusedSession> whole = ParseFusedStream(text, path.string(), {}, &whole_warnings);
  ASSERT_TRUE(whole.ok()) << whole.status().ToString();
  StatusOr<FusedStreamReader> reader = FusedStreamReader::Open(path, {}, &reader_warnings);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  EXPECT_EQ(reader_warnings, whole_warnings);
  EXPECT_EQ(whole_warnings.size(), 2u);  // negative, not increasing (the writer wrote the null joint as NONE)
  EXPECT_EQ(reader->device_serials(), whole->device_serials);
  EXPECT_EQ(reader->frames_kept(), whole->frames.size());
  FusedSession streamed{whole->device_serials, {}};
  FusedFrame frame;
  while (true) {
    StatusOr<bool> more = reader->Next(&frame);
    ASSERT_TRUE(more.ok()) << more.status().ToString();
    if (!*more) break;
    streamed.frames.push_back(frame);
  }
  EXPECT_EQ(FusedSessionToJsonLines(streamed), FusedSessionToJsonLines(*whole));

  // Strict and damaged files fail in Open with ParseFusedStream's message.
  StatusOr<FusedStreamReader> strict = FusedStreamReader::Open(path, FusedStreamReadOptions{.strict = true});
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.status().message(),
            ParseFusedStream(text, path.string(), FusedStreamReadOptions{.strict = true}).status().message());
  ASSERT_TRUE(WriteFileAtomically(path, text.substr(0, text.size() / 2)).ok());
  StatusOr<FusedStreamReader> truncated = FusedStreamReader::Open(path);
  ASSERT_FALSE(truncated.ok());
  EXPECT_EQ(truncated.status().message(),
            ParseFusedStream(text.substr(0, text.size() / 2), path.string()).status().message());
  fs::remove(path);
  EXPECT_EQ(FusedStreamReader::Open(path).status().code(), StatusCode::kNotFound);
}

TEST(FusedStreamTest, EmptySessionAndBlankLines) {
  FusedSession empty;
  StatusOr<FusedSession> back = ParseFusedStream(FusedSessionToJsonLines(empty), "e.jsonl");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(back->frames.empty());
  EXPECT_TRUE(back->device_serials.empty());

  // CRLF line ends and blank lines are tolerated.
  const FusedSession session = MakeSession(3, 4);
  std::string crlf;
  for (const std::string& line : Lines(FusedSessionToJsonLines(session))) crlf += line + "\r\n\r\n";
  back = ParseFusedStream(crlf, "crlf.jsonl");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameSession(session, *back);

  EXPECT_THAT(ParseFusedStream("", "e.jsonl").status().message(), HasSubstr("e.jsonl: empty file"));
}

TEST(FusedStreamTest, TruncatedFileDetectedByFrameCount) {
  const FusedSession session = MakeSession(5, 6);
  const std::vector<std::string> lines = Lines(FusedSessionToJsonLines(session));
  std::string cut;
  for (int i = 0; i < 4; ++i) cut += lines[i] + "\n";
  StatusOr<FusedSession> result = ParseFusedStream(cut, "cut.jsonl");
  EXPECT_EQ(result.status().code(), StatusCode::kOutOfRange);
  EXPECT_THAT(result.status().message(),
              HasSubstr("cut.jsonl: header says 5 frames, found 3: file is truncated"));

  // Cut inside a line: a JSON error naming the line.
  cut += lines[4].substr(0, lines[4].size() / 2);
  result = ParseFusedStream(cut, "cut.jsonl");
  EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(result.status().message(), HasSubstr("cut.jsonl:5: invalid JSON"));

  // Without frame_count (a streaming writer), a shorter file is accepted.
  const std::string no_count = EditLine(session, 0, [](Json& header) { header.erase("frame_count"); });
  const std::vector<std::string> no_count_lines = Lines(no_count);
  result = ParseFusedStream(no_count_lines[0] + "\n" + no_count_lines[1] + "\n", "s.jsonl");
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->frames.size(), 1u);
}

struct ErrorCase {
  std::string name;
  std::size_t line;  // 0 = header
  std::function<void(Json&)> edit;
  std::string expected;
};

TEST(FusedStreamTest, MalformedLinesNameLineAndKey) {
  const FusedSession session = OneBodySession(3);
  const std::vector<ErrorCase> cases = {
      {"31 joint names",
       0,
       [](Json& h) { h["joint_names"].erase(31); },
       "f.jsonl:1: joint_names: expected the 32 Azure Kinect joint names in SDK order, got 31 names"},
      {"wrong joint name",
       0,
       [](Json& h) { h["joint_names"][3] = "NECK_X"; },
       "f.jsonl:1: joint_names[3]: expected NECK, got \"NECK_X\""},
      {"wrong format", 0, [](Json& h) { h["format"] = "x"; }, "f.jsonl:1: not a kinmocap fused stream"},
      {"wrong frame",
       0,
       [](Json& h) { h["frame"] = "world"; },
       "f.jsonl:1: frame: expected \"master_color\""},
      {"wrong units", 0, [](Json& h) { h["units"] = "m"; }, "f.jsonl:1: units: expected \"mm\""},
      {"serials not strings",
       0,
       [](Json& h) {
         h["device_serials"] = {1, 2};
       },
       "f.jsonl:1: device_serials: expected an array of strings"},
      {"31 positions",
       2,
       [](Json& l) { l["bodies"][0]["position_mm"].erase(0); },
       "f.jsonl:3: bodies[0].position_mm: expected 32 [x, y, z] (one per joint), got 31 values"},
      {"33 confidences",
       1,
       [](Json& l) { l["bodies"][0]["confidence"].push_back(1); },
       "f.jsonl:2: bodies[0].confidence: expected 32 integers 0..3 (one per joint), got 33 values"},
      {"confidence 4",
       1,
       [](Json& l) { l["bodies"][0]["confidence"][6] = 4; },
       "f.jsonl:2: bodies[0].confidence[6]: expected an integer 0..3, got 4"},
      {"position pair",
       1,
       [](Json& l) {
         l["bodies"][0]["position_mm"][9] = {1.0, 2.0};
       },
       "f.jsonl:2: bodies[0].position_mm[9]: expected [x, y, z] numbers"},
      {"orientation string",
       1,
       [](Json& l) { l["bodies"][0]["orientation_wxyz"][2][0] = "1"; },
       "f.jsonl:2: bodies[0].orientation_wxyz[2]: expected [w, x, y, z] numbers"},
      {"device 3 of 3",
       1,
       [](Json& l) {
         l["bodies"][0]["contributing_devices"][0] = {0, 3};
       },
       "f.jsonl:2: bodies[0].contributing_devices[0]: expected device indices 0..2 (device_serials), got 3"},
      {"rejected not list",
       1,
       [](Json& l) { l["bodies"][0]["rejected_devices"][0] = 1; },
       "f.jsonl:2: bodies[0].rejected_devices[0]: expected an array of device indices"},
      {"negative sigma",
       1,
       [](Json& l) { l["bodies"][0]["sigma_mm"][0] = -1.0; },
       "f.jsonl:2: bodies[0].sigma_mm[0]: expected a non-negative number"},
      {"predicted int",
       1,
       [](Json& l) { l["bodies"][0]["predicted"][0] = 1; },
       "f.jsonl:2: bodies[0].predicted[0]: expected true or false"},
      {"person id negative",
       1,
       [](Json& l) { l["bodies"][0]["person_id"] = -1; },
       "f.jsonl:2: bodies[0].person_id: expected an integer"},
      {"missing sigma",
       1,
       [](Json& l) { l["bodies"][0].erase("sigma_mm"); },
       "f.jsonl:2: bodies[0].sigma_mm: missing"},
      {"missing timestamp", 3, [](Json& l) { l.erase("timestamp_us"); }, "f.jsonl:4: timestamp_us: missing"},
      {"float timestamp",
       3,
       [](Json& l) { l["timestamp_us"] = 1.5; },
       "f.jsonl:4: timestamp_us: expected an integer"},
      {"present device 5",
       3,
       [](Json& l) { l["devices_present"] = {5}; },
       "f.jsonl:4: devices_present: expected device indices 0..2"},
      {"bodies object",
       3,
       [](Json& l) { l["bodies"] = Json::object(); },
       "f.jsonl:4: bodies: expected an array"},
      {"frame not object", 2, [](Json& l) { l = Json::array(); }, "f.jsonl:3: expected a JSON object"},
  };
  for (const ErrorCase& c : cases) {
    const StatusOr<FusedSession> result = ParseFusedStream(EditLine(session, c.line, c.edit), "f.jsonl");
    ASSERT_FALSE(result.ok()) << c.name;
    EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(result.status().message(), HasSubstr(c.expected)) << c.name;
  }

  const StatusOr<FusedSession> version =
      ParseFusedStream(EditLine(session, 0, [](Json& h) { h["format_version"] = 9; }), "f.jsonl");
  EXPECT_EQ(version.status().code(), StatusCode::kUnimplemented);
  EXPECT_THAT(version.status().message(), HasSubstr("f.jsonl:1: format_version: version 9 is not supported"));

  // A frame line before any header.
  const std::vector<std::string> lines = Lines(FusedSessionToJsonLines(session));
  EXPECT_THAT(ParseFusedStream(lines[1] + "\n", "f.jsonl").status().message(),
              HasSubstr("f.jsonl:1: not a kinmocap fused stream"));
}

TEST(FusedStreamTest, ValidateRejectsMasksBeyondSerials) {
  FusedSession session = OneBodySession(2);
  ASSERT_TRUE(ValidateFusedSession(session).ok());
  session.frames[1].bodies[0].joints[3].rejected_devices = 0b1000;
  Status status = ValidateFusedSession(session);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(),
              HasSubstr("frame 1 body 0 joint NECK: device mask names a device beyond the 3"));
  session = OneBodySession(2);
  session.frames[0].devices_present = 0b10000;
  EXPECT_THAT(ValidateFusedSession(session).message(), HasSubstr("frame 0: devices_present"));
  session = OneBodySession(2);
  session.frames[0].bodies[0].joints[0].confidence = static_cast<Confidence>(5);
  EXPECT_THAT(ValidateFusedSession(session).message(), HasSubstr("joint PELVIS: confidence 5 not in 0..3"));
  session = OneBodySession(1);
  session.device_serials.resize(33, "x");
  EXPECT_THAT(ValidateFusedSession(session).message(), HasSubstr("33 devices, at most 32"));
}

TEST(FusedCsvTest, Nominal) {
  FusedSession session = OneBodySession(4);
  session.frames[2].bodies.clear();  // a set without anybody still gets a row
  session.frames[3].bodies.push_back(session.frames[3].bodies[0]);
  session.frames[3].bodies[1].person_id = 9;
  const std::string csv = FusedSessionToCsv(session);
  const std::vector<std::string> lines = Lines(csv);
  ASSERT_EQ(lines.size(), 2u + 5u);  // comment, header, 1 + 1 + 1 + 2 rows
  EXPECT_EQ(lines[0].rfind("# kinmocap fused CSV v1;", 0), 0u);
  EXPECT_THAT(lines[0], HasSubstr("mm"));
  EXPECT_THAT(lines[0], HasSubstr("master colour camera frame"));
  EXPECT_THAT(lines[0], HasSubstr("quaternion order w,x,y,z"));

  const std::vector<std::string> header = Split(lines[1]);
  ASSERT_EQ(header.size(), 2u + 4u * 32u);
  EXPECT_EQ(header[0], "timestamp_us");
  EXPECT_EQ(header[1], "person_id");
  EXPECT_EQ(header[2], "PELVIS_x");
  EXPECT_EQ(header[5], "PELVIS_c");
  EXPECT_EQ(header[6], "SPINE_NAVEL_x");
  EXPECT_EQ(header.back(), "EAR_RIGHT_c");

  for (std::size_t row = 2; row < lines.size(); ++row) {
    EXPECT_EQ(Split(lines[row]).size(), header.size()) << "row " << row;
  }
  // Row values match the session; NONE joints have empty x, y, z and c = 0.
  const FusedBody& body = session.frames[0].bodies[0];
  int observed = 0;
  for (const FusedJoint& joint : body.joints) observed += joint.confidence != Confidence::kNone ? 1 : 0;
  ASSERT_GT(observed, 10);
  const std::vector<std::string> first = Split(lines[2]);
  EXPECT_EQ(first[0], std::to_string(session.frames[0].timestamp.count()));
  EXPECT_EQ(first[1], "0");
  for (int j = 0; j < kNumJoints; ++j) {
    const FusedJoint& joint = body.joints[j];
    const std::size_t column = 2 + 4 * static_cast<std::size_t>(j);
    EXPECT_EQ(first[column + 3], std::to_string(static_cast<int>(joint.confidence)));
    if (joint.confidence == Confidence::kNone) {
      EXPECT_EQ(first[column], "");
      EXPECT_EQ(first[column + 2], "");
    } else {
      for (int i = 0; i < 3; ++i)
        EXPECT_TRUE(Near(joint.position_mm[i], std::stof(first[column + i]), kMmStep)) << j;
    }
  }
  const std::vector<std::string> empty_set = Split(lines[4]);
  EXPECT_EQ(empty_set[0], std::to_string(session.frames[2].timestamp.count()));
  EXPECT_EQ(empty_set[1], "");
  EXPECT_EQ(empty_set[5], "0");
  EXPECT_EQ(Split(lines[6])[1], "9");
}

TEST(FusedCsvTest, OrientationColumnsAndNoComment) {
  FusedSession session = OneBodySession(1);
  FusedJoint& joint = session.frames[0].bodies[0].joints[0];
  joint.confidence = Confidence::kLow;
  joint.orientation = Eigen::Quaternionf(0.5f, 0.25f, -0.75f, 0.125f);
  const FusedCsvOptions options{.include_orientation = true, .include_comment_line = false};
  const std::vector<std::string> lines = Lines(FusedSessionToCsv(session, options));
  ASSERT_EQ(lines.size(), 2u);
  const std::vector<std::string> header = Split(lines[0]);
  ASSERT_EQ(header.size(), 2u + 8u * 32u);
  EXPECT_EQ(header[5], "PELVIS_c");
  EXPECT_EQ(header[6], "PELVIS_qw");
  EXPECT_EQ(header[9], "PELVIS_qz");
  const std::vector<std::string> row = Split(lines[1]);
  ASSERT_EQ(row.size(), header.size());
  EXPECT_EQ(row[5], "1");
  EXPECT_EQ(row[6], "0.5");
  EXPECT_EQ(row[7], "0.25");
  EXPECT_EQ(row[8], "-0.75");
  EXPECT_EQ(row[9], "0.125");
}

TEST(FusedStreamTest, FileRoundTripAndRefusals) {
  const fs::path dir = fs::temp_directory_path() / ("kinmocap_fused_stream_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  ASSERT_TRUE(EnsureDirectory(dir).ok());
  const FusedSession session = MakeSession(20, 7);
  ASSERT_TRUE(WriteFusedStream(dir / "fused.jsonl", session).ok());
  ASSERT_TRUE(WriteFusedCsv(dir / "fused.csv", session).ok());
  StatusOr<FusedSession> back = ReadFusedStream(dir / "fused.jsonl");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameSession(session, *back);
  EXPECT_EQ(*ReadFileToString(dir / "fused.csv"), FusedSessionToCsv(session));

  FusedSession bad = OneBodySession(1);
  bad.frames[0].bodies[0].joints[0].contributing_devices = 0b1000;
  const Status status = WriteFusedStream(dir / "bad.jsonl", bad);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr((dir / "bad.jsonl").string()));
  EXPECT_FALSE(fs::exists(dir / "bad.jsonl"));
  EXPECT_FALSE(WriteFusedCsv(dir / "bad.csv", bad).ok());
  EXPECT_FALSE(fs::exists(dir / "bad.csv"));

  const StatusOr<FusedSession> missing = ReadFusedStream(dir / "none.jsonl");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  ASSERT_TRUE(WriteFileAtomically(dir / "garbage.jsonl", "{\"format\": \"kinmocap fused stream\"").ok());
  EXPECT_THAT(ReadFusedStream(dir / "garbage.jsonl").status().message(),
              HasSubstr((dir / "garbage.jsonl").string() + ":1: invalid JSON"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace kinmocap
