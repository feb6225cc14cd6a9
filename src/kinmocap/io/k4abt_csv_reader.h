// File: k4abt_csv_reader.h
// -----------------------------------------------------------------------------
// Reads (and writes) the semicolon CSV pair that common k4abt extractors write,
// e.g. HPI's azure-kinect-mkv-extractor (docs/azure-kinect.md §6.2), into the same
// DeviceStream every other source produces. Real example:
// tests/data/pymocapviewer-azure-vicon/azure_positions.csv (+ azure_orientations.csv).
//
// Format (one file pair per device; ';' separated; one header line; CRLF or LF):
//   positions:    timestamp;body_idx;PELVIS (c);PELVIS (x);PELVIS (y);PELVIS (z);SPINE_NAVEL (c);...
//   orientations: timestamp;body_idx;PELVIS (w);PELVIS (x);PELVIS (y);PELVIS (z);SPINE_NAVEL (w);...
// - timestamp: body-frame device timestamp, integer µs (k4abt_frame_get_device_timestamp_usec).
// - body_idx: the k4abt body id (an id, not an index); -1 on a "no body" line.
// - (c): joint confidence 0..3 (NONE, LOW, MEDIUM, HIGH); (x) (y) (z): mm in the device's depth
//   camera frame; (w) (x) (y) (z): the joint quaternion, w first.
// - Several lines with the same timestamp are several bodies of one frame (consecutive lines).
// - A frame in which the tracker found no body is one positions line with body_idx = -1 (and -1 in
//   every joint cell); the orientations file has no line for it. It becomes a BodyFrame with no
//   bodies (the frame is kept: it tells the synchronizer the device was streaming).
// - Columns are found by name, so their order does not matter and extra columns are ignored; the
//   joint names are the SDK's (JointFromName, "SPINE_NAVAL" accepted). Every data line must have
//   as many cells as the header. A UTF-8 BOM, spaces around cells and blank lines are accepted.
// - Orientation lines are matched to position lines by (timestamp, body id). Bodies without an
//   orientation line get identity orientations; both cases are counted in DeviceInfo::notes.
//   Without an orientations file every orientation is the identity (and a note says so).
//
// The stream carries no device metadata (serial, role, delays, calibration): the notes say so;
// apply a sidecar (io/device_sidecar.h) or take it from the matching .mkv (io/mkv_reader.h).
// DeviceInfo::fps is estimated from the frame spacing (internal::EstimateFps: snapped to 5/15/30
// fps when within 5 %). BodyFrame::device_index is 0; the caller sets it when it builds a session.
//
// Errors (kInvalidArgument, never a crash or exception) name the file, the 1-based line and the
// column, e.g. "azure_positions.csv:17: column 'KNEE_LEFT (x)': not a number: 'abc'",
// "azure_positions.csv:1: missing column 'KNEE_LEFT (z)'",
// "azure_positions.csv:5: expected 130 columns, got 129", "azure_positions.csv: empty file".
// The parser is a single pass with std::from_chars and no per-cell allocation
// (benchmarks/csv_import_benchmark.cc).
//
// Example:
//   StatusOr<DeviceStream> stream = ReadK4abtCsv("take1/azure_positions.csv");  // finds
//   if (!stream.ok()) return stream.status();                                   // azure_orientations.csv
//   KINMOCAP_RETURN_IF_ERROR(ApplySidecar("take1/azure_positions.device.json", &stream->info));
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// Parses a positions file and, optionally, its orientations file (texts, not paths).
// name_for_errors names the positions file in messages (e.g. "azure_positions.csv");
// orientations_name_for_errors the orientations file (empty: name_for_errors with its last
// "positions" replaced by "orientations", or "<name_for_errors> (orientations)").
// DeviceInfo::source is set to name_for_errors.
StatusOr<DeviceStream> ParseK4abtCsv(std::string_view positions_text,
                                     std::optional<std::string_view> orientations_text,
                                     std::string_view name_for_errors,
                                     std::string_view orientations_name_for_errors = {});

// The orientations file that belongs to a positions file: the file name with its last
// "positions" replaced by "orientations" (azure_positions.csv -> azure_orientations.csv,
// positions_3d.csv -> orientations_3d.csv); nullopt when the name has no "positions".
// Does not look at the disk.
std::optional<std::filesystem::path> K4abtOrientationsSiblingPath(
    const std::filesystem::path& positions_path);

// Reads a positions file; orientations from `orientations_path` when given (an error if it
// cannot be read), else from the sibling file when it exists, else none. Errors name the path.
StatusOr<DeviceStream> ReadK4abtCsv(
    const std::filesystem::path& positions_path,
    const std::optional<std::filesystem::path>& orientations_path = std::nullopt);

// The two files for a stream, in the format above (6 decimals, as the extractor writes them;
// frames without bodies become a "-1" positions line). ParseK4abtCsv reads them back.
struct K4abtCsvText {
  std::string positions;
  std::string orientations;
};
K4abtCsvText FormatK4abtCsv(const DeviceStream& stream);

namespace internal {
// Frame rate from the lower quartile of the positive spacings of consecutive frame timestamps
// (robust to dropped frames), snapped to 5, 15
// or 30 fps when within 5 %; 30 when there are fewer than two distinct timestamps. Shared by
// the importers.
double EstimateFps(const std::vector<BodyFrame>& frames);
// An estimate outside the physical limits (camera/physical_limits.h: [1, 240] fps) becomes 30 fps
// with a "warning: ..." note (timestamps 1 µs apart are not a 1 MHz camera).
void CheckEstimatedFps(DeviceInfo* info);
}  // namespace internal

}  // namespace kinmocap
