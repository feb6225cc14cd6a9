// `kinmocap overlay` (RunOverlayImpl) on the real k4arecorder recording of the test data
// (tests/data/pyk4a-recording/recording.mkv: one MJPG 1280x720 colour frame at 800222 us, serial
// 001514394512) with a fused stream made for its timestamp: a standing skeleton 2 m in front of the colour
// camera. The MP4 is decoded back with FFmpeg and the pixels at the joints, projected independently with
// cv::projectPoints (OpenCV's rational model from the factory k1..k6, p1, p2), must be the fused skeleton's
// green, while a region far from the skeleton matches the recording's colour frame within codec tolerance.
// Also: a subordinate through the rig calibration and the sync report's clock offset, and the refusals
// (missing / unreadable files named, a subordinate without --calib, a serial not in the rig, no frame in
// common) that leave no output.
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/mkv_reader.h"

#include "commands/commands.h"
#include "io/synthetic_recording.h"
#include "io/video_decode.h"
#include "test_dir.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <map>
#include <opencv2/calib3d.hpp>
#include <sstream>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing_video::DecodedVideo;
using testing_video::DecodeVideo;

const fs::path kRecording = fs::path(KINMOCAP_TEST_DATA_DIR) / "pyk4a-recording" / "recording.mkv";
constexpr char kSerial[] = "001514394512";
constexpr std::int64_t kColourTimestampUs = 800222;

// A person standing 2 m in front of the colour camera, facing it (+X right, +Y down, +Z forward, mm), arms
// out; their left side is on the image's right.
std::map<JointId, Eigen::Vector3f> StandingSkeletonMm() {
  std::map<JointId, Eigen::Vector3f> p;
  p[JointId::kPelvis] = {0, 100, 2000};
  p[JointId::kSpineNavel] = {0, -100, 2000};
  p[JointId::kSpineChest] = {0, -300, 2000};
  p[JointId::kNeck] = {0, -480, 2000};
  p[JointId::kHead] = {0, -600, 2000};
  p[JointId::kNose] = {0, -590, 1900};
  p[JointId::kEyeLeft] = {40, -630, 1920};
  p[JointId::kEyeRight] = {-40, -630, 1920};
  p[JointId::kEarLeft] = {90, -610, 2000};
  p[JointId::kEarRight] = {-90, -610, 2000};
  for (const float side : {1.0f, -1.0f}) {
    const bool left = side > 0;
    const auto J = [&](JointId l, JointId r) -> Eigen::Vector3f& { return p[left ? l : r]; };
    J(JointId::kClavicleLeft, JointId::kClavicleRight) = {side * 60, -460, 2000};
    J(JointId::kShoulderLeft, JointId::kShoulderRight) = {side * 200, -440, 2000};
    J(JointId::kElbowLeft, JointId::kElbowRight) = {side * 500, -440, 2000};
    J(JointId::kWristLeft, JointId::kWristRight) = {side * 800, -440, 2000};
    J(JointId::kHandLeft, JointId::kHandRight) = {side * 880, -440, 2000};
    J(JointId::kHandtipLeft, JointId::kHandtipRight) = {side * 960, -440, 2000};
    J(JointId::kThumbLeft, JointId::kThumbRight) = {side * 880, -380, 2000};
    J(JointId::kHipLeft, JointId::kHipRight) = {side * 100, 120, 2000};
    J(JointId::kKneeLeft, JointId::kKneeRight) = {side * 120, 450, 2000};
    J(JointId::kAnkleLeft, JointId::kAnkleRight) = {side * 130, 800, 2000};
    J(JointId::kFootLeft, JointId::kFootRight) = {side * 140, 850, 1900};
  }
  return p;
}

// Four joints only, near the image corners 1 m away, where the lens distortion moves them most.
std::map<JointId, Eigen::Vector3f> CornerJointsMm() {
  return {{JointId::kHandLeft, {900, -380, 1000}},
          {JointId::kHandRight, {-900, -380, 1000}},
          {JointId::kFootLeft, {900, 380, 1000}},
          {JointId::kFootRight, {-900, 380, 1000}}};
}

