#include "kinmocap/io/offline_processor_reader.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/io/k4abt_csv_reader.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {
namespace {

using Json = nlohmann::json;

std::string TypeName(const Json& value) { return value.type_name(); }

// An integer-valued JSON number in [min, max] (floats with an integral value are accepted).
std::optional<std::int64_t> AsInteger(const Json& value, std::int64_t min, std::int64_t max) {
  if (value.is_number_unsigned()) {
    const std::uint64_t v = value.get<std::uint64_t>();
    if (v > static_cast<std::uint64_t>(max)) return std::nullopt;
    const std::int64_t s = static_cast<std::int64_t>(v);
    return s >= min ? std::optional<std::int64_t>(s) : std::nullopt;
  }
  if (value.is_number_integer()) {
    const std::int64_t v = value.get<std::int64_t>();
    return (v >= min && v <= max) ? std::optional<std::int64_t>(v) : std::nullopt;
  }
  if (value.is_number_float()) {
    const double v = value.get<double>();
    if (!std::isfinite(v) || v != std::floor(v) || v < static_cast<double>(min) ||
        v > static_cast<double>(max)) {
      return std::nullopt;
    }
    return static_cast<std::int64_t>(v);
  }
  return std::nullopt;
}

// Reads `count` finite numbers from a JSON array into out[0..count).
Status ReadNumbers(const Json& value, int count, const std::string& where, float* out) {
  if (!value.is_array() || static_cast<int>(value.size()) != count) {
    return InvalidArgumentError(
        where + ": expected an array of " + std::to_string(count) + " numbers, got " +
        (value.is_array() ? std::to_string(value.size()) + " entries" : TypeName(value)));
  }
  for (int k = 0; k < count; ++k) {
    const Json& v = value[static_cast<std::size_t>(k)];
    if (!v.is_number()) {
      return InvalidArgumentError(where + "[" + std::to_string(k) + "]: expected a number, got " +
                                  TypeName(v));
    }
    const double d = v.get<double>();
    if (!std::isfinite(d) || std::abs(d) > 1e30) {
      return InvalidArgumentError(where + "[" + std::to_string(k) + "]: number out of range");
    }
    out[k] = static_cast<float>(d);
  }
  return Status::Ok();
}

// Per-joint arrays: 32 entries of `per_joint` numbers, entry i for joint order[i].
Status ReadJointArray(const Json& value,
                      int per_joint,
                      const std::array<int, kNumJoints>& order,
                      const std::string& where,
                      std::array<std::array<float, 4>, kNumJoints>* out) {
  if (!value.is_array()) return InvalidArgumentError(where + ": expected an array, got " + TypeName(value));
  if (value.size() != static_cast<std::size_t>(kNumJoints)) {
    return InvalidArgumentError(where + ": expected " + std::to_string(kNumJoints) + " joints, got " +
                                std::to_string(value.size()));
  }
  for (int i = 0; i < kNumJoints; ++i) {
    KINMOCAP_RETURN_IF_ERROR(ReadNumbers(value[static_cast<std::size_t>(i)],
                                         per_joint,
                                         where + "[" + std::to_string(i) + "]",
                                         (*out)[order[i]].data()));
  }
  return Status::Ok();
}

StatusOr<std::array<int, kNumJoints>> ReadJointOrder(const Json& root, const std::string& name) {
  std::array<int, kNumJoints> order{};
  for (int i = 0; i < kNumJoints; ++i) order[i] = i;
  const auto it = root.find("joint_names");
  if (it == root.end()) return order;
  const std::string where = name + ": joint_names";
  if (!it->is_array()) return InvalidArgumentError(where + ": expected an array, got " + TypeName(*it));
  if (it->size() != static_cast<std::size_t>(kNumJoints)) {
    return InvalidArgumentError(where + ": expected " + std::to_string(kNumJoints) + " names, got " +
                                std::to_string(it->size()));
  }
  std::array<bool, kNumJoints> seen{};
  for (int i = 0; i < kNumJoints; ++i) {
    const Json& entry = (*it)[static_cast<std::size_t>(i)];
    const std::string at = where + "[" + std::to_string(i) + "]";
    if (!entry.is_string())
      return InvalidArgumentError(at + ": expected a joint name, got " + TypeName(entry));
    const std::optional<JointId> joint = JointFromName(entry.get<std::string>());
    if (!joint) return InvalidArgumentError(at + ": unknown joint '" + entry.get<std::string>() + "'");
    if (seen[Index(*joint)])
      return InvalidArgumentError(at + ": duplicate joint '" + entry.get<std::string>() + "'");
    seen[Index(*joint)] = true;
    order[i] = Index(*joint);
  }
  return order;
}

}  // namespace

