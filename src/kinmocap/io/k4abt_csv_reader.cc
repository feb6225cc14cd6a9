#include "kinmocap/io/k4abt_csv_reader.h"

#include "kinmocap/camera/physical_limits.h"
#include "kinmocap/io/file_util.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <system_error>
#include <unordered_map>
#include <utility>
#include <vector>

namespace kinmocap {
namespace {

constexpr int kMaxCellEcho = 40;  // characters of a bad cell quoted in an error message

enum class Field : std::uint8_t { kIgnore, kTimestamp, kBodyId, kConfidence, kX, kY, kZ, kW };

struct Column {
  Field field = Field::kIgnore;
  std::int8_t joint = -1;
};

// Which file of the pair is parsed: positions (c, x, y, z) or orientations (w, x, y, z).
enum class FileKind { kPositions, kOrientations };

struct Layout {
  std::vector<Column> columns;
  std::vector<std::string_view> names;  // header cell text (views into the input), for messages
};

// One parsed data line. values[j] = (x, y, z, unused) for positions, (w, x, y, z) for orientations.
struct Row {
  std::int64_t timestamp_us = 0;
  std::int64_t body_id = 0;
  std::array<int, kNumJoints> confidence{};
  std::array<std::array<float, 4>, kNumJoints> values{};
};

std::string_view Trim(std::string_view s) {
  std::size_t b = 0;
  std::size_t e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
  return s.substr(b, e - b);
}

std::string Echo(std::string_view cell) {
  if (cell.size() <= kMaxCellEcho) return std::string(cell);
  return std::string(cell.substr(0, kMaxCellEcho)) + "...";
}

std::string Where(std::string_view name, int line) { return std::string(name) + ":" + std::to_string(line); }

// Splits text into lines (LF or CRLF), skipping a UTF-8 BOM and blank lines; numbers lines from 1.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {
    if (text_.size() >= 3 && static_cast<unsigned char>(text_[0]) == 0xEF &&
        static_cast<unsigned char>(text_[1]) == 0xBB && static_cast<unsigned char>(text_[2]) == 0xBF) {
      pos_ = 3;
    }
  }

  // The next non-blank line (without its line break) and its 1-based number; false at the end.
  bool Next(std::string_view* line, int* line_number) {
    while (pos_ < text_.size()) {
      const char* begin = text_.data() + pos_;
      const std::size_t left = text_.size() - pos_;
      const void* nl = std::memchr(begin, '\n', left);
      const std::size_t length = nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - begin) : left;
      pos_ += length + (nl ? 1 : 0);
      ++line_;
      std::string_view candidate(begin, length);
      if (!candidate.empty() && candidate.back() == '\r') candidate.remove_suffix(1);
      if (Trim(candidate).empty()) continue;
      *line = candidate;
      *line_number = line_;
      return true;
    }
    return false;
  }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  int line_ = 0;
};

char AxisChar(Field field) {
  switch (field) {
    case Field::kConfidence:
      return 'c';
    case Field::kX:
      return 'x';
    case Field::kY:
      return 'y';
    case Field::kZ:
      return 'z';
    case Field::kW:
      return 'w';
    default:
      return '?';
  }
}

std::array<Field, 4> JointFields(FileKind kind) {
  if (kind == FileKind::kPositions) return {Field::kConfidence, Field::kX, Field::kY, Field::kZ};
  return {Field::kW, Field::kX, Field::kY, Field::kZ};
}

std::string ColumnName(int joint, Field field) {
  return std::string(JointName(JointFromIndex(joint))) + " (" + AxisChar(field) + ")";
}