FusedSession SessionWithSkeleton(
    const std::vector<std::string>& serials,
    std::int64_t timestamp_us,
    const std::function<Eigen::Vector3f(const Eigen::Vector3f&)>& place =
        [](const Eigen::Vector3f& p) { return p; },
    const std::map<JointId, Eigen::Vector3f>& joints = StandingSkeletonMm()) {
  FusedBody body;
  for (const auto& [joint, position_mm] : joints) {
    body.joint(joint).position_mm = place(position_mm);
    body.joint(joint).confidence = Confidence::kHigh;
    body.joint(joint).contributing_devices = 1u;
  }
  FusedFrame frame;
  frame.timestamp = std::chrono::microseconds(timestamp_us);
  frame.devices_present = (1u << serials.size()) - 1u;
  frame.bodies.push_back(body);
  FusedSession session;
  session.device_serials = serials;
  session.frames.push_back(frame);
  return session;
}

// The joints' pixels by cv::projectPoints with the factory colour intrinsics of the recording's mode.
std::vector<cv::Point2d> ProjectWithOpenCv(const CameraIntrinsics& c,
                                           const std::vector<Eigen::Vector3f>& points) {
  const cv::Matx33d camera(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  // OpenCV's rational model: k1, k2, p1, p2, k3, k4, k5, k6.
  const std::vector<double> distortion = {c.k[0], c.k[1], c.p1, c.p2, c.k[2], c.k[3], c.k[4], c.k[5]};
  std::vector<cv::Point3d> object;
  for (const Eigen::Vector3f& p : points) object.emplace_back(p.x(), p.y(), p.z());
  std::vector<cv::Point2d> pixels;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), camera, distortion, pixels);
  return pixels;
}

cv::Vec3d MeanBgr(const cv::Mat& image, const cv::Point& centre, int half) {
  const cv::Rect rect(centre.x - half, centre.y - half, 2 * half + 1, 2 * half + 1);
  const cv::Scalar mean = cv::mean(image(rect & cv::Rect(0, 0, image.cols, image.rows)));
  return {mean[0], mean[1], mean[2]};
}

class OverlayCommand : public ::testing::Test {
 protected:
  void SetUp() override {
    StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    const RecordingInfo& info = (*reader)->info();
    ASSERT_EQ(info.serial, kSerial);
    ASSERT_TRUE(info.calibration.has_value());
    factory_ = *info.calibration;
    color_ = factory_.ColorIntrinsics(info.color_resolution);
    ASSERT_EQ(color_.width, 1280);
    ASSERT_EQ(color_.height, 720);
    StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
    ASSERT_TRUE(capture.ok() && capture->has_value() && (*capture)->color.has_value());
    source_ = (*capture)->color->image.clone();
    ASSERT_EQ((*capture)->color->device_timestamp.count(), kColourTimestampUs);
  }

  OverlayCommandOptions Options(const fs::path& fused) const {
    OverlayCommandOptions options;
    options.recording = kRecording;
    options.fused = fused;
    options.out = dir_ / "overlay.mp4";
    return options;
  }

  // The one decoded frame of overlay.mp4.
  cv::Mat DecodedFrame() const {
    const DecodedVideo video = DecodeVideo(dir_ / "overlay.mp4");
    EXPECT_TRUE(video.error.empty()) << video.error;
    EXPECT_THAT(video.container, HasSubstr("mp4"));
    EXPECT_EQ(video.pixel_format, "yuv420p");
    EXPECT_NEAR(video.fps, 5.0, 1e-6);  // the recording's frame rate
    EXPECT_EQ(video.frames.size(), 1u);
    return video.frames.empty() ? cv::Mat() : video.frames.front();
  }

