// `kinmocap overlay`: the fused skeleton, and the device's own body-tracking skeleton (--bodies), projected
// with the recording's factory colour intrinsics and distortion onto every colour frame of one device's
// k4arecorder recording, encoded as an MP4 (io/video_writer.h; docs/formats.md "Overlay video").
//
// Frames (stages below): each colour frame's device timestamp is put on the master clock the way the
// synchronizer puts frames there (sync/synchronizer.h): aligned_us = colour timestamp - the recording's
// K4A_SUBORDINATE_DELAY_NS - the device's clock_offset_us from the fused run's sync_report.json (0 for the
// master, or without a report). It is matched to the fused frame whose timestamp_us is nearest (ties to the
// earlier) when |difference| <= half the recording's frame period; the device's own body frames likewise on
// the device clock (body timestamp - K4A_DEPTH_DELAY_NS, as body frames carry the depth image's time).
// Colour frames without a fused frame are written bare and counted (--fused-only leaves them out); a
// recording none of whose colour frames matches is an error (the wrong take or device, or a subordinate
// whose clock offset is unknown), after the work and without an output.
#include "kinmocap/camera/calibration.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/io/overlay_renderer.h"
#include "kinmocap/io/video_writer.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/util/check.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::Fixed;
using internal::FolderOf;
namespace fs = std::filesystem;

constexpr std::int64_t kDefaultFramePeriodUs = 33'333;  // 30 fps, the SDK's assumption

std::optional<VideoCodec> VideoCodecFromName(const std::string& name) {
  if (name == "auto") return VideoCodec::kAuto;
  if (name == "h264") return VideoCodec::kH264;
  if (name == "mpeg4") return VideoCodec::kMpeg4;
  return std::nullopt;
}

// Where this device's colour camera sees the fused joints: device_color_from_master_color and how it was
// found, for the summary.
struct FusedPlacement {
  Rigid3d device_color_from_master_color;
  int device_index = 0;  // colour slot of the device's own skeleton (fused stream / rig order)
  std::string note;
};

// Stage 1: which device of the fused stream the recording is, and the transform of fused joints into its
// colour frame (identity for the master; else the rig's master_color_from_device_depth, inverted, then the
// recording's factory colour_from_depth).
StatusOr<FusedPlacement> PlaceFusedJoints(const OverlayCommandOptions& command,
                                          const RecordingInfo& info,
                                          const std::vector<std::string>& device_serials) {
  const std::string& serial = info.serial;
  const std::string recording = "'" + command.recording.string() + "'";
  if (serial.empty()) {
    return InvalidArgumentError(recording +
                                " has no K4A_DEVICE_SERIAL_NUMBER: cannot tell which device of the fused "
                                "stream it is");
  }
  if (serial == device_serials.front()) {
    if (!command.calib.empty()) {
      spdlog::info("overlay: {} is the fused stream's master; --calib is not needed", serial);
    }
    return FusedPlacement{Rigid3d(), 0, "the master: fused joints drawn as they are (master colour frame)"};
  }
  if (command.calib.empty()) {
    return InvalidArgumentError(recording + " is device " + serial + ", not the master " +
                                device_serials.front() + " of '" + command.fused.string() +
                                "': give the rig calibration (--calib) to move the fused joints into its "
                                "colour frame");
  }
  KINMOCAP_ASSIGN_OR_RETURN(const RigCalibration rig, ReadRigCalibration(command.calib));
  const std::optional<int> d = rig.FindSerial(serial);
  if (!d) {
    return InvalidArgumentError("device " + serial + " of " + recording + " is not in the rig calibration '" +
                                command.calib.string() + "'");
  }
  if (rig.devices.front().serial != device_serials.front()) {
    spdlog::warn("overlay: the master of '{}' is {}, that of '{}' is {}",
                 command.calib.string(),
                 rig.devices.front().serial,
                 command.fused.string(),
                 device_serials.front());
  }
  const Rigid3d device_color_from_master_color =
      info.calibration->color_from_depth *
      rig.MasterColorFromDeviceDepth(static_cast<std::size_t>(*d)).Inverse();
  return FusedPlacement{device_color_from_master_color,
                        *d,
                        "device " + std::to_string(*d) + " of '" + command.calib.string() +
                            "': fused joints moved from the master colour frame into its colour frame"};
}

