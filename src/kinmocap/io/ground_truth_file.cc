#include "kinmocap/io/ground_truth_file.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/util/check.h"

#include <charconv>
#include <cmath>
#include <cstddef>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>

namespace kinmocap {
namespace {

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;

constexpr const char* kFormatName = "kinmocap ground truth";
constexpr int kLabelColumns = 14;
const char* const kLabelColumnNames[kLabelColumns] = {"frame",
                                                      "device",
                                                      "device_timestamp_us",
                                                      "dropped",
                                                      "strong_light",
                                                      "scene_occluder",
                                                      "person",
                                                      "tracked",
                                                      "body_id",
                                                      "swapped",
                                                      "facing_deg",
                                                      "out_of_view_mask",
                                                      "self_occluded_mask",
                                                      "scene_occluded_mask"};

OrderedJson RigidToJson(const Rigid3d& t) {
  OrderedJson j;
  j["rotation_wxyz"] = {t.rotation.w(), t.rotation.x(), t.rotation.y(), t.rotation.z()};
  j["translation_mm"] = {t.translation_mm.x(), t.translation_mm.y(), t.translation_mm.z()};
  return j;
}

void AppendFixed(std::string& out, double value, int precision) {
  // No "-0.000": values that round to zero are written as zero.
  if (std::abs(value) < 0.5 * std::pow(10.0, -precision)) value = 0.0;
  char buffer[64];
  const auto result =
      std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::fixed, precision);
  out.append(buffer, result.ptr);
}

// Appends [separator] value.
void AppendInteger(std::string& out, std::int64_t value, char separator = '\0') {
  if (separator != '\0') out.push_back(separator);
  char buffer[24];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.append(buffer, result.ptr);
}

// --- reading helpers ---

class JsonReader {
 public:
  explicit JsonReader(std::string name) : name_(std::move(name)) {}

  Status Error(const std::string& path, const std::string& message) const {
    return DataLossError(name_ + ": " + path + ": " + message);
  }

  StatusOr<const Json*> Member(const Json& object, const std::string& path, const char* key) const {
    if (!object.is_object()) return Error(path, "expected an object");
    auto it = object.find(key);
    if (it == object.end()) return Error(Join(path, key), "missing");
    return &*it;
  }

  StatusOr<double> Number(const Json& object, const std::string& path, const char* key) const {
    KINMOCAP_ASSIGN_OR_RETURN(const Json* j, Member(object, path, key));
    if (!j->is_number() || !std::isfinite(j->get<double>()))
      return Error(Join(path, key), "expected a number");
    return j->get<double>();
  }

  StatusOr<std::int64_t> Integer(const Json& object, const std::string& path, const char* key) const {
    KINMOCAP_ASSIGN_OR_RETURN(const Json* j, Member(object, path, key));
    if (!j->is_number_integer()) return Error(Join(path, key), "expected an integer");
    return j->get<std::int64_t>();
  }

  StatusOr<std::string> String(const Json& object, const std::string& path, const char* key) const {
    KINMOCAP_ASSIGN_OR_RETURN(const Json* j, Member(object, path, key));
    if (!j->is_string()) return Error(Join(path, key), "expected a string");
    return j->get<std::string>();
  }

  StatusOr<const Json*> Array(const Json& object, const std::string& path, const char* key) const {
    KINMOCAP_ASSIGN_OR_RETURN(const Json* j, Member(object, path, key));
    if (!j->is_array()) return Error(Join(path, key), "expected an array");
    return j;
  }

  StatusOr<Rigid3d> Rigid(const Json& object, const std::string& path, const char* key) const {
    KINMOCAP_ASSIGN_OR_RETURN(const Json* j, Member(object, path, key));
    const std::string p = Join(path, key);
    KINMOCAP_ASSIGN_OR_RETURN(const Json* q, Member(*j, p, "rotation_wxyz"));
    KINMOCAP_ASSIGN_OR_RETURN(const Json* t, Member(*j, p, "translation_mm"));
    double qv[4], tv[3];
    if (!Numbers(*q, 4, qv)) return Error(p + ".rotation_wxyz", "expected 4 numbers");
    if (!Numbers(*t, 3, tv)) return Error(p + ".translation_mm", "expected 3 numbers");
    const Eigen::Quaterniond rotation(qv[0], qv[1], qv[2], qv[3]);
    if (std::abs(rotation.norm() - 1.0) > 1e-6) return Error(p + ".rotation_wxyz", "not a unit quaternion");
    return Rigid3d(rotation, Eigen::Vector3d(tv[0], tv[1], tv[2]));
  }

