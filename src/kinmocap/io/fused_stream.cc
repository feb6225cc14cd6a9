#include "kinmocap/io/fused_stream.h"

#include "kinmocap/camera/stream_sanitizer.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace kinmocap {
namespace {

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;

constexpr std::string_view kFormatName = "kinmocap fused stream";

// ----------------------------------------------------------------------------- writing.
// The writers format through raw pointers into a reused buffer that is flushed in chunks
// (to the file, or to the returned string): a 10-minute session is ~50 MB of text and this
// runs inside `fuse`'s 500x-real-time budget.
constexpr std::size_t kChunkBytes = 1 << 20;
constexpr std::size_t kMaxNumberBytes = 26;       // "-9000000000000000" + "." + 7 decimals, or to_chars
constexpr std::size_t kMaxBodyJsonBytes = 20000;  // 32 joints x ~430 bytes at most, plus keys
constexpr std::size_t kMaxFramePrefixBytes = 256;
constexpr std::size_t kMaxCsvRowBytes = 8192;  // 32 joints x ~135 bytes at most, plus ids

// Growable buffer written through pointers: Room(n) guarantees n writable bytes at the end,
// SetEnd(p) commits up to p.
class TextBuffer {
 public:
  char* Room(std::size_t n) {
    if (data_.size() - size_ < n) data_.resize(std::max(2 * data_.size(), size_ + n));
    return data_.data() + size_;
  }
  void SetEnd(char* end) { size_ = static_cast<std::size_t>(end - data_.data()); }
  void Append(std::string_view text) {
    char* p = Room(text.size());
    std::memcpy(p, text.data(), text.size());
    SetEnd(p + text.size());
  }
  std::string_view View() const { return {data_.data(), size_}; }
  std::size_t size() const { return size_; }
  void Clear() { size_ = 0; }

 private:
  std::vector<char> data_;
  std::size_t size_ = 0;
};

char* Put(char* p, std::string_view text) {
  std::memcpy(p, text.data(), text.size());
  return p + text.size();
}

char* PutInt(char* p, std::int64_t value) { return std::to_chars(p, p + 24, value).ptr; }

// Decimal digits written after the point (trailing zeros dropped): positions and sigma to
// 0.001 mm (float resolution at 4 m is 0.0002 mm), quaternion components to 1e-7.
constexpr int kMillimetreDecimals = 3;
constexpr int kQuaternionDecimals = 7;

constexpr std::int64_t PowerOfTen(int exponent) { return exponent == 0 ? 1 : 10 * PowerOfTen(exponent - 1); }

// `value` rounded to kDecimals decimals (half to even), e.g. 2500.25, -0.5, 12; `non_finite`
// for NaN/inf. Integer arithmetic: std::to_chars for floats is several times slower.
template <int kDecimals>
char* PutFixed(char* p, float value, std::string_view non_finite) {
  if (!std::isfinite(value)) return Put(p, non_finite);
  constexpr std::int64_t kScale = PowerOfTen(kDecimals);
  const double scaled =
      std::nearbyint(static_cast<double>(value) * static_cast<double>(kScale));  // exact product
  if (std::abs(scaled) >= 9e15) {  // beyond int64 fixed point: not a real coordinate, but stay correct
    return std::to_chars(p, p + kMaxNumberBytes, value).ptr;
  }
  const auto n = static_cast<std::int64_t>(scaled);
  const std::uint64_t magnitude = n < 0 ? static_cast<std::uint64_t>(-n) : static_cast<std::uint64_t>(n);
  if (n < 0) *p++ = '-';
  p = std::to_chars(p, p + 20, magnitude / kScale).ptr;
  std::uint64_t fraction = magnitude % kScale;
  if (fraction == 0) return p;
  int digits = kDecimals;
  while (fraction % 10 == 0) {
    fraction /= 10;
    --digits;
  }
  *p++ = '.';
  for (int i = digits - 1; i >= 0; --i) {
    p[i] = static_cast<char>('0' + fraction % 10);
    fraction /= 10;
  }
  return p + digits;
}

char* PutMm(char* p, float value, std::string_view non_finite) {
  return PutFixed<kMillimetreDecimals>(p, value, non_finite);
}
char* PutQuaternion(char* p, float value, std::string_view non_finite) {
  return PutFixed<kQuaternionDecimals>(p, value, non_finite);
}

char* PutDeviceList(char* p, std::uint32_t mask) {
  *p++ = '[';
  bool first = true;
  for (int d = 0; d < kMaxDevices; ++d) {
    if (((mask >> d) & 1u) == 0) continue;
    if (!first) *p++ = ',';
    first = false;
    p = PutInt(p, d);
  }
  *p++ = ']';
  return p;
}

// "[item0,item1,...,item31]" with put(p, j) writing item j.
template <typename PutItem>
char* PutJointArray(char* p, PutItem put) {
  *p++ = '[';
  for (int j = 0; j < kNumJoints; ++j) {
    if (j > 0) *p++ = ',';
    p = put(p, j);
  }
  *p++ = ']';
  return p;
}

// The confidence a joint is written with: never >= LOW without a finite position (a NaN from a
// degenerate fusion is written as NONE, so no reader sees a confident null).
bool HasFinitePosition(const FusedJoint& joint) { return joint.position_mm.allFinite(); }
Confidence WrittenConfidence(const FusedJoint& joint) {
  return HasFinitePosition(joint) ? joint.confidence : Confidence::kNone;
}

char* PutBody(char* p, const FusedBody& body) {
  const auto& joints = body.joints;
  p = Put(p, "{\"person_id\":");
  p = PutInt(p, body.person_id);
  p = Put(p, ",\"position_mm\":");
  p = PutJointArray(p, [&](char* q, int j) {
    const Eigen::Vector3f& v = joints[j].position_mm;
    *q++ = '[';
    q = PutMm(q, v.x(), "null");
    *q++ = ',';
    q = PutMm(q, v.y(), "null");
    *q++ = ',';
    q = PutMm(q, v.z(), "null");
    *q++ = ']';
    return q;
  });
  p = Put(p, ",\"orientation_wxyz\":");
  p = PutJointArray(p, [&](char* q, int j) {
    const Eigen::Quaternionf& r = joints[j].orientation;
    *q++ = '[';
    q = PutQuaternion(q, r.w(), "null");
    *q++ = ',';
    q = PutQuaternion(q, r.x(), "null");
    *q++ = ',';
    q = PutQuaternion(q, r.y(), "null");
    *q++ = ',';
    q = PutQuaternion(q, r.z(), "null");
    *q++ = ']';
    return q;
  });
  p = Put(p, ",\"confidence\":");
  p = PutJointArray(
      p, [&](char* q, int j) { return PutInt(q, static_cast<int>(WrittenConfidence(joints[j]))); });
  p = Put(p, ",\"contributing_devices\":");
  p = PutJointArray(p, [&](char* q, int j) { return PutDeviceList(q, joints[j].contributing_devices); });
  p = Put(p, ",\"rejected_devices\":");
  p = PutJointArray(p, [&](char* q, int j) { return PutDeviceList(q, joints[j].rejected_devices); });
  p = Put(p, ",\"sigma_mm\":");
  p = PutJointArray(p, [&](char* q, int j) { return PutMm(q, joints[j].sigma_mm, "null"); });
  p = Put(p, ",\"predicted\":");
  p = PutJointArray(p, [&](char* q, int j) { return Put(q, joints[j].predicted ? "true" : "false"); });
  *p++ = '}';
  return p;
}

std::string HeaderLine(const std::vector<std::string>& device_serials, std::size_t frame_count) {
  OrderedJson header;
  header["format"] = kFormatName;
  header["format_version"] = kFusedStreamFormatVersion;
  header["frame"] = "master_color";
  header["units"] = "mm";
  header["axes"] = "+X right, +Y down, +Z forward";
  header["quaternion_order"] = "w,x,y,z";
  header["timestamps"] = "synchronized set time on the master device clock, us";
  header["confidence_levels"] = "0 NONE, 1 LOW, 2 MEDIUM, 3 HIGH";
  OrderedJson names = OrderedJson::array();
  for (JointId joint : AllJoints()) names.push_back(std::string(JointName(joint)));
  header["joint_names"] = std::move(names);
  header["device_serials"] = device_serials;
  header["frame_count"] = frame_count;
  return header.dump(-1, ' ', false, OrderedJson::error_handler_t::replace);
}

// ----------------------------------------------------------------------------- reading.
// nlohmann's DOM parser, except that every non-integer number is converted from its text
// straight to the nearest float (std::from_chars) and stored as that float's exact double:
// text -> double -> float could round twice and miss the float that was written.
class FloatExactDomParser : public nlohmann::detail::json_sax_dom_parser<Json> {
 public:
  using Base = nlohmann::detail::json_sax_dom_parser<Json>;
  using Base::Base;