// Stage 2 (not the master): the device's clock offset from the fused run's sync report (µs its clock reads
// ahead of the master's), 0 without one. `note` says where it came from.
StatusOr<std::int64_t> ClockOffsetUs(const OverlayCommandOptions& command,
                                     const std::string& serial,
                                     fs::path* report_used,
                                     std::string* note) {
  fs::path report = command.sync_report;
  if (report.empty()) {
    const fs::path beside = FolderOf(command.fused) / "sync_report.json";
    if (fs::is_regular_file(beside)) report = beside;
  }
  if (report.empty()) {
    *note = "0 (no sync_report.json beside the fused stream)";
    return 0;
  }
  *report_used = report;
  KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(report));
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return InvalidArgumentError(report.string() + ": not JSON: " + e.what());
  }
  if (!json.is_object() || !json.contains("devices") || !json["devices"].is_array()) {
    return InvalidArgumentError(report.string() + ": devices: expected an array (a kinmocap sync report)");
  }
  for (const nlohmann::json& device : json["devices"]) {
    if (!device.is_object() || !device.contains("serial") || !device["serial"].is_string() ||
        device["serial"].get<std::string>() != serial) {
      continue;
    }
    if (!device.contains("clock_offset_us") || !device["clock_offset_us"].is_number_integer()) {
      return InvalidArgumentError(report.string() + ": devices[" + serial +
                                  "].clock_offset_us: expected an integer");
    }
    const std::int64_t offset_us = device["clock_offset_us"].get<std::int64_t>();
    if (offset_us < -3'600'000'000LL || offset_us > 3'600'000'000LL) {
      return InvalidArgumentError(report.string() + ": devices[" + serial +
                                  "].clock_offset_us: beyond one hour: " + std::to_string(offset_us));
    }
    *note = std::to_string(offset_us) + " us (" + report.string() + ")";
    return offset_us;
  }
  spdlog::warn("overlay: {} does not list device {}; clock offset 0", report.string(), serial);
  *note = "0 (" + serial + " not in " + report.string() + ")";
  return 0;
}

// The fused frames read one at a time, matched to non-decreasing query times.
class FusedCursor {
 public:
  explicit FusedCursor(FusedStreamReader* reader) : reader_(reader) {}

  // The fused frame nearest `time_us` (ties to the earlier) when within `tolerance_us`, else null.
  StatusOr<const FusedFrame*> Nearest(std::int64_t time_us, std::int64_t tolerance_us) {
    if (!started_) {
      started_ = true;
      KINMOCAP_RETURN_IF_ERROR(Advance());
    }
    while (next_ && next_->timestamp.count() <= time_us) {
      previous_ = std::move(next_);
      KINMOCAP_RETURN_IF_ERROR(Advance());
    }
    constexpr std::int64_t kFar = std::numeric_limits<std::int64_t>::max();
    const std::int64_t before = previous_ ? time_us - previous_->timestamp.count() : kFar;
    const std::int64_t after = next_ ? next_->timestamp.count() - time_us : kFar;
    if (before <= after) return before <= tolerance_us ? &*previous_ : nullptr;
    return after <= tolerance_us ? &*next_ : nullptr;
  }

 private:
  Status Advance() {
    FusedFrame frame;
    KINMOCAP_ASSIGN_OR_RETURN(const bool more, reader_->Next(&frame));
    next_.reset();
    if (more) next_ = std::move(frame);
    return Status::Ok();
  }

  FusedStreamReader* reader_;
  bool started_ = false;
  std::optional<FusedFrame> previous_, next_;
};

