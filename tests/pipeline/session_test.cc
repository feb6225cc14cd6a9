// The session wiring of pipeline/session.h: what a path holds by its extension, the session order of
// the devices (master first, the others as given) and its errors, loading .kmbs streams written from a
// short simulation (order, renumbered device_index, the frames themselves), the clock-mode names, and
// ApplyRig (the depth offset removed along each joint's viewing ray, by the number, and the rigid part
// composed as master colour <- master depth <- device depth).
#include "kinmocap/pipeline/session.h"

#include "kinmocap/io/body_stream.h"
#include "kinmocap/sim/simulator.h"

#include "test_dir.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <gtest/gtest.h>
#include <stdexcept>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

// --- StreamFileKindOf
// ---------------------------------------------------------------------------------------

TEST(StreamFileKindOf, KnownExtensionsInAnyCase) {
  EXPECT_EQ(StreamFileKindOf("device0.kmbs"), StreamFileKind::kBodyStream);
  EXPECT_EQ(StreamFileKindOf("/data/take/DEVICE0.KMBS"), StreamFileKind::kBodyStream);
  EXPECT_EQ(StreamFileKindOf("a.b/c.KmBs"), StreamFileKind::kBodyStream);
  EXPECT_EQ(StreamFileKindOf("body.csv"), StreamFileKind::kK4abtCsv);
  EXPECT_EQ(StreamFileKindOf("BODY.CSV"), StreamFileKind::kK4abtCsv);
  EXPECT_EQ(StreamFileKindOf("offline.json"), StreamFileKind::kOfflineProcessorJson);
  EXPECT_EQ(StreamFileKindOf("Offline.Json"), StreamFileKind::kOfflineProcessorJson);
}

TEST(StreamFileKindOf, AnythingElseIsUnknown) {
  EXPECT_EQ(StreamFileKindOf("recording.mkv"), StreamFileKind::kUnknown);
  EXPECT_EQ(StreamFileKindOf("device0"), StreamFileKind::kUnknown);               // no extension
  EXPECT_EQ(StreamFileKindOf("device0.kmbs.bak"), StreamFileKind::kUnknown);      // only the last one counts
  EXPECT_EQ(StreamFileKindOf("device0.kmb"), StreamFileKind::kUnknown);           // a prefix is not enough
  EXPECT_EQ(StreamFileKindOf("device0.kmbsx"), StreamFileKind::kUnknown);         // nor an extension of it
  EXPECT_EQ(StreamFileKindOf("kmbs/device0.txt"), StreamFileKind::kUnknown);      // the folder is not read
  EXPECT_EQ(StreamFileKindOf("sidecar.device.jsonl"), StreamFileKind::kUnknown);  // .jsonl is not .json
  EXPECT_EQ(StreamFileKindOf(""), StreamFileKind::kUnknown);
}

// --- SessionDeviceOrder
// -------------------------------------------------------------------------------------

DeviceInfo Info(const std::string& serial, DeviceRole role) {
  DeviceInfo info;
  info.serial = serial;
  info.role = role;
  return info;
}

std::vector<const DeviceInfo*> Pointers(const std::vector<DeviceInfo>& infos) {
  std::vector<const DeviceInfo*> out;
  for (const DeviceInfo& info : infos) out.push_back(&info);
  return out;
}

