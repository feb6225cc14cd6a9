// `kinmocap track` called directly (RunTrackImpl) on synthetic k4arecorder recordings of a simulated rig
// (tests/io/synthetic_recording.h, depth frames tagged for the stand-in tracker) with kinmocap's stand-in SDK
// libraries: the body streams it writes must hold the simulator's bodies at the recordings' timestamps with
// the recordings' device metadata, the offline_processor JSON must read back to the same frames, and a
// missing SDK or two recordings of one device are one clear error with nothing written.
#include "kinmocap/device/standin_rig.h"
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/offline_processor_reader.h"
#include "kinmocap/pipeline/standin_rig_of_simulation.h"
#include "kinmocap/sim/simulator.h"

#include "commands/commands.h"
#include "io/synthetic_recording.h"

#include <cstdlib>
#include <gtest/gtest.h>
#include <sstream>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

class TrackCommand : public ::testing::Test {
 protected:
  void SetUp() override {
    setenv("KINMOCAP_STANDIN_DIR", fs::path(KINMOCAP_K4A_STANDIN).parent_path().c_str(), 1);
    SimulatorOptions options = *PresetByName("two_people");
    options.duration_s = 1.0;
    sim_ = Simulate(options);
    StandinRig rig = StandinRigOfSimulation(sim_);
    for (std::size_t d = 0; d < rig.devices.size(); ++d) {
      StandinDevice& device = rig.devices[d];
      device.tracker_latency_ms = 2.0;
      testing::SyntheticSpec spec;
      spec.role = d == 0 ? "MASTER" : "SUBORDINATE";
      spec.serial = device.serial;
      spec.start_offset_ns = device.stream.frames.front().device_timestamp.count() * 1000;
      spec.color.reset();
      spec.fps = 30;
      spec.frames = static_cast<int>(device.stream.frames.size());
      spec.calibration_json = FactoryCalibrationToJson(device.calibration);
      spec.depth_tag_device = static_cast<std::uint32_t>(d);
      specs_.push_back(spec);
      recordings_.push_back(dir_.path() / ("dev" + std::to_string(d) + ".mkv"));
      ASSERT_TRUE(testing::WriteSyntheticRecording(recordings_.back(), spec));
    }
    script_ = dir_.path() / "rig.kmsr";
    ASSERT_TRUE(WriteStandinRig(script_, rig).ok());
  }
  void TearDown() override {
    unsetenv("KINMOCAP_STANDIN_DIR");
    unsetenv(kStandinRigVariable);
  }

  testing::TempDir dir_{"kinmocap_track_cmd_"};
  SimulationResult sim_;
  std::vector<testing::SyntheticSpec> specs_;
  std::vector<fs::path> recordings_;
  fs::path script_;
};

TEST_F(TrackCommand, WritesOneBodyStreamPerRecordingWithTheSimulatorsBodies) {
  TrackCommandOptions command;
  command.recordings = recordings_;
  command.out_dir = dir_.path() / "bodies";
  command.standin_rig = script_;
  command.tracker_mode = "cpu";
  command.offline_json = true;
  std::vector<std::string> before;
  for (const fs::path& path : recordings_) before.push_back(testing::ReadBytes(path));
  std::ostringstream out;
  const Status status = RunTrackImpl(command, out);
  ASSERT_TRUE(status.ok()) << status.message();
  EXPECT_NE(out.str().find("(kinmocap's stand-in)"), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("next: kinmocap calibrate"), std::string::npos) << out.str();
  for (std::size_t d = 0; d < sim_.streams.size(); ++d) {
    const DeviceStream& truth = sim_.streams[d];
    const fs::path kmbs = command.out_dir / (truth.info.serial + ".kmbs");
    auto stream = ReadBodyStream(kmbs);
    ASSERT_TRUE(stream.ok()) << stream.status().message();
    EXPECT_EQ(stream->info.serial, truth.info.serial);
    EXPECT_EQ(stream->info.role, d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate);
    EXPECT_TRUE(stream->info.calibration.has_value());
    ASSERT_EQ(stream->frames.size(), truth.frames.size());
    for (std::size_t i = 0; i < truth.frames.size(); ++i) {
      EXPECT_EQ(stream->frames[i].device_timestamp.count(),
                specs_[d].start_offset_ns / 1000 + static_cast<std::int64_t>(i) * 33000);
      ASSERT_EQ(stream->frames[i].bodies.size(), truth.frames[i].bodies.size()) << "frame " << i;
      for (std::size_t b = 0; b < truth.frames[i].bodies.size(); ++b) {
        EXPECT_EQ(stream->frames[i].bodies[b].id, truth.frames[i].bodies[b].id);
        EXPECT_EQ(stream->frames[i].bodies[b].joints[3].position_mm.cast<float>(),
                  truth.frames[i].bodies[b].joints[3].position_mm.cast<float>());
      }
    }
    auto json = ReadOfflineProcessorJson(command.out_dir / (truth.info.serial + ".json"));
    ASSERT_TRUE(json.ok()) << json.status().message();
    ASSERT_EQ(json->frames.size(), truth.frames.size());
    EXPECT_EQ(json->frames.back().device_timestamp, stream->frames.back().device_timestamp);
  }
  // The inputs are untouched.
  for (std::size_t d = 0; d < recordings_.size(); ++d)
    EXPECT_EQ(testing::ReadBytes(recordings_[d]), before[d]);
}

TEST_F(TrackCommand, NoSdkIsOneClearErrorAndNothingIsWritten) {
  TrackCommandOptions command;
  command.recordings = {recordings_[0]};
  command.out_dir = dir_.path() / "bodies";
  command.library = (dir_.path() / "nowhere" / "libk4a.so.1.4").string();
  std::ostringstream out;
  const Status status = RunTrackImpl(command, out);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("cannot load the Azure Kinect Sensor SDK"), std::string::npos)
      << status.message();
  EXPECT_NE(status.message().find("KINMOCAP_K4A_LIBRARY"), std::string::npos) << status.message();
  EXPECT_FALSE(fs::exists(command.out_dir));
}

TEST_F(TrackCommand, TwoRecordingsOfOneDeviceAreRefused) {
  TrackCommandOptions command;
  fs::copy_file(recordings_[1], dir_.path() / "copy.mkv");
  command.recordings = {recordings_[1], dir_.path() / "copy.mkv"};
  command.out_dir = dir_.path() / "bodies";
  command.standin_rig = script_;
  std::ostringstream out;
  const Status status = RunTrackImpl(command, out);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("are of the same device (" + specs_[1].serial + ")"), std::string::npos)
      << status.message();
  EXPECT_FALSE(fs::exists(command.out_dir));
}

}  // namespace
}  // namespace kinmocap
