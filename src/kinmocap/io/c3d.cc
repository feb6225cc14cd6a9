// File: c3d.cc
// -----------------------------------------------------------------------------
// C3D reader and writer (c3d.h; the format as in "The C3D File Format User Guide",
// Motion Lab Systems). Bytes are assembled explicitly, so the code is independent
// of the host's byte order.
#include "kinmocap/io/c3d.h"

#include "kinmocap/io/file_util.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>

namespace kinmocap {
namespace {

constexpr std::size_t kBlockBytes = 512;
constexpr std::uint8_t kParameterKey = 0x50;
constexpr int kMaxDimensions = 7;
constexpr int kLabelRangeKeyWord = 150;  // 1-based header word: 12345 = 4-character event labels
constexpr std::uint16_t kLabelKey = 12345;
constexpr int kMaxFramesInHeader = 65535;
constexpr int kLabelsPerParameter = 255;  // a dimension is one byte

bool EqualsNoCase(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::toupper(static_cast<unsigned char>(x)) == std::toupper(static_cast<unsigned char>(y));
         });
}

std::uint32_t LittleEndian32(const std::uint8_t* b) {
  return std::uint32_t{b[0]} | std::uint32_t{b[1]} << 8 | std::uint32_t{b[2]} << 16 |
         std::uint32_t{b[3]} << 24;
}

// Reads 16-bit words and floats in the byte order of one processor type.
class ByteOrder {
 public:
  explicit ByteOrder(C3dProcessor processor) : processor_(processor) {}

  std::uint16_t U16(const std::uint8_t* b) const {
    if (processor_ == C3dProcessor::kMips) return static_cast<std::uint16_t>(b[0] << 8 | b[1]);
    return static_cast<std::uint16_t>(b[1] << 8 | b[0]);
  }
  std::int16_t I16(const std::uint8_t* b) const { return static_cast<std::int16_t>(U16(b)); }

  float Float(const std::uint8_t* b) const {
    switch (processor_) {
      case C3dProcessor::kIntel:
        return std::bit_cast<float>(LittleEndian32(b));
      case C3dProcessor::kMips:
        return std::bit_cast<float>(std::uint32_t{b[3]} | std::uint32_t{b[2]} << 8 |
                                    std::uint32_t{b[1]} << 16 | std::uint32_t{b[0]} << 24);
      case C3dProcessor::kDec: {
        // VAX F: two little-endian 16-bit words, the one with sign and exponent first; value =
        // 0.1fraction x 2^(exponent - 128), exponent 0 = zero.
        const std::uint32_t bits = std::uint32_t{b[1]} << 24 | std::uint32_t{b[0]} << 16 |
                                   std::uint32_t{b[3]} << 8 | std::uint32_t{b[2]};
        const int exponent = static_cast<int>(bits >> 23 & 0xff);
        if (exponent == 0) return 0.0f;
        const double fraction = static_cast<double>((bits & 0x7fffff) | 0x800000);
        const double value = std::ldexp(fraction, exponent - 128 - 24);
        return static_cast<float>((bits >> 31) != 0 ? -value : value);
      }
    }
    return 0.0f;
  }

 private:
  C3dProcessor processor_;
};

void AppendU16(std::string* out, std::uint16_t value) {
  out->push_back(static_cast<char>(value & 0xff));
  out->push_back(static_cast<char>(value >> 8));
}

void AppendFloat(std::string* out, float value) {
  const std::uint32_t bits = std::bit_cast<std::uint32_t>(value);
  for (int shift = 0; shift < 32; shift += 8) out->push_back(static_cast<char>(bits >> shift & 0xff));
}

std::string TrimRight(std::string_view text) {
  std::size_t end = text.size();
  while (end > 0 && (text[end - 1] == ' ' || text[end - 1] == '\0')) --end;
  return std::string(text.substr(0, end));
}

// The parser: one pass over the header and the parameter section, then the data.
class Parser {
 public:
  Parser(std::string_view bytes, std::string_view name)
      : data_(reinterpret_cast<const std::uint8_t*>(bytes.data())), size_(bytes.size()), name_(name) {}

  StatusOr<C3dFile> Parse();

 private:
  Status Error(const std::string& what) const {
    return InvalidArgumentError((name_.empty() ? std::string("C3D") : std::string(name_)) + ": " + what);
  }
  Status Truncated(const std::string& what) const {
    return Error("truncated at byte " + std::to_string(size_) + ": " + what);
  }
  // "parameter block 2, byte 131 (file offset 1154)": the block of the parameter section (1-based)
  // and the byte in it (1-based), as the C3D guide numbers them.
  std::string ParameterPosition(std::size_t offset) const {
    const std::size_t in_section = offset - section_begin_;
    return "parameter block " + std::to_string(in_section / kBlockBytes + 1) + ", byte " +
           std::to_string(in_section % kBlockBytes + 1) + " (file offset " + std::to_string(offset) + ")";
  }
  Status ParameterError(std::size_t offset, const std::string& what) const {
    return Error(ParameterPosition(offset) + ": " + what);
  }

