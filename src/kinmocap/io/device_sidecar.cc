#include "kinmocap/io/device_sidecar.h"

#include "kinmocap/camera/physical_limits.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/util/check.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <utility>

namespace kinmocap {
namespace {

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;

constexpr const char* kKnownKeys[] = {
    "version",
    "serial",
    "role",
    "subordinate_delay_off_master_us",
    "depth_delay_off_color_us",
    "depth_mode",
    "color_resolution",
    "fps",
    "factory_calibration_file",
    "factory_calibration",
    "notes",
};

std::string KnownKeysList() {
  std::string out;
  for (const char* key : kKnownKeys) out += (out.empty() ? "" : ", ") + std::string(key);
  return out;
}

Status KeyError(std::string_view name, std::string_view key, const std::string& what) {
  return InvalidArgumentError(std::string(name) + ": " + std::string(key) + ": " + what);
}

StatusOr<std::string> GetString(const Json& value, std::string_view name, std::string_view key) {
  if (!value.is_string())
    return KeyError(name, key, std::string("expected a string, got ") + value.type_name());
  return value.get<std::string>();
}

StatusOr<std::int64_t> GetMicroseconds(const Json& value, std::string_view name, std::string_view key) {
  if (value.is_number_integer() && !value.is_number_unsigned()) return value.get<std::int64_t>();
  if (value.is_number_unsigned() && value.get<std::uint64_t>() < (1ull << 40)) {
    return static_cast<std::int64_t>(value.get<std::uint64_t>());
  }
  if (value.is_number_float()) {
    const double v = value.get<double>();
    if (std::isfinite(v) && v == std::floor(v) && std::abs(v) < 1e12) return static_cast<std::int64_t>(v);
  }
  return KeyError(name, key, "expected an integer number of microseconds");
}

}  // namespace

StatusOr<DeviceSidecar> ParseDeviceSidecar(std::string_view text, std::string_view name_for_errors) {
  const std::string name(name_for_errors);
  if (text.empty()) return InvalidArgumentError(name + ": empty file");
  Json root;
  try {
    root = Json::parse(text.begin(), text.end());
  } catch (const Json::exception& error) {
    return InvalidArgumentError(name + ": JSON syntax error: " + error.what());
  }
  if (!root.is_object()) {
    return InvalidArgumentError(name + ": expected a JSON object, got " + std::string(root.type_name()));
  }
  for (auto it = root.begin(); it != root.end(); ++it) {
    bool known = false;
    for (const char* key : kKnownKeys) known = known || it.key() == key;
    if (!known)
      return InvalidArgumentError(name + ": unknown key '" + it.key() + "' (known: " + KnownKeysList() + ")");
  }
  DeviceSidecar sidecar;
  if (const auto it = root.find("version"); it != root.end()) {
    if (!it->is_number_integer() || it->get<std::int64_t>() != 1) {
      return KeyError(name, "version", "unsupported version " + it->dump() + " (this reader knows 1)");
    }
  }
  if (const auto it = root.find("serial"); it != root.end()) {
    KINMOCAP_ASSIGN_OR_RETURN(sidecar.serial, GetString(*it, name, "serial"));
    KINMOCAP_RETURN_IF_ERROR(CheckSerial(*sidecar.serial, "serial").WithPrefix(name));
  }
  if (const auto it = root.find("role"); it != root.end()) {
    KINMOCAP_ASSIGN_OR_RETURN(const std::string role, GetString(*it, name, "role"));
    sidecar.role = DeviceRoleFromName(role);
    if (!sidecar.role) {
      return KeyError(name, "role", "unknown role '" + role + "' (STANDALONE, MASTER or SUBORDINATE)");
    }
  }
  if (const auto it = root.find("subordinate_delay_off_master_us"); it != root.end()) {
    KINMOCAP_ASSIGN_OR_RETURN(sidecar.subordinate_delay_off_master_us,
                              GetMicroseconds(*it, name, "subordinate_delay_off_master_us"));
  }
  if (const auto it = root.find("depth_delay_off_color_us"); it != root.end()) {
    KINMOCAP_ASSIGN_OR_RETURN(sidecar.depth_delay_off_color_us,
                              GetMicroseconds(*it, name, "depth_delay_off_color_us"));
  }
  if (const auto it = root.find("depth_mode"); it != root.end()) {
    KINMOCAP_ASSIGN_OR_RETURN(const std::string mode, GetString(*it, name, "depth_mode"));
    sidecar.depth_mode = DepthModeFromName(mode);
    if (!sidecar.depth_mode) return KeyError(name, "depth_mode", "unknown depth mode '" + mode + "'");
  }
  if (const auto it = root.find("color_resolution"); it != root.end()) {
    KINMOCAP_ASSIGN_OR_RETURN(const std::string resolution, GetString(*it, name, "color_resolution"));
    sidecar.color_resolution = ColorResolutionFromName(resolution);
    if (!sidecar.color_resolution) {
      return KeyError(name, "color_resolution", "unknown colour resolution '" + resolution + "'");
    }
  }
  if (const auto it = root.find("fps"); it != root.end()) {
    if (!it->is_number())
      return KeyError(name, "fps", std::string("expected a number, got ") + it->type_name());
    const double fps = it->get<double>();
    KINMOCAP_RETURN_IF_ERROR(CheckFps(fps, "fps").WithPrefix(name));
    sidecar.fps = fps;
  }
  const auto file_it = root.find("factory_calibration_file");
  const auto blob_it = root.find("factory_calibration");
  if (file_it != root.end() && blob_it != root.end()) {
    return InvalidArgumentError(name +
                                ": give either factory_calibration_file or factory_calibration, not both");
  }
  if (file_it != root.end()) {
    KINMOCAP_ASSIGN_OR_RETURN(sidecar.factory_calibration_file,
                              GetString(*file_it, name, "factory_calibration_file"));
    if (sidecar.factory_calibration_file->empty())
      return KeyError(name, "factory_calibration_file", "empty path");
  }
  if (blob_it != root.end()) {
    if (!blob_it->is_object()) {
      return KeyError(name,
                      "factory_calibration",
                      std::string("expected the raw calibration object, got ") + blob_it->type_name());
    }
    StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(blob_it->dump());
    if (!calibration.ok()) return calibration.status().WithPrefix(name + ": factory_calibration");
    sidecar.factory_calibration = std::move(*calibration);
  }
  if (const auto it = root.find("notes"); it != root.end()) {
    if (!it->is_array())
      return KeyError(name, "notes", std::string("expected an array of strings, got ") + it->type_name());
    for (std::size_t i = 0; i < it->size(); ++i) {
      KINMOCAP_ASSIGN_OR_RETURN(std::string note,
                                GetString((*it)[i], name, "notes[" + std::to_string(i) + "]"));
      sidecar.notes.push_back(std::move(note));
    }
  }
  return sidecar;
}

StatusOr<DeviceSidecar> ReadDeviceSidecar(const std::filesystem::path& path) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  KINMOCAP_ASSIGN_OR_RETURN(DeviceSidecar sidecar, ParseDeviceSidecar(text, path.string()));
  if (sidecar.factory_calibration_file) {
    std::filesystem::path calibration_path(*sidecar.factory_calibration_file);
    if (calibration_path.is_relative()) calibration_path = path.parent_path() / calibration_path;
    StatusOr<std::string> blob = ReadFileToString(calibration_path);
    if (!blob.ok()) return blob.status().WithPrefix(path.string() + ": factory_calibration_file");
    StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(*blob);
    if (!calibration.ok()) return calibration.status().WithPrefix(calibration_path.string());
    sidecar.factory_calibration = std::move(*calibration);
  }
  return sidecar;
}

