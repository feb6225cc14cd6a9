#include "kinmocap/io/session_store.h"

#include "kinmocap/io/device_sidecar.h"
#include "kinmocap/io/file_util.h"

#include "test_dir.h"

#include <atomic>
#include <bit>
#include <chrono>
#include <csignal>
#include <fstream>
#include <gtest/gtest.h>
#include <poll.h>
#include <random>
#include <sqlite3.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

// ----------------------------------------------------------------------------- test data.
std::uint64_t Bits(double v) { return std::bit_cast<std::uint64_t>(v); }

RawCameraCalibration MakeRawCamera(double seed) {
  RawCameraCalibration c;
  c.sensor_width = 1024;
  c.sensor_height = 1024;
  c.cx = 0.4992 + seed * 1e-9;
  c.cy = 0.5013 - seed * 1e-11;
  c.fx = 0.4923 + seed / 3.0;
  c.fy = 0.4925 + seed / 7.0;
  for (int i = 0; i < 6; ++i) c.k[i] = 0.1 * (i + 1) + seed / 11.0;
  c.codx = 1e-300;
  c.cody = -0.0;
  c.p1 = 1.0 / 3.0;
  c.p2 = -2.0 / 3.0;
  c.metric_radius = 1.7 + seed;
  c.model = DistortionModel::kRational6KT;
  // Deliberately not normalized: the blob keeps whatever it is given.
  c.camera_from_depth.rotation = Eigen::Quaterniond(0.9, 0.1 + seed, -0.2, 0.3);
  c.camera_from_depth.translation_mm = Eigen::Vector3d(-32.1 + seed, 1.0 / 7.0, 4.0e-17);
  return c;
}

std::vector<DeviceInfo> MakeDevices(int count) {
  std::vector<DeviceInfo> devices;
  for (int d = 0; d < count; ++d) {
    DeviceInfo& info = devices.emplace_back();
    info.serial = "00012345678" + std::to_string(d);
    info.role = d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate;
    info.subordinate_delay_off_master_us = d == 0 ? 0 : 160 * d;
    info.depth_delay_off_color_us = -80 * d;
    info.depth_mode = d == 1 ? DepthMode::kWfov2x2Binned : DepthMode::kNfovUnbinned;
    info.color_resolution = d == 2 ? ColorResolution::k1080p : ColorResolution::k720p;
    info.fps = d == 2 ? 15.0 : 30.0 + 1e-12;
    info.source = "k4a:device " + std::to_string(d);
    info.notes = {"note \"quoted\" é", "second"};
    if (d != 1) {
      FactoryCalibration calibration;
      calibration.serial = info.serial;
      calibration.depth = MakeRawCamera(0.1 * d);
      calibration.color = MakeRawCamera(0.2 + d);
      calibration.color.sensor_width = 4096;
      calibration.color.sensor_height = 3072;
      calibration.color.model = DistortionModel::kBrownConrady;
      calibration.color_from_depth.rotation = Eigen::Quaterniond(0.99, -0.01, 0.02, 1e-7);
      calibration.color_from_depth.translation_mm = Eigen::Vector3d(-32.0, -2.0, 4.0 + d);
      info.calibration = calibration;
    }
  }
  return devices;
}

Body MakeBody(std::mt19937& rng, std::uint32_t id) {
  std::uniform_real_distribution<float> value(-3000.0f, 3000.0f);
  Body body;
  body.id = id;
  for (int j = 0; j < kNumJoints; ++j) {
    Joint& joint = body.joints[j];
    joint.position_mm = Eigen::Vector3f(value(rng), value(rng), value(rng));
    joint.orientation = Eigen::Quaternionf(value(rng), value(rng), value(rng), -0.0f);  // not normalized
    joint.confidence = static_cast<Confidence>(j % kNumConfidenceLevels);
  }
  return body;
}

LiveBodyFrame MakeFrame(std::mt19937& rng, int device, std::int64_t sequence, int bodies) {
  LiveBodyFrame f;
  f.frame.device_index = device;
  f.frame.device_timestamp = std::chrono::microseconds(1000000 + 33333 * sequence + 160 * device);
  f.sequence = sequence;
  f.host_timestamp_us = 5000000000LL + 33333 * sequence + device;
  f.tracker_latency_us = 12000 + device;
  for (int b = 0; b < bodies; ++b) f.frame.bodies.push_back(MakeBody(rng, static_cast<std::uint32_t>(b + 1)));
  return f;
}

LiveImuSample MakeImu(int device, std::int64_t i) {
  LiveImuSample s;
  s.device_index = device;
  s.acc_timestamp_us = 1000000 + 625 * i;
  s.acc_mps2 = Eigen::Vector3f(0.1f * i, -9.81f, 1.0f / 3.0f);
  s.gyro_timestamp_us = 1000000 + 625 * i + 7;
  s.gyro_radps = Eigen::Vector3f(1e-7f, -0.0f, 3.25f + i);
  s.temperature_c = 31.5f + 0.001f * i;
  return s;
}

FusedFrame MakeFused(std::mt19937& rng, std::int64_t set_index) {
  std::uniform_real_distribution<float> value(-3000.0f, 3000.0f);
  FusedFrame frame;
  frame.timestamp = std::chrono::microseconds(1000000 + 33333 * set_index);
  frame.devices_present = 0b101;
  for (int b = 0; b < 2; ++b) {
    FusedBody& body = frame.bodies.emplace_back();
    body.person_id = static_cast<std::uint32_t>(7 + b);
    for (int j = 0; j < kNumJoints; ++j) {
      FusedJoint& joint = body.joints[j];
      joint.position_mm = Eigen::Vector3f(value(rng), value(rng), value(rng));
      joint.orientation = Eigen::Quaternionf(value(rng), value(rng), value(rng), value(rng));
      joint.confidence = static_cast<Confidence>((j + b) % kNumConfidenceLevels);
      joint.contributing_devices = 0x80000001u + static_cast<std::uint32_t>(j);
      joint.rejected_devices = static_cast<std::uint32_t>(j * 3);
      joint.sigma_mm = value(rng);
      joint.predicted = (j % 3) == 0;
    }
  }
  return frame;
}