  static bool Numbers(const Json& j, size_t n, double* out) {
    if (!j.is_array() || j.size() != n) return false;
    for (size_t i = 0; i < n; ++i) {
      if (!j[i].is_number() || !std::isfinite(j[i].get<double>())) return false;
      out[i] = j[i].get<double>();
    }
    return true;
  }

  static std::string Join(const std::string& path, const char* key) {
    return path.empty() ? std::string(key) : path + "." + key;
  }

 private:
  std::string name_;
};

bool ParseCsvDouble(std::string_view text, double* value) {
  if (text.empty()) return false;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), *value);
  return error == std::errc() && end == text.data() + text.size() && std::isfinite(*value);
}

bool ParseCsvInteger(std::string_view text, std::int64_t* value) {
  if (text.empty()) return false;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), *value);
  return error == std::errc() && end == text.data() + text.size();
}

// Mapped files are released every this many bytes read.
constexpr std::size_t kReleaseBytes = std::size_t{4} << 20;

Status JsonSyntaxError(const std::string& json_name, std::size_t byte) {
  return DataLossError(json_name + ": JSON syntax error at byte " + std::to_string(byte));
}

Status InvalidJsonError(const std::string& json_name, const Json::exception& error) {
  return DataLossError(json_name + ": invalid JSON: " + error.what());
}

Status CheckNumSamples(const JsonReader& r, std::int64_t num_samples) {
  if (num_samples < 0 || num_samples > 100'000'000) return r.Error("num_samples", "out of range");
  return Status::Ok();
}

// Every top-level field but the label table: format, version, seed, fps, num_samples, the master's
// color_from_depth, devices, phases, people. One definition for ParseGroundTruth and ReadGroundTruthHeader.
Status ParseHeaderFields(const Json& root,
                         const std::string& json_name,
                         GroundTruth* out,
                         std::int64_t* num_samples_out) {
  const JsonReader r{json_name};
  GroundTruth& truth = *out;
  KINMOCAP_ASSIGN_OR_RETURN(const std::string format, r.String(root, "", "format"));
  if (format != kFormatName) return r.Error("format", "expected \"" + std::string(kFormatName) + "\"");
  KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t version, r.Integer(root, "", "format_version"));
  if (version != kGroundTruthFormatVersion) {
    return Status(StatusCode::kUnimplemented,
                  json_name + ": format_version " + std::to_string(version) + " is not supported (expected " +
                      std::to_string(kGroundTruthFormatVersion) + ")");
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t seed, r.Integer(root, "", "seed"));
  truth.seed = static_cast<std::uint64_t>(seed);
  KINMOCAP_ASSIGN_OR_RETURN(truth.fps, r.Number(root, "", "fps"));
  if (!(truth.fps > 0.0)) return r.Error("fps", "must be positive");
  KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t num_samples, r.Integer(root, "", "num_samples"));
  KINMOCAP_RETURN_IF_ERROR(CheckNumSamples(r, num_samples));
  *num_samples_out = num_samples;
  KINMOCAP_ASSIGN_OR_RETURN(truth.master_color_from_master_depth,
                            r.Rigid(root, "", "master_color_from_master_depth"));

  KINMOCAP_ASSIGN_OR_RETURN(const Json* devices, r.Array(root, "", "devices"));
  if (devices->empty()) return r.Error("devices", "needs at least one device");
  for (size_t i = 0; i < devices->size(); ++i) {
    const std::string path = "devices[" + std::to_string(i) + "]";
    DeviceGroundTruth& d = truth.devices.emplace_back();
    KINMOCAP_ASSIGN_OR_RETURN(d.serial, r.String((*devices)[i], path, "serial"));
    KINMOCAP_ASSIGN_OR_RETURN(const std::string role, r.String((*devices)[i], path, "role"));
    const std::optional<DeviceRole> parsed_role = DeviceRoleFromName(role);
    if (!parsed_role) return r.Error(path + ".role", "unknown role '" + role + "'");
    d.role = *parsed_role;
    KINMOCAP_ASSIGN_OR_RETURN(d.world_from_device_depth,
                              r.Rigid((*devices)[i], path, "world_from_device_depth"));
    KINMOCAP_ASSIGN_OR_RETURN(d.master_depth_from_device_depth,
                              r.Rigid((*devices)[i], path, "master_depth_from_device_depth"));
    // Optional: ground truth written before these fields existed reads as 0.
    if ((*devices)[i].contains("depth_offset_mm")) {
      KINMOCAP_ASSIGN_OR_RETURN(d.depth_offset_mm, r.Number((*devices)[i], path, "depth_offset_mm"));
    }
    if ((*devices)[i].contains("depth_scale")) {
      KINMOCAP_ASSIGN_OR_RETURN(d.depth_scale, r.Number((*devices)[i], path, "depth_scale"));
    }
  }
  KINMOCAP_ASSIGN_OR_RETURN(const Json* phases, r.Array(root, "", "phases"));
  for (size_t i = 0; i < phases->size(); ++i) {
    const std::string path = "phases[" + std::to_string(i) + "]";
    PhaseGroundTruth& p = truth.phases.emplace_back();
    KINMOCAP_ASSIGN_OR_RETURN(p.name, r.String((*phases)[i], path, "name"));
    KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t start, r.Integer((*phases)[i], path, "start_us"));
    KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t end, r.Integer((*phases)[i], path, "end_us"));
    if (end <= start) return r.Error(path + ".end_us", "must be after start_us");
    p.start = std::chrono::microseconds(start);
    p.end = std::chrono::microseconds(end);
  }
  KINMOCAP_ASSIGN_OR_RETURN(const Json* people, r.Array(root, "", "people"));
  for (size_t i = 0; i < people->size(); ++i) {
    const std::string path = "people[" + std::to_string(i) + "]";
    PersonGroundTruth& p = truth.people.emplace_back();
    KINMOCAP_ASSIGN_OR_RETURN(p.motion, r.String((*people)[i], path, "motion"));
    KINMOCAP_ASSIGN_OR_RETURN(p.height_mm, r.Number((*people)[i], path, "height_mm"));
  }
  return Status::Ok();
}