  Status ReadParameterSection(C3dFile* file);
  Status ReadItem(std::size_t begin, std::size_t end, int id, bool locked, std::string name, C3dFile* file);
  Status ReadHeader(C3dFile* file);
  Status Derive(C3dFile* file);
  Status ReadData(C3dFile* file);

  std::uint16_t HeaderWord(int word) const { return order_.U16(data_ + 2 * (word - 1)); }

  const std::uint8_t* data_;
  std::size_t size_;
  std::string_view name_;
  ByteOrder order_{C3dProcessor::kIntel};
  std::size_t section_begin_ = 0;
  std::size_t section_end_ = 0;
};

Status Parser::ReadHeader(C3dFile* file) {
  if (size_ < kBlockBytes) return Truncated("the header block needs 512 bytes");
  if (data_[1] != kParameterKey) {
    return Error("header byte 2: key is " + std::to_string(data_[1]) +
                 ", expected 80 (0x50): not a C3D file");
  }
  const int parameter_block = data_[0];
  if (parameter_block < 2) {
    return Error("header byte 1: the parameter section is at block " + std::to_string(parameter_block) +
                 ", expected 2 or later");
  }
  section_begin_ = static_cast<std::size_t>(parameter_block - 1) * kBlockBytes;
  if (section_begin_ + 4 > size_) {
    return Truncated("the parameter section starts at block " + std::to_string(parameter_block) + " (byte " +
                     std::to_string(section_begin_) + ")");
  }
  const int processor = data_[section_begin_ + 3];
  if (processor != static_cast<int>(C3dProcessor::kIntel) &&
      processor != static_cast<int>(C3dProcessor::kDec) &&
      processor != static_cast<int>(C3dProcessor::kMips)) {
    return ParameterError(
        section_begin_ + 3,
        "processor type " + std::to_string(processor) + ", expected 84 (Intel), 85 (DEC) or 86 (MIPS)");
  }
  file->processor = static_cast<C3dProcessor>(processor);
  order_ = ByteOrder(file->processor);
  const int blocks = data_[section_begin_ + 2];
  if (blocks == 0) return ParameterError(section_begin_ + 2, "the parameter section has 0 blocks");
  section_end_ = section_begin_ + static_cast<std::size_t>(blocks) * kBlockBytes;
  if (section_end_ > size_) {
    return Truncated("the parameter section (" + std::to_string(blocks) + " blocks from block " +
                     std::to_string(parameter_block) + ") ends at byte " + std::to_string(section_end_));
  }

  file->header_point_count = HeaderWord(2);
  file->header_analog_per_frame = HeaderWord(3);
  file->first_frame = HeaderWord(4);
  file->last_frame = HeaderWord(5);
  file->max_interpolation_gap = HeaderWord(6);
  file->header_scale = order_.Float(data_ + 12);
  file->data_start_block = HeaderWord(9);
  file->analog_samples_per_frame = HeaderWord(10);
  file->header_rate_hz = order_.Float(data_ + 20);
  if (!std::isfinite(file->header_scale)) return Error("header word 7: the scale factor is not finite");
  if (!std::isfinite(file->header_rate_hz) || file->header_rate_hz < 0) {
    return Error("header word 11: the frame rate is not a finite number >= 0");
  }
  return Status::Ok();
}

Status Parser::ReadParameterSection(C3dFile* file) {
  std::size_t pos = section_begin_ + 4;
  while (pos < section_end_) {
    if (pos + 2 > section_end_)
      return ParameterError(pos, "item header past the end of the parameter section");
    const int name_length_signed = static_cast<std::int8_t>(data_[pos]);
    const int id = static_cast<std::int8_t>(data_[pos + 1]);
    if (name_length_signed == 0 || id == 0) break;  // end of the parameters
    const std::size_t name_length = static_cast<std::size_t>(std::abs(name_length_signed));
    const std::size_t offset_pos = pos + 2 + name_length;
    if (offset_pos + 2 > section_end_) {
      return ParameterError(pos,
                            "item of name length " + std::to_string(name_length) +
                                " runs past the end of the parameter section");
    }
    std::string name(reinterpret_cast<const char*>(data_ + pos + 2), name_length);
    const int offset = order_.I16(data_ + offset_pos);
    const bool last = offset == 0;
    const std::size_t next = offset_pos + static_cast<std::size_t>(std::max(offset, 0));
    if (!last && (offset < 3 || next > section_end_)) {
      return ParameterError(offset_pos,
                            "'" + name + "': the pointer to the next item (" + std::to_string(offset) +
                                " bytes, to file offset " +
                                std::to_string(static_cast<long long>(offset_pos) + offset) +
                                ") is not inside the parameter section (file offsets " +
                                std::to_string(offset_pos + 3) + "-" + std::to_string(section_end_) + ")");
    }
    const std::size_t item_end = last ? section_end_ : next;
    KINMOCAP_RETURN_IF_ERROR(
        ReadItem(offset_pos + 2, item_end, id, name_length_signed < 0, std::move(name), file));
    if (last) break;
    pos = next;
  }
  for (C3dParameter& parameter : file->parameters) {
    for (const C3dGroup& group : file->groups) {
      if (group.id == parameter.group_id) parameter.group = group.name;
    }
  }
  return Status::Ok();
}

