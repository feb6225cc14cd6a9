// File: c3d.h
// -----------------------------------------------------------------------------
// Reads and writes C3D files, the biomechanics marker format of Vicon, Qualisys and
// Visual3D, as described in "The C3D File Format User Guide" (Motion Lab Systems, 2008,
// c3d.org): a file of 512-byte blocks.
// - Block 1, the header (256 16-bit words): word 1 = parameter-section block (byte 1)
//   and the key 0x50 (byte 2); 2 = number of 3-D points; 3 = analog measurements per
//   3-D frame (channels x samples); 4 / 5 = first / last frame (1-based); 6 = maximum
//   interpolation gap; 7-8 = scale factor (float, negative = floating-point data);
//   9 = first data block; 10 = analog samples per 3-D frame; 11-12 = frame rate (float).
// - The parameter section: a 4-byte header (byte 3 = number of blocks, byte 4 = processor
//   type 84 Intel, 85 DEC, 86 MIPS), then groups (negative id) and parameters (positive id =
//   their group), each [name length (negative = locked), id, name, int16 offset to the next
//   item (0 = last)] and, for a parameter, [type (-1 char, 1 byte, 2 int16, 4 float), number of
//   dimensions, dimensions, data], then [description length, description].
// - The data: per frame, per point x, y, z and a fourth word (int16, or float for float
//   data; int16 values are multiplied by |scale|), then the frame's analog samples. The
//   fourth word < 0 marks an invalid point; otherwise its low byte x |scale| is the
//   residual and its high byte the camera mask.
//
// Reading: all three processor types (Intel little-endian IEEE floats, DEC little-endian
// VAX F floats, MIPS big-endian IEEE floats) and integer or float data; parameters are kept
// in Intel byte order. Values are as stored: points in the file's units (POINT:UNITS), analog
// samples raw (no ANALOG:OFFSET / SCALE / GEN_SCALE applied). More than 65535 frames are read
// from TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD or POINT:FRAMES when the header's last frame is
// 65535. Every offset and count is checked against the file: errors are kInvalidArgument and name
// the file and the position, e.g. "x.c3d: parameter block 1, byte 249 (file offset 760): 'LABELS':
// 8x200 values of 1 bytes need 1600 bytes, the item has 37" (block and byte 1-based within the
// parameter section), "Vicon.c3d: truncated at byte 2250815: frame 580 of 580 needs bytes
// 2246960-2250816". Limits: at most kC3dMaxValues point values and as many analog values.
//
// Writing (C3dToBytes / WriteC3dFile): Intel floats, points only (no analog), groups POINT, ANALOG,
// TRIAL and MANUFACTURER (docs/formats.md, "C3D"); residuals in mm are stored to
// C3dWriteInput::residual_resolution_mm.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(C3dFile c3d, ReadC3dFile(data_dir / "ezc3d-c3d-samples" / "Vicon.c3d"));
//   std::cout << c3d.point_labels[0] << " x = " << c3d.Point(0, 0).position[0] << " " << c3d.point_units;
//   if (const C3dParameter* company = c3d.FindParameter("MANUFACTURER", "COMPANY")) {
//     std::cout << company->Strings().front();
//   }
#pragma once

#include "kinmocap/util/status.h"

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// Limit on frames x points x 4 (and on frames x analog values per frame) that a file may claim.
inline constexpr std::int64_t kC3dMaxValues = 100'000'000;

enum class C3dProcessor { kIntel = 84, kDec = 85, kMips = 86 };

// One group of the parameter section.
struct C3dGroup {
  int id = 0;  // 1..127 (stored negated in the file)
  std::string name;
  std::string description;
  bool locked = false;
};

// One parameter. `data` holds the values in Intel byte order (little-endian, IEEE floats) whatever
// the file's processor; element i of a multi-dimensional parameter is at index i with the first
// dimension varying fastest (for char data the first dimension is the string length).
struct C3dParameter {
  enum Type : int { kChar = -1, kByte = 1, kInt16 = 2, kFloat = 4 };

  std::string group;  // the group's name, "" when the file has no group with group_id
  int group_id = 0;
  std::string name;
  std::string description;
  bool locked = false;
  int type = kChar;
  std::vector<int> dimensions;  // empty = a scalar
  std::vector<std::uint8_t> data;