TEST(SessionDeviceOrder, NoPathsIsAnError) {
  StatusOr<std::vector<std::size_t>> order = SessionDeviceOrder({}, {});
  ASSERT_FALSE(order.ok());
  EXPECT_EQ(order.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(order.status().message().find("no body streams"), std::string::npos) << order.status().message();
}

TEST(SessionDeviceOrder, ASerialTwiceNamesBothPathsAndTheSidecar) {
  const std::vector<fs::path> paths = {"first_take/a.kmbs", "first_take/b.kmbs", "second_take/c.kmbs"};
  const std::vector<DeviceInfo> infos = {Info("000111", DeviceRole::kMaster),
                                         Info("000222", DeviceRole::kSubordinate),
                                         Info("000111", DeviceRole::kSubordinate)};
  StatusOr<std::vector<std::size_t>> order = SessionDeviceOrder(paths, Pointers(infos));
  ASSERT_FALSE(order.ok());
  EXPECT_EQ(order.status().code(), StatusCode::kInvalidArgument);
  const std::string message = order.status().message();
  EXPECT_EQ(message.rfind("second_take/c.kmbs", 0), 0u) << message;  // the error starts with the path
  EXPECT_NE(message.find("'000111'"), std::string::npos) << message;
  EXPECT_NE(message.find("(also first_take/a.kmbs)"), std::string::npos) << message;   // the first one
  EXPECT_NE(message.find("second_take/c.device.json"), std::string::npos) << message;  // the way out
  EXPECT_EQ(message.find("000222"), std::string::npos) << message;
}

TEST(SessionDeviceOrder, TwoMastersIsAnError) {
  const std::vector<fs::path> paths = {"a.kmbs", "b.kmbs", "c.kmbs"};
  const std::vector<DeviceInfo> infos = {
      Info("1", DeviceRole::kSubordinate), Info("2", DeviceRole::kMaster), Info("3", DeviceRole::kMaster)};
  StatusOr<std::vector<std::size_t>> order = SessionDeviceOrder(paths, Pointers(infos));
  ASSERT_FALSE(order.ok());
  EXPECT_EQ(order.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(order.status().message().find("MASTER (b.kmbs, c.kmbs)"), std::string::npos)
      << order.status().message();
}

TEST(SessionDeviceOrder, MasterMovesFirstAndTheOthersKeepTheirOrder) {
  const std::vector<fs::path> paths = {"s1.kmbs", "alone.kmbs", "m.kmbs", "s2.kmbs", "s3.kmbs"};
  const std::vector<DeviceInfo> infos = {Info("s1", DeviceRole::kSubordinate),
                                         Info("alone", DeviceRole::kStandalone),
                                         Info("m", DeviceRole::kMaster),
                                         Info("s2", DeviceRole::kSubordinate),
                                         Info("s3", DeviceRole::kSubordinate)};
  StatusOr<std::vector<std::size_t>> order = SessionDeviceOrder(paths, Pointers(infos));
  ASSERT_TRUE(order.ok()) << order.status().ToString();
  EXPECT_EQ(*order, (std::vector<std::size_t>{2, 0, 1, 3, 4}));
}

TEST(SessionDeviceOrder, WithoutAMasterTheGivenOrderStands) {
  const std::vector<fs::path> paths = {"b.kmbs", "a.kmbs", "c.kmbs"};
  const std::vector<DeviceInfo> infos = {Info("b", DeviceRole::kSubordinate),
                                         Info("a", DeviceRole::kStandalone),
                                         Info("c", DeviceRole::kSubordinate)};
  StatusOr<std::vector<std::size_t>> order = SessionDeviceOrder(paths, Pointers(infos));
  ASSERT_TRUE(order.ok()) << order.status().ToString();
  EXPECT_EQ(*order, (std::vector<std::size_t>{0, 1, 2}));
  // One device alone, even the master, is a session.
  const std::vector<DeviceInfo> one = {Info("m", DeviceRole::kMaster)};
  StatusOr<std::vector<std::size_t>> single = SessionDeviceOrder({"m.kmbs"}, Pointers(one));
  ASSERT_TRUE(single.ok());
  EXPECT_EQ(*single, (std::vector<std::size_t>{0}));
}

TEST(SessionDeviceOrder, OnePathPerDeviceIsAProgrammingError) {
  const std::vector<DeviceInfo> infos = {Info("a", DeviceRole::kMaster)};
  EXPECT_THROW((void)SessionDeviceOrder({"a.kmbs", "b.kmbs"}, Pointers(infos)), std::invalid_argument);
}

// --- LoadDeviceStreams
// --------------------------------------------------------------------------------------

// A 3 s take of the default rig (master, subordinates 1 and 2), the phases scaled into it.
SimulationResult ShortTake() {
  SimulatorOptions options = DefaultPreset();
  const double scale = 3.0 / options.duration_s;
  options.duration_s = 3.0;
  for (PhaseOptions& phase : options.phases) {
    phase.start_s *= scale;
    phase.end_s *= scale;
  }
  for (OccluderOptions& occluder : options.effects.occluders) {
    occluder.start_s *= scale;
    occluder.end_s *= scale;
  }
  for (StrongLightOptions& light : options.effects.strong_light) {
    light.start_s *= scale;
    light.end_s *= scale;
  }
  return Simulate(options);
}

class LoadDeviceStreamsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { sim_ = new SimulationResult(ShortTake()); }
  static void TearDownTestSuite() {
    delete sim_;
    sim_ = nullptr;
  }

  void SetUp() override {
    dir_ = std::make_unique<TestDir>("session");
    ASSERT_EQ(sim_->streams.size(), 3u);
    for (std::size_t d = 0; d < sim_->streams.size(); ++d) {
      paths_.push_back(dir_->path() / ("device" + std::to_string(d) + ".kmbs"));
      const Status written = WriteBodyStream(paths_.back(), sim_->streams[d]);
      ASSERT_TRUE(written.ok()) << written.ToString();
    }
  }

  static SimulationResult* sim_;
  std::unique_ptr<TestDir> dir_;
  std::vector<fs::path> paths_;  // device<d>.kmbs = simulated device d
};
SimulationResult* LoadDeviceStreamsTest::sim_ = nullptr;

TEST_F(LoadDeviceStreamsTest, MasterFirstOthersInGivenOrderDeviceIndexRenumbered) {
  const std::vector<DeviceStream>& truth = sim_->streams;
  ASSERT_EQ(truth[0].info.role, DeviceRole::kMaster);
  ASSERT_EQ(truth[1].info.role, DeviceRole::kSubordinate);
  ASSERT_EQ(truth[2].info.role, DeviceRole::kSubordinate);
  ASSERT_FALSE(truth[0].frames.empty());
  // Given: subordinate 2, master, subordinate 1. Session order: master, subordinate 2, subordinate 1.
  StatusOr<std::vector<DeviceStream>> loaded = LoadDeviceStreams({paths_[2], paths_[0], paths_[1]});
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  ASSERT_EQ(loaded->size(), 3u);
  const std::size_t expected_source[3] = {0, 2, 1};
  for (std::size_t position = 0; position < 3; ++position) {
    const DeviceStream& got = (*loaded)[position];
    const DeviceStream& want = truth[expected_source[position]];
    SCOPED_TRACE("session position " + std::to_string(position));
    EXPECT_EQ(got.info.serial, want.info.serial);
    EXPECT_EQ(got.info.role, want.info.role);
    EXPECT_EQ(got.info.subordinate_delay_off_master_us, want.info.subordinate_delay_off_master_us);
    EXPECT_EQ(got.info.depth_delay_off_color_us, want.info.depth_delay_off_color_us);
    ASSERT_EQ(got.frames.size(), want.frames.size());
    for (std::size_t f = 0; f < got.frames.size(); ++f) {
      // device_index is the session position, not the simulator's device number nor the reader's 0.
      ASSERT_EQ(got.frames[f].device_index, static_cast<int>(position)) << "frame " << f;
      ASSERT_EQ(got.frames[f].device_timestamp, want.frames[f].device_timestamp) << "frame " << f;
      ASSERT_EQ(got.frames[f].bodies.size(), want.frames[f].bodies.size()) << "frame " << f;
    }
    // The joints come back as written (binary32 both ways: exact).
    for (std::size_t f = 0; f < got.frames.size(); ++f) {
      if (got.frames[f].bodies.empty()) continue;
      const Body& a = got.frames[f].bodies[0];
      const Body& b = want.frames[f].bodies[0];
      EXPECT_EQ(a.id, b.id);
      for (int j = 0; j < kNumJoints; ++j) {
        EXPECT_EQ(a.joints[j].position_mm, b.joints[j].position_mm) << "joint " << j;
        EXPECT_EQ(a.joints[j].confidence, b.joints[j].confidence) << "joint " << j;
      }
      break;
    }
  }
  // The simulator numbered subordinate 2's frames 2; in this session it is device 1.
  EXPECT_EQ(truth[2].frames[0].device_index, 2);
}

TEST_F(LoadDeviceStreamsTest, AnUnknownExtensionIsAnErrorNamingThePath) {
  const fs::path odd = dir_->path() / "device1.txt";
  fs::copy_file(paths_[1], odd);  // a valid body stream, under a name that says otherwise
  StatusOr<std::vector<DeviceStream>> loaded = LoadDeviceStreams({paths_[0], odd});
  ASSERT_FALSE(loaded.ok());
  EXPECT_EQ(loaded.status().code(), StatusCode::kInvalidArgument);
  const std::string message = loaded.status().message();
  EXPECT_EQ(message.rfind(odd.string(), 0), 0u) << message;
  EXPECT_NE(message.find("'.txt'"), std::string::npos) << message;
  EXPECT_EQ(message.find(paths_[0].string()), std::string::npos) << message;
}

TEST_F(LoadDeviceStreamsTest, TheSameDeviceTwiceNamesTheCopy) {
  const fs::path copy = dir_->path() / "master_again.kmbs";
  fs::copy_file(paths_[0], copy);
  StatusOr<std::vector<DeviceStream>> loaded = LoadDeviceStreams({paths_[0], paths_[1], copy});
  ASSERT_FALSE(loaded.ok());
  EXPECT_EQ(loaded.status().code(), StatusCode::kInvalidArgument);
  const std::string message = loaded.status().message();
  EXPECT_EQ(message.rfind(copy.string(), 0), 0u) << message;
  EXPECT_NE(message.find("'" + sim_->streams[0].info.serial + "'"), std::string::npos) << message;
}

TEST_F(LoadDeviceStreamsTest, NoPathsAndMissingFilesAreErrors) {
  StatusOr<std::vector<DeviceStream>> none = LoadDeviceStreams({});
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kInvalidArgument);
  const fs::path missing = dir_->path() / "absent.kmbs";
  StatusOr<std::vector<DeviceStream>> absent = LoadDeviceStreams({paths_[0], missing});
  ASSERT_FALSE(absent.ok());
  EXPECT_NE(absent.status().message().find(missing.string()), std::string::npos) << absent.status().message();
}

