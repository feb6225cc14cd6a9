#include "kinmocap/io/video_writer.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/avutil.h>
#include <libavutil/log.h>
#include <libavutil/opt.h>
#include <libavutil/rational.h>
#include <libswscale/swscale.h>
}

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <system_error>

namespace kinmocap {
namespace {

std::string AvErrorText(int code) {
  char buffer[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buffer, sizeof(buffer));
  return buffer;
}

// FFmpeg's INFO messages off while it lives (libx264's option string at open, the MP4 muxer's "second
// pass" note at the end): warnings and errors still reach stderr. The level is global (FFmpeg has no
// per-context level), so it is lowered only around those calls.
class ScopedQuietFfmpegInfo {
 public:
  ScopedQuietFfmpegInfo() : previous_(av_log_get_level()) {
    if (previous_ == AV_LOG_INFO) av_log_set_level(AV_LOG_WARNING);
  }
  ~ScopedQuietFfmpegInfo() { av_log_set_level(previous_); }
  ScopedQuietFfmpegInfo(const ScopedQuietFfmpegInfo&) = delete;
  ScopedQuietFfmpegInfo& operator=(const ScopedQuietFfmpegInfo&) = delete;

 private:
  int previous_;
};

}  // namespace

std::string_view VideoCodecName(VideoCodec codec) {
  switch (codec) {
    case VideoCodec::kAuto:
      return "auto";
    case VideoCodec::kH264:
      return "h264";
    case VideoCodec::kMpeg4:
      return "mpeg4";
  }
  return "?";
}

void VideoWriterOptions::Check() const {
  THROW_CHECK(fps >= 0.1 && fps <= 1000.0, "fps must be in 0.1..1000");
  THROW_CHECK_GE(crf, 0, "crf must be in 0..51");
  THROW_CHECK_LE(crf, 51, "crf must be in 0..51");
  THROW_CHECK_GE(mpeg4_qscale, 1, "mpeg4_qscale must be in 1..31");
  THROW_CHECK_LE(mpeg4_qscale, 31, "mpeg4_qscale must be in 1..31");
  THROW_CHECK_GE(threads, 0, "threads must be in 0..16");
  THROW_CHECK_LE(threads, 16, "threads must be in 0..16");
}

struct VideoWriter::Impl {
  std::filesystem::path path;
  int width = 0;
  int height = 0;
  std::string codec_name;
  std::int64_t frames = 0;
  bool file_created = false;
  bool closed = false;
  Status failure = Status::Ok();  // the first encoder / write failure (sticky)

  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVStream* stream = nullptr;  // owned by `format`
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;

  ~Impl() {
    sws_freeContext(sws);
    av_packet_free(&packet);
    av_frame_free(&frame);
    avcodec_free_context(&codec);
    if (format != nullptr) {
      if (format->pb != nullptr) avio_closep(&format->pb);
      avformat_free_context(format);
    }
    if (file_created && !closed) {
      std::error_code ignored;
      std::filesystem::remove(path, ignored);
    }
  }

  Status Error(StatusCode code, const std::string& what, int av_code) const {
    return Status(code, path.string() + ": " + what + ": " + AvErrorText(av_code));
  }

