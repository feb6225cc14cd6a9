#include "commands/command_util.h"

#include "kinmocap/io/output_set.h"

#include <memory>
#include <spdlog/spdlog.h>

namespace kinmocap::internal {

namespace fs = std::filesystem;

StatusOr<SessionSyncOptions> MakeSyncOptions(const SyncCommandOptions& command) {
  SessionSyncOptions options;
  options.sync.match_tolerance_us = command.match_tolerance_us;
  const std::optional<ClockMode> mode = ClockModeFromName(command.mode);
  if (!mode)
    return InvalidArgumentError("--sync: unknown mode '" + command.mode + "' (device, auto, motion)");
  options.clock = *mode;
  return options;
}

std::function<void(double)> ProgressLogger(std::string what) {
  auto next = std::make_shared<double>(0.1);
  return [what = std::move(what), next](double fraction) {
    if (fraction + 1e-9 >= *next) {
      spdlog::info("{}: {:.0f}%", what, fraction * 100.0);
      while (*next <= fraction + 1e-9) *next += 0.1;
    }
  };
}

fs::path FolderOf(const fs::path& file) {
  return file.has_parent_path() ? file.parent_path() : fs::path(".");
}

Status CheckOutputs(const std::vector<fs::path>& outputs, const std::vector<fs::path>& inputs) {
  for (const fs::path& output : outputs) KINMOCAP_RETURN_IF_ERROR(CheckOutputPath(output, inputs));
  return Status::Ok();
}

nlohmann::ordered_json SyncOptionsJson(const SessionSyncOptions& options) {
  return {{"match_tolerance_us", options.sync.match_tolerance_us}, {"clock", ClockModeName(options.clock)}};
}

}  // namespace kinmocap::internal