Status Parser::ReadItem(
    std::size_t begin, std::size_t end, int id, bool locked, std::string name, C3dFile* file) {
  std::size_t pos = begin;
  const auto read_description = [&](std::string* description) -> Status {
    if (pos >= end) return Status::Ok();  // no room for a description: none
    const std::size_t length = data_[pos];
    if (pos + 1 + length > end) {
      return ParameterError(pos,
                            "'" + name + "': description of " + std::to_string(length) +
                                " bytes runs past the item's end (file offset " + std::to_string(end) + ")");
    }
    *description = TrimRight(std::string_view(reinterpret_cast<const char*>(data_ + pos + 1), length));
    return Status::Ok();
  };
  if (id < 0) {
    C3dGroup group;
    group.id = -id;
    group.name = std::move(name);
    group.locked = locked;
    KINMOCAP_RETURN_IF_ERROR(read_description(&group.description));
    file->groups.push_back(std::move(group));
    return Status::Ok();
  }
  C3dParameter parameter;
  parameter.group_id = id;
  parameter.name = std::move(name);
  parameter.locked = locked;
  if (pos + 2 > end)
    return ParameterError(pos, "'" + parameter.name + "': no room for its type and dimensions");
  parameter.type = static_cast<std::int8_t>(data_[pos]);
  if (parameter.type != C3dParameter::kChar && parameter.type != C3dParameter::kByte &&
      parameter.type != C3dParameter::kInt16 && parameter.type != C3dParameter::kFloat) {
    return ParameterError(
        pos,
        "'" + parameter.name + "': data type " + std::to_string(parameter.type) + ", expected -1, 1, 2 or 4");
  }
  const int dimension_count = data_[pos + 1];
  if (dimension_count > kMaxDimensions) {
    return ParameterError(
        pos + 1, "'" + parameter.name + "': " + std::to_string(dimension_count) + " dimensions, at most 7");
  }
  pos += 2;
  if (pos + static_cast<std::size_t>(dimension_count) > end) {
    return ParameterError(pos, "'" + parameter.name + "': its dimensions run past the item's end");
  }
  std::size_t elements = 1;
  for (int d = 0; d < dimension_count; ++d) {
    parameter.dimensions.push_back(data_[pos + static_cast<std::size_t>(d)]);
    elements *= static_cast<std::size_t>(parameter.dimensions.back());  // <= 255^7 < 2^56
  }
  pos += static_cast<std::size_t>(dimension_count);
  const std::size_t element_bytes = static_cast<std::size_t>(std::abs(parameter.type));
  const std::size_t available = end - pos;
  if (elements > available / element_bytes) {
    std::string dims;
    for (int d : parameter.dimensions) dims += (dims.empty() ? "" : "x") + std::to_string(d);
    return ParameterError(pos,
                          "'" + parameter.name + "': " + (dims.empty() ? "1" : dims) + " values of " +
                              std::to_string(element_bytes) + " bytes need " +
                              std::to_string(elements * element_bytes) + " bytes, the item has " +
                              std::to_string(available));
  }
  const std::size_t data_bytes = elements * element_bytes;
  parameter.data.resize(data_bytes);
  for (std::size_t i = 0; i < elements; ++i) {
    const std::uint8_t* in = data_ + pos + i * element_bytes;
    std::uint8_t* out = parameter.data.data() + i * element_bytes;
    if (parameter.type == C3dParameter::kInt16) {
      const std::uint16_t value = order_.U16(in);
      out[0] = static_cast<std::uint8_t>(value & 0xff);
      out[1] = static_cast<std::uint8_t>(value >> 8);
    } else if (parameter.type == C3dParameter::kFloat) {
      const std::uint32_t bits = std::bit_cast<std::uint32_t>(order_.Float(in));
      for (int k = 0; k < 4; ++k) out[k] = static_cast<std::uint8_t>(bits >> (8 * k) & 0xff);
    } else {
      out[0] = in[0];
    }
  }
  pos += data_bytes;
  KINMOCAP_RETURN_IF_ERROR(read_description(&parameter.description));
  file->parameters.push_back(std::move(parameter));
  return Status::Ok();
}

