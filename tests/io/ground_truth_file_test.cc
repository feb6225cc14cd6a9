#include "kinmocap/io/ground_truth_file.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/sim/simulator.h"

#include <filesystem>
#include <fstream>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <random>
#include <sstream>
#include <string>
#include <vector>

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
  // A number beyond double's range is an error, not an exception (found by fuzz/ground_truth_fuzzer).
  EXPECT_THAT(parse_error(replace(json, "\"fps\": 30.0", "\"fps\": 3.7E94510471"), csv),
              HasSubstr("t.json: invalid JSON: [json.exception.out_of_range.406] number overflow"));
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

// --- reading for evaluation: ReadGroundTruthHeader and GroundTruthJointsReader ---

GroundTruth ShortDefaultTruth() {
  SimulatorOptions options = DefaultPreset();
  options.duration_s = 3.0;
  options.phases = {{"normal", 0.0, 1.0}, {"sub1_occluded", 1.0, 2.0}, {"master_light", 2.0, 3.0}};
  return Simulate(options).truth;
}

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

void WriteText(const std::filesystem::path& path, const std::string& text) {
  ASSERT_TRUE(WriteFileAtomically(path, text).ok()) << path;
}

// The header holds what ReadGroundTruth reads, bit for bit, and no samples.
void ExpectSameHeader(const GroundTruth& header, const GroundTruth& full) {
  EXPECT_TRUE(header.samples.empty());
  EXPECT_EQ(header.seed, full.seed);
  EXPECT_EQ(header.fps, full.fps);
  EXPECT_EQ(header.master_color_from_master_depth.rotation.coeffs(),
            full.master_color_from_master_depth.rotation.coeffs());
  EXPECT_EQ(header.master_color_from_master_depth.translation_mm,
            full.master_color_from_master_depth.translation_mm);
  ASSERT_EQ(header.devices.size(), full.devices.size());
  for (size_t d = 0; d < header.devices.size(); ++d) {
    const DeviceGroundTruth& a = header.devices[d];
    const DeviceGroundTruth& b = full.devices[d];
    EXPECT_EQ(a.serial, b.serial);
    EXPECT_EQ(a.role, b.role);
    EXPECT_EQ(a.world_from_device_depth.rotation.coeffs(), b.world_from_device_depth.rotation.coeffs());
    EXPECT_EQ(a.world_from_device_depth.translation_mm, b.world_from_device_depth.translation_mm);
    EXPECT_EQ(a.master_depth_from_device_depth.rotation.coeffs(),
              b.master_depth_from_device_depth.rotation.coeffs());
    EXPECT_EQ(a.master_depth_from_device_depth.translation_mm,
              b.master_depth_from_device_depth.translation_mm);
    EXPECT_EQ(a.depth_offset_mm, b.depth_offset_mm);
    EXPECT_EQ(a.depth_scale, b.depth_scale);
  }
  ASSERT_EQ(header.phases.size(), full.phases.size());
  for (size_t p = 0; p < header.phases.size(); ++p) {
    EXPECT_EQ(header.phases[p].name, full.phases[p].name);
    EXPECT_EQ(header.phases[p].start, full.phases[p].start);
    EXPECT_EQ(header.phases[p].end, full.phases[p].end);
  }
  ASSERT_EQ(header.people.size(), full.people.size());
  for (size_t p = 0; p < header.people.size(); ++p) {
    EXPECT_EQ(header.people[p].motion, full.people[p].motion);
    EXPECT_EQ(header.people[p].height_mm, full.people[p].height_mm);
  }
}

// Every row of the reader, or the first error.
StatusOr<std::vector<TruthJointsRow>> ReadAllRows(const std::filesystem::path& dir, int num_people) {
  KINMOCAP_ASSIGN_OR_RETURN(GroundTruthJointsReader reader, GroundTruthJointsReader::Open(dir, num_people));
  std::vector<TruthJointsRow> rows;
  for (;;) {
    TruthJointsRow row;
    KINMOCAP_ASSIGN_OR_RETURN(const bool more, reader.Next(&row));
    if (!more) break;
    rows.push_back(row);
  }
  return rows;
}

