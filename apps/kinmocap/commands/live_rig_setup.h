// File: live_rig_setup.h
// -----------------------------------------------------------------------------
// What `capture` and `node` share to open the live rig: the rig options from
// the command's flags, the SDK libraries (the real ones, or kinmocap's stand-ins
// playing a simulated rig: the whole rig, or the devices one node holds of it),
// the progress block on the terminal, and (with `serve`) the DDS flags and the
// end summary. Internal to the CLI.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(LiveRigOptions options, LiveRigOptionsOf(command));
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<CommandSdk> sdk, LoadCommandSdk(command, {}, {}, out));
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<LiveRig> rig, LiveRig::Open(sdk->k4a, sdk->k4abt, options));
#pragma once

#include "kinmocap/device/k4a_library.h"
#include "kinmocap/device/k4abt_library.h"
#include "kinmocap/device/live_rig.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/net/dds_participant.h"
#include "kinmocap/pipeline/live_capture.h"
#include "kinmocap/util/status.h"

#include "commands/commands.h"

#include <cstddef>
#include <filesystem>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

namespace kinmocap::internal {

// The DDS options of `node` / `serve` (--rig, --domain, --interface, --secure, --keys, --identity, --lease);
// `default_identity`: the identity without --identity. Errors in the flags' terms.
StatusOr<DdsOptions> DdsOptionsOf(const DdsCommandOptions& command, const std::string& default_identity);
// Whether `calibration` (read from `calib`) covers these devices, as fusion will map them (DeviceJointMaps);
// the error is prefixed with the file.
Status CheckCalibrationCovers(const RigCalibration& calibration,
                              const std::vector<DeviceInfo>& devices,
                              const std::filesystem::path& calib);

// The end summary `capture` and `serve` share: per device its frames (with `device_notes[d]` when not
// empty), late and held ones; the sets; with `fused` the fused frames and their latency (`latency_what`:
// from where it is measured).
void PrintLiveSyncSummary(const LiveCaptureResult& result,
                          const std::vector<DeviceInfo>& devices,
                          const std::vector<std::string>& device_notes,
                          bool fused,
                          const std::string& latency_what,
                          std::ostream& out);

// "loopback only, open" / "interface eth0, DDS Security as 'pc1' (keys/)": for the start line.
std::string DdsTransportText(const DdsOptions& options);

// The rig options of the command's flags (depth mode, colour, fps, delays, exposure, tracker, IMU), checked.
StatusOr<LiveRigOptions> LiveRigOptionsOf(const CaptureCommandOptions& command);

struct CommandSdk {
  std::shared_ptr<const K4aLibrary> k4a;
  std::shared_ptr<const K4abtLibrary> k4abt;
  std::string source;                 // "simulated-rig:PRESET" or "k4a:PATH"
  double duration_s = 0;              // the capture's: --duration, or a simulated rig's preset length
  std::filesystem::path standin_dir;  // the simulated rig's script folder; removed with this object
  std::filesystem::path standin_script;
  ~CommandSdk();
};

// Loads the SDKs and prints which. With --simulated-rig: simulates the rig for the capture's duration (+1 s
// for the start), writes the stand-in's script into a temporary folder and points the stand-ins at it.
// `node_devices` (simulated rig only): the devices (0 = master) this process plays; empty: all. Non-empty
// `standin_chain`: KINMOCAP_K4A_STANDIN_CHAIN, the file through which the processes of one host share the
// simulated chain. `simulated_length_s` > 0: the simulated take's length (a node restarted late in a take
// needs the take's later frames); 0: the capture's duration.
StatusOr<std::unique_ptr<CommandSdk>> LoadCommandSdk(const CaptureCommandOptions& command,
                                                     const std::vector<int>& node_devices,
                                                     const std::filesystem::path& standin_chain,
                                                     std::ostream& out,
                                                     double simulated_length_s = 0.0);

// Redraws a progress block in place on a terminal (stderr); prints it as lines otherwise.
class ProgressPrinter {
 public:
  ProgressPrinter();
  void Print(const std::string& text);

 private:
  bool tty_;
  std::size_t lines_ = 0;
};

}  // namespace kinmocap::internal
