// `kinmocap track`'s pipeline against the stand-in SDK libraries (device/standin): recordings written by
// the project's Matroska test writer (tests/io/synthetic_recording.h) from a simulated rig, each depth frame
// tagged with its script device and frame, so the stand-in tracker returns the simulator's bodies of that
// capture. TrackRecording must give one body frame per capture at the capture's depth timestamp with exactly
// those bodies, the device's metadata from the recording, the tracker configured as asked; and clear errors
// for recordings it cannot track.
#include "kinmocap/pipeline/offline_tracking.h"

#include "kinmocap/device/standin_rig.h"
#include "kinmocap/pipeline/standin_rig_of_simulation.h"
#include "kinmocap/sim/simulator.h"

#include "io/synthetic_recording.h"

#include <cstdlib>
#include <gtest/gtest.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

class OfflineTracking : public ::testing::Test {
 protected:
  void SetUp() override {
    SimulatorOptions options = *PresetByName("two_people");
    options.duration_s = 1.5;
    sim_ = Simulate(options);
    rig_ = StandinRigOfSimulation(sim_);
    for (StandinDevice& device : rig_.devices) device.tracker_latency_ms = 5.0;
    script_ = dir_.path() / "rig.kmsr";
    ASSERT_TRUE(WriteStandinRig(script_, rig_).ok());
    setenv(kStandinRigVariable, script_.c_str(), 1);
    setenv(kStandinLogVariable, (dir_.path() / "standin.log").c_str(), 1);
    auto k4a = K4aLibrary::Load(KINMOCAP_K4A_STANDIN);
    ASSERT_TRUE(k4a.ok()) << k4a.status().message();
    auto k4abt = K4abtLibrary::Load(*k4a, KINMOCAP_K4ABT_STANDIN);
    ASSERT_TRUE(k4abt.ok()) << k4abt.status().message();
    k4abt_ = *k4abt;
  }
  void TearDown() override {
    unsetenv(kStandinRigVariable);
    unsetenv(kStandinLogVariable);
  }

  // Device d's recording as k4arecorder would have written it, frames tagged for the stand-in tracker.
  testing::SyntheticSpec Spec(std::size_t d) const {
    const DeviceStream& stream = sim_.streams[d];
    testing::SyntheticSpec spec;
    spec.role = d == 0 ? "MASTER" : "SUBORDINATE";
    spec.serial = stream.info.serial;
    spec.start_offset_ns = stream.frames.front().device_timestamp.count() * 1000;
    spec.color.reset();
    spec.fps = 30;
    spec.frames = static_cast<int>(stream.frames.size());
    spec.calibration_json = FactoryCalibrationToJson(rig_.devices[d].calibration);
    spec.depth_tag_device = static_cast<std::uint32_t>(d);
    return spec;
  }

  testing::TempDir dir_{"kinmocap_track_"};
  SimulationResult sim_;
  StandinRig rig_;
  fs::path script_;
  std::shared_ptr<const K4abtLibrary> k4abt_;
};

