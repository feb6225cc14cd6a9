#include "kinmocap/io/k4abt_csv_reader.h"

#include "kinmocap/camera/stream_sanitizer.h"
#include "kinmocap/io/file_util.h"

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <random>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

using ::testing::HasSubstr;

const std::filesystem::path kDataDir =
    std::filesystem::path(KINMOCAP_TEST_DATA_DIR) / "pymocapviewer-azure-vicon";

std::string ReadOrDie(const std::filesystem::path& path) {
  StatusOr<std::string> text = ReadFileToString(path);
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  return text.ok() ? *text : std::string();
}

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t nl = text.find('\n', start);
    if (nl == std::string::npos) nl = text.size();
    lines.push_back(text.substr(start, nl - start));
    start = nl + 1;
  }
  return lines;
}

std::string JoinLines(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& line : lines) out += line + "\n";
  return out;
}

std::vector<std::string> SplitCells(const std::string& line) {
  std::vector<std::string> cells;
  std::size_t start = 0;
  while (true) {
    const std::size_t semi = line.find(';', start);
    cells.push_back(line.substr(start, semi == std::string::npos ? std::string::npos : semi - start));
    if (semi == std::string::npos) break;
    start = semi + 1;
  }
  return cells;
}

std::string JoinCells(const std::vector<std::string>& cells) {
  std::string out;
  for (std::size_t i = 0; i < cells.size(); ++i) out += (i ? ";" : "") + cells[i];
  return out;
}

// Column index of "<JOINT> (<axis>)" in the positions layout: 2 + 4 * joint + axis.
int PositionsColumn(JointId joint, int axis) { return 2 + 4 * Index(joint) + axis; }

class RealCsv : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    positions_ = new std::string(ReadOrDie(kDataDir / "azure_positions.csv"));
    orientations_ = new std::string(ReadOrDie(kDataDir / "azure_orientations.csv"));
  }
  static void TearDownTestSuite() {
    delete positions_;
    delete orientations_;
  }
  static std::string* positions_;
  static std::string* orientations_;
};
std::string* RealCsv::positions_ = nullptr;
std::string* RealCsv::orientations_ = nullptr;

TEST_F(RealCsv, Nominal) {
  const StatusOr<DeviceStream> stream = ReadK4abtCsv(kDataDir / "azure_positions.csv");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  ASSERT_EQ(stream->frames.size(), 1105u);
  EXPECT_EQ(stream->frames.front().device_timestamp.count(), 333500);
  EXPECT_EQ(stream->frames.back().device_timestamp.count(), 37133555);
  EXPECT_DOUBLE_EQ(stream->info.fps, 30.0);
  std::array<int, kNumConfidenceLevels> histogram{};
  float pelvis_z_min = 1e9f;
  float pelvis_z_max = -1e9f;
  for (std::size_t i = 0; i < stream->frames.size(); ++i) {
    const BodyFrame& frame = stream->frames[i];
    ASSERT_EQ(frame.bodies.size(), 1u) << "frame " << i;
    EXPECT_EQ(frame.bodies[0].id, 1u);
    if (i > 0) {
      EXPECT_GT(frame.device_timestamp, stream->frames[i - 1].device_timestamp);
    }
    for (const Joint& joint : frame.bodies[0].joints) {
      ++histogram[static_cast<int>(joint.confidence)];
      EXPECT_NEAR(joint.orientation.norm(), 1.0f, 1e-5f);
    }
    const float z = frame.bodies[0].joint(JointId::kPelvis).position_mm.z();
    pelvis_z_min = std::min(pelvis_z_min, z);
    pelvis_z_max = std::max(pelvis_z_max, z);
  }
  EXPECT_EQ(histogram[static_cast<int>(Confidence::kMedium)], 33530);
  EXPECT_EQ(histogram[static_cast<int>(Confidence::kLow)], 1298);
  EXPECT_EQ(histogram[static_cast<int>(Confidence::kNone)], 532);
  EXPECT_EQ(histogram[static_cast<int>(Confidence::kHigh)], 0);
  EXPECT_GE(pelvis_z_min, 2200.0f);
  EXPECT_LE(pelvis_z_max, 2500.0f);
  // First cells of the file: PELVIS 2;44.451725;85.544258;2215.282715, PELVIS (w) 0.405011.
  const Joint& pelvis = stream->frames[0].bodies[0].joint(JointId::kPelvis);
  EXPECT_FLOAT_EQ(pelvis.position_mm.x(), 44.451725f);
  EXPECT_FLOAT_EQ(pelvis.position_mm.y(), 85.544258f);
  EXPECT_FLOAT_EQ(pelvis.position_mm.z(), 2215.282715f);
  EXPECT_NEAR(pelvis.orientation.w(), 0.405011f, 1e-5f);
  EXPECT_NEAR(pelvis.orientation.x(), -0.381068f, 1e-5f);
  // The sibling orientations file was found and every body matched a line.
  EXPECT_THAT(stream->info.notes, ::testing::Contains(HasSubstr("no device metadata")));
  for (const std::string& note : stream->info.notes) {
    EXPECT_THAT(note, ::testing::Not(HasSubstr("identity")));
    EXPECT_THAT(note, ::testing::Not(HasSubstr("ignored")));
  }
  EXPECT_THAT(stream->info.source, HasSubstr("azure_positions.csv"));
}

