// File: mkv_reader.h
// -----------------------------------------------------------------------------
// Reads Azure Kinect k4arecorder Matroska recordings (.mkv) with FFmpeg's
// libavformat / libavcodec / libswscale, without the Azure Kinect SDK
// (docs/azure-kinect.md §3; docs/formats.md, "Azure Kinect recordings"):
//   - tracks COLOR, DEPTH, IR, IMU found by their K4A_*_TRACK tags (FFmpeg resolves the tag's
//     TagTrackUID target and attaches the tag to the stream), falling back to the track names
//     (and the legacy "DEPTH_IR" name), as the SDK's matroska_read.cpp does;
//   - every K4A_* tag (global and per track) into RecordingInfo, the calibration.json attachment
//     (by its K4A_CALIBRATION_FILE tag, falling back to the file name) parsed with
//     ParseFactoryCalibrationJson;
//   - captures in device-timestamp order: device_timestamp_us = block time (µs) +
//     K4A_START_OFFSET_NS / 1000. Colour, depth and IR blocks are grouped into one Capture the way
//     the SDK's playback does: each track's block time is shifted by the depth delay
//     (depth / IR by -K4A_DEPTH_DELAY_NS), and the next blocks of the tracks that lie within half
//     a frame period of the earliest one form the capture. Images keep their own, unshifted device
//     timestamps;
//   - colour decodes to BGR (CV_8UC3): MJPG via libavcodec's mjpeg decoder + swscale, BGRA, NV12
//     and YUY2 (720p only on the device) via cv::cvtColor (BT.601 limited range, as libyuv in the
//     SDK); depth and IR ("b16g": 16-bit big-endian in the file) to CV_16UC1 (depth in mm);
//   - IMU blocks (S_K4A/IMU, little-endian 40-byte samples whose timestamps are device
//     nanoseconds) to ImuSample.
// A RecordingSet plays several synced files (one MASTER, the others SUBORDINATE) merged in device
// timestamp order, master first.
//
// Failures are Status values naming the file and the byte offset or frame, never crashes:
// "not a Matroska file", a file shorter than its Segment declares (truncated), a block whose size
// does not match its track, a JPEG that does not decode, a recording whose data end long before its
// header's duration (damaged clusters that FFmpeg skipped). A recording may also be read from memory
// (tests, fuzzing): MkvReader::OpenMemory.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open("master.mkv"));
//   const RecordingInfo& info = reader->info();  // serial, role, delays, modes, calibration
//   while (true) {
//     KINMOCAP_ASSIGN_OR_RETURN(std::optional<Capture> capture, reader->NextCapture());
//     if (!capture) break;
//     if (capture->depth) Use(capture->depth->image, capture->depth->device_timestamp);
//   }
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/util/status.h"

#include <Eigen/Core>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// Pixel format of the recorded colour track (K4A_COLOR_MODE prefix, BITMAPINFOHEADER fourcc).
enum class ColorFormat {
  kMjpg,  // "MJPG": one JPEG per block
  kNv12,  // "NV12": Y plane (stride = width) + interleaved UV plane at half resolution
  kYuy2,  // "YUY2": Y0 U Y1 V, stride = 2 * width
  kBgra,  // "BGRA": 4 bytes per pixel B, G, R, A, stride = 4 * width
};
std::string_view ColorFormatName(ColorFormat format);                   // "MJPG", "NV12", "YUY2", "BGRA"
std::optional<ColorFormat> ColorFormatFromName(std::string_view name);  // case-insensitive

// One of the four built-in tracks of a recording.
enum class K4aTrack { kColor, kDepth, kIr, kImu };
std::string_view K4aTrackName(K4aTrack track);  // "COLOR", "DEPTH", "IR", "IMU"

struct RecordingTrackInfo {
  bool present = false;
  int stream_index = -1;  // FFmpeg stream index
  std::string name;       // Matroska TrackName ("COLOR", ...)
  std::string track_uid;  // value of its K4A_<NAME>_TRACK tag (the TrackUID), "" if untagged
  std::string codec;      // "MJPG", "NV12", "YUY2", "BGRA", "b16g", "S_K4A/IMU"
  int width = 0;          // pixels (video tracks)
  int height = 0;
  bool found_by_tag = false;  // false: found by the track-name fallback
};

// Everything the file header says about the recording.
struct RecordingInfo {
  std::string path;  // file path, or the name given to OpenMemory
  std::int64_t file_size_bytes = 0;

