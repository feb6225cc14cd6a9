#include "kinmocap/io/mkv_reader.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/avutil.h>
#include <libavutil/log.h>
#include <libavutil/pixdesc.h>
#include <libswscale/swscale.h>
}

#include "kinmocap/util/check.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <deque>
#include <limits>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <system_error>
#include <utility>

namespace kinmocap {
namespace {

using std::chrono::microseconds;
using std::chrono::nanoseconds;

constexpr int kMaxImageSide = 16384;           // larger track sizes are rejected (corrupt header)
constexpr std::size_t kImuSampleBytes = 40;    // u64 + 3 f32 + u64 + 3 f32
constexpr std::size_t kMaxPendingBlocks = 64;  // capture look-ahead bound (blocks over all tracks)
constexpr int kAvioBufferBytes = 1 << 16;
constexpr std::size_t kKeptLogLines = 8;
// Plausibility bounds that keep timestamp arithmetic far from int64 overflow (a device clock runs
// for years before reaching 2^60 ns).
constexpr std::int64_t kMaxTimestampNs = std::int64_t{1} << 60;
constexpr std::int64_t kMaxBlockTimeUs = std::int64_t{1} << 50;  // ~35 years
constexpr std::int64_t kMaxDelayNs = 1'000'000'000'000;          // 1000 s

// --- FFmpeg log capture ----------------------------------------------------------------------------
// While a kinmocap call runs, FFmpeg's messages go to that reader's log (quoted in error messages)
// instead of stderr; outside our calls FFmpeg logs as usual.

thread_local std::deque<std::string>* g_log_sink = nullptr;

// The first error the Matroska demuxer logs while it parses (it logs, skips the damaged element
// and resynchronizes on the next cluster, so av_read_frame itself still succeeds).
struct DemuxError {
  std::int64_t position = -1;  // byte offset of the demuxer when it logged the error
  std::string text;
};
thread_local AVFormatContext* g_active_format = nullptr;
thread_local std::optional<DemuxError>* g_demux_error = nullptr;

void LogCallback(void* avcl, int level, const char* fmt, va_list vl) {
  const bool demux_error = g_active_format != nullptr && avcl == g_active_format && level <= AV_LOG_ERROR &&
                           g_demux_error != nullptr;
  if (g_log_sink == nullptr && !demux_error) {
    av_log_default_callback(avcl, level, fmt, vl);
    return;
  }
  if (level > AV_LOG_ERROR) return;
  char line[512];
  int print_prefix = 1;
  av_log_format_line2(avcl, level, fmt, vl, line, sizeof(line), &print_prefix);
  std::string text(line);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  // Drop the "[matroska,webm @ 0x55d7...] " context prefix.
  if (!text.empty() && text.front() == '[') {
    const std::size_t close = text.find("] ");
    if (close != std::string::npos) text.erase(0, close + 2);
  }
  if (text.empty()) return;
  if (demux_error && !g_demux_error->has_value()) {
    DemuxError error;
    error.position = g_active_format->pb != nullptr ? avio_tell(g_active_format->pb) : -1;
    error.text = text;
    *g_demux_error = std::move(error);
  }
  if (g_log_sink == nullptr) return;
  g_log_sink->push_back(std::move(text));
  while (g_log_sink->size() > kKeptLogLines) g_log_sink->pop_front();
}

// Routes the demuxer's errors to `error` while it lives.
class ScopedDemuxErrorCapture {
 public:
  ScopedDemuxErrorCapture(AVFormatContext* format, std::optional<DemuxError>* error)
      : previous_format_(g_active_format), previous_error_(g_demux_error) {
    g_active_format = format;
    g_demux_error = error;
  }
  ~ScopedDemuxErrorCapture() {
    g_active_format = previous_format_;
    g_demux_error = previous_error_;
  }
  ScopedDemuxErrorCapture(const ScopedDemuxErrorCapture&) = delete;
  ScopedDemuxErrorCapture& operator=(const ScopedDemuxErrorCapture&) = delete;

 private:
  AVFormatContext* previous_format_;
  std::optional<DemuxError>* previous_error_;
};

void InstallLogCallback() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_callback(LogCallback); });
}

class ScopedLogCapture {
 public:
  explicit ScopedLogCapture(std::deque<std::string>* sink) : previous_(g_log_sink) {
    InstallLogCallback();
    g_log_sink = sink;
  }
  ~ScopedLogCapture() { g_log_sink = previous_; }
  ScopedLogCapture(const ScopedLogCapture&) = delete;
  ScopedLogCapture& operator=(const ScopedLogCapture&) = delete;

 private:
  std::deque<std::string>* previous_;
};

std::string AvError(int code) {
  char buffer[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, buffer, sizeof(buffer));
  return buffer;
}

// " (FFmpeg: last; messages)" or "".
std::string LogSuffix(const std::deque<std::string>& log) {
  if (log.empty()) return "";
  std::string out = " (FFmpeg: ";
  const std::size_t first = log.size() > 3 ? log.size() - 3 : 0;
  for (std::size_t i = first; i < log.size(); ++i) {
    if (i > first) out += "; ";
    out += log[i];
  }
  return out + ")";
}

// --- Byte sources -----------------------------------------------------------------------------------

class ByteSource {
 public:
  virtual ~ByteSource() = default;
  // Up to `size` bytes; 0 at the end; -1 on an I/O error.
  virtual int Read(std::uint8_t* buffer, int size) = 0;
  // New position or -1.
  virtual std::int64_t Seek(std::int64_t offset, int whence) = 0;
  virtual std::int64_t Size() const = 0;
};

class MemorySource final : public ByteSource {
 public:
  explicit MemorySource(std::shared_ptr<const std::string> bytes) : bytes_(std::move(bytes)) {}
  int Read(std::uint8_t* buffer, int size) override {
    const std::int64_t total = Size();
    if (position_ >= total || size <= 0) return 0;
    const std::int64_t n = std::min<std::int64_t>(size, total - position_);
    std::memcpy(buffer, bytes_->data() + position_, static_cast<std::size_t>(n));
    position_ += n;
    return static_cast<int>(n);
  }
  std::int64_t Seek(std::int64_t offset, int whence) override {
    std::int64_t target = -1;
    if (whence == SEEK_SET) target = offset;
    if (whence == SEEK_CUR) target = position_ + offset;
    if (whence == SEEK_END) target = Size() + offset;
    if (target < 0) return -1;
    position_ = target;
    return position_;
  }
  std::int64_t Size() const override { return static_cast<std::int64_t>(bytes_->size()); }

 private:
  std::shared_ptr<const std::string> bytes_;
  std::int64_t position_ = 0;
};

class FileSource final : public ByteSource {
 public:
  FileSource(std::FILE* file, std::int64_t size) : file_(file), size_(size) {}
  ~FileSource() override { std::fclose(file_); }
  FileSource(const FileSource&) = delete;
  FileSource& operator=(const FileSource&) = delete;
  int Read(std::uint8_t* buffer, int size) override {
    if (size <= 0) return 0;
    const std::size_t n = std::fread(buffer, 1, static_cast<std::size_t>(size), file_);
    if (n == 0 && std::ferror(file_)) return -1;
    return static_cast<int>(n);
  }
  std::int64_t Seek(std::int64_t offset, int whence) override {
    if (fseeko(file_, static_cast<off_t>(offset), whence) != 0) return -1;
    return static_cast<std::int64_t>(ftello(file_));
  }
  std::int64_t Size() const override { return size_; }

 private:
  std::FILE* file_;
  std::int64_t size_;
};

// Where a recording's bytes come from; can open any number of independent sources.
struct SourceSpec {
  std::string name;                          // path or memory name, for messages
  std::filesystem::path path;                // when bytes is null
  std::shared_ptr<const std::string> bytes;  // memory recording

  StatusOr<std::unique_ptr<ByteSource>> Open() const {
    if (bytes) return std::unique_ptr<ByteSource>(std::make_unique<MemorySource>(bytes));
    std::error_code error;
    const bool exists = std::filesystem::exists(path, error);
    if (!exists) return NotFoundError(name + ": no such file");
    if (std::filesystem::is_directory(path, error)) return InvalidArgumentError(name + ": is a directory");
    const std::uintmax_t size = std::filesystem::file_size(path, error);
    if (error) return UnavailableError(name + ": cannot read its size: " + error.message());
    std::FILE* file = std::fopen(path.c_str(), "rb");
    if (file == nullptr) return UnavailableError(name + ": cannot open: " + std::strerror(errno));
    return std::unique_ptr<ByteSource>(std::make_unique<FileSource>(file, static_cast<std::int64_t>(size)));
  }
};

int AvioRead(void* opaque, std::uint8_t* buffer, int size) {
  const int n = static_cast<ByteSource*>(opaque)->Read(buffer, size);
  if (n < 0) return AVERROR(EIO);
  if (n == 0) return AVERROR_EOF;
  return n;
}

std::int64_t AvioSeek(void* opaque, std::int64_t offset, int whence) {
  auto* source = static_cast<ByteSource*>(opaque);
  whence &= ~AVSEEK_FORCE;
  if (whence == AVSEEK_SIZE) return source->Size();
  return source->Seek(offset, whence);
}

struct PacketDeleter {
  void operator()(AVPacket* packet) const { av_packet_free(&packet); }
};
using PacketPtr = std::unique_ptr<AVPacket, PacketDeleter>;

// One libavformat demuxer over its own byte source (custom AVIOContext).
class Demuxer {
 public:
  ~Demuxer() {
    if (format_ != nullptr) avformat_close_input(&format_);
    if (avio_ != nullptr) {
      av_freep(&avio_->buffer);
      avio_context_free(&avio_);
    }
  }