TEST(DefaultSerial, TheExtractorsFixedNamesTakeTheFolderOthersTheStem) {
  EXPECT_EQ(DefaultSerial("take/device0/positions_3d.csv"), "device0");
  EXPECT_EQ(DefaultSerial("take/kinect_b/AZURE_POSITIONS.csv"), "kinect_b");
  EXPECT_EQ(DefaultSerial("positions_3d.csv"), "positions_3d");  // no folder: the stem
  EXPECT_EQ(DefaultSerial("take/device0/left_positions_3d.csv"), "left_positions_3d");
  EXPECT_EQ(DefaultSerial("take/sub1.json"), "sub1");
}

TEST(DefaultSerial, TwoExtractorFoldersLoadAsTwoDevicesWithANote) {
  // The extractor's usual layout: one folder per device, the same file names in each (issue 13).
  TestDir dir("default_serial");
  const fs::path data = fs::path(KINMOCAP_TEST_DATA_DIR) / "pymocapviewer-azure-vicon";
  std::vector<fs::path> paths;
  for (const char* device : {"device0", "device1"}) {
    fs::create_directories(dir.path() / device);
    fs::copy_file(data / "azure_positions.csv", dir.path() / device / "positions_3d.csv");
    fs::copy_file(data / "azure_orientations.csv", dir.path() / device / "orientations_3d.csv");
    paths.push_back(dir.path() / device / "positions_3d.csv");
  }
  StatusOr<std::vector<DeviceStream>> loaded = LoadDeviceStreams(paths);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  ASSERT_EQ(loaded->size(), 2u);
  EXPECT_EQ((*loaded)[0].info.serial, "device0");
  EXPECT_EQ((*loaded)[1].info.serial, "device1");
  bool noted = false;
  for (const std::string& note : (*loaded)[1].info.notes) {
    noted = noted || note.find("serial 'device1' from the folder name") != std::string::npos;
  }
  EXPECT_TRUE(noted);
}