std::string ErrorOf(const StatusOr<std::vector<TruthJointsRow>>& rows) {
  EXPECT_FALSE(rows.ok());
  return rows.status().message();
}

std::string ErrorOf(const StatusOr<GroundTruth>& truth) {
  EXPECT_FALSE(truth.ok());
  return truth.status().message();
}

TEST(GroundTruthStreaming, HeaderAndRowsAreWhatReadGroundTruthReads) {
  for (const GroundTruth& truth : {ShortDefaultTruth(), SimulatedTruth()}) {
    const std::filesystem::path dir = CreateTestDir("streaming");
    ASSERT_TRUE(WriteGroundTruth(dir, truth).ok());
    const StatusOr<GroundTruth> full = ReadGroundTruth(dir);
    ASSERT_TRUE(full.ok()) << full.status().ToString();
    const StatusOr<GroundTruth> header = ReadGroundTruthHeader(dir);
    ASSERT_TRUE(header.ok()) << header.status().ToString();
    ExpectSameHeader(*header, *full);
    const int num_people = static_cast<int>(header->people.size());
    ASSERT_GE(num_people, 1);

    StatusOr<GroundTruthJointsReader> reader = GroundTruthJointsReader::Open(dir, num_people);
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    GroundTruthJointsReader moved = std::move(*reader);  // movable
    size_t count = 0;
    TruthJointsRow row;
    for (;;) {
      const StatusOr<bool> more = moved.Next(&row);
      ASSERT_TRUE(more.ok()) << more.status().ToString();
      if (!*more) break;
      ASSERT_LT(count, full->samples.size() * num_people);
      const size_t frame = count / num_people;
      EXPECT_EQ(row.frame_index, static_cast<int>(frame));
      EXPECT_EQ(row.person, static_cast<int>(count % num_people));
      EXPECT_EQ(row.master_timestamp, full->samples[frame].master_timestamp);
      for (int j = 0; j < kNumJoints; ++j) {
        EXPECT_EQ(row.joints_in_world_mm[j], full->samples[frame].joints_in_world_mm[row.person][j]);
      }
      ++count;
    }
    EXPECT_EQ(count, full->samples.size() * num_people);
    EXPECT_EQ(count, truth.samples.size() * num_people);
    const StatusOr<bool> again = moved.Next(&row);  // the end stays the end
    ASSERT_TRUE(again.ok());
    EXPECT_FALSE(*again);
    std::filesystem::remove_all(dir);
  }
}