RigCalibration MakeRig(const std::vector<DeviceInfo>& devices) {
  RigCalibration rig;
  for (std::size_t d = 0; d < devices.size(); ++d) {
    DeviceExtrinsics& e = rig.devices.emplace_back();
    e.serial = devices[d].serial;
    e.role = devices[d].role;
    e.method = d == 0 ? "identity" : "joints";
    if (d > 0) {
      e.master_depth_from_device_depth =
          Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.3 * d, Eigen::Vector3d::UnitY())),
                  Eigen::Vector3d(1500.0 * d, 10.0, 200.0));
      e.residual_rms_mm = 12.5;
    }
  }
  return rig;
}

SessionHeader MakeHeader() {
  SessionHeader header;
  header.kinmocap_version = "0.1.0";
  header.created_utc = CurrentUtcIso8601();
  header.command_line = "kinmocap capture --simulated-rig walk --out take.kmsession";
  header.source = "simulated-rig:walk";
  header.options_json = R"({"fps":30,"devices":3})";
  return header;
}

// ----------------------------------------------------------------------------- comparisons.
// Bit for bit: the blob encodings store every field exactly (an injective encoding), so equal encodings of
// what was written and what was read mean equal bits in every field.
void ExpectSameDevice(const DeviceInfo& a, const DeviceInfo& b) {
  EXPECT_EQ(FormatDeviceSidecar(a), FormatDeviceSidecar(b));  // serial, role, delays, modes
  EXPECT_EQ(Bits(a.fps), Bits(b.fps));
  EXPECT_EQ(a.notes, b.notes);
  ASSERT_EQ(a.calibration.has_value(), b.calibration.has_value());
  if (!a.calibration) return;
  EXPECT_EQ(internal::EncodeFactoryCalibrationBlob(*a.calibration),
            internal::EncodeFactoryCalibrationBlob(*b.calibration));
  EXPECT_EQ(Bits(a.calibration->color.cody), Bits(b.calibration->color.cody));  // -0.0
  EXPECT_EQ(a.calibration->depth.model, DistortionModel::kRational6KT);
}

void ExpectSameBodies(const std::vector<Body>& a, const std::vector<Body>& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(internal::EncodeBodiesBlob(a), internal::EncodeBodiesBlob(b));
}

void ExpectSameFused(const FusedFrame& a, const FusedFrame& b) {
  EXPECT_EQ(a.timestamp, b.timestamp);
  EXPECT_EQ(a.devices_present, b.devices_present);
  ASSERT_EQ(a.bodies.size(), b.bodies.size());
  EXPECT_EQ(internal::EncodeFusedBodiesBlob(a.bodies), internal::EncodeFusedBodiesBlob(b.bodies));
}

// Bytes and modification time of a file, or nullopt when it does not exist.
struct FileSnapshot {
  std::string bytes;
  fs::file_time_type mtime;
  bool operator==(const FileSnapshot&) const = default;
};
std::optional<FileSnapshot> Snapshot(const fs::path& path) {
  if (!fs::exists(path)) return std::nullopt;
  StatusOr<std::string> bytes = ReadFileToString(path);
  EXPECT_TRUE(bytes.ok()) << bytes.status().message();
  return FileSnapshot{bytes.ok() ? *bytes : "", fs::last_write_time(path)};
}
std::vector<std::string> Listing(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// Opens the session and reads everything in it (what a reader can touch).
void ReadEverything(const fs::path& path) {
  StatusOr<std::unique_ptr<SessionReader>> reader = SessionReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().message();
  for (int d = 0; d < static_cast<int>((*reader)->devices().size()); ++d) {
    ASSERT_TRUE((*reader)->ReadFrames(d).ok());
    ASSERT_TRUE((*reader)->ReadImu(d).ok());
    StatusOr<std::unique_ptr<BodyFrameSource>> source = (*reader)->OpenDevice(d);
    ASSERT_TRUE(source.ok());
    BodyFrame frame;
    while (true) {
      StatusOr<bool> more = (*source)->Next(&frame);
      ASSERT_TRUE(more.ok()) << more.status().message();
      if (!*more) break;
    }
  }
  ASSERT_TRUE((*reader)->ReadEvents().ok());
  ASSERT_TRUE((*reader)->ReadSets().ok());
  ASSERT_TRUE((*reader)->ReadFused().ok());
}

void ExpectReaderLeavesNoTrace(const fs::path& path) {
  const fs::path dir = path.parent_path();
  const std::vector<std::string> before = Listing(dir);
  const auto main = Snapshot(path);
  const auto wal = Snapshot(path.string() + "-wal");
  const auto shm = Snapshot(path.string() + "-shm");
  ReadEverything(path);
  EXPECT_EQ(Listing(dir), before);
  EXPECT_TRUE(Snapshot(path) == main);
  EXPECT_TRUE(Snapshot(path.string() + "-wal") == wal);
  EXPECT_TRUE(Snapshot(path.string() + "-shm") == shm);
}

// Runs one SQL statement on a session file (to damage it on purpose).
void Sql(const fs::path& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  char* error = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error);
  EXPECT_EQ(rc, SQLITE_OK) << (error ? error : "");
  sqlite3_free(error);
  sqlite3_close(db);
}

