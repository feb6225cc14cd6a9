#include "kinmocap/io/body_stream.h"

#include "kinmocap/io/file_util.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <limits>
#include <random>
#include <string>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr std::size_t kHeaderLengthOffset = 16;
constexpr std::size_t kPreamble = 20;

// A stream with varied, awkward values: negative zero, tiny and huge floats, every
// confidence level, 0..3 bodies per frame, repeated timestamps, kInvalidBodyId.
// bodies_per_frame < 0: 0..3 bodies at random.
DeviceStream MakeStream(int num_frames, unsigned seed, int bodies_per_frame = -1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> position(-4000.0f, 4000.0f);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  DeviceStream stream;
  stream.info.serial = "000123" + std::to_string(seed);
  stream.info.role = DeviceRole::kSubordinate;
  stream.info.subordinate_delay_off_master_us = 160;
  stream.info.depth_delay_off_color_us = -80;
  stream.info.depth_mode = DepthMode::kWfov2x2Binned;
  stream.info.color_resolution = ColorResolution::k1080p;
  stream.info.fps = 30.0;
  stream.info.source = "simulator (seed " + std::to_string(seed) + ")";
  stream.info.notes = {"delays in \xC2\xB5s", "second note"};
  std::int64_t timestamp_us = 800222;
  for (int f = 0; f < num_frames; ++f) {
    BodyFrame& frame = stream.frames.emplace_back();
    frame.device_timestamp = std::chrono::microseconds(timestamp_us);
    if (f % 4 != 2) timestamp_us += 33333;  // some frames share a timestamp
    const int num_bodies = bodies_per_frame >= 0 ? bodies_per_frame : static_cast<int>(rng() % 4);
    for (int b = 0; b < num_bodies; ++b) {
      Body& body = frame.bodies.emplace_back();
      body.id = (f + b) % 5 == 0 ? kInvalidBodyId : static_cast<std::uint32_t>(rng());
      for (int j = 0; j < kNumJoints; ++j) {
        Joint& joint = body.joints[j];
        joint.position_mm = Eigen::Vector3f(position(rng), position(rng), position(rng));
        joint.orientation = Eigen::Quaternionf(unit(rng), unit(rng), unit(rng), unit(rng)).normalized();
        joint.confidence = static_cast<Confidence>(rng() % 4);
      }
      body.joints[0].position_mm.x() = -0.0f;
      body.joints[1].position_mm.y() = std::numeric_limits<float>::denorm_min();
      body.joints[2].position_mm.z() = std::numeric_limits<float>::max();
    }
  }
  return stream;
}

bool SameBits(float a, float b) { return std::bit_cast<std::uint32_t>(a) == std::bit_cast<std::uint32_t>(b); }

void ExpectSameFrames(const DeviceStream& expected, const DeviceStream& actual) {
  ASSERT_EQ(expected.frames.size(), actual.frames.size());
  for (std::size_t f = 0; f < expected.frames.size(); ++f) {
    const BodyFrame& a = expected.frames[f];
    const BodyFrame& b = actual.frames[f];
    EXPECT_EQ(b.device_index, 0);
    ASSERT_EQ(a.device_timestamp, b.device_timestamp) << "frame " << f;
    ASSERT_EQ(a.bodies.size(), b.bodies.size()) << "frame " << f;
    for (std::size_t k = 0; k < a.bodies.size(); ++k) {
      ASSERT_EQ(a.bodies[k].id, b.bodies[k].id);
      for (int j = 0; j < kNumJoints; ++j) {
        const Joint& x = a.bodies[k].joints[j];
        const Joint& y = b.bodies[k].joints[j];
        for (int i = 0; i < 3; ++i)
          ASSERT_TRUE(SameBits(x.position_mm[i], y.position_mm[i])) << f << " " << j;
        ASSERT_TRUE(SameBits(x.orientation.w(), y.orientation.w()));
        ASSERT_TRUE(SameBits(x.orientation.x(), y.orientation.x()));
        ASSERT_TRUE(SameBits(x.orientation.y(), y.orientation.y()));
        ASSERT_TRUE(SameBits(x.orientation.z(), y.orientation.z()));
        ASSERT_EQ(x.confidence, y.confidence);
      }
    }
  }
}

