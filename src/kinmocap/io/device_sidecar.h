// File: device_sidecar.h
// -----------------------------------------------------------------------------
// The device sidecar: a small JSON file with the device metadata that imported
// body-tracking files (k4abt CSV, offline_processor JSON) do not carry — serial,
// wired-sync role, delays, modes, frame rate and the factory calibration. The
// other source of the same metadata is the matching k4arecorder .mkv
// (io/mkv_reader.h); docs/formats.md says when to use which.
//
// File format (UTF-8 JSON object; every key optional; unknown keys are errors so typos
// do not pass silently):
//   {
//     "version": 1,                               // format version, 1 if given
//     "serial": "000123412312",                   // K4A_DEVICE_SERIAL_NUMBER, not empty
//     "role": "SUBORDINATE",                      // STANDALONE | MASTER | SUBORDINATE (case-insensitive)
//     "subordinate_delay_off_master_us": 160,     // integer µs, 0 <= d < frame period; 0 on a MASTER
//     "depth_delay_off_color_us": 0,              // integer µs, |d| < frame period
//     "depth_mode": "NFOV_UNBINNED",              // K4A_DEPTH_MODE_* without the prefix
//     "color_resolution": "720P",                 // 720P ... 3072P or OFF
//     "fps": 30,                                  // 1 <= fps <= 240 (camera/physical_limits.h)
//     "factory_calibration_file": "calibration.json",  // raw device blob; relative to the sidecar's folder
//     "factory_calibration": { "CalibrationInformation": { ... } },  // or the blob embedded
//     "notes": ["operator: A.", "left camera"]     // appended to DeviceInfo::notes
//   }
// At most one of factory_calibration_file / factory_calibration. When the sidecar (or the stream)
// has a serial and the calibration's Metadata.SerialId is not empty, they must agree; a stream
// without a serial takes the calibration's.
//
// Naming convention: the sidecar of an import "<dir>/<stem>.<ext>" is "<dir>/<stem>.device.json"
// (take1/azure_positions.csv -> take1/azure_positions.device.json); any other path can be given
// explicitly.
//
// Applying overwrites only the fields the sidecar has, then checks the combined DeviceInfo
// (a MASTER has no subordinate delay, delays below one frame period) and adds a note
// "device metadata from sidecar '<path>'". Errors (kInvalidArgument; kNotFound / kUnavailable for
// files) name the file and the key, e.g.
//   "cam2.device.json: role: unknown role 'SLAVE' (STANDALONE, MASTER or SUBORDINATE)".
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, ReadK4abtCsv("take1/sub1_positions.csv"));
//   KINMOCAP_ASSIGN_OR_RETURN(bool applied, ApplySidecarIfPresent("take1/sub1_positions.csv", &stream.info));
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/util/status.h"

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// The parsed sidecar: only what the file states.
struct DeviceSidecar {
  std::optional<std::string> serial;
  std::optional<DeviceRole> role;
  std::optional<std::int64_t> subordinate_delay_off_master_us;
  std::optional<std::int64_t> depth_delay_off_color_us;
  std::optional<DepthMode> depth_mode;
  std::optional<ColorResolution> color_resolution;
  std::optional<double> fps;
  // factory_calibration_file as written in the file (not yet resolved or read).
  std::optional<std::string> factory_calibration_file;
  // The embedded blob, or (after ReadDeviceSidecar) the referenced file's content.
  std::optional<FactoryCalibration> factory_calibration;
  std::vector<std::string> notes;
};

// Parses sidecar text; name_for_errors names it in messages. Does not read factory_calibration_file.
StatusOr<DeviceSidecar> ParseDeviceSidecar(std::string_view text, std::string_view name_for_errors);

// Reads and parses a sidecar file, then reads and parses its factory_calibration_file (relative
// paths are resolved against the sidecar's folder). Errors name the sidecar and, for the
// calibration, the calibration file.
StatusOr<DeviceSidecar> ReadDeviceSidecar(const std::filesystem::path& path);

// Overwrites the fields of *info that the sidecar has, checks the result (see the top of this file)
// and appends the sidecar's notes plus "device metadata from sidecar '<name_for_errors>'". On error
// *info is unchanged. Throws std::invalid_argument if info is null.
Status ApplyDeviceSidecar(const DeviceSidecar& sidecar, std::string_view name_for_errors, DeviceInfo* info);

// ReadDeviceSidecar + ApplyDeviceSidecar.
Status ApplySidecar(const std::filesystem::path& path, DeviceInfo* info);

// The conventional sidecar path of an imported file: "<dir>/<stem>.device.json".
std::filesystem::path DeviceSidecarPathFor(const std::filesystem::path& import_path);

// Applies DeviceSidecarPathFor(import_path) when that file exists: true if applied, false if there
// is none, an error if it exists but is invalid.
StatusOr<bool> ApplySidecarIfPresent(const std::filesystem::path& import_path, DeviceInfo* info);

// A sidecar holding every field of `info` (calibration embedded when present; notes not written).
// ParseDeviceSidecar + ApplyDeviceSidecar on a default DeviceInfo give those fields back.
std::string FormatDeviceSidecar(const DeviceInfo& info);

}  // namespace kinmocap