  // tolerate_errors: damaged data end the reading silently (a truncated file opened on purpose).
  static StatusOr<std::unique_ptr<Demuxer>> Open(const SourceSpec& spec,
                                                 std::deque<std::string>* log,
                                                 bool tolerate_errors) {
    InstallLogCallback();
    auto demuxer = std::unique_ptr<Demuxer>(new Demuxer());
    demuxer->tolerate_errors_ = tolerate_errors;
    KINMOCAP_ASSIGN_OR_RETURN(demuxer->source_, spec.Open());
    auto* buffer = static_cast<std::uint8_t*>(av_malloc(kAvioBufferBytes));
    if (buffer == nullptr) return InternalError(spec.name + ": out of memory");
    demuxer->avio_ =
        avio_alloc_context(buffer, kAvioBufferBytes, 0, demuxer->source_.get(), AvioRead, nullptr, AvioSeek);
    if (demuxer->avio_ == nullptr) {
      av_free(buffer);
      return InternalError(spec.name + ": cannot allocate an AVIOContext");
    }
    demuxer->format_ = avformat_alloc_context();
    if (demuxer->format_ == nullptr) return InternalError(spec.name + ": cannot allocate an AVFormatContext");
    demuxer->format_->pb = demuxer->avio_;
    demuxer->format_->flags |= AVFMT_FLAG_CUSTOM_IO;
    const AVInputFormat* matroska = av_find_input_format("matroska");
    if (matroska == nullptr) return InternalError("FFmpeg was built without the Matroska demuxer");
    int result = 0;
    {
      ScopedDemuxErrorCapture errors(demuxer->format_, &demuxer->error_);
      result = avformat_open_input(&demuxer->format_, nullptr, matroska, nullptr);
    }
    if (result < 0) {
      // avformat_open_input freed the context on failure.
      demuxer->format_ = nullptr;
      return DataLossError(spec.name + ": cannot read the Matroska header: " + AvError(result) +
                           ", at byte " + std::to_string(demuxer->Position()) + LogSuffix(*log));
    }
    if (demuxer->error_ && !tolerate_errors) {
      return DataLossError(spec.name + ": corrupt Matroska header near byte " +
                           std::to_string(demuxer->error_->position) + ": " + demuxer->error_->text);
    }
    return demuxer;
  }

  AVFormatContext* format() const { return format_; }
  std::int64_t Position() const { return avio_ != nullptr ? avio_tell(avio_) : 0; }
  std::int64_t Size() const { return source_ ? source_->Size() : 0; }

  // Keeps only the given streams.
  void KeepOnly(const std::vector<int>& streams) {
    for (unsigned i = 0; i < format_->nb_streams; ++i) {
      const bool keep = std::find(streams.begin(), streams.end(), static_cast<int>(i)) != streams.end();
      format_->streams[i]->discard = keep ? AVDISCARD_DEFAULT : AVDISCARD_ALL;
    }
  }

  // 1: packet, 0: end of file, or an error status.
  StatusOr<int> Read(AVPacket* packet, const std::string& name, const std::deque<std::string>& log) {
    int result = 0;
    {
      ScopedDemuxErrorCapture errors(format_, &error_);
      result = av_read_frame(format_, packet);
    }
    if (error_ && !tolerate_errors_) {
      av_packet_unref(packet);
      return DataLossError(name + ": corrupt Matroska data near byte " + std::to_string(error_->position) +
                           ": " + error_->text);
    }
    if (result == AVERROR_EOF) return 0;
    if (result < 0) {
      return DataLossError(name + ": read error at byte " + std::to_string(Position()) + ": " +
                           AvError(result) + LogSuffix(log));
    }
    return 1;
  }

 private:
  Demuxer() = default;
  std::unique_ptr<ByteSource> source_;
  AVIOContext* avio_ = nullptr;
  AVFormatContext* format_ = nullptr;
  bool tolerate_errors_ = false;
  std::optional<DemuxError> error_;  // sticky: once damaged, every later read fails
};

// --- Small parsers -----------------------------------------------------------------------------------

std::string Upper(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return std::toupper(c); });
  return out;
}

std::string FourccName(std::uint32_t tag) {
  std::string out;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((tag >> (8 * i)) & 0xFF);
    out += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  }
  return out;
}

constexpr std::uint32_t Fourcc(char a, char b, char c, char d) {
  return static_cast<std::uint32_t>(static_cast<unsigned char>(a)) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(b)) << 8) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(c)) << 16) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(d)) << 24);
}

StatusOr<std::int64_t> ParseIntegerTag(const RecordingInfo& info, const std::string& key) {
  const auto it = info.tags.find(key);
  if (it == info.tags.end()) return std::int64_t{0};
  std::string_view text = it->second;
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.front()))) text.remove_prefix(1);
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.remove_suffix(1);
  std::int64_t value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (error != std::errc() || end != text.data() + text.size() || text.empty()) {
    return InvalidArgumentError(info.path + ": tag " + key + " is not an integer: '" + it->second + "'");
  }
  return value;
}

std::map<std::string, std::string> DictionaryToMap(const AVDictionary* dictionary) {
  std::map<std::string, std::string> out;
  const AVDictionaryEntry* entry = nullptr;
  while ((entry = av_dict_get(dictionary, "", entry, AV_DICT_IGNORE_SUFFIX)) != nullptr) {
    out.emplace(entry->key, entry->value);
  }
  return out;
}

bool IsK4aTag(const std::string& key) { return key.rfind("K4A_", 0) == 0; }

std::optional<ColorResolution> ResolutionFromSize(int width, int height) {
  for (const ColorResolution r : {ColorResolution::k720p,
                                  ColorResolution::k1080p,
                                  ColorResolution::k1440p,
                                  ColorResolution::k1536p,
                                  ColorResolution::k2160p,
                                  ColorResolution::k3072p}) {
    const ImageSize size = ColorResolutionSize(r);
    if (size.width == width && size.height == height) return r;
  }
  return std::nullopt;
}

std::int64_t ToMicroseconds(std::int64_t pts, AVRational time_base) {
  return av_rescale_q(pts, time_base, AVRational{1, 1000000});
}

std::string Micros(microseconds t) { return std::to_string(t.count()) + " us"; }

// --- Header → RecordingInfo ----------------------------------------------------------------------------

struct ParsedHeader {
  RecordingInfo info;
  std::vector<internal::TrackCandidate> candidates;
};

Status ParseVideoTrack(const std::string& path,
                       const AVStream* stream,
                       const char* label,
                       RecordingTrackInfo* track) {
  const AVCodecParameters* par = stream->codecpar;
  track->width = par->width;
  track->height = par->height;
  if (par->width <= 0 || par->height <= 0 || par->width > kMaxImageSide || par->height > kMaxImageSide) {
    return InvalidArgumentError(path + ": " + label + " track has an invalid size " +
                                std::to_string(par->width) + "x" + std::to_string(par->height));
  }
  return Status::Ok();
}

StatusOr<ColorFormat> ColorFormatOfStream(const std::string& path, const AVStream* stream) {
  const AVCodecParameters* par = stream->codecpar;
  switch (par->codec_tag) {
    case Fourcc('M', 'J', 'P', 'G'):
      return ColorFormat::kMjpg;
    case Fourcc('N', 'V', '1', '2'):
      return ColorFormat::kNv12;
    case Fourcc('Y', 'U', 'Y', '2'):
      return ColorFormat::kYuy2;
    case Fourcc('B', 'G', 'R', 'A'):
      return ColorFormat::kBgra;
    default:
      break;
  }
  if (par->codec_id == AV_CODEC_ID_MJPEG) return ColorFormat::kMjpg;
  if (par->codec_id == AV_CODEC_ID_RAWVIDEO) {
    switch (par->format) {
      case AV_PIX_FMT_NV12:
        return ColorFormat::kNv12;
      case AV_PIX_FMT_YUYV422:
        return ColorFormat::kYuy2;
      case AV_PIX_FMT_BGRA:
        return ColorFormat::kBgra;
      default:
        break;
    }
  }
  return InvalidArgumentError(path + ": COLOR track has unsupported codec " +
                              std::string(avcodec_get_name(par->codec_id)) + " (fourcc '" +
                              FourccName(par->codec_tag) + "'); expected MJPG, NV12, YUY2 or BGRA");
}

Status CheckB16g(const std::string& path, const AVStream* stream, const char* label) {
  const AVCodecParameters* par = stream->codecpar;
  const bool b16g = par->codec_tag == Fourcc('b', '1', '6', 'g') ||
                    (par->codec_id == AV_CODEC_ID_RAWVIDEO && par->format == AV_PIX_FMT_GRAY16BE);
  if (!b16g) {
    return InvalidArgumentError(path + ": " + label + " track has unsupported codec " +
                                std::string(avcodec_get_name(par->codec_id)) + " (fourcc '" +
                                FourccName(par->codec_tag) + "'); expected b16g (16-bit big-endian)");
  }
  return Status::Ok();
}

// The value of a K4A_* tag, "" when absent.
std::string TagValue(const RecordingInfo& info, const char* key) {
  const auto it = info.tags.find(key);
  return it == info.tags.end() ? std::string() : it->second;
}

// Header stage: the K4A_* tags (global first, then per stream; the first occurrence wins), one track
// candidate per stream, and the stream of the calibration attachment (by its K4A_CALIBRATION_FILE tag,
// else by the file name calibration.json).
std::vector<internal::TrackCandidate> ReadStreams(const AVFormatContext* format,
                                                  RecordingInfo* info,
                                                  std::optional<int>* calibration_attachment) {
  for (const auto& [key, value] : DictionaryToMap(format->metadata)) {
    if (IsK4aTag(key)) info->tags.emplace(key, value);
  }
  std::vector<internal::TrackCandidate> candidates;
  std::optional<int> calibration_stream;
  std::optional<int> calibration_by_name;
  for (unsigned i = 0; i < format->nb_streams; ++i) {
    const AVStream* stream = format->streams[i];
    internal::TrackCandidate candidate;
    candidate.stream_index = static_cast<int>(i);
    candidate.tags = DictionaryToMap(stream->metadata);
    for (const auto& [key, value] : candidate.tags) {
      if (IsK4aTag(key)) info->tags.emplace(key, value);
    }
    const auto title = candidate.tags.find("title");
    if (title != candidate.tags.end()) candidate.name = title->second;
    switch (stream->codecpar->codec_type) {
      case AVMEDIA_TYPE_VIDEO:
        candidate.kind = internal::TrackCandidate::Kind::kVideo;
        break;
      case AVMEDIA_TYPE_SUBTITLE:
        candidate.kind = internal::TrackCandidate::Kind::kSubtitle;
        break;
      case AVMEDIA_TYPE_ATTACHMENT: {
        candidate.kind = internal::TrackCandidate::Kind::kAttachment;
        const auto filename = candidate.tags.find("filename");
        if (candidate.tags.count("K4A_CALIBRATION_FILE") != 0 && !calibration_stream) calibration_stream = i;
        if (filename != candidate.tags.end() && filename->second == "calibration.json" &&
            !calibration_by_name) {
          calibration_by_name = i;
        }
        break;
      }
      default:
        candidate.kind = internal::TrackCandidate::Kind::kOther;
        break;
    }
    candidates.push_back(std::move(candidate));
  }
  *calibration_attachment = calibration_stream ? calibration_stream : calibration_by_name;
  return candidates;
}