StatusOr<Layout> ParseHeader(std::string_view line, FileKind kind, std::string_view name) {
  Layout layout;
  const std::array<Field, 4> wanted = JointFields(kind);
  bool has_timestamp = false;
  bool has_body = false;
  std::array<std::array<bool, 4>, kNumJoints> seen{};
  std::size_t start = 0;
  while (true) {
    const std::size_t semi = line.find(';', start);
    const std::string_view cell =
        Trim(line.substr(start, semi == std::string_view::npos ? std::string_view::npos : semi - start));
    Column column;
    if (cell == "timestamp") {
      column.field = Field::kTimestamp;
      if (has_timestamp) return InvalidArgumentError(Where(name, 1) + ": duplicate column 'timestamp'");
      has_timestamp = true;
    } else if (cell == "body_idx") {
      column.field = Field::kBodyId;
      if (has_body) return InvalidArgumentError(Where(name, 1) + ": duplicate column 'body_idx'");
      has_body = true;
    } else {
      // "<JOINT> (<axis>)"; anything else is an extra column and ignored.
      const std::size_t open = cell.rfind('(');
      if (open != std::string_view::npos && cell.size() == open + 3 && cell.back() == ')') {
        const std::optional<JointId> joint = JointFromName(Trim(cell.substr(0, open)));
        const char axis = cell[open + 1];
        for (int f = 0; f < 4 && joint; ++f) {
          if (AxisChar(wanted[f]) != axis) continue;
          if (seen[Index(*joint)][f]) {
            return InvalidArgumentError(Where(name, 1) + ": duplicate column '" + std::string(cell) + "'");
          }
          seen[Index(*joint)][f] = true;
          column.field = wanted[f];
          column.joint = static_cast<std::int8_t>(Index(*joint));
        }
      }
    }
    layout.columns.push_back(column);
    layout.names.push_back(cell);
    if (semi == std::string_view::npos) break;
    start = semi + 1;
  }
  if (!has_timestamp) return InvalidArgumentError(Where(name, 1) + ": missing column 'timestamp'");
  if (!has_body) return InvalidArgumentError(Where(name, 1) + ": missing column 'body_idx'");
  for (int j = 0; j < kNumJoints; ++j) {
    for (int f = 0; f < 4; ++f) {
      if (!seen[j][f]) {
        return InvalidArgumentError(Where(name, 1) + ": missing column '" + ColumnName(j, wanted[f]) + "'");
      }
    }
  }
  return layout;
}

template <typename T>
bool ParseNumber(std::string_view cell, T* value) {
  if (cell.empty()) return false;
  const char* begin = cell.data();
  const char* end = cell.data() + cell.size();
  if (*begin == '+') ++begin;  // from_chars does not take a leading '+'
  const std::from_chars_result result = std::from_chars(begin, end, *value);
  return result.ec == std::errc() && result.ptr == end;
}

Status CellError(std::string_view name,
                 int line,
                 const Layout& layout,
                 std::size_t column,
                 std::string_view what,
                 std::string_view cell) {
  return InvalidArgumentError(Where(name, line) + ": column '" + std::string(layout.names[column]) +
                              "': " + std::string(what) + ": '" + Echo(cell) + "'");
}