// --- Clock mode names
// ---------------------------------------------------------------------------------------

TEST(ClockMode, NamesRoundTrip) {
  EXPECT_EQ(ClockModeName(ClockMode::kDevice), "device");
  EXPECT_EQ(ClockModeName(ClockMode::kAuto), "auto");
  EXPECT_EQ(ClockModeName(ClockMode::kMotion), "motion");
  for (const ClockMode mode : {ClockMode::kDevice, ClockMode::kAuto, ClockMode::kMotion}) {
    EXPECT_EQ(ClockModeFromName(ClockModeName(mode)), mode) << ClockModeName(mode);
  }
  EXPECT_EQ(ClockModeFromName(""), std::nullopt);
  EXPECT_EQ(ClockModeFromName("constant_offset"), std::nullopt);  // a report method, not a mode
  EXPECT_EQ(ClockModeFromName("hardware"), std::nullopt);
  EXPECT_EQ(ClockModeFromName("auto "), std::nullopt);
}

TEST(ClockMode, DefaultIsAuto) { EXPECT_EQ(SessionSyncOptions().clock, ClockMode::kAuto); }

// --- ApplyRig
// -----------------------------------------------------------------------------------------------

// One frame of one body; joint j at `positions[j]` when given, the others at the origin (NONE).
DeviceStream OneFrameStream(const std::string& serial,
                            DeviceRole role,
                            const std::vector<std::pair<JointId, Eigen::Vector3f>>& positions) {
  DeviceStream stream;
  stream.info = Info(serial, role);
  stream.info.source = serial + ".kmbs";
  BodyFrame frame;
  frame.device_timestamp = std::chrono::microseconds(1000);
  Body body;
  body.id = 1;
  for (const auto& [joint, position] : positions) {
    body.joint(joint).position_mm = position;
    body.joint(joint).confidence = Confidence::kMedium;
  }
  frame.bodies.push_back(body);
  stream.frames.push_back(frame);
  return stream;
}