StatusOr<DeviceStream> ParseOfflineProcessorJson(std::string_view text, std::string_view name_for_errors) {
  const std::string name(name_for_errors);
  if (text.empty()) return InvalidArgumentError(name + ": empty file");
  Json root;
  try {
    root = Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& error) {
    return InvalidArgumentError(name + ": JSON syntax error at byte " + std::to_string(error.byte) + ": " +
                                error.what());
  } catch (const Json::exception& error) {
    return InvalidArgumentError(name + ": invalid JSON: " + error.what());
  }
  if (!root.is_object())
    return InvalidArgumentError(name + ": expected a JSON object, got " + TypeName(root));
  using JointOrder = std::array<int, kNumJoints>;
  KINMOCAP_ASSIGN_OR_RETURN(const JointOrder order, ReadJointOrder(root, name));
  const auto frames_it = root.find("frames");
  if (frames_it == root.end()) return InvalidArgumentError(name + ": missing 'frames'");
  if (!frames_it->is_array()) {
    return InvalidArgumentError(name + ": frames: expected an array, got " + TypeName(*frames_it));
  }

  DeviceStream stream;
  stream.info.source = name;
  stream.frames.reserve(frames_it->size());
  std::int64_t skipped_frame_ids = 0;
  std::optional<std::int64_t> previous_frame_id;
  int bodies_without_orientations = 0;
  int frames_out_of_order = 0;
  std::array<std::array<float, 4>, kNumJoints> values{};
  for (std::size_t f = 0; f < frames_it->size(); ++f) {
    const Json& frame_json = (*frames_it)[f];
    std::string where = name + ": frames[" + std::to_string(f) + "]";
    if (!frame_json.is_object())
      return InvalidArgumentError(where + ": expected an object, got " + TypeName(frame_json));
    const auto id_it = frame_json.find("frame_id");
    if (id_it != frame_json.end()) {
      const std::optional<std::int64_t> frame_id =
          AsInteger(*id_it, 0, std::numeric_limits<std::int64_t>::max() / 2);
      if (!frame_id) return InvalidArgumentError(where + ": frame_id: expected a non-negative integer");
      where += " (frame_id " + std::to_string(*frame_id) + ")";
      if (previous_frame_id && *frame_id > *previous_frame_id + 1)
        skipped_frame_ids += *frame_id - *previous_frame_id - 1;
      previous_frame_id = frame_id;
    }
    const auto ts_it = frame_json.find("timestamp_usec");
    if (ts_it == frame_json.end()) return InvalidArgumentError(where + ": missing 'timestamp_usec'");
    const std::optional<std::int64_t> timestamp_us =
        AsInteger(*ts_it, 0, std::numeric_limits<std::int64_t>::max() / 2);
    if (!timestamp_us)
      return InvalidArgumentError(where + ": timestamp_usec: expected a non-negative integer (µs)");

    BodyFrame& frame = stream.frames.emplace_back();
    frame.device_timestamp = std::chrono::microseconds(*timestamp_us);
    if (stream.frames.size() > 1 &&
        frame.device_timestamp < stream.frames[stream.frames.size() - 2].device_timestamp) {
      ++frames_out_of_order;
    }
    const auto bodies_it = frame_json.find("bodies");
    const auto num_it = frame_json.find("num_bodies");
    std::optional<std::int64_t> num_bodies;
    if (num_it != frame_json.end()) {
      num_bodies = AsInteger(*num_it, 0, 1 << 20);
      if (!num_bodies) return InvalidArgumentError(where + ": num_bodies: expected a non-negative integer");
    }
    if (bodies_it == frame_json.end()) {
      if (num_bodies.value_or(0) != 0) return InvalidArgumentError(where + ": missing 'bodies'");
      continue;
    }
    if (!bodies_it->is_array()) {
      return InvalidArgumentError(where + ": bodies: expected an array, got " + TypeName(*bodies_it));
    }
    if (num_bodies && static_cast<std::size_t>(*num_bodies) != bodies_it->size()) {
      return InvalidArgumentError(where + ": num_bodies is " + std::to_string(*num_bodies) +
                                  " but 'bodies' has " + std::to_string(bodies_it->size()) + " entries");
    }
    for (std::size_t b = 0; b < bodies_it->size(); ++b) {
      const Json& body_json = (*bodies_it)[b];
      std::string body_where = where + " bodies[" + std::to_string(b) + "]";
      if (!body_json.is_object()) {
        return InvalidArgumentError(body_where + ": expected an object, got " + TypeName(body_json));
      }
      Body& body = frame.bodies.emplace_back();
      const auto body_id_it = body_json.find("body_id");
      if (body_id_it != body_json.end()) {
        const std::optional<std::int64_t> id =
            AsInteger(*body_id_it, 0, std::numeric_limits<std::uint32_t>::max());
        if (!id) return InvalidArgumentError(body_where + ": body_id: expected an integer in 0..4294967295");
        body.id = static_cast<std::uint32_t>(*id);
        body_where += " (body_id " + std::to_string(*id) + ")";
      }
      const auto positions_it = body_json.find("joint_positions");
      if (positions_it == body_json.end())
        return InvalidArgumentError(body_where + ": missing 'joint_positions'");
      KINMOCAP_RETURN_IF_ERROR(
          ReadJointArray(*positions_it, 3, order, body_where + ": joint_positions", &values));
      for (int j = 0; j < kNumJoints; ++j) {
        body.joints[j].position_mm = Eigen::Vector3f(values[j][0], values[j][1], values[j][2]);
        body.joints[j].confidence = Confidence::kMedium;
      }
      const auto orientations_it = body_json.find("joint_orientations");
      if (orientations_it == body_json.end()) {
        ++bodies_without_orientations;
        continue;
      }
      KINMOCAP_RETURN_IF_ERROR(
          ReadJointArray(*orientations_it, 4, order, body_where + ": joint_orientations", &values));
      for (int j = 0; j < kNumJoints; ++j) {
        Eigen::Quaternionf q(values[j][0], values[j][1], values[j][2], values[j][3]);
        // A zero or non-finite quaternion is kept: SanitizeDeviceStream (LoadDeviceStream) makes that joint
        // NONE and counts it, one bad sample does not reject the file.
        const float norm = q.norm();
        if (norm > 1e-3f && std::isfinite(norm)) q.coeffs() /= norm;
        body.joints[j].orientation = q;
      }
    }
  }

  std::vector<std::string>& notes = stream.info.notes;
  notes.push_back("imported from offline_processor JSON '" + name +
                  "': the format has no joint confidence, every joint is set to MEDIUM");
  notes.push_back(
      "no device metadata (serial, role, delays, calibration) in the file; supply them with a device "
      "sidecar or the matching .mkv");
  for (const char* key : {"k4abt_sdk_version", "source_file"}) {
    const auto it = root.find(key);
    if (it != root.end() && it->is_string())
      notes.push_back(std::string(key) + ": " + it->get<std::string>());
  }
  if (skipped_frame_ids > 0) {
    notes.push_back(std::to_string(skipped_frame_ids) +
                    " frame_id values skipped (captures without a body frame)");
  }
  if (bodies_without_orientations > 0) {
    notes.push_back(std::to_string(bodies_without_orientations) +
                    " bodies without joint_orientations: identity orientations");
  }
  if (frames_out_of_order > 0) {
    notes.push_back(std::to_string(frames_out_of_order) +
                    " frames out of timestamp order (kept in file order)");
  }
  stream.info.fps = internal::EstimateFps(stream.frames);
  internal::CheckEstimatedFps(&stream.info);
  return stream;
}

