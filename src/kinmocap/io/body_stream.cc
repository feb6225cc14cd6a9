#include "kinmocap/io/body_stream.h"

#include "kinmocap/camera/physical_limits.h"
#include "kinmocap/io/body_codec.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

namespace kinmocap {
namespace {

constexpr std::string_view kMagic = "KMBS";
constexpr std::string_view kEndMarker = "KMBE";
constexpr std::size_t kPreambleBytes = 20;    // magic, version, frame count, header length
constexpr std::size_t kFrameFixedBytes = 12;  // timestamp + body count
constexpr std::size_t kCrcBytes = 4;
constexpr std::size_t kMinFrameBytes = kFrameFixedBytes + kCrcBytes;

// ----------------------------------------------------------------------------- CRC-32, slice-by-8.
using CrcTables = std::array<std::array<std::uint32_t, 256>, 8>;

constexpr CrcTables MakeCrcTables() {
  CrcTables tables{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t crc = i;
    for (int bit = 0; bit < 8; ++bit) crc = (crc & 1u) ? (crc >> 1) ^ 0xEDB88320u : crc >> 1;
    tables[0][i] = crc;
  }
  for (std::size_t k = 1; k < 8; ++k) {
    for (std::size_t i = 0; i < 256; ++i) {
      tables[k][i] = (tables[k - 1][i] >> 8) ^ tables[0][tables[k - 1][i] & 0xFFu];
    }
  }
  return tables;
}
constexpr CrcTables kCrcTables = MakeCrcTables();

using internal::LoadLe;
using internal::StoreLe;

std::uint32_t Crc32Bytes(const unsigned char* p, std::size_t n) {
  std::uint32_t crc = 0xFFFFFFFFu;
  while (n >= 8) {
    const std::uint32_t one = LoadLe<std::uint32_t>(p) ^ crc;
    const std::uint32_t two = LoadLe<std::uint32_t>(p + 4);
    crc = kCrcTables[7][one & 0xFFu] ^ kCrcTables[6][(one >> 8) & 0xFFu] ^
          kCrcTables[5][(one >> 16) & 0xFFu] ^ kCrcTables[4][one >> 24] ^ kCrcTables[3][two & 0xFFu] ^
          kCrcTables[2][(two >> 8) & 0xFFu] ^ kCrcTables[1][(two >> 16) & 0xFFu] ^ kCrcTables[0][two >> 24];
    p += 8;
    n -= 8;
  }
  while (n-- > 0) crc = (crc >> 8) ^ kCrcTables[0][(crc ^ *p++) & 0xFFu];
  return crc ^ 0xFFFFFFFFu;
}

std::string Hex32(std::uint32_t value) {
  char text[16];
  std::snprintf(text, sizeof(text), "0x%08X", value);
  return text;
}

// Printable form of up to 4 leading bytes for "not a body stream" messages.
std::string PrintableMagic(std::string_view bytes) {
  std::string out;
  for (unsigned char c : bytes.substr(0, 4)) {
    if (c >= 0x20 && c < 0x7F && c != '\'' && c != '\\') {
      out += static_cast<char>(c);
    } else {
      char escaped[8];
      std::snprintf(escaped, sizeof(escaped), "\\x%02X", c);
      out += escaped;
    }
  }
  return out;
}

bool IsFinite(const Eigen::Vector3f& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}
bool IsFinite(const Eigen::Quaternionf& q) {
  return std::isfinite(q.w()) && std::isfinite(q.x()) && std::isfinite(q.y()) && std::isfinite(q.z());
}

std::string FrameLabel(std::size_t frame, std::size_t frame_count) {
  return "frame " + std::to_string(frame) + " of " + std::to_string(frame_count);
}

// Checks one body; `where` names the frame ("frame 3 of 10 (byte 1234)").
Status CheckBody(const Body& body, int body_index, const std::string& where) {
  for (int j = 0; j < kNumJoints; ++j) {
    const Joint& joint = body.joints[j];
    const auto label = [&] {
      return where + ": body " + std::to_string(body_index) + " joint " +
             std::string(JointName(JointFromIndex(j)));
    };
    const int confidence = static_cast<int>(joint.confidence);
    if (confidence < 0 || confidence >= kNumConfidenceLevels) {
      return InvalidArgumentError(label() + ": confidence " + std::to_string(confidence) + " not in 0..3");
    }
    if (!IsFinite(joint.position_mm)) return InvalidArgumentError(label() + ": position is not finite");
    if (!IsFinite(joint.orientation)) return InvalidArgumentError(label() + ": orientation is not finite");
  }
  return Status::Ok();
}

Status CheckFrames(const DeviceStream& stream) {
  const std::size_t frame_count = stream.frames.size();
  for (std::size_t f = 0; f < frame_count; ++f) {
    const BodyFrame& frame = stream.frames[f];
    const std::string where = FrameLabel(f, frame_count);
    if (frame.bodies.size() > static_cast<std::size_t>(kBodyStreamMaxBodiesPerFrame)) {
      return InvalidArgumentError(where + ": " + std::to_string(frame.bodies.size()) +
                                  " bodies, at most 32 per frame");
    }
    if (f > 0 && frame.device_timestamp < stream.frames[f - 1].device_timestamp) {
      return InvalidArgumentError(where + ": device timestamp " +
                                  std::to_string(frame.device_timestamp.count()) +
                                  " us is before the previous frame's " +
                                  std::to_string(stream.frames[f - 1].device_timestamp.count()) + " us");
    }
    for (std::size_t b = 0; b < frame.bodies.size(); ++b) {
      KINMOCAP_RETURN_IF_ERROR(CheckBody(frame.bodies[b], static_cast<int>(b), where));
    }
  }
  return Status::Ok();
}

// ----------------------------------------------------------------------------- JSON header.
StatusOr<std::string> BuildHeader(const DeviceInfo& info) {
  KINMOCAP_RETURN_IF_ERROR(CheckDeviceInfoLimits(info));  // what the reader rejects (physical_limits.h)
  nlohmann::ordered_json header;
  header["conventions"] =
      "positions mm in the device depth-camera frame (+X right, +Y down, +Z forward); "
      "orientations quaternion w,x,y,z; timestamps device clock us";
  header["serial"] = info.serial;
  header["role"] = std::string(DeviceRoleName(info.role));
  header["subordinate_delay_off_master_us"] = info.subordinate_delay_off_master_us;
  header["depth_delay_off_color_us"] = info.depth_delay_off_color_us;
  header["depth_mode"] = std::string(DepthModeName(info.depth_mode));
  header["color_resolution"] = std::string(ColorResolutionName(info.color_resolution));
  header["fps"] = info.fps;
  header["source"] = info.source;
  header["notes"] = info.notes;
  if (info.calibration) {
    const std::string blob = FactoryCalibrationToJson(*info.calibration);
    try {
      header["factory_calibration"] = nlohmann::ordered_json::parse(blob);
    } catch (const nlohmann::json::exception& e) {
      return InternalError(std::string("factory calibration does not serialize to JSON: ") + e.what());
    }
  } else {
    header["factory_calibration"] = nullptr;
  }
  try {
    return header.dump();  // strict: throws on strings that are not valid UTF-8
  } catch (const nlohmann::json::exception& e) {
    return InvalidArgumentError(std::string("header strings (serial, source, notes) must be UTF-8: ") +
                                e.what());
  }
}

Status HeaderKeyError(const std::string& key, const std::string& what) {
  return InvalidArgumentError("header: key '" + key + "': " + what);
}

Status ReadHeaderString(const nlohmann::json& header,
                        const std::string& key,
                        bool required,
                        std::string* out) {
  const auto it = header.find(key);
  if (it == header.end()) return required ? HeaderKeyError(key, "missing") : Status::Ok();
  if (!it->is_string()) return HeaderKeyError(key, "expected a string");
  *out = it->get<std::string>();
  return Status::Ok();
}

Status ReadHeaderInt64(const nlohmann::json& header, const std::string& key, std::int64_t* out) {
  const auto it = header.find(key);
  if (it == header.end()) return HeaderKeyError(key, "missing");
  if (!it->is_number_integer()) return HeaderKeyError(key, "expected an integer");
  if (it->is_number_unsigned() &&
      it->get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
    return HeaderKeyError(key, "integer out of range");
  }
  *out = it->get<std::int64_t>();
  return Status::Ok();
}

Status ParseHeader(std::string_view text, DeviceInfo* info) {
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return InvalidArgumentError(std::string("header: invalid JSON: ") + e.what());
  }
  if (!header.is_object()) return InvalidArgumentError("header: expected a JSON object");