Status ApplyDeviceSidecar(const DeviceSidecar& sidecar, std::string_view name_for_errors, DeviceInfo* info) {
  THROW_CHECK(info != nullptr, "ApplyDeviceSidecar needs a DeviceInfo");
  const std::string name(name_for_errors);
  DeviceInfo out = *info;
  if (sidecar.serial) out.serial = *sidecar.serial;
  if (sidecar.role) out.role = *sidecar.role;
  if (sidecar.subordinate_delay_off_master_us)
    out.subordinate_delay_off_master_us = *sidecar.subordinate_delay_off_master_us;
  if (sidecar.depth_delay_off_color_us) out.depth_delay_off_color_us = *sidecar.depth_delay_off_color_us;
  if (sidecar.depth_mode) out.depth_mode = *sidecar.depth_mode;
  if (sidecar.color_resolution) out.color_resolution = *sidecar.color_resolution;
  if (sidecar.fps) out.fps = *sidecar.fps;
  if (sidecar.factory_calibration) {
    const std::string& calibration_serial = sidecar.factory_calibration->serial;
    if (!calibration_serial.empty()) {
      if (out.serial.empty()) {
        out.serial = calibration_serial;
      } else if (out.serial != calibration_serial) {
        return InvalidArgumentError(name + ": serial '" + out.serial +
                                    "' does not match the factory calibration's '" + calibration_serial +
                                    "'");
      }
    }
    out.calibration = sidecar.factory_calibration;
  }
  if (out.role == DeviceRole::kMaster && out.subordinate_delay_off_master_us != 0) {
    return KeyError(
        name,
        "subordinate_delay_off_master_us",
        "must be 0 on a MASTER device, got " + std::to_string(out.subordinate_delay_off_master_us));
  }
  // Physical limits of the combined metadata (camera/physical_limits.h); the serial may still be
  // empty here (LoadDeviceStream names such a stream after its file).
  KINMOCAP_RETURN_IF_ERROR(CheckFps(out.fps, "fps").WithPrefix(name));
  KINMOCAP_RETURN_IF_ERROR(
      CheckSubordinateDelay(out.subordinate_delay_off_master_us, out.fps, "subordinate_delay_off_master_us")
          .WithPrefix(name));
  KINMOCAP_RETURN_IF_ERROR(
      CheckDepthDelay(out.depth_delay_off_color_us, out.fps, "depth_delay_off_color_us").WithPrefix(name));
  for (const std::string& note : sidecar.notes) out.notes.push_back(note);
  out.notes.push_back("device metadata from sidecar '" + name + "'");
  *info = std::move(out);
  return Status::Ok();
}