void ExpectSameInfo(const DeviceInfo& a, const DeviceInfo& b) {
  EXPECT_EQ(a.serial, b.serial);
  EXPECT_EQ(a.role, b.role);
  EXPECT_EQ(a.subordinate_delay_off_master_us, b.subordinate_delay_off_master_us);
  EXPECT_EQ(a.depth_delay_off_color_us, b.depth_delay_off_color_us);
  EXPECT_EQ(a.depth_mode, b.depth_mode);
  EXPECT_EQ(a.color_resolution, b.color_resolution);
  EXPECT_EQ(a.fps, b.fps);
  EXPECT_EQ(a.source, b.source);
  EXPECT_EQ(a.notes, b.notes);
  EXPECT_EQ(a.calibration.has_value(), b.calibration.has_value());
}

std::uint32_t LoadU32(const std::string& bytes, std::size_t offset) {
  std::uint32_t value = 0;
  for (int i = 3; i >= 0; --i) value = (value << 8) | static_cast<unsigned char>(bytes[offset + i]);
  return value;
}

void StoreU32(std::string& bytes, std::size_t offset, std::uint32_t value) {
  for (int i = 0; i < 4; ++i) bytes[offset + i] = static_cast<char>((value >> (8 * i)) & 0xFF);
}

std::size_t HeaderLength(const std::string& bytes) { return LoadU32(bytes, kHeaderLengthOffset); }
std::size_t FirstFrameOffset(const std::string& bytes) { return kPreamble + HeaderLength(bytes) + 4; }

// Replaces the JSON header and fixes its checksum, so the parser gets to check the content.
std::string WithHeader(const std::string& bytes, const std::string& header) {
  const std::size_t old_length = HeaderLength(bytes);
  std::string out = bytes.substr(0, kPreamble) + header + "0000" + bytes.substr(kPreamble + old_length + 4);
  StoreU32(out, kHeaderLengthOffset, static_cast<std::uint32_t>(header.size()));
  StoreU32(out,
           kPreamble + header.size(),
           internal::Crc32(std::string_view(out).substr(0, kPreamble + header.size())));
  return out;
}

// Recomputes the checksum of the frame record at `offset` holding `num_bodies` bodies.
void FixFrameCrc(std::string& bytes, std::size_t offset, std::size_t num_bodies) {
  const std::size_t length = 12 + num_bodies * kBodyStreamBodyBytes;
  StoreU32(bytes, offset + length, internal::Crc32(std::string_view(bytes).substr(offset, length)));
}

// A stream whose first frame has exactly one body (offsets easy to compute).
DeviceStream OneBodyStream(int num_frames) {
  DeviceStream stream = MakeStream(num_frames, 3, 1);
  for (BodyFrame& frame : stream.frames) frame.bodies[0].joints[5].confidence = Confidence::kMedium;
  return stream;
}

std::size_t JointOffset(const std::string& bytes, int joint) {
  return FirstFrameOffset(bytes) + 12 + 4 + static_cast<std::size_t>(joint) * 29;
}

TEST(Crc32Test, CheckValue) {
  EXPECT_EQ(internal::Crc32("123456789"), 0xCBF43926u);
  EXPECT_EQ(internal::Crc32(""), 0u);
  // Lengths around the 8-byte blocks agree with a byte-at-a-time reference.
  std::string text;
  for (int n = 0; n < 40; ++n) {
    std::uint32_t reference = 0xFFFFFFFFu;
    for (unsigned char c : text) {
      reference ^= c;
      for (int bit = 0; bit < 8; ++bit)
        reference = (reference & 1u) ? (reference >> 1) ^ 0xEDB88320u : reference >> 1;
    }
    EXPECT_EQ(internal::Crc32(text), reference ^ 0xFFFFFFFFu) << "length " << n;
    text += static_cast<char>(n * 37 + 11);
  }
}

TEST(BodyStreamTest, Nominal) {
  const DeviceStream stream = MakeStream(50, 1);
  const std::string bytes = SerializeBodyStream(stream);
  ASSERT_EQ(bytes.substr(0, 4), "KMBS");
  ASSERT_EQ(bytes.substr(bytes.size() - 4), "KMBE");
  StatusOr<DeviceStream> back = ParseBodyStream(bytes, "s.kmbs");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameInfo(stream.info, back->info);
  ExpectSameFrames(stream, *back);
  // Re-encoding what was read gives the same bytes.
  EXPECT_EQ(SerializeBodyStream(*back), bytes);
}