  // Asserts that every joint (projected in the colour camera from `in_color_mm`) that no other joint
  // crowds shows the fused green, and that a region far from the skeleton is the recording's frame.
  void ExpectSkeletonDrawnAt(const cv::Mat& frame, const std::vector<Eigen::Vector3f>& in_color_mm) {
    ASSERT_EQ(frame.cols, 1280);
    ASSERT_EQ(frame.rows, 720);
    const std::vector<cv::Point2d> pixels = ProjectWithOpenCv(color_, in_color_mm);
    int checked = 0;
    for (std::size_t j = 0; j < pixels.size(); ++j) {
      bool crowded = false;
      for (std::size_t k = 0; k < pixels.size(); ++k) {
        if (k != j && cv::norm(pixels[j] - pixels[k]) < 20.0) crowded = true;  // another joint's outline
      }
      if (crowded) continue;
      const cv::Point centre(static_cast<int>(std::lround(pixels[j].x)),
                             static_cast<int>(std::lround(pixels[j].y)));
      ASSERT_TRUE(centre.x > 300 && centre.x < 1260 && centre.y > 120 && centre.y < 660)
          << "joint " << j << " at " << centre << " is near the legend, caption or edge";
      const cv::Vec3d bgr = MeanBgr(frame, centre, 1);
      EXPECT_LT(bgr[0], 60.0) << "joint " << j << " at " << centre;
      EXPECT_GT(bgr[1], 190.0) << "joint " << j << " at " << centre;
      EXPECT_LT(bgr[2], 60.0) << "joint " << j << " at " << centre;
      ++checked;
    }
    EXPECT_GE(checked, 14);
    // Far from the skeleton (the right end of the frame, above the caption): the recording's pixels.
    const cv::Rect far(1120, 140, 150, 400);
    for (const cv::Point2d& p : pixels) ASSERT_FALSE(far.contains(cv::Point(p)));
    cv::Mat difference;
    cv::absdiff(frame(far), source_(far), difference);
    const cv::Scalar mean = cv::mean(difference);
    EXPECT_LT((mean[0] + mean[1] + mean[2]) / 3.0, 4.0);
    double max_difference = 0.0;
    cv::minMaxLoc(difference.reshape(1), nullptr, &max_difference);
    RecordProperty("far_region_mean_abs_difference", std::to_string((mean[0] + mean[1] + mean[2]) / 3.0));
    RecordProperty("far_region_max_abs_difference", std::to_string(max_difference));
  }

  static std::vector<Eigen::Vector3f> Joints(
      const std::function<Eigen::Vector3f(const Eigen::Vector3f&)>& place) {
    std::vector<Eigen::Vector3f> joints;
    for (const auto& [joint, position_mm] : StandingSkeletonMm()) joints.push_back(place(position_mm));
    return joints;
  }

  TestDir test_dir_{"overlay"};
  const fs::path dir_ = test_dir_.path();
  FactoryCalibration factory_;
  CameraIntrinsics color_;
  cv::Mat source_;
};

TEST_F(OverlayCommand, FusedSkeletonOfTheMasterIsDrawnWhereOpenCvProjectsIt) {
  const fs::path fused = dir_ / "fused.jsonl";
  ASSERT_TRUE(WriteFusedStream(fused, SessionWithSkeleton({kSerial}, kColourTimestampUs)).ok());
  std::ostringstream out;
  const Status status = RunOverlayImpl(Options(fused), out);
  ASSERT_TRUE(status.ok()) << status.ToString();
  EXPECT_THAT(out.str(), HasSubstr("wrote " + (dir_ / "overlay.mp4").string() + ": 1 frames, 1280x720"));
  EXPECT_THAT(out.str(), HasSubstr("frames with a fused skeleton: 1 of 1 colour frames"));
  EXPECT_THAT(out.str(), HasSubstr("H.264"));
  ExpectSkeletonDrawnAt(DecodedFrame(), Joints([](const Eigen::Vector3f& p) { return p; }));

  // The lens distortion matters here: the wrists move this much between the two projections.
  const std::vector<Eigen::Vector3f> wrists = {StandingSkeletonMm()[JointId::kWristLeft]};
  const cv::Point2d distorted = ProjectWithOpenCv(color_, wrists)[0];
  const cv::Point2d pinhole = ProjectWithOpenCv(color_.WithoutDistortion(), wrists)[0];
  RecordProperty("wrist_distortion_shift_px", std::to_string(cv::norm(distorted - pinhole)));
}

