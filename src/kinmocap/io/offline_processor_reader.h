// File: offline_processor_reader.h
// -----------------------------------------------------------------------------
// Reads (and writes) the JSON written by the Azure Kinect Samples' offline_processor
// (body-tracking-samples/offline_processor/main.cpp; docs/azure-kinect.md §6.1) into the same
// DeviceStream every other source produces.
//
// Format (one file per device):
//   { "k4abt_sdk_version": "...", "source_file": "...",
//     "joint_names": [32 names: "PELVIS", "SPINE_NAVEL", ...],
//     "bone_list":   [31 x [parent_name, child_name]],
//     "frames": [ { "timestamp_usec": <body-frame device timestamp, µs>, "frame_id": n, "num_bodies": k,
//                   "bodies": [ { "body_id": id,
//                                 "joint_positions":    [32 x [x, y, z]]      (mm, depth camera frame),
//                                 "joint_orientations": [32 x [w, x, y, z]] } ] } ] }
// Reading rules:
// - The file has NO joint confidence: every joint is set to MEDIUM and DeviceInfo::notes says so.
//   Downstream quality figures (fraction MEDIUM, confidence fusion) are then not meaningful.
// - joint_names, when present, gives the order of the 32 entries of joint_positions /
//   joint_orientations (SDK names, "SPINE_NAVAL" accepted); absent = SDK order. bone_list,
//   k4abt_sdk_version and fork keys (camera_calibration, depth_mode, ...) are not interpreted;
//   k4abt_sdk_version and source_file are copied into DeviceInfo::notes.
// - frame_id counts every capture, so gaps are normal (depth-less captures are skipped); they are
//   counted in a note. num_bodies, when present, must equal the size of "bodies".
// - joint_orientations is optional (identity + a note when absent); quaternions are normalized.
// - DeviceInfo::fps is estimated from the timestamps (internal::EstimateFps); no device metadata
//   (serial, role, delays, calibration) is in the file: use io/device_sidecar.h or the .mkv.
// Errors (kInvalidArgument; never an exception) name the file and the JSON position, e.g.
//   "run1.json: frames[12] (frame_id 14) bodies[0] (body_id 1): joint_positions: expected 32 joints, got 31",
//   "run1.json: JSON syntax error at byte 1043: ...".
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, ReadOfflineProcessorJson("sub1.json"));
//   KINMOCAP_RETURN_IF_ERROR(ApplySidecar("sub1.device.json", &stream.info));
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <string>
#include <string_view>

namespace kinmocap {

// Parses the JSON text; name_for_errors names it in messages and becomes DeviceInfo::source.
StatusOr<DeviceStream> ParseOfflineProcessorJson(std::string_view text, std::string_view name_for_errors);

// Reads and parses a file; errors name the path.
StatusOr<DeviceStream> ReadOfflineProcessorJson(const std::filesystem::path& path);

// The stream in offline_processor's format (pretty-printed, indent 4; joint_names and bone_list
// in SDK order; frame_id = frame index; "k4abt_sdk_version": "kinmocap", "source_file":
// DeviceInfo::source). Confidence is not representable and is dropped.
std::string FormatOfflineProcessorJson(const DeviceStream& stream);

}  // namespace kinmocap