// Header stage: the COLOR, DEPTH, IR and IMU tracks (SelectK4aTracks) and the custom tracks;
// kInvalidArgument when none of the four is there.
Status SelectTracks(const std::string& path,
                    const std::vector<internal::TrackCandidate>& candidates,
                    RecordingInfo* info) {
  const internal::K4aTrackSelection selection = internal::SelectK4aTracks(candidates);
  auto fill =
      [&](const std::optional<int>& index, bool by_tag, const char* label, RecordingTrackInfo* track) {
        if (!index) return;
        const internal::TrackCandidate& candidate = candidates[*index];
        track->present = true;
        track->stream_index = candidate.stream_index;
        track->name = candidate.name;
        track->found_by_tag = by_tag;
        const auto uid = candidate.tags.find(std::string("K4A_") + label + "_TRACK");
        if (uid != candidate.tags.end()) track->track_uid = uid->second;
      };
  fill(selection.color, selection.color_by_tag, "COLOR", &info->color_track);
  fill(selection.depth, selection.depth_by_tag, "DEPTH", &info->depth_track);
  fill(selection.ir, selection.ir_by_tag, "IR", &info->ir_track);
  fill(selection.imu, selection.imu_by_tag, "IMU", &info->imu_track);
  for (const int index : selection.custom) {
    const std::string& name = candidates[index].name;
    info->custom_tracks.push_back(name.empty() ? "#" + std::to_string(candidates[index].stream_index) : name);
  }
  if (!info->color_track.present && !info->depth_track.present && !info->ir_track.present &&
      !info->imu_track.present) {
    return InvalidArgumentError(
        path +
        ": not an Azure Kinect recording: no COLOR, DEPTH, IR or IMU track (by K4A_*_TRACK "
        "tag or track name)");
  }
  return Status::Ok();
}

// Header stage: device, firmware, modes, role and delays from the scalar K4A_* tags.
Status ParseScalarTags(const std::string& path, RecordingInfo* info) {
  info->serial = TagValue(*info, "K4A_DEVICE_SERIAL_NUMBER");
  info->color_firmware_version = TagValue(*info, "K4A_COLOR_FIRMWARE_VERSION");
  info->depth_firmware_version = TagValue(*info, "K4A_DEPTH_FIRMWARE_VERSION");
  info->color_mode = TagValue(*info, "K4A_COLOR_MODE");
  info->ir_mode = TagValue(*info, "K4A_IR_MODE");
  info->imu_mode = TagValue(*info, "K4A_IMU_MODE");
  if (const std::string sync = TagValue(*info, "K4A_WIRED_SYNC_MODE"); !sync.empty()) {
    const std::optional<DeviceRole> role = DeviceRoleFromName(sync);
    if (!role) {
      return InvalidArgumentError(path + ": tag K4A_WIRED_SYNC_MODE has unknown value '" + sync +
                                  "' (expected STANDALONE, MASTER or SUBORDINATE)");
    }
    info->role = *role;
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t depth_delay_ns, ParseIntegerTag(*info, "K4A_DEPTH_DELAY_NS"));
  KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t subordinate_delay_ns,
                            ParseIntegerTag(*info, "K4A_SUBORDINATE_DELAY_NS"));
  KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t start_offset_ns,
                            ParseIntegerTag(*info, "K4A_START_OFFSET_NS"));
  if (start_offset_ns < 0 || start_offset_ns > kMaxTimestampNs) {
    return InvalidArgumentError(
        path + ": tag K4A_START_OFFSET_NS is out of range: " + std::to_string(start_offset_ns));
  }
  if (std::abs(depth_delay_ns) > kMaxDelayNs) {
    return InvalidArgumentError(
        path + ": tag K4A_DEPTH_DELAY_NS is out of range: " + std::to_string(depth_delay_ns));
  }
  if (subordinate_delay_ns < 0 || subordinate_delay_ns > kMaxDelayNs) {
    return InvalidArgumentError(
        path + ": tag K4A_SUBORDINATE_DELAY_NS is out of range: " + std::to_string(subordinate_delay_ns));
  }
  info->depth_delay_off_color = nanoseconds(depth_delay_ns);
  info->start_offset = nanoseconds(start_offset_ns);
  // The SDK reads the subordinate delay only for subordinates.
  if (info->role == DeviceRole::kSubordinate) {
    info->subordinate_delay_off_master = nanoseconds(subordinate_delay_ns);
  } else if (subordinate_delay_ns != 0) {
    info->warnings.push_back("K4A_SUBORDINATE_DELAY_NS = " + std::to_string(subordinate_delay_ns) + " on a " +
                             std::string(DeviceRoleName(info->role)) + " recording is ignored");
  }
  return Status::Ok();
}

// Header stage: the depth mode (K4A_DEPTH_MODE) and the DEPTH / IR tracks' codec and size.
Status ParseDepthTracks(const std::string& path, const AVFormatContext* format, RecordingInfo* info) {
  const std::string depth_mode = TagValue(*info, "K4A_DEPTH_MODE");
  if (!depth_mode.empty()) {
    const std::optional<DepthMode> mode = DepthModeFromName(depth_mode);
    if (!mode)
      return InvalidArgumentError(path + ": tag K4A_DEPTH_MODE has unknown value '" + depth_mode + "'");
    info->depth_mode = *mode;
  } else if (info->depth_track.present || info->ir_track.present) {
    return InvalidArgumentError(path + ": tag K4A_DEPTH_MODE is missing although the recording has a " +
                                (info->depth_track.present ? "DEPTH" : "IR") + " track");
  }
  const ImageSize depth_size = DepthModeSize(info->depth_mode);
  for (auto [track, label] : {std::pair{&info->depth_track, "DEPTH"}, std::pair{&info->ir_track, "IR"}}) {
    if (!track->present) continue;
    const AVStream* stream = format->streams[track->stream_index];
    KINMOCAP_RETURN_IF_ERROR(ParseVideoTrack(path, stream, label, track));
    KINMOCAP_RETURN_IF_ERROR(CheckB16g(path, stream, label));
    track->codec = "b16g";
    if (track->width != depth_size.width || track->height != depth_size.height) {
      return InvalidArgumentError(path + ": " + label + " track is " + std::to_string(track->width) + "x" +
                                  std::to_string(track->height) + " but K4A_DEPTH_MODE " + depth_mode +
                                  " is " + std::to_string(depth_size.width) + "x" +
                                  std::to_string(depth_size.height));
    }
  }
  if (info->depth_mode == DepthMode::kPassiveIr && info->depth_track.present) {
    info->warnings.push_back("PASSIVE_IR recording has a DEPTH track");
  }
  return Status::Ok();
}

// Header stage: the COLOR track's format and resolution, checked against K4A_COLOR_MODE.
Status ParseColorTrack(const std::string& path, const AVFormatContext* format, RecordingInfo* info) {
  if (!info->color_track.present) return Status::Ok();
  RecordingTrackInfo& color = info->color_track;
  const AVStream* stream = format->streams[color.stream_index];
  KINMOCAP_RETURN_IF_ERROR(ParseVideoTrack(path, stream, "COLOR", &color));
  KINMOCAP_ASSIGN_OR_RETURN(const ColorFormat color_format, ColorFormatOfStream(path, stream));
  info->color_format = color_format;
  color.codec = std::string(ColorFormatName(color_format));
  const std::optional<ColorResolution> resolution = ResolutionFromSize(color.width, color.height);
  if (resolution) {
    info->color_resolution = *resolution;
  } else {
    info->warnings.push_back("colour size " + std::to_string(color.width) + "x" +
                             std::to_string(color.height) +
                             " is not an Azure Kinect resolution: no colour intrinsics");
  }
  if ((color_format == ColorFormat::kNv12 || color_format == ColorFormat::kYuy2) &&
      (color.width % 2 != 0 || color.height % 2 != 0)) {
    return InvalidArgumentError(path + ": COLOR track " + color.codec + " needs an even size, got " +
                                std::to_string(color.width) + "x" + std::to_string(color.height));
  }
  if (!info->color_mode.empty()) {
    const std::string expected =
        color.codec + "_" + (resolution ? std::string(ColorResolutionName(*resolution)) : "?");
    if (Upper(info->color_mode) != expected) {
      info->warnings.push_back("K4A_COLOR_MODE '" + info->color_mode + "' does not match the COLOR track (" +
                               expected + ")");
    }
  }
  return Status::Ok();
}