  // Sends `input` (null: flush) and writes every packet the encoder gives back.
  Status Encode(const AVFrame* input) {
    int result = avcodec_send_frame(codec, input);
    if (result < 0) return Error(StatusCode::kInternal, "cannot encode a frame (avcodec_send_frame)", result);
    while (true) {
      result = avcodec_receive_packet(codec, packet);
      if (result == AVERROR(EAGAIN) || result == AVERROR_EOF) return Status::Ok();
      if (result < 0) {
        return Error(StatusCode::kInternal, "cannot encode a frame (avcodec_receive_packet)", result);
      }
      av_packet_rescale_ts(packet, codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      result = av_interleaved_write_frame(format, packet);  // takes the packet's reference
      if (result < 0) {
        return Error(StatusCode::kUnavailable, "cannot write a packet (av_interleaved_write_frame)", result);
      }
    }
  }
};

StatusOr<std::unique_ptr<VideoWriter>> VideoWriter::Open(const std::filesystem::path& path,
                                                         int width,
                                                         int height,
                                                         const VideoWriterOptions& options) {
  options.Check();
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->width = width;
  impl->height = height;
  const std::string name = path.string();
  if (width < 2 || height < 2 || width > 16384 || height > 16384 || width % 2 != 0 || height % 2 != 0) {
    return InvalidArgumentError(name + ": video size " + std::to_string(width) + "x" +
                                std::to_string(height) +
                                ": width and height must be even, 2..16384 (yuv420p)");
  }

  // The encoder: libx264 when asked for or available, else MPEG-4 Part 2.
  const AVCodec* encoder = nullptr;
  if (options.codec != VideoCodec::kMpeg4) encoder = avcodec_find_encoder_by_name("libx264");
  if (encoder == nullptr && options.codec == VideoCodec::kH264) {
    return NotFoundError(name + ": this FFmpeg build has no libx264 encoder (H.264)");
  }
  if (encoder == nullptr) encoder = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
  if (encoder == nullptr) return NotFoundError(name + ": this FFmpeg build has no MPEG-4 encoder");
  impl->codec_name = encoder->name;
  const bool x264 = encoder->id == AV_CODEC_ID_H264;

  int result = avformat_alloc_output_context2(&impl->format, nullptr, "mp4", name.c_str());
  if (result < 0 || impl->format == nullptr) {
    return impl->Error(
        StatusCode::kInternal, "cannot create the MP4 muxer (avformat_alloc_output_context2)", result);
  }
  impl->codec = avcodec_alloc_context3(encoder);
  impl->frame = av_frame_alloc();
  impl->packet = av_packet_alloc();
  if (impl->codec == nullptr || impl->frame == nullptr || impl->packet == nullptr) {
    return impl->Error(StatusCode::kInternal, "out of memory", AVERROR(ENOMEM));
  }

  AVCodecContext* codec = impl->codec;
  const AVRational frame_rate = av_d2q(options.fps, 100000);
  codec->width = width;
  codec->height = height;
  codec->pix_fmt = AV_PIX_FMT_YUV420P;
  codec->time_base = av_inv_q(frame_rate);
  codec->framerate = frame_rate;
  codec->gop_size = std::max(1, static_cast<int>(std::lround(options.fps)));  // a key frame every second
  codec->thread_count = options.threads;
  codec->color_range = AVCOL_RANGE_MPEG;
  codec->colorspace = AVCOL_SPC_SMPTE170M;
  codec->color_primaries = AVCOL_PRI_SMPTE170M;
  codec->color_trc = AVCOL_TRC_SMPTE170M;
  if (impl->format->oformat->flags & AVFMT_GLOBALHEADER) codec->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  AVDictionary* encoder_options = nullptr;
  if (x264) {
    av_dict_set(&encoder_options, "preset", "veryfast", 0);
    av_dict_set_int(&encoder_options, "crf", options.crf, 0);
    av_dict_set(&encoder_options, "x264-params", "log=0", 0);  // x264's own messages: errors only
  } else {
    codec->flags |= AV_CODEC_FLAG_QSCALE;
    codec->global_quality = FF_QP2LAMBDA * options.mpeg4_qscale;
  }
  {
    const ScopedQuietFfmpegInfo quiet;
    result = avcodec_open2(codec, encoder, &encoder_options);
  }
  av_dict_free(&encoder_options);
  if (result < 0) {
    return impl->Error(
        StatusCode::kInternal, "cannot open the " + impl->codec_name + " encoder (avcodec_open2)", result);
  }

  impl->stream = avformat_new_stream(impl->format, nullptr);
  if (impl->stream == nullptr) {
    return impl->Error(
        StatusCode::kInternal, "cannot add the video stream (avformat_new_stream)", AVERROR(ENOMEM));
  }
  impl->stream->time_base = codec->time_base;
  impl->stream->avg_frame_rate = frame_rate;
  result = avcodec_parameters_from_context(impl->stream->codecpar, codec);
  if (result < 0) {
    return impl->Error(
        StatusCode::kInternal, "cannot set the stream parameters (avcodec_parameters_from_context)", result);
  }

  impl->frame->format = AV_PIX_FMT_YUV420P;
  impl->frame->width = width;
  impl->frame->height = height;
  result = av_frame_get_buffer(impl->frame, 0);
  if (result < 0)
    return impl->Error(StatusCode::kInternal, "cannot allocate a frame (av_frame_get_buffer)", result);
  impl->sws = sws_getContext(width,
                             height,
                             AV_PIX_FMT_BGR24,
                             width,
                             height,
                             AV_PIX_FMT_YUV420P,
                             SWS_BICUBIC,
                             nullptr,
                             nullptr,
                             nullptr);
  if (impl->sws == nullptr) {
    return impl->Error(
        StatusCode::kInternal, "cannot create the colour converter (sws_getContext)", AVERROR(EINVAL));
  }

  result = avio_open(&impl->format->pb, name.c_str(), AVIO_FLAG_WRITE);
  if (result < 0) {
    return impl->Error(StatusCode::kUnavailable, "cannot open the file for writing (avio_open)", result);
  }
  impl->file_created = true;
  AVDictionary* muxer_options = nullptr;
  av_dict_set(&muxer_options, "movflags", "+faststart", 0);  // index (moov) moved to the front at Close
  result = avformat_write_header(impl->format, &muxer_options);
  av_dict_free(&muxer_options);
  if (result < 0) {
    return impl->Error(
        StatusCode::kUnavailable, "cannot write the MP4 header (avformat_write_header)", result);
  }
  return std::unique_ptr<VideoWriter>(new VideoWriter(std::move(impl)));
}

VideoWriter::VideoWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
VideoWriter::~VideoWriter() = default;

Status VideoWriter::Write(const cv::Mat& image) {
  Impl& w = *impl_;
  if (!w.failure.ok()) return w.failure;
  if (w.closed) return FailedPreconditionError(w.path.string() + ": the video is already closed");
  if (image.cols != w.width || image.rows != w.height ||
      (image.type() != CV_8UC3 && image.type() != CV_8UC4)) {
    return InvalidArgumentError(w.path.string() + ": frame " + std::to_string(w.frames) + " is " +
                                std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                                " with type " + std::to_string(image.type()) + ", expected " +
                                std::to_string(w.width) + "x" + std::to_string(w.height) + " BGR (CV_8UC3)");
  }
  cv::Mat bgr = image;
  if (image.type() == CV_8UC4) cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
  int result = av_frame_make_writable(w.frame);  // the encoder may still hold the previous buffer
  if (result < 0) {
    w.failure =
        w.Error(StatusCode::kInternal, "cannot reuse the frame buffer (av_frame_make_writable)", result);
    return w.failure;
  }
  const std::uint8_t* source[1] = {bgr.data};
  const int source_stride[1] = {static_cast<int>(bgr.step[0])};
  sws_scale(w.sws, source, source_stride, 0, w.height, w.frame->data, w.frame->linesize);
  w.frame->pts = w.frames;
  Status status = w.Encode(w.frame);
  if (!status.ok()) {
    w.failure = status;
    return status;
  }
  ++w.frames;
  return Status::Ok();
}

Status VideoWriter::Close() {
  Impl& w = *impl_;
  if (!w.failure.ok()) return w.failure;
  if (w.closed) return Status::Ok();
  Status status = w.Encode(nullptr);  // drain the delayed frames
  if (status.ok()) {
    int result = 0;
    {
      const ScopedQuietFfmpegInfo quiet;
      result = av_write_trailer(w.format);
    }
    if (result < 0)
      status = w.Error(StatusCode::kUnavailable, "cannot write the MP4 index (av_write_trailer)", result);
  }
  if (status.ok()) {
    const int result = avio_closep(&w.format->pb);
    if (result < 0) status = w.Error(StatusCode::kUnavailable, "cannot close the file (avio_closep)", result);
  }
  if (!status.ok()) {
    w.failure = status;
    return status;
  }
  w.closed = true;
  return Status::Ok();
}

const std::string& VideoWriter::codec_name() const { return impl_->codec_name; }
std::int64_t VideoWriter::frames_written() const { return impl_->frames; }
const std::filesystem::path& VideoWriter::path() const { return impl_->path; }

}  // namespace kinmocap