  bool number_float(Json::number_float_t value, const Json::string_t& text) {
    float nearest = 0.0f;
    const auto result = std::from_chars(text.data(), text.data() + text.size(), nearest);
    if (result.ec == std::errc() && result.ptr == text.data() + text.size()) value = nearest;
    return Base::number_float(value, text);
  }
};

Json ParseLine(std::string_view line) {
  Json value;
  FloatExactDomParser parser(value);  // throws Json::parse_error on malformed input
  Json::sax_parse(line, &parser);
  return value;
}

class LineReader {
 public:
  LineReader(std::string_view name, std::size_t line, int num_devices)
      : prefix_(std::string(name) + ":" + std::to_string(line) + ": "), num_devices_(num_devices) {}

  Status Error(const std::string& path, const std::string& what) const {
    return InvalidArgumentError(prefix_ + path + ": " + what);
  }

  // A number, or null for NaN.
  static bool ToFloat(const Json& value, float* out) {
    if (value.is_null()) {
      *out = std::numeric_limits<float>::quiet_NaN();
      return true;
    }
    if (!value.is_number()) return false;
    *out = value.get<float>();
    return true;
  }

  const Json* JointArray(const Json& object,
                         const std::string& path,
                         const std::string& key,
                         const std::string& expected,
                         Status* status) const {
    const auto it = object.find(key);
    if (it == object.end()) {
      *status = Error(path + "." + key, "missing");
      return nullptr;
    }
    if (!it->is_array() || it->size() != static_cast<std::size_t>(kNumJoints)) {
      const std::string got = it->is_array() ? std::to_string(it->size()) + " values" : "not an array";
      *status = Error(path + "." + key, "expected 32 " + expected + " (one per joint), got " + got);
      return nullptr;
    }
    return &*it;
  }

  Status ReadDeviceMask(const Json& value, const std::string& path, std::uint32_t* mask) const {
    if (!value.is_array()) return Error(path, "expected an array of device indices");
    *mask = 0;
    for (const Json& index : value) {
      if (!index.is_number_integer() || index.get<std::int64_t>() < 0 ||
          index.get<std::int64_t>() >= num_devices_) {
        return Error(path,
                     "expected device indices 0.." + std::to_string(num_devices_ - 1) +
                         " (device_serials), got " + index.dump());
      }
      *mask |= 1u << index.get<int>();
    }
    return Status::Ok();
  }