// Parses one data line into `row`.
Status ParseRow(
    std::string_view line, const Layout& layout, std::string_view name, int line_number, Row* row) {
  const std::size_t num_columns = layout.columns.size();
  const char* p = line.data();
  const char* const end = line.data() + line.size();
  std::size_t column = 0;
  while (true) {
    const void* semi_ptr = std::memchr(p, ';', static_cast<std::size_t>(end - p));
    const char* cell_end = semi_ptr ? static_cast<const char*>(semi_ptr) : end;
    if (column >= num_columns) {
      std::size_t total = num_columns + 1;
      for (const char* q = cell_end; q < end; ++q) total += (*q == ';') ? 1 : 0;
      return InvalidArgumentError(Where(name, line_number) + ": expected " + std::to_string(num_columns) +
                                  " columns, got " + std::to_string(total));
    }
    const Column& spec = layout.columns[column];
    if (spec.field != Field::kIgnore) {
      std::string_view cell(p, static_cast<std::size_t>(cell_end - p));
      // Fast path: cells written by the extractor have no surrounding blanks.
      if (!cell.empty() && (cell.front() == ' ' || cell.front() == '\t' || cell.back() == ' ' ||
                            cell.back() == '\t' || cell.back() == '\r')) {
        cell = Trim(cell);
      }
      switch (spec.field) {
        case Field::kTimestamp:
          if (!ParseNumber(cell, &row->timestamp_us)) {
            return CellError(name, line_number, layout, column, "not an integer", cell);
          }
          break;
        case Field::kBodyId:
          if (!ParseNumber(cell, &row->body_id)) {
            return CellError(name, line_number, layout, column, "not an integer", cell);
          }
          break;
        case Field::kConfidence:
          if (!ParseNumber(cell, &row->confidence[spec.joint])) {
            return CellError(name, line_number, layout, column, "not an integer", cell);
          }
          break;
        default: {
          float value = 0.0f;
          if (!ParseNumber(cell, &value))
            return CellError(name, line_number, layout, column, "not a number", cell);
          if (!std::isfinite(value)) return CellError(name, line_number, layout, column, "not finite", cell);
          const int slot = spec.field == Field::kW   ? 0
                           : spec.field == Field::kX ? 1
                           : spec.field == Field::kY ? 2
                                                     : 3;
          row->values[spec.joint][slot] = value;
          break;
        }
      }
    }
    ++column;
    if (!semi_ptr) break;
    p = cell_end + 1;
  }
  if (column != num_columns) {
    return InvalidArgumentError(Where(name, line_number) + ": expected " + std::to_string(num_columns) +
                                " columns, got " + std::to_string(column));
  }
  return Status::Ok();
}

// Checks the ids of a data line: body_idx is -1 (no body) or a 32-bit id; the timestamp is >= 0.
Status CheckIds(const Row& row, const Layout& layout, std::string_view name, int line_number) {
  auto column_of = [&layout](Field field) {
    for (std::size_t c = 0; c < layout.columns.size(); ++c) {
      if (layout.columns[c].field == field) return c;
    }
    return std::size_t{0};
  };
  if (row.body_id < -1 ||
      row.body_id > static_cast<std::int64_t>(std::numeric_limits<std::uint32_t>::max())) {
    return CellError(name,
                     line_number,
                     layout,
                     column_of(Field::kBodyId),
                     "body id out of range",
                     std::to_string(row.body_id));
  }
  if (row.timestamp_us < 0) {
    return CellError(name,
                     line_number,
                     layout,
                     column_of(Field::kTimestamp),
                     "negative timestamp",
                     std::to_string(row.timestamp_us));
  }
  return Status::Ok();
}

std::size_t ConfidenceColumn(const Layout& layout, int joint) {
  for (std::size_t c = 0; c < layout.columns.size(); ++c) {
    if (layout.columns[c].field == Field::kConfidence && layout.columns[c].joint == joint) return c;
  }
  return 0;
}

struct OrientationRow {
  std::int64_t timestamp_us = 0;
  std::int64_t body_id = 0;
  std::array<Eigen::Quaternionf, kNumJoints> orientation;
  bool used = false;
};

StatusOr<std::vector<OrientationRow>> ParseOrientations(std::string_view text, std::string_view name) {
  LineReader reader(text);
  std::string_view line;
  int line_number = 0;
  if (!reader.Next(&line, &line_number)) return InvalidArgumentError(std::string(name) + ": empty file");
  KINMOCAP_ASSIGN_OR_RETURN(const Layout layout, ParseHeader(line, FileKind::kOrientations, name));
  std::vector<OrientationRow> rows;
  rows.reserve(text.size() / 1024 + 1);
  Row row;
  while (reader.Next(&line, &line_number)) {
    KINMOCAP_RETURN_IF_ERROR(ParseRow(line, layout, name, line_number, &row));
    KINMOCAP_RETURN_IF_ERROR(CheckIds(row, layout, name, line_number));
    if (row.body_id == -1) continue;  // a "no body" line
    OrientationRow& out = rows.emplace_back();
    out.timestamp_us = row.timestamp_us;
    out.body_id = row.body_id;
    for (int j = 0; j < kNumJoints; ++j) {
      const std::array<float, 4>& v = row.values[j];
      Eigen::Quaternionf q(v[0], v[1], v[2], v[3]);
      // A zero or non-finite quaternion is kept as it is: SanitizeDeviceStream (LoadDeviceStream) makes that
      // joint NONE and counts it, one bad sample does not reject the file. The norm in double: a finite
      // component beyond ~1.8e19 overflows a float's square (found by fuzz/k4abt_csv_fuzzer.cc).
      const double norm = q.coeffs().cast<double>().norm();
      if (norm > 1e-3 && std::isfinite(norm)) q.coeffs() = (q.coeffs().cast<double>() / norm).cast<float>();
      out.orientation[j] = q;
    }
  }
  return rows;
}