TEST_F(OfflineTracking, EachCaptureGivesTheSimulatorsBodiesAtItsDepthTimestamp) {
  for (std::size_t d = 0; d < sim_.streams.size(); ++d) {
    const testing::SyntheticSpec spec = Spec(d);
    const fs::path path = dir_.path() / (spec.serial + ".mkv");
    ASSERT_TRUE(testing::WriteSyntheticRecording(path, spec));
    std::vector<TrackProgress> reports;
    TrackRecordingOptions options;
    options.tracker.processing_mode = TrackerProcessingMode::kCpu;
    auto tracked =
        TrackRecording(path, k4abt_, options, [&](const TrackProgress& p) { reports.push_back(p); });
    ASSERT_TRUE(tracked.ok()) << tracked.status().message();
    const DeviceStream& truth = sim_.streams[d];
    EXPECT_EQ(tracked->stream.info.serial, truth.info.serial);
    EXPECT_EQ(tracked->stream.info.role, d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate);
    ASSERT_TRUE(tracked->stream.info.calibration.has_value());
    EXPECT_EQ(tracked->captures, spec.frames);
    EXPECT_EQ(tracked->captures_without_depth, 0);
    ASSERT_EQ(tracked->stream.frames.size(), truth.frames.size());
    std::int64_t with_bodies = 0;
    for (std::size_t i = 0; i < truth.frames.size(); ++i) {
      const BodyFrame& got = tracked->stream.frames[i];
      const BodyFrame& want = truth.frames[i];
      // The recording's capture time: block time (whole ms, 33 ms apart at 30 fps) + K4A_START_OFFSET_NS.
      EXPECT_EQ(got.device_timestamp.count(),
                spec.start_offset_ns / 1000 + static_cast<std::int64_t>(i) * 33000)
          << "frame " << i;
      ASSERT_EQ(got.bodies.size(), want.bodies.size()) << "frame " << i;
      with_bodies += got.bodies.empty() ? 0 : 1;
      for (std::size_t b = 0; b < want.bodies.size(); ++b) {
        EXPECT_EQ(got.bodies[b].id, want.bodies[b].id);
        for (int j = 0; j < kNumJoints; ++j) {
          const Joint& g = got.bodies[b].joints[static_cast<std::size_t>(j)];
          const Joint& w = want.bodies[b].joints[static_cast<std::size_t>(j)];
          EXPECT_EQ(g.confidence, w.confidence);
          // float32 through the stand-in's script, exact.
          EXPECT_EQ(g.position_mm.cast<float>(), w.position_mm.cast<float>())
              << "frame " << i << " joint " << j;
        }
      }
    }
    EXPECT_EQ(tracked->frames_with_bodies, with_bodies);
    EXPECT_GT(with_bodies, 0);
    ASSERT_FALSE(reports.empty());
    EXPECT_TRUE(reports.back().done);
    EXPECT_EQ(reports.back().captures, spec.frames);
  }
  // The SDK was asked as the options say: the recording's calibration through k4a_calibration_get_from_raw
  // (NFOV_2X2BINNED = 1, colour off), a CPU tracker (K4ABT_TRACKER_PROCESSING_MODE_CPU = 1).
  const std::string log = testing::ReadBytes(dir_.path() / "standin.log");
  EXPECT_NE(log.find("k4a_calibration_get_from_raw size="), std::string::npos) << log;
  EXPECT_NE(log.find("depth_mode=1 color_resolution=0 result=SUCCEEDED"), std::string::npos) << log;
  EXPECT_NE(log.find("k4abt_tracker_create sensor_orientation=0 processing_mode=1 gpu_device_id=0"),
            std::string::npos)
      << log;
}

TEST_F(OfflineTracking, DepthOnlyAndTheLiteModelAndAnOrientationReachTheTracker) {
  testing::SyntheticSpec spec = Spec(1);
  spec.ir = false;
  spec.frames = 10;
  const fs::path path = dir_.path() / "sub.mkv";
  ASSERT_TRUE(testing::WriteSyntheticRecording(path, spec));
  TrackRecordingOptions options;
  options.tracker.model = TrackerModel::kLite;
  options.tracker.sensor_orientation = SensorOrientation::kFlip180;
  auto tracked = TrackRecording(path, k4abt_, options, {});
  ASSERT_TRUE(tracked.ok()) << tracked.status().message();
  EXPECT_EQ(tracked->stream.frames.size(), 10u);
  EXPECT_EQ(tracked->stream.frames[3].bodies.size(), sim_.streams[1].frames[3].bodies.size());
  const std::string log = testing::ReadBytes(dir_.path() / "standin.log");
  EXPECT_NE(log.find(std::string("sensor_orientation=3 processing_mode=0 gpu_device_id=0 model_path=") +
                     kLiteModelFile),
            std::string::npos)
      << log;
}