TEST(K4abtCsv, SiblingPath) {
  EXPECT_EQ(K4abtOrientationsSiblingPath("take/azure_positions.csv"),
            std::filesystem::path("take/azure_orientations.csv"));
  EXPECT_EQ(K4abtOrientationsSiblingPath("skeleton/positions_3d.csv"),
            std::filesystem::path("skeleton/orientations_3d.csv"));
  EXPECT_EQ(K4abtOrientationsSiblingPath("positions/joints.csv"), std::nullopt);
}

TEST_F(RealCsv, WithoutOrientationsGivesIdentityAndANote) {
  const StatusOr<DeviceStream> stream = ParseK4abtCsv(*positions_, std::nullopt, "azure_positions.csv");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  EXPECT_EQ(stream->frames.size(), 1105u);
  EXPECT_TRUE(stream->frames[10]
                  .bodies[0]
                  .joint(JointId::kNeck)
                  .orientation.isApprox(Eigen::Quaternionf::Identity()));
  EXPECT_THAT(stream->info.notes, ::testing::Contains(HasSubstr("no orientations file")));
}

TEST_F(RealCsv, ExplicitOrientationsPath) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "kinmocap_k4abt_csv_test";
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(WriteFileAtomically(dir / "cam1.csv", *positions_).ok());
  ASSERT_TRUE(WriteFileAtomically(dir / "cam1_quat.csv", *orientations_).ok());
  // No "positions" in the name: no sibling, so no orientations unless given.
  StatusOr<DeviceStream> stream = ReadK4abtCsv(dir / "cam1.csv");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  EXPECT_THAT(stream->info.notes, ::testing::Contains(HasSubstr("no orientations file")));
  stream = ReadK4abtCsv(dir / "cam1.csv", dir / "cam1_quat.csv");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  EXPECT_NEAR(stream->frames[0].bodies[0].joint(JointId::kPelvis).orientation.w(), 0.405011f, 1e-5f);
  // A named orientations file that does not exist is an error naming it.
  stream = ReadK4abtCsv(dir / "cam1.csv", dir / "missing_orientations.csv");
  ASSERT_FALSE(stream.ok());
  EXPECT_EQ(stream.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(stream.status().message(), HasSubstr("missing_orientations.csv"));
  std::filesystem::remove_all(dir);
}

