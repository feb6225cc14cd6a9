#include "kinmocap/io/scenario_reader.h"

#include "kinmocap/io/bvh_reader.h"
#include "kinmocap/io/file_util.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <utility>

namespace kinmocap {
namespace {

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string FormatNumber(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.10g", value);
  return buffer;
}

std::string TypeName(const Json& j) {
  if (j.is_null()) return "null";
  if (j.is_boolean()) return "a boolean";
  if (j.is_number()) return "a number";
  if (j.is_string()) return "a string";
  if (j.is_array()) return "an array";
  return "an object";
}

std::string Join(const std::string& path, std::string_view key) {
  return path.empty() ? std::string(key) : path + "." + std::string(key);
}
std::string Element(const std::string& path, size_t index) {
  return path + "[" + std::to_string(index) + "]";
}

Status FieldError(const std::string& path, const std::string& message) {
  return InvalidArgumentError(path + ": " + message);
}

// Allowed interval of a number. Open bounds are exclusive.
struct Range {
  double min = -kInf;
  double max = kInf;
  bool min_open = false;
  bool max_open = false;

  bool Contains(double v) const {
    if (min_open ? !(v > min) : !(v >= min)) return false;
    if (max_open ? !(v < max) : !(v <= max)) return false;
    return true;
  }
  std::string Describe() const {
    const std::string low = (min_open ? "> " : ">= ") + FormatNumber(min);
    const std::string high = (max_open ? "< " : "<= ") + FormatNumber(max);
    if (std::isinf(min)) return "must be " + high;
    if (std::isinf(max)) return "must be " + low;
    return "must be " + low + " and " + high;
  }
};
Range Positive(double max = kInf) { return Range{0.0, max, true, false}; }
Range NonNegative(double max = kInf) { return Range{0.0, max, false, false}; }
Range Between(double min, double max) { return Range{min, max, false, false}; }

// Reads the members of one JSON object, remembering which keys were used so that unknown keys
// (typos) can be reported.
class Fields {
 public:
  Fields(const Json& object, std::string path) : object_(object), path_(std::move(path)) {}

  static Status RequireObject(const Json& j, const std::string& path) {
    if (!j.is_object())
      return FieldError(path.empty() ? "scenario" : path, "expected an object, got " + TypeName(j));
    return Status::Ok();
  }

  const std::string& path() const { return path_; }
  std::string PathOf(std::string_view key) const { return Join(path_, key); }

  const Json* Find(std::string_view key) {
    used_.insert(std::string(key));
    auto it = object_.find(std::string(key));
    return it == object_.end() ? nullptr : &*it;
  }

  Status Number(std::string_view key, double* out, Range range = {}) {
    const Json* j = Find(key);
    if (!j) return Status::Ok();
    if (!j->is_number()) return FieldError(PathOf(key), "expected a number, got " + TypeName(*j));
    const double value = j->get<double>();
    if (!std::isfinite(value) || !range.Contains(value)) {
      return FieldError(PathOf(key), range.Describe() + ", got " + FormatNumber(value));
    }
    *out = value;
    return Status::Ok();
  }

  template <typename Int>
  Status Integer(std::string_view key, Int* out, Range range = {}) {
    const Json* j = Find(key);
    if (!j) return Status::Ok();
    if (!j->is_number_integer()) {
      if (j->is_number())
        return FieldError(PathOf(key), "expected an integer, got " + FormatNumber(j->get<double>()));
      return FieldError(PathOf(key), "expected an integer, got " + TypeName(*j));
    }
    const std::int64_t value = j->get<std::int64_t>();
    if (!range.Contains(static_cast<double>(value))) {
      return FieldError(PathOf(key), range.Describe() + ", got " + std::to_string(value));
    }
    *out = static_cast<Int>(value);
    return Status::Ok();
  }

  Status Bool(std::string_view key, bool* out) {
    const Json* j = Find(key);
    if (!j) return Status::Ok();
    if (!j->is_boolean()) return FieldError(PathOf(key), "expected true or false, got " + TypeName(*j));
    *out = j->get<bool>();
    return Status::Ok();
  }

  Status String(std::string_view key, std::string* out) {
    const Json* j = Find(key);
    if (!j) return Status::Ok();
    if (!j->is_string()) return FieldError(PathOf(key), "expected a string, got " + TypeName(*j));
    *out = j->get<std::string>();
    return Status::Ok();
  }

  template <int N>
  Status Vector(std::string_view key, Eigen::Matrix<double, N, 1>* out) {
    const Json* j = Find(key);
    if (!j) return Status::Ok();
    return ParseVector<N>(*j, PathOf(key), out);
  }

  template <int N>
  static Status ParseVector(const Json& j, const std::string& path, Eigen::Matrix<double, N, 1>* out) {
    if (!j.is_array() || j.size() != N) {
      return FieldError(path, "expected an array of " + std::to_string(N) + " numbers");
    }
    for (int i = 0; i < N; ++i) {
      if (!j[i].is_number() || !std::isfinite(j[i].get<double>())) {
        return FieldError(path, "expected an array of " + std::to_string(N) + " numbers");
      }
      (*out)[i] = j[i].get<double>();
    }
    return Status::Ok();
  }