// Header stage: frame rate (the video tracks' DefaultDuration, FFmpeg's avg_frame_rate), frame period
// and duration (Segment Info), with warnings for odd rates and a depth delay of a frame or more.
void ParseTiming(const AVFormatContext* format, RecordingInfo* info) {
  for (const RecordingTrackInfo* track : {&info->color_track, &info->depth_track, &info->ir_track}) {
    if (!track->present) continue;
    const AVRational rate = format->streams[track->stream_index]->avg_frame_rate;
    if (rate.num <= 0 || rate.den <= 0) continue;
    const double fps = av_q2d(rate);
    if (info->fps == 0.0) {
      info->fps = fps;
    } else if (std::abs(info->fps - fps) > 1e-6 * fps) {
      info->warnings.push_back(track->name + " track frame rate " + std::to_string(fps) + " differs from " +
                               std::to_string(info->fps));
    }
  }
  if (info->fps > 0.0) {
    info->frame_period = microseconds(static_cast<std::int64_t>(std::llround(1e6 / info->fps)));
    const bool standard = std::abs(info->fps - 5.0) < 1e-3 || std::abs(info->fps - 15.0) < 1e-3 ||
                          std::abs(info->fps - 30.0) < 1e-3;
    if (!standard)
      info->warnings.push_back("frame rate " + std::to_string(info->fps) + " is not 5, 15 or 30 fps");
  }
  if (format->duration != AV_NOPTS_VALUE && format->duration > 0) {
    info->duration = microseconds(av_rescale_q(format->duration, AV_TIME_BASE_Q, AVRational{1, 1000000}));
  }
  const std::int64_t depth_delay_ns = info->depth_delay_off_color.count();
  if (depth_delay_ns != 0 && info->frame_period.count() > 0 &&
      std::abs(depth_delay_ns) >= std::chrono::duration_cast<nanoseconds>(info->frame_period).count()) {
    info->warnings.push_back("K4A_DEPTH_DELAY_NS " + std::to_string(depth_delay_ns) +
                             " is not below one frame period");
  }
}

// Header stage: the calibration.json attachment (trailing NULs stripped) parsed into
// RecordingInfo::calibration, else calibration_error (kNotFound when require_calibration).
Status ParseCalibrationAttachment(const std::string& path,
                                  const AVFormatContext* format,
                                  std::optional<int> attachment,
                                  bool require_calibration,
                                  RecordingInfo* info) {
  if (attachment) {
    const AVCodecParameters* par = format->streams[*attachment]->codecpar;
    if (par->extradata != nullptr && par->extradata_size > 0) {
      info->calibration_json.assign(reinterpret_cast<const char*>(par->extradata),
                                    static_cast<std::size_t>(par->extradata_size));
    }
    while (!info->calibration_json.empty() && info->calibration_json.back() == '\0')
      info->calibration_json.pop_back();
    StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(info->calibration_json);
    if (calibration.ok()) {
      info->calibration = std::move(calibration).value();
      if (!info->serial.empty() && !info->calibration->serial.empty() &&
          info->calibration->serial != info->serial) {
        info->warnings.push_back("calibration.json is for serial " + info->calibration->serial +
                                 ", the recording for " + info->serial);
      }
    } else {
      info->calibration_error =
          "calibration.json attachment does not parse: " + calibration.status().message();
    }
  } else {
    info->calibration_error = "no calibration.json attachment";
  }
  if (!info->calibration_error.empty()) {
    if (require_calibration) return NotFoundError(path + ": " + info->calibration_error);
    info->warnings.push_back(info->calibration_error);
  }
  return Status::Ok();
}

// The recording's header (tags, tracks, timing, calibration) as RecordingInfo, by the stages above.
StatusOr<ParsedHeader> ParseHeader(const SourceSpec& spec,
                                   const Demuxer& demuxer,
                                   const MkvReaderOptions& options) {
  ParsedHeader parsed;
  RecordingInfo& info = parsed.info;
  info.path = spec.name;
  info.file_size_bytes = demuxer.Size();
  const AVFormatContext* format = demuxer.format();
  const std::string& path = spec.name;

  std::optional<int> calibration_attachment;
  parsed.candidates = ReadStreams(format, &info, &calibration_attachment);
  KINMOCAP_RETURN_IF_ERROR(SelectTracks(path, parsed.candidates, &info));
  KINMOCAP_RETURN_IF_ERROR(ParseScalarTags(path, &info));
  KINMOCAP_RETURN_IF_ERROR(ParseDepthTracks(path, format, &info));
  KINMOCAP_RETURN_IF_ERROR(ParseColorTrack(path, format, &info));
  if (info.imu_track.present) info.imu_track.codec = "S_K4A/IMU";  // samples are checked when read
  if (options.require_depth && !info.depth_track.present) {
    return FailedPreconditionError(path +
                                   ": recording has no DEPTH track (no K4A_DEPTH_TRACK tag, no track named "
                                   "DEPTH; K4A_DEPTH_MODE " +
                                   std::string(DepthModeName(info.depth_mode)) + ")");
  }
  ParseTiming(format, &info);
  KINMOCAP_RETURN_IF_ERROR(
      ParseCalibrationAttachment(path, format, calibration_attachment, options.require_calibration, &info));
  return parsed;
}

// Opens a demuxer and checks the EBML layout (magic, truncation) before FFmpeg sees the file.
StatusOr<std::unique_ptr<Demuxer>> OpenChecked(const SourceSpec& spec,
                                               const MkvReaderOptions& options,
                                               std::deque<std::string>* log,
                                               std::int64_t* truncated_at) {
  {
    KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<ByteSource> source, spec.Open());
    std::string head(4096, '\0');
    int filled = 0;
    while (filled < static_cast<int>(head.size())) {
      const int n = source->Read(reinterpret_cast<std::uint8_t*>(head.data()) + filled,
                                 static_cast<int>(head.size()) - filled);
      if (n < 0) return UnavailableError(spec.name + ": read error at byte " + std::to_string(filled));
      if (n == 0) break;
      filled += n;
    }
    head.resize(static_cast<std::size_t>(filled));
    const Status layout =
        internal::CheckEbmlLayout(head, source->Size(), options.allow_truncated, truncated_at);
    if (!layout.ok()) return layout.WithPrefix(spec.name);
  }
  return Demuxer::Open(spec, log, options.allow_truncated && *truncated_at >= 0);
}

// kDataLoss when the video data end more than two frame periods before the header's duration
// (damaged clusters FFmpeg skipped). max_block_time_us < 0: no video block was read.
Status EndOfDataStatus(const std::string& name,
                       const RecordingInfo& info,
                       std::int64_t max_block_time_us,
                       std::int64_t blocks,
                       std::int64_t last_good_end_byte,
                       const std::deque<std::string>& log) {
  if (info.duration.count() <= 0 || info.frame_period.count() <= 0) return Status::Ok();
  if (blocks > 0 && max_block_time_us >= info.duration.count() - 2 * info.frame_period.count())
    return Status::Ok();
  const std::string where =
      blocks == 0 ? "no video block could be read"
                  : "the video data end after " + std::to_string(blocks) + " blocks at block time " +
                        Micros(microseconds(max_block_time_us)) + " (last good block ends at byte " +
                        std::to_string(last_good_end_byte) + ")";
  return DataLossError(name + ": " + where + ", but the header's duration is " + Micros(info.duration) +
                       ": clusters are damaged or missing" + LogSuffix(log));
}

// --- Image decoding ---------------------------------------------------------------------------------

struct CodecContextDeleter {
  void operator()(AVCodecContext* context) const { avcodec_free_context(&context); }
};
struct FrameDeleter {
  void operator()(AVFrame* frame) const { av_frame_free(&frame); }
};
struct SwsDeleter {
  void operator()(SwsContext* context) const { sws_freeContext(context); }
};

bool IsFullRangeFormat(int format) {
  return format == AV_PIX_FMT_YUVJ420P || format == AV_PIX_FMT_YUVJ422P || format == AV_PIX_FMT_YUVJ444P ||
         format == AV_PIX_FMT_YUVJ440P || format == AV_PIX_FMT_YUVJ411P;
}

// MJPG → BGR with libavcodec's mjpeg decoder and swscale.
class MjpegDecoder {
 public:
  Status Init(int threads) {
    const AVCodec* codec = avcodec_find_decoder(AV_CODEC_ID_MJPEG);
    if (codec == nullptr) return InternalError("FFmpeg was built without the MJPEG decoder");
    context_.reset(avcodec_alloc_context3(codec));
    frame_.reset(av_frame_alloc());
    if (!context_ || !frame_) return InternalError("cannot allocate the MJPEG decoder");
    context_->thread_count = threads;
    context_->thread_type = FF_THREAD_SLICE;  // no frame delay: one packet in, one frame out
    const int result = avcodec_open2(context_.get(), codec, nullptr);
    if (result < 0) return InternalError("cannot open the MJPEG decoder: " + AvError(result));
    return Status::Ok();
  }

  // Empty string on success, else the reason.
  std::string Decode(const AVPacket* packet, int width, int height, cv::Mat* bgr) {
    int result = avcodec_send_packet(context_.get(), packet);
    if (result < 0) return "JPEG does not decode: " + AvError(result);
    result = avcodec_receive_frame(context_.get(), frame_.get());
    if (result < 0) {
      avcodec_flush_buffers(context_.get());
      return "JPEG does not decode: " + AvError(result);
    }
    const AVFrame* frame = frame_.get();
    if (frame->width != width || frame->height != height) {
      const std::string reason = "JPEG is " + std::to_string(frame->width) + "x" +
                                 std::to_string(frame->height) + ", the track " + std::to_string(width) +
                                 "x" + std::to_string(height);
      av_frame_unref(frame_.get());
      return reason;
    }
    const auto source_format = static_cast<AVPixelFormat>(frame->format);
    SwsContext* previous = sws_.release();
    SwsContext* sws = sws_getCachedContext(previous,
                                           width,
                                           height,
                                           source_format,
                                           width,
                                           height,
                                           AV_PIX_FMT_BGR24,
                                           SWS_BILINEAR,
                                           nullptr,
                                           nullptr,
                                           nullptr);
    sws_.reset(sws);
    if (sws == nullptr) {
      av_frame_unref(frame_.get());
      return std::string("no swscale conversion from ") + av_get_pix_fmt_name(source_format) + " to BGR";
    }
    const bool full_range = frame->color_range == AVCOL_RANGE_JPEG || IsFullRangeFormat(frame->format);
    int* inv_table = nullptr;
    int* table = nullptr;
    int src_range = 0, dst_range = 0, brightness = 0, contrast = 0, saturation = 0;
    if (sws_getColorspaceDetails(
            sws, &inv_table, &src_range, &table, &dst_range, &brightness, &contrast, &saturation) >= 0 &&
        src_range != static_cast<int>(full_range)) {
      sws_setColorspaceDetails(
          sws, inv_table, full_range ? 1 : 0, table, dst_range, brightness, contrast, saturation);
    }
    bgr->create(height, width, CV_8UC3);
    std::uint8_t* destination[4] = {bgr->data, nullptr, nullptr, nullptr};
    const int destination_stride[4] = {static_cast<int>(bgr->step[0]), 0, 0, 0};
    sws_scale(sws, frame->data, frame->linesize, 0, height, destination, destination_stride);
    av_frame_unref(frame_.get());
    return "";
  }