TEST(BodyStreamTest, SizeMatchesLayout) {
  const DeviceStream stream = MakeStream(20, 2);
  const std::string bytes = SerializeBodyStream(stream);
  std::size_t expected = FirstFrameOffset(bytes) + 4;
  for (const BodyFrame& frame : stream.frames) expected += 16 + frame.bodies.size() * kBodyStreamBodyBytes;
  EXPECT_EQ(bytes.size(), expected);
  EXPECT_EQ(kBodyStreamBodyBytes, 932u);
}

TEST(BodyStreamTest, EmptyStreamAndEmptyFrames) {
  DeviceStream stream;
  stream.info.serial = "E";
  StatusOr<DeviceStream> back = ParseBodyStream(SerializeBodyStream(stream), "empty.kmbs");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(back->frames.empty());
  ExpectSameInfo(stream.info, back->info);

  stream.frames.resize(3);  // frames without bodies
  back = ParseBodyStream(SerializeBodyStream(stream), "empty.kmbs");
  ASSERT_TRUE(back.ok());
  ExpectSameFrames(stream, *back);
}

TEST(BodyStreamTest, ThirtyTwoBodiesAllowedThirtyThreeRejected) {
  DeviceStream stream = MakeStream(1, 4);
  stream.frames[0].bodies.resize(32);
  StatusOr<DeviceStream> back = ParseBodyStream(SerializeBodyStream(stream), "many.kmbs");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->frames[0].bodies.size(), 32u);

  stream.frames[0].bodies.resize(33);
  const Status status = ValidateBodyStream(stream);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("33 bodies"));
  EXPECT_THROW(SerializeBodyStream(stream), std::invalid_argument);
}

TEST(BodyStreamTest, RealFactoryCalibrationTravelsInHeader) {
  const StatusOr<std::string> text =
      ReadFileToString(fs::path(KINMOCAP_TEST_DATA_DIR) / "pyk4a-recording" / "calibration.json");
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(*text);
  ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();

  DeviceStream stream = MakeStream(5, 5);
  stream.info.calibration = *calibration;
  const std::string bytes = SerializeBodyStream(stream);
  StatusOr<DeviceStream> back = ParseBodyStream(bytes, "calib.kmbs");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_TRUE(back->info.calibration.has_value());
  const FactoryCalibration& a = *calibration;
  const FactoryCalibration& b = *back->info.calibration;
  EXPECT_EQ(a.serial, b.serial);
  const CameraIntrinsics color_a = a.ColorIntrinsics(ColorResolution::k720p);
  const CameraIntrinsics color_b = b.ColorIntrinsics(ColorResolution::k720p);
  EXPECT_NEAR(color_a.fx, color_b.fx, 1e-9);
  EXPECT_NEAR(color_a.cx, color_b.cx, 1e-9);
  EXPECT_NEAR(color_a.k[0], color_b.k[0], 1e-12);
  const CameraIntrinsics depth_b = b.DepthIntrinsics(DepthMode::kNfovUnbinned);
  EXPECT_NEAR(depth_b.fx, 504.61, 0.01);  // the pinned value of the real device
  EXPECT_LT((a.color_from_depth.translation_mm - b.color_from_depth.translation_mm).norm(), 1e-9);
  EXPECT_LT(RotationDistanceDeg(a.color_from_depth, b.color_from_depth), 1e-9);
  ExpectSameFrames(stream, *back);
}

TEST(BodyStreamTest, FileRoundTrip) {
  const fs::path dir = fs::temp_directory_path() / ("kinmocap_body_stream_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  ASSERT_TRUE(EnsureDirectory(dir).ok());
  const fs::path path = dir / ("000123" + std::string(kBodyStreamExtension));
  const DeviceStream stream = MakeStream(30, 6);
  ASSERT_TRUE(WriteBodyStream(path, stream).ok());
  StatusOr<DeviceStream> back = ReadBodyStream(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameInfo(stream.info, back->info);
  ExpectSameFrames(stream, *back);

  // An invalid stream is refused before anything is written.
  DeviceStream bad = stream;
  bad.frames[3].bodies.resize(1);
  bad.frames[3].bodies[0].joints[7].position_mm.y() = std::numeric_limits<float>::quiet_NaN();
  const fs::path bad_path = dir / "bad.kmbs";
  const Status status = WriteBodyStream(bad_path, bad);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr(bad_path.string()));
  EXPECT_THAT(status.message(), HasSubstr("frame 3 of 30: body 0 joint WRIST_LEFT: position is not finite"));
  EXPECT_FALSE(fs::exists(bad_path));

  const StatusOr<DeviceStream> missing = ReadBodyStream(dir / "missing.kmbs");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("missing.kmbs"));

  // Parse errors name the path.
  ASSERT_TRUE(WriteFileAtomically(dir / "cut.kmbs", SerializeBodyStream(stream).substr(0, 2000)).ok());
  const StatusOr<DeviceStream> cut = ReadBodyStream(dir / "cut.kmbs");
  EXPECT_EQ(cut.status().code(), StatusCode::kOutOfRange);
  EXPECT_THAT(cut.status().message(),
              HasSubstr((dir / "cut.kmbs").string() + ": truncated at byte 2000 in frame"));
  fs::remove_all(dir);
}