  KINMOCAP_RETURN_IF_ERROR(ReadHeaderString(header, "serial", true, &info->serial));
  std::string name;
  KINMOCAP_RETURN_IF_ERROR(ReadHeaderString(header, "role", true, &name));
  const std::optional<DeviceRole> role = DeviceRoleFromName(name);
  if (!role) return HeaderKeyError("role", "unknown role '" + name + "' (STANDALONE, MASTER, SUBORDINATE)");
  info->role = *role;
  KINMOCAP_RETURN_IF_ERROR(
      ReadHeaderInt64(header, "subordinate_delay_off_master_us", &info->subordinate_delay_off_master_us));
  KINMOCAP_RETURN_IF_ERROR(
      ReadHeaderInt64(header, "depth_delay_off_color_us", &info->depth_delay_off_color_us));
  KINMOCAP_RETURN_IF_ERROR(ReadHeaderString(header, "depth_mode", true, &name));
  const std::optional<DepthMode> depth_mode = DepthModeFromName(name);
  if (!depth_mode) return HeaderKeyError("depth_mode", "unknown depth mode '" + name + "'");
  info->depth_mode = *depth_mode;
  KINMOCAP_RETURN_IF_ERROR(ReadHeaderString(header, "color_resolution", true, &name));
  const std::optional<ColorResolution> color_resolution = ColorResolutionFromName(name);
  if (!color_resolution)
    return HeaderKeyError("color_resolution", "unknown colour resolution '" + name + "'");
  info->color_resolution = *color_resolution;

