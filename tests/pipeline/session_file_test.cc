// A session file (.kmsession, io/session_store.h) wherever body streams are accepted: LoadDeviceStreams and
// OpenSessionSources expand it into all its devices, master first, and fusing it gives exactly what fusing
// the same devices' .kmbs files gives.
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/session_store.h"
#include "kinmocap/pipeline/fuse_stages.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/sim/simulator.h"

#include "test_dir.h"

#include <gtest/gtest.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

class SessionFileTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SimulatorOptions options = DefaultPreset();
    options.duration_s = 8.0;
    sim_ = new SimulationResult(Simulate(options));
  }
  static void TearDownTestSuite() { delete sim_; }

  void SetUp() override {
    // The devices in the session in reverse order except the master first (the session's order), and
    // the same devices as .kmbs files.
    session_ = dir_.path() / "take.kmsession";
    std::vector<DeviceInfo> devices;
    for (const DeviceStream& stream : sim_->streams) devices.push_back(stream.info);
    StatusOr<std::unique_ptr<SessionWriter>> writer = SessionWriter::Create(session_, {}, devices);
    ASSERT_TRUE(writer.ok()) << writer.status().message();
    for (std::size_t d = 0; d < sim_->streams.size(); ++d) {
      std::int64_t sequence = 0;
      for (const BodyFrame& frame : sim_->streams[d].frames) {
        LiveBodyFrame live;
        live.frame = frame;
        live.frame.device_index = static_cast<int>(d);
        live.sequence = sequence++;
        (*writer)->AddFrame(live);
      }
      kmbs_.push_back(dir_.path() / ("device" + std::to_string(d) + ".kmbs"));
      ASSERT_TRUE(WriteBodyStream(kmbs_.back(), sim_->streams[d]).ok());
    }
    ASSERT_TRUE((*writer)->Finish().ok());
  }

  static SimulationResult* sim_;
  TestDir dir_{"session_file"};
  fs::path session_;
  std::vector<fs::path> kmbs_;
};
SimulationResult* SessionFileTest::sim_ = nullptr;

TEST_F(SessionFileTest, LoadDeviceStreamsExpandsASessionIntoAllItsDevices) {
  EXPECT_EQ(StreamFileKindOf(session_), StreamFileKind::kSession);
  EXPECT_EQ(StreamFileKindOf("TAKE.KMSESSION"), StreamFileKind::kSession);
  StatusOr<std::vector<DeviceStream>> from_session = LoadDeviceStreams({session_});
  ASSERT_TRUE(from_session.ok()) << from_session.status().message();
  StatusOr<std::vector<DeviceStream>> from_files = LoadDeviceStreams(kmbs_);
  ASSERT_TRUE(from_files.ok()) << from_files.status().message();
  ASSERT_EQ(from_session->size(), from_files->size());
  for (std::size_t d = 0; d < from_files->size(); ++d) {
    const DeviceStream& a = (*from_session)[d];
    const DeviceStream& b = (*from_files)[d];
    EXPECT_EQ(a.info.serial, b.info.serial);
    EXPECT_EQ(a.info.role, b.info.role);
    EXPECT_EQ(a.info.source, session_.string() + "#" + b.info.serial);
    // The same frames, byte for byte in the .kmbs encoding.
    DeviceStream a_copy = a, b_copy = b;
    a_copy.info = b_copy.info;
    EXPECT_EQ(SerializeBodyStream(a_copy), SerializeBodyStream(b_copy)) << "device " << d;
    for (const BodyFrame& frame : a.frames) ASSERT_EQ(frame.device_index, static_cast<int>(d));
  }
  EXPECT_EQ((*from_session)[0].info.role, DeviceRole::kMaster);

  // A session given with a .kmbs of one of its devices: that serial twice.
  StatusOr<std::vector<DeviceStream>> twice = LoadDeviceStreams({session_, kmbs_[1]});
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("appears in two streams"), std::string::npos)
      << twice.status().message();
  // One stream from a session of several devices is refused with a pointer to where it is accepted.
  EXPECT_FALSE(LoadDeviceStream(session_).ok());
}

TEST_F(SessionFileTest, FusingASessionEqualsFusingItsDevicesFiles) {
  StatusOr<std::vector<DeviceStream>> streams = LoadDeviceStreams(kmbs_);
  ASSERT_TRUE(streams.ok());
  StatusOr<CalibrateSessionResult> calibration = CalibrateSession(*streams, CalibrateSessionOptions());
  ASSERT_TRUE(calibration.ok()) << calibration.status().message();

  StatusOr<SessionSources> session_sources = OpenSessionSources({session_});
  ASSERT_TRUE(session_sources.ok()) << session_sources.status().message();
  ASSERT_EQ(session_sources->sources.size(), sim_->streams.size());
  EXPECT_EQ(session_sources->paths[0], fs::path(session_.string() + "#" + sim_->streams[0].info.serial));
  StatusOr<SessionSources> file_sources = OpenSessionSources(kmbs_);
  ASSERT_TRUE(file_sources.ok());

  const auto fuse = [&](const SessionSources& sources, const std::string& name) {
    fs::create_directories(dir_.path() / name);
    const FileFuseSink::Paths paths = {dir_.path() / name / "fused.jsonl",
                                       dir_.path() / name / "fused.csv",
                                       dir_.path() / name / "angles.csv",
                                       dir_.path() / name / "projections.csv"};
    FileFuseSink sink(paths, false);
    StatusOr<FuseSessionResult> result = FuseSources(sources, calibration->rig, {}, &sink);
    EXPECT_TRUE(result.ok()) << result.status().message();
    EXPECT_TRUE(sink.Close().ok());
    StatusOr<std::string> jsonl = ReadFileToString(paths.fused_jsonl);
    EXPECT_TRUE(jsonl.ok());
    return jsonl.ok() ? *jsonl : std::string();
  };
  const std::string from_session = fuse(*session_sources, "session");
  EXPECT_FALSE(from_session.empty());
  EXPECT_EQ(from_session, fuse(*file_sources, "files"));

  // Calibration from the session's sources equals that from the files.
  StatusOr<SessionSources> again = OpenSessionSources({session_});
  ASSERT_TRUE(again.ok());
  StatusOr<CalibrateSessionResult> from_sources = CalibrateSources(*again, CalibrateSessionOptions());
  ASSERT_TRUE(from_sources.ok()) << from_sources.status().message();
  ASSERT_EQ(from_sources->rig.devices.size(), calibration->rig.devices.size());
  for (std::size_t d = 0; d < calibration->rig.devices.size(); ++d) {
    EXPECT_EQ(from_sources->rig.devices[d].serial, calibration->rig.devices[d].serial);
    EXPECT_NEAR((from_sources->rig.devices[d].master_depth_from_device_depth.translation_mm -
                 calibration->rig.devices[d].master_depth_from_device_depth.translation_mm)
                    .norm(),
                0.0,
                1e-6);
  }
}

}  // namespace
}  // namespace kinmocap