// ground_truth_joints.csv line by line: the one definition of its rules, for ParseGroundTruth (the whole
// text) and GroundTruthJointsReader (a mapped file). The caller keeps the bytes and hands them to every
// Next() (they must be the same bytes each time). With `in_order` it also enforces what a reader that
// cannot sort needs: rows in frame order, one timestamp per frame, timestamps that never go back.
class JointsCsvScanner {
 public:
  JointsCsvScanner(std::string name, std::int64_t num_samples, std::size_t num_people, bool in_order)
      : name_(std::move(name)),
        num_samples_(num_samples),
        num_people_(num_people),
        in_order_(in_order),
        expected_rows_(static_cast<std::uint64_t>(num_samples) * num_people),
        // In order, a duplicate can only be in the current frame: one bit per person, not per row (the
        // reader's memory must not follow num_samples, which only the file claims).
        seen_(in_order ? num_people : static_cast<std::size_t>(expected_rows_), false) {}

  // The next data row; false at the end (after checking the row count).
  StatusOr<bool> Next(std::string_view joints_csv, TruthJointsRow* row) {
    constexpr size_t kExpectedFields = 3 + 3 * kNumJoints;
    while (pos_ < joints_csv.size()) {
      const size_t end = std::min(joints_csv.find('\n', pos_), joints_csv.size());
      std::string_view line = joints_csv.substr(pos_, end - pos_);
      pos_ = end + 1;
      ++line_number_;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      if (line_number_ == 1) {
        if (line.substr(0, 31) != "frame,master_timestamp_us,perso") {
          return DataLossError(name_ + ":1: expected the header 'frame,master_timestamp_us,person,...'");
        }
        continue;
      }
      if (line.empty()) continue;
      fields_.clear();
      size_t start = 0;
      for (;;) {
        const size_t comma = line.find(',', start);
        fields_.push_back(
            line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
        if (comma == std::string_view::npos) break;
        start = comma + 1;
      }
      const std::string where = name_ + ":" + std::to_string(line_number_);
      if (fields_.size() != kExpectedFields) {
        return DataLossError(where + ": expected " + std::to_string(kExpectedFields) + " fields, got " +
                             std::to_string(fields_.size()));
      }
      std::int64_t frame = 0, timestamp = 0, person = 0;
      if (!ParseCsvInteger(fields_[0], &frame) || !ParseCsvInteger(fields_[1], &timestamp) ||
          !ParseCsvInteger(fields_[2], &person)) {
        return DataLossError(where + ": frame, master_timestamp_us and person must be integers");
      }
      if (frame < 0 || frame >= num_samples_ || person < 0 ||
          person >= static_cast<std::int64_t>(num_people_)) {
        return DataLossError(where + ": frame or person index out of range");
      }
      size_t slot = static_cast<size_t>(frame) * num_people_ + static_cast<size_t>(person);
      if (in_order_) {
        if (data_rows_ > 0 && frame < last_frame_) {
          return DataLossError(where + ": rows must be in frame order (frame " + std::to_string(frame) +
                               " after frame " + std::to_string(last_frame_) + ")");
        }
        if (data_rows_ > 0 && frame > last_frame_) std::fill(seen_.begin(), seen_.end(), false);
        slot = static_cast<size_t>(person);
      }
      if (seen_[slot]) return DataLossError(where + ": duplicate row for this frame and person");
      seen_[slot] = true;
      row->frame_index = static_cast<int>(frame);
      row->master_timestamp = std::chrono::microseconds(timestamp);
      row->person = static_cast<int>(person);
      for (int j = 0; j < kNumJoints; ++j) {
        for (int k = 0; k < 3; ++k) {
          double value = 0.0;
          if (!ParseCsvDouble(fields_[3 + 3 * j + k], &value)) {
            return DataLossError(where + ": field " + std::to_string(4 + 3 * j + k) + " is not a number");
          }
          row->joints_in_world_mm[j][k] = value;
        }
      }
      if (in_order_ && data_rows_ > 0) {
        if (frame == last_frame_ && timestamp != last_timestamp_) {
          return DataLossError(where + ": master_timestamp_us differs from the earlier row of frame " +
                               std::to_string(frame));
        }
        if (timestamp < last_timestamp_) {
          return DataLossError(where + ": master_timestamp_us goes back in time (" +
                               std::to_string(timestamp) + " after " + std::to_string(last_timestamp_) + ")");
        }
      }
      last_frame_ = frame;
      last_timestamp_ = timestamp;
      ++data_rows_;
      return true;
    }
    if (line_number_ == 0) return DataLossError(name_ + ": empty file");
    if (data_rows_ != expected_rows_) {
      return DataLossError(name_ + ": expected " + std::to_string(expected_rows_) +
                           " rows (samples x people), got " + std::to_string(data_rows_));
    }
    return false;
  }

  // Bytes consumed so far.
  std::size_t offset() const { return pos_; }

 private:
  std::string name_;
  std::int64_t num_samples_;
  std::size_t num_people_;
  bool in_order_;
  std::uint64_t expected_rows_;  // samples x people
  std::vector<bool> seen_;       // per (frame, person); in order: per person of the current frame
  std::vector<std::string_view> fields_;
  std::size_t pos_ = 0;
  int line_number_ = 0;
  std::size_t data_rows_ = 0;
  std::int64_t last_frame_ = 0;
  std::int64_t last_timestamp_ = 0;
};

// Reads a mapped file forward for the JSON parser, releasing the pages it passed every kReleaseBytes.
class ReleasingIterator {
 public:
  using iterator_category = std::input_iterator_tag;
  using value_type = char;
  using difference_type = std::ptrdiff_t;
  using pointer = const char*;
  using reference = const char&;