class SessionStoreTest : public ::testing::Test {
 protected:
  TestDir dir_{"session_store"};
  fs::path Path(const std::string& name) const { return dir_.path() / name; }

  // A finished session with a bit of everything; returns what was written.
  struct Written {
    std::vector<DeviceInfo> devices;
    std::vector<LiveBodyFrame> frames;
    std::vector<LiveImuSample> imu;
    std::vector<RigEvent> events;
    std::vector<SessionSet> sets;
    std::vector<std::pair<std::int64_t, FusedFrame>> fused;
    RigCalibration rig;
  };
  Written WriteSession(const fs::path& path, bool finish = true) {
    Written w;
    w.devices = MakeDevices(3);
    StatusOr<std::unique_ptr<SessionWriter>> writer =
        SessionWriter::Create(path, MakeHeader(), w.devices, {.commit_interval_s = 0.05});
    EXPECT_TRUE(writer.ok()) << writer.status().message();
    if (!writer.ok()) return w;
    std::mt19937 rng(7);
    for (std::int64_t s = 0; s < 40; ++s) {
      for (int d = 0; d < 3; ++d) {
        if (d == 2 && s == 5) continue;  // a dropped frame: a gap in the sequence
        w.frames.push_back(MakeFrame(rng, d, s, static_cast<int>((s + d) % 3)));
        (*writer)->AddFrame(w.frames.back());
        for (int i = 0; i < 53; ++i) {
          w.imu.push_back(MakeImu(d, s * 53 + i));
          (*writer)->AddImu(w.imu.back());
        }
      }
      SessionSet set{s,
                     1000000 + 33333 * s,
                     160 + s,
                     {s, s, s == 5 ? -1 : s},
                     s == 5 ? "timeout" : "complete",
                     5000000000LL + 33333 * s};
      w.sets.push_back(set);
      (*writer)->AddSet(set);
      w.fused.emplace_back(s, MakeFused(rng, s));
      (*writer)->AddFused(s, w.fused.back().second);
      if (s == 20) std::this_thread::sleep_for(std::chrono::milliseconds(120));  // several commits
    }
    w.events = {{5000000000LL, 0, RigEventKind::kStarted, 0, "started"},
                {5000100000LL, 2, RigEventKind::kDrop, 1, "1 frame dropped (queue full)"},
                {5000200000LL, -1, RigEventKind::kWarning, 0, "firmware versions differ: 1.6.110 / 1.6.108"},
                {5000300000LL, 1, RigEventKind::kLost, 0, "device lost"},
                {5000400000LL, 1, RigEventKind::kRejoined, 0, "rejoined"},
                {5000500000LL, 1, RigEventKind::kError, 0, "error"},
                {5000600000LL, -1, RigEventKind::kStopped, 0, "Ctrl-C"}};
    for (const RigEvent& e : w.events) (*writer)->AddEvent(e);
    w.rig = MakeRig(w.devices);
    (*writer)->SetRigCalibration(w.rig);
    if (finish) {
      const Status finished = (*writer)->Finish();
      EXPECT_TRUE(finished.ok()) << finished.message();
      const SessionWriter::Stats stats = (*writer)->stats();
      EXPECT_EQ(stats.frames, static_cast<std::int64_t>(w.frames.size()));
      EXPECT_EQ(stats.imu_samples, static_cast<std::int64_t>(w.imu.size()));
      EXPECT_EQ(stats.events, 7);
      EXPECT_EQ(stats.sets, 40);
      EXPECT_EQ(stats.fused, 40);
      EXPECT_GE(stats.commits, 3);
      EXPECT_GT(stats.bytes, 0);
    }
    return w;
  }
};