  Status ReadBody(const Json& object, const std::string& path, FusedBody* body) const {
    if (!object.is_object()) return Error(path, "expected an object");
    const auto person = object.find("person_id");
    if (person == object.end()) return Error(path + ".person_id", "missing");
    if (!person->is_number_unsigned() ||
        person->get<std::uint64_t>() > std::numeric_limits<std::uint32_t>::max()) {
      return Error(path + ".person_id", "expected an integer 0..4294967295");
    }
    body->person_id = person->get<std::uint32_t>();

    Status status;
    const Json* positions = JointArray(object, path, "position_mm", "[x, y, z]", &status);
    if (!positions) return status;
    const Json* orientations = JointArray(object, path, "orientation_wxyz", "[w, x, y, z]", &status);
    if (!orientations) return status;
    const Json* confidences = JointArray(object, path, "confidence", "integers 0..3", &status);
    if (!confidences) return status;
    const Json* contributing = JointArray(object, path, "contributing_devices", "device lists", &status);
    if (!contributing) return status;
    const Json* rejected = JointArray(object, path, "rejected_devices", "device lists", &status);
    if (!rejected) return status;
    const Json* sigmas = JointArray(object, path, "sigma_mm", "numbers", &status);
    if (!sigmas) return status;
    const Json* predicted = JointArray(object, path, "predicted", "booleans", &status);
    if (!predicted) return status;

    for (int j = 0; j < kNumJoints; ++j) {
      FusedJoint& joint = body->joints[j];
      const std::string index = "[" + std::to_string(j) + "]";
      const Json& p = (*positions)[j];
      float v[4];
      if (!p.is_array() || p.size() != 3 || !ToFloat(p[0], &v[0]) || !ToFloat(p[1], &v[1]) ||
          !ToFloat(p[2], &v[2])) {
        return Error(path + ".position_mm" + index, "expected [x, y, z] numbers");
      }
      joint.position_mm = Eigen::Vector3f(v[0], v[1], v[2]);
      const Json& q = (*orientations)[j];
      if (!q.is_array() || q.size() != 4 || !ToFloat(q[0], &v[0]) || !ToFloat(q[1], &v[1]) ||
          !ToFloat(q[2], &v[2]) || !ToFloat(q[3], &v[3])) {
        return Error(path + ".orientation_wxyz" + index, "expected [w, x, y, z] numbers");
      }
      joint.orientation = Eigen::Quaternionf(v[0], v[1], v[2], v[3]);
      const Json& c = (*confidences)[j];
      if (!c.is_number_integer() || c.get<std::int64_t>() < 0 || c.get<std::int64_t>() > 3) {
        return Error(path + ".confidence" + index, "expected an integer 0..3, got " + c.dump());
      }
      joint.confidence = static_cast<Confidence>(c.get<int>());
      KINMOCAP_RETURN_IF_ERROR(ReadDeviceMask(
          (*contributing)[j], path + ".contributing_devices" + index, &joint.contributing_devices));
      KINMOCAP_RETURN_IF_ERROR(
          ReadDeviceMask((*rejected)[j], path + ".rejected_devices" + index, &joint.rejected_devices));
      if (!ToFloat((*sigmas)[j], &joint.sigma_mm) || joint.sigma_mm < 0) {
        return Error(path + ".sigma_mm" + index, "expected a non-negative number");
      }
      const Json& flag = (*predicted)[j];
      if (!flag.is_boolean()) return Error(path + ".predicted" + index, "expected true or false");
      joint.predicted = flag.get<bool>();
    }
    return Status::Ok();
  }

  Status ReadFrame(const Json& line, FusedFrame* frame) const {
    if (!line.is_object()) return InvalidArgumentError(prefix_ + "expected a JSON object (one frame)");
    const auto timestamp = line.find("timestamp_us");
    if (timestamp == line.end()) return Error("timestamp_us", "missing");
    if (!timestamp->is_number_integer() ||
        (timestamp->is_number_unsigned() &&
         timestamp->get<std::uint64_t>() >
             static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))) {
      return Error("timestamp_us", "expected an integer (us)");
    }
    frame->timestamp = std::chrono::microseconds(timestamp->get<std::int64_t>());
    const auto present = line.find("devices_present");
    if (present == line.end()) return Error("devices_present", "missing");
    KINMOCAP_RETURN_IF_ERROR(ReadDeviceMask(*present, "devices_present", &frame->devices_present));
    const auto bodies = line.find("bodies");
    if (bodies == line.end()) return Error("bodies", "missing");
    if (!bodies->is_array()) return Error("bodies", "expected an array");
    frame->bodies.resize(bodies->size());
    for (std::size_t b = 0; b < bodies->size(); ++b) {
      KINMOCAP_RETURN_IF_ERROR(
          ReadBody((*bodies)[b], "bodies[" + std::to_string(b) + "]", &frame->bodies[b]));
    }
    return Status::Ok();
  }

  const std::string& prefix() const { return prefix_; }

 private:
  std::string prefix_;
  int num_devices_ = 0;
};