// The first number of a parameter, if it has one.
std::optional<double> FirstNumber(const C3dFile& file, std::string_view group, std::string_view name) {
  const C3dParameter* parameter = file.FindParameter(group, name);
  if (parameter == nullptr || parameter->type == C3dParameter::kChar || parameter->ElementCount() == 0) {
    return std::nullopt;
  }
  return parameter->Numbers().front();
}

// A 16-bit count stored as int16 (values above 32767 appear negative).
std::optional<int> UnsignedCount(const C3dFile& file, std::string_view group, std::string_view name) {
  const std::optional<double> value = FirstNumber(file, group, name);
  if (!value.has_value() || !std::isfinite(*value)) return std::nullopt;
  const C3dParameter* parameter = file.FindParameter(group, name);
  if (parameter->type == C3dParameter::kInt16 && *value < 0) return static_cast<int>(*value) + 65536;
  if (*value < 0 || *value > std::numeric_limits<int>::max()) return std::nullopt;
  return static_cast<int>(*value);
}

// TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD: two 16-bit words, low word first.
std::optional<std::int64_t> TrialField(const C3dFile& file, std::string_view name) {
  const C3dParameter* parameter = file.FindParameter("TRIAL", name);
  if (parameter == nullptr || parameter->type != C3dParameter::kInt16 || parameter->ElementCount() < 2) {
    return std::nullopt;
  }
  const std::uint8_t* d = parameter->data.data();
  return std::int64_t{d[0]} | std::int64_t{d[1]} << 8 | std::int64_t{d[2]} << 16 | std::int64_t{d[3]} << 24;
}

Status Parser::Derive(C3dFile* file) {
  file->point_count = file->header_point_count;
  if (const std::optional<int> used = UnsignedCount(*file, "POINT", "USED");
      used.has_value() && *used != file->point_count) {
    return Error("POINT:USED is " + std::to_string(*used) + " but header word 2 says " +
                 std::to_string(file->point_count) + " points");
  }
  std::int64_t frames = static_cast<std::int64_t>(file->last_frame) - file->first_frame + 1;
  if (file->last_frame == kMaxFramesInHeader) {
    const std::optional<std::int64_t> start = TrialField(*file, "ACTUAL_START_FIELD");
    const std::optional<std::int64_t> end = TrialField(*file, "ACTUAL_END_FIELD");
    if (start.has_value() && end.has_value() && *end >= *start && *end <= std::numeric_limits<int>::max()) {
      frames = *end - *start + 1;
      file->first_frame = static_cast<int>(*start);
    } else if (const std::optional<double> count = FirstNumber(*file, "POINT", "FRAMES"); count.has_value()) {
      const std::optional<int> as_count = UnsignedCount(*file, "POINT", "FRAMES");
      if (as_count.has_value() && *as_count > frames) frames = *as_count;
    }
  }
  if (frames < 0) {
    return Error("header words 4-5: last frame " + std::to_string(file->last_frame) + " before first frame " +
                 std::to_string(file->first_frame));
  }
  const std::int64_t values = frames * file->point_count * 4;
  const std::int64_t analog_values = frames * file->header_analog_per_frame;
  if (values > kC3dMaxValues || analog_values > kC3dMaxValues) {
    return Error(std::to_string(frames) + " frames of " + std::to_string(file->point_count) + " points and " +
                 std::to_string(file->header_analog_per_frame) + " analog values exceed the limit of " +
                 std::to_string(kC3dMaxValues) + " values");
  }
  file->frame_count = static_cast<int>(frames);
  file->last_frame = static_cast<int>(file->first_frame + frames - 1);

  file->point_rate_hz = FirstNumber(*file, "POINT", "RATE").value_or(file->header_rate_hz);
  file->point_scale = FirstNumber(*file, "POINT", "SCALE").value_or(file->header_scale);
  file->float_data = file->header_scale < 0;
  if (!std::isfinite(file->point_rate_hz) || !std::isfinite(file->point_scale)) {
    return Error("POINT:RATE or POINT:SCALE is not finite");
  }
  if (const C3dParameter* units = file->FindParameter("POINT", "UNITS")) {
    const std::vector<std::string> strings = units->Strings();
    if (!strings.empty()) file->point_units = strings.front();
  }
  for (int n = 1; file->point_labels.size() < static_cast<std::size_t>(file->point_count); ++n) {
    const C3dParameter* labels =
        file->FindParameter("POINT", n == 1 ? "LABELS" : "LABELS" + std::to_string(n));
    if (labels == nullptr) break;
    for (std::string& label : labels->Strings()) file->point_labels.push_back(std::move(label));
  }
  file->point_labels.resize(static_cast<std::size_t>(file->point_count));

  if (file->header_analog_per_frame > 0) {
    if (file->analog_samples_per_frame <= 0 ||
        file->header_analog_per_frame % file->analog_samples_per_frame != 0) {
      return Error("header words 3 and 10: " + std::to_string(file->header_analog_per_frame) +
                   " analog values per frame are not a whole number of channels of " +
                   std::to_string(file->analog_samples_per_frame) + " samples");
    }
    file->analog_channels = file->header_analog_per_frame / file->analog_samples_per_frame;
  }
  if (const std::optional<int> used = UnsignedCount(*file, "ANALOG", "USED"); used.has_value()) {
    if (*used != file->analog_channels && file->header_analog_per_frame > 0) {
      return Error("ANALOG:USED is " + std::to_string(*used) + " but the header has " +
                   std::to_string(file->analog_channels) + " analog channels");
    }
    if (file->header_analog_per_frame > 0) file->analog_channels = *used;
  }
  file->analog_rate_hz = FirstNumber(*file, "ANALOG", "RATE")
                             .value_or(file->point_rate_hz * std::max(file->analog_samples_per_frame, 0));

  if (file->data_start_block == 0) {
    file->data_start_block = UnsignedCount(*file, "POINT", "DATA_START").value_or(0);
  }
  if (file->data_start_block < 2) {
    return Error("header word 9: the data starts at block " + std::to_string(file->data_start_block) +
                 ", expected 2 or later");
  }
  return Status::Ok();
}

