// `kinmocap devices`: the Azure Kinect / Femto devices on this PC, through the run-time loaded SDK.
#include "kinmocap/device/connected_devices.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>

namespace kinmocap {
namespace {

std::string Jacks(const ConnectedDevice& device) {
  if (device.sync_in && device.sync_out) return "in + out";
  if (device.sync_in) return "in";
  if (device.sync_out) return "out";
  return "none";
}

std::string Padded(const std::string& text, std::size_t width) {
  return text.size() >= width ? text + " " : text + std::string(width - text.size(), ' ');
}

}  // namespace

Status RunDevicesImpl(const DevicesCommandOptions& command, std::ostream& out) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::shared_ptr<const K4aLibrary> k4a, K4aLibrary::Load(command.library));
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<ConnectedDevice> devices, ListConnectedDevices(*k4a));
  const std::vector<std::string> warnings = ChainWarnings(devices);
  if (command.json) {
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const ConnectedDevice& d : devices) {
      list.push_back({{"index", d.index},
                      {"serial", d.serial},
                      {"role", std::string(DeviceRoleName(d.role))},
                      {"sync_in", d.sync_in},
                      {"sync_out", d.sync_out},
                      {"firmware",
                       {{"color", FirmwareVersionText(d.color)},
                        {"depth", FirmwareVersionText(d.depth)},
                        {"audio", FirmwareVersionText(d.audio)},
                        {"depth_sensor", FirmwareVersionText(d.depth_sensor)},
                        {"build", d.debug_firmware ? "debug" : "release"},
                        {"signature", d.signature}}}});
    }
    out << nlohmann::ordered_json{{"sdk", k4a->path()}, {"devices", list}, {"warnings", warnings}}.dump(2)
        << "\n";
    return Status::Ok();
  }
  out << "Azure Kinect Sensor SDK: " << k4a->path()
      << (k4a->is_standin() ? " (kinmocap's stand-in: emulated devices, no hardware)" : "") << "\n";
  if (devices.empty()) {
    out << "no device connected (check the USB-C data cable and the power supply; the Azure Kinect DK shows "
           "in "
           "`lsusb` as 045e:097a..097e, a Femto Bolt as 2bc5:066b)\n";
    return Status::Ok();
  }
  out << devices.size() << (devices.size() == 1 ? " device" : " devices") << ":\n";
  out << "  " << Padded("index", 6) << Padded("serial", 14) << Padded("role", 12) << Padded("sync jacks", 11)
      << Padded("colour fw", 10) << Padded("depth fw", 9) << Padded("audio fw", 9)
      << Padded("depth sensor", 13) << "build\n";
  for (const ConnectedDevice& d : devices) {
    out << "  " << Padded(std::to_string(d.index), 6) << Padded(d.serial, 14)
        << Padded(std::string(DeviceRoleName(d.role)), 12) << Padded(Jacks(d), 11)
        << Padded(FirmwareVersionText(d.color), 10) << Padded(FirmwareVersionText(d.depth), 9)
        << Padded(FirmwareVersionText(d.audio), 9) << Padded(FirmwareVersionText(d.depth_sensor), 13)
        << (d.debug_firmware ? "debug" : "release") << ", " << d.signature << " signed\n";
  }
  for (const std::string& warning : warnings) out << "warning: " << warning << "\n";
  return Status::Ok();
}

}  // namespace kinmocap