Status ReadHeader(const Json& header,
                  std::string_view name,
                  FusedSession* session,
                  std::optional<std::uint64_t>* frame_count) {
  const LineReader reader(name, 1, 0);
  if (!header.is_object()) return InvalidArgumentError(reader.prefix() + "expected the header object");
  const auto format = header.find("format");
  if (format == header.end() || !format->is_string() || format->get<std::string>() != kFormatName) {
    return InvalidArgumentError(reader.prefix() + "not a kinmocap fused stream (format must be \"" +
                                std::string(kFormatName) + "\")");
  }
  const auto version = header.find("format_version");
  if (version == header.end() || !version->is_number_integer()) {
    return reader.Error("format_version", "expected an integer");
  }
  if (version->get<std::int64_t>() != kFusedStreamFormatVersion) {
    return UnimplementedError(reader.prefix() + "format_version: version " + version->dump() +
                              " is not supported (this build reads version 1)");
  }
  const auto frame = header.find("frame");
  if (frame == header.end() || *frame != "master_color")
    return reader.Error("frame", "expected \"master_color\"");
  const auto units = header.find("units");
  if (units == header.end() || *units != "mm") return reader.Error("units", "expected \"mm\"");

  const auto names = header.find("joint_names");
  if (names == header.end()) return reader.Error("joint_names", "missing");
  if (!names->is_array() || names->size() != static_cast<std::size_t>(kNumJoints)) {
    return reader.Error("joint_names",
                        "expected the 32 Azure Kinect joint names in SDK order, got " +
                            (names->is_array() ? std::to_string(names->size()) + " names" : names->dump()));
  }
  for (int j = 0; j < kNumJoints; ++j) {
    const std::string expected(JointName(JointFromIndex(j)));
    if ((*names)[j] != expected) {
      return reader.Error("joint_names[" + std::to_string(j) + "]",
                          "expected " + expected + ", got " + (*names)[j].dump());
    }
  }

  const auto serials = header.find("device_serials");
  if (serials == header.end()) return reader.Error("device_serials", "missing");
  if (!serials->is_array() || serials->size() > static_cast<std::size_t>(kMaxDevices)) {
    return reader.Error("device_serials", "expected an array of at most 32 strings");
  }
  for (const Json& serial : *serials) {
    if (!serial.is_string()) return reader.Error("device_serials", "expected an array of strings");
    session->device_serials.push_back(serial.get<std::string>());
  }
  if (const auto count = header.find("frame_count"); count != header.end()) {
    if (!count->is_number_unsigned()) return reader.Error("frame_count", "expected a non-negative integer");
    *frame_count = count->get<std::uint64_t>();
  }
  return Status::Ok();
}

// One frame's line of the fused stream.
void AppendFrameJson(const FusedFrame& frame, TextBuffer* buffer) {
  char* p = buffer->Room(kMaxFramePrefixBytes);
  p = Put(p, "{\"timestamp_us\":");
  p = PutInt(p, frame.timestamp.count());
  p = Put(p, ",\"devices_present\":");
  p = PutDeviceList(p, frame.devices_present);
  p = Put(p, ",\"bodies\":[");
  buffer->SetEnd(p);
  for (std::size_t b = 0; b < frame.bodies.size(); ++b) {
    p = buffer->Room(kMaxBodyJsonBytes + 1);
    if (b > 0) *p++ = ',';
    buffer->SetEnd(PutBody(p, frame.bodies[b]));
  }
  buffer->Append("]}\n");
}

// The fused CSV's comment line and header row.
void AppendCsvHeader(const FusedCsvOptions& options, TextBuffer* buffer) {
  if (options.include_comment_line) {
    buffer->Append(
        "# kinmocap fused CSV v1; one row per synchronized set and person; positions mm in the master colour "
        "camera frame (+X right, +Y down, +Z forward); timestamp_us: set time on the master device clock "
        "(us); "
        "NAME_c: confidence 0 NONE, 1 LOW, 2 MEDIUM, 3 HIGH (x, y, z empty when NONE); quaternion order "
        "w,x,y,z");
    buffer->Append(options.include_orientation ? " (NAME_qw, NAME_qx, NAME_qy, NAME_qz)\n"
                                               : " (orientations are in the fused JSONL stream)\n");
  }
  buffer->Append("timestamp_us,person_id");
  for (JointId joint : AllJoints()) {
    const std::string name(JointName(joint));
    buffer->Append("," + name + "_x," + name + "_y," + name + "_z," + name + "_c");
    if (options.include_orientation)
      buffer->Append("," + name + "_qw," + name + "_qx," + name + "_qy," + name + "_qz");
  }
  buffer->Append("\n");
}

// One frame's rows of the fused CSV (one per body; a frame without bodies gives one empty row).
void AppendCsvRows(const FusedFrame& frame, const FusedCsvOptions& options, TextBuffer* buffer) {
  const std::string_view none_joint = options.include_orientation ? ",,,,0,,,," : ",,,,0";
  const auto put_row = [&](std::chrono::microseconds timestamp, const FusedBody* body) {
    char* p = buffer->Room(kMaxCsvRowBytes);
    p = PutInt(p, timestamp.count());
    *p++ = ',';
    if (body) p = PutInt(p, body->person_id);
    for (int j = 0; j < kNumJoints; ++j) {
      const FusedJoint* joint = body ? &body->joints[j] : nullptr;
      if (joint == nullptr || WrittenConfidence(*joint) == Confidence::kNone) {
        p = Put(p, none_joint);
        continue;
      }
      *p++ = ',';
      p = PutMm(p, joint->position_mm.x(), "");
      *p++ = ',';
      p = PutMm(p, joint->position_mm.y(), "");
      *p++ = ',';
      p = PutMm(p, joint->position_mm.z(), "");
      *p++ = ',';
      p = PutInt(p, static_cast<int>(joint->confidence));
      if (options.include_orientation) {
        const Eigen::Quaternionf& q = joint->orientation;
        for (float v : {q.w(), q.x(), q.y(), q.z()}) {
          *p++ = ',';
          p = PutQuaternion(p, v, "");
        }
      }
    }
    *p++ = '\n';
    buffer->SetEnd(p);
  };
  if (frame.bodies.empty()) put_row(frame.timestamp, nullptr);
  for (const FusedBody& body : frame.bodies) put_row(frame.timestamp, &body);
}