TEST(GroundTruthStreaming, DamagedRowsAreErrorsNamingTheFileAndLine) {
  const GroundTruth truth = SimulatedTruth();  // 60 samples x 2 people
  const std::filesystem::path dir = CreateTestDir("damaged");
  ASSERT_TRUE(WriteGroundTruth(dir, truth).ok());
  const std::filesystem::path csv_path = dir / kGroundTruthJointsName;
  const std::string csv = ReadText(csv_path);
  const std::string name = csv_path.string();
  std::vector<std::string> lines;
  for (size_t pos = 0; pos < csv.size();) {
    const size_t end = csv.find('\n', pos);
    lines.push_back(csv.substr(pos, end - pos));
    pos = end + 1;
  }
  ASSERT_EQ(lines.size(), 121u);
  const auto joined = [](const std::vector<std::string>& parts) {
    std::string out;
    for (const std::string& part : parts) out += part + "\n";
    return out;
  };
  // The same message from both readers, and the reader has handed out the rows before the damage.
  const auto expect_same_error =
      [&](const std::string& text, const std::string& expected, size_t rows_before) {
        SCOPED_TRACE(expected);
        WriteText(csv_path, text);
        const std::string whole = ErrorOf(ReadGroundTruth(dir));
        EXPECT_THAT(whole, HasSubstr(expected));
        StatusOr<GroundTruthJointsReader> reader = GroundTruthJointsReader::Open(dir, 2);
        ASSERT_TRUE(reader.ok()) << reader.status().ToString();
        TruthJointsRow row;
        for (size_t k = 0; k < rows_before; ++k) {
          const StatusOr<bool> more = reader->Next(&row);
          ASSERT_TRUE(more.ok() && *more) << k;
        }
        const StatusOr<bool> failed = reader->Next(&row);
        ASSERT_FALSE(failed.ok());
        EXPECT_EQ(failed.status().message(), whole);
        EXPECT_EQ(failed.status().code(), StatusCode::kDataLoss);
      };

  std::vector<std::string> bad_number = lines;
  bad_number[40].replace(bad_number[40].rfind(',') + 1, 1, "x");  // line 41
  expect_same_error(joined(bad_number), name + ":41: field 99 is not a number", 39);
  std::vector<std::string> short_row = lines;
  short_row[70].erase(short_row[70].rfind(','));
  expect_same_error(joined(short_row), name + ":71: expected 99 fields, got 98", 69);
  std::vector<std::string> duplicate = lines;
  duplicate[51] = duplicate[50];
  expect_same_error(joined(duplicate), name + ":52: duplicate row for this frame and person", 50);
  std::vector<std::string> out_of_range = lines;
  out_of_range[10].replace(0, out_of_range[10].find(','), "60");
  expect_same_error(joined(out_of_range), name + ":11: frame or person index out of range", 9);
  std::vector<std::string> missing = lines;
  missing.erase(missing.begin() + 60);
  expect_same_error(joined(missing), name + ": expected 120 rows (samples x people), got 119", 119);
  expect_same_error("", name + ": empty file", 0);
  expect_same_error("a,b\n", name + ":1: expected the header", 0);
  // Blank lines and CRLF are read as ReadGroundTruth reads them.
  std::vector<std::string> crlf = lines;
  for (std::string& line : crlf) line += "\r";
  crlf.insert(crlf.begin() + 30, "");
  WriteText(csv_path, joined(crlf));
  ASSERT_TRUE(ReadGroundTruth(dir).ok());
  const StatusOr<std::vector<TruthJointsRow>> rows = ReadAllRows(dir, 2);
  ASSERT_TRUE(rows.ok()) << rows.status().ToString();
  EXPECT_EQ(rows->size(), 120u);

  // What only a reader that cannot sort needs: ReadGroundTruth takes these, the reader names the line.
  std::vector<std::string> swapped = lines;
  std::swap(swapped[20], swapped[30]);  // frames 9 and 14
  WriteText(csv_path, joined(swapped));
  EXPECT_TRUE(ReadGroundTruth(dir).ok());
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)),
              HasSubstr(name + ":22: rows must be in frame order (frame 10 after frame 14)"));
  // The timestamp field of line `k` (0 = the header) set to `text`.
  const auto with_timestamp = [&](std::vector<std::string> parts, size_t k, const std::string& text) {
    const size_t first = parts[k].find(',') + 1;
    parts[k].replace(first, parts[k].find(',', first) - first, text);
    return parts;
  };
  const auto timestamp_of = [](const std::string& line) {
    const size_t first = line.find(',') + 1;
    return line.substr(first, line.find(',', first) - first);
  };
  const std::string frame1_time = timestamp_of(lines[3]);
  WriteText(csv_path, joined(with_timestamp(lines, 3, "1" + frame1_time)));  // frame 1, person 0 later
  EXPECT_TRUE(ReadGroundTruth(dir).ok());
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)),
              HasSubstr(name + ":5: master_timestamp_us differs from the earlier row of frame 1"));
  WriteText(csv_path, joined(with_timestamp(with_timestamp(lines, 5, "-5"), 6, "-5")));  // frame 2 at -5 us
  EXPECT_TRUE(ReadGroundTruth(dir).ok());
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)),
              HasSubstr(name + ":6: master_timestamp_us goes back in time (-5 after " + frame1_time + ")"));
  std::filesystem::remove_all(dir);
}