std::string DefaultOrientationsName(std::string_view name) {
  const std::size_t at = name.rfind("positions");
  if (at == std::string_view::npos) return std::string(name) + " (orientations)";
  std::string out(name);
  out.replace(at, 9, "orientations");
  return out;
}

void AppendFixed(std::string* out, float value) {
  char buffer[64];
  const std::to_chars_result result =
      std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::fixed, 6);
  out->append(buffer, result.ptr);
}

void AppendInt(std::string* out, std::int64_t value) {
  char buffer[32];
  const std::to_chars_result result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, result.ptr);
}

std::string Header(FileKind kind) {
  std::string header = "timestamp;body_idx";
  const std::array<Field, 4> fields = JointFields(kind);
  for (int j = 0; j < kNumJoints; ++j) {
    for (const Field f : fields) {
      header += ';';
      header += ColumnName(j, f);
    }
  }
  header += '\n';
  return header;
}

}  // namespace

StatusOr<DeviceStream> ParseK4abtCsv(std::string_view positions_text,
                                     std::optional<std::string_view> orientations_text,
                                     std::string_view name_for_errors,
                                     std::string_view orientations_name_for_errors) {
  const std::string_view name = name_for_errors;
  LineReader reader(positions_text);
  std::string_view line;
  int line_number = 0;
  if (!reader.Next(&line, &line_number)) return InvalidArgumentError(std::string(name) + ": empty file");
  KINMOCAP_ASSIGN_OR_RETURN(const Layout layout, ParseHeader(line, FileKind::kPositions, name));

  DeviceStream stream;
  stream.info.source = std::string(name);
  stream.frames.reserve(positions_text.size() / 1000 + 1);
  Row row;
  int data_lines = 0;
  int frames_out_of_order = 0;
  int frames_without_body = 0;
  bool last_line_was_body = false;
  while (reader.Next(&line, &line_number)) {
    ++data_lines;
    KINMOCAP_RETURN_IF_ERROR(ParseRow(line, layout, name, line_number, &row));
    KINMOCAP_RETURN_IF_ERROR(CheckIds(row, layout, name, line_number));
    const bool no_body = row.body_id == -1;
    const std::chrono::microseconds timestamp(row.timestamp_us);
    const bool same_frame = !stream.frames.empty() && stream.frames.back().device_timestamp == timestamp;
    if (!same_frame) {
      if (!stream.frames.empty() && timestamp < stream.frames.back().device_timestamp) ++frames_out_of_order;
      BodyFrame& frame = stream.frames.emplace_back();
      frame.device_timestamp = timestamp;
    } else if (no_body != !last_line_was_body) {
      return InvalidArgumentError(Where(name, line_number) + ": timestamp " +
                                  std::to_string(row.timestamp_us) +
                                  " has both a 'no body' line (body_idx -1) and body lines");
    }
    last_line_was_body = !no_body;
    if (no_body) continue;
    Body& body = stream.frames.back().bodies.emplace_back();
    body.id = static_cast<std::uint32_t>(row.body_id);
    for (int j = 0; j < kNumJoints; ++j) {
      const std::optional<Confidence> confidence = ConfidenceFromInt(row.confidence[j]);
      if (!confidence) {
        return CellError(name,
                         line_number,
                         layout,
                         ConfidenceColumn(layout, j),
                         "confidence not in 0..3",
                         std::to_string(row.confidence[j]));
      }
      Joint& joint = body.joints[j];
      joint.confidence = *confidence;
      joint.position_mm = Eigen::Vector3f(row.values[j][1], row.values[j][2], row.values[j][3]);
    }
  }
  if (data_lines == 0) return InvalidArgumentError(std::string(name) + ": no data lines after the header");
  for (const BodyFrame& frame : stream.frames) frames_without_body += frame.bodies.empty() ? 1 : 0;

  std::vector<std::string>& notes = stream.info.notes;
  notes.push_back("imported from k4abt CSV '" + std::string(name) +
                  "': no device metadata (serial, role, delays, calibration) in the file; supply them with a "
                  "device sidecar or the matching .mkv");
  if (frames_without_body > 0) {
    notes.push_back(std::to_string(frames_without_body) + " frames without a body (body_idx -1 lines)");
  }
  if (frames_out_of_order > 0) {
    notes.push_back(std::to_string(frames_out_of_order) +
                    " frames out of timestamp order (kept in file order)");
  }

  if (!orientations_text) {
    notes.push_back("no orientations file: joint orientations are identity");
  } else {
    const std::string orientations_name = orientations_name_for_errors.empty()
                                              ? DefaultOrientationsName(name)
                                              : std::string(orientations_name_for_errors);
    KINMOCAP_ASSIGN_OR_RETURN(std::vector<OrientationRow> orientations,
                              ParseOrientations(*orientations_text, orientations_name));
    // Orientation lines normally follow the position body lines one to one; fall back to a lookup.
    std::size_t next = 0;
    std::unordered_map<std::uint64_t, std::vector<std::size_t>> lookup;
    bool lookup_built = false;
    auto key = [](std::int64_t timestamp_us, std::int64_t body_id) {
      return (static_cast<std::uint64_t>(timestamp_us) * 0x9E3779B97F4A7C15ull) ^
             static_cast<std::uint64_t>(body_id);
    };
    int bodies_without_orientation = 0;
    int matched = 0;
    for (BodyFrame& frame : stream.frames) {
      for (Body& body : frame.bodies) {
        const std::int64_t ts = frame.device_timestamp.count();
        const std::int64_t id = body.id;
        std::optional<std::size_t> found;
        if (next < orientations.size() && !orientations[next].used && orientations[next].timestamp_us == ts &&
            orientations[next].body_id == id) {
          found = next++;
        } else {
          if (!lookup_built) {
            for (std::size_t i = 0; i < orientations.size(); ++i) {
              lookup[key(orientations[i].timestamp_us, orientations[i].body_id)].push_back(i);
            }
            lookup_built = true;
          }
          const auto it = lookup.find(key(ts, id));
          if (it != lookup.end()) {
            for (const std::size_t i : it->second) {
              if (!orientations[i].used && orientations[i].timestamp_us == ts &&
                  orientations[i].body_id == id) {
                found = i;
                next = i + 1;
                break;
              }
            }
          }
        }
        if (!found) {
          ++bodies_without_orientation;
          continue;
        }
        OrientationRow& match = orientations[*found];
        match.used = true;
        ++matched;
        for (int j = 0; j < kNumJoints; ++j) body.joints[j].orientation = match.orientation[j];
      }
    }
    if (bodies_without_orientation > 0) {
      notes.push_back(std::to_string(bodies_without_orientation) + " bodies without a line in '" +
                      orientations_name + "': identity orientations");
    }
    const std::size_t unused = orientations.size() - static_cast<std::size_t>(matched);
    if (unused > 0) {
      notes.push_back(std::to_string(unused) + " lines of '" + orientations_name +
                      "' match no body of the positions file and were ignored");
    }
  }
  stream.info.fps = internal::EstimateFps(stream.frames);
  internal::CheckEstimatedFps(&stream.info);
  return stream;
}

