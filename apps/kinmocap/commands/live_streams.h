// File: live_streams.h
// -----------------------------------------------------------------------------
// The live outputs of `capture` and `replay --realtime`: --serve PORT (the
// browser viewer's live page and the WebSocket stream, sinks/live_stream_server.h,
// on 127.0.0.1 unless --listen ADDR, which then needs a token) and --vmc
// HOST:PORT (sinks/vmc_sender.h). CommandStreams owns the server and the
// senders and gives the pipeline one LiveOutputs (pipeline/live_outputs.h).
// Internal to the CLI.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<CommandStreams> streams,
//                             CommandStreams::Start(command.streams, info, next_sink, out));
//   RunLiveCapture(..., streams ? streams->outputs() : nullptr, ...);
//   streams->PrintSummary(out);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/pipeline/live_outputs.h"
#include "kinmocap/sinks/live_sink.h"
#include "kinmocap/util/status.h"

#include "commands/commands.h"

#include <CLI/CLI.hpp>
#include <filesystem>
#include <map>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

namespace kinmocap::internal {

// --serve, --listen, --token, --vmc, --vmc-person on `command`.
void AddStreamOptions(CLI::App* command, StreamCommandOptions* options);

// The world frame, the cameras and the serials the live streams show: the rig's world frame (its floor;
// else the master camera turned upright, with a warning), every device's depth camera as a frustum.
LiveStreamInfo MakeLiveStreamInfo(const std::vector<DeviceInfo>& devices,
                                  const RigCalibration& rig,
                                  const std::filesystem::path& calib_path,
                                  const std::string& command);

class CommandStreams {
 public:
  // Starts what `options` asks for (nullptr when nothing, and no `extra`) and prints where it serves / sends.
  // `next` (optional) gets every frame after the streams; `extra`: further live sinks the caller owns
  // (serve's DDS publisher), fed first.
  static StatusOr<std::unique_ptr<CommandStreams>> Start(const StreamCommandOptions& options,
                                                         const LiveStreamInfo& info,
                                                         FuseSink* next,
                                                         std::ostream& out,
                                                         const std::vector<LiveSink*>& extra = {});
  ~CommandStreams();
  LiveOutputs* outputs();
  // "streams: websocket ..., vmc ..." and, for the server, its request counts.
  void PrintSummary(std::ostream& out) const;

 private:
  struct Impl;
  explicit CommandStreams(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// 32 random hex digits (std::random_device), for a server exposed beyond loopback.
std::string RandomToken();

}  // namespace kinmocap::internal