TEST(GroundTruthStreaming, AClaimedSampleCountIsCheckedNotAllocated) {
  // A damaged header claiming 10^8 captures: the reader's duplicate check holds one bit per person of the
  // current frame (not 10^8 x people), reads every row and then names the shortfall.
  const GroundTruth truth = SimulatedTruth();  // 60 samples x 2 people
  const std::filesystem::path dir = CreateTestDir("claimed_samples");
  ASSERT_TRUE(WriteGroundTruth(dir, truth).ok());
  const std::filesystem::path json_path = dir / kGroundTruthJsonName;
  std::string json = ReadText(json_path);
  const std::string key = "\"num_samples\": 60";
  const std::size_t at = json.find(key);
  ASSERT_NE(at, std::string::npos);
  json.replace(at, key.size(), "\"num_samples\": 100000000");
  WriteText(json_path, json);
  const StatusOr<std::vector<TruthJointsRow>> rows = ReadAllRows(dir, 2);
  EXPECT_THAT(ErrorOf(rows), HasSubstr("expected 200000000 rows (samples x people), got 120"));
}

TEST(GroundTruthStreaming, AnEarlierFramesRowIsAnOrderError) {
  const GroundTruth truth = SimulatedTruth();
  const std::filesystem::path dir = CreateTestDir("order");
  ASSERT_TRUE(WriteGroundTruth(dir, truth).ok());
  const std::filesystem::path csv_path = dir / kGroundTruthJointsName;
  std::string csv = ReadText(csv_path);
  // Move the first data row (frame 0, person 0) to the end.
  const std::size_t first = csv.find('\n') + 1;
  const std::size_t second = csv.find('\n', first) + 1;
  const std::string row = csv.substr(first, second - first);
  csv.erase(first, second - first);
  csv += row;
  WriteText(csv_path, csv);
  EXPECT_TRUE(ReadGroundTruth(dir).ok());  // the whole-file parser does not need the order
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)),
              HasSubstr(":121: rows must be in frame order (frame 0 after frame 59)"));
}

