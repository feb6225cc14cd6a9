// File: body_stream.h
// -----------------------------------------------------------------------------
// The per-device body stream file (".kmbs"): one device's metadata and every
// body frame it produced, as written by `kinmocap simulate` (and later the
// recording/import commands) and read by `calibrate`, `fuse` and `demo`.
// Binary, little-endian, fixed-size joint records, so a 10-minute 3-device
// session (54,000 frames) parses in a few tens of milliseconds.
//
// Layout (all integers little-endian, floats IEEE-754 binary32 little-endian;
// docs/formats.md has the full table):
//   offset  size  field
//   0       4     magic "KMBS"
//   4       4     u32 format version (1)
//   8       8     u64 frame count F
//   16      4     u32 header length N
//   20      N     header: UTF-8 JSON object (device serial, role, delays, modes,
//                 fps, source, notes, factory calibration as the raw-blob object)
//   20+N    4     u32 CRC-32 (IEEE) of bytes [0, 20+N)
//   then F frame records, each:
//           8     i64 device_timestamp_us
//           4     u32 body count B (0..32)
//           B x 932  body: u32 id, then 32 joints in SDK order, each
//                 f32 x, y, z (mm, device depth frame), f32 w, x, y, z
//                 (orientation), u8 confidence (0 NONE .. 3 HIGH)
//           4     u32 CRC-32 of the frame record's bytes before it
//   end     4     end marker "KMBE" (nothing may follow)
//
// The reader validates everything (magic, version, checksums, the header's physical
// limits — non-empty serial, fps in [1, 240], delays within one frame period,
// camera/physical_limits.h —, body count <= 32, confidence 0..3, finite numbers,
// non-decreasing timestamps, the end marker)
// and names the file, the byte offset and the 0-based frame index in errors,
// e.g. "s1.kmbs: truncated at byte 12345 in frame 17 of 1800". Unknown header
// keys are ignored (a later writer may add informational keys). The reader never
// trusts the frame count for allocation beyond what the bytes can hold.
//
// BodyFrame::device_index is not stored: it is the device's position in a
// session, which the caller assigns; the reader sets it to 0.
//
// Example:
//   KINMOCAP_RETURN_IF_ERROR(WriteBodyStream(out_dir / "000123.kmbs", stream));
//   KINMOCAP_ASSIGN_OR_RETURN(DeviceStream back, ReadBodyStream(out_dir / "000123.kmbs"));
//   for (BodyFrame& frame : back.frames) frame.device_index = d;
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/io/body_codec.h"  // kBodyStreamBodyBytes, the body record
#include "kinmocap/io/file_util.h"
#include "kinmocap/model/frame_source.h"
#include "kinmocap/util/status.h"

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace kinmocap {

inline constexpr std::string_view kBodyStreamExtension = ".kmbs";
inline constexpr std::uint32_t kBodyStreamFormatVersion = 1;
inline constexpr int kBodyStreamMaxBodiesPerFrame = 32;

// OK when `stream` can be written and read back: a non-empty serial, fps in [1, 240], delays
// within one frame period (CheckDeviceInfoLimits), serial/source/notes valid UTF-8, per frame at most 32
// bodies, confidences 0..3, finite positions and orientations, device timestamps non-decreasing.
// kInvalidArgument naming the frame, body and joint otherwise.
Status ValidateBodyStream(const DeviceStream& stream);

// Encodes `stream` in the format above. Precondition: ValidateBodyStream(stream).ok();
// throws std::invalid_argument (with that status' message) otherwise.
std::string SerializeBodyStream(const DeviceStream& stream);

// Decodes a whole file's bytes. `name_for_errors` (usually the path) starts every error
// message. Codes: kInvalidArgument (not a body stream, bad header or values),
// kUnimplemented (other format version), kOutOfRange (truncated), kDataLoss (checksum
// mismatch, missing end marker, trailing bytes). Frames get device_index 0.
StatusOr<DeviceStream> ParseBodyStream(std::string_view bytes, std::string_view name_for_errors);

namespace internal {
// Decodes a body stream frame by frame from its bytes, with every check and error message of
// ParseBodyStream (which is this decoder run to the end).
class BodyStreamDecoder {
 public:
  // Checks the preamble and header; fills *info.
  Status Open(std::string_view bytes, std::string_view name_for_errors, DeviceInfo* info);
  // Decodes the next frame; at the end checks the end marker and returns false.
  StatusOr<bool> Next(BodyFrame* frame);
  void Rewind();                                  // back to the first frame
  std::size_t offset() const { return offset_; }  // bytes consumed so far
  std::uint64_t frame_count() const { return frame_count_; }
  std::size_t MaxFramesInBytes() const;  // frames the remaining bytes can hold (for reserve)

 private:
  Status Truncated(const std::string& where) const;
  Status CheckEnd() const;

  std::string_view bytes_;
  std::string name_, prefix_;
  std::uint64_t frame_count_ = 0;
  std::size_t first_frame_offset_ = 0;
  std::size_t offset_ = 0;
  std::uint64_t next_frame_ = 0;
  std::optional<std::int64_t> previous_timestamp_us_;
};
}  // namespace internal

// A .kmbs read frame by frame (BodyFrameSource, model/frame_source.h): the file is mapped without
// populating it and the pages already decoded are released every 4 MB, so an hour-long stream costs
// a few MB of resident memory instead of its size. Same checks and messages as ReadBodyStream; a
// damaged frame is reported when it is reached.
class BodyStreamReader final : public BodyFrameSource {
 public:
  static StatusOr<std::unique_ptr<BodyStreamReader>> Open(const std::filesystem::path& path);
  const DeviceInfo& info() const override { return info_; }
  StatusOr<bool> Next(BodyFrame* frame) override;
  Status Rewind() override;
  std::optional<std::size_t> SizeHint() const override { return decoder_.MaxFramesInBytes(); }
  std::uint64_t frame_count() const { return decoder_.frame_count(); }

 private:
  BodyStreamReader() = default;
  MappedFile file_;
  internal::BodyStreamDecoder decoder_;
  DeviceInfo info_;
  std::size_t released_ = 0;
};

// ValidateBodyStream, then SerializeBodyStream, written atomically (io/file_util.h).
Status WriteBodyStream(const std::filesystem::path& path, const DeviceStream& stream);

// MappedFile::Open + ParseBodyStream (errors start with the path).
StatusOr<DeviceStream> ReadBodyStream(const std::filesystem::path& path);

namespace internal {
// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, init and final xor 0xFFFFFFFF), the
// checksum used above; Crc32("123456789") == 0xCBF43926.
std::uint32_t Crc32(std::string_view bytes);
}  // namespace internal

}  // namespace kinmocap
