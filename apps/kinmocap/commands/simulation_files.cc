#include "commands/simulation_files.h"

#include "kinmocap/camera/calibration.h"
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/ground_truth_file.h"
#include "kinmocap/io/scenario_reader.h"

#include <algorithm>
#include <cctype>
#include <string_view>

namespace kinmocap::internal {

namespace fs = std::filesystem;

std::string DeviceFileStem(int index, const DeviceStream& stream) {
  return "device" + std::to_string(index) + "_" + stream.info.serial;
}

std::vector<fs::path> SimulationFiles(const SimulationResult& result) {
  std::vector<fs::path> files;
  for (std::size_t d = 0; d < result.streams.size(); ++d) {
    const DeviceStream& stream = result.streams[d];
    files.emplace_back(DeviceFileStem(static_cast<int>(d), stream) + std::string(kBodyStreamExtension));
    if (stream.info.calibration) {
      files.emplace_back(DeviceFileStem(static_cast<int>(d), stream) + "_factory_calibration.json");
    }
  }
  files.push_back(fs::path("truth") / kGroundTruthJsonName);
  files.push_back(fs::path("truth") / kGroundTruthJointsName);
  files.emplace_back("options.json");
  return files;
}

std::vector<fs::path> OtherSimulationFiles(const fs::path& dir, const std::vector<fs::path>& keep) {
  std::vector<fs::path> other;
  auto owned = [](const std::string& name) {
    if (name == "options.json") return true;
    if (name.rfind("device", 0) != 0) return false;
    std::size_t i = 6;
    while (i < name.size() && std::isdigit(static_cast<unsigned char>(name[i]))) ++i;
    if (i == 6 || i >= name.size() || name[i] != '_') return false;
    auto ends_with = [&name](std::string_view tail) {
      return name.size() >= tail.size() && name.compare(name.size() - tail.size(), tail.size(), tail) == 0;
    };
    return ends_with(kBodyStreamExtension) || ends_with("_factory_calibration.json");
  };
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    const fs::path rel = entry.path().filename();
    if (entry.is_regular_file(error) && owned(rel.string()) &&
        std::find(keep.begin(), keep.end(), rel) == keep.end()) {
      other.push_back(rel);
    }
  }
  for (const std::string_view name : {kGroundTruthJsonName, kGroundTruthJointsName}) {
    const fs::path rel = fs::path("truth") / name;
    if (fs::is_regular_file(dir / rel, error) && std::find(keep.begin(), keep.end(), rel) == keep.end()) {
      other.push_back(rel);
    }
  }
  std::sort(other.begin(), other.end());
  return other;
}

Status ClaimSimulationFolder(OutputSet* outputs,
                             const fs::path& sub,
                             const std::vector<fs::path>& files,
                             bool force) {
  const fs::path dir = sub.empty() ? outputs->folder() : outputs->folder() / sub;
  const std::vector<fs::path> other = OtherSimulationFiles(dir, files);
  if (other.empty()) return Status::Ok();
  if (!force) {
    std::string names;
    for (std::size_t i = 0; i < other.size() && i < 3; ++i) names += (i ? ", " : "") + other[i].string();
    if (other.size() > 3) names += ", ...";
    return FailedPreconditionError("output folder '" + dir.string() + "' holds " +
                                   std::to_string(other.size()) + " files of another simulated take (" +
                                   names +
                                   ") that this run would not replace; use --force to remove them, or choose "
                                   "another --out");
  }
  for (const fs::path& rel : other) outputs->RemoveAtCommit(sub / rel);
  return Status::Ok();
}

StatusOr<std::vector<fs::path>> WriteSimulation(OutputSet* outputs,
                                                const fs::path& sub,
                                                const SimulatorOptions& options,
                                                const SimulationResult& result) {
  std::vector<fs::path> written;
  for (std::size_t d = 0; d < result.streams.size(); ++d) {
    const DeviceStream& stream = result.streams[d];
    const fs::path stream_rel =
        sub / (DeviceFileStem(static_cast<int>(d), stream) + std::string(kBodyStreamExtension));
    KINMOCAP_RETURN_IF_ERROR(WriteBodyStream(outputs->Staged(stream_rel), stream));
    written.push_back(outputs->folder() / stream_rel);
    if (stream.info.calibration) {
      const fs::path calibration_rel =
          sub / (DeviceFileStem(static_cast<int>(d), stream) + "_factory_calibration.json");
      KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(outputs->Staged(calibration_rel),
                                                   FactoryCalibrationToJson(*stream.info.calibration)));
      written.push_back(outputs->folder() / calibration_rel);
    }
  }
  const fs::path truth_dir = outputs->Staged(sub / "truth" / kGroundTruthJsonName).parent_path();
  KINMOCAP_RETURN_IF_ERROR(WriteGroundTruth(truth_dir, result.truth));
  written.push_back(outputs->folder() / sub / "truth" / kGroundTruthJsonName);
  written.push_back(outputs->folder() / sub / "truth" / kGroundTruthJointsName);
  KINMOCAP_RETURN_IF_ERROR(
      WriteFileAtomically(outputs->Staged(sub / "options.json"), SimulatorOptionsToJson(options)));
  written.push_back(outputs->folder() / sub / "options.json");
  return written;
}

}  // namespace kinmocap::internal