Status ApplySidecar(const std::filesystem::path& path, DeviceInfo* info) {
  THROW_CHECK(info != nullptr, "ApplySidecar needs a DeviceInfo");
  KINMOCAP_ASSIGN_OR_RETURN(const DeviceSidecar sidecar, ReadDeviceSidecar(path));
  return ApplyDeviceSidecar(sidecar, path.string(), info);
}

std::filesystem::path DeviceSidecarPathFor(const std::filesystem::path& import_path) {
  return import_path.parent_path() / (import_path.stem().string() + ".device.json");
}

StatusOr<bool> ApplySidecarIfPresent(const std::filesystem::path& import_path, DeviceInfo* info) {
  THROW_CHECK(info != nullptr, "ApplySidecarIfPresent needs a DeviceInfo");
  const std::filesystem::path path = DeviceSidecarPathFor(import_path);
  std::error_code error;
  if (!std::filesystem::exists(path, error)) return false;
  KINMOCAP_RETURN_IF_ERROR(ApplySidecar(path, info));
  return true;
}

std::string FormatDeviceSidecar(const DeviceInfo& info) {
  OrderedJson root;
  root["version"] = 1;
  root["serial"] = info.serial;
  root["role"] = std::string(DeviceRoleName(info.role));
  root["subordinate_delay_off_master_us"] = info.subordinate_delay_off_master_us;
  root["depth_delay_off_color_us"] = info.depth_delay_off_color_us;
  root["depth_mode"] = std::string(DepthModeName(info.depth_mode));
  root["color_resolution"] = std::string(ColorResolutionName(info.color_resolution));
  root["fps"] = info.fps;
  if (info.calibration)
    root["factory_calibration"] = OrderedJson::parse(FactoryCalibrationToJson(*info.calibration));
  return root.dump(2, ' ', false, OrderedJson::error_handler_t::replace) + "\n";  // never throws on bad UTF-8
}

}  // namespace kinmocap