// ValidateFusedSession's rules for frame number `f` of a session with `num_devices` serials.
Status ValidateFusedFrame(const FusedFrame& frame, std::size_t f, std::size_t num_devices) {
  const std::uint32_t allowed = num_devices >= 32 ? 0xFFFFFFFFu : ((1u << num_devices) - 1u);
  const auto outside = [&](std::uint32_t mask) { return (mask & ~allowed) != 0; };
  const std::string where = "frame " + std::to_string(f);
  if (outside(frame.devices_present)) {
    return InvalidArgumentError(where + ": devices_present names a device beyond the " +
                                std::to_string(num_devices) + " device serials");
  }
  for (std::size_t b = 0; b < frame.bodies.size(); ++b) {
    for (int j = 0; j < kNumJoints; ++j) {
      const FusedJoint& joint = frame.bodies[b].joints[j];
      if (static_cast<int>(joint.confidence) < kNumConfidenceLevels && !outside(joint.contributing_devices) &&
          !outside(joint.rejected_devices)) {
        continue;
      }
      const std::string label =
          where + " body " + std::to_string(b) + " joint " + std::string(JointName(JointFromIndex(j)));
      if (static_cast<int>(joint.confidence) >= kNumConfidenceLevels) {
        return InvalidArgumentError(label + ": confidence " +
                                    std::to_string(static_cast<int>(joint.confidence)) + " not in 0..3");
      }
      return InvalidArgumentError(label + ": device mask names a device beyond the " +
                                  std::to_string(num_devices) + " device serials");
    }
  }
  return Status::Ok();
}

}  // namespace

namespace internal {

Status FormatFusedJsonLines(const FusedSession& session,
                            const std::function<Status(std::string_view)>& flush) {
  TextBuffer buffer;
  buffer.Append(HeaderLine(session.device_serials, session.frames.size()));
  buffer.Append("\n");
  for (const FusedFrame& frame : session.frames) {
    AppendFrameJson(frame, &buffer);
    if (buffer.size() >= kChunkBytes) {
      KINMOCAP_RETURN_IF_ERROR(flush(buffer.View()));
      buffer.Clear();
    }
  }
  return flush(buffer.View());
}

Status FormatFusedCsv(const FusedSession& session,
                      const FusedCsvOptions& options,
                      const std::function<Status(std::string_view)>& flush) {
  options.Check();
  TextBuffer buffer;
  AppendCsvHeader(options, &buffer);
  for (const FusedFrame& frame : session.frames) {
    AppendCsvRows(frame, options, &buffer);
    if (buffer.size() >= kChunkBytes) {
      KINMOCAP_RETURN_IF_ERROR(flush(buffer.View()));
      buffer.Clear();
    }
  }
  return flush(buffer.View());
}

}  // namespace internal

Status ValidateFusedSession(const FusedSession& session) {
  const std::size_t num_devices = session.device_serials.size();
  if (num_devices > static_cast<std::size_t>(kMaxDevices)) {
    return InvalidArgumentError(std::to_string(num_devices) + " devices, at most 32");
  }
  for (std::size_t f = 0; f < session.frames.size(); ++f) {
    KINMOCAP_RETURN_IF_ERROR(ValidateFusedFrame(session.frames[f], f, num_devices));
  }
  return Status::Ok();
}

std::string FusedSessionToJsonLines(const FusedSession& session) {
  std::string out;
  std::size_t bodies = 0;
  for (const FusedFrame& frame : session.frames) bodies += frame.bodies.size();
  out.reserve(1024 + session.frames.size() * 64 + bodies * 3200);  // typical sizes; grows if needed
  const Status status = internal::FormatFusedJsonLines(session, [&](std::string_view chunk) {
    out.append(chunk);
    return Status::Ok();
  });
  (void)status;  // the string sink never fails
  return out;
}