DeviceExtrinsics Extrinsics(const std::string& serial,
                            DeviceRole role,
                            const Rigid3d& master_depth_from_device_depth,
                            double depth_offset_mm) {
  DeviceExtrinsics device;
  device.serial = serial;
  device.role = role;
  device.master_depth_from_device_depth = master_depth_from_device_depth;
  device.depth_offset_mm = depth_offset_mm;
  return device;
}

class ApplyRigByHand : public ::testing::Test {
 protected:
  void SetUp() override {
    // Master M sees its pelvis at (300, 400, 0) mm; S1 at (1200, -900, 2000) (|p| = 2500 mm) and its
    // head at (0, 0, 1000); S2 at (0, -600, 800) (|p| = 1000 mm).
    streams_.push_back(OneFrameStream("M", DeviceRole::kMaster, {{JointId::kPelvis, {300, 400, 0}}}));
    streams_.push_back(
        OneFrameStream("S1",
                       DeviceRole::kSubordinate,
                       {{JointId::kPelvis, {1200, -900, 2000}}, {JointId::kHead, {0, 0, 1000}}}));
    streams_.push_back(OneFrameStream("S2", DeviceRole::kSubordinate, {{JointId::kPelvis, {0, -600, 800}}}));
    // The rig lists the devices in another order than the session: matched by serial.
    const Rigid3d quarter_turn_about_z(
        Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
        Eigen::Vector3d(1000, 0, 0));
    const Rigid3d half_turn_about_y(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY())),
                                    Eigen::Vector3d(0, 0, 5000));
    rig_.devices = {Extrinsics("M", DeviceRole::kMaster, Rigid3d::Identity(), 0.0),
                    Extrinsics("S2", DeviceRole::kSubordinate, half_turn_about_y, -50.0),
                    Extrinsics("S1", DeviceRole::kSubordinate, quarter_turn_about_z, 100.0)};
    rig_.master_color_from_master_depth =
        Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-32, -2, 4));
  }

  std::vector<DeviceStream> streams_;
  RigCalibration rig_;
};