Status Parser::ReadData(C3dFile* file) {
  const std::size_t word_bytes = file->float_data ? 4 : 2;
  const std::size_t point_words = static_cast<std::size_t>(file->point_count) * 4;
  const std::size_t analog_words = static_cast<std::size_t>(file->header_analog_per_frame);
  const std::size_t frame_bytes = (point_words + analog_words) * word_bytes;
  const std::size_t begin = static_cast<std::size_t>(file->data_start_block - 1) * kBlockBytes;
  const std::size_t frames = static_cast<std::size_t>(file->frame_count);
  if (frames == 0 || frame_bytes == 0) return Status::Ok();
  if (begin > size_) {
    return Truncated("the data starts at block " + std::to_string(file->data_start_block) + " (byte " +
                     std::to_string(begin) + ")");
  }
  const std::size_t complete = (size_ - begin) / frame_bytes;
  if (complete < frames) {
    const std::size_t from = begin + complete * frame_bytes;
    return Truncated("frame " + std::to_string(complete + 1) + " of " + std::to_string(frames) +
                     " needs bytes " + std::to_string(from) + "-" + std::to_string(from + frame_bytes));
  }
  const float scale = static_cast<float>(std::abs(file->point_scale));
  file->points.resize(frames * static_cast<std::size_t>(file->point_count));
  file->analog.resize(frames * analog_words);
  const auto word = [&](const std::uint8_t* at) -> float {
    return file->float_data ? order_.Float(at) : static_cast<float>(order_.I16(at));
  };
  C3dPoint* point = file->points.data();
  float* analog = file->analog.data();
  for (std::size_t f = 0; f < frames; ++f) {
    const std::uint8_t* at = data_ + begin + f * frame_bytes;
    for (int p = 0; p < file->point_count; ++p, ++point, at += 4 * word_bytes) {
      for (int axis = 0; axis < 3; ++axis) {
        const float value = word(at + static_cast<std::size_t>(axis) * word_bytes);
        point->position[static_cast<std::size_t>(axis)] = file->float_data ? value : value * scale;
      }
      const float fourth = word(at + 3 * word_bytes);
      if (!(fourth >= 0)) {  // negative or NaN: invalid
        point->residual = -1;
        continue;
      }
      const auto bits = static_cast<std::uint32_t>(std::min(fourth, 65535.0f));
      point->residual = static_cast<float>(bits & 0xff) * scale;
      point->camera_mask = static_cast<std::uint8_t>(bits >> 8 & 0x7f);
    }
    for (std::size_t a = 0; a < analog_words; ++a, ++analog, at += word_bytes) *analog = word(at);
  }
  return Status::Ok();
}

StatusOr<C3dFile> Parser::Parse() {
  C3dFile file;
  KINMOCAP_RETURN_IF_ERROR(ReadHeader(&file));
  KINMOCAP_RETURN_IF_ERROR(ReadParameterSection(&file));
  KINMOCAP_RETURN_IF_ERROR(Derive(&file));
  KINMOCAP_RETURN_IF_ERROR(ReadData(&file));
  return file;
}

// ---------------------------------------------------------------------------------------------
// Writing.

