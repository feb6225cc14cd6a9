// `kinmocap node --rig NAME`: this PC's devices as one capture node of a rig spread over several PCs
// (pipeline/capture_node.h; docs/live.md "A rig over several PCs"): the live rig of `capture`, published on
// DDS for `kinmocap serve`. `--simulated-rig PRESET --node-devices 1,2 --standin-chain FILE` plays some
// devices of a simulated rig on kinmocap's stand-in SDKs, sharing the chain with the other nodes of this
// host.
#include "kinmocap/device/connected_devices.h"
#include "kinmocap/device/live_rig.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/net/node_link.h"
#include "kinmocap/pipeline/capture_node.h"

#include "commands/command_util.h"
#include "commands/commands.h"
#include "commands/live_rig_setup.h"

#include <atomic>
#include <spdlog/spdlog.h>
#include <unistd.h>

namespace kinmocap {
namespace {

using internal::Fixed;

// The host name, as a node name (characters outside [A-Za-z0-9_.-] become '-').
std::string HostNodeName() {
  char host[256] = {};
  if (::gethostname(host, sizeof(host) - 1) != 0 || host[0] == '\0') return "node";
  std::string name(host);
  for (char& c : name) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
                    c == '.' || c == '-';
    if (!ok) c = '-';
  }
  return name.substr(0, 64);
}

}  // namespace

Status RunNodeImpl(const NodeCommandOptions& command, std::ostream& out) {
  const CaptureCommandOptions& rig_command = command.rig;
  if (rig_command.duration_s < 0.0) return InvalidArgumentError("--duration must be >= 0 s");
  if (rig_command.simulated_rig.empty()) {
    if (!rig_command.simulate_faults.empty())
      return InvalidArgumentError("--simulate-fault needs --simulated-rig");
    if (!command.node_devices.empty()) return InvalidArgumentError("--node-devices needs --simulated-rig");
    if (!command.standin_chain.empty()) return InvalidArgumentError("--standin-chain needs --simulated-rig");
    if (command.simulated_length_s != 0)
      return InvalidArgumentError("--simulated-length needs --simulated-rig");
  }
  const std::string name = command.name.empty() ? HostNodeName() : command.name;
  KINMOCAP_ASSIGN_OR_RETURN(const DdsOptions dds, internal::DdsOptionsOf(command.dds, name));
  KINMOCAP_RETURN_IF_ERROR(internal::Guard("node", [&] {
    dds.Check();
    return Status::Ok();
  }));
  KINMOCAP_ASSIGN_OR_RETURN(LiveRigOptions rig_options, internal::LiveRigOptionsOf(rig_command));
  rig_options.chain_part = true;
  // A node without the master starts its subordinates when the server says so, and the master starts on
  // another PC after every such node has: their first capture may come that much later.
  rig_options.no_sync_timeout_s = 30.0;
  KINMOCAP_ASSIGN_OR_RETURN(
      const std::unique_ptr<internal::CommandSdk> sdk,
      internal::LoadCommandSdk(
          rig_command, command.node_devices, command.standin_chain, out, command.simulated_length_s));
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<ConnectedDevice> jacks, ListConnectedDevices(*sdk->k4a));
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<LiveRig> rig, LiveRig::Open(sdk->k4a, sdk->k4abt, rig_options));
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<NodeLink> link, NodeLink::Create(dds, name));
  out << "node " << name << " of rig " << dds.rig << ": DDS domain " << dds.domain_id << ", "
      << internal::DdsTransportText(dds) << ", topics " << RigTopicName(dds.rig, "...") << "\n";
  for (const DeviceInfo& info : rig->devices()) {
    out << "  " << info.serial << "  " << DeviceRoleName(info.role) << " (from its sync jacks)\n";
  }
  for (const std::string& warning : rig->warnings()) out << "warning: " << warning << "\n";
  out << "waiting for `kinmocap serve --rig " << dds.rig << "` to start the chain\n" << std::flush;

  const internal::StopOnSignals stop_on_signals;
  const std::atomic<bool>& stop = stop_on_signals.requested();
  CaptureNodeOptions options;
  options.duration_s = sdk->duration_s;
  internal::ProgressPrinter printer;
  StatusOr<CaptureNodeResult> result =
      RunCaptureNode(rig.get(), jacks, link.get(), options, stop, [&](const CaptureNodeProgress& progress) {
        if (spdlog::should_log(spdlog::level::info)) printer.Print(FormatCaptureNodeProgress(progress));
      });
  if (!result.ok()) return result.status().WithPrefix("node " + name);
  out << "node ended: " << result->stop_reason << "\n"
      << "  " << result->frames << " body frames and " << result->imu_samples << " IMU samples published";
  if (result->publish_errors > 0) out << ", " << result->publish_errors << " publish errors";
  out << "\n";
  for (const std::string& event : result->events_text) out << "  event: " << event << "\n";
  if (link->bad_messages() > 0) out << "  " << link->bad_messages() << " bad control messages dropped\n";
  return Status::Ok();
}

}  // namespace kinmocap
