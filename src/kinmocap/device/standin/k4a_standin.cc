// A STAND-IN for the Azure Kinect Sensor SDK's libk4a.so.1.4, written by kinmocap for its tests and for
// trying the live path without hardware: NOT Microsoft's or Orbbec's library, and no camera is behind it. It
// implements the C functions of device/k4a_types.h with the documented semantics (serial-number size probe,
// results, one open handle per device) and emulates a rig of N devices:
//   KINMOCAP_K4A_STANDIN_DEVICES   number of devices, 0..9 (default 3), serials SIM000000000, SIM000000001,
//   ... KINMOCAP_K4A_STANDIN_CABLES    "daisy" (default: device 0 sync-out only, then in+out, the last
//   sync-in only)
//                                  or "none" (no sync cables)
//   KINMOCAP_K4A_STANDIN_OLD_FIRMWARE  index of a device with older colour firmware (1.6.108) than the rest
// Every other device reports colour 1.6.110, depth 1.6.79, audio 1.6.14, depth sensor 6109.7, release build,
// Microsoft signed (the figures of a real 2019 Azure Kinect DK). Built as libk4a.so.1.4 (the real SONAME) in
// its own folder, never installed over an SDK (docs/live.md).
#include "kinmocap/device/k4a_types.h"

#include <cstdlib>
#include <cstring>
#include <mutex>
#include <string>

using namespace kinmocap::k4a;

struct kinmocap::k4a::k4a_device_s {
  std::uint32_t index;
};

namespace {

constexpr std::uint32_t kMaxDevices = 9;

std::uint32_t DeviceCount() {
  const char* value = std::getenv("KINMOCAP_K4A_STANDIN_DEVICES");
  if (value == nullptr || *value == '\0') return 3;
  const long count = std::strtol(value, nullptr, 10);
  return count < 0                                ? 0
         : count > static_cast<long>(kMaxDevices) ? kMaxDevices
                                                  : static_cast<std::uint32_t>(count);
}

bool DaisyChain() {
  const char* value = std::getenv("KINMOCAP_K4A_STANDIN_CABLES");
  return value == nullptr || std::strcmp(value, "none") != 0;
}

long OldFirmwareDevice() {
  const char* value = std::getenv("KINMOCAP_K4A_STANDIN_OLD_FIRMWARE");
  return value == nullptr || *value == '\0' ? -1 : std::strtol(value, nullptr, 10);
}

std::mutex& Mutex() {
  static std::mutex mutex;
  return mutex;
}
bool open_devices[kMaxDevices] = {};

}  // namespace

extern "C" {

// Marks this library as kinmocap's stand-in (device/k4a_library.h K4aLibrary::is_standin).
__attribute__((visibility("default"))) extern const char kinmocap_k4a_standin_marker[] =
    "kinmocap stand-in for libk4a 1.4: no hardware";

__attribute__((visibility("default"))) std::uint32_t k4a_device_get_installed_count() {
  return DeviceCount();
}

__attribute__((visibility("default"))) k4a_result_t k4a_device_open(std::uint32_t index,
                                                                    k4a_device_t* device_handle) {
  if (device_handle == nullptr || index >= DeviceCount()) return K4A_RESULT_FAILED;
  std::lock_guard<std::mutex> lock(Mutex());
  if (open_devices[index]) return K4A_RESULT_FAILED;  // the SDK opens a device once at a time
  open_devices[index] = true;
  *device_handle = new k4a_device_s{index};
  return K4A_RESULT_SUCCEEDED;
}

__attribute__((visibility("default"))) void k4a_device_close(k4a_device_t device_handle) {
  if (device_handle == nullptr) return;
  std::lock_guard<std::mutex> lock(Mutex());
  open_devices[device_handle->index] = false;
  delete device_handle;
}

__attribute__((visibility("default"))) k4a_buffer_result_t k4a_device_get_serialnum(
    k4a_device_t device_handle, char* serial_number, std::size_t* serial_number_size) {
  if (device_handle == nullptr || serial_number_size == nullptr) return K4A_BUFFER_RESULT_FAILED;
  const std::string serial = "SIM00000000" + std::to_string(device_handle->index);
  const std::size_t needed = serial.size() + 1;
  if (serial_number == nullptr || *serial_number_size < needed) {
    *serial_number_size = needed;
    return K4A_BUFFER_RESULT_TOO_SMALL;
  }
  std::memcpy(serial_number, serial.c_str(), needed);
  *serial_number_size = needed;
  return K4A_BUFFER_RESULT_SUCCEEDED;
}

__attribute__((visibility("default"))) k4a_result_t k4a_device_get_version(k4a_device_t device_handle,
                                                                           k4a_hardware_version_t* version) {
  if (device_handle == nullptr || version == nullptr) return K4A_RESULT_FAILED;
  const bool old = static_cast<long>(device_handle->index) == OldFirmwareDevice();
  version->rgb = {1, 6, old ? 108u : 110u};
  version->depth = {1, 6, 79};
  version->audio = {1, 6, 14};
  version->depth_sensor = {6109, 7, 0};
  version->firmware_build = K4A_FIRMWARE_BUILD_RELEASE;
  version->firmware_signature = K4A_FIRMWARE_SIGNATURE_MSFT;
  return K4A_RESULT_SUCCEEDED;
}

__attribute__((visibility("default"))) k4a_result_t k4a_device_get_sync_jack(k4a_device_t device_handle,
                                                                             bool* sync_in_jack_connected,
                                                                             bool* sync_out_jack_connected) {
  if (device_handle == nullptr || sync_in_jack_connected == nullptr || sync_out_jack_connected == nullptr) {
    return K4A_RESULT_FAILED;
  }
  const std::uint32_t count = DeviceCount();
  const bool chain = DaisyChain() && count > 1;
  *sync_in_jack_connected = chain && device_handle->index > 0;
  *sync_out_jack_connected = chain && device_handle->index + 1 < count;
  return K4A_RESULT_SUCCEEDED;
}

}  // extern "C"
