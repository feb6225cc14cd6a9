#include "kinmocap/io/mot_writer.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/io/number_text.h"

#include <cmath>

namespace kinmocap {
namespace {

bool HasControl(const std::string& text) { return text.find_first_of("\t\r\n") != std::string::npos; }

}  // namespace

Status ValidateMotData(const MotData& data) {
  if (HasControl(data.name)) return InvalidArgumentError("MOT: the name has a tab or newline");
  if (data.column_names.empty()) return InvalidArgumentError("MOT: no columns");
  for (const std::string& column : data.column_names) {
    if (column.empty() || HasControl(column)) {
      return InvalidArgumentError("MOT: column name '" + column + "' is empty or has a tab or newline");
    }
  }
  if (data.time_s.size() != data.rows.size()) {
    return InvalidArgumentError("MOT: " + std::to_string(data.time_s.size()) + " times for " +
                                std::to_string(data.rows.size()) + " rows");
  }
  for (std::size_t r = 0; r < data.rows.size(); ++r) {
    if (data.rows[r].size() != data.column_names.size()) {
      return InvalidArgumentError("MOT: row " + std::to_string(r + 1) + " has " +
                                  std::to_string(data.rows[r].size()) + " values, expected " +
                                  std::to_string(data.column_names.size()));
    }
    if (!std::isfinite(data.time_s[r]) || (r > 0 && data.time_s[r] < data.time_s[r - 1])) {
      return InvalidArgumentError("MOT: row " + std::to_string(r + 1) + ": time is not finite or decreases");
    }
  }
  return Status::Ok();
}

std::string MotToText(const MotData& data) {
  std::string out = data.name + "\nversion=1\nnRows=" + std::to_string(data.rows.size()) +
                    "\nnColumns=" + std::to_string(data.column_names.size() + 1) +
                    "\ninDegrees=yes\nendheader\ntime";
  for (const std::string& column : data.column_names) out += "\t" + column;
  out += "\n";
  for (std::size_t r = 0; r < data.rows.size(); ++r) {
    AppendFixed(&out, data.time_s[r], 6);
    for (const std::optional<double>& value : data.rows[r]) {
      out.push_back('\t');
      if (value && std::isfinite(*value)) {
        AppendFixed(&out, *value, 3);
      } else {
        out += "NaN";
      }
    }
    out.push_back('\n');
  }
  return out;
}

Status WriteMotFile(const std::filesystem::path& path, const MotData& data) {
  if (Status status = ValidateMotData(data); !status.ok()) {
    return Status(status.code(), "'" + path.string() + "': " + status.message());
  }
  return WriteFileAtomically(path, MotToText(data));
}

}  // namespace kinmocap