TEST_F(RealCsv, FormatRoundTrip) {
  const StatusOr<DeviceStream> original = ParseK4abtCsv(*positions_, *orientations_, "azure_positions.csv");
  ASSERT_TRUE(original.ok());
  const K4abtCsvText text = FormatK4abtCsv(*original);
  // The writer reproduces the extractor's header exactly.
  EXPECT_EQ(SplitLines(text.positions)[0] + "\r", SplitLines(*positions_)[0]);
  EXPECT_EQ(SplitLines(text.orientations)[0] + "\r", SplitLines(*orientations_)[0]);
  const StatusOr<DeviceStream> back = ParseK4abtCsv(text.positions, text.orientations, "rewritten");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->frames.size(), original->frames.size());
  for (std::size_t i = 0; i < back->frames.size(); ++i) {
    ASSERT_EQ(back->frames[i].device_timestamp, original->frames[i].device_timestamp);
    ASSERT_EQ(back->frames[i].bodies.size(), 1u);
    for (int j = 0; j < kNumJoints; ++j) {
      const Joint& a = original->frames[i].bodies[0].joints[j];
      const Joint& b = back->frames[i].bodies[0].joints[j];
      EXPECT_EQ(a.confidence, b.confidence);
      EXPECT_LT((a.position_mm - b.position_mm).norm(), 1e-3f);
      EXPECT_LT(a.orientation.angularDistance(b.orientation), 1e-4f);
    }
  }
}

DeviceStream MakeSmallStream() {
  DeviceStream stream;
  for (int f = 0; f < 4; ++f) {
    BodyFrame& frame = stream.frames.emplace_back();
    frame.device_timestamp = std::chrono::microseconds(1000000 + 33333 * f);
    const int num_bodies = f == 1 ? 0 : (f == 2 ? 2 : 1);
    for (int b = 0; b < num_bodies; ++b) {
      Body& body = frame.bodies.emplace_back();
      body.id = 7 + b;
      for (int j = 0; j < kNumJoints; ++j) {
        body.joints[j].position_mm = Eigen::Vector3f(10.0f * j + b, -5.0f * f, 2000.0f + j);
        body.joints[j].confidence = ConfidenceFromInt((j + f + b) % 3).value();
        body.joints[j].orientation =
            Eigen::Quaternionf(Eigen::AngleAxisf(0.1f * j + 0.5f * b, Eigen::Vector3f::UnitY()));
      }
    }
  }
  return stream;
}

TEST(K4abtCsv, NoBodyLinesAndSeveralBodiesPerFrame) {
  const DeviceStream original = MakeSmallStream();
  const K4abtCsvText text = FormatK4abtCsv(original);
  // Frame 1 is a "-1" line in positions only; frame 2 has two lines with the same timestamp.
  EXPECT_EQ(SplitLines(text.positions).size(), 1u + 5u);
  EXPECT_EQ(SplitLines(text.orientations).size(), 1u + 4u);
  EXPECT_THAT(SplitLines(text.positions)[2], ::testing::StartsWith("1033333;-1;-1;-1;"));
  const StatusOr<DeviceStream> back = ParseK4abtCsv(text.positions, text.orientations, "small_positions.csv");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->frames.size(), 4u);
  EXPECT_EQ(back->frames[0].bodies.size(), 1u);
  EXPECT_EQ(back->frames[1].bodies.size(), 0u);
  EXPECT_EQ(back->frames[1].device_timestamp.count(), 1033333);
  ASSERT_EQ(back->frames[2].bodies.size(), 2u);
  EXPECT_EQ(back->frames[2].bodies[1].id, 8u);
  EXPECT_EQ(back->frames[2].bodies[1].joints[5].confidence,
            original.frames[2].bodies[1].joints[5].confidence);
  EXPECT_LT(back->frames[2].bodies[1].joints[5].orientation.angularDistance(
                original.frames[2].bodies[1].joints[5].orientation),
            1e-4f);
  EXPECT_THAT(back->info.notes, ::testing::Contains(HasSubstr("1 frames without a body")));
}