// Builds the items of a parameter section; each item's pointer is set when the next one starts.
class ParameterSectionWriter {
 public:
  void Group(int id, std::string_view name, std::string_view description) {
    StartItem(name, static_cast<std::int8_t>(-id));
    AppendDescription(description);
  }
  void Int16s(int group,
              std::string_view name,
              const std::vector<int>& dimensions,
              const std::vector<std::uint16_t>& values,
              std::string_view description) {
    StartParameter(group, name, C3dParameter::kInt16, dimensions);
    for (std::uint16_t value : values) AppendU16(&bytes_, value);
    AppendDescription(description);
  }
  void Float(int group, std::string_view name, float value, std::string_view description) {
    StartParameter(group, name, C3dParameter::kFloat, {});
    AppendFloat(&bytes_, value);
    AppendDescription(description);
  }
  // Strings padded with spaces to the longest (at least 1); one string = one dimension.
  void Strings(int group,
               std::string_view name,
               const std::vector<std::string>& strings,
               bool one,
               std::string_view description) {
    std::size_t length = 1;
    for (const std::string& s : strings) length = std::max(length, s.size());
    std::vector<int> dimensions = {static_cast<int>(length)};
    if (!one) dimensions.push_back(static_cast<int>(strings.size()));
    StartParameter(group, name, C3dParameter::kChar, dimensions);
    for (const std::string& s : strings) bytes_ += s + std::string(length - s.size(), ' ');
    AppendDescription(description);
  }
  // A list of strings as NAME, NAME2, NAME3, ... of at most 255 each.
  void StringList(int group,
                  std::string_view name,
                  const std::vector<std::string>& strings,
                  std::string_view description) {
    for (std::size_t begin = 0, n = 1; begin == 0 || begin < strings.size();
         begin += kLabelsPerParameter, ++n) {
      const std::size_t end = std::min(strings.size(), begin + kLabelsPerParameter);
      const std::string item_name = std::string(name) + (n == 1 ? "" : std::to_string(n));
      Strings(group,
              item_name,
              std::vector<std::string>(strings.begin() + static_cast<std::ptrdiff_t>(begin),
                                       strings.begin() + static_cast<std::ptrdiff_t>(end)),
              false,
              description);
    }
  }
  // The section's bytes (4-byte header, items, padding to whole blocks), or nullopt beyond 255 blocks.
  std::optional<std::string> Finish() {
    if (pointer_pos_.has_value()) bytes_[*pointer_pos_] = bytes_[*pointer_pos_ + 1] = 0;  // last item
    const std::size_t blocks = (bytes_.size() + 4 + kBlockBytes - 1) / kBlockBytes;
    if (blocks > 255) return std::nullopt;
    std::string section = {1,
                           static_cast<char>(kParameterKey),
                           static_cast<char>(blocks),
                           static_cast<char>(C3dProcessor::kIntel)};
    section += bytes_;
    section.resize(blocks * kBlockBytes, '\0');
    return section;
  }

 private:
  void StartItem(std::string_view name, std::int8_t id) {
    ClosePrevious();
    bytes_.push_back(static_cast<char>(name.size()));
    bytes_.push_back(static_cast<char>(id));
    bytes_ += name;
    pointer_pos_ = bytes_.size();
    AppendU16(&bytes_, 0);
  }
  void StartParameter(int group, std::string_view name, int type, const std::vector<int>& dimensions) {
    StartItem(name, static_cast<std::int8_t>(group));
    bytes_.push_back(static_cast<char>(type));
    bytes_.push_back(static_cast<char>(dimensions.size()));
    for (int d : dimensions) bytes_.push_back(static_cast<char>(d));
  }
  void AppendDescription(std::string_view description) {
    bytes_.push_back(static_cast<char>(description.size()));
    bytes_ += description;
  }
  void ClosePrevious() {
    if (!pointer_pos_.has_value()) return;
    const std::size_t offset = bytes_.size() - *pointer_pos_;
    bytes_[*pointer_pos_] = static_cast<char>(offset & 0xff);
    bytes_[*pointer_pos_ + 1] = static_cast<char>(offset >> 8);
  }

  std::string bytes_;
  std::optional<std::size_t> pointer_pos_;
};

bool Printable(std::string_view text) {
  return std::all_of(text.begin(), text.end(), [](char c) { return c >= 0x20 && c < 0x7f; });
}

