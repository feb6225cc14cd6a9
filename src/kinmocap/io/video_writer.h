// File: video_writer.h
// -----------------------------------------------------------------------------
// Writes BGR images (cv::Mat CV_8UC3) as an MP4 video with FFmpeg's libavformat /
// libavcodec / libswscale, following FFmpeg's encode and mux API as its examples
// doc/examples/encode_video.c and mux.c use it: avformat_alloc_output_context2 ("mp4"),
// avcodec_find_encoder(_by_name), avcodec_open2, avformat_new_stream +
// avcodec_parameters_from_context, avio_open, avformat_write_header; per frame
// sws_scale (BGR24 -> YUV 4:2:0), avcodec_send_frame / avcodec_receive_packet,
// av_packet_rescale_ts and av_interleaved_write_frame; at Close the encoder is
// drained (a null frame) and av_write_trailer writes the index (moov atom), moved to the front of
// the file ("movflags +faststart") so that players and browsers can start before the end.
//
//   - Codec: H.264 (the libx264 encoder, when avcodec_find_encoder_by_name finds it;
//     constant rate factor VideoWriterOptions::crf, preset "veryfast") else MPEG-4 Part 2
//     (FFmpeg's own "mpeg4" encoder, fixed quantiser VideoWriterOptions::mpeg4_qscale).
//     Pixel format yuv420p (so every player decodes it), BT.601 limited range, tagged as such;
//     width and height must be even.
//   - Timing: constant frame rate; frame i has pts i in time base 1 / fps (fps as a rational,
//     av_d2q), so the file's duration is frames / fps whatever the images' own timestamps.
//   - Failures are Status values starting with the path and naming the FFmpeg call and its
//     error text, e.g. "overlay.mp4: cannot open the file for writing (avio_open): Permission
//     denied". A writer destroyed before Close (or after a failed Write / Close) frees every
//     FFmpeg object and removes the incomplete file it created. FFmpeg's INFO messages while the
//     encoder opens and the index is written (libx264's option string, the muxer's second pass)
//     are kept off stderr; its warnings and errors are not.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<VideoWriter> video,
//                             VideoWriter::Open("overlay.mp4", 1280, 720, {.fps = 30.0}));
//   for (const cv::Mat& image : images) KINMOCAP_RETURN_IF_ERROR(video->Write(image));
//   KINMOCAP_RETURN_IF_ERROR(video->Close());
//   std::cout << video->codec_name() << ", " << video->frames_written() << " frames\n";
#pragma once

#include "kinmocap/util/status.h"

#include <cstdint>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>

namespace kinmocap {

enum class VideoCodec {
  kAuto,   // H.264 when libx264 is available, else MPEG-4 Part 2
  kH264,   // libx264 (kNotFound when FFmpeg was built without it)
  kMpeg4,  // FFmpeg's MPEG-4 Part 2 encoder
};
std::string_view VideoCodecName(VideoCodec codec);  // "auto", "h264", "mpeg4"

struct VideoWriterOptions {
  double fps = 30.0;  // frames per second, 0.1..1000
  VideoCodec codec = VideoCodec::kAuto;
  int crf = 18;          // libx264 constant rate factor 0..51 (lower: better; 18 ~ transparent)
  int mpeg4_qscale = 3;  // MPEG-4 fixed quantiser 1..31 (lower: better)
  int threads = 1;       // encoder threads 0..16 (0: FFmpeg chooses)

  void Check() const;
};

class VideoWriter {
 public:
  // Creates (truncates) `path` and prepares the encoder for width x height images (even, 2..16384).
  // kInvalidArgument (bad size), kNotFound (codec not in this FFmpeg build), kUnavailable (the file
  // cannot be created), kInternal (an FFmpeg call failed). Throws std::invalid_argument for invalid
  // options (Check).
  static StatusOr<std::unique_ptr<VideoWriter>> Open(const std::filesystem::path& path,
                                                     int width,
                                                     int height,
                                                     const VideoWriterOptions& options = {});
  ~VideoWriter();  // without a successful Close: the incomplete file is removed
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  // Encodes one image: CV_8UC3 BGR (CV_8UC4 BGRA accepted, alpha ignored) of the size given to Open.
  // kInvalidArgument for another size / type (the writer stays usable); kInternal / kUnavailable
  // for encoder and write failures (the writer is then failed: further calls return the same error).
  Status Write(const cv::Mat& image);
  // Drains the encoder and writes the MP4 index; the file is complete after it returns OK.
  Status Close();

  // The encoder used: "libx264" (H.264) or "mpeg4" (MPEG-4 Part 2).
  const std::string& codec_name() const;
  std::int64_t frames_written() const;
  const std::filesystem::path& path() const;

  struct Impl;  // FFmpeg state, defined in video_writer.cc

 private:
  explicit VideoWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace kinmocap
