// The MP4 writer (io/video_writer.h) against an independent FFmpeg decode of what it wrote: frame count,
// size, frame rate, codec, and colours within codec tolerance, for H.264 (libx264) and MPEG-4 Part 2;
// bad sizes, frames and paths give Status values naming the file; an unclosed writer leaves no file.
#include "kinmocap/io/video_writer.h"

#include "io/video_decode.h"
#include "test_dir.h"

#include <cmath>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing_video::DecodedVideo;
using testing_video::DecodeVideo;

constexpr int kWidth = 320;
constexpr int kHeight = 240;

// Frame i: four flat quadrants (blue, green, red, grey) and a white square that moves 8 px per frame,
// so consecutive frames differ and the colours can be checked away from the edges.
cv::Mat SyntheticFrame(int i) {
  cv::Mat image(kHeight, kWidth, CV_8UC3);
  image(cv::Rect(0, 0, kWidth / 2, kHeight / 2)).setTo(cv::Scalar(200, 40, 40));
  image(cv::Rect(kWidth / 2, 0, kWidth / 2, kHeight / 2)).setTo(cv::Scalar(40, 200, 40));
  image(cv::Rect(0, kHeight / 2, kWidth / 2, kHeight / 2)).setTo(cv::Scalar(40, 40, 200));
  image(cv::Rect(kWidth / 2, kHeight / 2, kWidth / 2, kHeight / 2)).setTo(cv::Scalar(128, 128, 128));
  cv::rectangle(image, cv::Rect(16 + 8 * i, 100, 40, 40), cv::Scalar(255, 255, 255), cv::FILLED);
  return image;
}

// Mean absolute BGR difference over a rectangle.
double MeanAbsDifference(const cv::Mat& a, const cv::Mat& b, const cv::Rect& rect) {
  cv::Mat diff;
  cv::absdiff(a(rect), b(rect), diff);
  const cv::Scalar mean = cv::mean(diff);
  return (mean[0] + mean[1] + mean[2]) / 3.0;
}

// Largest channel difference of one pixel.
int MaxChannelDifference(const cv::Vec3b& a, const cv::Vec3b& b) {
  int worst = 0;
  for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(int(a[c]) - int(b[c])));
  return worst;
}

class VideoWriterTest : public ::testing::TestWithParam<VideoCodec> {
 protected:
  TestDir dir_{"video_writer"};
};