TEST(BodyStreamTest, TruncationAtEveryOffsetIsReported) {
  DeviceStream stream = MakeStream(3, 7);
  stream.frames[0].bodies.resize(1);
  stream.frames[1].bodies.resize(2);
  stream.frames[2].bodies.resize(1);
  const std::string bytes = SerializeBodyStream(stream);
  const std::size_t frame1 = FirstFrameOffset(bytes) + 16 + kBodyStreamBodyBytes;
  const std::size_t frame2 = frame1 + 16 + 2 * kBodyStreamBodyBytes;
  for (std::size_t size = 0; size < bytes.size(); ++size) {
    const StatusOr<DeviceStream> result = ParseBodyStream(std::string_view(bytes).substr(0, size), "t.kmbs");
    ASSERT_FALSE(result.ok()) << "accepted a file cut at byte " << size;
    ASSERT_EQ(result.status().code(), StatusCode::kOutOfRange) << result.status().ToString();
    ASSERT_THAT(result.status().message(),
                HasSubstr("t.kmbs: truncated at byte " + std::to_string(size) + " in "));
    if (size >= frame1 && size < frame2) {
      ASSERT_THAT(result.status().message(), HasSubstr("in frame 1 of 3")) << size;
    }
  }
}

TEST(BodyStreamTest, EverySingleByteCorruptionIsDetected) {
  DeviceStream stream = MakeStream(3, 8);
  stream.frames[0].bodies.resize(1);
  stream.frames[1].bodies.resize(0);
  stream.frames[2].bodies.resize(2);
  const std::string bytes = SerializeBodyStream(stream);
  for (unsigned char flip : {0x01, 0x80, 0xFF}) {
    for (std::size_t i = 0; i < bytes.size(); ++i) {
      std::string corrupt = bytes;
      corrupt[i] = static_cast<char>(static_cast<unsigned char>(corrupt[i]) ^ flip);
      const StatusOr<DeviceStream> result = ParseBodyStream(corrupt, "c.kmbs");
      ASSERT_FALSE(result.ok()) << "byte " << i << " xor " << int{flip} << " went unnoticed";
      ASSERT_THAT(result.status().message(), HasSubstr("c.kmbs: "));
    }
  }
}

TEST(BodyStreamTest, RandomCorruptionNeverCrashes) {
  const std::string bytes = SerializeBodyStream(MakeStream(6, 9));
  std::mt19937 rng(9);
  int rejected = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string corrupt = bytes;
    const int flips = 1 + static_cast<int>(rng() % 8);
    for (int k = 0; k < flips; ++k) corrupt[rng() % corrupt.size()] = static_cast<char>(rng());
    if (rng() % 3 == 0) corrupt.resize(rng() % corrupt.size());
    const StatusOr<DeviceStream> result = ParseBodyStream(corrupt, "r.kmbs");
    if (!result.ok()) {
      ++rejected;
    } else {
      // Anything accepted satisfies the format's invariants.
      EXPECT_TRUE(ValidateBodyStream(*result).ok());
    }
  }
  EXPECT_GT(rejected, 290);
}