  ReleasingIterator(MappedFile* file, std::size_t offset, std::size_t* released)
      : file_(file), offset_(offset), released_(released) {}

  reference operator*() const { return file_->bytes()[offset_]; }
  ReleasingIterator& operator++() {
    ++offset_;
    if (offset_ >= *released_ + kReleaseBytes) {
      file_->DropRange(*released_, offset_);
      *released_ = offset_;
    }
    return *this;
  }
  ReleasingIterator operator++(int) {
    ReleasingIterator before = *this;
    ++*this;
    return before;
  }
  bool operator==(const ReleasingIterator& other) const { return offset_ == other.offset_; }
  bool operator!=(const ReleasingIterator& other) const { return offset_ != other.offset_; }

 private:
  MappedFile* file_;
  std::size_t offset_;
  std::size_t* released_;
};

// Reads the top-level "num_samples" of a ground_truth.json and stops there: WriteGroundTruth writes it
// before the devices and the label table, so only the first bytes of the file are read.
class NumSamplesSax final : public nlohmann::json_sax<Json> {
 public:
  bool null() override { return Scalar(); }
  bool boolean(bool /*value*/) override { return Scalar(); }
  bool number_integer(number_integer_t value) override { return Integer(value); }
  bool number_unsigned(number_unsigned_t value) override { return Integer(static_cast<std::int64_t>(value)); }
  bool number_float(number_float_t /*value*/, const string_t& /*text*/) override { return Scalar(); }
  bool string(string_t& /*value*/) override { return Scalar(); }
  bool binary(binary_t& /*value*/) override { return Scalar(); }
  bool start_object(std::size_t /*elements*/) override {
    if (depth_ == 0) root_is_object = true;
    return Open();
  }
  bool end_object() override { return Close(); }
  bool start_array(std::size_t /*elements*/) override { return Open(); }
  bool end_array() override { return Close(); }
  bool key(string_t& value) override {
    at_num_samples_ = depth_ == 1 && value == "num_samples";
    return true;
  }
  bool parse_error(std::size_t position,
                   const std::string& /*last_token*/,
                   const nlohmann::detail::exception& /*error*/) override {
    syntax_error_byte = position;
    return false;
  }