TEST_F(SessionStoreTest, RoundTripOfEveryKindOfRowIsBitExact) {
  const fs::path path = Path("take.kmsession");
  const Written w = WriteSession(path);
  // A finished session is one file.
  EXPECT_EQ(Listing(dir_.path()), std::vector<std::string>{"take.kmsession"});

  StatusOr<std::unique_ptr<SessionReader>> opened = SessionReader::Open(path);
  ASSERT_TRUE(opened.ok()) << opened.status().message();
  const SessionReader& reader = **opened;
  EXPECT_FALSE(reader.recovered());
  EXPECT_EQ(reader.state(), "complete");
  const SessionHeader header = MakeHeader();
  EXPECT_EQ(reader.header().kinmocap_version, header.kinmocap_version);
  EXPECT_EQ(reader.header().command_line, header.command_line);
  EXPECT_EQ(reader.header().source, header.source);
  EXPECT_EQ(reader.header().options_json, header.options_json);
  EXPECT_EQ(reader.header().created_utc.size(), 20u);  // 2026-12-25T02:45:00Z

  ASSERT_EQ(reader.devices().size(), 3u);
  for (int d = 0; d < 3; ++d) {
    ExpectSameDevice(reader.devices()[d], w.devices[d]);
    EXPECT_EQ(reader.devices()[d].source, w.devices[d].source);
  }

  const SessionReader::Counts counts = reader.counts();
  EXPECT_EQ(counts.frames, static_cast<std::int64_t>(w.frames.size()));
  EXPECT_EQ(counts.frames_per_device, (std::vector<std::int64_t>{40, 40, 39}));
  EXPECT_EQ(counts.imu_samples, static_cast<std::int64_t>(w.imu.size()));
  EXPECT_EQ(counts.events, 7);
  EXPECT_EQ(counts.sets, 40);
  EXPECT_EQ(counts.fused, 40);

  for (int d = 0; d < 3; ++d) {
    std::vector<const LiveBodyFrame*> expected;
    for (const LiveBodyFrame& f : w.frames) {
      if (f.frame.device_index == d) expected.push_back(&f);
    }
    StatusOr<std::vector<LiveBodyFrame>> frames = reader.ReadFrames(d);
    ASSERT_TRUE(frames.ok()) << frames.status().message();
    ASSERT_EQ(frames->size(), expected.size());
    for (std::size_t i = 0; i < expected.size(); ++i) {
      const LiveBodyFrame& a = (*frames)[i];
      const LiveBodyFrame& b = *expected[i];
      EXPECT_EQ(a.frame.device_index, d);
      EXPECT_EQ(a.frame.device_timestamp, b.frame.device_timestamp);
      EXPECT_EQ(a.sequence, b.sequence);
      EXPECT_EQ(a.host_timestamp_us, b.host_timestamp_us);
      EXPECT_EQ(a.tracker_latency_us, b.tracker_latency_us);
      ExpectSameBodies(a.frame.bodies, b.frame.bodies);
    }

    // The same frames streamed, twice (Rewind).
    StatusOr<std::unique_ptr<BodyFrameSource>> source = reader.OpenDevice(d);
    ASSERT_TRUE(source.ok()) << source.status().message();
    EXPECT_EQ((*source)->info().source, path.string() + "#" + w.devices[d].serial);
    EXPECT_EQ((*source)->SizeHint(), expected.size());
    for (int pass = 0; pass < 2; ++pass) {
      BodyFrame frame;
      std::size_t i = 0;
      while (true) {
        StatusOr<bool> more = (*source)->Next(&frame);
        ASSERT_TRUE(more.ok()) << more.status().message();
        if (!*more) break;
        ASSERT_LT(i, expected.size());
        EXPECT_EQ(frame.device_index, 0);
        EXPECT_EQ(frame.device_timestamp, expected[i]->frame.device_timestamp);
        ExpectSameBodies(frame.bodies, expected[i]->frame.bodies);
        ++i;
      }
      EXPECT_EQ(i, expected.size());
      ASSERT_TRUE((*source)->Rewind().ok());
    }

    StatusOr<std::vector<LiveImuSample>> imu = reader.ReadImu(d);
    ASSERT_TRUE(imu.ok()) << imu.status().message();
    std::vector<const LiveImuSample*> expected_imu;
    for (const LiveImuSample& s : w.imu) {
      if (s.device_index == d) expected_imu.push_back(&s);
    }
    ASSERT_EQ(imu->size(), expected_imu.size());
    std::vector<LiveImuSample> expected_samples;
    for (const LiveImuSample* sample : expected_imu) expected_samples.push_back(*sample);
    EXPECT_EQ(internal::EncodeImuBlob(*imu), internal::EncodeImuBlob(expected_samples));
    for (const LiveImuSample& sample : *imu) ASSERT_EQ(sample.device_index, d);
  }

  StatusOr<std::vector<RigEvent>> events = reader.ReadEvents();
  ASSERT_TRUE(events.ok()) << events.status().message();
  ASSERT_EQ(events->size(), w.events.size());
  for (std::size_t i = 0; i < w.events.size(); ++i) {
    EXPECT_EQ((*events)[i].host_timestamp_us, w.events[i].host_timestamp_us);
    EXPECT_EQ((*events)[i].device_index, w.events[i].device_index);
    EXPECT_EQ((*events)[i].kind, w.events[i].kind);
    EXPECT_EQ((*events)[i].count, w.events[i].count);
    EXPECT_EQ((*events)[i].text, w.events[i].text);
  }

  StatusOr<std::vector<SessionSet>> sets = reader.ReadSets();
  ASSERT_TRUE(sets.ok()) << sets.status().message();
  ASSERT_EQ(sets->size(), w.sets.size());
  for (std::size_t i = 0; i < w.sets.size(); ++i) {
    EXPECT_EQ((*sets)[i].set_index, w.sets[i].set_index);
    EXPECT_EQ((*sets)[i].timestamp_us, w.sets[i].timestamp_us);
    EXPECT_EQ((*sets)[i].max_residual_us, w.sets[i].max_residual_us);
    EXPECT_EQ((*sets)[i].sequence, w.sets[i].sequence);
    EXPECT_EQ((*sets)[i].decision, w.sets[i].decision);
    EXPECT_EQ((*sets)[i].host_timestamp_us, w.sets[i].host_timestamp_us);
  }

  StatusOr<std::vector<std::pair<std::int64_t, FusedFrame>>> fused = reader.ReadFused();
  ASSERT_TRUE(fused.ok()) << fused.status().message();
  ASSERT_EQ(fused->size(), w.fused.size());
  for (std::size_t i = 0; i < w.fused.size(); ++i) {
    EXPECT_EQ((*fused)[i].first, w.fused[i].first);
    ExpectSameFused((*fused)[i].second, w.fused[i].second);
  }

  ASSERT_TRUE(reader.rig_calibration().has_value());
  const RigCalibration& rig = *reader.rig_calibration();
  ASSERT_EQ(rig.devices.size(), 3u);
  for (int d = 0; d < 3; ++d) {
    EXPECT_EQ(rig.devices[d].serial, w.rig.devices[d].serial);
    const Rigid3d& a = rig.devices[d].master_depth_from_device_depth;
    const Rigid3d& b = w.rig.devices[d].master_depth_from_device_depth;
    EXPECT_EQ(a.rotation.coeffs(), b.rotation.coeffs());
    EXPECT_EQ(a.translation_mm, b.translation_mm);
    EXPECT_EQ(rig.devices[d].residual_rms_mm, w.rig.devices[d].residual_rms_mm);
  }

  // An out-of-range device is an error, not a crash.
  EXPECT_FALSE(reader.ReadFrames(3).ok());
  EXPECT_FALSE(reader.OpenDevice(-1).ok());
}