 private:
  std::unique_ptr<AVCodecContext, CodecContextDeleter> context_;
  std::unique_ptr<AVFrame, FrameDeleter> frame_;
  std::unique_ptr<SwsContext, SwsDeleter> sws_;
};

std::uint16_t LoadBigEndian16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((static_cast<unsigned>(p[0]) << 8) | static_cast<unsigned>(p[1]));
}

template <typename T>
T LoadLittleEndian(const std::uint8_t* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) {
    auto* bytes = reinterpret_cast<std::uint8_t*>(&value);
    std::reverse(bytes, bytes + sizeof(T));
  }
  return value;
}

}  // namespace

// --- Public small functions ---------------------------------------------------------------------------

std::string_view ColorFormatName(ColorFormat format) {
  switch (format) {
    case ColorFormat::kMjpg:
      return "MJPG";
    case ColorFormat::kNv12:
      return "NV12";
    case ColorFormat::kYuy2:
      return "YUY2";
    case ColorFormat::kBgra:
      return "BGRA";
  }
  return "UNKNOWN";
}

std::optional<ColorFormat> ColorFormatFromName(std::string_view name) {
  const std::string upper = Upper(name);
  for (const ColorFormat format :
       {ColorFormat::kMjpg, ColorFormat::kNv12, ColorFormat::kYuy2, ColorFormat::kBgra}) {
    if (upper == ColorFormatName(format)) return format;
  }
  return std::nullopt;
}

std::string_view K4aTrackName(K4aTrack track) {
  switch (track) {
    case K4aTrack::kColor:
      return "COLOR";
    case K4aTrack::kDepth:
      return "DEPTH";
    case K4aTrack::kIr:
      return "IR";
    case K4aTrack::kImu:
      return "IMU";
  }
  return "UNKNOWN";
}

const RecordingTrackInfo& RecordingInfo::track(K4aTrack t) const {
  switch (t) {
    case K4aTrack::kColor:
      return color_track;
    case K4aTrack::kDepth:
      return depth_track;
    case K4aTrack::kIr:
      return ir_track;
    case K4aTrack::kImu:
      return imu_track;
  }
  return color_track;
}

DeviceInfo ToDeviceInfo(const RecordingInfo& info) {
  DeviceInfo device;
  device.serial = info.serial;
  device.role = info.role;
  device.subordinate_delay_off_master_us =
      std::chrono::duration_cast<microseconds>(info.subordinate_delay_off_master).count();
  device.depth_delay_off_color_us =
      std::chrono::duration_cast<microseconds>(info.depth_delay_off_color).count();
  device.depth_mode = info.depth_mode;
  device.color_resolution = info.color_resolution;
  device.fps = info.fps > 0.0 ? info.fps : 30.0;
  device.calibration = info.calibration;
  device.source = info.path;
  if (info.fps <= 0.0) device.notes.push_back("frame rate not in recording: assumed 30 fps");
  if (!info.calibration_error.empty()) {
    device.notes.push_back("warning: " + info.calibration_error + ": no factory calibration from " +
                           info.path);
  }
  return device;
}

void MkvReaderOptions::Check() const {
  THROW_CHECK_GE(decoder_threads, 1, "decoder_threads");
  THROW_CHECK_LE(decoder_threads, 64, "decoder_threads");
}

StatusOr<cv::Mat> DecodeRawColor(
    ColorFormat format, const std::uint8_t* data, std::size_t size, int width, int height) {
  if (width <= 0 || height <= 0 || width > kMaxImageSide || height > kMaxImageSide) {
    return InvalidArgumentError("invalid colour image size " + std::to_string(width) + "x" +
                                std::to_string(height));
  }
  const auto w = static_cast<std::size_t>(width);
  const auto h = static_cast<std::size_t>(height);
  std::size_t expected = 0;
  switch (format) {
    case ColorFormat::kMjpg:
      return InvalidArgumentError("DecodeRawColor: MJPG needs the JPEG decoder");
    case ColorFormat::kNv12:
      expected = w * h * 3 / 2;
      break;
    case ColorFormat::kYuy2:
      expected = w * h * 2;
      break;
    case ColorFormat::kBgra:
      expected = w * h * 4;
      break;
  }
  if ((format == ColorFormat::kNv12 || format == ColorFormat::kYuy2) && (width % 2 != 0 || height % 2 != 0)) {
    return InvalidArgumentError(std::string(ColorFormatName(format)) + " needs an even image size, got " +
                                std::to_string(width) + "x" + std::to_string(height));
  }
  if (data == nullptr || size != expected) {
    return DataLossError(std::string(ColorFormatName(format)) + " block has " + std::to_string(size) +
                         " bytes, expected " + std::to_string(expected) + " for " + std::to_string(width) +
                         "x" + std::to_string(height));
  }
  cv::Mat bgr;
  auto* bytes = const_cast<std::uint8_t*>(data);  // cv::Mat header only; cvtColor reads it
  switch (format) {
    case ColorFormat::kNv12:
      cv::cvtColor(cv::Mat(height * 3 / 2, width, CV_8UC1, bytes), bgr, cv::COLOR_YUV2BGR_NV12);
      break;
    case ColorFormat::kYuy2:
      cv::cvtColor(cv::Mat(height, width, CV_8UC2, bytes), bgr, cv::COLOR_YUV2BGR_YUY2);
      break;
    case ColorFormat::kBgra:
      cv::cvtColor(cv::Mat(height, width, CV_8UC4, bytes), bgr, cv::COLOR_BGRA2BGR);
      break;
    case ColorFormat::kMjpg:
      break;
  }
  return bgr;
}

StatusOr<cv::Mat> DecodeB16g(const std::uint8_t* data, std::size_t size, int width, int height) {
  if (width <= 0 || height <= 0 || width > kMaxImageSide || height > kMaxImageSide) {
    return InvalidArgumentError("invalid b16g image size " + std::to_string(width) + "x" +
                                std::to_string(height));
  }
  const std::size_t expected = static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 2;
  if (data == nullptr || size != expected) {
    return DataLossError("b16g block has " + std::to_string(size) + " bytes, expected " +
                         std::to_string(expected) + " for " + std::to_string(width) + "x" +
                         std::to_string(height));
  }
  cv::Mat image(height, width, CV_16UC1);
  for (int row = 0; row < height; ++row) {
    auto* out = image.ptr<std::uint16_t>(row);
    const std::uint8_t* in = data + static_cast<std::size_t>(row) * static_cast<std::size_t>(width) * 2;
    for (int col = 0; col < width; ++col) out[col] = LoadBigEndian16(in + 2 * col);
  }
  return image;
}

StatusOr<std::vector<ImuSample>> ParseImuBlock(const std::uint8_t* data, std::size_t size) {
  if (data == nullptr || size == 0 || size % kImuSampleBytes != 0) {
    return DataLossError("IMU block has " + std::to_string(size) + " bytes, expected a multiple of " +
                         std::to_string(kImuSampleBytes));
  }
  std::vector<ImuSample> samples(size / kImuSampleBytes);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const std::uint8_t* p = data + i * kImuSampleBytes;
    ImuSample& s = samples[i];
    const auto acc_ns = LoadLittleEndian<std::uint64_t>(p);
    const auto gyro_ns = LoadLittleEndian<std::uint64_t>(p + 20);
    // Device ns → µs; values beyond int64 µs cannot come from a device clock (clamped, not UB).
    constexpr std::uint64_t kMaxNs = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
    s.acc_device_timestamp = microseconds(static_cast<std::int64_t>(std::min(acc_ns, kMaxNs) / 1000));
    s.gyro_device_timestamp = microseconds(static_cast<std::int64_t>(std::min(gyro_ns, kMaxNs) / 1000));
    for (int k = 0; k < 3; ++k) {
      s.acc_mps2[k] = LoadLittleEndian<float>(p + 8 + 4 * k);
      s.gyro_radps[k] = LoadLittleEndian<float>(p + 28 + 4 * k);
    }
  }
  return samples;
}

namespace internal {

K4aTrackSelection SelectK4aTracks(const std::vector<TrackCandidate>& candidates) {
  K4aTrackSelection selection;
  auto find = [&](const std::string& tag,
                  std::initializer_list<const char*> names,
                  TrackCandidate::Kind kind,
                  bool* by_tag) -> std::optional<int> {
    for (std::size_t i = 0; i < candidates.size(); ++i) {
      if (candidates[i].kind == kind && candidates[i].tags.count(tag) != 0) {
        *by_tag = true;
        return static_cast<int>(i);
      }
    }
    for (const char* name : names) {
      for (std::size_t i = 0; i < candidates.size(); ++i) {
        if (candidates[i].kind == kind && candidates[i].name == name) return static_cast<int>(i);
      }
    }
    return std::nullopt;
  };
  using Kind = TrackCandidate::Kind;
  selection.color = find("K4A_COLOR_TRACK", {"COLOR"}, Kind::kVideo, &selection.color_by_tag);
  selection.depth = find("K4A_DEPTH_TRACK", {"DEPTH"}, Kind::kVideo, &selection.depth_by_tag);
  selection.ir = find("K4A_IR_TRACK", {"IR", "DEPTH_IR"}, Kind::kVideo, &selection.ir_by_tag);
  selection.imu = find("K4A_IMU_TRACK", {"IMU"}, Kind::kSubtitle, &selection.imu_by_tag);
  // One stream cannot be two tracks (a file tagging one stream twice): keep the first role.
  if (selection.depth && selection.depth == selection.color) selection.depth.reset();
  if (selection.ir && (selection.ir == selection.color || selection.ir == selection.depth))
    selection.ir.reset();
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    const int index = static_cast<int>(i);
    if (candidates[i].kind != Kind::kVideo && candidates[i].kind != Kind::kSubtitle) continue;
    if (index == selection.color || index == selection.depth || index == selection.ir ||
        index == selection.imu) {
      continue;
    }
    selection.custom.push_back(index);
  }
  return selection;
}