// The body frame of `frames` (device-timestamp order) nearest `time_us` on the colour clock (body
// timestamp - depth delay), ties to the earlier, within `tolerance_us`; null otherwise.
const BodyFrame* NearestBodyFrame(const std::vector<BodyFrame>& frames,
                                  std::int64_t time_us,
                                  std::int64_t depth_delay_us,
                                  std::int64_t tolerance_us) {
  const auto key = [&](const BodyFrame& frame) { return frame.device_timestamp.count() - depth_delay_us; };
  const auto it =
      std::lower_bound(frames.begin(), frames.end(), time_us, [&](const BodyFrame& frame, std::int64_t t) {
        return key(frame) < t;
      });
  const BodyFrame* best = nullptr;
  std::int64_t best_difference = std::numeric_limits<std::int64_t>::max();
  if (it != frames.begin()) {
    best = &*(it - 1);
    best_difference = time_us - key(*best);
  }
  if (it != frames.end() && key(*it) - time_us < best_difference) {
    best = &*it;
    best_difference = key(*it) - time_us;
  }
  return best != nullptr && best_difference <= tolerance_us ? best : nullptr;
}

OverlaySkeleton FusedInDeviceColor(const FusedBody& body, const Rigid3d& device_color_from_master_color) {
  OverlaySkeleton skeleton = OverlaySkeletonFromFused("fused", body);
  for (Eigen::Vector3f& position_mm : skeleton.position_mm) {
    position_mm = (device_color_from_master_color * position_mm.cast<double>()).cast<float>();
  }
  return skeleton;
}

struct OverlayCounts {
  std::int64_t colour_frames = 0;     // colour frames read
  std::int64_t written = 0;           // video frames written
  std::int64_t with_fused_frame = 0;  // matched to a fused frame
  std::int64_t with_fused_skeleton = 0;
  std::int64_t with_own_skeleton = 0;
  std::int64_t first_colour_us = 0, last_colour_us = 0;
};

}  // namespace

void OverlayCommandOptions::Check() const {
  THROW_CHECK(VideoCodecFromName(codec).has_value(), "codec must be auto, h264 or mpeg4");
}