TEST_F(SessionStoreTest, RefusesToOverwriteAndChecksItsInput) {
  const fs::path path = Path("take.kmsession");
  WriteSession(path);
  const auto before = Snapshot(path);
  StatusOr<std::unique_ptr<SessionWriter>> again = SessionWriter::Create(path, MakeHeader(), MakeDevices(1));
  ASSERT_FALSE(again.ok());
  EXPECT_NE(again.status().message().find(path.string()), std::string::npos) << again.status().message();
  EXPECT_NE(again.status().message().find("never overwritten"), std::string::npos);
  EXPECT_TRUE(Snapshot(path) == before);

  // Any file, not only a session.
  ASSERT_TRUE(WriteFileAtomically(Path("other.kmsession"), "not a session").ok());
  EXPECT_FALSE(SessionWriter::Create(Path("other.kmsession"), MakeHeader(), MakeDevices(1)).ok());

  // Bad devices: nothing is left behind.
  std::vector<DeviceInfo> twice = MakeDevices(2);
  twice[1].serial = twice[0].serial;
  EXPECT_FALSE(SessionWriter::Create(Path("twice.kmsession"), MakeHeader(), twice).ok());
  EXPECT_FALSE(SessionWriter::Create(Path("none.kmsession"), MakeHeader(), {}).ok());
  EXPECT_FALSE(fs::exists(Path("twice.kmsession")));
  EXPECT_FALSE(fs::exists(Path("none.kmsession")));
  EXPECT_THROW((void)SessionWriter::Create(
                   Path("x.kmsession"), MakeHeader(), MakeDevices(1), {.commit_interval_s = 0.0}),
               std::invalid_argument);
  EXPECT_THROW((void)SessionWriter::Create(
                   Path("x.kmsession"), MakeHeader(), MakeDevices(1), {.commit_interval_s = 1.5}),
               std::invalid_argument);
}

TEST_F(SessionStoreTest, ReaderNeverModifiesAFinishedSession) {
  const fs::path path = Path("take.kmsession");
  WriteSession(path);
  ExpectReaderLeavesNoTrace(path);
}

TEST_F(SessionStoreTest, ReaderNeverModifiesAnUnfinishedSession) {
  // A capture in progress, copied with its -wal and -shm files as a killed writer leaves them.
  const fs::path live = Path("live.kmsession");
  const std::vector<DeviceInfo> devices = MakeDevices(2);
  StatusOr<std::unique_ptr<SessionWriter>> writer =
      SessionWriter::Create(live, MakeHeader(), devices, {.commit_interval_s = 0.02});
  ASSERT_TRUE(writer.ok()) << writer.status().message();
  std::mt19937 rng(3);
  for (int s = 0; s < 10; ++s) (*writer)->AddFrame(MakeFrame(rng, s % 2, s / 2, 1));
  while ((*writer)->stats().frames < 10) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  fs::create_directories(Path("killed"));
  const fs::path killed = Path("killed") / "take.kmsession";
  for (const char* suffix : {"", "-wal", "-shm"}) {
    ASSERT_TRUE(fs::exists(live.string() + suffix)) << suffix;
    fs::copy_file(live.string() + suffix, killed.string() + suffix);
  }
  ASSERT_TRUE((*writer)->Finish("complete").ok());

  ExpectReaderLeavesNoTrace(killed);
  StatusOr<std::unique_ptr<SessionReader>> reader = SessionReader::Open(killed);
  ASSERT_TRUE(reader.ok()) << reader.status().message();
  EXPECT_EQ((*reader)->state(), "capturing");
  EXPECT_TRUE((*reader)->recovered());
  EXPECT_EQ((*reader)->counts().frames, 10);
  // The private copy is gone with the reader and its sources.
  StatusOr<std::unique_ptr<BodyFrameSource>> source = (*reader)->OpenDevice(1);
  ASSERT_TRUE(source.ok());
  reader->reset();
  BodyFrame frame;
  int frames = 0;
  while (true) {
    StatusOr<bool> more = (*source)->Next(&frame);
    ASSERT_TRUE(more.ok()) << more.status().message();
    if (!*more) break;
    ++frames;
  }
  EXPECT_EQ(frames, 5);
}

