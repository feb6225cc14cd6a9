// `kinmocap serve --rig NAME --out SESSION.kmsession [--calib RIG.json]`: the fusion server of a rig spread
// over several PCs (pipeline/rig_server.h; docs/live.md "A rig over several PCs"): waits for the nodes,
// starts the chain (subordinates' nodes first), synchronizes by device timestamp and fuses as `capture` does
// (pipeline/live_capture.h), into a session file, publishing the fused bodies on rt/kinmocap/<rig>/fused
// (sinks/dds_fused_publisher.h) and, with --serve / --vmc, the live streams.
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/io/session_store.h"
#include "kinmocap/net/server_link.h"
#include "kinmocap/pipeline/live_capture.h"
#include "kinmocap/pipeline/rig_server.h"
#include "kinmocap/sinks/dds_fused_publisher.h"

#include "commands/command_util.h"
#include "commands/commands.h"
#include "commands/live_rig_setup.h"
#include "commands/live_streams.h"

#include <atomic>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

using internal::Fixed;
namespace fs = std::filesystem;

std::string NodesLine(const std::vector<RigServer::NodeStats>& nodes) {
  std::string line = "nodes:";
  for (const RigServer::NodeStats& n : nodes) {
    line += " " + n.node + (n.alive ? "" : " LOST") + " (" + std::to_string(n.frames) + " frames";
    if (n.clock_measured) line += ", transport p99 " + Fixed(n.transport_p99_ms, 2) + " ms";
    if (n.lost > 0) line += ", lost " + std::to_string(n.lost) + "x";
    line += ")";
  }
  return line;
}

}  // namespace

