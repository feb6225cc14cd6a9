// File: command_util.h
// -----------------------------------------------------------------------------
// Helpers shared by the command implementations (apps/kinmocap/commands/*.cc):
// wall-clock timing, fixed-point formatting, Guard() (which turns a
// precondition violation, THROW_CHECK in an options' Check(), into the Status
// the CLI prints as its one error line), progress logging, the --sync options,
// the output checks every command makes before its work, and Ctrl-C as a
// request to stop (StopOnSignals). Internal to the
// CLI; not installed.
//
// Example:
//   const internal::Clock::time_point start = internal::Clock::now();
//   KINMOCAP_RETURN_IF_ERROR(internal::CheckOutputs({command.out}, command.streams));
//   return internal::Guard("fuse", [&]() -> Status {
//     out << "took " << internal::Fixed(internal::SecondsSince(start), 2) << " s\n";
//     return Status::Ok();
//   });
#pragma once

#include "kinmocap/io/output_set.h"
#include "kinmocap/pipeline/session.h"
#include "kinmocap/util/status.h"

#include "commands/commands.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap::internal {

using Clock = std::chrono::steady_clock;

// While it lives, SIGINT / SIGTERM / SIGHUP set requested() instead of ending the process (io/output_set.h
// SetSignalStopHandler): a live command stops cleanly on Ctrl-C and writes its summary.
class StopOnSignals {
 public:
  StopOnSignals() {
    SetSignalStopHandler([this](int) { requested_ = true; });
  }
  ~StopOnSignals() { SetSignalStopHandler({}); }
  StopOnSignals(const StopOnSignals&) = delete;
  StopOnSignals& operator=(const StopOnSignals&) = delete;
  const std::atomic<bool>& requested() const { return requested_; }

 private:
  std::atomic<bool> requested_{false};
};

inline double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// `value` with `decimals` digits after the point ("%.*f").
inline std::string Fixed(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

// Runs `body` (returning Status), turning std::invalid_argument (THROW_CHECK) into
// InvalidArgument "<context>: <what>".
template <typename F>
Status Guard(std::string_view context, F&& body) {
  try {
    return body();
  } catch (const std::invalid_argument& e) {
    return InvalidArgumentError(std::string(context) + ": " + e.what());
  }
}

// The session's sync options from --sync-tolerance-us and --sync (an unknown mode is an error naming it).
StatusOr<SessionSyncOptions> MakeSyncOptions(const SyncCommandOptions& command);
// The options as written into a command's options.json.
nlohmann::ordered_json SyncOptionsJson(const SessionSyncOptions& options);

// A progress callback (fraction 0..1) that logs "<what>: N%" every 10 %.
std::function<void(double)> ProgressLogger(std::string what);

// The folder of kinmocap's stand-in SDK libraries (device/standin): $KINMOCAP_STANDIN_DIR, else beside the
// build tree's binary (build/apps/kinmocap/kinmocap -> build/standin), else the installed
// lib/kinmocap/standin. kNotFound naming the variable otherwise.
StatusOr<std::filesystem::path> StandinDirectory();

// The folder a file is written in ("." for a bare name).
std::filesystem::path FolderOf(const std::filesystem::path& file);

// The body streams of a take folder: its .kmbs files (not those in subfolders), sorted by name (the session
// order puts the master first). InvalidArgument naming the folder when it holds none.
StatusOr<std::vector<std::filesystem::path>> TakeFolderStreams(const std::filesystem::path& folder);

// Stream arguments that may be take folders: `takes` gets one entry per folder (its streams), or a single
// entry with the arguments as given when none is a folder. Folders and stream files together are an
// InvalidArgument error naming the first file.
Status ExpandTakeArguments(const std::vector<std::filesystem::path>& arguments,
                           std::vector<std::vector<std::filesystem::path>>* takes);

// Before the work: none of `outputs` may be an input, a link or a special file (io/output_set.h), so a
// command refuses at once instead of after minutes of work.
Status CheckOutputs(const std::vector<std::filesystem::path>& outputs,
                    const std::vector<std::filesystem::path>& inputs);

}  // namespace kinmocap::internal