Status CheckEbmlLayout(std::string_view head,
                       std::int64_t file_size,
                       bool allow_truncated,
                       std::int64_t* truncated_at) {
  if (truncated_at != nullptr) *truncated_at = -1;
  if (file_size == 0 || head.empty()) return InvalidArgumentError("not a Matroska file: the file is empty");
  auto byte = [&](std::size_t i) { return static_cast<std::uint8_t>(head[i]); };
  const bool magic =
      head.size() >= 4 && byte(0) == 0x1A && byte(1) == 0x45 && byte(2) == 0xDF && byte(3) == 0xA3;
  if (!magic) {
    return InvalidArgumentError("not a Matroska file: no EBML header at byte 0 (expected 1A 45 DF A3)");
  }
  // Reads an EBML variable-length size at `pos`; nullopt when it does not fit in `head`.
  auto read_vint = [&](std::size_t pos, std::size_t* length, bool* unknown) -> std::optional<std::uint64_t> {
    if (pos >= head.size()) return std::nullopt;
    const std::uint8_t first = byte(pos);
    std::size_t n = 1;
    while (n <= 8 && (first & (0x80u >> (n - 1))) == 0) ++n;
    if (n > 8 || pos + n > head.size()) return std::nullopt;
    std::uint64_t value = first & ((0x80u >> (n - 1)) - 1);
    bool all_ones = value == ((0x80u >> (n - 1)) - 1);
    for (std::size_t i = 1; i < n; ++i) {
      value = (value << 8) | byte(pos + i);
      all_ones = all_ones && byte(pos + i) == 0xFF;
    }
    *length = n;
    *unknown = all_ones;
    return value;
  };
  std::size_t length = 0;
  bool unknown = false;
  const std::optional<std::uint64_t> header_size = read_vint(4, &length, &unknown);
  if (!header_size) {
    return file_size < 12 ? OutOfRangeError("truncated: the file ends inside the EBML header at byte " +
                                            std::to_string(file_size))
                          : InvalidArgumentError("not a Matroska file: invalid EBML header size at byte 4");
  }
  if (unknown) return Status::Ok();
  const std::uint64_t segment_pos = 4 + length + *header_size;
  if (segment_pos >= static_cast<std::uint64_t>(file_size)) {
    return OutOfRangeError("truncated: the file has " + std::to_string(file_size) +
                           " bytes and ends inside or right after the EBML header (" +
                           std::to_string(segment_pos) + " bytes)");
  }
  if (segment_pos + 12 > head.size()) return Status::Ok();  // header too long to check here; FFmpeg does
  const bool segment = byte(segment_pos) == 0x18 && byte(segment_pos + 1) == 0x53 &&
                       byte(segment_pos + 2) == 0x80 && byte(segment_pos + 3) == 0x67;
  if (!segment) {
    return InvalidArgumentError("not a Matroska file: no Segment element at byte " +
                                std::to_string(segment_pos));
  }
  const std::optional<std::uint64_t> segment_size = read_vint(segment_pos + 4, &length, &unknown);
  if (!segment_size) {
    return InvalidArgumentError("invalid Segment size at byte " + std::to_string(segment_pos + 4));
  }
  if (unknown) return Status::Ok();  // live / interrupted recording: size not known
  const std::uint64_t data_start = segment_pos + 4 + length;
  const std::uint64_t end = data_start + *segment_size;
  if (*segment_size > (std::uint64_t{1} << 62) || end > static_cast<std::uint64_t>(file_size)) {
    if (allow_truncated) {
      if (truncated_at != nullptr) *truncated_at = file_size;
      return Status::Ok();
    }
    return OutOfRangeError("truncated: the Matroska Segment declares " + std::to_string(end) +
                           " bytes but the file has " + std::to_string(file_size) +
                           " (data missing from byte " + std::to_string(file_size) + ")");
  }
  return Status::Ok();
}

}  // namespace internal

// --- MkvReader -----------------------------------------------------------------------------------------

class MkvReader::Impl {
 public:
  SourceSpec spec;
  MkvReaderOptions options;
  RecordingInfo info;
  std::vector<std::string> warnings;
  std::deque<std::string> log;
  std::int64_t truncated_at = -1;

  // Capture side.
  struct PendingBlock {
    PacketPtr packet;
    std::int64_t device_timestamp_us = 0;
    std::int64_t sync_timestamp_us = 0;  // on the colour clock: depth / IR minus the depth delay
    std::int64_t frame_index = 0;
  };
  static constexpr int kNumVideo = 3;  // 0 colour, 1 depth, 2 IR
  std::unique_ptr<Demuxer> capture_demuxer;
  std::array<int, kNumVideo> stream_of{-1, -1, -1};  // enabled video tracks' stream index
  std::array<std::deque<PendingBlock>, kNumVideo> pending;
  std::array<std::int64_t, kNumVideo> blocks_read{0, 0, 0};
  bool capture_eof = false;
  std::int64_t last_sync_read_us = std::numeric_limits<std::int64_t>::min();
  std::int64_t max_block_time_us = std::numeric_limits<std::int64_t>::min();
  std::int64_t last_good_end_byte = 0;
  std::int64_t capture_count = 0;
  std::optional<MjpegDecoder> mjpeg;

  // IMU side.
  std::unique_ptr<Demuxer> imu_demuxer;
  std::deque<ImuSample> imu_pending;
  bool imu_eof = false;
  std::int64_t imu_blocks = 0;

  std::string TrackLabel(int v) const { return v == 0 ? "COLOR" : v == 1 ? "DEPTH" : "IR"; }

  Status OpenCaptureDemuxer() {
    pending = {};
    blocks_read = {0, 0, 0};
    capture_eof = false;
    last_sync_read_us = std::numeric_limits<std::int64_t>::min();
    max_block_time_us = std::numeric_limits<std::int64_t>::min();
    last_good_end_byte = 0;
    capture_count = 0;
    capture_demuxer.reset();
    KINMOCAP_ASSIGN_OR_RETURN(capture_demuxer, Demuxer::Open(spec, &log, truncated_at >= 0));
    ConfigureCaptureStreams();
    return Status::Ok();
  }

  // Keeps the enabled colour / depth / IR streams in the capture demuxer.
  void ConfigureCaptureStreams() {
    const std::array<const RecordingTrackInfo*, kNumVideo> tracks{
        &info.color_track, &info.depth_track, &info.ir_track};
    const std::array<bool, kNumVideo> enabled{options.read_color, options.read_depth, options.read_ir};
    std::vector<int> keep;
    for (int v = 0; v < kNumVideo; ++v) {
      stream_of[v] = tracks[v]->present && enabled[v] ? tracks[v]->stream_index : -1;
      if (stream_of[v] >= 0) keep.push_back(stream_of[v]);
    }
    capture_demuxer->KeepOnly(keep);
  }

  std::int64_t SyncWindowUs() const {
    return info.frame_period.count() > 0 ? info.frame_period.count() : 33333;
  }

  bool AllEnabledPending() const {
    for (int v = 0; v < kNumVideo; ++v) {
      if (stream_of[v] >= 0 && pending[v].empty()) return false;
    }
    return true;
  }

  std::optional<std::int64_t> EarliestPending() const {
    std::optional<std::int64_t> earliest;
    for (int v = 0; v < kNumVideo; ++v) {
      if (!pending[v].empty() && (!earliest || pending[v].front().sync_timestamp_us < *earliest)) {
        earliest = pending[v].front().sync_timestamp_us;
      }
    }
    return earliest;
  }

  std::size_t PendingCount() const {
    std::size_t n = 0;
    for (const auto& queue : pending) n += queue.size();
    return n;
  }

  // Reads until every enabled track has a pending block, or no later block can still join the
  // earliest pending capture, or the end of the file.
  Status FillPending() {
    while (!capture_eof) {
      if (AllEnabledPending() && PendingCount() > 0) return Status::Ok();
      const std::optional<std::int64_t> earliest = EarliestPending();
      if (earliest && last_sync_read_us > *earliest + SyncWindowUs()) return Status::Ok();
      if (PendingCount() >= kMaxPendingBlocks) return Status::Ok();
      PacketPtr packet(av_packet_alloc());
      if (!packet) return InternalError(spec.name + ": out of memory");
      KINMOCAP_ASSIGN_OR_RETURN(const int got, capture_demuxer->Read(packet.get(), spec.name, log));
      if (got == 0) {
        capture_eof = true;
        break;
      }
      int v = 0;
      while (v < kNumVideo && stream_of[v] != packet->stream_index) ++v;
      if (v == kNumVideo) continue;  // discarded stream
      const AVStream* stream = capture_demuxer->format()->streams[packet->stream_index];
      const std::int64_t index = blocks_read[v]++;
      if (packet->pts == AV_NOPTS_VALUE) {
        return DataLossError(spec.name + ": " + TrackLabel(v) + " frame " + std::to_string(index) +
                             " at byte " + std::to_string(packet->pos) + " has no timestamp");
      }
      const std::int64_t block_time_us = ToMicroseconds(packet->pts, stream->time_base);
      if (std::abs(block_time_us) > kMaxBlockTimeUs) {
        return DataLossError(spec.name + ": " + TrackLabel(v) + " frame " + std::to_string(index) +
                             " at byte " + std::to_string(packet->pos) +
                             " has an implausible block time of " + std::to_string(block_time_us) + " us");
      }
      PendingBlock block;
      block.device_timestamp_us = info.DeviceTimestamp(microseconds(block_time_us)).count();
      const std::int64_t delay_us =
          v == 0 ? 0 : std::chrono::duration_cast<microseconds>(info.depth_delay_off_color).count();
      block.sync_timestamp_us = block.device_timestamp_us - delay_us;
      block.frame_index = index;
      max_block_time_us = std::max(max_block_time_us, block_time_us);
      last_sync_read_us = std::max(last_sync_read_us, block.sync_timestamp_us);
      if (packet->pos >= 0) last_good_end_byte = std::max(last_good_end_byte, packet->pos + packet->size);
      block.packet = std::move(packet);
      // Keep each queue sorted (blocks normally arrive in order).
      auto& queue = pending[v];
      auto it = queue.end();
      while (it != queue.begin() && std::prev(it)->sync_timestamp_us > block.sync_timestamp_us) --it;
      queue.insert(it, std::move(block));
    }
    return Status::Ok();
  }