  bool root_is_object = false;
  std::optional<std::int64_t> num_samples;  // found, an integer
  bool not_an_integer = false;              // found, something else
  std::optional<std::size_t> syntax_error_byte;

 private:
  bool Found() const { return at_num_samples_; }
  bool Scalar() {
    if (!Found()) return depth_ > 0;  // a scalar root: done
    not_an_integer = true;
    return false;
  }
  bool Integer(std::int64_t value) {
    if (!Found()) return depth_ > 0;
    num_samples = value;
    return false;
  }
  bool Open() {
    if (Found()) {
      not_an_integer = true;
      return false;
    }
    ++depth_;
    return true;
  }
  bool Close() {
    --depth_;
    return depth_ > 0;  // the root closed: done
  }

  int depth_ = 0;
  bool at_num_samples_ = false;
};

// num_samples of `json_path` (validated as ParseGroundTruth does) without reading the label table.
StatusOr<std::int64_t> ReadNumSamples(const std::filesystem::path& json_path) {
  const std::string json_name = json_path.string();
  const JsonReader r{json_name};
  KINMOCAP_ASSIGN_OR_RETURN(const MappedFile file,
                            MappedFile::Open(json_path, MappedFile::Access::kSequential));
  const std::string_view bytes = file.bytes();
  NumSamplesSax sax;
  Json::sax_parse(bytes.data(), bytes.data() + bytes.size(), &sax);
  if (sax.syntax_error_byte) return JsonSyntaxError(json_name, *sax.syntax_error_byte);
  if (!sax.root_is_object) return r.Error("", "expected an object");
  if (sax.not_an_integer) return r.Error("num_samples", "expected an integer");
  if (!sax.num_samples) return r.Error("num_samples", "missing");
  KINMOCAP_RETURN_IF_ERROR(CheckNumSamples(r, *sax.num_samples));
  return *sax.num_samples;
}

}  // namespace

