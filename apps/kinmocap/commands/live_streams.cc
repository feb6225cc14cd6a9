#include "commands/live_streams.h"

#include "kinmocap/fusion/robust_fusion.h"
#include "kinmocap/sinks/http_server.h"
#include "kinmocap/sinks/live_stream_server.h"
#include "kinmocap/sinks/viewer_assets.h"
#include "kinmocap/sinks/vmc_sender.h"

#include "commands/command_util.h"
#include "commands/world_frame_choice.h"

#include <random>
#include <spdlog/spdlog.h>

namespace kinmocap::internal {

std::string RandomToken() {
  std::random_device device;
  std::string token;
  static const char* kHex = "0123456789abcdef";
  for (int i = 0; i < 32; ++i) token.push_back(kHex[device() % 16]);
  return token;
}

void AddStreamOptions(CLI::App* command, StreamCommandOptions* options) {
  command
      ->add_option("--serve",
                   options->serve_port,
                   "Serve the live viewer (http://ADDR:PORT/?live) and the fused stream as WebSocket JSON "
                   "(ws://ADDR:PORT/live; docs/formats.md \"Live stream\") on PORT (0: any free port)")
      ->check(CLI::Range(0, 65535));
  command->add_option("--listen",
                      options->listen,
                      "Address to serve on (default 127.0.0.1). Any other address exposes the stream: a "
                      "token is then required (--token, else one is made and printed)");
  command->add_option("--token", options->token, "Token every client must present (?token=...)");
  command->add_option("--vmc",
                      options->vmc,
                      "Send the fused skeleton as VMC (OSC over UDP: Unity humanoid bones, metres, Y up) to "
                      "HOST:PORT, e.g. 127.0.0.1:39539 (VSeeFace, EVMC4U, VMC receivers)");
  command->add_option("--vmc-person",
                      options->vmc_person,
                      "The person id VMC animates (default: the lowest id in each frame)");
}

LiveStreamInfo MakeLiveStreamInfo(const std::vector<DeviceInfo>& devices,
                                  const RigCalibration& rig,
                                  const std::filesystem::path& calib_path,
                                  const std::string& command) {
  std::vector<std::string> serials;
  std::map<std::string, const DeviceInfo*> infos;
  for (const DeviceInfo& device : devices) {
    serials.push_back(device.serial);
    infos[device.serial] = &device;
  }
  LiveStreamInfo info;
  info.device_serials = serials;
  FusedSession no_frames;
  no_frames.device_serials = serials;
  const ChosenWorldFrame world = ChooseWorldFrame(rig, calib_path, no_frames, command);
  if (world.fallback) spdlog::warn("{}: {}", command, world.note);
  info.world_from_master_color = world.world_from_master_color;
  info.world_note = "world frame: " + world.note;
  info.cameras = ViewerCamerasOfRig(rig, infos, world.world_from_master_color);
  return info;
}

struct CommandStreams::Impl {
  std::unique_ptr<HttpServer> server;
  std::unique_ptr<LiveStreamServer> websocket;
  std::unique_ptr<VmcSender> vmc;
  std::unique_ptr<LiveOutputs> outputs;
};

CommandStreams::CommandStreams(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CommandStreams::~CommandStreams() {
  if (impl_->vmc) impl_->vmc->Stop();
  if (impl_->server) impl_->server->Stop();
}
LiveOutputs* CommandStreams::outputs() { return impl_->outputs.get(); }

StatusOr<std::unique_ptr<CommandStreams>> CommandStreams::Start(const StreamCommandOptions& options,
                                                                const LiveStreamInfo& info,
                                                                FuseSink* next,
                                                                std::ostream& out,
                                                                const std::vector<LiveSink*>& extra) {
  if (!options.any() && extra.empty()) return std::unique_ptr<CommandStreams>();
  auto impl = std::make_unique<Impl>();
  std::vector<LiveSink*> sinks = extra;
  if (!options.vmc.empty()) {
    const std::size_t colon = options.vmc.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == options.vmc.size()) {
      return InvalidArgumentError("--vmc '" + options.vmc + "': expected HOST:PORT, e.g. 127.0.0.1:39539");
    }
    VmcSenderOptions vmc;
    vmc.host = options.vmc.substr(0, colon);
    if (vmc.host.size() > 2 && vmc.host.front() == '[' && vmc.host.back() == ']') {
      vmc.host = vmc.host.substr(1, vmc.host.size() - 2);
    }
    char* end = nullptr;
    const long port = std::strtol(options.vmc.c_str() + colon + 1, &end, 10);
    if (*end != '\0' || port < 1 || port > 65535) {
      return InvalidArgumentError("--vmc '" + options.vmc + "': the port must be 1..65535");
    }
    vmc.port = static_cast<std::uint16_t>(port);
    if (options.vmc_person >= 0) vmc.person_id = static_cast<std::uint32_t>(options.vmc_person);
    StatusOr<std::unique_ptr<VmcSender>> sender = VmcSender::Create(vmc);
    if (!sender.ok()) return sender.status().WithPrefix("--vmc");
    impl->vmc = std::move(*sender);
    sinks.push_back(impl->vmc.get());
  }
  HttpServerOptions http;
  if (options.serve_port >= 0) {
    impl->server = std::make_unique<HttpServer>();
    for (const ViewerAsset& asset : ViewerAssets()) {
      impl->server->AddResource(
          std::string(asset.path),
          {std::string(asset.content_type), std::make_shared<const std::string>(asset.bytes)});
    }
    impl->websocket = std::make_unique<LiveStreamServer>(impl->server.get());
    sinks.push_back(impl->websocket.get());
    http.bind_address = options.listen;
    http.port = static_cast<std::uint16_t>(options.serve_port);
    http.token = options.token;
    if (!IsLoopbackAddress(options.listen) && http.token.empty()) http.token = RandomToken();
    KINMOCAP_RETURN_IF_ERROR(http.Check().WithPrefix("--listen"));
  }
  impl->outputs = std::make_unique<LiveOutputs>(sinks, next);
  impl->outputs->BeginStreams(info);
  if (impl->server) {
    KINMOCAP_ASSIGN_OR_RETURN(const std::uint16_t port, impl->server->Start(http));
    const std::string host =
        options.listen.find(':') != std::string::npos ? "[" + options.listen + "]" : options.listen;
    const std::string token = http.token.empty() ? "" : "token=" + http.token;
    out << "live viewer: http://" << host << ":" << port << "/?live" << (token.empty() ? "" : "&" + token)
        << "\n"
        << "live stream: ws://" << host << ":" << port << kLiveStreamPath
        << (token.empty() ? "" : "?" + token) << "  (JSON, docs/formats.md \"Live stream\")"
        << (ViewerAssetsBuilt() ? ""
                                : "\n  (this build has no viewer page: scripts/install-deps, then build)")
        << "\n";
  }
  if (impl->vmc) out << "vmc: sending to " << options.vmc << " (OSC over UDP)\n";
  out << std::flush;
  return std::unique_ptr<CommandStreams>(new CommandStreams(std::move(impl)));
}

void CommandStreams::PrintSummary(std::ostream& out) const {
  const std::vector<LiveSinkStats> stats = impl_->outputs->Stats();
  for (const LiveSinkStats& s : stats) {
    const bool websocket = s.name == "websocket";
    out << "  " << s.name << ": " << s.sent << " frames sent of " << s.offered << " offered"
        << (websocket ? " (summed over clients)" : "") << ", " << s.dropped
        << (websocket ? " dropped for clients that read too slowly" : " dropped (its queue full)");
    if (s.refused > 0) out << ", " << s.refused << " clients refused or closed";
    if (s.sent > 0) {
      out << "; added latency p50 " << Fixed(s.latency_p50_ms, 2) << " ms, p99 " << Fixed(s.latency_p99_ms, 2)
          << " ms";
    }
    out << "\n";
  }
}

}  // namespace kinmocap::internal
