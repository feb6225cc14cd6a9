// `kinmocap calibrate --board SPEC RECORDING.mkv...` end to end: the ChArUco board of simulate-board
// moved through the simulator's default rig (3 devices on a ring), rendered through each device's
// factory colour intrinsics, packed into one synthetic k4arecorder recording per device
// (tests/io/synthetic_recording.h: MJPG_720P colour only, the device's factory calibration.json
// attached, K4A_WIRED_SYNC_MODE, K4A_SUBORDINATE_DELAY_NS = 160 µs · i and K4A_START_OFFSET_NS so
// that the frames carry the sequence's device timestamps). The files are given in shuffled order
// (the MASTER must be found by its tag), sub1's recording starts one frame early with a board view
// of its own, and sub2 drops a frame, so views must be matched by device timestamp, not by index.
// The written rig calibration must match the true rig.
#include "kinmocap/calib/board.h"
#include "kinmocap/camera/calibration.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/sim/board_renderer.h"
#include "kinmocap/sim/rig.h"
#include "kinmocap/sim/simulator.h"

#include "commands/board_commands.h"
#include "io/synthetic_recording.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <gtest/gtest.h>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using std::chrono::microseconds;

constexpr char kBoard[] = "charuco:5x7:150mm:90mm:DICT_4X4_50";  // simulate-board's default
constexpr int kViews = 20;  // 12 pass too (worst 1.3 mm); the goal is stated for 30
constexpr std::uint64_t kSeed = 1;
constexpr int kFps = 5;  // the recordings' frame rate: one view per frame
constexpr microseconds kFramePeriod(200'000);
constexpr int kDroppedView = 5;  // sub2 has no colour block for this view (a dropped frame)

double RotationDeg(const Rigid3d& a, const Rigid3d& b) {
  const Eigen::Quaterniond difference = a.rotation.inverse() * b.rotation;
  return 2.0 * std::acos(std::min(1.0, std::abs(difference.w()))) * 180.0 / M_PI;
}

TEST(BoardRecording, CalibratesTheDefaultRigFromShuffledRecordings) {
  StatusOr<BoardSpec> spec = ParseBoardSpec(kBoard);
  ASSERT_TRUE(spec.ok()) << spec.status().ToString();
  StatusOr<SimulatorOptions> preset = PresetByName("default");
  ASSERT_TRUE(preset.ok()) << preset.status().ToString();
  const RigOptions& rig = preset->rig;
  ASSERT_EQ(rig.color_resolution, ColorResolution::k720p);  // the recordings say MJPG_720P
  const std::vector<SimulatedDevice> devices = BuildRig(rig, kSeed);
  ASSERT_EQ(devices.size(), 3u);
  const int num_devices = static_cast<int>(devices.size());

  // The board poses and images as simulate-board makes them (ChArUco: partly visible, occluded).
  const std::vector<BoardRenderCamera> cameras = ColorCamerasOfRig(devices, rig.color_resolution);
  BoardMotionOptions motion;
  motion.centre_in_world = Eigen::Vector3d(rig.center_mm.x(), rig.center_mm.y(), rig.look_at_height_mm);
  motion.min_visible_fraction = 0.6;
  motion.max_obliquity_deg = 65.0;
  motion.random_seed = kSeed;
  StatusOr<std::vector<Rigid3d>> poses = GenerateBoardPoses(cameras, spec->CornerPositions(), kViews, motion);
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  ASSERT_EQ(poses->size(), static_cast<std::size_t>(kViews));

  // 60 texels per square puts this board's marker bits on texel boundaries.
  const BoardDrawing drawing = DrawBoard(*spec, 60.0 / spec->square_mm, spec->square_mm);
  BoardRendererOptions render_options;
  render_options.occlusion_probability = 0.15;
  const BoardRenderer renderer(
      BoardTexture{drawing.image, drawing.pixels_per_mm, drawing.origin_px}, cameras, render_options);
  BoardSequenceOptions sequence_options;
  sequence_options.start = microseconds(rig.device_clock_start_us);
  sequence_options.frame_period = kFramePeriod;
  sequence_options.subordinate_delay = microseconds(rig.subordinate_delay_step_us);
  sequence_options.noise_seed = kSeed;
  const BoardSequence sequence = RenderBoardSequence(renderer, *poses, sequence_options);

  // One recording per device; its frames at the device timestamps of the sequence.
  testing::TempDir dir("kinmocap_board_recording_");
  std::vector<fs::path> paths;
  for (int d = 0; d < num_devices; ++d) {
    const microseconds delay = microseconds(d * rig.subordinate_delay_step_us);
    for (int v = 0; v < kViews; ++v) {
      ASSERT_EQ(sequence.timestamps[d][v], sequence_options.start + v * kFramePeriod + delay)
          << d << " " << v;
    }
    testing::SyntheticSpec recording;
    recording.role = d == 0 ? "MASTER" : "SUBORDINATE";
    recording.serial = devices[d].info.serial;
    recording.subordinate_delay_ns = std::chrono::nanoseconds(delay).count();
    recording.color = ColorFormat::kMjpg;
    recording.color_width = cameras[d].intrinsics.width;
    recording.color_height = cameras[d].intrinsics.height;
    recording.depth = false;
    recording.ir = false;
    recording.depth_mode = std::string(DepthModeName(rig.depth_mode));
    recording.calibration_json = FactoryCalibrationToJson(*devices[d].info.calibration);
    recording.fps = kFps;
    recording.color_images = sequence.images[d];
    microseconds first = sequence.timestamps[d][0];
    if (d == 1) {
      // Started one frame before the master; that frame has no master frame to pair with.
      recording.color_images.insert(recording.color_images.begin(), renderer.Render(d, poses->back(), 99));
      first -= kFramePeriod;
    }
    if (d == 2) recording.drop_color = {kDroppedView};
    recording.start_offset_ns = std::chrono::nanoseconds(first).count();
    paths.push_back(dir.path() / ("device" + std::to_string(d) + ".mkv"));
    ASSERT_TRUE(testing::WriteSyntheticRecording(paths.back(), recording));
  }

  CalibrateBoardCommandOptions command;
  command.board = kBoard;
  command.recordings = {paths[2], paths[0], paths[1]};  // the MASTER is found by its tag
  command.out = dir.path() / "board_calibration.json";
  std::ostringstream out;
  const Status status = RunCalibrateBoardImpl(command, out);
  ASSERT_TRUE(status.ok()) << status.ToString() << "\n" << out.str();
  const std::string summary = out.str();

  StatusOr<RigCalibration> calibrated = ReadRigCalibration(command.out);
  ASSERT_TRUE(calibrated.ok()) << calibrated.status().ToString();
  ASSERT_EQ(calibrated->devices.size(), devices.size());
  // Session order: the master, then the subordinates in input order (sub2, sub1).
  EXPECT_EQ(calibrated->devices[0].serial, devices[0].info.serial);
  EXPECT_EQ(calibrated->devices[0].role, DeviceRole::kMaster);
  EXPECT_EQ(calibrated->devices[1].serial, devices[2].info.serial);
  EXPECT_EQ(calibrated->devices[2].serial, devices[1].info.serial);
  ASSERT_TRUE(calibrated->master_factory.has_value());
  EXPECT_EQ(calibrated->master_factory->serial, devices[0].info.calibration->serial);
  EXPECT_LT((calibrated->master_color_from_master_depth.translation_mm -
             devices[0].info.calibration->color_from_depth.translation_mm)
                .norm(),
            1e-6);

  for (int d = 1; d < num_devices; ++d) {
    const std::string& serial = devices[d].info.serial;
    SCOPED_TRACE("device " + serial);
    const std::optional<int> index = calibrated->FindSerial(serial);
    ASSERT_TRUE(index.has_value());
    const DeviceExtrinsics& device = calibrated->devices[*index];
    EXPECT_EQ(device.role, DeviceRole::kSubordinate);
    EXPECT_EQ(device.method, "charuco");
    const Rigid3d truth = devices[0].world_from_device_depth.Inverse() * devices[d].world_from_device_depth;
    const double translation_error_mm =
        (device.master_depth_from_device_depth.translation_mm - truth.translation_mm).norm();
    const double rotation_error_deg = RotationDeg(device.master_depth_from_device_depth, truth);
    std::cout << "device " << serial << ": " << device.views_used << " views used, error "
              << translation_error_mm << " mm, " << rotation_error_deg << " deg\n";
    EXPECT_LT(translation_error_mm, 2.0);
    EXPECT_LT(rotation_error_deg, 0.1);
    EXPECT_GE(device.views_used, 4);
    EXPECT_NE(summary.find("device '" + serial + "' in the master depth frame: t = ("), std::string::npos)
        << summary;
  }

  // The summary names every device with its views: detected of kViews, used.
  for (int d = 0; d < num_devices; ++d) {
    const std::string& serial = devices[d].info.serial;
    // "device 'SERIAL' (master): views detected D/T, used U" (std::regex trips GCC 12's
    // -Wmaybe-uninitialized under the sanitizer build, so sscanf).
    const std::string prefix = "device '" + serial + "'" + (d == 0 ? " (master)" : "") + ": views detected ";
    const std::size_t at = summary.find(prefix);
    ASSERT_NE(at, std::string::npos) << serial << " in\n" << summary;
    int detected = -1, total = -1, used = -1;
    ASSERT_EQ(std::sscanf(summary.c_str() + at + prefix.size(), "%d/%d, used %d", &detected, &total, &used),
              3)
        << summary;
    EXPECT_GT(detected, 0) << summary;
    EXPECT_EQ(total, kViews) << summary;
    EXPECT_LE(used, detected) << summary;
    EXPECT_GE(used, 4) << summary;
    const std::optional<int> index = calibrated->FindSerial(serial);
    ASSERT_TRUE(index.has_value());
    if (d > 0) {
      EXPECT_EQ(used, calibrated->devices[*index].views_used) << summary;
    }
  }
  // The options file lists the recordings in session order.
  fs::path options_path = command.out;
  options_path.replace_extension(".options.json");
  const nlohmann::json options = nlohmann::json::parse(testing::ReadBytes(options_path), nullptr, false);
  ASSERT_FALSE(options.is_discarded()) << options_path;
  EXPECT_EQ(options.value("inputs", ""), "recordings");
  EXPECT_EQ(options.value("views", 0), kViews);
  EXPECT_EQ(options.value("sources", std::vector<std::string>{}),
            (std::vector<std::string>{paths[0].string(), paths[2].string(), paths[1].string()}));
  std::cout << summary;
}

}  // namespace
}  // namespace kinmocap