TEST(K4abtCsv, ColumnsAreFoundByNameAndExtraColumnsIgnored) {
  const DeviceStream original = MakeSmallStream();
  const K4abtCsvText text = FormatK4abtCsv(original);
  // Reverse the column order and append an unknown column.
  std::vector<std::string> lines = SplitLines(text.positions);
  for (std::string& line : lines) {
    std::vector<std::string> cells = SplitCells(line);
    std::reverse(cells.begin(), cells.end());
    cells.push_back(&line == &lines[0] ? "operator" : "anna");
    line = JoinCells(cells);
  }
  const StatusOr<DeviceStream> back = ParseK4abtCsv(JoinLines(lines), text.orientations, "shuffled.csv");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->frames.size(), 4u);
  EXPECT_EQ(back->frames[3].bodies[0].joints[31].position_mm,
            original.frames[3].bodies[0].joints[31].position_mm);
  EXPECT_EQ(back->frames[2].bodies[1].id, 8u);
}

TEST(K4abtCsv, OrientationLinesMatchedByTimestampAndId) {
  const DeviceStream original = MakeSmallStream();
  const K4abtCsvText text = FormatK4abtCsv(original);
  // Drop the second body's orientation line and move another one: matching is by (timestamp, id).
  std::vector<std::string> lines = SplitLines(text.orientations);
  ASSERT_EQ(lines.size(), 5u);  // header, f0, f2 b0, f2 b1, f3
  std::swap(lines[1], lines[4]);
  lines.erase(lines.begin() + 3);
  const StatusOr<DeviceStream> back = ParseK4abtCsv(text.positions, JoinLines(lines), "small_positions.csv");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_LT(back->frames[0].bodies[0].joints[9].orientation.angularDistance(
                original.frames[0].bodies[0].joints[9].orientation),
            1e-4f);
  EXPECT_LT(back->frames[3].bodies[0].joints[9].orientation.angularDistance(
                original.frames[3].bodies[0].joints[9].orientation),
            1e-4f);
  EXPECT_TRUE(back->frames[2].bodies[1].joints[9].orientation.isApprox(Eigen::Quaternionf::Identity()));
  EXPECT_THAT(back->info.notes,
              ::testing::Contains(HasSubstr("1 bodies without a line in 'small_orientations.csv'")));
}

TEST(K4abtCsv, AQuaternionWhoseSquaredNormOverflowsAFloatIsStillNormalized) {
  // Found by fuzz/k4abt_csv_fuzzer.cc: a finite component of 4.4e33 made the float norm infinite, and the
  // quaternion was kept unnormalized.
  const DeviceStream original = MakeSmallStream();
  const K4abtCsvText text = FormatK4abtCsv(original);
  std::vector<std::string> lines = SplitLines(text.orientations);
  std::vector<std::string> cells = SplitCells(lines[1]);
  cells[2 + 4 * 5 + 3] = "4444444444444444444444444444444444.0";  // joint 5, z
  lines[1] = JoinCells(cells);
  const StatusOr<DeviceStream> back = ParseK4abtCsv(text.positions, JoinLines(lines), "small_positions.csv");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  const Eigen::Quaternionf& q = back->frames[0].bodies[0].joints[5].orientation;
  EXPECT_NEAR(q.norm(), 1.0f, 1e-6f);
  EXPECT_NEAR(std::abs(q.z()), 1.0f, 1e-6f);
}

// ---- bad input: one clear error naming file, line and column; never a crash ----

Status ParsePositions(const std::string& text) {
  return ParseK4abtCsv(text, std::nullopt, "azure_positions.csv").status();
}

TEST_F(RealCsv, MissingColumn) {
  std::vector<std::string> lines = SplitLines(*positions_);
  const int column = PositionsColumn(JointId::kKneeLeft, 1);
  for (std::string& line : lines) {
    std::vector<std::string> cells = SplitCells(line);
    cells.erase(cells.begin() + column);
    line = JoinCells(cells);
  }
  const Status status = ParsePositions(JoinLines(lines));
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(), "azure_positions.csv:1: missing column 'KNEE_LEFT (x)'");
}

TEST_F(RealCsv, NonNumericCell) {
  std::vector<std::string> lines = SplitLines(*positions_);
  std::vector<std::string> cells = SplitCells(lines[16]);  // line 17
  cells[PositionsColumn(JointId::kKneeLeft, 1)] = "abc";
  lines[16] = JoinCells(cells);
  const Status status = ParsePositions(JoinLines(lines));
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(), "azure_positions.csv:17: column 'KNEE_LEFT (x)': not a number: 'abc'");
}