  std::string serial;                                        // K4A_DEVICE_SERIAL_NUMBER ("" if absent)
  DeviceRole role = DeviceRole::kStandalone;                 // K4A_WIRED_SYNC_MODE (absent: STANDALONE)
  std::chrono::nanoseconds subordinate_delay_off_master{0};  // K4A_SUBORDINATE_DELAY_NS (subordinate)
  std::chrono::nanoseconds depth_delay_off_color{0};         // K4A_DEPTH_DELAY_NS
  std::chrono::nanoseconds start_offset{0};                  // K4A_START_OFFSET_NS
  std::string color_firmware_version;                        // K4A_COLOR_FIRMWARE_VERSION
  std::string depth_firmware_version;                        // K4A_DEPTH_FIRMWARE_VERSION

  std::optional<ColorFormat> color_format;                   // nullopt: no colour track
  ColorResolution color_resolution = ColorResolution::kOff;  // from the track size; kOff if none/unknown
  std::string color_mode;                                    // K4A_COLOR_MODE verbatim ("MJPG_720P")
  DepthMode depth_mode = DepthMode::kOff;                    // K4A_DEPTH_MODE (kOff if absent)
  std::string ir_mode;                                       // K4A_IR_MODE ("ACTIVE" / "PASSIVE" / "")
  std::string imu_mode;                                      // K4A_IMU_MODE ("ON" / "")
  double fps = 0.0;                                          // from the tracks' DefaultDuration; 0 if unknown
  std::chrono::microseconds frame_period{0};                 // 1 / fps
  std::chrono::microseconds duration{0};                     // Segment Info duration

  RecordingTrackInfo color_track, depth_track, ir_track, imu_track;
  std::vector<std::string> custom_tracks;  // names of other tracks (K4A_CUSTOM_TRACK_* etc.)

  // Every K4A_* tag (global, per track, per attachment) by name; a name seen twice keeps the
  // global one, then the first track's.
  std::map<std::string, std::string> tags;

  std::string calibration_json;                   // the attachment text, trailing NULs stripped
  std::optional<FactoryCalibration> calibration;  // parsed attachment; nullopt if absent or damaged
  // Why `calibration` is empty, one line ("no calibration.json attachment", "calibration.json
  // attachment does not parse: <field>: ..."); "" when it parsed. Also in `warnings`.
  std::string calibration_error;
  std::vector<std::string> warnings;  // non-fatal findings (missing calibration, ...)

  const RecordingTrackInfo& track(K4aTrack t) const;
  // The device timestamp of a block time: block time + start offset (µs, truncating the ns tag).
  std::chrono::microseconds DeviceTimestamp(std::chrono::microseconds block_time) const {
    return block_time + std::chrono::duration_cast<std::chrono::microseconds>(start_offset);
  }
};

// The body-stream side of a recording's metadata (delays in µs, source = path). Recordings with an
// unknown frame rate get 30 fps, as the SDK assumes. A missing or damaged calibration attachment adds
// the note "warning: <calibration_error>: no factory calibration from <path>".
DeviceInfo ToDeviceInfo(const RecordingInfo& info);

// One decoded image of a capture.
struct RecordingImage {
  // COLOR: CV_8UC3 BGR; DEPTH: CV_16UC1 millimetres (0 = invalid); IR: CV_16UC1 raw IR counts.
  cv::Mat image;
  std::chrono::microseconds device_timestamp{0};  // block time + start offset
  std::int64_t block_offset_bytes = -1;           // byte offset of the block's data in the file
  std::int64_t frame_index = 0;                   // 0-based index of the block in its track
};

// Colour, depth and IR images taken together (each optional: a capture may lack any of them).
struct Capture {
  std::optional<RecordingImage> color, depth, ir;
  // The capture's time on the colour clock: the colour timestamp, else depth / IR timestamp minus
  // the depth delay. Captures come in increasing order of this time.
  std::chrono::microseconds timestamp{0};
  std::int64_t index = 0;  // 0-based capture index in the file
};

// One IMU sample (docs/azure-kinect.md §3.2; k4a_imu_sample_t). Axes are the IMU's own.
struct ImuSample {
  std::chrono::microseconds acc_device_timestamp{0};     // accelerometer, device clock
  Eigen::Vector3f acc_mps2 = Eigen::Vector3f::Zero();    // m/s²
  std::chrono::microseconds gyro_device_timestamp{0};    // gyroscope, device clock
  Eigen::Vector3f gyro_radps = Eigen::Vector3f::Zero();  // rad/s
};