StatusOr<DeviceStream> ReadOfflineProcessorJson(const std::filesystem::path& path) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseOfflineProcessorJson(text, path.string());
}

std::string FormatOfflineProcessorJson(const DeviceStream& stream) {
  Json root = Json::object();
  root["k4abt_sdk_version"] = "kinmocap";
  root["source_file"] = stream.info.source;
  Json names = Json::array();
  for (const JointId j : AllJoints()) names.push_back(std::string(JointName(j)));
  root["joint_names"] = std::move(names);
  Json bones = Json::array();
  for (const Bone& bone : Bones()) {
    bones.push_back(Json::array({std::string(JointName(bone.parent)), std::string(JointName(bone.child))}));
  }
  root["bone_list"] = std::move(bones);
  Json frames = Json::array();
  for (std::size_t f = 0; f < stream.frames.size(); ++f) {
    const BodyFrame& frame = stream.frames[f];
    Json frame_json = Json::object();
    frame_json["timestamp_usec"] = frame.device_timestamp.count();
    frame_json["frame_id"] = f;
    frame_json["num_bodies"] = frame.bodies.size();
    Json bodies = Json::array();
    for (const Body& body : frame.bodies) {
      Json positions = Json::array();
      Json orientations = Json::array();
      for (const Joint& joint : body.joints) {
        positions.push_back(
            Json::array({joint.position_mm.x(), joint.position_mm.y(), joint.position_mm.z()}));
        const Eigen::Quaternionf& q = joint.orientation;
        orientations.push_back(Json::array({q.w(), q.x(), q.y(), q.z()}));
      }
      bodies.push_back(Json{{"body_id", body.id},
                            {"joint_positions", std::move(positions)},
                            {"joint_orientations", std::move(orientations)}});
    }
    frame_json["bodies"] = std::move(bodies);
    frames.push_back(std::move(frame_json));
  }
  root["frames"] = std::move(frames);
  return root.dump(4, ' ', false, Json::error_handler_t::replace);  // never throws on bad UTF-8
}

}  // namespace kinmocap
