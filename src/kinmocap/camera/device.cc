#include "kinmocap/camera/device.h"

#include <algorithm>
#include <cctype>
#include <string>

namespace kinmocap {

std::string_view DeviceRoleName(DeviceRole role) {
  switch (role) {
    case DeviceRole::kStandalone:
      return "STANDALONE";
    case DeviceRole::kMaster:
      return "MASTER";
    case DeviceRole::kSubordinate:
      return "SUBORDINATE";
  }
  return "STANDALONE";
}

std::optional<DeviceRole> DeviceRoleFromName(std::string_view name) {
  std::string upper(name);
  std::transform(upper.begin(), upper.end(), upper.begin(), [](unsigned char c) { return std::toupper(c); });
  if (upper == "STANDALONE") return DeviceRole::kStandalone;
  if (upper == "MASTER") return DeviceRole::kMaster;
  if (upper == "SUBORDINATE" || upper == "SUB") return DeviceRole::kSubordinate;
  return std::nullopt;
}

}  // namespace kinmocap