namespace {

// Count and first occurrence of one kind of drop (as camera/stream_sanitizer.cc).
struct Finding {
  std::int64_t count = 0;
  std::string first;
  void Add(const std::string& where) {
    if (count++ == 0) first = where;
  }
  void Report(const std::string& name,
              const std::string& what,
              const std::string& unit,
              const std::string& action,
              std::vector<std::string>* lines) const {
    if (count == 0) return;
    lines->push_back(name + ": " + what + ": " + std::to_string(count) + " " + unit +
                     (count == 1 ? "" : "s") + " " + action + " (first: " + first + ")");
  }
};

// What the impossible-frame rules need of one frame (kept while the frame itself is not).
struct FrameFacts {
  std::int64_t timestamp_us = 0;
  std::size_t line = 0;
  std::vector<std::string> null_positions;  // ", person P, JOINT" of each confident joint without a position
};

FrameFacts FactsOf(const FusedFrame& frame, std::size_t line) {
  FrameFacts facts{frame.timestamp.count(), line, {}};
  for (const FusedBody& body : frame.bodies) {
    for (int j = 0; j < kNumJoints; ++j) {
      const FusedJoint& joint = body.joints[j];
      if (joint.confidence != Confidence::kNone && !joint.position_mm.allFinite()) {
        facts.null_positions.push_back(", person " + std::to_string(body.person_id) + ", " +
                                       std::string(JointName(JointFromIndex(j))));
      }
    }
  }
  return facts;
}

// Which frames to keep: frames with negative or non-increasing timestamps are dropped (the fewest, as
// KeepStrictlyIncreasing), and the warnings (one line per kind) name the first of each. Strict: an error
// instead.
StatusOr<std::vector<bool>> DecideKeptFrames(std::string_view name_for_errors,
                                             const FusedStreamReadOptions& options,
                                             const std::vector<FrameFacts>& frames,
                                             std::vector<std::string>* warnings) {
  const std::string name(name_for_errors);
  const auto where = [&](std::size_t f) {
    return "frame " + std::to_string(f) + " (line " + std::to_string(frames[f].line) + ") at " +
           std::to_string(frames[f].timestamp_us) + " us";
  };
  Finding negative, backwards, no_position;
  std::vector<std::size_t> candidates;  // frames with timestamp >= 0
  std::vector<std::int64_t> timestamps;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    if (frames[f].timestamp_us < 0) {
      negative.Add(where(f));
      continue;
    }
    candidates.push_back(f);
    timestamps.push_back(frames[f].timestamp_us);
  }
  const std::vector<bool> keep_candidate = KeepStrictlyIncreasing(timestamps);
  std::vector<bool> keep(frames.size(), false);
  std::optional<std::size_t> last_kept;
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const std::size_t f = candidates[k];
    if (!keep_candidate[k]) {
      backwards.Add(where(f) + (last_kept
                                    ? ", after " + std::to_string(frames[*last_kept].timestamp_us) + " us"
                                    : std::string()));
      continue;
    }
    keep[f] = true;
    last_kept = f;
    for (const std::string& joint : frames[f].null_positions) no_position.Add(where(f) + joint);
  }
  std::vector<std::string> lines;
  negative.Report(name, "negative timestamps", "frame", "dropped", &lines);
  backwards.Report(name, "timestamps not increasing", "frame", "dropped", &lines);
  no_position.Report(
      name, "joints with a confidence but a null position", "joint sample", "set to NONE", &lines);
  if (lines.empty()) return keep;
  if (options.strict) {
    std::string message = name + ": impossible frames (strict)";
    for (std::size_t i = 0; i < lines.size(); ++i)
      message += (i == 0 ? ": " : "; ") + lines[i].substr(name.size() + 2);
    return InvalidArgumentError(message);
  }
  if (warnings != nullptr) warnings->insert(warnings->end(), lines.begin(), lines.end());
  return keep;
}

// A joint without a position is NONE, whatever its confidence said.
void DemoteNullPositions(FusedFrame* frame) {
  for (FusedBody& body : frame->bodies) {
    for (FusedJoint& joint : body.joints) {
      if (!joint.position_mm.allFinite()) joint.confidence = Confidence::kNone;
    }
  }
}

// The lines of a fused stream, one at a time ('\n' ends a line, a trailing '\r' is dropped), from a text
// in memory or a file read in blocks. Blank lines are skipped.
class LineSource {
 public:
  explicit LineSource(std::string_view text) : text_(text) {}
  explicit LineSource(std::FILE* file) : file_(file) {}

  // The next non-blank line and its 1-based number; false at the end. kUnavailable on a read error.
  StatusOr<bool> Next(std::string_view* line, std::size_t* number) {
    while (true) {
      KINMOCAP_ASSIGN_OR_RETURN(const bool more, NextRaw(line));
      if (!more) return false;
      ++line_number_;
      if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
      if (line->find_first_not_of(" \t") == std::string_view::npos) continue;
      *number = line_number_;
      return true;
    }
  }
  std::size_t text_size() const { return text_.size(); }

 private:
  StatusOr<bool> NextRaw(std::string_view* line) {
    if (file_ == nullptr) {
      if (position_ >= text_.size()) return false;
      std::size_t end = text_.find('\n', position_);
      if (end == std::string_view::npos) end = text_.size();
      *line = text_.substr(position_, end - position_);
      position_ = end + 1;
      return true;
    }
    buffer_.clear();
    int c = 0;
    while ((c = std::getc(file_)) != EOF && c != '\n') buffer_.push_back(static_cast<char>(c));
    if (std::ferror(file_)) return UnavailableError("read error");
    if (c == EOF && buffer_.empty()) return false;
    *line = buffer_;
    return true;
  }

  std::string_view text_;
  std::size_t position_ = 0;
  std::FILE* file_ = nullptr;
  std::string buffer_;
  std::size_t line_number_ = 0;
};