TEST_F(ApplyRigByHand, JointsMoveAlongTheRayByTheOffset) {
  StatusOr<RigStreams> placed = ApplyRig(streams_, rig_);
  ASSERT_TRUE(placed.ok()) << placed.status().ToString();
  ASSERT_EQ(placed->streams.size(), 3u);
  // Master: offset 0, unchanged.
  EXPECT_EQ(placed->streams[0].frames[0].bodies[0].joint(JointId::kPelvis).position_mm,
            Eigen::Vector3f(300, 400, 0));
  // S1, offset +100 mm (reported farther): p (1 - 100 / 2500) = 0.96 p = (1152, -864, 1920); the head
  // at 1000 mm -> 900 mm; joints at the origin stay there.
  const Body& s1 = placed->streams[1].frames[0].bodies[0];
  const Eigen::Vector3f pelvis = s1.joint(JointId::kPelvis).position_mm;
  EXPECT_NEAR(pelvis.x(), 1152.0f, 1e-3f);
  EXPECT_NEAR(pelvis.y(), -864.0f, 1e-3f);
  EXPECT_NEAR(pelvis.z(), 1920.0f, 1e-3f);
  EXPECT_NEAR(pelvis.norm(), 2400.0f, 1e-3f);
  const Eigen::Vector3f head = s1.joint(JointId::kHead).position_mm;
  EXPECT_NEAR(head.x(), 0.0f, 1e-6f);
  EXPECT_NEAR(head.y(), 0.0f, 1e-6f);
  EXPECT_NEAR(head.z(), 900.0f, 1e-3f);
  EXPECT_EQ(s1.joint(JointId::kNeck).position_mm, Eigen::Vector3f::Zero());
  // S2, offset -50 mm (reported nearer): moved 50 mm outward, (0, -600, 800) * 1.05 = (0, -630, 840).
  const Eigen::Vector3f s2 = placed->streams[2].frames[0].bodies[0].joint(JointId::kPelvis).position_mm;
  EXPECT_NEAR(s2.x(), 0.0f, 1e-6f);
  EXPECT_NEAR(s2.y(), -630.0f, 1e-3f);
  EXPECT_NEAR(s2.z(), 840.0f, 1e-3f);
  // Everything else is copied: timestamps, confidences, metadata; the input is untouched.
  EXPECT_EQ(placed->streams[1].frames[0].device_timestamp, std::chrono::microseconds(1000));
  EXPECT_EQ(s1.joint(JointId::kPelvis).confidence, Confidence::kMedium);
  EXPECT_EQ(placed->streams[1].info.serial, "S1");
  EXPECT_EQ(streams_[1].frames[0].bodies[0].joint(JointId::kPelvis).position_mm,
            Eigen::Vector3f(1200, -900, 2000));
}

TEST_F(ApplyRigByHand, MasterColorFromDeviceDepthIsComposedPerSerial) {
  StatusOr<RigStreams> placed = ApplyRig(streams_, rig_);
  ASSERT_TRUE(placed.ok()) << placed.status().ToString();
  ASSERT_EQ(placed->master_color_from_device_depth.size(), 3u);
  const Eigen::Vector3d p(1, 2, 3);
  auto expect_near = [](const Eigen::Vector3d& got, const Eigen::Vector3d& want) {
    EXPECT_NEAR((got - want).norm(), 0.0, 1e-9) << got.transpose() << " vs " << want.transpose();
  };
  // Master: only the factory depth -> colour shift: (1, 2, 3) + (-32, -2, 4) = (-31, 0, 7).
  expect_near(placed->master_color_from_device_depth[0] * p, {-31, 0, 7});
  // S1 (session 1, rig 2): quarter turn about z (x, y, z) -> (-y, x, z) = (-2, 1, 3), + (1000, 0, 0)
  // = (998, 1, 3), then + (-32, -2, 4) = (966, -1, 7).
  expect_near(placed->master_color_from_device_depth[1] * p, {966, -1, 7});
  // S2 (session 2, rig 1): half turn about y (x, y, z) -> (-x, y, -z) = (-1, 2, -3), + (0, 0, 5000)
  // = (-1, 2, 4997), then + (-32, -2, 4) = (-33, 0, 5001).
  expect_near(placed->master_color_from_device_depth[2] * p, {-33, 0, 5001});
}

