#include "kinmocap/io/c3d.h"

#include "kinmocap/io/file_util.h"

#include "test_dir.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace kinmocap {
namespace {

using testing::HasSubstr;
using testing::StartsWith;

const std::filesystem::path kDataDir = std::filesystem::path(KINMOCAP_TEST_DATA_DIR) / "ezc3d-c3d-samples";

std::string ReadBytes(const std::string& file) {
  StatusOr<std::string> bytes = ReadFileToString(kDataDir / file);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

C3dFile ReadSample(const std::string& file) {
  StatusOr<C3dFile> c3d = ParseC3d(ReadBytes(file), file);
  EXPECT_TRUE(c3d.ok()) << c3d.status().ToString();
  return c3d.ok() ? *std::move(c3d) : C3dFile();
}

std::string StringParameter(const C3dFile& c3d, const std::string& group, const std::string& name) {
  const C3dParameter* parameter = c3d.FindParameter(group, name);
  if (parameter == nullptr || parameter->Strings().empty()) return "<missing " + group + ":" + name + ">";
  return parameter->Strings().front();
}

std::vector<double> NumberParameter(const C3dFile& c3d, const std::string& group, const std::string& name) {
  const C3dParameter* parameter = c3d.FindParameter(group, name);
  return parameter == nullptr ? std::vector<double>() : parameter->Numbers();
}

// x + y + z of every valid point of every frame, summed in file order as doubles.
double SumOfValidCoordinates(const C3dFile& c3d) {
  double sum = 0;
  for (const C3dPoint& point : c3d.points) {
    if (point.valid())
      sum += double{point.position[0]} + double{point.position[1]} + double{point.position[2]};
  }
  return sum;
}

// EXPECTED.md states the sums with 17 significant digits. Summing ~10^5 floats in doubles in another
// order changes the result by at most ~N x 2^-53 x |sum| (~1e-11 relative); 1e-10 relative allows
// for that and still catches a single wrong coordinate (the smallest changes the sum by > 1e-9 relative).
constexpr double kSumRelativeTolerance = 1e-10;

// One column of EXPECTED.md's table.
struct ExpectedFigures {
  std::string file;
  int points = 0;
  float rate_hz = 0;
  int first_frame = 0;
  int last_frame = 0;
  int frames = 0;
  double header_scale = 0;
  double header_scale_tolerance = 0;  // 0 = the float nearest the stated value, exactly
  int analog_channels = 0;
  double analog_rate_hz = 0;
  int analog_samples_per_frame = 0;
  std::size_t groups = 0;
  double force_platforms = 0;
  std::vector<std::pair<std::string, std::string>> manufacturer_strings;
  std::vector<double> manufacturer_version;  // MANUFACTURER:VERSION when stated as numbers
  double first_x = 0;
  double last_z = 0;
  double coordinate_tolerance = 0;  // 0 = exact (the stated value is the float's exact decimal)
  double sum = 0;
};

void CheckExpectedFigures(const ExpectedFigures& expected) {
  SCOPED_TRACE(expected.file);
  const C3dFile c3d = ReadSample(expected.file);
  EXPECT_EQ(c3d.processor, C3dProcessor::kIntel);
  EXPECT_EQ(c3d.header_point_count, expected.points);
  EXPECT_EQ(c3d.point_count, expected.points);
  EXPECT_EQ(NumberParameter(c3d, "POINT", "USED"), std::vector<double>{static_cast<double>(expected.points)});
  EXPECT_EQ(c3d.header_rate_hz, expected.rate_hz);
  EXPECT_EQ(c3d.point_rate_hz, double{expected.rate_hz});
  EXPECT_EQ(c3d.first_frame, expected.first_frame);
  EXPECT_EQ(c3d.last_frame, expected.last_frame);
  EXPECT_EQ(c3d.frame_count, expected.frames);
  if (expected.header_scale_tolerance == 0) {
    EXPECT_EQ(c3d.header_scale, static_cast<float>(expected.header_scale));
  } else {
    EXPECT_NEAR(c3d.header_scale, expected.header_scale, expected.header_scale_tolerance);
  }
  EXPECT_TRUE(c3d.float_data);
  EXPECT_EQ(c3d.analog_channels, expected.analog_channels);
  EXPECT_EQ(NumberParameter(c3d, "ANALOG", "USED"),
            std::vector<double>{static_cast<double>(expected.analog_channels)});
  EXPECT_EQ(c3d.analog_rate_hz, expected.analog_rate_hz);
  EXPECT_EQ(c3d.analog_samples_per_frame, expected.analog_samples_per_frame);
  EXPECT_EQ(c3d.analog.size(),
            static_cast<std::size_t>(expected.frames * expected.analog_channels *
                                     expected.analog_samples_per_frame));
  EXPECT_EQ(c3d.groups.size(), expected.groups);
  EXPECT_EQ(NumberParameter(c3d, "FORCE_PLATFORM", "USED"), std::vector<double>{expected.force_platforms});
  for (const auto& [name, value] : expected.manufacturer_strings) {
    EXPECT_EQ(StringParameter(c3d, "MANUFACTURER", name), value) << name;
  }
  if (!expected.manufacturer_version.empty()) {
    EXPECT_EQ(NumberParameter(c3d, "MANUFACTURER", "VERSION"), expected.manufacturer_version);
  }
  EXPECT_EQ(c3d.point_units, "mm");
  ASSERT_EQ(c3d.points.size(), static_cast<std::size_t>(expected.frames * expected.points));
  EXPECT_NEAR(c3d.Point(0, 0).position[0], expected.first_x, expected.coordinate_tolerance);
  EXPECT_NEAR(c3d.Point(expected.frames - 1, 50).position[2], expected.last_z, expected.coordinate_tolerance);
  EXPECT_NEAR(SumOfValidCoordinates(c3d), expected.sum, std::abs(expected.sum) * kSumRelativeTolerance);
}

// EXPECTED.md's two columns. Vicon's coordinates are stated with all digits of the float (compared
// exactly); Qualisys's to 5 decimals (within half a unit of the last digit) and its scale to 9 digits.
TEST(C3dTest, ViconFiguresOfExpectedMd) {
  CheckExpectedFigures({.file = "Vicon.c3d",
                        .points = 51,
                        .rate_hz = 100,
                        .first_frame = 1,
                        .last_frame = 580,
                        .frames = 580,
                        .header_scale = -0.01,
                        .header_scale_tolerance = 0,
                        .analog_channels = 38,
                        .analog_rate_hz = 2000,
                        .analog_samples_per_frame = 20,
                        .groups = 9,
                        .force_platforms = 0,
                        .manufacturer_strings = {{"COMPANY", "Vicon"},
                                                 {"SOFTWARE", "Vicon Nexus"},
                                                 {"VERSION_LABEL", "2.4.0.91647h"}},
                        .manufacturer_version = {},
                        .first_x = 44.16278839111328,
                        .last_z = 99.682586669921875,
                        .coordinate_tolerance = 0,
                        .sum = 42506014.918278672});
}

TEST(C3dTest, QualisysFiguresOfExpectedMd) {
  CheckExpectedFigures(
      {.file = "Qualisys.c3d",
       .points = 55,
       .rate_hz = 200,
       .first_frame = 705,
       .last_frame = 1044,
       .frames = 340,
       .header_scale = -0.0762322545,
       .header_scale_tolerance = 1e-10,
       .analog_channels = 69,
       .analog_rate_hz = 2000,
       .analog_samples_per_frame = 10,
       .groups = 7,
       .force_platforms = 2,
       .manufacturer_strings = {{"COMPANY", "Qualisys"}, {"SOFTWARE", "Qualisys Track Manager"}},
       .manufacturer_version = {2, 17, 3720},
       .first_x = -220.12262,
       .last_z = 1012.44293,
       .coordinate_tolerance = 5e-6,
       .sum = 35694479.00653854});
}

TEST(C3dTest, LabelsOfTheRealFiles) {
  // SOURCE.md's lists: 8 box markers then the subject's; Qualisys starts with the pelvis.
  const C3dFile vicon = ReadSample("Vicon.c3d");
  ASSERT_EQ(vicon.point_labels.size(), 51u);
  EXPECT_EQ(vicon.point_labels[0], "boite:gauche_ext");
  EXPECT_EQ(vicon.point_labels[1], "boite:gauche_int");
  EXPECT_EQ(vicon.point_labels[7], "boite:arriere_gauche");
  for (int i = 0; i < 8; ++i) EXPECT_THAT(vicon.point_labels[i], StartsWith("boite:"));
  for (int i = 8; i < 51; ++i) EXPECT_THAT(vicon.point_labels[i], StartsWith("Daphnee:")) << i;
  const C3dFile qualisys = ReadSample("Qualisys.c3d");
  ASSERT_EQ(qualisys.point_labels.size(), 55u);
  EXPECT_EQ(std::vector<std::string>(qualisys.point_labels.begin(), qualisys.point_labels.begin() + 8),
            (std::vector<std::string>{"L_IAS", "L_IPS", "R_IPS", "R_IAS", "SNJ", "SXS", "TV8", "CV7"}));
  for (const std::string& label : qualisys.point_labels) EXPECT_FALSE(label.empty());
}

TEST(C3dTest, ReadC3dFileNamesThePath) {
  const StatusOr<C3dFile> c3d = ReadC3dFile(kDataDir / "Vicon.c3d");
  ASSERT_TRUE(c3d.ok()) << c3d.status().ToString();
  EXPECT_EQ(c3d->frame_count, 580);
  const StatusOr<C3dFile> missing = ReadC3dFile(kDataDir / "missing.c3d");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
}

// 3 points x 4 frames with invalid points and a residual beyond the stored range.
C3dWriteInput SmallInput() {
  C3dWriteInput input;
  input.point_labels = {"LASI", "RASI", "head top"};
  input.point_rate_hz = 120;
  input.first_frame = 7;
  for (int f = 0; f < 4; ++f) {
    for (int p = 0; p < 3; ++p) {
      C3dPoint point;
      point.position = {0.1f * static_cast<float>(f) + 1e-7f * static_cast<float>(p),
                        -123.456f + static_cast<float>(p),
                        1e4f / 3.0f + static_cast<float>(f)};
      point.residual = static_cast<float>(f + p) * 0.7f;
      if (f == 1 && p == 2) point.residual = -1;   // invalid
      if (f == 3 && p == 0) point.residual = 100;  // beyond 255 x 0.1 mm: stored as 25.5
      point.camera_mask = static_cast<std::uint8_t>(p + 1);
      input.points.push_back(point);
    }
  }
  return input;
}

TEST(C3dTest, WriterRoundTrip) {
  const C3dWriteInput input = SmallInput();
  ASSERT_TRUE(input.Check().ok()) << input.Check().ToString();
  const TestDir dir("c3d");
  const std::filesystem::path path = dir.path() / "small.c3d";
  ASSERT_TRUE(WriteC3dFile(path, input).ok());
  const StatusOr<C3dFile> c3d = ReadC3dFile(path);
  ASSERT_TRUE(c3d.ok()) << c3d.status().ToString();
  EXPECT_EQ(c3d->point_labels, input.point_labels);
  EXPECT_EQ(c3d->point_rate_hz, 120.0);
  EXPECT_EQ(c3d->point_units, "mm");
  EXPECT_EQ(c3d->first_frame, 7);
  EXPECT_EQ(c3d->last_frame, 10);
  EXPECT_EQ(c3d->frame_count, 4);
  EXPECT_TRUE(c3d->float_data);
  EXPECT_EQ(c3d->analog_channels, 0);
  EXPECT_TRUE(c3d->analog.empty());
  for (const char* group : {"POINT", "ANALOG", "TRIAL", "MANUFACTURER"}) {
    EXPECT_NE(c3d->FindGroup(group), nullptr) << group;
  }
  EXPECT_EQ(StringParameter(*c3d, "MANUFACTURER", "SOFTWARE"), "kinmocap");
  EXPECT_EQ(NumberParameter(*c3d, "POINT", "FRAMES"), std::vector<double>{4});
  EXPECT_EQ(NumberParameter(*c3d, "TRIAL", "ACTUAL_END_FIELD"), (std::vector<double>{10, 0}));
  EXPECT_EQ(NumberParameter(*c3d, "POINT", "DATA_START"),
            std::vector<double>{static_cast<double>(c3d->data_start_block)});
  ASSERT_EQ(c3d->points.size(), input.points.size());
  for (std::size_t i = 0; i < input.points.size(); ++i) {
    const C3dPoint& in = input.points[i];
    const C3dPoint& out = c3d->points[i];
    ASSERT_EQ(out.valid(), in.valid()) << i;
    if (!in.valid()) {
      EXPECT_EQ(out.position, (std::array<float, 3>{0, 0, 0}));
      continue;
    }
    EXPECT_EQ(out.position, in.position) << i;                                    // bit-exact floats
    EXPECT_NEAR(out.residual, std::min(in.residual, 25.5f), 0.05f + 1e-5f) << i;  // stored to 0.1 mm
    EXPECT_EQ(out.camera_mask, in.camera_mask);
  }
  // Positions not representable in 0.1 mm steps survive too (the fourth word is separate).
  EXPECT_EQ(c3d->Point(0, 1).position[0], 1e-7f);
}

TEST(C3dTest, WriterSplitsLabelsBeyond255) {
  C3dWriteInput input;
  input.point_rate_hz = 30;
  for (int p = 0; p < 300; ++p) {
    input.point_labels.push_back("M" + std::to_string(p));
    C3dPoint point;
    point.position = {static_cast<float>(p), 0, 0};
    point.residual = 0;
    input.points.push_back(point);
  }
  const StatusOr<std::string> bytes = C3dToBytes(input);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  const StatusOr<C3dFile> c3d = ParseC3d(*bytes, "many.c3d");
  ASSERT_TRUE(c3d.ok()) << c3d.status().ToString();
  EXPECT_EQ(c3d->point_labels, input.point_labels);
  ASSERT_NE(c3d->FindParameter("POINT", "LABELS2"), nullptr);
  EXPECT_EQ(c3d->FindParameter("POINT", "LABELS2")->dimensions, (std::vector<int>{4, 45}));
  EXPECT_EQ(c3d->Point(0, 299).position[0], 299.0f);
}

TEST(C3dTest, WriterRejectsBadInput) {
  C3dWriteInput input = SmallInput();
  input.point_labels[1] = "";
  EXPECT_THAT(input.Check().message(), HasSubstr("point_labels[1]"));
  input = SmallInput();
  input.point_rate_hz = 0;
  EXPECT_THAT(input.Check().message(), HasSubstr("point_rate_hz"));
  input = SmallInput();
  input.points.pop_back();
  EXPECT_THAT(input.Check().message(), HasSubstr("not whole frames"));
  input = SmallInput();
  input.points[4].position[1] = std::numeric_limits<float>::quiet_NaN();
  const StatusOr<std::string> bytes = C3dToBytes(input);
  ASSERT_FALSE(bytes.ok());
  EXPECT_EQ(bytes.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(bytes.status().message(), HasSubstr("points[4] (frame 1, point 'RASI')"));
}

void ExpectInvalid(const std::string& bytes, const std::string& name, const std::string& what) {
  const StatusOr<C3dFile> c3d = ParseC3d(bytes, name);
  ASSERT_FALSE(c3d.ok()) << what;
  EXPECT_EQ(c3d.status().code(), StatusCode::kInvalidArgument) << what;
  EXPECT_THAT(c3d.status().message(), StartsWith(name + ": ")) << what;
  EXPECT_THAT(c3d.status().message(), HasSubstr(what));
}

TEST(C3dTest, TruncatedFilesNameWhereTheyStop) {
  const std::string bytes = ReadBytes("Vicon.c3d");
  ASSERT_FALSE(bytes.empty());
  // In the header, the parameter section (blocks 2-28), at the data start and inside frames.
  for (std::size_t size : {std::size_t{0},
                           std::size_t{100},
                           std::size_t{511},
                           std::size_t{512},
                           std::size_t{515},
                           std::size_t{600},
                           std::size_t{28 * 512 - 1},
                           std::size_t{28 * 512},
                           std::size_t{28 * 512 + 4000},
                           bytes.size() / 2,
                           bytes.size() - 1}) {
    ExpectInvalid(bytes.substr(0, size), "Vicon.c3d", "truncated at byte " + std::to_string(size));
  }
  ExpectInvalid(bytes.substr(0, 600), "Vicon.c3d", "parameter section");
  ExpectInvalid(bytes.substr(0, bytes.size() - 1), "Vicon.c3d", "frame 580 of 580");
}

TEST(C3dTest, WrongKeyByte) {
  std::string bytes = ReadBytes("Qualisys.c3d");
  ASSERT_FALSE(bytes.empty());
  bytes[1] = 0x51;
  ExpectInvalid(bytes, "Qualisys.c3d", "header byte 2: key is 81, expected 80");
}

TEST(C3dTest, UnknownProcessorType) {
  std::string bytes = ReadBytes("Vicon.c3d");
  bytes[512 + 3] = 83;
  ExpectInvalid(bytes, "Vicon.c3d", "parameter block 1, byte 4 (file offset 515): processor type 83");
}

// The file offset of parameter `name` of the written file (its name-length byte).
std::size_t ItemOffset(const std::string& bytes, const std::string& name) {
  const std::size_t at = bytes.find(name, 512);
  EXPECT_NE(at, std::string::npos) << name;
  return at == std::string::npos ? 0 : at - 2;
}

TEST(C3dTest, ParameterPointerPastTheEnd) {
  const StatusOr<std::string> written = C3dToBytes(SmallInput());
  ASSERT_TRUE(written.ok());
  std::string bytes = *written;
  const std::size_t rate = ItemOffset(bytes, "RATE");
  const std::size_t pointer = rate + 2 + 4;
  bytes[pointer] = static_cast<char>(0xff);
  bytes[pointer + 1] = 0x7f;
  ExpectInvalid(bytes,
                "small.c3d",
                "parameter block 1, byte " + std::to_string(pointer - 512 + 1) + " (file offset " +
                    std::to_string(pointer) + "): 'RATE': the pointer to the next item (32767 bytes");
  bytes[pointer] = 1;  // backwards into its own header
  bytes[pointer + 1] = 0;
  ExpectInvalid(bytes, "small.c3d", "'RATE': the pointer to the next item (1 bytes");
}

TEST(C3dTest, LabelCountLargerThanTheData) {
  const StatusOr<std::string> written = C3dToBytes(SmallInput());
  ASSERT_TRUE(written.ok());
  std::string bytes = *written;
  const std::size_t labels = ItemOffset(bytes, "LABELS");
  // [length, id, "LABELS", pointer (2), type, 2 dimensions, string length, count]
  const std::size_t count = labels + 2 + 6 + 2 + 2 + 1;
  ASSERT_EQ(bytes[count], 3);
  bytes[count] = static_cast<char>(200);
  ExpectInvalid(bytes, "small.c3d", "'LABELS': 8x200 values of 1 bytes need 1600 bytes, the item has");
}

TEST(C3dTest, PointCountBeyondTheLimit) {
  const StatusOr<std::string> written = C3dToBytes(SmallInput());
  ASSERT_TRUE(written.ok());
  std::string bytes = *written;
  // 65535 points x 65535 frames, with POINT:USED removed from the picture by renaming it.
  bytes[2] = bytes[3] = static_cast<char>(0xff);
  bytes[6] = 1;
  bytes[7] = 0;
  bytes[8] = bytes[9] = static_cast<char>(0xfe);
  const std::size_t used = ItemOffset(bytes, "USED");
  bytes[used + 2] = 'X';
  ExpectInvalid(bytes, "small.c3d", "exceed the limit of 100000000 values");
}

// Re-encodes a file written by C3dToBytes (Intel) for a DEC (VAX F floats, words little-endian) or a
// MIPS (big-endian IEEE) processor, following the layout of c3d.h independently of the reader.
class ProcessorConverter {
 public:
  ProcessorConverter(std::string bytes, C3dProcessor to) : bytes_(std::move(bytes)), to_(to) {}

  std::string Convert() {
    for (int word : {2, 3, 4, 5, 6, 9, 10, 150}) Int16(2 * static_cast<std::size_t>(word - 1));
    Float(12);
    Float(20);
    const std::size_t section = 512;
    const std::size_t end =
        section + 512 * static_cast<std::size_t>(static_cast<unsigned char>(bytes_[section + 2]));
    bytes_[section + 3] = static_cast<char>(to_);
    std::size_t pos = section + 4;
    while (true) {
      const auto name_length = static_cast<std::size_t>(static_cast<unsigned char>(bytes_[pos]));
      const bool group = static_cast<signed char>(bytes_[pos + 1]) < 0;
      const std::size_t pointer = pos + 2 + name_length;
      const int offset =
          static_cast<unsigned char>(bytes_[pointer]) | static_cast<unsigned char>(bytes_[pointer + 1]) << 8;
      Int16(pointer);
      if (!group) {
        const int type = static_cast<signed char>(bytes_[pointer + 2]);
        const std::size_t dimensions = static_cast<unsigned char>(bytes_[pointer + 3]);
        std::size_t count = 1;
        for (std::size_t d = 0; d < dimensions; ++d)
          count *= static_cast<unsigned char>(bytes_[pointer + 4 + d]);
        const std::size_t data = pointer + 4 + dimensions;
        for (std::size_t i = 0; i < count; ++i) {
          if (type == 2) Int16(data + 2 * i);
          if (type == 4) Float(data + 4 * i);
        }
      }
      if (offset == 0) break;
      pos = pointer + static_cast<std::size_t>(offset);
    }
    for (std::size_t at = end; at + 4 <= bytes_.size(); at += 4) Float(at);  // all data words are floats
    return bytes_;
  }

 private:
  void Int16(std::size_t at) {
    if (to_ == C3dProcessor::kMips) std::swap(bytes_[at], bytes_[at + 1]);
  }
  void Float(std::size_t at) {
    std::uint32_t bits = 0;
    for (int k = 3; k >= 0; --k)
      bits = bits << 8 | static_cast<unsigned char>(bytes_[at + static_cast<std::size_t>(k)]);
    std::array<std::uint8_t, 4> out{};
    if (to_ == C3dProcessor::kMips) {
      out = {static_cast<std::uint8_t>(bits >> 24),
             static_cast<std::uint8_t>(bits >> 16),
             static_cast<std::uint8_t>(bits >> 8),
             static_cast<std::uint8_t>(bits)};
    } else {
      // VAX F: exponent bias 128 with the binary point before the hidden bit = IEEE exponent + 2.
      const std::uint32_t dec = (bits & 0x7fffffff) == 0 ? 0 : bits + (std::uint32_t{2} << 23);
      out = {static_cast<std::uint8_t>(dec >> 16),
             static_cast<std::uint8_t>(dec >> 24),
             static_cast<std::uint8_t>(dec),
             static_cast<std::uint8_t>(dec >> 8)};
    }
    std::memcpy(bytes_.data() + at, out.data(), 4);
  }

  std::string bytes_;
  C3dProcessor to_;
};

TEST(C3dTest, DecAndMipsFilesReadAsTheIntelOne) {
  const StatusOr<std::string> intel_bytes = C3dToBytes(SmallInput());
  ASSERT_TRUE(intel_bytes.ok());
  const StatusOr<C3dFile> intel = ParseC3d(*intel_bytes, "intel.c3d");
  ASSERT_TRUE(intel.ok()) << intel.status().ToString();
  for (C3dProcessor processor : {C3dProcessor::kDec, C3dProcessor::kMips}) {
    const std::string bytes = ProcessorConverter(*intel_bytes, processor).Convert();
    ASSERT_NE(bytes, *intel_bytes);
    const StatusOr<C3dFile> other = ParseC3d(bytes, "other.c3d");
    ASSERT_TRUE(other.ok()) << other.status().ToString();
    EXPECT_EQ(other->processor, processor);
    EXPECT_EQ(other->header_scale, intel->header_scale);
    EXPECT_EQ(other->point_rate_hz, 120.0);
    EXPECT_EQ(other->first_frame, 7);
    EXPECT_EQ(other->frame_count, 4);
    EXPECT_EQ(other->point_labels, intel->point_labels);
    ASSERT_EQ(other->parameters.size(), intel->parameters.size());
    for (std::size_t i = 0; i < intel->parameters.size(); ++i) {
      EXPECT_EQ(other->parameters[i].data, intel->parameters[i].data) << intel->parameters[i].name;
    }
    ASSERT_EQ(other->points.size(), intel->points.size());
    for (std::size_t i = 0; i < intel->points.size(); ++i) {
      EXPECT_EQ(other->points[i].position, intel->points[i].position) << i;
      EXPECT_EQ(other->points[i].residual, intel->points[i].residual) << i;
    }
  }
}

void PutFloat(std::string* bytes, std::size_t at, float value) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &value, 4);
  for (std::size_t k = 0; k < 4; ++k) (*bytes)[at + k] = static_cast<char>(bits >> (8 * k) & 0xff);
}

void PutInt16(std::string* bytes, int value) {
  bytes->push_back(static_cast<char>(value & 0xff));
  bytes->push_back(static_cast<char>(value >> 8 & 0xff));
}

TEST(C3dTest, IntegerData) {
  // A written file re-encoded as integer data (positive scale 0.1: coordinates in 0.1 mm steps).
  C3dWriteInput input;
  input.point_labels = {"A", "B"};
  input.point_rate_hz = 50;
  for (int f = 0; f < 3; ++f) {
    for (int p = 0; p < 2; ++p) {
      C3dPoint point;
      point.position = {
          10.5f * static_cast<float>(p) + static_cast<float>(f), -0.3f * static_cast<float>(f), -3000.1f};
      point.residual = f == 2 && p == 1 ? -1.0f : 0.5f * static_cast<float>(f + 1);
      point.camera_mask = 5;
      input.points.push_back(point);
    }
  }
  const StatusOr<std::string> written = C3dToBytes(input);
  ASSERT_TRUE(written.ok());
  const StatusOr<C3dFile> as_float = ParseC3d(*written, "float.c3d");
  ASSERT_TRUE(as_float.ok());
  const std::size_t data = static_cast<std::size_t>(as_float->data_start_block - 1) * 512;
  std::string bytes = written->substr(0, data);
  PutFloat(&bytes, 12, 0.1f);
  PutFloat(&bytes, ItemOffset(bytes, "SCALE") + 11, 0.1f);  // POINT:SCALE's value
  for (const C3dPoint& point : input.points) {
    for (float value : point.position)
      PutInt16(&bytes, point.valid() ? static_cast<int>(std::lround(value / 0.1f)) : 0);
    PutInt16(
        &bytes,
        point.valid() ? point.camera_mask * 256 + static_cast<int>(std::lround(point.residual / 0.1f)) : -1);
  }
  const StatusOr<C3dFile> c3d = ParseC3d(bytes, "int.c3d");
  ASSERT_TRUE(c3d.ok()) << c3d.status().ToString();
  EXPECT_FALSE(c3d->float_data);
  EXPECT_EQ(c3d->point_scale, double{0.1f});
  ASSERT_EQ(c3d->points.size(), input.points.size());
  for (std::size_t i = 0; i < input.points.size(); ++i) {
    ASSERT_EQ(c3d->points[i].valid(), input.points[i].valid()) << i;
    if (!input.points[i].valid()) continue;
    for (std::size_t axis = 0; axis < 3; ++axis) {
      EXPECT_NEAR(c3d->points[i].position[axis], input.points[i].position[axis], 1e-4)
          << i;  // multiples of 0.1 mm: float rounding only
    }
    EXPECT_EQ(c3d->points[i].residual, as_float->points[i].residual) << i;
    EXPECT_EQ(c3d->points[i].camera_mask, 5);
  }
  ExpectInvalid(bytes.substr(0, bytes.size() - 3), "int.c3d", "frame 3 of 3 needs bytes");
}

TEST(C3dTest, ParameterHelpers) {
  C3dParameter strings;
  strings.type = C3dParameter::kChar;
  strings.dimensions = {3, 2};
  strings.data = {'a', 'b', ' ', 'c', 0, 0};
  EXPECT_EQ(strings.ElementCount(), 6u);
  EXPECT_EQ(strings.Strings(), (std::vector<std::string>{"ab", "c"}));
  C3dParameter ints;
  ints.type = C3dParameter::kInt16;
  ints.dimensions = {2};
  ints.data = {0xff, 0xff, 0x10, 0x00};
  EXPECT_EQ(ints.Numbers(), (std::vector<double>{-1, 16}));
  EXPECT_TRUE(ints.Strings().empty());
}

}  // namespace
}  // namespace kinmocap