TEST(GroundTruthStreaming, HeaderSkipsTheLabelTableButNotTheJsonSyntax) {
  const GroundTruth truth = SimulatedTruth();
  const std::filesystem::path dir = CreateTestDir("header");
  ASSERT_TRUE(WriteGroundTruth(dir, truth).ok());
  const std::filesystem::path json_path = dir / kGroundTruthJsonName;
  const std::string json = ReadText(json_path);
  const std::string name = json_path.string();
  auto replace = [](std::string text, const std::string& from, const std::string& to) {
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return text.replace(at, from.size(), to);
  };

  // A damaged label table (valid JSON): ReadGroundTruth refuses it, the header does not read it.
  WriteText(json_path, replace(json, "\"columns\": [\"frame\"", "\"columns\": [\"frames\""));
  EXPECT_THAT(ErrorOf(ReadGroundTruth(dir)), HasSubstr("labels.columns[0]"));
  const StatusOr<GroundTruth> header = ReadGroundTruthHeader(dir);
  ASSERT_TRUE(header.ok()) << header.status().ToString();
  EXPECT_EQ(header->devices.size(), truth.devices.size());
  EXPECT_EQ(header->people.size(), truth.people.size());
  WriteText(json_path, replace(json, "\"rows\": [", "\"rows\": [[1], "));
  EXPECT_FALSE(ReadGroundTruth(dir).ok());
  EXPECT_TRUE(ReadGroundTruthHeader(dir).ok());
  EXPECT_TRUE(ReadAllRows(dir, 2).ok());

  // Not JSON, or a damaged field it keeps: the same errors as ReadGroundTruth.
  const std::vector<std::string> damaged = {
      json.substr(0, json.size() / 2),                              // truncated in the label table
      replace(json, "\"rows\": [", "\"rows\": [,"),                 // a syntax error in the table
      replace(json, "\"fps\": 30.0", "\"fps\": \"x\""),             // fps: expected a number
      replace(json, "\"role\": \"MASTER\"", "\"role\": \"BOSS\""),  // unknown role
      replace(json, "\"rotation_wxyz\": [", "\"rotation_wxyz\": [7, "),
      replace(json, "\"num_samples\": 60", "\"num_samples\": -1"),
      replace(json, "\"format_version\": 1", "\"format_version\": 2"),
      replace(json, "\"end_us\": ", "\"end_us\": -"),
      "[]"};
  for (const std::string& text : damaged) {
    WriteText(json_path, text);
    const StatusOr<GroundTruth> whole = ReadGroundTruth(dir);
    const StatusOr<GroundTruth> head = ReadGroundTruthHeader(dir);
    ASSERT_FALSE(head.ok()) << text.substr(0, 200);
    EXPECT_EQ(head.status().code(), whole.status().code());
    EXPECT_EQ(head.status().message(), whole.status().message());
    EXPECT_THAT(head.status().message(), HasSubstr(name + ": "));
  }

  // The reader takes num_samples from the top of ground_truth.json.
  WriteText(json_path, replace(json, "\"num_samples\": 60", "\"num_samples\": 59"));
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)),
              HasSubstr(dir.string() + "/ground_truth_joints.csv:120: frame or person index out of range"));
  WriteText(json_path, replace(json, "\"num_samples\": 60", "\"num_samples\": 61"));
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)), HasSubstr("expected 122 rows (samples x people), got 120"));
  WriteText(json_path, replace(json, "\"num_samples\": 60", "\"num_samples\": 6.5"));
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)), HasSubstr(name + ": num_samples: expected an integer"));
  WriteText(json_path, replace(json, "\"num_samples\": 60", "\"num_samples\": 1e99"));
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)), HasSubstr(name + ": num_samples: expected an integer"));
  WriteText(json_path, replace(json, "\"num_samples\": 60", "\"num_samples\": -3"));
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)), HasSubstr(name + ": num_samples: out of range"));
  WriteText(json_path, replace(json, "\"num_samples\"", "\"samples\""));
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)), HasSubstr(name + ": num_samples: missing"));
  WriteText(json_path, "{\"seed\": [1, 2");
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)), HasSubstr(name + ": JSON syntax error at byte"));
  WriteText(json_path, "[{\"num_samples\": 60}]");
  EXPECT_THAT(ErrorOf(ReadAllRows(dir, 2)), HasSubstr(name + ": : expected an object"));
  std::filesystem::remove_all(dir);
}

TEST(GroundTruthStreaming, MissingFiles) {
  const std::filesystem::path dir = CreateTestDir("streaming_missing");
  const StatusOr<GroundTruth> header = ReadGroundTruthHeader(dir);
  EXPECT_EQ(header.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(header.status().message(), HasSubstr("ground_truth.json"));
  StatusOr<GroundTruthJointsReader> no_json = GroundTruthJointsReader::Open(dir, 1);
  EXPECT_EQ(no_json.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(no_json.status().message(), HasSubstr("ground_truth.json"));
  ASSERT_TRUE(WriteGroundTruth(dir, SimulatedTruth()).ok());
  std::filesystem::remove(dir / kGroundTruthJointsName);
  StatusOr<GroundTruthJointsReader> no_csv = GroundTruthJointsReader::Open(dir, 2);
  EXPECT_EQ(no_csv.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(no_csv.status().message(), HasSubstr("ground_truth_joints.csv"));
  EXPECT_THROW((void)GroundTruthJointsReader::Open(dir, -1), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace kinmocap
