#include "commands/command_util.h"

#include "kinmocap/device/k4a_library.h"
#include "kinmocap/io/output_set.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <memory>
#include <optional>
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

StatusOr<std::vector<fs::path>> TakeFolderStreams(const fs::path& folder) {
  std::vector<fs::path> streams;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(folder, error)) {
    std::string extension = entry.path().extension().string();
    std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) {
      return static_cast<char>(std::tolower(c));
    });
    if (extension == ".kmbs" && entry.is_regular_file(error)) streams.push_back(entry.path());
  }
  if (error) return InvalidArgumentError("take folder '" + folder.string() + "': " + error.message());
  if (streams.empty()) {
    return InvalidArgumentError("take folder '" + folder.string() +
                                "' holds no body streams (.kmbs); give a take as a folder of .kmbs files "
                                "or as its stream files");
  }
  std::sort(streams.begin(), streams.end());
  return streams;
}

Status ExpandTakeArguments(const std::vector<fs::path>& arguments,
                           std::vector<std::vector<fs::path>>* takes) {
  takes->clear();
  std::error_code error;
  std::optional<fs::path> file;
  bool any_folder = false;
  for (const fs::path& argument : arguments) {
    if (fs::is_directory(argument, error)) {
      any_folder = true;
    } else if (!file) {
      file = argument;
    }
  }
  if (!any_folder) {
    takes->push_back(arguments);
    return Status::Ok();
  }
  if (file) {
    return InvalidArgumentError("'" + file->string() +
                                "' is a file among take folders: give either the stream files of one take or "
                                "one folder per take");
  }
  for (const fs::path& folder : arguments) {
    KINMOCAP_ASSIGN_OR_RETURN(std::vector<fs::path> streams, TakeFolderStreams(folder));
    takes->push_back(std::move(streams));
  }
  return Status::Ok();
}

nlohmann::ordered_json SyncOptionsJson(const SessionSyncOptions& options) {
  return {{"match_tolerance_us", options.sync.match_tolerance_us}, {"clock", ClockModeName(options.clock)}};
}

// The folder of the stand-in libraries: $KINMOCAP_STANDIN_DIR, else beside the build tree's binary
// (build/apps/kinmocap/kinmocap -> build/standin), else the installed lib/kinmocap/standin.
StatusOr<std::filesystem::path> StandinDirectory() {
  namespace fs = std::filesystem;
  if (const char* dir = std::getenv("KINMOCAP_STANDIN_DIR"); dir != nullptr && *dir != '\0')
    return fs::path(dir);
  std::error_code error;
  const fs::path exe = fs::read_symlink("/proc/self/exe", error);
  if (!error) {
    for (const fs::path& candidate : {exe.parent_path() / ".." / ".." / "standin",
                                      exe.parent_path() / ".." / "lib" / "kinmocap" / "standin"}) {
      if (fs::exists(candidate / kK4aLibraryName)) return fs::weakly_canonical(candidate);
    }
  }
  return NotFoundError(
      "cannot find kinmocap's stand-in SDK libraries (libk4a.so.1.4, libk4abt.so.1.1 in the build's standin/ "
      "folder or lib/kinmocap/standin); set KINMOCAP_STANDIN_DIR to their folder");
}

}  // namespace kinmocap::internal