TEST_F(ApplyRigByHand, ADeviceMissingFromEitherSideIsAnError) {
  RigCalibration without_s2 = rig_;
  without_s2.devices.erase(without_s2.devices.begin() + 1);
  StatusOr<RigStreams> missing = ApplyRig(streams_, without_s2);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(missing.status().message().find("'S2'"), std::string::npos) << missing.status().message();
  EXPECT_NE(missing.status().message().find("S2.kmbs"), std::string::npos) << missing.status().message();

  RigCalibration extra = rig_;
  extra.devices.push_back(Extrinsics("X9", DeviceRole::kSubordinate, Rigid3d::Identity(), 0.0));
  StatusOr<RigStreams> unknown = ApplyRig(streams_, extra);
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("'X9'"), std::string::npos) << unknown.status().message();
}

// ApplyRig on the simulated take with the rig CalibrateSession found, its depth offsets set by hand:
// every joint of a device moves along its ray (same direction from the depth camera) by that device's
// offset, and nothing else changes.
TEST(ApplyRigOnCalibratedTake, EveryJointMovesByItsDevicesOffset) {
  const SimulationResult sim = ShortTake();
  StatusOr<CalibrateSessionResult> calibration = CalibrateSession(sim.streams, CalibrateSessionOptions());
  ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
  RigCalibration rig = calibration->rig;
  ASSERT_EQ(rig.devices.size(), 3u);
  const double offsets[3] = {0.0, 25.0, -40.0};
  for (int d = 0; d < 3; ++d) {
    const std::optional<int> index = rig.FindSerial(sim.streams[d].info.serial);
    ASSERT_TRUE(index.has_value());
    rig.devices[*index].depth_offset_mm = offsets[d];
  }
  StatusOr<RigStreams> placed = ApplyRig(sim.streams, rig);
  ASSERT_TRUE(placed.ok()) << placed.status().ToString();
  for (int d = 0; d < 3; ++d) {
    SCOPED_TRACE("device " + std::to_string(d));
    EXPECT_NEAR((placed->master_color_from_device_depth[d].ToMatrix4() -
                 rig.MasterColorFromDeviceDepth(d).ToMatrix4())
                    .norm(),
                0.0,
                1e-12);
    const std::vector<BodyFrame>& before = sim.streams[d].frames;
    const std::vector<BodyFrame>& after = placed->streams[d].frames;
    ASSERT_EQ(before.size(), after.size());
    int checked = 0;
    for (std::size_t f = 0; f < before.size(); ++f) {
      ASSERT_EQ(before[f].bodies.size(), after[f].bodies.size());
      for (std::size_t b = 0; b < before[f].bodies.size(); ++b) {
        for (int j = 0; j < kNumJoints; ++j) {
          const Joint& in = before[f].bodies[b].joints[j];
          const Joint& out = after[f].bodies[b].joints[j];
          ASSERT_EQ(in.confidence, out.confidence);
          const Eigen::Vector3d p = in.position_mm.cast<double>();
          const Eigen::Vector3d q = out.position_mm.cast<double>();
          if (p.norm() < 1.0) continue;
          // |p| - |q| = offset (float positions: a few ulp of ~3 m), and q parallel to p.
          ASSERT_NEAR(p.norm() - q.norm(), offsets[d], 2e-3) << "frame " << f << " joint " << j;
          ASSERT_NEAR(p.normalized().cross(q.normalized()).norm(), 0.0, 1e-6)
              << "frame " << f << " joint " << j;
          ASSERT_GT(p.dot(q), 0.0);
          ++checked;
        }
      }
    }
    EXPECT_GT(checked, 1000);
  }
}

}  // namespace
}  // namespace kinmocap