  const auto fps = header.find("fps");
  if (fps == header.end()) return HeaderKeyError("fps", "missing");
  if (!fps->is_number()) return HeaderKeyError("fps", "expected a number");
  info->fps = fps->get<double>();
  // Physical limits (camera/physical_limits.h): a serial, fps in [1, 240], delays within a frame.
  KINMOCAP_RETURN_IF_ERROR(CheckSerial(info->serial, "header: key 'serial'"));
  KINMOCAP_RETURN_IF_ERROR(CheckFps(info->fps, "header: key 'fps'"));
  KINMOCAP_RETURN_IF_ERROR(CheckSubordinateDelay(
      info->subordinate_delay_off_master_us, info->fps, "header: key 'subordinate_delay_off_master_us'"));
  KINMOCAP_RETURN_IF_ERROR(
      CheckDepthDelay(info->depth_delay_off_color_us, info->fps, "header: key 'depth_delay_off_color_us'"));

  KINMOCAP_RETURN_IF_ERROR(ReadHeaderString(header, "source", false, &info->source));
  info->notes.clear();
  if (const auto notes = header.find("notes"); notes != header.end()) {
    if (!notes->is_array()) return HeaderKeyError("notes", "expected an array of strings");
    for (const auto& note : *notes) {
      if (!note.is_string()) return HeaderKeyError("notes", "expected an array of strings");
      info->notes.push_back(note.get<std::string>());
    }
  }
  info->calibration.reset();
  if (const auto blob = header.find("factory_calibration"); blob != header.end() && !blob->is_null()) {
    if (!blob->is_object()) return HeaderKeyError("factory_calibration", "expected an object or null");
    StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(blob->dump());
    if (!calibration.ok()) return HeaderKeyError("factory_calibration", calibration.status().message());
    info->calibration = std::move(calibration).value();
  }
  return Status::Ok();
}

}  // namespace