struct MkvReaderOptions {
  bool read_color = true;   // demux + decode the colour track (false: Capture::color stays empty)
  bool read_depth = true;   // demux + decode the depth track
  bool read_ir = true;      // demux + decode the IR track
  int decoder_threads = 1;  // libavcodec threads for MJPG decoding, 1..64 (1 = one core)
  // true: a file shorter than its Matroska Segment declares opens (with a warning) and reading
  // stops at the cut; false: Open fails with kOutOfRange naming the size and the cut offset.
  bool allow_truncated = false;
  // true: a block that fails to decode is dropped (its capture lacks that image, a warning is
  // kept in warnings()); false: NextCapture returns kDataLoss naming file, track, frame, offset.
  bool skip_corrupt_frames = false;
  // true: Open fails (kNotFound) when the recording has no calibration.json attachment or it does
  // not parse; false: RecordingInfo::calibration stays empty and a warning is added.
  bool require_calibration = false;
  // true: Open fails (kFailedPrecondition) when the recording has no DEPTH track (colour-only or
  // PASSIVE_IR recordings), e.g. for body tracking; false: such recordings open, captures lack depth.
  bool require_depth = false;

  void Check() const;
};

class MkvReader {
 public:
  // Opens a recording file. Errors: kNotFound (missing file), kInvalidArgument (not Matroska, not
  // a k4arecorder file: no COLOR/DEPTH/IR/IMU track, a bad K4A_* tag, track size not matching its
  // mode), kOutOfRange (truncated), kDataLoss (corrupt header), kFailedPrecondition / kNotFound
  // (require_depth / require_calibration not met). Messages start with the path.
  static StatusOr<std::unique_ptr<MkvReader>> Open(const std::filesystem::path& path,
                                                   const MkvReaderOptions& options = {});
  // Same, from bytes in memory; `name` stands for the path in messages.
  static StatusOr<std::unique_ptr<MkvReader>> OpenMemory(std::string name,
                                                         std::shared_ptr<const std::string> bytes,
                                                         const MkvReaderOptions& options = {});
  ~MkvReader();
  MkvReader(const MkvReader&) = delete;
  MkvReader& operator=(const MkvReader&) = delete;

  const RecordingInfo& info() const;
  const MkvReaderOptions& options() const;

  // The next capture (colour / depth / IR of the enabled tracks, decoded); nullopt at the end.
  // Errors name the file, the track, the frame index and the byte offset.
  StatusOr<std::optional<Capture>> NextCapture();
  // The next IMU sample in file order; nullopt at the end (or when there is no IMU track). Reads
  // the file independently of NextCapture (its own demuxer), so either can be used alone.
  StatusOr<std::optional<ImuSample>> NextImuSample();
  // Back to the first capture and the first IMU sample.
  Status Rewind();

  // Non-fatal findings while reading (frames dropped by skip_corrupt_frames).
  const std::vector<std::string>& warnings() const;

  class Impl;  // implementation detail (FFmpeg state), defined in mkv_reader.cc