TEST_F(OverlayCommand, JointsNearTheCornersMoveWithTheDistortionUnlessTurnedOff) {
  const fs::path fused = dir_ / "fused.jsonl";
  ASSERT_TRUE(
      WriteFusedStream(
          fused,
          SessionWithSkeleton(
              {kSerial}, kColourTimestampUs, [](const Eigen::Vector3f& p) { return p; }, CornerJointsMm()))
          .ok());
  std::vector<Eigen::Vector3f> corners;
  for (const auto& [joint, position_mm] : CornerJointsMm()) corners.push_back(position_mm);
  const std::vector<cv::Point2d> distorted = ProjectWithOpenCv(color_, corners);
  const std::vector<cv::Point2d> pinhole = ProjectWithOpenCv(color_.WithoutDistortion(), corners);
  const auto is_green = [](const cv::Mat& frame, const cv::Point2d& p) {
    const cv::Vec3d bgr =
        MeanBgr(frame, cv::Point(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y))), 1);
    return bgr[0] < 60.0 && bgr[1] > 190.0 && bgr[2] < 60.0;
  };
  double smallest_shift_px = 1e9;
  for (std::size_t j = 0; j < corners.size(); ++j) {
    smallest_shift_px = std::min(smallest_shift_px, cv::norm(distorted[j] - pinhole[j]));
  }
  RecordProperty("corner_distortion_shift_px", std::to_string(smallest_shift_px));
  ASSERT_GT(smallest_shift_px, 20.0);  // more than a fused joint's diameter (2 x 8 px with the outline)

  for (const bool no_distortion : {false, true}) {
    OverlayCommandOptions options = Options(fused);
    options.no_distortion = no_distortion;
    std::ostringstream out;
    const Status status = RunOverlayImpl(options, out);
    ASSERT_TRUE(status.ok()) << status.ToString();
    const cv::Mat frame = DecodedFrame();
    ASSERT_FALSE(frame.empty());
    for (std::size_t j = 0; j < corners.size(); ++j) {
      const cv::Point2d& drawn = no_distortion ? pinhole[j] : distorted[j];
      const cv::Point2d& other = no_distortion ? distorted[j] : pinhole[j];
      EXPECT_TRUE(is_green(frame, drawn))
          << "joint " << j << " at " << drawn << ", no_distortion " << no_distortion;
      EXPECT_FALSE(is_green(frame, other))
          << "joint " << j << " at " << other << ", no_distortion " << no_distortion;
    }
  }
}