// Reads the header line and then hands every frame (parsed and checked) with its line number to
// `on_frame`; then checks the header's frame_count.
Status ReadFusedLines(LineSource* source,
                      std::string_view name_for_errors,
                      FusedSession* header,
                      const std::function<Status(FusedFrame&&, std::size_t)>& on_frame) {
  std::optional<std::uint64_t> frame_count;
  bool have_header = false;
  std::size_t frames = 0;
  std::string_view line;
  std::size_t line_number = 0;
  while (true) {
    StatusOr<bool> more = source->Next(&line, &line_number);
    if (!more.ok()) return more.status().WithPrefix(std::string(name_for_errors));
    if (!*more) break;
    const LineReader reader(name_for_errors, line_number, static_cast<int>(header->device_serials.size()));
    Json value;
    try {
      value = ParseLine(line);
    } catch (const Json::exception& e) {
      return InvalidArgumentError(reader.prefix() + "invalid JSON: " + e.what());
    }
    if (!have_header) {
      if (line_number != 1) {
        return InvalidArgumentError(reader.prefix() + "the header must be on line 1");
      }
      KINMOCAP_RETURN_IF_ERROR(ReadHeader(value, name_for_errors, header, &frame_count));
      have_header = true;
      if (frame_count && source->text_size() > 0) {
        header->frames.reserve(
            static_cast<std::size_t>(std::min<std::uint64_t>(*frame_count, source->text_size() / 64)));
      }
      continue;
    }
    FusedFrame frame;
    KINMOCAP_RETURN_IF_ERROR(reader.ReadFrame(value, &frame));
    ++frames;
    KINMOCAP_RETURN_IF_ERROR(on_frame(std::move(frame), line_number));
  }
  if (!have_header) {
    return InvalidArgumentError(std::string(name_for_errors) +
                                ": empty file: expected the fused stream header line");
  }
  if (frame_count && *frame_count != frames) {
    const std::string message = std::string(name_for_errors) + ": header says " +
                                std::to_string(*frame_count) + " frames, found " + std::to_string(frames);
    if (*frame_count > frames) return OutOfRangeError(message + ": file is truncated");
    return InvalidArgumentError(message);
  }
  return Status::Ok();
}

}  // namespace

StatusOr<FusedSession> ParseFusedStream(std::string_view text,
                                        std::string_view name_for_errors,
                                        const FusedStreamReadOptions& options,
                                        std::vector<std::string>* warnings) {
  options.Check();
  FusedSession session;
  std::vector<FrameFacts> facts;
  LineSource source(text);
  KINMOCAP_RETURN_IF_ERROR(
      ReadFusedLines(&source, name_for_errors, &session, [&](FusedFrame&& frame, std::size_t line) {
        facts.push_back(FactsOf(frame, line));
        session.frames.push_back(std::move(frame));
        return Status::Ok();
      }));
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<bool> keep,
                            DecideKeptFrames(name_for_errors, options, facts, warnings));
  std::size_t out = 0;
  for (std::size_t f = 0; f < session.frames.size(); ++f) {
    if (!keep[f]) continue;
    DemoteNullPositions(&session.frames[f]);
    if (out != f) session.frames[out] = std::move(session.frames[f]);
    ++out;
  }
  session.frames.resize(out);
  return session;
}

struct FusedStreamReader::Impl {
  std::filesystem::path path;
  std::FILE* file = nullptr;
  std::vector<bool> keep;
  std::size_t next_frame = 0;  // index among all frames of the file
  std::optional<LineSource> lines;
  bool header_skipped = false;
  ~Impl() {
    if (file != nullptr) std::fclose(file);
  }
};

StatusOr<FusedStreamReader> FusedStreamReader::Open(const std::filesystem::path& path,
                                                    const FusedStreamReadOptions& options,
                                                    std::vector<std::string>* warnings) {
  options.Check();
  KINMOCAP_RETURN_IF_ERROR(CheckNotPartOfInterruptedWrite(path));
  FusedStreamReader reader;
  reader.impl_ = std::make_unique<Impl>();
  Impl& impl = *reader.impl_;
  impl.path = path;
  impl.file = std::fopen(path.c_str(), "rb");
  if (impl.file == nullptr) {
    const int error = errno;
    // The same message as every other reader's (ReadFileToString fails the same way).
    const StatusOr<std::string> whole = ReadFileToString(path);
    if (!whole.ok()) return whole.status();
    return UnavailableError("cannot read " + path.string() + ": " + std::strerror(error));
  }
  // Pass 1: every frame parsed and checked, only the facts the rules need kept.
  std::vector<FrameFacts> facts;
  LineSource pass1(impl.file);
  KINMOCAP_RETURN_IF_ERROR(
      ReadFusedLines(&pass1, path.string(), &reader.header_, [&](FusedFrame&& frame, std::size_t line) {
        facts.push_back(FactsOf(frame, line));
        return Status::Ok();
      }));
  KINMOCAP_ASSIGN_OR_RETURN(impl.keep, DecideKeptFrames(path.string(), options, facts, warnings));
  reader.frames_kept_ = static_cast<std::size_t>(std::count(impl.keep.begin(), impl.keep.end(), true));
  std::rewind(impl.file);
  impl.lines.emplace(impl.file);
  return reader;
}

FusedStreamReader::FusedStreamReader() = default;
FusedStreamReader::~FusedStreamReader() = default;
FusedStreamReader::FusedStreamReader(FusedStreamReader&&) noexcept = default;
FusedStreamReader& FusedStreamReader::operator=(FusedStreamReader&&) noexcept = default;

StatusOr<bool> FusedStreamReader::Next(FusedFrame* frame) {
  Impl& impl = *impl_;
  std::string_view line;
  std::size_t line_number = 0;
  while (true) {
    StatusOr<bool> more = impl.lines->Next(&line, &line_number);
    if (!more.ok()) return more.status().WithPrefix(impl.path.string());
    if (!*more) return false;
    if (!impl.header_skipped) {
      impl.header_skipped = true;
      continue;
    }
    const std::size_t f = impl.next_frame++;
    if (f >= impl.keep.size())
      return InternalError(impl.path.string() + ": the file changed while it was read");
    if (!impl.keep[f]) continue;
    const LineReader reader(impl.path.string(), line_number, static_cast<int>(header_.device_serials.size()));
    Json value;
    try {
      value = ParseLine(line);
    } catch (const Json::exception& e) {
      return InvalidArgumentError(reader.prefix() + "invalid JSON: " + e.what());
    }
    *frame = FusedFrame();
    KINMOCAP_RETURN_IF_ERROR(reader.ReadFrame(value, frame));
    DemoteNullPositions(frame);
    return true;
  }
}