 private:
  explicit MkvReader(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// --- Multi-device recording set -------------------------------------------------------------------

// A capture of one device of a set.
struct SetCapture {
  int device_index = 0;  // session order: 0 = the master
  Capture capture;
};

// Several synced recordings played back together (SDK examples/playback_external_sync): exactly one
// MASTER, every other file SUBORDINATE (a single STANDALONE or MASTER file is also accepted). Captures
// come merged in order of their device timestamps (Capture::timestamp; the devices share the
// master's clock), always advancing the file whose next capture is earliest; ties go to the lower
// device index.
class RecordingSet {
 public:
  // Opens every file; devices are reordered master first, subordinates in the given order.
  // kInvalidArgument naming the files when the roles are wrong (see CheckRecordingSetRoles).
  static StatusOr<std::unique_ptr<RecordingSet>> Open(const std::vector<std::filesystem::path>& paths,
                                                      const MkvReaderOptions& options = {});
  // From readers already open (e.g. OpenMemory); same checks and ordering.
  static StatusOr<std::unique_ptr<RecordingSet>> FromReaders(std::vector<std::unique_ptr<MkvReader>> readers);

  int num_devices() const { return static_cast<int>(readers_.size()); }
  const MkvReader& device(int device_index) const { return *readers_.at(device_index); }
  std::vector<DeviceInfo> device_infos() const;  // session order
  // Non-fatal findings: mismatched fps / modes / firmware between the files.
  const std::vector<std::string>& warnings() const { return warnings_; }

  // The earliest pending capture over all devices; nullopt when every file is exhausted.
  StatusOr<std::optional<SetCapture>> NextCapture();

 private:
  RecordingSet() = default;
  std::vector<std::unique_ptr<MkvReader>> readers_;
  std::vector<std::optional<Capture>> pending_;
  std::vector<bool> exhausted_;
  std::vector<std::string> warnings_;
};

// OK when the recordings form a valid set: one file of any role, or exactly one MASTER and every
// other file SUBORDINATE; returns the session order (master first, then the subordinates in input
// order). kInvalidArgument otherwise, naming every file with its role, e.g.
// "recording set needs exactly one MASTER file, found 2: a.mkv (MASTER), b.mkv (MASTER)".
StatusOr<std::vector<int>> CheckRecordingSetRoles(const std::vector<RecordingInfo>& infos);

// --- Summary for `kinmocap info` --------------------------------------------------------------------

struct TrackSummary {
  bool present = false;
  std::string codec;                             // as RecordingTrackInfo::codec
  int width = 0, height = 0;                     // video tracks
  std::int64_t count = 0;                        // blocks (video) or samples (IMU)
  std::chrono::microseconds first_timestamp{0};  // device clock; IMU: first accelerometer time
  std::chrono::microseconds last_timestamp{0};
};

struct RecordingSummary {
  RecordingInfo info;
  TrackSummary color, depth, ir, imu;
  std::optional<CameraIntrinsics> depth_intrinsics;  // recorded depth mode (needs calibration)
  std::optional<CameraIntrinsics> color_intrinsics;  // recorded colour resolution
  std::vector<std::string> warnings;                 // info warnings + scan warnings
};

// Reads every block's header (no decoding) to count frames and find first/last timestamps. The text
// and JSON of `kinmocap info` are formatted from it by io/recording_summary.h.
StatusOr<RecordingSummary> SummarizeRecording(const std::filesystem::path& path,
                                              const MkvReaderOptions& options = {});
StatusOr<RecordingSummary> SummarizeRecordingMemory(std::string name,
                                                    std::shared_ptr<const std::string> bytes,
                                                    const MkvReaderOptions& options = {});

// --- Building blocks (pure; exposed for tests and other readers) -----------------------------------

// Colour block → BGR image. MJPG is not handled here (needs libavcodec; MkvReader does it).
// kDataLoss when `size` does not match width x height of the format (NV12: w*h*3/2, YUY2: w*h*2,
// BGRA: w*h*4); kInvalidArgument for odd sizes where the format needs even ones.
StatusOr<cv::Mat> DecodeRawColor(
    ColorFormat format, const std::uint8_t* data, std::size_t size, int width, int height);
// b16g block (big-endian u16) → CV_16UC1 in host order. kDataLoss unless size == 2 * width * height.
StatusOr<cv::Mat> DecodeB16g(const std::uint8_t* data, std::size_t size, int width, int height);
// IMU block → samples (n x 40 bytes, little-endian; timestamps in the file are device ns).
// kDataLoss when size is 0 or not a multiple of 40.
StatusOr<std::vector<ImuSample>> ParseImuBlock(const std::uint8_t* data, std::size_t size);

namespace internal {

// What the demuxer knows about one stream, for track selection.
struct TrackCandidate {
  int stream_index = -1;
  enum class Kind { kVideo, kSubtitle, kAttachment, kOther } kind = Kind::kOther;
  std::string name;                         // TrackName (FFmpeg "title")
  std::map<std::string, std::string> tags;  // the stream's metadata
};

struct K4aTrackSelection {
  std::optional<int> color, depth, ir, imu;  // indices into the candidate vector
  bool color_by_tag = false, depth_by_tag = false, ir_by_tag = false, imu_by_tag = false;
  std::vector<int> custom;  // other video / subtitle tracks
};

// The SDK's rule: a track carrying K4A_<NAME>_TRACK, else a track named <NAME> (IR also
// "DEPTH_IR"). Only video tracks qualify for COLOR / DEPTH / IR and only subtitle tracks for IMU
// (an IMU-named track of another type counts as custom, as the SDK does).
K4aTrackSelection SelectK4aTracks(const std::vector<TrackCandidate>& candidates);

// Minimal EBML check of a file's first bytes and size: the EBML magic, then the Segment's declared
// size against the file size. kInvalidArgument (not Matroska / EBML), kOutOfRange with the byte
// offset where the data stop when truncated (`*truncated_at` set, status OK, when allow_truncated).
Status CheckEbmlLayout(std::string_view head,
                       std::int64_t file_size,
                       bool allow_truncated,
                       std::int64_t* truncated_at);

}  // namespace internal

}  // namespace kinmocap
