#include "kinmocap/io/calibration_file.h"

#include "kinmocap/camera/physical_limits.h"
#include "kinmocap/io/file_util.h"

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

namespace kinmocap {
namespace {

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;

constexpr std::string_view kFormatName = "kinmocap rig calibration";
constexpr double kOrthonormalTolerance = 1e-3;  // max |R^T R - I|
constexpr double kLastRowTolerance = 1e-9;
constexpr double kRepresentationToleranceRad = 1e-3;  // quaternion / Rodrigues vs matrix
constexpr double kMasterIdentityTolerance = 1e-6;     // mm and rad

const std::string kMasterColorFromMasterDepth = "master_color_from_master_depth";
const std::string kMasterDepthFromDeviceDepth = "master_depth_from_device_depth";
const std::string kWorldFromMasterColor = "world_from_master_color";
const std::string kWorldFrame = "world_frame";

// ----------------------------------------------------------------------------- writing.
void PutTransform(OrderedJson& object, const std::string& base, const Rigid3d& target_from_source) {
  const Eigen::Matrix4d m = target_from_source.ToMatrix4();
  OrderedJson rows = OrderedJson::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  object[base + "_mm"] = rows;
  const Eigen::Quaterniond& q = target_from_source.rotation;
  object[base + "_rotation_wxyz"] = {q.w(), q.x(), q.y(), q.z()};
  const Eigen::Vector3d rodrigues = RotationToRodrigues(q);
  object[base + "_rodrigues_rad"] = {rodrigues.x(), rodrigues.y(), rodrigues.z()};
}

// Puts every array that holds only numbers on one line ("[1.0, 0.0, 0.0, 12.5]") so a 4x4
// matrix reads as four rows. Input is nlohmann's indented dump; strings are left untouched.
std::string CollapseNumberArrays(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      out += c;
      if (c == '\\' && i + 1 < text.size()) {
        out += text[++i];
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
      out += c;
      continue;
    }
    if (c == '[') {
      std::size_t end = i + 1;
      bool numbers_only = true;
      while (end < text.size() && text[end] != ']') {
        const char d = text[end];
        if (d == '[' || d == '{' || d == '"' || d == 't' || d == 'f' || d == 'n') {
          numbers_only = false;
          break;
        }
        ++end;
      }
      if (numbers_only && end < text.size()) {
        out += '[';
        bool need_space = false;
        for (std::size_t k = i + 1; k < end; ++k) {
          const char d = text[k];
          if (d == ' ' || d == '\n' || d == '\r' || d == '\t') continue;
          if (need_space) out += ' ';
          need_space = false;
          out += d;
          if (d == ',') need_space = true;
        }
        out += ']';
        i = end;
        continue;
      }
    }
    out += c;
  }
  return out;
}

// ----------------------------------------------------------------------------- reading.
class Reader {
 public:
  explicit Reader(std::string_view name) : name_(name) {}

  Status Error(const std::string& path, const std::string& what) const {
    return InvalidArgumentError(name_ + ": " + path + ": " + what);
  }

  Status CheckKeys(const Json& object, const std::string& path, const std::set<std::string>& allowed) const {
    for (const auto& [key, value] : object.items()) {
      if (!allowed.contains(key)) {
        return Error(path.empty() ? key : path + "." + key, "unknown key");
      }
    }
    return Status::Ok();
  }

  // Every element a finite number (nlohmann turns NaN/inf into null when writing).
  Status ReadNumbers(const Json& value,
                     const std::string& path,
                     std::size_t count,
                     const std::string& expected,
                     double* out) const {
    if (!value.is_array() || value.size() != count) return Error(path, "expected " + expected);
    for (std::size_t i = 0; i < count; ++i) {
      if (!value[i].is_number()) return Error(path, "expected " + expected);
      out[i] = value[i].get<double>();
      if (!std::isfinite(out[i])) return Error(path, "expected " + expected);
    }
    return Status::Ok();
  }