namespace internal {
std::uint32_t Crc32(std::string_view bytes) {
  return Crc32Bytes(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size());
}
}  // namespace internal

Status ValidateBodyStream(const DeviceStream& stream) {
  KINMOCAP_RETURN_IF_ERROR(CheckFrames(stream));
  StatusOr<std::string> header = BuildHeader(stream.info);
  return header.ok() ? Status::Ok() : header.status();
}

std::string SerializeBodyStream(const DeviceStream& stream) {
  const Status frames_ok = CheckFrames(stream);
  THROW_CHECK(frames_ok.ok(), "SerializeBodyStream: " + frames_ok.message());
  StatusOr<std::string> header = BuildHeader(stream.info);
  THROW_CHECK(header.ok(), "SerializeBodyStream: " + header.status().message());
  THROW_CHECK(header->size() <= std::numeric_limits<std::uint32_t>::max(), "header too large");

  std::size_t total = kPreambleBytes + header->size() + kCrcBytes + kEndMarker.size();
  for (const BodyFrame& frame : stream.frames) {
    total += kMinFrameBytes + frame.bodies.size() * kBodyStreamBodyBytes;
  }
  std::string out(total, '\0');
  unsigned char* const begin = reinterpret_cast<unsigned char*>(out.data());
  unsigned char* p = begin;
  std::memcpy(p, kMagic.data(), kMagic.size());
  p += kMagic.size();
  p = StoreLe<std::uint32_t>(p, kBodyStreamFormatVersion);
  p = StoreLe<std::uint64_t>(p, stream.frames.size());
  p = StoreLe<std::uint32_t>(p, static_cast<std::uint32_t>(header->size()));
  std::memcpy(p, header->data(), header->size());
  p += header->size();
  p = StoreLe<std::uint32_t>(p, Crc32Bytes(begin, static_cast<std::size_t>(p - begin)));

  for (const BodyFrame& frame : stream.frames) {
    unsigned char* const record = p;
    p = StoreLe<std::int64_t>(p, frame.device_timestamp.count());
    p = StoreLe<std::uint32_t>(p, static_cast<std::uint32_t>(frame.bodies.size()));
    for (const Body& body : frame.bodies) p = internal::EncodeBody(body, p);
    p = StoreLe<std::uint32_t>(p, Crc32Bytes(record, static_cast<std::size_t>(p - record)));
  }
  std::memcpy(p, kEndMarker.data(), kEndMarker.size());
  p += kEndMarker.size();
  THROW_CHECK(p == begin + total, "internal: body stream size mismatch");
  return out;
}