TEST_F(RealCsv, BadCellsOfEveryKind) {
  struct Case {
    int column;
    std::string value;
    std::string message;
  };
  const std::vector<Case> cases = {
      {0, "12.5", "azure_positions.csv:5: column 'timestamp': not an integer: '12.5'"},
      {1, "x", "azure_positions.csv:5: column 'body_idx': not an integer: 'x'"},
      {1, "-7", "azure_positions.csv:5: column 'body_idx': body id out of range: '-7'"},
      {PositionsColumn(JointId::kHead, 0),
       "7",
       "azure_positions.csv:5: column 'HEAD (c)': confidence not in 0..3: '7'"},
      {PositionsColumn(JointId::kHead, 3), "", "azure_positions.csv:5: column 'HEAD (z)': not a number: ''"},
      {PositionsColumn(JointId::kHead, 3),
       "nan",
       "azure_positions.csv:5: column 'HEAD (z)': not finite: 'nan'"},
      {PositionsColumn(JointId::kHead, 2),
       "1.5.3",
       "azure_positions.csv:5: column 'HEAD (y)': not a number: '1.5.3'"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> lines = SplitLines(*positions_);
    std::vector<std::string> cells = SplitCells(lines[4]);
    cells[c.column] = c.value;
    lines[4] = JoinCells(cells);
    const Status status = ParsePositions(JoinLines(lines));
    EXPECT_EQ(status.message(), c.message) << "value '" << c.value << "'";
  }
}

TEST_F(RealCsv, WrongColumnCount) {
  std::vector<std::string> lines = SplitLines(*positions_);
  std::vector<std::string> cells = SplitCells(lines[4]);
  cells.pop_back();
  lines[4] = JoinCells(cells);
  EXPECT_EQ(ParsePositions(JoinLines(lines)).message(),
            "azure_positions.csv:5: expected 130 columns, got 129");
  lines = SplitLines(*positions_);
  lines[7] += ";1;2";
  EXPECT_EQ(ParsePositions(JoinLines(lines)).message(),
            "azure_positions.csv:8: expected 130 columns, got 132");
}

TEST(K4abtCsv, EmptyFileAndHeaderOnly) {
  EXPECT_EQ(ParsePositions("").message(), "azure_positions.csv: empty file");
  EXPECT_EQ(ParsePositions("\r\n\n").message(), "azure_positions.csv: empty file");
  const K4abtCsvText text = FormatK4abtCsv(DeviceStream{});
  EXPECT_EQ(ParsePositions(text.positions).message(), "azure_positions.csv: no data lines after the header");
  // A header-only orientations file is fine when positions has data; an empty one is not.
  const K4abtCsvText small = FormatK4abtCsv(MakeSmallStream());
  EXPECT_TRUE(ParseK4abtCsv(small.positions, text.orientations, "a_positions.csv").ok());
  EXPECT_EQ(ParseK4abtCsv(small.positions, std::string_view(""), "a_positions.csv").status().message(),
            "a_orientations.csv: empty file");
}

TEST(K4abtCsv, HeaderErrors) {
  const K4abtCsvText text = FormatK4abtCsv(MakeSmallStream());
  std::vector<std::string> lines = SplitLines(text.positions);
  std::vector<std::string> header = SplitCells(lines[0]);
  // The orientations file given as positions: no (c) columns.
  EXPECT_EQ(ParsePositions(text.orientations).message(),
            "azure_positions.csv:1: missing column 'PELVIS (c)'");
  header[0] = "time";
  lines[0] = JoinCells(header);
  EXPECT_EQ(ParsePositions(JoinLines(lines)).message(), "azure_positions.csv:1: missing column 'timestamp'");
  header[0] = "timestamp";
  header[9] = "SPINE_NAVEL (y)";  // SPINE_NAVEL (z) -> a second SPINE_NAVEL (y)
  lines[0] = JoinCells(header);
  EXPECT_EQ(ParsePositions(JoinLines(lines)).message(),
            "azure_positions.csv:1: duplicate column 'SPINE_NAVEL (y)'");
}

TEST(K4abtCsv, OrientationErrorsNameTheOrientationsFile) {
  const K4abtCsvText text = FormatK4abtCsv(MakeSmallStream());
  std::vector<std::string> lines = SplitLines(text.orientations);
  std::vector<std::string> cells = SplitCells(lines[2]);
  cells[2 + 4 * Index(JointId::kNose) + 0] = "w?";
  lines[2] = JoinCells(cells);
  EXPECT_EQ(ParseK4abtCsv(text.positions, JoinLines(lines), "cam_positions.csv").status().message(),
            "cam_orientations.csv:3: column 'NOSE (w)': not a number: 'w?'");
  cells = SplitCells(SplitLines(text.orientations)[2]);
  for (int k = 0; k < 4; ++k) cells[2 + 4 * Index(JointId::kNose) + k] = std::string(1, '0');
  lines[2] = JoinCells(cells);
  // A zero quaternion is one impossible sample, not a broken file: it is read as it is and
  // SanitizeDeviceStream (run by LoadDeviceStream) makes that joint NONE.
  StatusOr<DeviceStream> stream = ParseK4abtCsv(text.positions, JoinLines(lines), "p.csv", "q.csv");
  ASSERT_TRUE(stream.ok()) << stream.status().ToString();
  EXPECT_EQ(stream->frames[2].bodies[0].joints[Index(JointId::kNose)].orientation.coeffs(),
            Eigen::Vector4f::Zero());
  StatusOr<SanitizeReport> report = SanitizeDeviceStream(&*stream, {});
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->orientations_dropped, 1);
  EXPECT_THAT(report->warnings,
              ::testing::ElementsAre(::testing::HasSubstr(
                  "1 joint sample dropped (first: frame 2 at 1066666 us, body 7, NOSE)")));
  EXPECT_EQ(stream->frames[2].bodies[0].joints[Index(JointId::kNose)].confidence, Confidence::kNone);
}