  // At the end of the data: damaged clusters that FFmpeg skipped show as data ending long before
  // the header's duration.
  Status CheckEndOfData() {
    if (truncated_at >= 0) return Status::Ok();  // already reported as truncated
    bool any_video = false;
    for (const int s : stream_of) any_video = any_video || s >= 0;
    if (!any_video || info.duration.count() <= 0 || info.frame_period.count() <= 0) return Status::Ok();
    return EndOfDataStatus(spec.name,
                           info,
                           max_block_time_us,
                           blocks_read[0] + blocks_read[1] + blocks_read[2],
                           last_good_end_byte,
                           log);
  }

  // Decodes one block into `image`; a message on failure.
  std::string DecodeBlock(int v, const PendingBlock& block, RecordingImage* image) {
    image->device_timestamp = microseconds(block.device_timestamp_us);
    image->block_offset_bytes = block.packet->pos;
    image->frame_index = block.frame_index;
    const AVPacket* packet = block.packet.get();
    const RecordingTrackInfo& track = v == 0 ? info.color_track : v == 1 ? info.depth_track : info.ir_track;
    if (v == 0) {
      if (info.color_format == ColorFormat::kMjpg) {
        if (!mjpeg) {
          mjpeg.emplace();
          const Status init = mjpeg->Init(options.decoder_threads);
          if (!init.ok()) {
            mjpeg.reset();
            return init.message();
          }
        }
        return mjpeg->Decode(packet, track.width, track.height, &image->image);
      }
      StatusOr<cv::Mat> bgr = DecodeRawColor(*info.color_format,
                                             packet->data,
                                             static_cast<std::size_t>(packet->size),
                                             track.width,
                                             track.height);
      if (!bgr.ok()) return bgr.status().message();
      image->image = std::move(bgr).value();
      return "";
    }
    StatusOr<cv::Mat> gray =
        DecodeB16g(packet->data, static_cast<std::size_t>(packet->size), track.width, track.height);
    if (!gray.ok()) return gray.status().message();
    image->image = std::move(gray).value();
    return "";
  }

  StatusOr<std::optional<Capture>> NextCapture() {
    KINMOCAP_RETURN_IF_ERROR(FillPending());
    const std::optional<std::int64_t> earliest = EarliestPending();
    if (!earliest) {
      KINMOCAP_RETURN_IF_ERROR(CheckEndOfData());
      return std::optional<Capture>();
    }
    const std::int64_t half_window = SyncWindowUs() / 2;
    Capture capture;
    capture.index = capture_count++;
    std::optional<std::int64_t> depth_or_ir_sync;
    for (int v = 0; v < kNumVideo; ++v) {
      if (pending[v].empty()) continue;
      const std::int64_t difference = pending[v].front().sync_timestamp_us - *earliest;
      if (difference != 0 && difference >= half_window) continue;
      PendingBlock block = std::move(pending[v].front());
      pending[v].pop_front();
      RecordingImage image;
      const std::string failure = DecodeBlock(v, block, &image);
      if (!failure.empty()) {
        const std::string message = spec.name + ": " + TrackLabel(v) + " frame " +
                                    std::to_string(block.frame_index) + " (device " +
                                    Micros(microseconds(block.device_timestamp_us)) + ", block at byte " +
                                    std::to_string(block.packet->pos) + "): " + failure + LogSuffix(log);
        if (!options.skip_corrupt_frames) return DataLossError(message);
        warnings.push_back("skipped " + message);
        continue;
      }
      if (v != 0 && !depth_or_ir_sync) depth_or_ir_sync = block.sync_timestamp_us;
      std::optional<RecordingImage>& slot = v == 0 ? capture.color : v == 1 ? capture.depth : capture.ir;
      slot = std::move(image);
    }
    capture.timestamp =
        capture.color ? capture.color->device_timestamp : microseconds(depth_or_ir_sync.value_or(*earliest));
    return std::optional<Capture>(std::move(capture));
  }

  StatusOr<std::optional<ImuSample>> NextImuSample() {
    if (!info.imu_track.present) return std::optional<ImuSample>();
    if (!imu_demuxer && !imu_eof) {
      KINMOCAP_ASSIGN_OR_RETURN(imu_demuxer, Demuxer::Open(spec, &log, truncated_at >= 0));
      imu_demuxer->KeepOnly({info.imu_track.stream_index});
    }
    while (imu_pending.empty() && !imu_eof) {
      PacketPtr packet(av_packet_alloc());
      if (!packet) return InternalError(spec.name + ": out of memory");
      KINMOCAP_ASSIGN_OR_RETURN(const int got, imu_demuxer->Read(packet.get(), spec.name, log));
      if (got == 0) {
        imu_eof = true;
        break;
      }
      if (packet->stream_index != info.imu_track.stream_index) continue;
      const std::int64_t block = imu_blocks++;
      StatusOr<std::vector<ImuSample>> samples =
          ParseImuBlock(packet->data, static_cast<std::size_t>(packet->size));
      if (!samples.ok()) {
        const std::string message = spec.name + ": IMU block " + std::to_string(block) + " at byte " +
                                    std::to_string(packet->pos) + ": " + samples.status().message();
        if (!options.skip_corrupt_frames) return DataLossError(message);
        warnings.push_back("skipped " + message);
        continue;
      }
      for (ImuSample& sample : *samples) imu_pending.push_back(sample);
    }
    if (imu_pending.empty()) return std::optional<ImuSample>();
    ImuSample sample = imu_pending.front();
    imu_pending.pop_front();
    return std::optional<ImuSample>(sample);
  }
};

MkvReader::MkvReader(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MkvReader::~MkvReader() = default;

const RecordingInfo& MkvReader::info() const { return impl_->info; }
const MkvReaderOptions& MkvReader::options() const { return impl_->options; }
const std::vector<std::string>& MkvReader::warnings() const { return impl_->warnings; }

namespace {

StatusOr<std::unique_ptr<MkvReader::Impl>> OpenImpl(SourceSpec spec,
                                                    const MkvReaderOptions& options,
                                                    std::unique_ptr<Demuxer>* header_demuxer) {
  options.Check();
  auto impl = std::make_unique<MkvReader::Impl>();
  impl->spec = std::move(spec);
  impl->options = options;
  ScopedLogCapture capture(&impl->log);
  KINMOCAP_ASSIGN_OR_RETURN(*header_demuxer,
                            OpenChecked(impl->spec, options, &impl->log, &impl->truncated_at));
  KINMOCAP_ASSIGN_OR_RETURN(ParsedHeader parsed, ParseHeader(impl->spec, **header_demuxer, options));
  impl->info = std::move(parsed.info);
  if (impl->truncated_at >= 0) {
    impl->info.warnings.push_back("file is truncated at byte " + std::to_string(impl->truncated_at) +
                                  " (shorter than its Matroska Segment): reading stops there");
  }
  return impl;
}

StatusOr<std::unique_ptr<MkvReader::Impl>> OpenReaderImpl(SourceSpec spec, const MkvReaderOptions& options) {
  std::unique_ptr<Demuxer> demuxer;
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader::Impl> impl,
                            OpenImpl(std::move(spec), options, &demuxer));
  // The header demuxer becomes the capture demuxer (avoids parsing the header twice).
  ScopedLogCapture capture(&impl->log);
  impl->capture_demuxer = std::move(demuxer);
  impl->ConfigureCaptureStreams();
  return impl;
}

}  // namespace

StatusOr<std::unique_ptr<MkvReader>> MkvReader::Open(const std::filesystem::path& path,
                                                     const MkvReaderOptions& options) {
  SourceSpec spec;
  spec.name = path.string();
  spec.path = path;
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<Impl> impl, OpenReaderImpl(std::move(spec), options));
  return std::unique_ptr<MkvReader>(new MkvReader(std::move(impl)));
}

StatusOr<std::unique_ptr<MkvReader>> MkvReader::OpenMemory(std::string name,
                                                           std::shared_ptr<const std::string> bytes,
                                                           const MkvReaderOptions& options) {
  THROW_CHECK(bytes != nullptr, "OpenMemory needs bytes");
  SourceSpec spec;
  spec.name = std::move(name);
  spec.bytes = std::move(bytes);
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<Impl> impl, OpenReaderImpl(std::move(spec), options));
  return std::unique_ptr<MkvReader>(new MkvReader(std::move(impl)));
}

StatusOr<std::optional<Capture>> MkvReader::NextCapture() {
  ScopedLogCapture capture(&impl_->log);
  return impl_->NextCapture();
}

StatusOr<std::optional<ImuSample>> MkvReader::NextImuSample() {
  ScopedLogCapture capture(&impl_->log);
  return impl_->NextImuSample();
}

Status MkvReader::Rewind() {
  ScopedLogCapture capture(&impl_->log);
  impl_->imu_demuxer.reset();
  impl_->imu_pending.clear();
  impl_->imu_eof = false;
  impl_->imu_blocks = 0;
  return impl_->OpenCaptureDemuxer();
}

// --- RecordingSet --------------------------------------------------------------------------------------