  // Number of elements (product of the dimensions, 1 for a scalar).
  std::size_t ElementCount() const;
  // The values as numbers: int16 signed, bytes unsigned, floats as read; chars give their codes.
  std::vector<double> Numbers() const;
  // Char data as strings of the first dimension's length, trailing spaces and NULs removed:
  // one string for 0 or 1 dimensions, dimensions[1] x ... strings otherwise. Empty for other types.
  std::vector<std::string> Strings() const;
};

struct C3dPoint {
  std::array<float, 3> position{};  // x, y, z in the file's units (POINT:UNITS)
  float residual = -1;              // file units; < 0 = invalid point (fourth word negative)
  std::uint8_t camera_mask = 0;     // cameras that saw the point (bit i = camera i + 1)
  bool valid() const { return residual >= 0; }
};

struct C3dFile {
  C3dProcessor processor = C3dProcessor::kIntel;

  // The header as stored.
  int header_point_count = 0;
  int header_analog_per_frame = 0;  // analog values per 3-D frame (channels x samples)
  int first_frame = 1;              // 1-based, as in the file
  int last_frame = 0;               // the header's (65535 when the real count is in the parameters)
  int max_interpolation_gap = 0;
  float header_scale = 0;  // negative = float data
  int data_start_block = 0;
  int analog_samples_per_frame = 0;
  float header_rate_hz = 0;

  // Derived from the header and the parameters.
  int frame_count = 0;
  int point_count = 0;                    // POINT:USED (= header word 2)
  double point_rate_hz = 0;               // POINT:RATE, else the header's
  double point_scale = 0;                 // POINT:SCALE, else the header's
  std::string point_units;                // POINT:UNITS ("" when absent)
  std::vector<std::string> point_labels;  // POINT:LABELS, LABELS2, ...; "" for points without one
  int analog_channels = 0;                // ANALOG:USED, else header word 3 / samples per frame
  double analog_rate_hz = 0;              // ANALOG:RATE, else point rate x samples per frame
  bool float_data = false;                // header_scale < 0

  std::vector<C3dPoint> points;  // frame_count x point_count, row-major
  std::vector<float> analog;     // frame_count x header_analog_per_frame, raw as stored

  std::vector<C3dGroup> groups;
  std::vector<C3dParameter> parameters;

  const C3dPoint& Point(int frame_index, int point_index) const {
    return points[static_cast<std::size_t>(frame_index) * static_cast<std::size_t>(point_count) +
                  static_cast<std::size_t>(point_index)];
  }
  // Group and parameter names compare case-insensitively; nullptr when absent.
  const C3dParameter* FindParameter(std::string_view group, std::string_view name) const;
  const C3dGroup* FindGroup(std::string_view name) const;
};

// Parses a whole C3D file. `name_for_errors` (usually the file name) starts every error message
// ("C3D" when empty).
StatusOr<C3dFile> ParseC3d(std::string_view bytes, std::string_view name_for_errors);

// ReadFileToString + ParseC3d with the path as the error name.
StatusOr<C3dFile> ReadC3dFile(const std::filesystem::path& path);

// What the writer stores: marker trajectories only.
struct C3dWriteInput {
  std::vector<std::string> point_labels;  // one per point, 1..255 printable ASCII characters each
  double point_rate_hz = 0;               // > 0
  int first_frame = 1;                    // 1-based
  std::string point_units = "mm";
  // Residuals are stored as multiples of this (the header scale is its negative), at most 255 of
  // them: larger residuals are stored as 255 x residual_resolution_mm.
  double residual_resolution_mm = 0.1;
  std::string software = "kinmocap";  // MANUFACTURER:SOFTWARE
  // frames x points, row-major (size must be a multiple of the label count). Invalid points
  // (residual < 0) are written as 0, 0, 0 with fourth word -1.
  std::vector<C3dPoint> points;

  int frame_count() const {
    return point_labels.empty() ? 0 : static_cast<int>(points.size() / point_labels.size());
  }
  // kInvalidArgument naming the field, e.g. "C3D write: point_labels[3]: empty label".
  Status Check() const;
};

// The file's bytes (Check() first; its error on bad input).
StatusOr<std::string> C3dToBytes(const C3dWriteInput& input);

// C3dToBytes + WriteFileAtomically (io/file_util.h).
Status WriteC3dFile(const std::filesystem::path& path, const C3dWriteInput& input);

}  // namespace kinmocap