namespace internal {

Status BodyStreamDecoder::Open(std::string_view bytes, std::string_view name_for_errors, DeviceInfo* info) {
  bytes_ = bytes;
  name_ = std::string(name_for_errors);
  prefix_ = name_ + ": ";
  const auto* const data = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::size_t size = bytes.size();

  const std::size_t magic_bytes = std::min(size, kMagic.size());
  if (bytes.substr(0, magic_bytes) != kMagic.substr(0, magic_bytes)) {
    return InvalidArgumentError(prefix_ + "not a kinmocap body stream (starts with '" +
                                PrintableMagic(bytes) + "', expected 'KMBS')");
  }
  if (size < kPreambleBytes) return Truncated("the preamble (20 bytes)");
  const std::uint32_t version = LoadLe<std::uint32_t>(data + 4);
  if (version != kBodyStreamFormatVersion) {
    return UnimplementedError(prefix_ + "body stream format version " + std::to_string(version) +
                              " is not supported (this build reads version " +
                              std::to_string(kBodyStreamFormatVersion) + ")");
  }
  frame_count_ = LoadLe<std::uint64_t>(data + 8);
  const std::uint32_t header_bytes = LoadLe<std::uint32_t>(data + 16);
  if (size - kPreambleBytes < static_cast<std::uint64_t>(header_bytes) + kCrcBytes) {
    return Truncated("the header (" + std::to_string(header_bytes) +
                     " bytes of JSON from byte 20, then 4 bytes of checksum)");
  }
  const std::size_t header_end = kPreambleBytes + header_bytes;
  const std::uint32_t header_crc = LoadLe<std::uint32_t>(data + header_end);
  const std::uint32_t header_crc_computed = Crc32Bytes(data, header_end);
  if (header_crc != header_crc_computed) {
    return DataLossError(prefix_ + "header checksum mismatch (bytes 0.." + std::to_string(header_end) +
                         ": stored " + Hex32(header_crc) + ", computed " + Hex32(header_crc_computed) +
                         "): file is corrupt");
  }
  Status header_status = ParseHeader(bytes.substr(kPreambleBytes, header_bytes), info);
  if (!header_status.ok()) return header_status.WithPrefix(name_);
  first_frame_offset_ = header_end + kCrcBytes;
  Rewind();
  return Status::Ok();
}

void BodyStreamDecoder::Rewind() {
  offset_ = first_frame_offset_;
  next_frame_ = 0;
  previous_timestamp_us_.reset();
}

std::size_t BodyStreamDecoder::MaxFramesInBytes() const {
  return static_cast<std::size_t>(
      std::min<std::uint64_t>(frame_count_, (bytes_.size() - offset_) / kMinFrameBytes));
}

Status BodyStreamDecoder::Truncated(const std::string& where) const {
  return OutOfRangeError(prefix_ + "truncated at byte " + std::to_string(bytes_.size()) + " in " + where);
}

StatusOr<bool> BodyStreamDecoder::Next(BodyFrame* frame) {
  if (next_frame_ == frame_count_) {
    KINMOCAP_RETURN_IF_ERROR(CheckEnd());
    return false;
  }
  const auto* const data = reinterpret_cast<const unsigned char*>(bytes_.data());
  const std::size_t size = bytes_.size();
  const std::string where =
      FrameLabel(static_cast<std::size_t>(next_frame_), static_cast<std::size_t>(frame_count_));
  const std::size_t record = offset_;
  if (size - offset_ < kFrameFixedBytes) return Truncated(where);
  const std::int64_t timestamp_us = LoadLe<std::int64_t>(data + offset_);
  const std::uint32_t body_count = LoadLe<std::uint32_t>(data + offset_ + 8);
  if (body_count > static_cast<std::uint32_t>(kBodyStreamMaxBodiesPerFrame)) {
    return DataLossError(prefix_ + where + " (byte " + std::to_string(record) + "): body count " +
                         std::to_string(body_count) + " is more than 32: file is corrupt");
  }
  const std::size_t record_bytes = kFrameFixedBytes + body_count * kBodyStreamBodyBytes;
  if (size - offset_ < record_bytes + kCrcBytes) return Truncated(where);
  const std::uint32_t crc = LoadLe<std::uint32_t>(data + offset_ + record_bytes);
  const std::uint32_t crc_computed = Crc32Bytes(data + offset_, record_bytes);
  if (crc != crc_computed) {
    return DataLossError(prefix_ + where + " (bytes " + std::to_string(record) + ".." +
                         std::to_string(record + record_bytes + kCrcBytes) + "): checksum mismatch (stored " +
                         Hex32(crc) + ", computed " + Hex32(crc_computed) + "): file is corrupt");
  }
  if (previous_timestamp_us_ && timestamp_us < *previous_timestamp_us_) {
    return InvalidArgumentError(prefix_ + where + " (byte " + std::to_string(record) +
                                "): device timestamp " + std::to_string(timestamp_us) +
                                " us is before the previous frame's " +
                                std::to_string(*previous_timestamp_us_) + " us");
  }

  frame->device_index = 0;
  frame->device_timestamp = std::chrono::microseconds(timestamp_us);
  frame->bodies.resize(body_count);
  const unsigned char* p = data + offset_ + kFrameFixedBytes;
  for (std::uint32_t b = 0; b < body_count; ++b) {
    if (const auto error = internal::DecodeBody(p, &frame->bodies[b])) {
      return InvalidArgumentError(prefix_ + where + " (byte " +
                                  std::to_string(p + error->byte_in_body - data) + "): body " +
                                  std::to_string(b) + " " + error->message);
    }
    p += kBodyStreamBodyBytes;
  }
  offset_ += record_bytes + kCrcBytes;
  previous_timestamp_us_ = timestamp_us;
  ++next_frame_;
  return true;
}

Status BodyStreamDecoder::CheckEnd() const {
  const std::size_t size = bytes_.size();
  if (size - offset_ < kEndMarker.size()) {
    return Truncated("the end marker after frame " + std::to_string(frame_count_) + " of " +
                     std::to_string(frame_count_));
  }
  if (bytes_.substr(offset_, kEndMarker.size()) != kEndMarker) {
    return DataLossError(prefix_ + "expected the end marker 'KMBE' at byte " + std::to_string(offset_) +
                         " after " + std::to_string(frame_count_) + " frames, found '" +
                         PrintableMagic(bytes_.substr(offset_)) + "': frame count or file is corrupt");
  }
  const std::size_t end = offset_ + kEndMarker.size();
  if (end != size) {
    return DataLossError(prefix_ + std::to_string(size - end) +
                         " unexpected bytes after the end marker (byte " + std::to_string(end) + ")");
  }
  return Status::Ok();
}

}  // namespace internal