std::optional<std::string> BuildParameters(const C3dWriteInput& input, int data_start_block) {
  const int frames = input.frame_count();
  const int last_frame = input.first_frame + frames - 1;
  const auto rate_hz = static_cast<float>(input.point_rate_hz);
  ParameterSectionWriter writer;
  writer.Group(1, "POINT", "3-D point parameters");
  writer.Int16s(1, "USED", {}, {static_cast<std::uint16_t>(input.point_labels.size())}, "Number of points");
  writer.Float(1, "SCALE", static_cast<float>(-input.residual_resolution_mm), "Negative: float data");
  writer.Float(1, "RATE", rate_hz, "Frame rate (Hz)");
  writer.Int16s(1, "DATA_START", {}, {static_cast<std::uint16_t>(data_start_block)}, "First data block");
  writer.Int16s(1, "FRAMES", {}, {static_cast<std::uint16_t>(frames)}, "Number of frames");
  writer.Strings(1, "UNITS", {input.point_units}, true, "Units of the coordinates");
  writer.StringList(1, "LABELS", input.point_labels, "Point labels");
  writer.StringList(
      1, "DESCRIPTIONS", std::vector<std::string>(input.point_labels.size()), "Point descriptions");
  writer.Group(2, "ANALOG", "Analog data parameters");
  writer.Int16s(2, "USED", {}, {0}, "Number of analog channels");
  writer.Float(2, "RATE", rate_hz, "Analog sample rate (Hz)");
  writer.Float(2, "GEN_SCALE", 1.0f, "General scale factor");
  writer.Group(3, "TRIAL", "Trial parameters");
  writer.Int16s(
      3, "ACTUAL_START_FIELD", {2}, {static_cast<std::uint16_t>(input.first_frame), 0}, "First frame");
  writer.Int16s(3, "ACTUAL_END_FIELD", {2}, {static_cast<std::uint16_t>(last_frame), 0}, "Last frame");
  writer.Float(3, "CAMERA_RATE", rate_hz, "Camera rate (Hz)");
  writer.Group(4, "MANUFACTURER", "Software that wrote the file");
  writer.Strings(4, "COMPANY", {"kinmocap"}, true, "Company");
  writer.Strings(4, "SOFTWARE", {input.software}, true, "Software");
  return writer.Finish();
}

Status WriteError(const std::string& what) { return InvalidArgumentError("C3D write: " + what); }

}  // namespace

std::size_t C3dParameter::ElementCount() const {
  std::size_t count = 1;
  for (int d : dimensions) count *= static_cast<std::size_t>(std::max(d, 0));
  return count;
}

std::vector<double> C3dParameter::Numbers() const {
  const std::size_t element_bytes = static_cast<std::size_t>(std::abs(type));
  std::vector<double> numbers;
  if (element_bytes == 0) return numbers;
  const std::size_t count = std::min(ElementCount(), data.size() / element_bytes);
  numbers.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint8_t* at = data.data() + i * element_bytes;
    switch (type) {
      case kInt16:
        numbers.push_back(static_cast<std::int16_t>(at[0] | at[1] << 8));
        break;
      case kFloat:
        numbers.push_back(std::bit_cast<float>(LittleEndian32(at)));
        break;
      default:
        numbers.push_back(at[0]);
        break;
    }
  }
  return numbers;
}

std::vector<std::string> C3dParameter::Strings() const {
  std::vector<std::string> strings;
  if (type != kChar) return strings;
  const std::size_t length = dimensions.empty() ? 1 : static_cast<std::size_t>(dimensions[0]);
  const std::size_t count = dimensions.size() <= 1 || length == 0 ? 1 : ElementCount() / length;
  const std::string_view all(reinterpret_cast<const char*>(data.data()), data.size());
  for (std::size_t i = 0; i < count && i * length <= all.size(); ++i) {
    strings.push_back(TrimRight(all.substr(i * length, length)));
  }
  return strings;
}

const C3dGroup* C3dFile::FindGroup(std::string_view name) const {
  for (const C3dGroup& group : groups) {
    if (EqualsNoCase(group.name, name)) return &group;
  }
  return nullptr;
}

const C3dParameter* C3dFile::FindParameter(std::string_view group, std::string_view name) const {
  for (const C3dParameter& parameter : parameters) {
    if (EqualsNoCase(parameter.group, group) && EqualsNoCase(parameter.name, name)) return &parameter;
  }
  return nullptr;
}

StatusOr<C3dFile> ParseC3d(std::string_view bytes, std::string_view name_for_errors) {
  return Parser(bytes, name_for_errors).Parse();
}

StatusOr<C3dFile> ReadC3dFile(const std::filesystem::path& path) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string bytes, ReadFileToString(path));
  return ParseC3d(bytes, path.string());
}