namespace internal {

double EstimateFps(const std::vector<BodyFrame>& frames) {
  std::vector<std::int64_t> steps;
  steps.reserve(frames.size());
  for (std::size_t i = 1; i < frames.size(); ++i) {
    const std::int64_t step = (frames[i].device_timestamp - frames[i - 1].device_timestamp).count();
    if (step > 0) steps.push_back(step);
  }
  if (steps.empty()) return 30.0;
  // The lower quartile: robust to dropped frames (spacings of 2, 3... periods) and a few outliers.
  const std::size_t k = steps.size() / 4;
  std::nth_element(steps.begin(), steps.begin() + k, steps.end());
  const double fps = 1e6 / static_cast<double>(steps[k]);
  for (const double nominal : {5.0, 15.0, 30.0}) {
    if (std::abs(fps - nominal) <= 0.05 * nominal) return nominal;
  }
  return fps;
}

void CheckEstimatedFps(DeviceInfo* info) {
  if (CheckFps(info->fps, "fps").ok()) return;
  char text[32];
  std::snprintf(text, sizeof(text), "%.6g", info->fps);
  info->notes.push_back("warning: the frame spacing gives " + std::string(text) + " fps, outside [" +
                        std::to_string(static_cast<int>(kMinFps)) + ", " +
                        std::to_string(static_cast<int>(kMaxFps)) + "]: assumed 30 fps");
  info->fps = 30.0;
}

}  // namespace internal