TEST(K4abtCsv, NoBodyLineMixedWithBodyLinesIsAnError) {
  const K4abtCsvText text = FormatK4abtCsv(MakeSmallStream());
  std::vector<std::string> lines = SplitLines(text.positions);
  std::vector<std::string> cells = SplitCells(lines[2]);  // the "-1" line of frame 1
  cells[0] = SplitCells(lines[1])[0];                     // same timestamp as frame 0
  lines[2] = JoinCells(cells);
  EXPECT_EQ(
      ParsePositions(JoinLines(lines)).message(),
      "azure_positions.csv:3: timestamp 1000000 has both a 'no body' line (body_idx -1) and body lines");
}

TEST_F(RealCsv, TruncatedAndCorruptedInputNeverCrashes) {
  // Cut the real file at many offsets and flip bytes: the parser returns OK or a clear error.
  std::mt19937 rng(12345);
  const std::string& text = *positions_;
  for (int trial = 0; trial < 60; ++trial) {
    const std::size_t cut = std::uniform_int_distribution<std::size_t>(0, text.size())(rng);
    const StatusOr<DeviceStream> stream =
        ParseK4abtCsv(std::string_view(text).substr(0, cut), std::nullopt, "cut.csv");
    if (!stream.ok()) {
      EXPECT_THAT(stream.status().message(), ::testing::StartsWith("cut.csv"));
    }
  }
  for (int trial = 0; trial < 60; ++trial) {
    std::string corrupted = text.substr(0, 40000);
    for (int k = 0; k < 5; ++k) {
      const std::size_t at = std::uniform_int_distribution<std::size_t>(0, corrupted.size() - 1)(rng);
      corrupted[at] = static_cast<char>(std::uniform_int_distribution<int>(0, 255)(rng));
    }
    const StatusOr<DeviceStream> stream = ParseK4abtCsv(corrupted, std::nullopt, "flipped.csv");
    if (!stream.ok()) {
      EXPECT_THAT(stream.status().message(), ::testing::StartsWith("flipped.csv"));
    }
  }
}

}  // namespace
}  // namespace kinmocap