TEST_F(OverlayCommand, TheDevicesOwnBodiesAreDrawnInItsColourThroughTheFactoryExtrinsics) {
  const fs::path fused = dir_ / "fused.jsonl";
  ASSERT_TRUE(WriteFusedStream(fused, SessionWithSkeleton({kSerial}, kColourTimestampUs)).ok());
  // The device's own body: the corner joints, given in its depth frame as body tracking reports them.
  StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(kRecording);
  ASSERT_TRUE(reader.ok());
  DeviceStream stream;
  stream.info = ToDeviceInfo((*reader)->info());
  BodyFrame body_frame;
  body_frame.device_timestamp = std::chrono::microseconds(kColourTimestampUs);  // depth delay 0
  Body body;
  body.id = 1;
  std::vector<Eigen::Vector3f> corners;
  for (const auto& [joint, position_mm] : CornerJointsMm()) {
    body.joint(joint).position_mm = factory_.color_from_depth.Inverse() * position_mm;
    body.joint(joint).confidence = Confidence::kHigh;
    corners.push_back(position_mm);
  }
  body_frame.bodies.push_back(body);
  stream.frames.push_back(body_frame);
  const fs::path bodies = dir_ / "device.kmbs";
  ASSERT_TRUE(WriteBodyStream(bodies, stream).ok());

  OverlayCommandOptions options = Options(fused);
  options.bodies = bodies;
  std::ostringstream out;
  const Status status = RunOverlayImpl(options, out);
  ASSERT_TRUE(status.ok()) << status.ToString();
  EXPECT_THAT(out.str(), HasSubstr("frames with the device's own skeleton: 1"));
  const cv::Mat frame = DecodedFrame();
  ASSERT_FALSE(frame.empty());
  for (const cv::Point2d& p : ProjectWithOpenCv(color_, corners)) {
    const cv::Vec3d bgr =
        MeanBgr(frame, cv::Point(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y))), 1);
    EXPECT_LT(bgr[0], 60.0) << "at " << p;  // the master's red (0, 0, 255)
    EXPECT_LT(bgr[1], 60.0) << "at " << p;
    EXPECT_GT(bgr[2], 190.0) << "at " << p;
  }
  ExpectSkeletonDrawnAt(frame, Joints([](const Eigen::Vector3f& p) { return p; }));
}

