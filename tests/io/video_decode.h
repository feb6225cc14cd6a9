// File: video_decode.h
// -----------------------------------------------------------------------------
// Test helper: decodes every frame of a video file back to BGR images with FFmpeg
// (libavformat demuxer, libavcodec decoder, libswscale yuv -> BGR24, BT.601 limited
// range as the writer tags it), independently of io/video_writer.h, following
// FFmpeg's doc/examples/demux_decode.c. Used by the video writer's tests and the
// overlay command's tests. Links FFmpeg directly.
//
// Example:
//   DecodedVideo video = DecodeVideo(dir / "overlay.mp4");
//   ASSERT_TRUE(video.error.empty()) << video.error;
//   EXPECT_EQ(video.frames.size(), 1u);
#pragma once

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/pixdesc.h>
#include <libswscale/swscale.h>
}

#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace kinmocap::testing_video {

struct DecodedVideo {
  std::string error;            // empty: decoded
  std::string container;        // libavformat's name ("mov,mp4,m4a,3gp,3g2,mj2")
  std::string codec;            // "h264", "mpeg4"
  std::string pixel_format;     // "yuv420p"
  double fps = 0.0;             // the stream's average frame rate
  std::vector<cv::Mat> frames;  // CV_8UC3 BGR
};

inline DecodedVideo DecodeVideo(const std::filesystem::path& path) {
  DecodedVideo out;
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVPacket* packet = av_packet_alloc();
  AVFrame* frame = av_frame_alloc();
  SwsContext* sws = nullptr;
  int stream_index = -1;
  const auto drain = [&]() {
    while (avcodec_receive_frame(codec, frame) == 0) {
      cv::Mat bgr(frame->height, frame->width, CV_8UC3);
      sws = sws_getCachedContext(sws,
                                 frame->width,
                                 frame->height,
                                 static_cast<AVPixelFormat>(frame->format),
                                 frame->width,
                                 frame->height,
                                 AV_PIX_FMT_BGR24,
                                 SWS_BICUBIC,
                                 nullptr,
                                 nullptr,
                                 nullptr);
      std::uint8_t* dst[1] = {bgr.data};
      const int dst_stride[1] = {static_cast<int>(bgr.step[0])};
      sws_scale(sws, frame->data, frame->linesize, 0, frame->height, dst, dst_stride);
      out.pixel_format = av_get_pix_fmt_name(static_cast<AVPixelFormat>(frame->format));
      out.frames.push_back(bgr);
    }
  };
  do {
    if (avformat_open_input(&format, path.string().c_str(), nullptr, nullptr) < 0) {
      out.error = "cannot open " + path.string();
      break;
    }
    if (avformat_find_stream_info(format, nullptr) < 0) {
      out.error = "no stream info";
      break;
    }
    out.container = format->iformat->name;
    stream_index = av_find_best_stream(format, AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
    if (stream_index < 0) {
      out.error = "no video stream";
      break;
    }
    const AVStream* stream = format->streams[stream_index];
    out.fps = av_q2d(stream->avg_frame_rate);
    const AVCodec* decoder = avcodec_find_decoder(stream->codecpar->codec_id);
    if (decoder == nullptr) {
      out.error = "no decoder";
      break;
    }
    out.codec = decoder->name;
    codec = avcodec_alloc_context3(decoder);
    avcodec_parameters_to_context(codec, stream->codecpar);
    codec->thread_count = 1;
    if (avcodec_open2(codec, decoder, nullptr) < 0) {
      out.error = "cannot open the decoder";
      break;
    }
    while (av_read_frame(format, packet) >= 0) {
      if (packet->stream_index == stream_index) {
        avcodec_send_packet(codec, packet);
        drain();
      }
      av_packet_unref(packet);
    }
    avcodec_send_packet(codec, nullptr);
    drain();
  } while (false);
  sws_freeContext(sws);
  av_frame_free(&frame);
  av_packet_free(&packet);
  avcodec_free_context(&codec);
  avformat_close_input(&format);
  return out;
}

}  // namespace kinmocap::testing_video