Status C3dWriteInput::Check() const {
  if (point_labels.empty()) return WriteError("point_labels: no points");
  if (point_labels.size() > static_cast<std::size_t>(std::numeric_limits<std::uint16_t>::max())) {
    return WriteError("point_labels: " + std::to_string(point_labels.size()) + " points, at most 65535");
  }
  for (std::size_t i = 0; i < point_labels.size(); ++i) {
    const std::string& label = point_labels[i];
    if (label.empty() || label.size() > 255 || !Printable(label) || label.front() == ' ' ||
        label.back() == ' ') {
      return WriteError("point_labels[" + std::to_string(i) + "]: '" + label +
                        "': labels are 1-255 printable ASCII characters without leading or trailing spaces");
    }
  }
  if (!std::isfinite(point_rate_hz) || point_rate_hz <= 0 || point_rate_hz > 1e6) {
    return WriteError("point_rate_hz: " + std::to_string(point_rate_hz) + ", expected 0 < rate <= 1e6");
  }
  if (point_units.empty() || point_units.size() > 255 || !Printable(point_units)) {
    return WriteError("point_units: '" + point_units + "': expected 1-255 printable ASCII characters");
  }
  if (software.empty() || software.size() > 255 || !Printable(software)) {
    return WriteError("software: '" + software + "': expected 1-255 printable ASCII characters");
  }
  if (!std::isfinite(residual_resolution_mm) || residual_resolution_mm <= 0 || residual_resolution_mm > 1e3) {
    return WriteError("residual_resolution_mm: " + std::to_string(residual_resolution_mm) +
                      ", expected 0 < resolution <= 1000");
  }
  if (points.size() % point_labels.size() != 0) {
    return WriteError("points: " + std::to_string(points.size()) + " values are not whole frames of " +
                      std::to_string(point_labels.size()) + " points");
  }
  if (static_cast<double>(points.size()) * 4 > static_cast<double>(kC3dMaxValues)) {
    return WriteError("points: more than " + std::to_string(kC3dMaxValues) + " values");
  }
  if (first_frame < 1 || static_cast<std::int64_t>(first_frame) + frame_count() - 1 > kMaxFramesInHeader) {
    return WriteError("first_frame " + std::to_string(first_frame) + " and " + std::to_string(frame_count()) +
                      " frames: frames must lie in 1..65535");
  }
  for (std::size_t i = 0; i < points.size(); ++i) {
    const C3dPoint& point = points[i];
    if (std::isnan(point.residual) ||
        (point.valid() && !(std::isfinite(point.position[0]) && std::isfinite(point.position[1]) &&
                            std::isfinite(point.position[2]) && std::isfinite(point.residual)))) {
      return WriteError("points[" + std::to_string(i) + "] (frame " +
                        std::to_string(i / point_labels.size()) + ", point '" +
                        point_labels[i % point_labels.size()] +
                        "'): position and residual must be finite (residual < 0 for an invalid point)");
    }
  }
  return Status::Ok();
}

StatusOr<std::string> C3dToBytes(const C3dWriteInput& input) {
  KINMOCAP_RETURN_IF_ERROR(input.Check());
  const std::optional<std::string> sizing = BuildParameters(input, 0);
  if (!sizing.has_value())
    return WriteError("the parameters do not fit in 255 blocks (too many or long labels)");
  const int data_start_block = 2 + static_cast<int>(sizing->size() / kBlockBytes);
  const std::string parameters = *BuildParameters(input, data_start_block);

  const auto scale = static_cast<float>(-input.residual_resolution_mm);
  std::string header;
  header.reserve(kBlockBytes);
  header.push_back(2);  // the parameter section's block
  header.push_back(static_cast<char>(kParameterKey));
  AppendU16(&header, static_cast<std::uint16_t>(input.point_labels.size()));
  AppendU16(&header, 0);  // analog values per frame
  AppendU16(&header, static_cast<std::uint16_t>(input.first_frame));
  AppendU16(&header, static_cast<std::uint16_t>(input.first_frame + input.frame_count() - 1));
  AppendU16(&header, 0);  // maximum interpolation gap
  AppendFloat(&header, scale);
  AppendU16(&header, static_cast<std::uint16_t>(data_start_block));
  AppendU16(&header, 1);  // analog samples per frame
  AppendFloat(&header, static_cast<float>(input.point_rate_hz));
  header.resize(2 * (kLabelRangeKeyWord - 1), '\0');
  AppendU16(&header, kLabelKey);
  header.resize(kBlockBytes, '\0');

  std::string bytes = header + parameters;
  bytes.reserve(bytes.size() + input.points.size() * 16 + kBlockBytes);
  const double resolution = input.residual_resolution_mm;
  for (const C3dPoint& point : input.points) {
    if (!point.valid()) {
      for (float value : {0.0f, 0.0f, 0.0f, -1.0f}) AppendFloat(&bytes, value);
      continue;
    }
    for (float value : point.position) AppendFloat(&bytes, value);
    const double steps = std::min(std::round(point.residual / resolution), 255.0);
    AppendFloat(&bytes, static_cast<float>(point.camera_mask & 0x7f) * 256.0f + static_cast<float>(steps));
  }
  bytes.resize((bytes.size() + kBlockBytes - 1) / kBlockBytes * kBlockBytes, '\0');
  return bytes;
}

Status WriteC3dFile(const std::filesystem::path& path, const C3dWriteInput& input) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string bytes, C3dToBytes(input));
  return WriteFileAtomically(path, bytes);
}

}  // namespace kinmocap