TEST_F(OverlayCommand, SubordinateIsDrawnThroughTheRigAndItsClockOffset) {
  // The recording as the subordinate of a master "000000000001" whose depth camera sits 150 mm to its
  // right and 20 mm up; its clock reads 500 ms ahead of the master's (sync_report.json).
  const Rigid3d master_depth_from_device_depth(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-150, 20, 0));
  RigCalibration rig;
  rig.master_color_from_master_depth = factory_.color_from_depth;
  DeviceExtrinsics master;
  master.serial = "000000000001";
  master.role = DeviceRole::kMaster;
  master.method = "identity";
  DeviceExtrinsics subordinate;
  subordinate.serial = kSerial;
  subordinate.role = DeviceRole::kSubordinate;
  subordinate.method = "joints";
  subordinate.master_depth_from_device_depth = master_depth_from_device_depth;
  rig.devices = {master, subordinate};
  const fs::path calib = dir_ / "calib.json";
  ASSERT_TRUE(WriteRigCalibration(calib, rig).ok());

  // Joints in the device's colour frame -> master colour frame, computed with Eigen isometries.
  const auto iso = [](const Rigid3d& r) {
    Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
    m.linear() = r.rotation.toRotationMatrix();
    m.translation() = r.translation_mm;
    return m;
  };
  const Eigen::Isometry3d master_color_from_device_color = iso(factory_.color_from_depth) *
                                                           iso(master_depth_from_device_depth) *
                                                           iso(factory_.color_from_depth).inverse();
  const auto to_master = [&](const Eigen::Vector3f& p) {
    return (master_color_from_device_color * p.cast<double>()).cast<float>().eval();
  };
  const fs::path fused = dir_ / "fused.jsonl";
  constexpr std::int64_t kOffsetUs = 500'000;
  ASSERT_TRUE(
      WriteFusedStream(
          fused, SessionWithSkeleton({"000000000001", kSerial}, kColourTimestampUs - kOffsetUs, to_master))
          .ok());

  OverlayCommandOptions options = Options(fused);
  std::ostringstream refused;
  const Status without_calib = RunOverlayImpl(options, refused);
  EXPECT_EQ(without_calib.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(without_calib.message(), HasSubstr("--calib"));
  EXPECT_THAT(without_calib.message(), HasSubstr(kSerial));
  EXPECT_FALSE(fs::exists(options.out));

  options.calib = calib;
  // Without the clock offset the fused frame is 500 ms from the colour frame: no frame in common.
  std::ostringstream no_offset;
  const Status unmatched = RunOverlayImpl(options, no_offset);
  EXPECT_EQ(unmatched.code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(unmatched.message(), HasSubstr("no colour frame"));
  EXPECT_FALSE(fs::exists(options.out));

  ASSERT_TRUE(WriteFileAtomically(dir_ / "sync_report.json",
                                  R"({"format":"kinmocap-sync-report","version":1,"devices":[)"
                                  R"({"serial":"000000000001","clock_offset_us":0},)"
                                  R"({"serial":"001514394512","clock_offset_us":500000}]})")
                  .ok());
  std::ostringstream out;
  const Status status = RunOverlayImpl(options, out);
  ASSERT_TRUE(status.ok()) << status.ToString();
  EXPECT_THAT(out.str(), HasSubstr("frames with a fused skeleton: 1 of 1"));
  EXPECT_THAT(out.str(), HasSubstr("clock offset 500000 us"));
  ExpectSkeletonDrawnAt(DecodedFrame(), Joints([](const Eigen::Vector3f& p) { return p; }));

  // A rig without this device is refused, naming the calibration.
  rig.devices.pop_back();
  ASSERT_TRUE(WriteRigCalibration(calib, rig).ok());
  fs::remove(options.out);
  const Status not_in_rig = RunOverlayImpl(options, out);
  EXPECT_EQ(not_in_rig.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(not_in_rig.message(), HasSubstr("calib.json"));
  EXPECT_FALSE(fs::exists(options.out));
}

TEST_F(OverlayCommand, EveryColourFrameOfALongerRecordingIsMatchedByTime) {
  // A synthetic 30 fps MJPG 720p recording of 60 frames (tests/io/synthetic_recording.h) with the pyk4a
  // factory calibration, and fused frames 5 ms after every even colour frame but frame 10: 29 frames with
  // the skeleton, 31 bare (their nearest fused frame is 28 ms away, beyond half a frame period).
  testing::SyntheticSpec spec;
  spec.serial = "000111222333";
  spec.color = ColorFormat::kMjpg;
  spec.color_width = 1280;
  spec.color_height = 720;
  spec.depth = false;
  spec.ir = false;
  spec.frames = 60;
  spec.fps = 30;
  const fs::path recording = dir_ / "long.mkv";
  ASSERT_TRUE(testing::WriteSyntheticRecording(recording, spec));
  std::vector<std::int64_t> colour_us;
  {
    StatusOr<std::unique_ptr<MkvReader>> reader = MkvReader::Open(recording);
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    while (true) {
      StatusOr<std::optional<Capture>> capture = (*reader)->NextCapture();
      ASSERT_TRUE(capture.ok()) << capture.status().ToString();
      if (!capture->has_value()) break;
      colour_us.push_back((*capture)->color->device_timestamp.count());
    }
  }
  ASSERT_EQ(colour_us.size(), 60u);
  FusedSession session = SessionWithSkeleton({spec.serial}, 0);
  const FusedFrame skeleton_frame = session.frames.front();
  session.frames.clear();
  for (std::size_t i = 0; i < colour_us.size(); i += 2) {
    if (i == 10) continue;
    FusedFrame frame = skeleton_frame;
    frame.timestamp = std::chrono::microseconds(colour_us[i] + 5000);
    session.frames.push_back(frame);
  }
  const fs::path fused = dir_ / "fused.jsonl";
  ASSERT_TRUE(WriteFusedStream(fused, session).ok());

  OverlayCommandOptions options = Options(fused);
  options.recording = recording;
  std::ostringstream out;
  const auto start = std::chrono::steady_clock::now();
  const Status status = RunOverlayImpl(options, out);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(status.ok()) << status.ToString();
  RecordProperty("overlay_720p_frames_per_second", std::to_string(60.0 / seconds));
  EXPECT_THAT(out.str(), HasSubstr("60 frames, 1280x720 at 30.00 fps"));
  EXPECT_THAT(out.str(), HasSubstr("frames with a fused skeleton: 29 of 60 colour frames"));
  EXPECT_THAT(out.str(), HasSubstr("31 without, written bare"));
  const DecodedVideo video = DecodeVideo(options.out);
  ASSERT_EQ(video.frames.size(), 60u) << video.error;
  EXPECT_NEAR(video.fps, 30.0, 1e-6);
  const std::vector<cv::Point2d> pelvis = ProjectWithOpenCv(color_, {StandingSkeletonMm()[JointId::kPelvis]});
  const cv::Point at(static_cast<int>(std::lround(pelvis[0].x)), static_cast<int>(std::lround(pelvis[0].y)));
  for (std::size_t i = 0; i < video.frames.size(); ++i) {
    const cv::Vec3d bgr = MeanBgr(video.frames[i], at, 1);
    const bool green = bgr[0] < 60.0 && bgr[1] > 190.0 && bgr[2] < 60.0;
    EXPECT_EQ(green, i % 2 == 0 && i != 10) << "frame " << i;
  }

  // --fused-only: only the 29 matched frames.
  options.fused_only = true;
  fs::remove(options.out);
  ASSERT_TRUE(RunOverlayImpl(options, out).ok());
  EXPECT_EQ(DecodeVideo(options.out).frames.size(), 29u);
}

TEST_F(OverlayCommand, BadInputIsOneErrorNamingTheFile) {
  const fs::path fused = dir_ / "fused.jsonl";
  ASSERT_TRUE(WriteFusedStream(fused, SessionWithSkeleton({kSerial}, kColourTimestampUs)).ok());
  std::ostringstream out;

  OverlayCommandOptions missing_recording = Options(fused);
  missing_recording.recording = dir_ / "missing.mkv";
  Status status = RunOverlayImpl(missing_recording, out);
  EXPECT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr("missing.mkv"));

  OverlayCommandOptions not_a_recording = Options(fused);
  not_a_recording.recording = fused;  // JSON Lines, not Matroska
  status = RunOverlayImpl(not_a_recording, out);
  EXPECT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr("fused.jsonl"));

  status = RunOverlayImpl(Options(dir_ / "missing.jsonl"), out);
  EXPECT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr("missing.jsonl"));

  const fs::path garbage = dir_ / "garbage.jsonl";
  ASSERT_TRUE(WriteFileAtomically(garbage, "{not json\n").ok());
  status = RunOverlayImpl(Options(garbage), out);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("garbage.jsonl"));

  // A fused stream of another take: nothing in common, no output.
  const fs::path later = dir_ / "later.jsonl";
  ASSERT_TRUE(WriteFusedStream(later, SessionWithSkeleton({kSerial}, kColourTimestampUs + 10'000'000)).ok());
  status = RunOverlayImpl(Options(later), out);
  EXPECT_EQ(status.code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(status.message(), HasSubstr("recording.mkv"));
  EXPECT_THAT(status.message(), HasSubstr("later.jsonl"));

  OverlayCommandOptions not_mp4 = Options(fused);
  not_mp4.out = dir_ / "overlay.avi";
  status = RunOverlayImpl(not_mp4, out);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("overlay.avi"));

  // The output may not be an input.
  OverlayCommandOptions over_input = Options(fused);
  over_input.out = dir_ / "input.mp4";
  over_input.bodies = over_input.out;
  ASSERT_TRUE(WriteFileAtomically(over_input.out, "not a body stream").ok());
  status = RunOverlayImpl(over_input, out);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("never writes over its inputs"));
  EXPECT_EQ(*ReadFileToString(over_input.out), "not a body stream");
  EXPECT_FALSE(fs::exists(dir_ / "overlay.mp4"));

  OverlayCommandOptions bad_codec = Options(fused);
  bad_codec.codec = "vp9";
  status = RunOverlayImpl(bad_codec, out);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("codec"));
}

}  // namespace
}  // namespace kinmocap
