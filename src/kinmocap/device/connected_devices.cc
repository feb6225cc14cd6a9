#include "kinmocap/device/connected_devices.h"

#include <algorithm>

namespace kinmocap {
namespace {

FirmwareVersion FromK4a(const k4a::k4a_version_t& version) {
  return {version.major, version.minor, version.iteration};
}

std::string SignatureName(k4a::k4a_firmware_signature_t signature) {
  switch (signature) {
    case k4a::K4A_FIRMWARE_SIGNATURE_MSFT:
      return "Microsoft";
    case k4a::K4A_FIRMWARE_SIGNATURE_TEST:
      return "test";
    case k4a::K4A_FIRMWARE_SIGNATURE_UNSIGNED:
      return "unsigned";
  }
  return "unknown (" + std::to_string(static_cast<int>(signature)) + ")";
}

}  // namespace

StatusOr<std::string> ReadDeviceSerial(const K4aApi& api, k4a::k4a_device_t device, std::uint32_t index) {
  std::size_t size = 0;
  const k4a::k4a_buffer_result_t probe = api.device_get_serialnum(device, nullptr, &size);
  if (probe != k4a::K4A_BUFFER_RESULT_TOO_SMALL || size == 0 || size > 256) {
    return InternalError("device " + std::to_string(index) + ": k4a_device_get_serialnum gave no size");
  }
  std::string serial(size, '\0');
  if (api.device_get_serialnum(device, serial.data(), &size) != k4a::K4A_BUFFER_RESULT_SUCCEEDED) {
    return InternalError("device " + std::to_string(index) + ": k4a_device_get_serialnum failed");
  }
  serial.resize(std::min(serial.size(), serial.find('\0')));
  return serial;
}

std::string FirmwareVersionText(const FirmwareVersion& version) {
  return std::to_string(version.major) + "." + std::to_string(version.minor) + "." +
         std::to_string(version.iteration);
}

DeviceRole RoleFromSyncJacks(bool sync_in, bool sync_out) {
  if (sync_in) return DeviceRole::kSubordinate;
  if (sync_out) return DeviceRole::kMaster;
  return DeviceRole::kStandalone;
}

StatusOr<std::vector<ConnectedDevice>> ListConnectedDevices(const K4aLibrary& k4a) {
  const K4aApi& api = k4a.api();
  const std::uint32_t count = api.device_get_installed_count();
  std::vector<ConnectedDevice> devices;
  for (std::uint32_t index = 0; index < count; ++index) {
    k4a::k4a_device_t device = nullptr;
    if (api.device_open(index, &device) != k4a::K4A_RESULT_SUCCEEDED || device == nullptr) {
      return UnavailableError("device " + std::to_string(index) + " of " + std::to_string(count) +
                              " cannot be opened (in use by another program, or unplugged?)");
    }
    ConnectedDevice info;
    info.index = index;
    Status status = Status::Ok();
    if (StatusOr<std::string> serial = ReadDeviceSerial(api, device, index); serial.ok()) {
      info.serial = *serial;
    } else {
      status = serial.status();
    }
    k4a::k4a_hardware_version_t version{};
    if (status.ok() && api.device_get_version(device, &version) != k4a::K4A_RESULT_SUCCEEDED) {
      status = InternalError("device " + info.serial + ": k4a_device_get_version failed");
    }
    bool sync_in = false, sync_out = false;
    if (status.ok() && api.device_get_sync_jack(device, &sync_in, &sync_out) != k4a::K4A_RESULT_SUCCEEDED) {
      status = InternalError("device " + info.serial + ": k4a_device_get_sync_jack failed");
    }
    api.device_close(device);
    KINMOCAP_RETURN_IF_ERROR(status);
    info.color = FromK4a(version.rgb);
    info.depth = FromK4a(version.depth);
    info.audio = FromK4a(version.audio);
    info.depth_sensor = FromK4a(version.depth_sensor);
    info.debug_firmware = version.firmware_build == k4a::K4A_FIRMWARE_BUILD_DEBUG;
    info.signature = SignatureName(version.firmware_signature);
    info.sync_in = sync_in;
    info.sync_out = sync_out;
    info.role = RoleFromSyncJacks(sync_in, sync_out);
    devices.push_back(std::move(info));
  }
  return devices;
}

std::vector<std::string> ChainWarnings(const std::vector<ConnectedDevice>& devices) {
  std::vector<std::string> warnings;
  const auto masters = std::count_if(
      devices.begin(), devices.end(), [](const ConnectedDevice& d) { return d.role == DeviceRole::kMaster; });
  const auto subordinates = std::count_if(devices.begin(), devices.end(), [](const ConnectedDevice& d) {
    return d.role == DeviceRole::kSubordinate;
  });
  if (subordinates > 0 && masters == 0) {
    warnings.push_back(
        "no master: every synchronized device has its sync-in cable connected; the chain's first "
        "device must have only its sync-out cable connected (its sync-in free)");
  }
  if (masters > 1) {
    warnings.push_back(
        std::to_string(masters) +
        " devices would be masters (only sync-out connected): one chain has one master; connect "
        "each one's sync-out to the next one's sync-in");
  }
  for (std::size_t d = 1; d < devices.size(); ++d) {
    const ConnectedDevice& a = devices.front();
    const ConnectedDevice& b = devices[d];
    if (!(a.color == b.color) || !(a.depth == b.depth) || !(a.audio == b.audio)) {
      warnings.push_back("firmware differs: " + a.serial + " has colour " + FirmwareVersionText(a.color) +
                         ", depth " + FirmwareVersionText(a.depth) + ", audio " +
                         FirmwareVersionText(a.audio) + "; " + b.serial + " has " +
                         FirmwareVersionText(b.color) + ", " + FirmwareVersionText(b.depth) + ", " +
                         FirmwareVersionText(b.audio) +
                         " (update every device to the same firmware: AzureKinectFirmwareTool)");
    }
  }
  return warnings;
}

}  // namespace kinmocap
