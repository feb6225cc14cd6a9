#include "kinmocap/io/trc_writer.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/io/number_text.h"

#include <cmath>

namespace kinmocap {

Status ValidateTrcData(const TrcData& data) {
  if (!std::isfinite(data.rate_hz) || data.rate_hz <= 0.0 || data.rate_hz > 10000.0) {
    return InvalidArgumentError("TRC: rate must be in (0, 10000] Hz");
  }
  if (data.marker_names.empty()) return InvalidArgumentError("TRC: no markers");
  for (const std::string& name : data.marker_names) {
    if (name.empty() || name.find_first_of("\t\r\n") != std::string::npos) {
      return InvalidArgumentError("TRC: marker name '" + name + "' is empty or has a tab or newline");
    }
  }
  for (std::size_t f = 0; f < data.frames.size(); ++f) {
    if (data.frames[f].size() != data.marker_names.size()) {
      return InvalidArgumentError("TRC: frame " + std::to_string(f + 1) + " has " +
                                  std::to_string(data.frames[f].size()) + " markers, expected " +
                                  std::to_string(data.marker_names.size()));
    }
    for (const std::optional<Eigen::Vector3d>& p : data.frames[f]) {
      if (p && !p->allFinite()) {
        return InvalidArgumentError("TRC: frame " + std::to_string(f + 1) + " has a non-finite marker");
      }
    }
  }
  return Status::Ok();
}

namespace {

// One row per frame: frame number (1-based), time (s), x y z of each marker (mm; empty cells when missing).
void AppendRows(std::string* out, const TrcData& data, char separator) {
  for (std::size_t f = 0; f < data.frames.size(); ++f) {
    *out += std::to_string(f + 1);
    out->push_back(separator);
    AppendFixed(out, static_cast<double>(f) / data.rate_hz, 6);
    for (const std::optional<Eigen::Vector3d>& p : data.frames[f]) {
      for (int axis = 0; axis < 3; ++axis) {
        out->push_back(separator);
        if (p) AppendFixed(out, (*p)[axis], 3);
      }
    }
    out->push_back('\n');
  }
}

}  // namespace

std::string TrcToText(const TrcData& data, std::string_view file_name) {
  const std::string frames = std::to_string(data.frames.size());
  const std::string markers = std::to_string(data.marker_names.size());
  std::string out = "PathFileType\t4\t(X/Y/Z)\t" + std::string(file_name) + "\n";
  out +=
      "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
  std::string rate;
  AppendFixed(&rate, data.rate_hz, 2);
  out += rate + "\t" + rate + "\t" + frames + "\t" + markers + "\tmm\t" + rate + "\t1\t" + frames + "\n";
  out += "Frame#\tTime";
  for (const std::string& name : data.marker_names) out += "\t" + name + "\t\t";
  out += "\n\t";
  for (std::size_t m = 1; m <= data.marker_names.size(); ++m) {
    const std::string k = std::to_string(m);
    out += "\tX" + k + "\tY" + k + "\tZ" + k;
  }
  out += "\n\n";
  AppendRows(&out, data, '\t');
  return out;
}

std::string MarkersToCsv(const TrcData& data) {
  std::string out = "frame,time_s";
  for (const std::string& name : data.marker_names) out += "," + name + "_x," + name + "_y," + name + "_z";
  out.push_back('\n');
  AppendRows(&out, data, ',');
  return out;
}

Status WriteMarkersCsvFile(const std::filesystem::path& path, const TrcData& data) {
  if (Status status = ValidateTrcData(data); !status.ok()) {
    return Status(status.code(), "'" + path.string() + "': " + status.message());
  }
  for (const std::string& name : data.marker_names) {
    if (name.find_first_of(",\"") != std::string::npos) {
      return InvalidArgumentError("'" + path.string() + "': marker name '" + name + "' has a comma or quote");
    }
  }
  return WriteFileAtomically(path, MarkersToCsv(data));
}

Status WriteTrcFile(const std::filesystem::path& path, const TrcData& data) {
  if (Status status = ValidateTrcData(data); !status.ok()) {
    return Status(status.code(), "'" + path.string() + "': " + status.message());
  }
  return WriteFileAtomically(path, TrcToText(data, path.filename().string()));
}

}  // namespace kinmocap