TEST(BodyStreamTest, WrongMagic) {
  std::string bytes = SerializeBodyStream(MakeStream(2, 10));
  bytes[3] = 'X';
  const StatusOr<DeviceStream> result = ParseBodyStream(bytes, "m.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(result.status().message(), HasSubstr("m.kmbs: not a kinmocap body stream (starts with 'KMBX'"));

  const StatusOr<DeviceStream> json = ParseBodyStream("{\"serial\": \"x\"}", "text.json");
  EXPECT_EQ(json.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(json.status().message(), HasSubstr("not a kinmocap body stream"));

  const StatusOr<DeviceStream> binary = ParseBodyStream(std::string("\x00\x01", 2), "bin");
  EXPECT_THAT(binary.status().message(), HasSubstr("starts with '\\x00\\x01'"));
}

TEST(BodyStreamTest, OtherVersionIsUnimplemented) {
  std::string bytes = SerializeBodyStream(MakeStream(2, 11));
  StoreU32(bytes, 4, 2);
  const StatusOr<DeviceStream> result = ParseBodyStream(bytes, "v.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kUnimplemented);
  EXPECT_THAT(result.status().message(), HasSubstr("format version 2 is not supported"));
}

TEST(BodyStreamTest, InvalidConfidenceWithValidChecksum) {
  std::string bytes = SerializeBodyStream(OneBodyStream(2));
  bytes[JointOffset(bytes, 5) + 28] = 7;  // joint 5 = SHOULDER_LEFT
  const StatusOr<DeviceStream> unfixed = ParseBodyStream(bytes, "q.kmbs");
  EXPECT_EQ(unfixed.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(unfixed.status().message(), HasSubstr("frame 0 of 2"));
  EXPECT_THAT(unfixed.status().message(), HasSubstr("checksum mismatch"));

  FixFrameCrc(bytes, FirstFrameOffset(bytes), 1);
  const StatusOr<DeviceStream> result = ParseBodyStream(bytes, "q.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(result.status().message(),
              HasSubstr("q.kmbs: frame 0 of 2 (byte " + std::to_string(JointOffset(bytes, 5) + 28) +
                        "): body 0 joint SHOULDER_LEFT: confidence 7 not in 0..3"));
}

TEST(BodyStreamTest, NonFiniteNumbersWithValidChecksum) {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    for (int field = 0; field < 7; ++field) {
      std::string bytes = SerializeBodyStream(OneBodyStream(1));
      StoreU32(bytes, JointOffset(bytes, 31) + 4 * field, std::bit_cast<std::uint32_t>(bad));
      FixFrameCrc(bytes, FirstFrameOffset(bytes), 1);
      const StatusOr<DeviceStream> result = ParseBodyStream(bytes, "n.kmbs");
      EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
      EXPECT_THAT(result.status().message(),
                  HasSubstr("joint EAR_RIGHT: position or orientation is not finite"));
    }
  }
}

TEST(BodyStreamTest, DecreasingTimestampRejected) {
  std::string bytes = SerializeBodyStream(OneBodyStream(3));
  const std::size_t frame1 = FirstFrameOffset(bytes) + 16 + kBodyStreamBodyBytes;
  StoreU32(bytes, frame1, 5);  // low word of frame 1's timestamp: far before frame 0
  StoreU32(bytes, frame1 + 4, 0);
  FixFrameCrc(bytes, frame1, 1);
  const StatusOr<DeviceStream> result = ParseBodyStream(bytes, "d.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(
      result.status().message(),
      HasSubstr("frame 1 of 3 (byte " + std::to_string(frame1) + "): device timestamp 5 us is before"));

  DeviceStream stream = OneBodyStream(3);
  stream.frames[2].device_timestamp = std::chrono::microseconds(1);
  EXPECT_THAT(ValidateBodyStream(stream).message(), HasSubstr("frame 2 of 3: device timestamp 1 us"));
}

TEST(BodyStreamTest, BodyCountAboveLimitRejected) {
  std::string bytes = SerializeBodyStream(OneBodyStream(2));
  StoreU32(bytes, FirstFrameOffset(bytes) + 8, 1000000);
  const StatusOr<DeviceStream> result = ParseBodyStream(bytes, "b.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(result.status().message(), HasSubstr("frame 0 of 2"));
  EXPECT_THAT(result.status().message(), HasSubstr("body count 1000000 is more than 32"));
}

TEST(BodyStreamTest, HugeFrameCountDoesNotAllocate) {
  std::string bytes = SerializeBodyStream(OneBodyStream(1));
  for (int i = 0; i < 8; ++i) bytes[8 + i] = i == 7 ? '\x10' : '\0';  // 2^60 frames
  const std::size_t header_end = kPreamble + HeaderLength(bytes);
  StoreU32(bytes, header_end, internal::Crc32(std::string_view(bytes).substr(0, header_end)));
  const StatusOr<DeviceStream> result = ParseBodyStream(bytes, "h.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kOutOfRange);
  EXPECT_THAT(result.status().message(), HasSubstr("in frame 1 of 1152921504606846976"));
}

TEST(BodyStreamTest, EndMarkerAndTrailingBytes) {
  const std::string bytes = SerializeBodyStream(OneBodyStream(2));
  std::string no_marker = bytes;
  no_marker.replace(no_marker.size() - 4, 4, "XXXX");
  StatusOr<DeviceStream> result = ParseBodyStream(no_marker, "e.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(result.status().message(), HasSubstr("expected the end marker 'KMBE' at byte"));

  result = ParseBodyStream(bytes + "extra", "e.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(result.status().message(), HasSubstr("5 unexpected bytes after the end marker"));

  // Two files concatenated: the frame count says where the first ends.
  result = ParseBodyStream(bytes + bytes, "e.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kDataLoss);
}

TEST(BodyStreamTest, HeaderChecksumMismatch) {
  std::string bytes = SerializeBodyStream(OneBodyStream(1));
  bytes[kPreamble + 3] ^= 0x20;
  const StatusOr<DeviceStream> result = ParseBodyStream(bytes, "h.kmbs");
  EXPECT_EQ(result.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(result.status().message(), HasSubstr("header checksum mismatch"));
}

TEST(BodyStreamTest, HeaderContentErrorsNameTheKey) {
  const std::string bytes = SerializeBodyStream(OneBodyStream(1));
  const std::string base =
      R"("serial":"1","subordinate_delay_off_master_us":160,"depth_delay_off_color_us":0,)"
      R"("depth_mode":"NFOV_UNBINNED","color_resolution":"720P")";
  struct Case {
    std::string header;
    std::string expected;
  };
  const Case cases[] = {
      {"{" + base + R"(,"role":"BOSS","fps":30})", "header: key 'role': unknown role 'BOSS'"},
      {"{" + base + R"(,"role":"MASTER","fps":-30})",
       "header: key 'fps': must be in [1, 240] frames/s, got -30"},
      {"{" + base + R"(,"role":"MASTER","fps":"30"})", "header: key 'fps': expected a number"},
      {"{" + base + R"(,"role":"MASTER"})", "header: key 'fps': missing"},
      {"{" + base + R"(,"role":"MASTER","fps":30,"notes":"x"})", "header: key 'notes': expected an array"},
      {"{" + base + R"(,"role":"MASTER","fps":30,"factory_calibration":{}})",
       "header: key 'factory_calibration'"},
      {R"({"serial":1})", "header: key 'serial': expected a string"},
      {"[1, 2]", "header: expected a JSON object"},
      {"{\"serial\": ", "header: invalid JSON"},
  };
  for (const Case& c : cases) {
    const StatusOr<DeviceStream> result = ParseBodyStream(WithHeader(bytes, c.header), "k.kmbs");
    EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument) << c.header;
    EXPECT_THAT(result.status().message(), HasSubstr("k.kmbs: " + c.expected)) << c.header;
  }
  // A minimal valid header: optional keys default; unknown keys are ignored.
  const StatusOr<DeviceStream> minimal = ParseBodyStream(
      WithHeader(bytes, "{" + base + R"(,"role":"sub","fps":15,"future_key":[1]})"), "k.kmbs");
  ASSERT_TRUE(minimal.ok()) << minimal.status().ToString();
  EXPECT_EQ(minimal->info.role, DeviceRole::kSubordinate);
  EXPECT_EQ(minimal->info.fps, 15.0);
  EXPECT_FALSE(minimal->info.calibration.has_value());
  EXPECT_TRUE(minimal->info.notes.empty());
}

TEST(BodyStreamTest, ValidateRejectsBadMetadata) {
  DeviceStream stream = OneBodyStream(1);
  stream.info.fps = 0.0;
  EXPECT_THAT(ValidateBodyStream(stream).message(), HasSubstr("fps: must be in [1, 240] frames/s, got 0"));
  stream.info.fps = 30.0;
  stream.info.source = "bad \xFF utf-8";
  EXPECT_EQ(ValidateBodyStream(stream).code(), StatusCode::kInvalidArgument);
  EXPECT_THROW(SerializeBodyStream(stream), std::invalid_argument);
  stream.info.source = "ok";
  stream.frames[0].bodies[0].joints[3].confidence = static_cast<Confidence>(9);
  EXPECT_THAT(ValidateBodyStream(stream).message(), HasSubstr("joint NECK: confidence 9 not in 0..3"));
}

// Headers outside physical limits (camera/physical_limits.h) are errors naming the file, the key and
// the limit; the writer refuses the same values.
TEST(BodyStreamTest, HeaderOutsidePhysicalLimitsIsRejected) {
  const std::string bytes = SerializeBodyStream(OneBodyStream(1));
  const std::string modes = R"("depth_mode":"NFOV_UNBINNED","color_resolution":"720P")";
  const auto header = [&](const std::string& serial,
                          const std::string& role,
                          const std::string& sub_delay,
                          const std::string& depth_delay,
                          const std::string& fps) {
    return "{\"serial\":\"" + serial + "\",\"role\":\"" + role +
           "\",\"subordinate_delay_off_master_us\":" + sub_delay +
           ",\"depth_delay_off_color_us\":" + depth_delay + "," + modes + ",\"fps\":" + fps + "}";
  };
  struct Case {
    std::string header;
    std::string expected;
  };
  const Case cases[] = {
      {header("A", "MASTER", "0", "0", "1e308"),
       "k.kmbs: header: key 'fps': must be in [1, 240] frames/s, got 1e+308"},
      {header("A", "MASTER", "0", "0", "0.5"), "header: key 'fps': must be in [1, 240] frames/s, got 0.5"},
      {header("A", "MASTER", "0", "0", "241"), "header: key 'fps': must be in [1, 240]"},
      {header("A", "SUBORDINATE", "-5", "0", "30"),
       "k.kmbs: header: key 'subordinate_delay_off_master_us': must be in [0, 33333.3) us (one frame period "
       "at 30 fps), "
       "got -5"},
      {header("A", "SUBORDINATE", "1000000000000", "0", "30"),
       "header: key 'subordinate_delay_off_master_us': must be in [0, 33333.3) us"},
      {header("A", "SUBORDINATE", "33334", "0", "30"), "header: key 'subordinate_delay_off_master_us'"},
      {header("A", "MASTER", "0", "1000000000000", "30"),
       "k.kmbs: header: key 'depth_delay_off_color_us': must be within one frame period, (-33333.3, 33333.3) "
       "us at 30 "
       "fps, got 1000000000000"},
      {header("A", "MASTER", "0", "-1000000000000", "30"), "header: key 'depth_delay_off_color_us'"},
      {header("", "MASTER", "0", "0", "30"), "k.kmbs: header: key 'serial': must not be empty"},
  };
  for (const Case& c : cases) {
    const StatusOr<DeviceStream> result = ParseBodyStream(WithHeader(bytes, c.header), "k.kmbs");
    EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument) << c.header;
    EXPECT_THAT(result.status().message(), HasSubstr(c.expected)) << c.header;
  }
  // At the limits: accepted (a negative depth delay is legal).
  for (const std::string& ok : {header("A", "SUBORDINATE", "33333", "-33333", "30"),
                                header("A", "MASTER", "0", "-5", "240"),
                                header("A", "MASTER", "0", "0", "1")}) {
    EXPECT_TRUE(ParseBodyStream(WithHeader(bytes, ok), "k.kmbs").ok()) << ok;
  }

  DeviceStream stream = OneBodyStream(1);
  stream.info.fps = 1e308;
  EXPECT_THAT(ValidateBodyStream(stream).message(), HasSubstr("fps: must be in [1, 240]"));
  stream.info.fps = 30.0;
  stream.info.subordinate_delay_off_master_us = -5;
  EXPECT_THAT(ValidateBodyStream(stream).message(),
              HasSubstr("subordinate_delay_off_master_us: must be in [0, "));
  stream.info.subordinate_delay_off_master_us = 0;
  stream.info.depth_delay_off_color_us = 1'000'000'000'000;
  EXPECT_THAT(ValidateBodyStream(stream).message(),
              HasSubstr("depth_delay_off_color_us: must be within one frame"));
  stream.info.depth_delay_off_color_us = 0;
  stream.info.serial = "";
  EXPECT_THAT(ValidateBodyStream(stream).message(), HasSubstr("serial: must not be empty"));
  EXPECT_THROW(SerializeBodyStream(stream), std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