  StatusOr<Eigen::Matrix4d> ReadMatrix4(const Json& value, const std::string& path) const {
    const std::string expected = "expected 4x4 numbers (4 rows of 4, row-major)";
    Eigen::Matrix4d m;
    if (value.is_array() && value.size() == 16) {  // also accept a flat row-major list
      double flat[16];
      KINMOCAP_RETURN_IF_ERROR(ReadNumbers(value, path, 16, "4x4 numbers", flat));
      for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = flat[i];
      return m;
    }
    if (!value.is_array() || value.size() != 4) return Error(path, expected);
    for (int r = 0; r < 4; ++r) {
      double row[4];
      if (!ReadNumbers(value[r], path, 4, "", row).ok()) return Error(path, expected);
      for (int c = 0; c < 4; ++c) m(r, c) = row[c];
    }
    return m;
  }

  // Reads base_mm (required) and the optional base_rotation_wxyz / base_rodrigues_rad.
  StatusOr<Rigid3d> ReadTransform(const Json& object,
                                  const std::string& path,
                                  const std::string& base) const {
    const std::string prefix = path.empty() ? "" : path + ".";
    const std::string matrix_key = base + "_mm";
    const auto matrix_it = object.find(matrix_key);
    if (matrix_it == object.end()) return Error(prefix + matrix_key, "missing");
    KINMOCAP_ASSIGN_OR_RETURN(const Eigen::Matrix4d m, ReadMatrix4(*matrix_it, prefix + matrix_key));
    if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > kLastRowTolerance) {
      return Error(prefix + matrix_key, "last row must be 0 0 0 1 (a rigid transform)");
    }
    const Eigen::Matrix3d r = m.block<3, 3>(0, 0);
    const double orthonormal_error = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (orthonormal_error > kOrthonormalTolerance) {
      return Error(prefix + matrix_key,
                   "rotation block is not orthonormal (max |R^T R - I| = " +
                       std::to_string(orthonormal_error) + ", tolerance 1e-3): not rigid");
    }
    if (r.determinant() < 0)
      return Error(prefix + matrix_key, "rotation block is a reflection (determinant < 0)");
    KINMOCAP_RETURN_IF_ERROR(CheckTranslation(m.block<3, 1>(0, 3), prefix + matrix_key).WithPrefix(name_));
    Rigid3d transform = Rigid3d::FromRotationMatrix(r, m.block<3, 1>(0, 3));

    const std::string quaternion_key = base + "_rotation_wxyz";
    if (const auto it = object.find(quaternion_key); it != object.end()) {
      double wxyz[4];
      KINMOCAP_RETURN_IF_ERROR(ReadNumbers(*it, prefix + quaternion_key, 4, "4 numbers w, x, y, z", wxyz));
      Eigen::Quaterniond q(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
      KINMOCAP_RETURN_IF_ERROR(
          CheckUnitQuaternion(wxyz[0], wxyz[1], wxyz[2], wxyz[3], prefix + quaternion_key).WithPrefix(name_));
      if (std::abs(q.norm() - 1.0) > 1e-12) q.normalize();
      const double disagreement_rad =
          RotationDistanceDeg(Rigid3d(q, transform.translation_mm), transform) * M_PI / 180;
      if (disagreement_rad > kRepresentationToleranceRad) {
        return Error(prefix + quaternion_key,
                     "disagrees with " + matrix_key + " by " + std::to_string(disagreement_rad) + " rad");
      }
      transform.rotation = q;  // as written: exact round trip
    }
    const std::string rodrigues_key = base + "_rodrigues_rad";
    if (const auto it = object.find(rodrigues_key); it != object.end()) {
      double v[3];
      KINMOCAP_RETURN_IF_ERROR(
          ReadNumbers(*it, prefix + rodrigues_key, 3, "3 numbers (axis * angle, rad)", v));
      const Rigid3d from_rodrigues(RodriguesToRotation(Eigen::Vector3d(v[0], v[1], v[2])),
                                   transform.translation_mm);
      const double disagreement_rad = RotationDistanceDeg(from_rodrigues, transform) * M_PI / 180;
      if (disagreement_rad > kRepresentationToleranceRad) {
        return Error(prefix + rodrigues_key,
                     "disagrees with " + matrix_key + " by " + std::to_string(disagreement_rad) + " rad");
      }
    }
    return transform;
  }