TEST_F(SessionStoreTest, NotASessionCorruptOrNewerGiveOneClearError) {
  const auto expect_error = [&](const fs::path& path, const std::string& part) {
    StatusOr<std::unique_ptr<SessionReader>> reader = SessionReader::Open(path);
    ASSERT_FALSE(reader.ok()) << path;
    EXPECT_NE(reader.status().message().find(path.string()), std::string::npos) << reader.status().message();
    EXPECT_NE(reader.status().message().find(part), std::string::npos) << reader.status().message();
  };
  expect_error(Path("missing.kmsession"), "no such session file");
  ASSERT_TRUE(WriteFileAtomically(Path("text.kmsession"), std::string(5000, 'x')).ok());
  expect_error(Path("text.kmsession"), "not a kinmocap session");
  ASSERT_TRUE(WriteFileAtomically(Path("empty.kmsession"), "").ok());
  expect_error(Path("empty.kmsession"), "not a kinmocap session");
  Sql(Path("other.sqlite"),
      "CREATE TABLE meta(key TEXT, value TEXT); INSERT INTO meta VALUES ('format', 'x');");
  expect_error(Path("other.sqlite"), "not a kinmocap session");

  const fs::path newer = Path("newer.kmsession");
  WriteSession(newer);
  Sql(newer, "PRAGMA user_version=2; UPDATE meta SET value='2' WHERE key='schema_version';");
  expect_error(newer, "schema version 2 is newer");

  // Truncated: half of the file.
  const fs::path truncated = Path("truncated.kmsession");
  WriteSession(truncated);
  {
    StatusOr<std::string> bytes = ReadFileToString(truncated);
    ASSERT_TRUE(bytes.ok());
    ASSERT_TRUE(WriteFileAtomically(truncated, bytes->substr(0, bytes->size() / 2)).ok());
  }
  StatusOr<std::unique_ptr<SessionReader>> half = SessionReader::Open(truncated);
  if (half.ok()) {
    // SQLite may open what is left; reading it all must then fail cleanly, not crash.
    bool failed = false;
    for (int d = 0; d < 3; ++d) failed |= !(*half)->ReadFrames(d).ok() || !(*half)->ReadImu(d).ok();
    failed |= !(*half)->ReadFused().ok() || !(*half)->ReadSets().ok();
    EXPECT_TRUE(failed);
  } else {
    EXPECT_NE(half.status().message().find(truncated.string()), std::string::npos);
  }

  // Overwritten bytes in the middle of the file.
  const fs::path scribbled = Path("scribbled.kmsession");
  WriteSession(scribbled);
  {
    StatusOr<std::string> bytes = ReadFileToString(scribbled);
    ASSERT_TRUE(bytes.ok());
    std::string damaged = *bytes;
    for (std::size_t i = 4096; i < damaged.size(); i += 4096) damaged.replace(i, 64, std::string(64, '\xA5'));
    ASSERT_TRUE(WriteFileAtomically(scribbled, damaged).ok());
  }
  StatusOr<std::unique_ptr<SessionReader>> damaged = SessionReader::Open(scribbled);
  if (damaged.ok()) {
    for (int d = 0; d < 3; ++d) (void)(*damaged)->ReadFrames(d);
  } else {
    EXPECT_NE(damaged.status().message().find(scribbled.string()), std::string::npos);
  }

  // Bad blobs: the table, row and column are named.
  const fs::path blobs = Path("blobs.kmsession");
  WriteSession(blobs);
  Sql(blobs,
      "UPDATE frames SET bodies = x'0102' WHERE rowid = 3; UPDATE imu SET samples = zeroblob(45) WHERE rowid "
      "= 2; "
      "UPDATE fused SET bodies = zeroblob(1348) WHERE set_index = 4; UPDATE fused SET bodies = "
      "x'00000000' || zeroblob(28) || x'07' || zeroblob(1315) WHERE set_index = 6;"
      "UPDATE sets SET sequence = x'01' WHERE set_index = 9;");
  StatusOr<std::unique_ptr<SessionReader>> reader = SessionReader::Open(blobs);
  ASSERT_TRUE(reader.ok()) << reader.status().message();
  StatusOr<std::vector<LiveBodyFrame>> frames = (*reader)->ReadFrames(2);  // rowid 3: device 2's first
  ASSERT_FALSE(frames.ok());
  EXPECT_NE(
      frames.status().message().find("table frames, row 3, column bodies: size 2 is not a multiple of 932"),
      std::string::npos)
      << frames.status().message();
  StatusOr<std::vector<LiveImuSample>> imu = (*reader)->ReadImu(0);
  if (imu.ok()) imu = (*reader)->ReadImu(1);
  ASSERT_FALSE(imu.ok());
  EXPECT_NE(imu.status().message().find("table imu, row 2, column samples"), std::string::npos)
      << imu.status().message();
  StatusOr<std::vector<std::pair<std::int64_t, FusedFrame>>> fused = (*reader)->ReadFused();
  ASSERT_FALSE(fused.ok());
  EXPECT_NE(fused.status().message().find("table fused, row 4, column body_count"), std::string::npos)
      << fused.status().message();
  Sql(blobs, "UPDATE fused SET body_count = 1 WHERE set_index = 4");
  Sql(blobs, "UPDATE fused SET body_count = 1 WHERE set_index = 6");
  reader = SessionReader::Open(blobs);
  ASSERT_TRUE(reader.ok());
  fused = (*reader)->ReadFused();
  ASSERT_FALSE(fused.ok());
  EXPECT_NE(fused.status().message().find("table fused, row 6, column bodies: fused body 0 joint PELVIS: "
                                          "confidence 7 not in 0..3"),
            std::string::npos)
      << fused.status().message();
  StatusOr<std::vector<SessionSet>> sets = (*reader)->ReadSets();
  ASSERT_FALSE(sets.ok());
  EXPECT_NE(sets.status().message().find("table sets, row 9, column sequence"), std::string::npos)
      << sets.status().message();
}