Status RunOverlayImpl(const OverlayCommandOptions& command, std::ostream& out) {
  return internal::Guard("overlay", [&]() -> Status {
    command.Check();
    const internal::Clock::time_point start = internal::Clock::now();
    std::vector<fs::path> inputs = {command.recording, command.fused};
    for (const fs::path& path : {command.calib, command.bodies, command.sync_report}) {
      if (!path.empty()) inputs.push_back(path);
    }
    std::string extension = command.out.extension().string();
    std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) {
      return static_cast<char>(std::tolower(c));
    });
    if (extension != ".mp4") {
      return InvalidArgumentError("--out '" + command.out.string() +
                                  "': the overlay is an MP4 video; name it .mp4");
    }
    KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out}, inputs));

    // The recording: colour track and factory calibration required; depth and IR are not decoded.
    MkvReaderOptions reader_options;
    reader_options.read_depth = false;
    reader_options.read_ir = false;
    reader_options.require_calibration = true;
    KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader,
                              MkvReader::Open(command.recording, reader_options));
    const RecordingInfo& info = reader->info();
    if (!info.color_format || info.color_resolution == ColorResolution::kOff) {
      return InvalidArgumentError("'" + command.recording.string() + "' has no colour track to draw on");
    }
    const CameraIntrinsics color_intrinsics = info.calibration->ColorIntrinsics(info.color_resolution);
    const std::int64_t period_us =
        info.frame_period.count() > 0 ? info.frame_period.count() : kDefaultFramePeriodUs;
    const std::int64_t tolerance_us = period_us / 2;
    const double fps = info.fps > 0.0 ? info.fps : 1e6 / static_cast<double>(period_us);

    // The fused stream, read one frame at a time.
    std::vector<std::string> warnings;
    KINMOCAP_ASSIGN_OR_RETURN(FusedStreamReader fused,
                              FusedStreamReader::Open(command.fused, {command.strict}, &warnings));
    for (const std::string& warning : warnings) spdlog::warn("{}", warning);
    if (fused.device_serials().empty() || fused.frames_kept() == 0) {
      return InvalidArgumentError("'" + command.fused.string() + "' has no frames (or no devices) to draw");
    }
    KINMOCAP_ASSIGN_OR_RETURN(const FusedPlacement placement,
                              PlaceFusedJoints(command, info, fused.device_serials()));
    const bool is_master = info.serial == fused.device_serials().front();
    fs::path report_used;
    std::string offset_note;
    KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t clock_offset_us,
                              is_master ? StatusOr<std::int64_t>(0)
                                        : ClockOffsetUs(command, info.serial, &report_used, &offset_note));
    if (is_master) offset_note = "0 (the master's clock is the fused stream's)";
    if (!report_used.empty()) inputs.push_back(report_used);
    const std::int64_t subordinate_delay_us =
        std::chrono::duration_cast<std::chrono::microseconds>(info.subordinate_delay_off_master).count();
    const std::int64_t depth_delay_us =
        std::chrono::duration_cast<std::chrono::microseconds>(info.depth_delay_off_color).count();

    // The device's own body stream (optional), drawn in its colour frame by the factory extrinsics.
    std::optional<DeviceStream> own;
    if (!command.bodies.empty()) {
      KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, LoadDeviceStream(command.bodies, {command.strict}));
      if (!stream.info.serial.empty() && stream.info.serial != info.serial &&
          StreamFileKindOf(command.bodies) == StreamFileKind::kBodyStream) {
        spdlog::warn("overlay: '{}' is device {}, the recording is {}",
                     command.bodies.string(),
                     stream.info.serial,
                     info.serial);
      }
      own = std::move(stream);
    }
    const Rigid3d& device_color_from_device_depth = info.calibration->color_from_depth;

    const VideoCodec codec = *VideoCodecFromName(command.codec);  // Check() made sure
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet files, OutputSet::Begin(FolderOf(command.out), inputs));
    VideoWriterOptions video_options;
    video_options.fps = std::clamp(fps, 0.1, 1000.0);
    video_options.codec = codec;
    video_options.threads = 0;  // FFmpeg chooses (the encoder is the slow part)
    KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<VideoWriter> video,
                              VideoWriter::Open(files.Staged(command.out.filename()),
                                                color_intrinsics.width,
                                                color_intrinsics.height,
                                                video_options));

    OverlayOptions overlay_options;
    overlay_options.use_distortion = !command.no_distortion;
    const std::string own_label = info.serial + " body tracking";
    const std::int64_t expected_frames = std::max<std::int64_t>(1, info.duration.count() / period_us);
    const std::function<void(double)> progress = internal::ProgressLogger("overlay");
    FusedCursor cursor(&fused);
    OverlayCounts counts;
    std::int64_t capture_count = 0;
    while (true) {
      KINMOCAP_ASSIGN_OR_RETURN(std::optional<Capture> capture, reader->NextCapture());
      if (!capture) break;
      ++capture_count;
      if (!capture->color) continue;
      const RecordingImage& color = *capture->color;
      if (color.image.cols != color_intrinsics.width || color.image.rows != color_intrinsics.height) {
        return DataLossError("'" + command.recording.string() + "': colour frame " +
                             std::to_string(color.frame_index) + " is " + std::to_string(color.image.cols) +
                             "x" + std::to_string(color.image.rows) + ", its mode " + info.color_mode +
                             " is " + std::to_string(color_intrinsics.width) + "x" +
                             std::to_string(color_intrinsics.height));
      }
      const std::int64_t colour_us = color.device_timestamp.count();
      if (counts.colour_frames == 0) counts.first_colour_us = colour_us;
      counts.last_colour_us = colour_us;
      ++counts.colour_frames;
      const std::int64_t aligned_us = colour_us - subordinate_delay_us - clock_offset_us;
      KINMOCAP_ASSIGN_OR_RETURN(const FusedFrame* fused_frame, cursor.Nearest(aligned_us, tolerance_us));
      if (fused_frame == nullptr && command.fused_only) continue;

      OverlayInput input;
      input.master_color = color_intrinsics;
      input.master_color_image = color.image;
      const BodyFrame* own_frame =
          own ? NearestBodyFrame(own->frames, colour_us, depth_delay_us, tolerance_us) : nullptr;
      if (own_frame != nullptr && !own_frame->bodies.empty()) {
        input.device_skeletons.resize(static_cast<std::size_t>(placement.device_index) + 1);
        for (std::size_t b = 0; b < own_frame->bodies.size(); ++b) {
          OverlaySkeleton skeleton =
              OverlaySkeletonFromBody(own_label, own_frame->bodies[b], device_color_from_device_depth);
          if (b == 0) {
            input.device_skeletons[static_cast<std::size_t>(placement.device_index)] = std::move(skeleton);
          } else {
            input.more_device_skeletons.emplace_back(placement.device_index, std::move(skeleton));
          }
        }
        ++counts.with_own_skeleton;
      }
      std::string caption = info.serial + "  colour " + std::to_string(colour_us) + " us";
      if (fused_frame != nullptr) {
        ++counts.with_fused_frame;
        caption += "  fused " + std::to_string(fused_frame->timestamp.count()) + " us";
        for (std::size_t b = 0; b < fused_frame->bodies.size(); ++b) {
          OverlaySkeleton skeleton =
              FusedInDeviceColor(fused_frame->bodies[b], placement.device_color_from_master_color);
          if (b == 0) {
            input.fused = std::move(skeleton);
          } else {
            input.more_fused.push_back(std::move(skeleton));
          }
        }
        if (!fused_frame->bodies.empty()) ++counts.with_fused_skeleton;
      } else {
        caption += "  no fused frame within " + std::to_string(tolerance_us) + " us";
      }
      input.caption = caption;
      KINMOCAP_RETURN_IF_ERROR(video->Write(RenderOverlay(input, overlay_options)));
      ++counts.written;
      progress(
          std::min(1.0, static_cast<double>(counts.colour_frames) / static_cast<double>(expected_frames)));
    }
    if (counts.colour_frames == 0) {
      return InvalidArgumentError("'" + command.recording.string() + "' has no colour frames (" +
                                  std::to_string(capture_count) + " captures)");
    }
    if (counts.with_fused_frame == 0) {
      return FailedPreconditionError(
          "no colour frame of '" + command.recording.string() + "' (" + std::to_string(counts.colour_frames) +
          " frames, " + std::to_string(counts.first_colour_us - subordinate_delay_us - clock_offset_us) +
          ".." + std::to_string(counts.last_colour_us - subordinate_delay_us - clock_offset_us) +
          " us on the master clock) is within " + std::to_string(tolerance_us) + " us of a frame of '" +
          command.fused.string() + "' (" + std::to_string(fused.frames_kept()) +
          " frames): another take or device? (a subordinate's clock offset comes from sync_report.json)");
    }
    KINMOCAP_RETURN_IF_ERROR(video->Close());
    KINMOCAP_RETURN_IF_ERROR(files.Commit());

    const std::string codec_text =
        video->codec_name() == "libx264" ? "H.264 (libx264)" : "MPEG-4 Part 2 (mpeg4)";
    out << "wrote " << command.out.string() << ": " << counts.written << " frames, " << color_intrinsics.width
        << "x" << color_intrinsics.height << " at " << Fixed(video_options.fps, 2) << " fps, " << codec_text
        << ", yuv420p\n";
    out << "  device " << info.serial << " (" << DeviceRoleName(info.role) << "), " << placement.note << "\n";
    out << "  frames with a fused skeleton: " << counts.with_fused_skeleton << " of " << counts.colour_frames
        << " colour frames (" << counts.with_fused_frame << " matched a fused frame within " << tolerance_us
        << " us; " << (counts.colour_frames - counts.with_fused_frame) << " without"
        << (command.fused_only ? ", left out" : ", written bare") << ")\n";
    if (own) {
      out << "  frames with the device's own skeleton: " << counts.with_own_skeleton << " ("
          << command.bodies.string() << ")\n";
    }
    out << "  clock: colour time - subordinate delay " << subordinate_delay_us << " us - clock offset "
        << offset_note << "\n";
    out << "  projection: factory colour intrinsics (" << ColorResolutionName(info.color_resolution) << ")"
        << (command.no_distortion ? " without distortion" : " with distortion") << "; took "
        << Fixed(internal::SecondsSince(start), 2) << " s\n";
    return Status::Ok();
  });
}

}  // namespace kinmocap