  Status ReadNonNegative(const Json& object,
                         const std::string& path,
                         const std::string& key,
                         double* out) const {
    const auto it = object.find(key);
    if (it == object.end()) return Status::Ok();
    if (!it->is_number() || !std::isfinite(it->get<double>()) || it->get<double>() < 0) {
      return Error(path + "." + key, "expected a non-negative number");
    }
    *out = it->get<double>();
    return Status::Ok();
  }

  Status ReadCount(const Json& object, const std::string& path, const std::string& key, int* out) const {
    const auto it = object.find(key);
    if (it == object.end()) return Status::Ok();
    if (!it->is_number_integer() || it->get<std::int64_t>() < 0 ||
        (it->is_number_unsigned() && it->get<std::uint64_t>() > std::numeric_limits<int>::max()) ||
        it->get<std::int64_t>() > std::numeric_limits<int>::max()) {
      return Error(path + "." + key, "expected a non-negative integer");
    }
    *out = it->get<int>();
    return Status::Ok();
  }

  StatusOr<DeviceExtrinsics> ReadDevice(const Json& object, const std::string& path) const {
    if (!object.is_object()) return Error(path, "expected an object");
    const std::string& base = kMasterDepthFromDeviceDepth;
    KINMOCAP_RETURN_IF_ERROR(CheckKeys(object,
                                       path,
                                       {"serial",
                                        "role",
                                        "method",
                                        base + "_mm",
                                        base + "_rotation_wxyz",
                                        base + "_rodrigues_rad",
                                        "residual_rms_mm",
                                        "residual_median_mm",
                                        "frames_used",
                                        "joint_pairs_used",
                                        "joint_pairs_rejected",
                                        "reprojection_rms_px",
                                        "views_used",
                                        "views_rejected",
                                        "rotation_sigma_deg",
                                        "translation_sigma_mm",
                                        "depth_offset_mm",
                                        "depth_offset_sigma_mm"}));
    DeviceExtrinsics device;
    const auto serial = object.find("serial");
    if (serial == object.end()) return Error(path + ".serial", "missing");
    if (!serial->is_string() || serial->get<std::string>().empty()) {
      return Error(path + ".serial", "expected a non-empty string");
    }
    device.serial = serial->get<std::string>();
    const auto role = object.find("role");
    if (role == object.end()) return Error(path + ".role", "missing");
    const std::optional<DeviceRole> parsed_role =
        role->is_string() ? DeviceRoleFromName(role->get<std::string>()) : std::nullopt;
    if (!parsed_role) return Error(path + ".role", "expected \"MASTER\", \"SUBORDINATE\" or \"STANDALONE\"");
    device.role = *parsed_role;
    if (const auto method = object.find("method"); method != object.end()) {
      if (!method->is_string()) return Error(path + ".method", "expected a string");
      device.method = method->get<std::string>();
    }
    KINMOCAP_ASSIGN_OR_RETURN(device.master_depth_from_device_depth, ReadTransform(object, path, base));
    KINMOCAP_RETURN_IF_ERROR(ReadNonNegative(object, path, "residual_rms_mm", &device.residual_rms_mm));
    KINMOCAP_RETURN_IF_ERROR(ReadNonNegative(object, path, "residual_median_mm", &device.residual_median_mm));
    KINMOCAP_RETURN_IF_ERROR(ReadCount(object, path, "frames_used", &device.frames_used));
    KINMOCAP_RETURN_IF_ERROR(ReadCount(object, path, "joint_pairs_used", &device.joint_pairs_used));
    KINMOCAP_RETURN_IF_ERROR(ReadCount(object, path, "joint_pairs_rejected", &device.joint_pairs_rejected));
    KINMOCAP_RETURN_IF_ERROR(
        ReadNonNegative(object, path, "reprojection_rms_px", &device.reprojection_rms_px));
    KINMOCAP_RETURN_IF_ERROR(ReadCount(object, path, "views_used", &device.views_used));
    KINMOCAP_RETURN_IF_ERROR(ReadCount(object, path, "views_rejected", &device.views_rejected));
    KINMOCAP_RETURN_IF_ERROR(ReadNonNegative(object, path, "rotation_sigma_deg", &device.rotation_sigma_deg));
    KINMOCAP_RETURN_IF_ERROR(
        ReadNonNegative(object, path, "translation_sigma_mm", &device.translation_sigma_mm));
    if (const auto it = object.find("depth_offset_mm"); it != object.end()) {
      // Plausible: the spec's 11 mm systematic error plus the surface bias; a larger one is a typo.
      if (!it->is_number() || !std::isfinite(it->get<double>()) || std::abs(it->get<double>()) > 200.0) {
        return Error(path + ".depth_offset_mm",
                     "expected a number in [-200, 200] (mm along the viewing ray)");
      }
      device.depth_offset_mm = it->get<double>();
    }
    KINMOCAP_RETURN_IF_ERROR(
        ReadNonNegative(object, path, "depth_offset_sigma_mm", &device.depth_offset_sigma_mm));
    return device;
  }