Status WriteFusedStream(const std::filesystem::path& path, const FusedSession& session) {
  Status valid = ValidateFusedSession(session);
  if (!valid.ok()) return valid.WithPrefix("cannot write " + path.string());
  KINMOCAP_ASSIGN_OR_RETURN(AtomicFileWriter writer, AtomicFileWriter::Open(path));
  KINMOCAP_RETURN_IF_ERROR(
      internal::FormatFusedJsonLines(session, [&](std::string_view chunk) { return writer.Append(chunk); }));
  return writer.Commit();
}

StatusOr<FusedSession> ReadFusedStream(const std::filesystem::path& path,
                                       const FusedStreamReadOptions& options,
                                       std::vector<std::string>* warnings) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseFusedStream(text, path.string(), options, warnings);
}

std::string FusedSessionToCsv(const FusedSession& session, const FusedCsvOptions& options) {
  std::string out;
  out.reserve(8192 + session.frames.size() * (options.include_orientation ? 2200 : 1100));
  const Status status = internal::FormatFusedCsv(session, options, [&](std::string_view chunk) {
    out.append(chunk);
    return Status::Ok();
  });
  (void)status;  // the string sink never fails
  return out;
}

Status WriteFusedCsv(const std::filesystem::path& path,
                     const FusedSession& session,
                     const FusedCsvOptions& options) {
  Status valid = ValidateFusedSession(session);
  if (!valid.ok()) return valid.WithPrefix("cannot write " + path.string());
  KINMOCAP_ASSIGN_OR_RETURN(AtomicFileWriter writer, AtomicFileWriter::Open(path));
  KINMOCAP_RETURN_IF_ERROR(internal::FormatFusedCsv(
      session, options, [&](std::string_view chunk) { return writer.Append(chunk); }));
  return writer.Commit();
}

struct FusedFileWriter::Impl {
  AtomicFileWriter file;
  Kind kind = Kind::kJsonLines;
  FusedCsvOptions csv;
  std::size_t num_devices = 0;
  std::size_t expected_frames = 0;
  std::size_t frames = 0;
  TextBuffer buffer;

  Status Flush() {
    KINMOCAP_RETURN_IF_ERROR(file.Append(buffer.View()));
    buffer.Clear();
    return Status::Ok();
  }
};

StatusOr<FusedFileWriter> FusedFileWriter::Open(const std::filesystem::path& path,
                                                Kind kind,
                                                const std::vector<std::string>& device_serials,
                                                std::size_t frame_count,
                                                const FusedCsvOptions& csv_options) {
  csv_options.Check();
  if (device_serials.size() > static_cast<std::size_t>(kMaxDevices)) {
    return InvalidArgumentError("cannot write " + path.string() + ": " +
                                std::to_string(device_serials.size()) + " devices, at most 32");
  }
  KINMOCAP_ASSIGN_OR_RETURN(AtomicFileWriter file, AtomicFileWriter::Open(path));
  FusedFileWriter writer;
  writer.impl_ = std::make_unique<Impl>(
      Impl{std::move(file), kind, csv_options, device_serials.size(), frame_count, 0, TextBuffer()});
  if (kind == Kind::kJsonLines) {
    writer.impl_->buffer.Append(HeaderLine(device_serials, frame_count));
    writer.impl_->buffer.Append("\n");
  } else {
    AppendCsvHeader(csv_options, &writer.impl_->buffer);
  }
  return writer;
}

FusedFileWriter::FusedFileWriter() = default;
FusedFileWriter::~FusedFileWriter() = default;
FusedFileWriter::FusedFileWriter(FusedFileWriter&&) noexcept = default;
FusedFileWriter& FusedFileWriter::operator=(FusedFileWriter&&) noexcept = default;

Status FusedFileWriter::Add(const FusedFrame& frame) {
  THROW_CHECK(impl_ != nullptr, "FusedFileWriter::Add after Close or on a moved-from writer");
  Status valid = ValidateFusedFrame(frame, impl_->frames, impl_->num_devices);
  if (!valid.ok()) return valid.WithPrefix("cannot write " + impl_->file.path().string());
  if (impl_->kind == Kind::kJsonLines) {
    AppendFrameJson(frame, &impl_->buffer);
  } else {
    AppendCsvRows(frame, impl_->csv, &impl_->buffer);
  }
  ++impl_->frames;
  if (impl_->buffer.size() >= kChunkBytes) KINMOCAP_RETURN_IF_ERROR(impl_->Flush());
  return Status::Ok();
}

Status FusedFileWriter::Close() {
  THROW_CHECK(impl_ != nullptr, "FusedFileWriter::Close twice or on a moved-from writer");
  std::unique_ptr<Impl> impl = std::move(impl_);
  if (impl->kind == Kind::kJsonLines && impl->frames != impl->expected_frames) {
    return InternalError("cannot write " + impl->file.path().string() + ": the header announces " +
                         std::to_string(impl->expected_frames) + " frames, " + std::to_string(impl->frames) +
                         " were written");
  }
  KINMOCAP_RETURN_IF_ERROR(impl->Flush());
  return impl->file.Commit();
}

}  // namespace kinmocap