  // Unknown keys -> error naming the first one (in the file's key order).
  Status Finish() const {
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      if (!used_.count(it.key())) return FieldError(PathOf(it.key()), "unknown key");
    }
    return Status::Ok();
  }

 private:
  const Json& object_;
  std::string path_;
  std::set<std::string> used_;
};

template <typename Enum>
Status EnumField(Fields& fields,
                 std::string_view key,
                 Enum* out,
                 std::optional<Enum> (*from_name)(std::string_view),
                 const std::string& valid) {
  std::string name;
  const bool present = fields.Find(key) != nullptr;
  if (!present) return Status::Ok();
  KINMOCAP_RETURN_IF_ERROR(fields.String(key, &name));
  const std::optional<Enum> value = from_name(name);
  if (!value)
    return FieldError(fields.PathOf(key), "unknown value '" + name + "' (expected one of " + valid + ")");
  *out = *value;
  return Status::Ok();
}

const Json* ArrayField(Fields& fields, std::string_view key, Status* status) {
  const Json* j = fields.Find(key);
  if (j && !j->is_array()) {
    *status = FieldError(fields.PathOf(key), "expected an array, got " + TypeName(*j));
    return nullptr;
  }
  return j;
}

struct Context {
  std::filesystem::path base_dir;
};

Status ParseCalibrationPerturbation(const Json& j,
                                    const std::string& path,
                                    CalibrationPerturbationOptions* out) {
  KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(j, path));
  Fields f(j, path);
  KINMOCAP_RETURN_IF_ERROR(f.Bool("enabled", &out->enabled));
  KINMOCAP_RETURN_IF_ERROR(f.Number("focal_relative_std", &out->focal_relative_std, Between(0, 0.05)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("principal_point_std_px", &out->principal_point_std_px, Between(0, 20)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Number("color_from_depth_rotation_std_deg", &out->color_from_depth_rotation_std_deg, Between(0, 5)));
  KINMOCAP_RETURN_IF_ERROR(f.Number(
      "color_from_depth_translation_std_mm", &out->color_from_depth_translation_std_mm, Between(0, 10)));
  return f.Finish();
}

Status ParsePose(const Json& j, const std::string& path, Rigid3d* out) {
  KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(j, path));
  Fields f(j, path);
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  if (!f.Find("position_mm")) return FieldError(Join(path, "position_mm"), "required");
  KINMOCAP_RETURN_IF_ERROR(f.Vector<3>("position_mm", &position));
  const Json* look_at = f.Find("look_at_mm");
  const Json* rotation = f.Find("rotation_wxyz");
  if ((look_at != nullptr) == (rotation != nullptr)) {
    return FieldError(path, "give exactly one of look_at_mm and rotation_wxyz");
  }
  if (look_at) {
    Eigen::Vector3d target;
    KINMOCAP_RETURN_IF_ERROR(f.Vector<3>("look_at_mm", &target));
    const Eigen::Vector3d forward = target - position;
    if (forward.norm() < 1e-6 || forward.head<2>().norm() < 1e-6 * forward.norm()) {
      return FieldError(Join(path, "look_at_mm"),
                        "must differ from position_mm and not be straight above/below it");
    }
    *out = LookAtPose(position, target);
  } else {
    Eigen::Vector4d wxyz;
    KINMOCAP_RETURN_IF_ERROR(f.Vector<4>("rotation_wxyz", &wxyz));
    if (std::abs(wxyz.norm() - 1.0) > 1e-3) {
      return FieldError(Join(path, "rotation_wxyz"), "must be a unit quaternion (w, x, y, z)");
    }
    *out = Rigid3d(Eigen::Quaterniond(wxyz[0], wxyz[1], wxyz[2], wxyz[3]).normalized(), position);
  }
  return f.Finish();
}

Status ParseRig(const Json& j, const std::string& path, RigOptions* rig) {
  KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(j, path));
  Fields f(j, path);
  bool devices_given = f.Find("devices") != nullptr;
  KINMOCAP_RETURN_IF_ERROR(f.Integer("devices", &rig->num_devices, Between(1, 9)));
  bool placement_given = f.Find("placement") != nullptr;
  KINMOCAP_RETURN_IF_ERROR(EnumField(
      f, "placement", &rig->placement, &PlacementPresetFromName, "ring, arc, facing_pairs, explicit"));
  KINMOCAP_RETURN_IF_ERROR(f.Number("radius_mm", &rig->radius_mm, Between(500, 10000)));
  KINMOCAP_RETURN_IF_ERROR(f.Vector<2>("center_mm", &rig->center_mm));
  KINMOCAP_RETURN_IF_ERROR(f.Number("height_mm", &rig->height_mm, Between(100, 5000)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("look_at_height_mm", &rig->look_at_height_mm, Between(0, 5000)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("arc_deg", &rig->arc_deg, Positive(360)));
  Status status;
  if (const Json* poses = ArrayField(f, "poses", &status)) {
    rig->world_from_device_depth.clear();
    for (size_t i = 0; i < poses->size(); ++i) {
      Rigid3d pose;
      KINMOCAP_RETURN_IF_ERROR(ParsePose((*poses)[i], Element(f.PathOf("poses"), i), &pose));
      rig->world_from_device_depth.push_back(pose);
    }
    if (!placement_given) rig->placement = PlacementPreset::kExplicit;
    if (!devices_given) rig->num_devices = static_cast<int>(rig->world_from_device_depth.size());
  }
  KINMOCAP_RETURN_IF_ERROR(status);
  if (rig->placement == PlacementPreset::kExplicit &&
      static_cast<int>(rig->world_from_device_depth.size()) != rig->num_devices) {
    return FieldError(f.PathOf("poses"),
                      "explicit placement needs one pose per device (" + std::to_string(rig->num_devices) +
                          "), got " + std::to_string(rig->world_from_device_depth.size()));
  }
  KINMOCAP_RETURN_IF_ERROR(EnumField(f,
                                     "depth_mode",
                                     &rig->depth_mode,
                                     &DepthModeFromName,
                                     "NFOV_2X2BINNED, NFOV_UNBINNED, WFOV_2X2BINNED, WFOV_UNBINNED"));
  if (rig->depth_mode == DepthMode::kOff || rig->depth_mode == DepthMode::kPassiveIr) {
    return FieldError(f.PathOf("depth_mode"), "body tracking needs depth (NFOV or WFOV mode)");
  }
  KINMOCAP_RETURN_IF_ERROR(EnumField(f,
                                     "color_resolution",
                                     &rig->color_resolution,
                                     &ColorResolutionFromName,
                                     "OFF, 720P, 1080P, 1440P, 1536P, 2160P, 3072P"));
  if (const Json* fps = f.Find("fps")) {
    if (!fps->is_number()) return FieldError(f.PathOf("fps"), "expected a number, got " + TypeName(*fps));
    const double value = fps->get<double>();
    if (value != 5.0 && value != 15.0 && value != 30.0) {
      return FieldError(f.PathOf("fps"), "must be 5, 15 or 30, got " + FormatNumber(value));
    }
    rig->fps = value;
  }
  if ((rig->depth_mode == DepthMode::kWfovUnbinned || rig->color_resolution == ColorResolution::k3072p) &&
      rig->fps > 15.0) {
    return FieldError(f.PathOf("fps"), "WFOV_UNBINNED depth and 3072P colour run at most 15 fps");
  }
  KINMOCAP_RETURN_IF_ERROR(f.Integer(
      "master_depth_delay_off_color_us", &rig->master_depth_delay_off_color_us, Between(-33333, 33333)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Integer("subordinate_delay_step_us", &rig->subordinate_delay_step_us, Between(0, 10000)));
  KINMOCAP_RETURN_IF_ERROR(f.Integer("subordinate_depth_delay_off_color_us",
                                     &rig->subordinate_depth_delay_off_color_us,
                                     Between(-33333, 33333)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("timestamp_jitter_us", &rig->timestamp_jitter_us, Between(0, 1000)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Integer("device_clock_start_us", &rig->device_clock_start_us, NonNegative(1e15)));
  if (const Json* offsets = ArrayField(f, "clock_offsets_us", &status)) {
    rig->clock_offset_us.clear();
    for (size_t i = 0; i < offsets->size(); ++i) {
      const Json& v = (*offsets)[i];
      if (!v.is_number_integer() || std::llabs(v.get<std::int64_t>()) > 10'000'000) {
        return FieldError(Element(f.PathOf("clock_offsets_us"), i),
                          "expected an integer within ±10000000 µs");
      }
      rig->clock_offset_us.push_back(v.get<std::int64_t>());
    }
  }
  KINMOCAP_RETURN_IF_ERROR(status);
  if (const Json* drifts = ArrayField(f, "clock_drift_ppm", &status)) {
    rig->clock_drift_ppm.clear();
    for (size_t i = 0; i < drifts->size(); ++i) {
      const Json& v = (*drifts)[i];
      if (!v.is_number() || !(std::abs(v.get<double>()) <= 1000.0)) {
        return FieldError(Element(f.PathOf("clock_drift_ppm"), i), "expected a number within ±1000 ppm");
      }
      rig->clock_drift_ppm.push_back(v.get<double>());
    }
  }
  KINMOCAP_RETURN_IF_ERROR(status);
  const std::pair<std::string_view, size_t> per_device_lists[] = {
      {"clock_offsets_us", rig->clock_offset_us.size()}, {"clock_drift_ppm", rig->clock_drift_ppm.size()}};
  for (const auto& [key, list_size] : per_device_lists) {
    if (list_size != 0 && static_cast<int>(list_size) != rig->num_devices) {
      return FieldError(f.PathOf(key),
                        "needs one entry per device (" + std::to_string(rig->num_devices) + "), got " +
                            std::to_string(list_size));
    }
  }
  if (const Json* perturbation = f.Find("calibration_perturbation")) {
    KINMOCAP_RETURN_IF_ERROR(ParseCalibrationPerturbation(
        *perturbation, f.PathOf("calibration_perturbation"), &rig->calibration_perturbation));
  }
  return f.Finish();
}

Status ParseMotion(const Json& j, const std::string& path, const Context& context, MotionOptions* m) {
  KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(j, path));
  Fields f(j, path);
  KINMOCAP_RETURN_IF_ERROR(EnumField(f,
                                     "type",
                                     &m->type,
                                     &MotionTypeFromName,
                                     "standing, t_pose, walk_circle, squats, arm_raises, turn_on_spot, bvh"));
  KINMOCAP_RETURN_IF_ERROR(f.Vector<2>("position_mm", &m->position_mm));
  KINMOCAP_RETURN_IF_ERROR(f.Number("heading_deg", &m->heading_deg, Between(-360, 360)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("sway_mm", &m->sway_mm, Between(0, 200)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("walk_radius_mm", &m->walk_radius_mm, Positive(10000)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("walk_speed_mm_per_s", &m->walk_speed_mm_per_s, Positive(3000)));
  KINMOCAP_RETURN_IF_ERROR(f.Bool("walk_counter_clockwise", &m->walk_counter_clockwise));
  KINMOCAP_RETURN_IF_ERROR(f.Number("period_s", &m->period_s, Between(0.5, 60)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("squat_depth_deg", &m->squat_depth_deg, Between(10, 140)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("turn_rate_deg_per_s", &m->turn_rate_deg_per_s, Between(-720, 720)));
  if (m->turn_rate_deg_per_s == 0.0) return FieldError(f.PathOf("turn_rate_deg_per_s"), "must not be 0");
  // BVH keys.
  BvhMappingOptions& mapping = m->bvh.mapping;
  KINMOCAP_RETURN_IF_ERROR(f.Number("unit_mm", &mapping.unit_mm, Positive(1e4)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("scale_to_height_mm", &mapping.scale_to_height_mm, Between(0, 2500)));
  if (mapping.scale_to_height_mm != 0.0 && mapping.scale_to_height_mm < 500.0) {
    return FieldError(f.PathOf("scale_to_height_mm"), "must be 0 (keep the recorded size) or in [500, 2500]");
  }
  KINMOCAP_RETURN_IF_ERROR(f.Bool("center", &mapping.center));
  KINMOCAP_RETURN_IF_ERROR(f.Number("yaw_deg", &mapping.yaw_deg, Between(-360, 360)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("ankle_height_mm", &mapping.ankle_height_mm, Between(0, 300)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("start_s", &mapping.start_s, NonNegative()));
  KINMOCAP_RETURN_IF_ERROR(
      EnumField(f, "loop", &mapping.loop, &BvhLoopModeFromName, "hold, loop, ping_pong"));
  std::string file;
  const bool has_file = f.Find("file") != nullptr;
  KINMOCAP_RETURN_IF_ERROR(f.String("file", &file));
  mapping.position_mm = m->position_mm;
  if (m->type == MotionType::kBvh) {
    if (!has_file || file.empty()) return FieldError(f.PathOf("file"), "required for motion type bvh");
    std::filesystem::path bvh_path(file);
    if (bvh_path.is_relative()) bvh_path = context.base_dir / bvh_path;
    bvh_path = bvh_path.lexically_normal();
    StatusOr<BvhMotion> clip = ReadBvhFile(bvh_path);
    if (!clip.ok()) return clip.status().WithPrefix(f.PathOf("file"));
    StatusOr<AzureJointTrack> track = MapBvhToAzure(*clip, mapping);
    if (!track.ok()) return track.status().WithPrefix(f.PathOf("file") + ": " + bvh_path.string());
    m->bvh.clip = std::make_shared<const BvhMotion>(std::move(clip).value());
    m->bvh.source_path = bvh_path.string();
  } else if (has_file) {
    return FieldError(f.PathOf("file"), "only allowed for motion type bvh");
  }
  return f.Finish();
}

Status ParsePerson(const Json& j, const std::string& path, const Context& context, PersonOptions* person) {
  KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(j, path));
  Fields f(j, path);
  KINMOCAP_RETURN_IF_ERROR(f.Number("height_mm", &person->height_mm, Between(500, 2500)));
  if (const Json* motion = f.Find("motion")) {
    KINMOCAP_RETURN_IF_ERROR(ParseMotion(*motion, f.PathOf("motion"), context, &person->motion));
  }
  return f.Finish();
}

Status ParsePhase(const Json& j, const std::string& path, PhaseOptions* phase) {
  KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(j, path));
  Fields f(j, path);
  KINMOCAP_RETURN_IF_ERROR(f.String("name", &phase->name));
  if (phase->name.empty()) return FieldError(f.PathOf("name"), "required (non-empty)");
  KINMOCAP_RETURN_IF_ERROR(f.Number("start_s", &phase->start_s, NonNegative()));
  KINMOCAP_RETURN_IF_ERROR(f.Number("end_s", &phase->end_s, NonNegative()));
  if (!(phase->end_s > phase->start_s)) return FieldError(f.PathOf("end_s"), "must be after start_s");
  return f.Finish();
}

Status ParseWindow(Fields& f, int num_devices, int* device, double* start_s, double* end_s) {
  KINMOCAP_RETURN_IF_ERROR(f.Integer("device", device, Between(0, 8)));
  if (*device >= num_devices) {
    return FieldError(f.PathOf("device"), "no such device (the rig has " + std::to_string(num_devices) + ")");
  }
  KINMOCAP_RETURN_IF_ERROR(f.Number("start_s", start_s, NonNegative()));
  KINMOCAP_RETURN_IF_ERROR(f.Number("end_s", end_s, NonNegative()));
  if (!(*end_s > *start_s)) return FieldError(f.PathOf("end_s"), "must be after start_s");
  return Status::Ok();
}

Status ParseEffects(const Json& j, const std::string& path, int num_devices, EffectsOptions* e) {
  KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(j, path));
  Fields f(j, path);
  KINMOCAP_RETURN_IF_ERROR(f.Bool("field_of_view", &e->field_of_view));
  KINMOCAP_RETURN_IF_ERROR(f.Bool("self_occlusion", &e->self_occlusion));
  KINMOCAP_RETURN_IF_ERROR(f.Integer("min_visible_joints", &e->min_visible_joints, Between(1, 32)));
  Status status;
  if (const Json* list = ArrayField(f, "occluders", &status)) {
    e->occluders.clear();
    for (size_t i = 0; i < list->size(); ++i) {
      const std::string element = Element(f.PathOf("occluders"), i);
      KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject((*list)[i], element));
      Fields o((*list)[i], element);
      OccluderOptions occluder;
      KINMOCAP_RETURN_IF_ERROR(
          ParseWindow(o, num_devices, &occluder.device, &occluder.start_s, &occluder.end_s));
      KINMOCAP_RETURN_IF_ERROR(o.Vector<3>("center_in_device_mm", &occluder.center_in_device_mm));
      if (!(occluder.center_in_device_mm.z() > 0.0)) {
        return FieldError(o.PathOf("center_in_device_mm"),
                          "the panel must be in front of the device (z > 0)");
      }
      KINMOCAP_RETURN_IF_ERROR(o.Number("width_mm", &occluder.width_mm, Positive()));
      KINMOCAP_RETURN_IF_ERROR(o.Number("height_mm", &occluder.height_mm, Positive()));
      KINMOCAP_RETURN_IF_ERROR(o.Finish());
      e->occluders.push_back(occluder);
    }
  }
  KINMOCAP_RETURN_IF_ERROR(status);
  if (const Json* list = ArrayField(f, "strong_light", &status)) {
    e->strong_light.clear();
    for (size_t i = 0; i < list->size(); ++i) {
      const std::string element = Element(f.PathOf("strong_light"), i);
      KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject((*list)[i], element));
      Fields s((*list)[i], element);
      StrongLightOptions light;
      KINMOCAP_RETURN_IF_ERROR(ParseWindow(s, num_devices, &light.device, &light.start_s, &light.end_s));
      KINMOCAP_RETURN_IF_ERROR(s.Finish());
      e->strong_light.push_back(light);
    }
  }
  KINMOCAP_RETURN_IF_ERROR(status);
  if (const Json* drops = f.Find("frame_drops")) {
    KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(*drops, f.PathOf("frame_drops")));
    Fields d(*drops, f.PathOf("frame_drops"));
    KINMOCAP_RETURN_IF_ERROR(d.Bool("enabled", &e->frame_drops.enabled));
    KINMOCAP_RETURN_IF_ERROR(d.Number("probability", &e->frame_drops.probability, Between(0, 0.5)));
    KINMOCAP_RETURN_IF_ERROR(d.Finish());
  }
  if (const Json* swap = f.Find("left_right_swap")) {
    KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(*swap, f.PathOf("left_right_swap")));
    Fields s(*swap, f.PathOf("left_right_swap"));
    KINMOCAP_RETURN_IF_ERROR(s.Bool("enabled", &e->left_right_swap.enabled));
    KINMOCAP_RETURN_IF_ERROR(s.Number("enter_deg", &e->left_right_swap.enter_deg, Between(90, 180)));
    KINMOCAP_RETURN_IF_ERROR(s.Number("exit_deg", &e->left_right_swap.exit_deg, Between(0, 180)));
    KINMOCAP_RETURN_IF_ERROR(s.Bool("face_towards_camera", &e->left_right_swap.face_towards_camera));
    if (e->left_right_swap.exit_deg > e->left_right_swap.enter_deg) {
      return FieldError(s.PathOf("exit_deg"), "must not exceed enter_deg");
    }
    KINMOCAP_RETURN_IF_ERROR(s.Finish());
  }
  if (const Json* ids = f.Find("id_changes")) {
    KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(*ids, f.PathOf("id_changes")));
    Fields s(*ids, f.PathOf("id_changes"));
    KINMOCAP_RETURN_IF_ERROR(s.Bool("enabled", &e->id_changes.enabled));
    KINMOCAP_RETURN_IF_ERROR(s.Integer("min_lost_frames", &e->id_changes.min_lost_frames, Between(1, 1e6)));
    KINMOCAP_RETURN_IF_ERROR(s.Finish());
  }
  return f.Finish();
}

Status ParseNoise(const Json& j, const std::string& path, SimulatorNoiseOptions* n) {
  KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(j, path));
  Fields f(j, path);
  KINMOCAP_RETURN_IF_ERROR(f.Bool("enabled", &n->enabled));
  KINMOCAP_RETURN_IF_ERROR(f.Number("bone_scale_range", &n->bone_scale_range, Between(0, 0.2)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("bone_scale_noise_std", &n->bone_scale_noise_std, Between(0, 0.2)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Number("bone_scale_correlation_time_s", &n->bone_scale_correlation_time_s, Positive(60)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Number("bone_direction_bias_std_deg", &n->bone_direction_bias_std_deg, Between(0, 30)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("trunk_direction_factor", &n->trunk_direction_factor, Between(0, 1)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Number("bone_direction_noise_std_deg", &n->bone_direction_noise_std_deg, Between(0, 30)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Number("bone_direction_correlation_time_s", &n->bone_direction_correlation_time_s, Positive(10)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("base_std_mm", &n->base_std_mm, Between(0, 200)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("std_per_m_mm", &n->std_per_m_mm, Between(0, 100)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("axial_std_factor", &n->axial_std_factor, Between(0, 10)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("correlation_time_s", &n->correlation_time_s, Positive(10)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("body_noise_fraction", &n->body_noise_fraction, Between(0, 1)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("surface_bias_mm", &n->surface_bias_mm, Between(-100, 100)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("surface_bias_spread_mm", &n->surface_bias_spread_mm, Between(0, 100)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Number("systematic_depth_offset_mm", &n->systematic_depth_offset_mm, Between(0, 100)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("systematic_depth_scale", &n->systematic_depth_scale, Between(0, 0.05)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("per_joint_bias_std_mm", &n->per_joint_bias_std_mm, Between(0, 100)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("occluded_std_mm", &n->occluded_std_mm, Between(0, 500)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Number("occluded_correlation_time_s", &n->occluded_correlation_time_s, Positive(10)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("occluded_bias_mm", &n->occluded_bias_mm, Between(0, 500)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("occlusion_blend_time_s", &n->occlusion_blend_time_s, Positive(10)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Number("out_of_view_error_factor", &n->out_of_view_error_factor, Between(0, 20)));
  KINMOCAP_RETURN_IF_ERROR(
      f.Number("strong_light_extra_std_mm", &n->strong_light_extra_std_mm, Between(0, 500)));
  return f.Finish();
}

Status ParseScenario(const Json& root, const Context& context, SimulatorOptions* options) {
  KINMOCAP_RETURN_IF_ERROR(Fields::RequireObject(root, ""));
  Fields f(root, "");
  if (const Json* version = f.Find("version")) {
    if (!version->is_number_integer() || version->get<std::int64_t>() != kScenarioFormatVersion) {
      return FieldError(
          "version",
          "unsupported scenario version (expected " + std::to_string(kScenarioFormatVersion) + ")");
    }
  }
  std::string preset_name;
  KINMOCAP_RETURN_IF_ERROR(f.String("preset", &preset_name));
  if (!preset_name.empty()) {
    StatusOr<SimulatorOptions> preset = PresetByName(preset_name);
    if (!preset.ok()) return FieldError("preset", preset.status().message());
    *options = std::move(preset).value();
  }
  KINMOCAP_RETURN_IF_ERROR(f.Integer("seed", &options->seed, Between(-1, 9.0e18)));
  KINMOCAP_RETURN_IF_ERROR(f.Number("duration_s", &options->duration_s, Positive(3600)));
  if (const Json* rig = f.Find("rig")) KINMOCAP_RETURN_IF_ERROR(ParseRig(*rig, "rig", &options->rig));
  if (options->duration_s * options->rig.fps < 1.0) {
    return FieldError("duration_s", "must cover at least one capture (1 / fps)");
  }
  Status status;
  if (const Json* people = ArrayField(f, "people", &status)) {
    if (people->empty()) return FieldError("people", "needs at least one person");
    if (people->size() > 8) return FieldError("people", "at most 8 people");
    options->people.clear();
    for (size_t i = 0; i < people->size(); ++i) {
      PersonOptions person;
      KINMOCAP_RETURN_IF_ERROR(ParsePerson((*people)[i], Element("people", i), context, &person));
      options->people.push_back(std::move(person));
    }
  }
  KINMOCAP_RETURN_IF_ERROR(status);
  if (const Json* phases = ArrayField(f, "phases", &status)) {
    options->phases.clear();
    for (size_t i = 0; i < phases->size(); ++i) {
      PhaseOptions phase;
      KINMOCAP_RETURN_IF_ERROR(ParsePhase((*phases)[i], Element("phases", i), &phase));
      options->phases.push_back(std::move(phase));
    }
  }
  KINMOCAP_RETURN_IF_ERROR(status);
  if (const Json* effects = f.Find("effects")) {
    KINMOCAP_RETURN_IF_ERROR(ParseEffects(*effects, "effects", options->rig.num_devices, &options->effects));
  }
  // A preset's effect windows may name devices the overriding rig does not have.
  for (size_t i = 0; i < options->effects.occluders.size(); ++i) {
    if (options->effects.occluders[i].device >= options->rig.num_devices) {
      return FieldError(Element("effects.occluders", i) + ".device",
                        "no such device (the rig has " + std::to_string(options->rig.num_devices) + ")");
    }
  }
  for (size_t i = 0; i < options->effects.strong_light.size(); ++i) {
    if (options->effects.strong_light[i].device >= options->rig.num_devices) {
      return FieldError(Element("effects.strong_light", i) + ".device",
                        "no such device (the rig has " + std::to_string(options->rig.num_devices) + ")");
    }
  }
  if (const Json* noise = f.Find("noise"))
    KINMOCAP_RETURN_IF_ERROR(ParseNoise(*noise, "noise", &options->noise));
  KINMOCAP_RETURN_IF_ERROR(f.Finish());
  try {
    options->Check();
  } catch (const std::invalid_argument& error) {
    return InvalidArgumentError(std::string("invalid scenario: ") + error.what());
  }
  return Status::Ok();
}

// --- writer ---------------------------------------------------------------------------------------

OrderedJson Vec(const Eigen::Vector2d& v) { return OrderedJson::array({v.x(), v.y()}); }
OrderedJson Vec(const Eigen::Vector3d& v) { return OrderedJson::array({v.x(), v.y(), v.z()}); }

OrderedJson RigToJson(const RigOptions& rig) {
  OrderedJson j;
  j["devices"] = rig.num_devices;
  j["placement"] = std::string(PlacementPresetName(rig.placement));
  j["radius_mm"] = rig.radius_mm;
  j["center_mm"] = Vec(rig.center_mm);
  j["height_mm"] = rig.height_mm;
  j["look_at_height_mm"] = rig.look_at_height_mm;
  j["arc_deg"] = rig.arc_deg;
  if (rig.placement == PlacementPreset::kExplicit) {
    OrderedJson poses = OrderedJson::array();
    for (const Rigid3d& pose : rig.world_from_device_depth) {
      OrderedJson p;
      p["position_mm"] = Vec(pose.translation_mm);
      p["rotation_wxyz"] =
          OrderedJson::array({pose.rotation.w(), pose.rotation.x(), pose.rotation.y(), pose.rotation.z()});
      poses.push_back(p);
    }
    j["poses"] = poses;
  }
  j["depth_mode"] = std::string(DepthModeName(rig.depth_mode));
  j["color_resolution"] = std::string(ColorResolutionName(rig.color_resolution));
  j["fps"] = rig.fps;
  j["master_depth_delay_off_color_us"] = rig.master_depth_delay_off_color_us;
  j["subordinate_delay_step_us"] = rig.subordinate_delay_step_us;
  j["subordinate_depth_delay_off_color_us"] = rig.subordinate_depth_delay_off_color_us;
  j["timestamp_jitter_us"] = rig.timestamp_jitter_us;
  j["device_clock_start_us"] = rig.device_clock_start_us;
  j["clock_offsets_us"] = rig.clock_offset_us;
  j["clock_drift_ppm"] = rig.clock_drift_ppm;
  const CalibrationPerturbationOptions& p = rig.calibration_perturbation;
  j["calibration_perturbation"] = {
      {"enabled", p.enabled},
      {"focal_relative_std", p.focal_relative_std},
      {"principal_point_std_px", p.principal_point_std_px},
      {"color_from_depth_rotation_std_deg", p.color_from_depth_rotation_std_deg},
      {"color_from_depth_translation_std_mm", p.color_from_depth_translation_std_mm}};
  return j;
}

OrderedJson MotionToJson(const MotionOptions& m) {
  OrderedJson j;
  j["type"] = std::string(MotionTypeName(m.type));
  if (m.type == MotionType::kBvh) {
    const BvhMappingOptions& b = m.bvh.mapping;
    j["file"] = m.bvh.source_path;
    j["position_mm"] = Vec(b.position_mm);
    j["unit_mm"] = b.unit_mm;
    j["scale_to_height_mm"] = b.scale_to_height_mm;
    j["center"] = b.center;
    j["yaw_deg"] = b.yaw_deg;
    j["ankle_height_mm"] = b.ankle_height_mm;
    j["start_s"] = b.start_s;
    j["loop"] = std::string(BvhLoopModeName(b.loop));
    return j;
  }
  j["position_mm"] = Vec(m.position_mm);
  j["heading_deg"] = m.heading_deg;
  j["sway_mm"] = m.sway_mm;
  j["walk_radius_mm"] = m.walk_radius_mm;
  j["walk_speed_mm_per_s"] = m.walk_speed_mm_per_s;
  j["walk_counter_clockwise"] = m.walk_counter_clockwise;
  j["period_s"] = m.period_s;
  j["squat_depth_deg"] = m.squat_depth_deg;
  j["turn_rate_deg_per_s"] = m.turn_rate_deg_per_s;
  return j;
}

OrderedJson EffectsToJson(const EffectsOptions& e) {
  OrderedJson j;
  j["field_of_view"] = e.field_of_view;
  j["self_occlusion"] = e.self_occlusion;
  j["min_visible_joints"] = e.min_visible_joints;
  OrderedJson occluders = OrderedJson::array();
  for (const OccluderOptions& o : e.occluders) {
    occluders.push_back({{"device", o.device},
                         {"start_s", o.start_s},
                         {"end_s", o.end_s},
                         {"center_in_device_mm", Vec(o.center_in_device_mm)},
                         {"width_mm", o.width_mm},
                         {"height_mm", o.height_mm}});
  }
  j["occluders"] = occluders;
  OrderedJson lights = OrderedJson::array();
  for (const StrongLightOptions& s : e.strong_light) {
    lights.push_back({{"device", s.device}, {"start_s", s.start_s}, {"end_s", s.end_s}});
  }
  j["strong_light"] = lights;
  j["frame_drops"] = {{"enabled", e.frame_drops.enabled}, {"probability", e.frame_drops.probability}};
  j["left_right_swap"] = {{"enabled", e.left_right_swap.enabled},
                          {"enter_deg", e.left_right_swap.enter_deg},
                          {"exit_deg", e.left_right_swap.exit_deg},
                          {"face_towards_camera", e.left_right_swap.face_towards_camera}};
  j["id_changes"] = {{"enabled", e.id_changes.enabled}, {"min_lost_frames", e.id_changes.min_lost_frames}};
  return j;
}

OrderedJson NoiseToJson(const SimulatorNoiseOptions& n) {
  OrderedJson j;
  j["enabled"] = n.enabled;
  j["bone_scale_range"] = n.bone_scale_range;
  j["bone_scale_noise_std"] = n.bone_scale_noise_std;
  j["bone_scale_correlation_time_s"] = n.bone_scale_correlation_time_s;
  j["bone_direction_bias_std_deg"] = n.bone_direction_bias_std_deg;
  j["trunk_direction_factor"] = n.trunk_direction_factor;
  j["bone_direction_noise_std_deg"] = n.bone_direction_noise_std_deg;
  j["bone_direction_correlation_time_s"] = n.bone_direction_correlation_time_s;
  j["base_std_mm"] = n.base_std_mm;
  j["std_per_m_mm"] = n.std_per_m_mm;
  j["axial_std_factor"] = n.axial_std_factor;
  j["correlation_time_s"] = n.correlation_time_s;
  j["body_noise_fraction"] = n.body_noise_fraction;
  j["surface_bias_mm"] = n.surface_bias_mm;
  j["surface_bias_spread_mm"] = n.surface_bias_spread_mm;
  j["systematic_depth_offset_mm"] = n.systematic_depth_offset_mm;
  j["systematic_depth_scale"] = n.systematic_depth_scale;
  j["per_joint_bias_std_mm"] = n.per_joint_bias_std_mm;
  j["occluded_std_mm"] = n.occluded_std_mm;
  j["occluded_correlation_time_s"] = n.occluded_correlation_time_s;
  j["occluded_bias_mm"] = n.occluded_bias_mm;
  j["occlusion_blend_time_s"] = n.occlusion_blend_time_s;
  j["out_of_view_error_factor"] = n.out_of_view_error_factor;
  j["strong_light_extra_std_mm"] = n.strong_light_extra_std_mm;
  return j;
}

}  // namespace

StatusOr<SimulatorOptions> ParseScenarioJson(std::string_view text,
                                             const std::filesystem::path& base_dir,
                                             std::string_view name_for_errors) {
  const std::string prefix = name_for_errors.empty() ? "" : std::string(name_for_errors);
  auto with_prefix = [&](const Status& status) {
    return prefix.empty() ? status : status.WithPrefix(prefix);
  };
  Json root;
  try {
    root = Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& error) {
    return with_prefix(InvalidArgumentError("JSON syntax error at byte " + std::to_string(error.byte) + ": " +
                                            std::string(error.what())));
  } catch (const Json::exception& error) {  // e.g. a number beyond double's range
    return with_prefix(InvalidArgumentError("invalid JSON: " + std::string(error.what())));
  }
  SimulatorOptions options;
  Context context{base_dir};
  const Status status = ParseScenario(root, context, &options);
  if (!status.ok()) return with_prefix(status);
  return options;
}

StatusOr<SimulatorOptions> ReadScenarioFile(const std::filesystem::path& path) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseScenarioJson(text, path.parent_path(), path.string());
}

std::string SimulatorOptionsToJson(const SimulatorOptions& options) {
  OrderedJson j;
  j["version"] = kScenarioFormatVersion;
  j["seed"] = options.seed;
  j["duration_s"] = options.duration_s;
  j["rig"] = RigToJson(options.rig);
  OrderedJson people = OrderedJson::array();
  for (const PersonOptions& person : options.people) {
    people.push_back({{"height_mm", person.height_mm}, {"motion", MotionToJson(person.motion)}});
  }
  j["people"] = people;
  OrderedJson phases = OrderedJson::array();
  for (const PhaseOptions& phase : options.phases) {
    phases.push_back({{"name", phase.name}, {"start_s", phase.start_s}, {"end_s", phase.end_s}});
  }
  j["phases"] = phases;
  j["effects"] = EffectsToJson(options.effects);
  j["noise"] = NoiseToJson(options.noise);
  return j.dump(2) + "\n";
}

}  // namespace kinmocap