TEST_P(VideoWriterTest, FramesDecodeBackWithTheirColours) {
  constexpr int kFrames = 12;
  const fs::path path = dir_.path() / "video.mp4";
  VideoWriterOptions options;
  options.fps = 15.0;
  options.codec = GetParam();
  StatusOr<std::unique_ptr<VideoWriter>> writer = VideoWriter::Open(path, kWidth, kHeight, options);
  if (GetParam() == VideoCodec::kH264 && !writer.ok() && writer.status().code() == StatusCode::kNotFound) {
    GTEST_SKIP() << "no libx264 in this FFmpeg build";
  }
  ASSERT_TRUE(writer.ok()) << writer.status().ToString();
  for (int i = 0; i < kFrames; ++i) ASSERT_TRUE((*writer)->Write(SyntheticFrame(i)).ok());
  ASSERT_TRUE((*writer)->Close().ok());
  EXPECT_EQ((*writer)->frames_written(), kFrames);
  const std::string expected_codec = GetParam() == VideoCodec::kMpeg4 ? "mpeg4" : "libx264";
  if (GetParam() != VideoCodec::kAuto) {
    EXPECT_EQ((*writer)->codec_name(), expected_codec);
  }

  const DecodedVideo video = DecodeVideo(path);
  ASSERT_TRUE(video.error.empty()) << video.error;
  EXPECT_THAT(video.container, HasSubstr("mp4"));
  EXPECT_EQ(video.codec, (*writer)->codec_name() == "mpeg4" ? "mpeg4" : "h264");
  EXPECT_EQ(video.pixel_format, "yuv420p");
  EXPECT_NEAR(video.fps, 15.0, 1e-6);
  ASSERT_EQ(video.frames.size(), static_cast<std::size_t>(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    const cv::Mat& decoded = video.frames[i];
    ASSERT_EQ(decoded.cols, kWidth);
    ASSERT_EQ(decoded.rows, kHeight);
    const cv::Mat source = SyntheticFrame(i);
    // Whole frame close on average, and the flat quadrant centres and the moving square within a few
    // levels (chroma is subsampled and the codec is lossy: edges differ, flat areas do not).
    EXPECT_LT(MeanAbsDifference(decoded, source, cv::Rect(0, 0, kWidth, kHeight)), 4.0) << "frame " << i;
    for (const cv::Point p : {cv::Point(40, 40),
                              cv::Point(240, 40),
                              cv::Point(40, 200),
                              cv::Point(240, 200),
                              cv::Point(16 + 8 * i + 20, 120)}) {
      EXPECT_LE(MaxChannelDifference(decoded.at<cv::Vec3b>(p), source.at<cv::Vec3b>(p)), 10)
          << "frame " << i << " at " << p;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Codecs,
                         VideoWriterTest,
                         ::testing::Values(VideoCodec::kAuto, VideoCodec::kH264, VideoCodec::kMpeg4),
                         [](const ::testing::TestParamInfo<VideoCodec>& param) {
                           return std::string(VideoCodecName(param.param));
                         });

TEST(VideoWriter, BgraFramesAreAccepted) {
  TestDir dir("video_writer_bgra");
  const fs::path path = dir.path() / "bgra.mp4";
  StatusOr<std::unique_ptr<VideoWriter>> writer = VideoWriter::Open(path, kWidth, kHeight);
  ASSERT_TRUE(writer.ok()) << writer.status().ToString();
  cv::Mat bgra;
  cv::cvtColor(SyntheticFrame(0), bgra, cv::COLOR_BGR2BGRA);
  ASSERT_TRUE((*writer)->Write(bgra).ok());
  ASSERT_TRUE((*writer)->Close().ok());
  const DecodedVideo video = DecodeVideo(path);
  ASSERT_EQ(video.frames.size(), 1u) << video.error;
  EXPECT_LE(MaxChannelDifference(video.frames[0].at<cv::Vec3b>(40, 40), cv::Vec3b(200, 40, 40)), 10);
}

TEST(VideoWriter, BadSizesAndFramesAreErrorsNamingTheFile) {
  TestDir dir("video_writer_bad");
  const fs::path path = dir.path() / "bad.mp4";
  for (const cv::Size size : {cv::Size(321, 240), cv::Size(320, 0), cv::Size(0, 0), cv::Size(20000, 2)}) {
    StatusOr<std::unique_ptr<VideoWriter>> writer = VideoWriter::Open(path, size.width, size.height);
    ASSERT_FALSE(writer.ok());
    EXPECT_EQ(writer.status().code(), StatusCode::kInvalidArgument);
    EXPECT_THAT(writer.status().message(), HasSubstr("bad.mp4"));
  }
  EXPECT_FALSE(fs::exists(path));

  StatusOr<std::unique_ptr<VideoWriter>> writer = VideoWriter::Open(path, kWidth, kHeight);
  ASSERT_TRUE(writer.ok()) << writer.status().ToString();
  const Status wrong_size = (*writer)->Write(cv::Mat(kHeight, kWidth + 2, CV_8UC3, cv::Scalar::all(0)));
  EXPECT_EQ(wrong_size.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(wrong_size.message(), HasSubstr("bad.mp4"));
  EXPECT_THAT(wrong_size.message(), HasSubstr("322x240"));
  EXPECT_FALSE((*writer)->Write(cv::Mat(kHeight, kWidth, CV_16UC1, cv::Scalar::all(0))).ok());
  EXPECT_FALSE((*writer)->Write(cv::Mat()).ok());
  // The writer stays usable after a refused frame.
  EXPECT_TRUE((*writer)->Write(SyntheticFrame(0)).ok());
  EXPECT_TRUE((*writer)->Close().ok());
  EXPECT_EQ((*writer)->frames_written(), 1);
  EXPECT_EQ(DecodeVideo(path).frames.size(), 1u);
}

TEST(VideoWriter, UnwritablePathIsAnErrorNamingTheFile) {
  const fs::path path = "/nonexistent-kinmocap-folder/video.mp4";
  StatusOr<std::unique_ptr<VideoWriter>> writer = VideoWriter::Open(path, kWidth, kHeight);
  ASSERT_FALSE(writer.ok());
  EXPECT_EQ(writer.status().code(), StatusCode::kUnavailable);
  EXPECT_THAT(writer.status().message(), HasSubstr("/nonexistent-kinmocap-folder/video.mp4"));
  EXPECT_THAT(writer.status().message(), HasSubstr("avio_open"));
}

TEST(VideoWriter, AWriterDestroyedBeforeCloseLeavesNoFile) {
  TestDir dir("video_writer_unclosed");
  const fs::path path = dir.path() / "unclosed.mp4";
  {
    StatusOr<std::unique_ptr<VideoWriter>> writer = VideoWriter::Open(path, kWidth, kHeight);
    ASSERT_TRUE(writer.ok()) << writer.status().ToString();
    ASSERT_TRUE((*writer)->Write(SyntheticFrame(0)).ok());
    EXPECT_TRUE(fs::exists(path));
  }
  EXPECT_FALSE(fs::exists(path));
}

TEST(VideoWriter, InvalidOptionsThrow) {
  VideoWriterOptions options;
  options.fps = 0.0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.crf = 52;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.mpeg4_qscale = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  EXPECT_NO_THROW(VideoWriterOptions().Check());
}

}  // namespace
}  // namespace kinmocap