std::string GroundTruthToJson(const GroundTruth& truth) {
  OrderedJson j;
  j["format"] = kFormatName;
  j["format_version"] = kGroundTruthFormatVersion;
  j["units"] = "mm";
  j["world_frame"] = "Z up, floor z = 0";
  j["time_base"] = "master device clock, microseconds";
  j["seed"] = truth.seed;
  j["fps"] = truth.fps;
  j["num_samples"] = truth.samples.size();
  j["joints_file"] = std::string(kGroundTruthJointsName);
  j["master_color_from_master_depth"] = RigidToJson(truth.master_color_from_master_depth);
  OrderedJson devices = OrderedJson::array();
  for (const DeviceGroundTruth& d : truth.devices) {
    OrderedJson device;
    device["serial"] = d.serial;
    device["role"] = std::string(DeviceRoleName(d.role));
    device["world_from_device_depth"] = RigidToJson(d.world_from_device_depth);
    device["master_depth_from_device_depth"] = RigidToJson(d.master_depth_from_device_depth);
    device["depth_offset_mm"] = d.depth_offset_mm;
    device["depth_scale"] = d.depth_scale;
    devices.push_back(device);
  }
  j["devices"] = devices;
  OrderedJson phases = OrderedJson::array();
  for (const PhaseGroundTruth& p : truth.phases) {
    phases.push_back({{"name", p.name}, {"start_us", p.start.count()}, {"end_us", p.end.count()}});
  }
  j["phases"] = phases;
  OrderedJson people = OrderedJson::array();
  for (const PersonGroundTruth& p : truth.people)
    people.push_back({{"motion", p.motion}, {"height_mm", p.height_mm}});
  j["people"] = people;

  // The label table, one compact row per line.
  std::string text = j.dump(2);
  text.resize(text.size() - 2);  // drop "\n}"
  text += ",\n  \"labels\": {\n    \"columns\": [";
  for (int c = 0; c < kLabelColumns; ++c) {
    if (c) text += ", ";
    text.push_back('"');
    text += kLabelColumnNames[c];
    text.push_back('"');
  }
  text += "],\n    \"rows\": [";
  bool first = true;
  for (const TruthSample& sample : truth.samples) {
    for (size_t d = 0; d < sample.devices.size(); ++d) {
      const DeviceFrameLabel& label = sample.devices[d];
      for (size_t p = 0; p < label.people.size(); ++p) {
        const PersonFrameLabel& person = label.people[p];
        text += first ? "\n      [" : ",\n      [";
        first = false;
        AppendInteger(text, sample.frame_index);
        AppendInteger(text, static_cast<std::int64_t>(d), ',');
        AppendInteger(text, label.device_timestamp.count(), ',');
        AppendInteger(text, label.dropped ? 1 : 0, ',');
        AppendInteger(text, label.strong_light ? 1 : 0, ',');
        AppendInteger(text, label.scene_occluder ? 1 : 0, ',');
        AppendInteger(text, static_cast<std::int64_t>(p), ',');
        AppendInteger(text, person.tracked ? 1 : 0, ',');
        AppendInteger(text, person.tracked ? static_cast<std::int64_t>(person.body_id) : -1, ',');
        AppendInteger(text, person.swapped ? 1 : 0, ',');
        text.push_back(',');
        AppendFixed(text, person.facing_angle_deg, 2);
        AppendInteger(text, person.out_of_view_mask, ',');
        AppendInteger(text, person.self_occluded_mask, ',');
        AppendInteger(text, person.scene_occluded_mask, ',');
        text.push_back(']');
      }
    }
  }
  text += "\n    ]\n  }\n}\n";
  return text;
}

std::string GroundTruthJointsToCsv(const GroundTruth& truth) {
  std::string out = "frame,master_timestamp_us,person";
  for (JointId joint : AllJoints()) {
    const std::string name(JointName(joint));
    out += "," + name + "_x," + name + "_y," + name + "_z";
  }
  out += "\n";
  out.reserve(out.size() + truth.samples.size() * truth.people.size() * 32 * 3 * 10);
  for (const TruthSample& sample : truth.samples) {
    for (size_t p = 0; p < sample.joints_in_world_mm.size(); ++p) {
      AppendInteger(out, sample.frame_index);
      AppendInteger(out, sample.master_timestamp.count(), ',');
      AppendInteger(out, static_cast<std::int64_t>(p), ',');
      for (const Eigen::Vector3d& joint : sample.joints_in_world_mm[p]) {
        for (int k = 0; k < 3; ++k) {
          out.push_back(',');
          AppendFixed(out, joint[k], 3);
        }
      }
      out.push_back('\n');
    }
  }
  return out;
}

