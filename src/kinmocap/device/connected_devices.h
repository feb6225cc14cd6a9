// File: connected_devices.h
// -----------------------------------------------------------------------------
// The Azure Kinect / Femto devices connected to this PC, as `kinmocap devices`
// lists them: serial, firmware versions, sync-in / sync-out jack state and the
// role each would get in a daisy chain (Microsoft's "Synchronize multiple
// Azure Kinect DK devices": the master has only its sync-out cable connected,
// every subordinate has its sync-in connected; a device with neither runs
// standalone). Through the run-time loaded SDK (device/k4a_library.h).
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::shared_ptr<const K4aLibrary> k4a, K4aLibrary::Load());
//   KINMOCAP_ASSIGN_OR_RETURN(std::vector<ConnectedDevice> devices, ListConnectedDevices(*k4a));
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/device/k4a_library.h"
#include "kinmocap/util/status.h"

#include <cstdint>
#include <string>
#include <vector>

namespace kinmocap {

struct FirmwareVersion {
  std::uint32_t major = 0, minor = 0, iteration = 0;
  bool operator==(const FirmwareVersion&) const = default;
};
std::string FirmwareVersionText(const FirmwareVersion& version);  // "1.6.110"

struct ConnectedDevice {
  std::uint32_t index = 0;  // k4a_device_open's index
  std::string serial;
  FirmwareVersion color, depth, audio, depth_sensor;
  bool debug_firmware = false;  // K4A_FIRMWARE_BUILD_DEBUG
  std::string signature;        // "Microsoft", "test", "unsigned"
  bool sync_in = false;         // a cable in the sync-in jack
  bool sync_out = false;        // a cable in the sync-out jack
  DeviceRole role = DeviceRole::kStandalone;
};

// The role the jacks give (see the top of this file).
DeviceRole RoleFromSyncJacks(bool sync_in, bool sync_out);

// The serial of an open device (the SDK's size probe, then the text); errors name the k4a index.
StatusOr<std::string> ReadDeviceSerial(const K4aApi& api, k4a::k4a_device_t device, std::uint32_t index);

// Every device the SDK reports, opened one at a time and closed again. A device that cannot be opened (in use
// by another program, or unplugged meanwhile) is an error naming its index.
StatusOr<std::vector<ConnectedDevice>> ListConnectedDevices(const K4aLibrary& k4a);

// Problems with the chain as cabled, one line each: no master or several, firmware versions that differ
// between devices (Microsoft asks for the same firmware on every device of a chain), a subordinate whose
// chain has no master.
std::vector<std::string> ChainWarnings(const std::vector<ConnectedDevice>& devices);

}  // namespace kinmocap