  StatusOr<RigCalibration> Read(std::string_view text) const {
    Json root;
    try {
      root = Json::parse(text);
    } catch (const Json::exception& e) {
      return InvalidArgumentError(name_ + ": invalid JSON: " + e.what());
    }
    if (!root.is_object()) return InvalidArgumentError(name_ + ": expected a JSON object at the top level");
    const std::string& base = kMasterColorFromMasterDepth;
    KINMOCAP_RETURN_IF_ERROR(CheckKeys(root,
                                       "",
                                       {"format",
                                        "format_version",
                                        "units",
                                        "conventions",
                                        base + "_mm",
                                        base + "_rotation_wxyz",
                                        base + "_rodrigues_rad",
                                        "devices",
                                        "master_factory_calibration",
                                        kWorldFromMasterColor + "_mm",
                                        kWorldFromMasterColor + "_rotation_wxyz",
                                        kWorldFromMasterColor + "_rodrigues_rad",
                                        kWorldFrame}));
    if (const auto format = root.find("format"); format != root.end()) {
      if (!format->is_string() || format->get<std::string>() != kFormatName) {
        return Error("format", "expected \"" + std::string(kFormatName) + "\"");
      }
    }
    const auto version = root.find("format_version");
    if (version == root.end()) return Error("format_version", "missing");
    if (!version->is_number_integer()) return Error("format_version", "expected an integer");
    if (version->get<std::int64_t>() != kRigCalibrationFormatVersion) {
      return UnimplementedError(name_ + ": format_version: version " + version->dump() +
                                " is not supported (this build reads version 1)");
    }
    if (const auto units = root.find("units"); units != root.end()) {
      if (!units->is_string() || units->get<std::string>() != "mm") return Error("units", "expected \"mm\"");
    }
    if (const auto conventions = root.find("conventions");
        conventions != root.end() && !conventions->is_string()) {
      return Error("conventions", "expected a string");
    }

    RigCalibration rig;
    KINMOCAP_ASSIGN_OR_RETURN(rig.master_color_from_master_depth, ReadTransform(root, "", base));

    const auto devices = root.find("devices");
    if (devices == root.end()) return Error("devices", "missing");
    if (!devices->is_array() || devices->empty()) return Error("devices", "expected a non-empty array");
    std::set<std::string> serials;
    for (std::size_t i = 0; i < devices->size(); ++i) {
      const std::string path = "devices[" + std::to_string(i) + "]";
      KINMOCAP_ASSIGN_OR_RETURN(DeviceExtrinsics device, ReadDevice((*devices)[i], path));
      if (!serials.insert(device.serial).second) {
        return Error(path + ".serial", "duplicate serial '" + device.serial + "'");
      }
      if (i == 0) {
        if (device.role == DeviceRole::kSubordinate) {
          return Error(path + ".role", "devices[0] is the master: expected MASTER or STANDALONE");
        }
        const Rigid3d& t = device.master_depth_from_device_depth;
        if (t.translation_mm.norm() > kMasterIdentityTolerance ||
            RotationDistanceDeg(t, Rigid3d::Identity()) * M_PI / 180 > kMasterIdentityTolerance) {
          return Error(path + "." + kMasterDepthFromDeviceDepth + "_mm",
                       "devices[0] is the master: its transform must be identity");
        }
      } else if (device.role == DeviceRole::kMaster) {
        return Error(path + ".role", "only devices[0] may be the MASTER");
      } else if (const double separation_mm = device.master_depth_from_device_depth.translation_mm.norm();
                 separation_mm < kMinDeviceSeparationMm) {
        // Two Azure Kinects cannot be closer than ~40 mm (camera/physical_limits.h).
        return Error(path + "." + kMasterDepthFromDeviceDepth + "_mm",
                     "translation " + std::to_string(separation_mm) + " mm off the master is below " +
                         std::to_string(static_cast<int>(kMinDeviceSeparationMm)) +
                         " mm: units look like metres: kinmocap calibrations are in mm");
      }
      rig.devices.push_back(std::move(device));
    }

    if (const auto factory = root.find("master_factory_calibration");
        factory != root.end() && !factory->is_null()) {
      if (!factory->is_object()) return Error("master_factory_calibration", "expected an object or null");
      StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(factory->dump());
      if (!calibration.ok()) return Error("master_factory_calibration", calibration.status().message());
      rig.master_factory = std::move(calibration).value();
    }
    KINMOCAP_ASSIGN_OR_RETURN(rig.world, ReadWorldFrame(root));
    return rig;
  }