StatusOr<GroundTruth> ParseGroundTruth(std::string_view json_text,
                                       std::string_view joints_csv,
                                       std::string_view json_name,
                                       std::string_view csv_name) {
  const JsonReader r{std::string(json_name)};
  Json root;
  try {
    root = Json::parse(json_text.begin(), json_text.end());
  } catch (const Json::parse_error& error) {
    return JsonSyntaxError(std::string(json_name), error.byte);
  } catch (const Json::exception& error) {  // e.g. a number beyond double's range
    return InvalidJsonError(std::string(json_name), error);
  }
  GroundTruth truth;
  std::int64_t num_samples = 0;
  KINMOCAP_RETURN_IF_ERROR(ParseHeaderFields(root, std::string(json_name), &truth, &num_samples));
  const size_t num_devices = truth.devices.size();
  const size_t num_people = truth.people.size();
  truth.samples.resize(static_cast<size_t>(num_samples));
  for (size_t k = 0; k < truth.samples.size(); ++k) {
    TruthSample& s = truth.samples[k];
    s.frame_index = static_cast<int>(k);
    s.joints_in_world_mm.resize(num_people);
    s.devices.resize(num_devices);
    for (DeviceFrameLabel& label : s.devices) label.people.resize(num_people);
  }

  // Labels.
  KINMOCAP_ASSIGN_OR_RETURN(const Json* labels, r.Member(root, "", "labels"));
  KINMOCAP_ASSIGN_OR_RETURN(const Json* columns, r.Array(*labels, "labels", "columns"));
  if (columns->size() != kLabelColumns) return r.Error("labels.columns", "expected the 14 label columns");
  for (int c = 0; c < kLabelColumns; ++c) {
    if (!(*columns)[c].is_string() || (*columns)[c].get<std::string>() != kLabelColumnNames[c]) {
      return r.Error("labels.columns[" + std::to_string(c) + "]",
                     std::string("expected \"") + kLabelColumnNames[c] + "\"");
    }
  }
  KINMOCAP_ASSIGN_OR_RETURN(const Json* rows, r.Array(*labels, "labels", "rows"));
  if (rows->size() != truth.samples.size() * num_devices * num_people) {
    return r.Error("labels.rows",
                   "expected " + std::to_string(truth.samples.size() * num_devices * num_people) +
                       " rows (samples x devices x people), got " + std::to_string(rows->size()));
  }
  for (size_t i = 0; i < rows->size(); ++i) {
    const Json& row = (*rows)[i];
    const std::string path = "labels.rows[" + std::to_string(i) + "]";
    if (!row.is_array() || row.size() != kLabelColumns) return r.Error(path, "expected 14 values");
    double v[kLabelColumns];
    for (int c = 0; c < kLabelColumns; ++c) {
      const bool ok =
          c == 10 ? row[c].is_number() && std::isfinite(row[c].get<double>()) : row[c].is_number_integer();
      if (!ok) return r.Error(path, c == 10 ? "facing_deg must be a number" : "expected integers");
      v[c] = row[c].get<double>();
    }
    const std::int64_t frame = row[0].get<std::int64_t>();
    const std::int64_t device = row[1].get<std::int64_t>();
    const std::int64_t person = row[6].get<std::int64_t>();
    if (frame < 0 || frame >= num_samples || device < 0 || device >= static_cast<std::int64_t>(num_devices) ||
        person < 0 || person >= static_cast<std::int64_t>(num_people)) {
      return r.Error(path, "frame, device or person index out of range");
    }
    DeviceFrameLabel& label = truth.samples[frame].devices[device];
    label.device_timestamp = std::chrono::microseconds(row[2].get<std::int64_t>());
    label.dropped = v[3] != 0.0;
    label.strong_light = v[4] != 0.0;
    label.scene_occluder = v[5] != 0.0;
    PersonFrameLabel& p = label.people[person];
    p.tracked = v[7] != 0.0;
    const std::int64_t body_id = row[8].get<std::int64_t>();
    if (body_id < -1 || body_id > 0xFFFFFFFFll) return r.Error(path, "body_id out of range");
    p.body_id = body_id < 0 ? 0xFFFFFFFFu : static_cast<std::uint32_t>(body_id);
    p.swapped = v[9] != 0.0;
    p.facing_angle_deg = v[10];
    for (int c = 11; c < 14; ++c) {
      if (v[c] < 0 || v[c] > 4294967295.0) return r.Error(path, "joint mask out of range");
    }
    p.out_of_view_mask = static_cast<std::uint32_t>(row[11].get<std::int64_t>());
    p.self_occluded_mask = static_cast<std::uint32_t>(row[12].get<std::int64_t>());
    p.scene_occluded_mask = static_cast<std::uint32_t>(row[13].get<std::int64_t>());
  }

  // Joints CSV.
  JointsCsvScanner scanner(std::string(csv_name), num_samples, num_people, /*in_order=*/false);
  TruthJointsRow row;
  for (;;) {
    KINMOCAP_ASSIGN_OR_RETURN(const bool more, scanner.Next(joints_csv, &row));
    if (!more) break;
    TruthSample& sample = truth.samples[static_cast<size_t>(row.frame_index)];
    sample.master_timestamp = row.master_timestamp;
    sample.joints_in_world_mm[static_cast<size_t>(row.person)] = row.joints_in_world_mm;
  }
  return truth;
}