StatusOr<DeviceStream> ParseBodyStream(std::string_view bytes, std::string_view name_for_errors) {
  DeviceStream stream;
  internal::BodyStreamDecoder decoder;
  KINMOCAP_RETURN_IF_ERROR(decoder.Open(bytes, name_for_errors, &stream.info));
  // Never reserve more than the remaining bytes can hold.
  stream.frames.reserve(decoder.MaxFramesInBytes());
  while (true) {
    BodyFrame& frame = stream.frames.emplace_back();
    KINMOCAP_ASSIGN_OR_RETURN(const bool more, decoder.Next(&frame));
    if (!more) break;
  }
  stream.frames.pop_back();
  return stream;
}

Status WriteBodyStream(const std::filesystem::path& path, const DeviceStream& stream) {
  Status valid = ValidateBodyStream(stream);
  if (!valid.ok()) return valid.WithPrefix("cannot write " + path.string());
  return WriteFileAtomically(path, SerializeBodyStream(stream));
}

StatusOr<DeviceStream> ReadBodyStream(const std::filesystem::path& path) {
  KINMOCAP_ASSIGN_OR_RETURN(const MappedFile file, MappedFile::Open(path));
  return ParseBodyStream(file.bytes(), path.string());
}

StatusOr<std::unique_ptr<BodyStreamReader>> BodyStreamReader::Open(const std::filesystem::path& path) {
  std::unique_ptr<BodyStreamReader> reader(new BodyStreamReader());
  KINMOCAP_ASSIGN_OR_RETURN(reader->file_, MappedFile::Open(path, MappedFile::Access::kSequential));
  KINMOCAP_RETURN_IF_ERROR(reader->decoder_.Open(reader->file_.bytes(), path.string(), &reader->info_));
  return reader;
}

StatusOr<bool> BodyStreamReader::Next(BodyFrame* frame) {
  KINMOCAP_ASSIGN_OR_RETURN(const bool more, decoder_.Next(frame));
  // Release what was read every 4 MB, so the resident memory stays that of a few frames.
  if (decoder_.offset() >= released_ + (std::size_t{4} << 20) || !more) {
    file_.DropRange(released_, decoder_.offset());
    released_ = decoder_.offset();
  }
  return more;
}

Status BodyStreamReader::Rewind() {
  decoder_.Rewind();
  released_ = 0;
  return Status::Ok();
}

}  // namespace kinmocap