TEST_F(SessionStoreTest, FullDiskStopsWritingWithAClearErrorAndAValidFile) {
  const fs::path path = Path("full.kmsession");
  StatusOr<std::unique_ptr<SessionWriter>> writer = SessionWriter::Create(
      path, MakeHeader(), MakeDevices(2), {.commit_interval_s = 0.02, .max_bytes = 512 * 1024});
  ASSERT_TRUE(writer.ok()) << writer.status().message();
  std::mt19937 rng(5);
  std::int64_t sent = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while ((*writer)->status().ok() && std::chrono::steady_clock::now() < deadline) {
    for (int k = 0; k < 20; ++k, ++sent) (*writer)->AddFrame(MakeFrame(rng, sent % 2, sent / 2, 2));
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const Status status = (*writer)->status();
  ASSERT_FALSE(status.ok());
  const std::int64_t committed = (*writer)->stats().frames;
  EXPECT_GT(committed, 0);
  EXPECT_LT(committed, sent);
  EXPECT_NE(status.message().find(path.string() + ": disk full (database or disk is full) after " +
                                  std::to_string(committed) + " frames"),
            std::string::npos)
      << status.message();
  // Nothing more is written; Finish reports the error.
  (*writer)->AddFrame(MakeFrame(rng, 0, 100000, 1));
  const Status finished = (*writer)->Finish();
  EXPECT_FALSE(finished.ok());
  EXPECT_EQ((*writer)->stats().frames, committed);

  StatusOr<std::unique_ptr<SessionReader>> reader = SessionReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().message();
  EXPECT_EQ((*reader)->counts().frames, committed);
  EXPECT_EQ((*reader)->state().rfind("stopped: ", 0), 0u) << (*reader)->state();
  for (int d = 0; d < 2; ++d) {
    StatusOr<std::vector<LiveBodyFrame>> frames = (*reader)->ReadFrames(d);
    ASSERT_TRUE(frames.ok()) << frames.status().message();
    for (std::size_t i = 0; i < frames->size(); ++i)
      EXPECT_EQ((*frames)[i].sequence, static_cast<std::int64_t>(i));
  }
  EXPECT_LE(static_cast<std::int64_t>(fs::file_size(path)), 512 * 1024);
}

TEST_F(SessionStoreTest, ConcurrentProducers) {
  const fs::path path = Path("threads.kmsession");
  StatusOr<std::unique_ptr<SessionWriter>> writer =
      SessionWriter::Create(path, MakeHeader(), MakeDevices(4), {.commit_interval_s = 0.01});
  ASSERT_TRUE(writer.ok()) << writer.status().message();
  std::vector<std::thread> threads;
  for (int d = 0; d < 4; ++d) {
    threads.emplace_back([&, d] {
      std::mt19937 rng(d);
      for (int s = 0; s < 200; ++s) {
        (*writer)->AddFrame(MakeFrame(rng, d, s, 1));
        for (int i = 0; i < 5; ++i) (*writer)->AddImu(MakeImu(d, s * 5 + i));
        if (s % 50 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    });
  }
  for (std::thread& t : threads) t.join();
  ASSERT_TRUE((*writer)->Finish().ok());
  StatusOr<std::unique_ptr<SessionReader>> reader = SessionReader::Open(path);
  ASSERT_TRUE(reader.ok());
  EXPECT_EQ((*reader)->counts().frames_per_device, (std::vector<std::int64_t>{200, 200, 200, 200}));
  EXPECT_EQ((*reader)->counts().imu_samples, 4000);
  for (int d = 0; d < 4; ++d) {
    StatusOr<std::vector<LiveImuSample>> imu = (*reader)->ReadImu(d);
    ASSERT_TRUE(imu.ok());
    for (std::size_t i = 0; i < imu->size(); ++i)
      ASSERT_EQ((*imu)[i].acc_timestamp_us, 1000000 + 625 * static_cast<std::int64_t>(i));
  }
}

TEST_F(SessionStoreTest, DestructorFinishesAsStopped) {
  const fs::path path = Path("dropped.kmsession");
  {
    StatusOr<std::unique_ptr<SessionWriter>> writer =
        SessionWriter::Create(path, MakeHeader(), MakeDevices(1));
    ASSERT_TRUE(writer.ok());
    std::mt19937 rng(1);
    (*writer)->AddFrame(MakeFrame(rng, 0, 0, 1));
  }
  EXPECT_EQ(Listing(dir_.path()), std::vector<std::string>{"dropped.kmsession"});
  StatusOr<std::unique_ptr<SessionReader>> reader = SessionReader::Open(path);
  ASSERT_TRUE(reader.ok());
  EXPECT_EQ((*reader)->state(), "stopped: not finished");
  EXPECT_EQ((*reader)->counts().frames, 1);
}

// kill -9 during a capture of 3 devices at 30 fps (IMU at 1.6 kHz) in real time: the file opens, its state
// is "capturing" and it holds every frame sent except at most the last second.
TEST_F(SessionStoreTest, KillNineLosesAtMostTheLastSecond) {
  const fs::path path = Path("killed.kmsession");
  int pipe_fds[2];
  ASSERT_EQ(::pipe(pipe_fds), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(pipe_fds[0]);
    StatusOr<std::unique_ptr<SessionWriter>> writer =
        SessionWriter::Create(path, MakeHeader(), MakeDevices(3));
    if (!writer.ok()) ::_exit(2);
    std::mt19937 rng(11);
    const auto start = std::chrono::steady_clock::now();
    for (std::int64_t s = 0; s < 30 * 20; ++s) {
      std::this_thread::sleep_until(start + std::chrono::microseconds(33333 * s));
      for (int d = 0; d < 3; ++d) {
        (*writer)->AddFrame(MakeFrame(rng, d, s, 2));
        for (int i = 0; i < 53; ++i) (*writer)->AddImu(MakeImu(d, s * 53 + i));  // 1.6 kHz
      }
      if (::write(pipe_fds[1], &s, sizeof(s)) != static_cast<ssize_t>(sizeof(s))) ::_exit(3);
    }
    ::_exit(4);  // never reached in time: the parent kills it
  }
  ::close(pipe_fds[1]);
  std::int64_t last = -1;
  std::optional<std::chrono::steady_clock::time_point> first;
  const auto read_reports = [&](int timeout_ms) {
    pollfd p{pipe_fds[0], POLLIN, 0};
    while (::poll(&p, 1, timeout_ms) > 0) {
      std::int64_t s = 0;
      if (::read(pipe_fds[0], &s, sizeof(s)) != static_cast<ssize_t>(sizeof(s))) return;
      last = s;
      if (!first) first = std::chrono::steady_clock::now();
      if (timeout_ms > 0 && std::chrono::steady_clock::now() - *first > std::chrono::milliseconds(1500))
        return;
    }
  };
  read_reports(5000);
  ASSERT_TRUE(first.has_value()) << "the child never reported a frame";
  ASSERT_EQ(::kill(child, SIGKILL), 0);
  int wstatus = 0;
  ASSERT_EQ(::waitpid(child, &wstatus, 0), child);
  ASSERT_TRUE(WIFSIGNALED(wstatus)) << "child exited " << WEXITSTATUS(wstatus);
  read_reports(0);  // what it wrote before it died
  ::close(pipe_fds[0]);
  const std::int64_t sent = last + 1;  // per device; the child may have added one more tick unreported
  ASSERT_GE(sent, 30);

  ExpectReaderLeavesNoTrace(path);
  StatusOr<std::unique_ptr<SessionReader>> reader = SessionReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().message();
  EXPECT_EQ((*reader)->state(), "capturing");
  const SessionReader::Counts counts = (*reader)->counts();
  for (int d = 0; d < 3; ++d) {
    const std::int64_t found = counts.frames_per_device[d];
    EXPECT_GE(found, sent - 30) << "device " << d << ": more than 1 s lost (" << sent << " sent)";
    EXPECT_LE(found, sent + 1) << "device " << d;
    StatusOr<std::vector<LiveBodyFrame>> frames = (*reader)->ReadFrames(d);
    ASSERT_TRUE(frames.ok()) << frames.status().message();
    for (std::size_t i = 0; i < frames->size(); ++i)
      ASSERT_EQ((*frames)[i].sequence, static_cast<std::int64_t>(i));
  }
  EXPECT_GE(counts.imu_samples, 3 * 53 * (sent - 30));
  std::printf("kill -9 after %lld frames per device: found %lld, %lld, %lld (recovered from the WAL: %s)\n",
              static_cast<long long>(sent),
              static_cast<long long>(counts.frames_per_device[0]),
              static_cast<long long>(counts.frames_per_device[1]),
              static_cast<long long>(counts.frames_per_device[2]),
              (*reader)->recovered() ? "yes" : "no");
}

TEST(SessionBlobsTest, DecodersCheckSizes) {
  std::vector<Body> bodies;
  EXPECT_TRUE(internal::DecodeBodiesBlob("", &bodies).ok());
  EXPECT_TRUE(bodies.empty());
  EXPECT_FALSE(internal::DecodeBodiesBlob(std::string(931, '\0'), &bodies).ok());
  EXPECT_FALSE(internal::DecodeBodiesBlob(std::string(33 * 932, '\0'), &bodies).ok());
  std::vector<std::int64_t> sequence;
  EXPECT_FALSE(internal::DecodeSequenceBlob(std::string(7, '\0'), &sequence).ok());
  EXPECT_FALSE(internal::DecodeSequenceBlob(std::string(33 * 8, '\0'), &sequence).ok());
  EXPECT_FALSE(internal::DecodeFactoryCalibrationBlob("").ok());
  EXPECT_FALSE(internal::DecodeFactoryCalibrationBlob(std::string("\xFF\xFF\xFF\xFF", 4)).ok());
  FactoryCalibration calibration;
  calibration.depth = MakeRawCamera(1.0);
  std::string blob = internal::EncodeFactoryCalibrationBlob(calibration);
  EXPECT_TRUE(internal::DecodeFactoryCalibrationBlob(blob).ok());
  EXPECT_FALSE(internal::DecodeFactoryCalibrationBlob(blob.substr(0, blob.size() - 1)).ok());
  blob[4 + 8 + 15 * 8] = 9;  // the depth camera's distortion model
  EXPECT_FALSE(internal::DecodeFactoryCalibrationBlob(blob).ok());
}

// The fuzzer's seeds (fuzz/corpus/session_blobs/: the first byte picks the decoder) are valid blobs.
TEST(SessionBlobsTest, FuzzSeedsAreValidBlobs) {
  const fs::path corpus =
      fs::path(KINMOCAP_TEST_DATA_DIR) / ".." / ".." / "fuzz" / "corpus" / "session_blobs";
  int seeds = 0;
  for (const auto& entry : fs::directory_iterator(corpus)) {
    StatusOr<std::string> bytes = ReadFileToString(entry.path());
    ASSERT_TRUE(bytes.ok() && !bytes->empty()) << entry.path();
    const std::string_view blob = std::string_view(*bytes).substr(1);
    std::vector<Body> bodies;
    std::vector<FusedBody> fused;
    std::vector<LiveImuSample> imu;
    std::vector<std::int64_t> sequence;
    const int kind = static_cast<unsigned char>((*bytes)[0]) % 5;
    const Status status = kind == 0   ? internal::DecodeBodiesBlob(blob, &bodies)
                          : kind == 1 ? internal::DecodeFusedBodiesBlob(blob, &fused)
                          : kind == 2 ? internal::DecodeImuBlob(blob, 0, &imu)
                          : kind == 3 ? internal::DecodeSequenceBlob(blob, &sequence)
                                      : internal::DecodeFactoryCalibrationBlob(blob).status();
    EXPECT_TRUE(status.ok()) << entry.path() << ": " << status.message();
    ++seeds;
  }
  EXPECT_EQ(seeds, 5);
}

}  // namespace
}  // namespace kinmocap