  // The optional world frame: world_from_master_color_* and the world_frame object, both or neither.
  StatusOr<std::optional<WorldFrame>> ReadWorldFrame(const Json& root) const {
    const bool has_transform = root.contains(kWorldFromMasterColor + "_mm");
    const auto info = root.find(kWorldFrame);
    const bool has_info = info != root.end() && !info->is_null();
    if (!has_transform && !has_info) {
      for (const char* suffix : {"_rotation_wxyz", "_rodrigues_rad"}) {
        if (root.contains(kWorldFromMasterColor + suffix))
          return Error(kWorldFromMasterColor + "_mm", "missing");
      }
      return std::optional<WorldFrame>();
    }
    if (!has_info) return Error(kWorldFrame, "missing (world_from_master_color_mm needs its up axis)");
    if (!has_transform) return Error(kWorldFromMasterColor + "_mm", "missing (world_frame is given)");
    if (!info->is_object()) return Error(kWorldFrame, "expected an object");
    KINMOCAP_RETURN_IF_ERROR(
        CheckKeys(*info, kWorldFrame, {"up_axis", "up_source", "origin", "floor_rms_mm", "floor_contacts"}));
    WorldFrame world;
    KINMOCAP_ASSIGN_OR_RETURN(world.world_from_master_color, ReadTransform(root, "", kWorldFromMasterColor));
    const auto up_axis = info->find("up_axis");
    if (up_axis == info->end()) return Error(kWorldFrame + ".up_axis", "missing");
    if (!up_axis->is_string() || (*up_axis != "z" && *up_axis != "y")) {
      return Error(kWorldFrame + ".up_axis", "expected \"z\" or \"y\"");
    }
    world.up_axis = *up_axis == "y" ? WorldUpAxis::kY : WorldUpAxis::kZ;
    auto read_name = [&](const std::string& key, const std::set<std::string>& allowed, std::string* target) {
      const auto it = info->find(key);
      if (it == info->end()) return Status::Ok();
      if (!it->is_string() || !allowed.contains(it->get<std::string>())) {
        std::string names;
        for (const std::string& name : allowed) names += (names.empty() ? "\"" : ", \"") + name + "\"";
        return Error(kWorldFrame + "." + key, "expected one of " + names);
      }
      *target = it->get<std::string>();
      return Status::Ok();
    };
    KINMOCAP_RETURN_IF_ERROR(read_name("up_source", {"floor", "gravity"}, &world.up_source));
    KINMOCAP_RETURN_IF_ERROR(read_name("origin", {"pelvis", "rig_centre"}, &world.origin));
    KINMOCAP_RETURN_IF_ERROR(ReadNonNegative(*info, kWorldFrame, "floor_rms_mm", &world.floor_rms_mm));
    KINMOCAP_RETURN_IF_ERROR(ReadCount(*info, kWorldFrame, "floor_contacts", &world.floor_contacts));
    return std::optional<WorldFrame>(world);
  }