Status WriteGroundTruth(const std::filesystem::path& directory, const GroundTruth& truth) {
  KINMOCAP_RETURN_IF_ERROR(
      WriteFileAtomically(directory / kGroundTruthJointsName, GroundTruthJointsToCsv(truth)));
  return WriteFileAtomically(directory / kGroundTruthJsonName, GroundTruthToJson(truth));
}

StatusOr<GroundTruth> ReadGroundTruth(const std::filesystem::path& directory) {
  const std::filesystem::path json_path = directory / kGroundTruthJsonName;
  const std::filesystem::path csv_path = directory / kGroundTruthJointsName;
  KINMOCAP_ASSIGN_OR_RETURN(const std::string json_text, ReadFileToString(json_path));
  KINMOCAP_ASSIGN_OR_RETURN(const std::string csv_text, ReadFileToString(csv_path));
  return ParseGroundTruth(json_text, csv_text, json_path.string(), csv_path.string());
}

StatusOr<GroundTruth> ReadGroundTruthHeader(const std::filesystem::path& directory) {
  const std::filesystem::path json_path = directory / kGroundTruthJsonName;
  const std::string json_name = json_path.string();
  KINMOCAP_ASSIGN_OR_RETURN(MappedFile file, MappedFile::Open(json_path, MappedFile::Access::kSequential));
  const std::size_t size = file.bytes().size();
  std::size_t released = 0;
  // The label table's key is discarded at once, so none of its values is built.
  const Json::parser_callback_t skip_labels = [](int depth, Json::parse_event_t event, Json& parsed) {
    return !(depth == 1 && event == Json::parse_event_t::key && parsed == "labels");
  };
  Json root;
  try {
    root = Json::parse(
        ReleasingIterator(&file, 0, &released), ReleasingIterator(&file, size, &released), skip_labels);
  } catch (const Json::parse_error& error) {
    return JsonSyntaxError(json_name, error.byte);
  } catch (const Json::exception& error) {  // e.g. a number beyond double's range
    return InvalidJsonError(json_name, error);
  }
  file.DropRange(released, size);
  GroundTruth truth;
  std::int64_t num_samples = 0;
  KINMOCAP_RETURN_IF_ERROR(ParseHeaderFields(root, json_name, &truth, &num_samples));
  return truth;
}

struct GroundTruthJointsReader::Impl {
  Impl(std::string name, std::int64_t num_samples, int num_people)
      : scanner(std::move(name), num_samples, static_cast<std::size_t>(num_people), /*in_order=*/true) {}

  MappedFile file;
  JointsCsvScanner scanner;
  std::size_t released = 0;  // bytes before this were released
};

GroundTruthJointsReader::GroundTruthJointsReader() = default;
GroundTruthJointsReader::GroundTruthJointsReader(GroundTruthJointsReader&& other) noexcept = default;
GroundTruthJointsReader& GroundTruthJointsReader::operator=(GroundTruthJointsReader&& other) noexcept =
    default;
GroundTruthJointsReader::~GroundTruthJointsReader() = default;

StatusOr<GroundTruthJointsReader> GroundTruthJointsReader::Open(const std::filesystem::path& directory,
                                                                int num_people) {
  THROW_CHECK_GE(num_people, 0, "GroundTruthJointsReader: num_people");
  KINMOCAP_ASSIGN_OR_RETURN(const std::int64_t num_samples, ReadNumSamples(directory / kGroundTruthJsonName));
  const std::filesystem::path csv_path = directory / kGroundTruthJointsName;
  GroundTruthJointsReader reader;
  reader.impl_ = std::make_unique<Impl>(csv_path.string(), num_samples, num_people);
  KINMOCAP_ASSIGN_OR_RETURN(reader.impl_->file, MappedFile::Open(csv_path, MappedFile::Access::kSequential));
  return reader;
}

StatusOr<bool> GroundTruthJointsReader::Next(TruthJointsRow* row) {
  THROW_CHECK(impl_ != nullptr, "GroundTruthJointsReader: read after a move");
  Impl& impl = *impl_;
  KINMOCAP_ASSIGN_OR_RETURN(const bool more, impl.scanner.Next(impl.file.bytes(), row));
  // Release what was read every few MB, so the resident memory stays that of a few rows.
  if (impl.scanner.offset() >= impl.released + kReleaseBytes || !more) {
    impl.file.DropRange(impl.released, impl.scanner.offset());
    impl.released = impl.scanner.offset();
  }
  return more;
}

}  // namespace kinmocap