Status RunServeImpl(const ServeCommandOptions& command, std::ostream& out) {
  if (command.duration_s < 0.0) return InvalidArgumentError("--duration must be >= 0 s");
  if (!(command.wait_s > 0.0)) return InvalidArgumentError("--wait must be > 0 s");
  std::error_code exists_error;
  if (fs::exists(command.out, exists_error)) {
    return InvalidArgumentError(command.out.string() +
                                ": exists; a session is never overwritten (choose another --out)");
  }
  std::optional<RigCalibration> calibration;
  std::vector<std::string> serials;
  if (!command.calib.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(calibration, ReadRigCalibration(command.calib));
    for (const auto& device : calibration->devices) serials.push_back(device.serial);
  } else if (command.devices < 1 || command.devices > 9) {
    return InvalidArgumentError(
        "serve needs --calib RIG.json (its devices are the ones to wait for, and it fuses) or --devices N "
        "(1..9, record only)");
  }
  if (command.streams.any() && !calibration) {
    return InvalidArgumentError("--serve / --vmc stream the fused skeletons: they need --calib");
  }
  KINMOCAP_ASSIGN_OR_RETURN(const DdsOptions dds, internal::DdsOptionsOf(command.dds, "server"));
  RigServerOptions server_options;
  server_options.wait_for_nodes_s = command.wait_s;
  if (const auto scheme = DelaySchemeFromName(command.delay_scheme)) {
    server_options.chain.delay_scheme = *scheme;
  } else {
    return InvalidArgumentError("--delay-scheme: unknown scheme '" + command.delay_scheme + "'");
  }
  server_options.chain.delay_step_us = command.delay_step_us;
  KINMOCAP_RETURN_IF_ERROR(internal::Guard("serve", [&] {
    dds.Check();
    server_options.Check();
    return Status::Ok();
  }));
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<ServerLink> link, ServerLink::Create(dds));
  out << "server of rig " << dds.rig << ": DDS domain " << dds.domain_id << ", "
      << internal::DdsTransportText(dds) << "; waiting for "
      << (calibration ? std::to_string(serials.size()) + " devices of " + command.calib.string()
                      : std::to_string(command.devices) + " devices")
      << "\n"
      << std::flush;

  const internal::StopOnSignals stop_on_signals;
  const std::atomic<bool>& stop = stop_on_signals.requested();
  KINMOCAP_ASSIGN_OR_RETURN(
      std::unique_ptr<RigServer> server,
      RigServer::Start(std::move(link),
                       serials,
                       static_cast<std::size_t>(std::max(command.devices, 0)),
                       server_options,
                       stop,
                       [&](const std::string& line) { out << line << "\n"
                                                          << std::flush; }));
  const std::vector<DeviceInfo>& devices = server->devices();
  if (calibration) {
    KINMOCAP_RETURN_IF_ERROR(internal::CheckCalibrationCovers(*calibration, devices, command.calib));
  }
  const std::vector<std::string> node_of = server->node_of_device();
  for (std::size_t d = 0; d < devices.size(); ++d) {
    out << "  " << devices[d].serial << "  " << DeviceRoleName(devices[d].role) << " on node " << node_of[d]
        << ", depth delay " << devices[d].depth_delay_off_color_us << " us\n";
  }

  // The fused output on DDS, and the live streams.
  std::unique_ptr<DdsFusedPublisher> publisher;
  std::vector<LiveSink*> extra;
  if (calibration && !command.no_dds_output) {
    KINMOCAP_ASSIGN_OR_RETURN(publisher, DdsFusedPublisher::Create(dds));
    extra.push_back(publisher.get());
    out << "fused bodies on DDS: " << RigTopicName(dds.rig, "fused")
        << " (kinmocap_msgs::msg::dds_::FusedFrame_)\n";
  }
  std::unique_ptr<internal::CommandStreams> streams;
  if (calibration && (command.streams.any() || !extra.empty())) {
    KINMOCAP_ASSIGN_OR_RETURN(streams,
                              internal::CommandStreams::Start(
                                  command.streams,
                                  internal::MakeLiveStreamInfo(devices, *calibration, command.calib, "serve"),
                                  nullptr,
                                  out,
                                  extra));
  }
  nlohmann::ordered_json options_json = {{"rig", dds.rig},
                                         {"domain", dds.domain_id},
                                         {"delay_scheme", command.delay_scheme},
                                         {"delay_step_us", command.delay_step_us},
                                         {"calib", command.calib.string()},
                                         {"duration_s", command.duration_s},
                                         {"chain_was_running", server->restarted_chain()}};
  SessionHeader header{
      VersionString(), CurrentUtcIso8601(), command.command_line, "dds:" + dds.rig, options_json.dump()};
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<SessionWriter> session,
                            SessionWriter::Create(command.out, header, devices));
  out << "serving " << devices.size() << " devices into " << command.out.string()
      << (command.duration_s > 0 ? " for " + Fixed(command.duration_s, 1) + " s"
                                 : std::string(" until Ctrl-C"))
      << (calibration ? ", fusing with " + command.calib.string()
                      : std::string(", recording only (no --calib)"))
      << "\n"
      << std::flush;
  RigServer* const rig_server = server.get();
  LiveInputs inputs{&server->frames(),
                    &server->imu(),
                    &server->events(),
                    [rig_server] { return rig_server->health(); },
                    streams ? streams->outputs() : nullptr};
  LiveCaptureOptions capture_options;
  capture_options.duration_s = command.duration_s;
  internal::ProgressPrinter printer;
  StatusOr<LiveCaptureResult> result = RunLiveCapture(
      devices,
      inputs,
      calibration ? &*calibration : nullptr,
      session.get(),
      streams ? static_cast<FuseSink*>(streams->outputs()) : nullptr,
      capture_options,
      stop,
      [&](const LiveProgress& progress) {
        if (spdlog::should_log(spdlog::level::info)) {
          printer.Print(FormatLiveProgress(progress) + "\n" + NodesLine(rig_server->node_stats()));
        }
      },
      [rig_server] { rig_server->Stop(); });
  server->Stop();
  if (publisher) publisher->Stop();
  if (!result.ok()) {
    (void)session->Finish("stopped: " + result.status().message());
    return result.status().WithPrefix("serve (the session holds what was received before)");
  }
  KINMOCAP_RETURN_IF_ERROR(session->Finish("complete"));
  out << "serve ended: " << result->stop_reason << "\n";
  internal::PrintLiveSyncSummary(
      *result, devices, {}, calibration.has_value(), "from the last device's frame published to fused", out);
  for (const RigServer::NodeStats& n : server->node_stats()) {
    out << "  node " << n.node << ": " << n.frames << " frames";
    if (n.lost > 0) out << ", lost " << n.lost << "x, back " << n.rejoined << "x";
    if (n.clock_measured) {
      out << "; host clock " << Fixed(n.clock_offset_ms, 3) << " ms from this one (+/- "
          << Fixed(n.clock_round_trip_ms / 2, 3) << "); transport p50 " << Fixed(n.transport_p50_ms, 2)
          << " ms, p99 " << Fixed(n.transport_p99_ms, 2) << " ms";
    }
    out << "\n";
  }
  if (server->bad_messages() > 0) out << "  " << server->bad_messages() << " bad DDS messages dropped\n";
  if (server->unknown_device_frames() > 0) {
    out << "  " << server->unknown_device_frames() << " frames of devices not in the chain dropped\n";
  }
  if (result->queue_dropped > 0)
    out << "  " << result->queue_dropped << " frames dropped: the server fell behind\n";
  out << "  " << result->imu_samples << " IMU samples, " << result->events << " events\n";
  if (streams) streams->PrintSummary(out);
  const SessionWriter::Stats stats = session->stats();
  out << "wrote " << command.out.string() << " (" << Fixed(static_cast<double>(stats.bytes) / 1e6, 1)
      << " MB)\n";
  return Status::Ok();
}

}  // namespace kinmocap