StatusOr<std::vector<int>> CheckRecordingSetRoles(const std::vector<RecordingInfo>& infos) {
  if (infos.empty()) return InvalidArgumentError("recording set is empty: give at least one .mkv file");
  if (infos.size() == 1) return std::vector<int>{0};
  std::vector<int> masters, subordinates, others;
  std::string listing;
  for (std::size_t i = 0; i < infos.size(); ++i) {
    if (i > 0) listing += ", ";
    listing += infos[i].path + " (" + std::string(DeviceRoleName(infos[i].role)) + ")";
    if (infos[i].role == DeviceRole::kMaster)
      masters.push_back(static_cast<int>(i));
    else if (infos[i].role == DeviceRole::kSubordinate)
      subordinates.push_back(static_cast<int>(i));
    else
      others.push_back(static_cast<int>(i));
  }
  if (masters.size() != 1) {
    return InvalidArgumentError("recording set needs exactly one MASTER file, found " +
                                std::to_string(masters.size()) + ": " + listing);
  }
  if (!others.empty()) {
    return InvalidArgumentError("recording set: every file except the master must be SUBORDINATE: " +
                                listing);
  }
  std::vector<int> order{masters.front()};
  order.insert(order.end(), subordinates.begin(), subordinates.end());
  return order;
}

StatusOr<std::unique_ptr<RecordingSet>> RecordingSet::Open(const std::vector<std::filesystem::path>& paths,
                                                           const MkvReaderOptions& options) {
  std::vector<std::unique_ptr<MkvReader>> readers;
  for (const std::filesystem::path& path : paths) {
    KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open(path, options));
    readers.push_back(std::move(reader));
  }
  return FromReaders(std::move(readers));
}

StatusOr<std::unique_ptr<RecordingSet>> RecordingSet::FromReaders(
    std::vector<std::unique_ptr<MkvReader>> readers) {
  std::vector<RecordingInfo> infos;
  for (const auto& reader : readers) {
    THROW_CHECK(reader != nullptr, "RecordingSet::FromReaders: null reader");
    infos.push_back(reader->info());
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<int> order, CheckRecordingSetRoles(infos));
  auto set = std::unique_ptr<RecordingSet>(new RecordingSet());
  for (const int i : order) set->readers_.push_back(std::move(readers[i]));
  set->pending_.resize(set->readers_.size());
  set->exhausted_.assign(set->readers_.size(), false);
  const RecordingInfo& master = set->readers_.front()->info();
  for (std::size_t d = 1; d < set->readers_.size(); ++d) {
    const RecordingInfo& sub = set->readers_[d]->info();
    const std::string who = sub.path + " vs master " + master.path;
    if (std::abs(sub.fps - master.fps) > 1e-6) {
      set->warnings_.push_back("frame rate differs: " + std::to_string(sub.fps) + " fps (" + who + ", " +
                               std::to_string(master.fps) + " fps)");
    }
    if (sub.depth_mode != master.depth_mode) {
      set->warnings_.push_back("depth mode differs: " + std::string(DepthModeName(sub.depth_mode)) + " (" +
                               who + ")");
    }
    if (sub.color_resolution != master.color_resolution) {
      set->warnings_.push_back("colour resolution differs: " +
                               std::string(ColorResolutionName(sub.color_resolution)) + " (" + who + ")");
    }
    if (sub.color_firmware_version != master.color_firmware_version ||
        sub.depth_firmware_version != master.depth_firmware_version) {
      set->warnings_.push_back("firmware differs: colour " + sub.color_firmware_version + ", depth " +
                               sub.depth_firmware_version + " (" + who + ")");
    }
    if (!sub.serial.empty() && sub.serial == master.serial) {
      set->warnings_.push_back("same serial " + sub.serial + " in " + who);
    }
  }
  return set;
}

std::vector<DeviceInfo> RecordingSet::device_infos() const {
  std::vector<DeviceInfo> out;
  for (const auto& reader : readers_) out.push_back(ToDeviceInfo(reader->info()));
  return out;
}

StatusOr<std::optional<SetCapture>> RecordingSet::NextCapture() {
  std::optional<int> best;
  for (std::size_t d = 0; d < readers_.size(); ++d) {
    if (!pending_[d] && !exhausted_[d]) {
      KINMOCAP_ASSIGN_OR_RETURN(pending_[d], readers_[d]->NextCapture());
      if (!pending_[d]) exhausted_[d] = true;
    }
    if (pending_[d] && (!best || pending_[d]->timestamp < pending_[*best]->timestamp))
      best = static_cast<int>(d);
  }
  if (!best) return std::optional<SetCapture>();
  SetCapture out;
  out.device_index = *best;
  out.capture = std::move(*pending_[*best]);
  pending_[*best].reset();
  return std::optional<SetCapture>(std::move(out));
}

// --- Summary ---------------------------------------------------------------------------------------------

namespace {

StatusOr<RecordingSummary> Summarize(SourceSpec spec, const MkvReaderOptions& options) {
  std::unique_ptr<Demuxer> demuxer;
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader::Impl> impl,
                            OpenImpl(std::move(spec), options, &demuxer));
  ScopedLogCapture capture(&impl->log);
  RecordingSummary summary;
  summary.info = impl->info;
  const RecordingInfo& info = summary.info;
  const std::array<std::pair<const RecordingTrackInfo*, TrackSummary*>, 4> tracks{
      std::pair{&info.color_track, &summary.color},
      std::pair{&info.depth_track, &summary.depth},
      std::pair{&info.ir_track, &summary.ir},
      std::pair{&info.imu_track, &summary.imu}};
  std::vector<int> keep;
  for (const auto& [track, out] : tracks) {
    out->present = track->present;
    out->codec = track->codec;
    out->width = track->width;
    out->height = track->height;
    if (track->present) keep.push_back(track->stream_index);
  }
  demuxer->KeepOnly(keep);
  std::int64_t max_block_time_us = std::numeric_limits<std::int64_t>::min();
  std::int64_t last_end = 0;
  std::int64_t video_blocks = 0;
  PacketPtr packet(av_packet_alloc());
  if (!packet) return InternalError(impl->spec.name + ": out of memory");
  while (true) {
    KINMOCAP_ASSIGN_OR_RETURN(const int got, demuxer->Read(packet.get(), impl->spec.name, impl->log));
    if (got == 0) break;
    for (const auto& [track, out] : tracks) {
      if (!track->present || track->stream_index != packet->stream_index) continue;
      if (packet->pts == AV_NOPTS_VALUE) {
        return DataLossError(impl->spec.name + ": " + track->name + " block " + std::to_string(out->count) +
                             " at byte " + std::to_string(packet->pos) + " has no timestamp");
      }
      const AVStream* stream = demuxer->format()->streams[packet->stream_index];
      const std::int64_t block_time_us = ToMicroseconds(packet->pts, stream->time_base);
      if (std::abs(block_time_us) > kMaxBlockTimeUs) {
        return DataLossError(impl->spec.name + ": " + track->name + " block " + std::to_string(out->count) +
                             " at byte " + std::to_string(packet->pos) +
                             " has an implausible block time of " + std::to_string(block_time_us) + " us");
      }
      if (track == &info.imu_track) {
        StatusOr<std::vector<ImuSample>> samples =
            ParseImuBlock(packet->data, static_cast<std::size_t>(packet->size));
        if (!samples.ok()) {
          return DataLossError(impl->spec.name + ": IMU block at byte " + std::to_string(packet->pos) + ": " +
                               samples.status().message());
        }
        for (const ImuSample& sample : *samples) {
          if (out->count == 0 || sample.acc_device_timestamp < out->first_timestamp) {
            out->first_timestamp = sample.acc_device_timestamp;
          }
          if (out->count == 0 || sample.acc_device_timestamp > out->last_timestamp) {
            out->last_timestamp = sample.acc_device_timestamp;
          }
          ++out->count;
        }
      } else {
        ++video_blocks;
        const microseconds t = info.DeviceTimestamp(microseconds(block_time_us));
        if (out->count == 0 || t < out->first_timestamp) out->first_timestamp = t;
        if (out->count == 0 || t > out->last_timestamp) out->last_timestamp = t;
        ++out->count;
        max_block_time_us = std::max(max_block_time_us, block_time_us);
        if (packet->pos >= 0) last_end = std::max(last_end, packet->pos + packet->size);
      }
    }
    av_packet_unref(packet.get());
  }
  const bool any_video_track = info.color_track.present || info.depth_track.present || info.ir_track.present;
  if (impl->truncated_at < 0 && any_video_track) {
    KINMOCAP_RETURN_IF_ERROR(
        EndOfDataStatus(impl->spec.name, info, max_block_time_us, video_blocks, last_end, impl->log));
  }
  if (info.calibration) {
    try {
      if (info.depth_mode != DepthMode::kOff)
        summary.depth_intrinsics = info.calibration->DepthIntrinsics(info.depth_mode);
      if (info.color_resolution != ColorResolution::kOff) {
        summary.color_intrinsics = info.calibration->ColorIntrinsics(info.color_resolution);
      }
    } catch (const std::invalid_argument& error) {
      summary.info.warnings.push_back(std::string("no intrinsics for the recorded mode: ") + error.what());
    }
  }
  summary.warnings = summary.info.warnings;
  return summary;
}

}  // namespace

StatusOr<RecordingSummary> SummarizeRecording(const std::filesystem::path& path,
                                              const MkvReaderOptions& options) {
  SourceSpec spec;
  spec.name = path.string();
  spec.path = path;
  return Summarize(std::move(spec), options);
}

StatusOr<RecordingSummary> SummarizeRecordingMemory(std::string name,
                                                    std::shared_ptr<const std::string> bytes,
                                                    const MkvReaderOptions& options) {
  THROW_CHECK(bytes != nullptr, "SummarizeRecordingMemory needs bytes");
  SourceSpec spec;
  spec.name = std::move(name);
  spec.bytes = std::move(bytes);
  return Summarize(std::move(spec), options);
}

}  // namespace kinmocap