 private:
  std::string name_;
};

}  // namespace

std::string RigCalibrationToJson(const RigCalibration& rig) {
  OrderedJson root;
  root["format"] = kFormatName;
  root["format_version"] = kRigCalibrationFormatVersion;
  root["units"] = "mm";
  root["conventions"] =
      "transforms are target_from_source (x_in_target = T * x_in_source); *_mm: 4x4 row-major, translation "
      "mm; "
      "*_rotation_wxyz: unit quaternion w,x,y,z; *_rodrigues_rad: axis * angle, radians; "
      "camera frames +X right, +Y down, +Z forward";
  PutTransform(root, kMasterColorFromMasterDepth, rig.master_color_from_master_depth);
  OrderedJson devices = OrderedJson::array();
  for (const DeviceExtrinsics& device : rig.devices) {
    OrderedJson entry;
    entry["serial"] = device.serial;
    entry["role"] = std::string(DeviceRoleName(device.role));
    entry["method"] = device.method;
    PutTransform(entry, kMasterDepthFromDeviceDepth, device.master_depth_from_device_depth);
    entry["residual_rms_mm"] = device.residual_rms_mm;
    entry["residual_median_mm"] = device.residual_median_mm;
    entry["frames_used"] = device.frames_used;
    entry["joint_pairs_used"] = device.joint_pairs_used;
    entry["joint_pairs_rejected"] = device.joint_pairs_rejected;
    entry["reprojection_rms_px"] = device.reprojection_rms_px;
    entry["views_used"] = device.views_used;
    entry["views_rejected"] = device.views_rejected;
    entry["rotation_sigma_deg"] = device.rotation_sigma_deg;
    entry["translation_sigma_mm"] = device.translation_sigma_mm;
    entry["depth_offset_mm"] = device.depth_offset_mm;
    entry["depth_offset_sigma_mm"] = device.depth_offset_sigma_mm;
    devices.push_back(std::move(entry));
  }
  root["devices"] = std::move(devices);
  if (rig.master_factory) {
    root["master_factory_calibration"] = OrderedJson::parse(FactoryCalibrationToJson(*rig.master_factory));
  } else {
    root["master_factory_calibration"] = nullptr;
  }
  if (rig.world) {
    PutTransform(root, kWorldFromMasterColor, rig.world->world_from_master_color);
    OrderedJson world;
    world["up_axis"] = rig.world->up_axis == WorldUpAxis::kY ? "y" : "z";
    if (!rig.world->up_source.empty()) world["up_source"] = rig.world->up_source;
    if (!rig.world->origin.empty()) world["origin"] = rig.world->origin;
    world["floor_rms_mm"] = rig.world->floor_rms_mm;
    world["floor_contacts"] = rig.world->floor_contacts;
    root[kWorldFrame] = std::move(world);
  }
  // Invalid UTF-8 in a serial is replaced (U+FFFD) rather than thrown; the reader then reports it.
  return CollapseNumberArrays(root.dump(2, ' ', false, OrderedJson::error_handler_t::replace)) + "\n";
}

StatusOr<RigCalibration> ParseRigCalibrationJson(std::string_view text, std::string_view name_for_errors) {
  return Reader(name_for_errors).Read(text);
}

Status WriteRigCalibration(const std::filesystem::path& path, const RigCalibration& rig) {
  const std::string text = RigCalibrationToJson(rig);
  // Only write what reads back: the same checks as the reader (duplicate serials, a non-identity master...).
  StatusOr<RigCalibration> check = ParseRigCalibrationJson(text, "cannot write " + path.string());
  if (!check.ok()) return check.status();
  return WriteFileAtomically(path, text);
}

StatusOr<RigCalibration> ReadRigCalibration(const std::filesystem::path& path) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseRigCalibrationJson(text, path.string());
}

}  // namespace kinmocap