TEST_F(OfflineTracking, CopiedAndSharedPixelsBothReachTheTracker) {
  // The tracker directly: a padded depth image (stride > 2 x width) carrying frame 7's tag of device 2, once
  // copied (no owner: k4a_image_create) and once shared (owner: k4a_image_create_from_buffer).
  auto tracker = OfflineTracker::Create(k4abt_,
                                        FactoryCalibrationToJson(rig_.devices[2].calibration),
                                        DepthMode::kNfov2x2Binned,
                                        ColorResolution::kOff,
                                        {},
                                        "direct");
  ASSERT_TRUE(tracker.ok()) << tracker.status().message();
  constexpr int kWidth = 320, kHeight = 288, kStride = 2 * kWidth + 64;
  auto pixels = std::make_shared<std::vector<std::uint16_t>>(kStride / 2 * kHeight, 1234);
  standin::WriteDepthTag(pixels->data(), kWidth, 2, 7);
  std::vector<BodyFrame> frames;
  for (const bool shared : {false, true}) {
    Image16View depth{
        pixels->data(), kWidth, kHeight, kStride, std::chrono::microseconds(shared ? 2000 : 1000), nullptr};
    if (shared) depth.owner = pixels;
    ASSERT_TRUE((*tracker)->Enqueue(depth, nullptr, &frames).ok());
  }
  pixels.reset();  // the shared image keeps its pixels alive until the tracker releases it
  ASSERT_TRUE((*tracker)->Finish(&frames).ok());
  ASSERT_EQ(frames.size(), 2u);
  for (const BodyFrame& frame : frames) {
    ASSERT_EQ(frame.bodies.size(), sim_.streams[2].frames[7].bodies.size());
    EXPECT_EQ(frame.bodies[0].joints[0].position_mm.cast<float>(),
              sim_.streams[2].frames[7].bodies[0].joints[0].position_mm.cast<float>());
  }
  EXPECT_EQ(frames[0].device_timestamp.count(), 1000);
  EXPECT_EQ(frames[1].device_timestamp.count(), 2000);
  EXPECT_EQ((*tracker)->in_flight(), 0);
}

TEST_F(OfflineTracking, ARecordingWithoutTheTagGivesFramesWithoutBodies) {
  // A real recording (the pyk4a sample, tests/data) has real depth images: the stand-in sees nobody in them.
  const fs::path real = testing::PyK4aRecordingDir() / "recording.mkv";
  auto tracked = TrackRecording(real, k4abt_, {}, {});
  ASSERT_TRUE(tracked.ok()) << tracked.status().message();
  EXPECT_GT(tracked->captures, 0);
  EXPECT_EQ(static_cast<std::int64_t>(tracked->stream.frames.size()),
            tracked->captures - tracked->captures_without_depth);
  EXPECT_EQ(tracked->frames_with_bodies, 0);
  EXPECT_FALSE(tracked->stream.info.serial.empty());
}

TEST_F(OfflineTracking, RecordingsItCannotTrackAreClearErrors) {
  testing::SyntheticSpec no_calibration = Spec(0);
  no_calibration.calibration = false;
  ASSERT_TRUE(testing::WriteSyntheticRecording(dir_.path() / "nocal.mkv", no_calibration));
  auto result = TrackRecording(dir_.path() / "nocal.mkv", k4abt_, {}, {});
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("nocal.mkv"), std::string::npos) << result.status().message();
  EXPECT_NE(result.status().message().find("calibration"), std::string::npos) << result.status().message();

  testing::SyntheticSpec no_depth = Spec(0);
  no_depth.depth = false;
  no_depth.ir = true;
  no_depth.depth_mode = "PASSIVE_IR";
  ASSERT_TRUE(testing::WriteSyntheticRecording(dir_.path() / "ir.mkv", no_depth));
  result = TrackRecording(dir_.path() / "ir.mkv", k4abt_, {}, {});
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("ir.mkv"), std::string::npos) << result.status().message();

  testing::WriteBytes(dir_.path() / "not.mkv", "this is not a recording");
  result = TrackRecording(dir_.path() / "not.mkv", k4abt_, {}, {});
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("not.mkv"), std::string::npos) << result.status().message();
}

}  // namespace
}  // namespace kinmocap