std::optional<std::filesystem::path> K4abtOrientationsSiblingPath(
    const std::filesystem::path& positions_path) {
  const std::string file = positions_path.filename().string();
  const std::size_t at = file.rfind("positions");
  if (at == std::string::npos) return std::nullopt;
  std::string sibling = file;
  sibling.replace(at, 9, "orientations");
  return positions_path.parent_path() / sibling;
}

StatusOr<DeviceStream> ReadK4abtCsv(const std::filesystem::path& positions_path,
                                    const std::optional<std::filesystem::path>& orientations_path) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string positions, ReadFileToString(positions_path));
  std::optional<std::filesystem::path> orientation_file = orientations_path;
  if (!orientation_file) {
    const std::optional<std::filesystem::path> sibling = K4abtOrientationsSiblingPath(positions_path);
    std::error_code error;
    if (sibling && std::filesystem::is_regular_file(*sibling, error)) orientation_file = sibling;
  }
  std::string orientations;
  if (orientation_file) {
    KINMOCAP_ASSIGN_OR_RETURN(orientations, ReadFileToString(*orientation_file));
  }
  return ParseK4abtCsv(positions,
                       orientation_file ? std::optional<std::string_view>(orientations) : std::nullopt,
                       positions_path.string(),
                       orientation_file ? orientation_file->string() : std::string());
}

K4abtCsvText FormatK4abtCsv(const DeviceStream& stream) {
  K4abtCsvText out;
  out.positions = Header(FileKind::kPositions);
  out.orientations = Header(FileKind::kOrientations);
  for (const BodyFrame& frame : stream.frames) {
    const std::int64_t ts = frame.device_timestamp.count();
    if (frame.bodies.empty()) {
      AppendInt(&out.positions, ts);
      for (int i = 0; i < 1 + 4 * kNumJoints; ++i) out.positions += ";-1";
      out.positions += '\n';
      continue;
    }
    for (const Body& body : frame.bodies) {
      AppendInt(&out.positions, ts);
      out.positions += ';';
      AppendInt(&out.positions, body.id);
      AppendInt(&out.orientations, ts);
      out.orientations += ';';
      AppendInt(&out.orientations, body.id);
      for (const Joint& joint : body.joints) {
        out.positions += ';';
        AppendInt(&out.positions, static_cast<int>(joint.confidence));
        for (int k = 0; k < 3; ++k) {
          out.positions += ';';
          AppendFixed(&out.positions, joint.position_mm[k]);
        }
        const Eigen::Quaternionf& q = joint.orientation;
        for (const float v : {q.w(), q.x(), q.y(), q.z()}) {
          out.orientations += ';';
          AppendFixed(&out.orientations, v);
        }
      }
      out.positions += '\n';
      out.orientations += '\n';
    }
  }
  return out;
}

}  // namespace kinmocap
