// File: calibration_file.h
// -----------------------------------------------------------------------------
// The rig calibration file (JSON, human-readable): what `kinmocap calibrate`
// writes and `kinmocap fuse` reads. Every transform is target_from_source with
// the direction in the key name, translation in mm, stored three ways: a 4x4
// row-major matrix (`..._mm`, authoritative), the rotation as a unit quaternion
// (`..._rotation_wxyz`) and as a Rodrigues vector in radians
// (`..._rodrigues_rad`, paper Equation 2). docs/formats.md has an example.
//
//   {
//     "format": "kinmocap rig calibration", "format_version": 1, "units": "mm",
//     "master_color_from_master_depth_mm": [[...], [...], [...], [0, 0, 0, 1]],
//     "master_color_from_master_depth_rotation_wxyz": [w, x, y, z],
//     "master_color_from_master_depth_rodrigues_rad": [rx, ry, rz],
//     "devices": [ { "serial": "...", "role": "MASTER", "method": "identity",
//                    "master_depth_from_device_depth_mm": [[1,0,0,0], ...], ...,
//                    "residual_rms_mm": 0, "residual_median_mm": 0, "frames_used": 0,
//                    "joint_pairs_used": 0, "joint_pairs_rejected": 0,
//                    "reprojection_rms_px": 0, "views_used": 0, "views_rejected": 0,
//                    "rotation_sigma_deg": 0, "translation_sigma_mm": 0 }, ... ],
//     "master_factory_calibration": { raw blob } | null,
//     "world_from_master_color_mm": [[...], ...], ..._rotation_wxyz, ..._rodrigues_rad,   (optional)
//     "world_frame": { "up_axis": "z" | "y", "up_source": "floor" | "gravity",
//                      "origin": "rig_centre" | "pelvis", "floor_rms_mm": 6.1, "floor_contacts": 1234 }
//   }
//
// Reading checks everything and names the key in errors, e.g.
// "calib.json: devices[1].master_depth_from_device_depth_mm: expected 4x4 numbers".
// Rejected: unknown keys (typos), a rotation block that is not orthonormal within
// 1e-3 or is a reflection, a last row other than 0 0 0 1, a quaternion or Rodrigues
// vector that disagrees with the matrix by more than 1e-3 rad, a quaternion whose norm is off 1
// by more than 1e-3, a translation beyond 100 m (1e5 mm) on any axis, a subordinate closer than
// 10 mm to the master ("units look like metres"; limits in camera/physical_limits.h), a master (devices[0])
// that is a SUBORDINATE or whose transform is not identity, duplicate or empty
// serials, negative residuals or counts. Only serial, role and the matrix are
// required per device (the quality figures default to 0, method to ""); the
// quaternion and Rodrigues keys are optional on input; when the
// quaternion is present it is used, so write -> read is exact. The world frame
// (calib/world_frame.h, RigCalibration::world) is optional: written only when set;
// on input world_from_master_color_mm and world_frame come together (up_axis
// required, "z" or "y"), the transform checked like every other.
//
// Example:
//   KINMOCAP_RETURN_IF_ERROR(WriteRigCalibration(out_dir / "calib.json", rig));
//   KINMOCAP_ASSIGN_OR_RETURN(RigCalibration rig, ReadRigCalibration("calib.json"));
#pragma once

#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <string>
#include <string_view>

namespace kinmocap {

inline constexpr int kRigCalibrationFormatVersion = 1;

// Pretty-printed JSON (2-space indent, full double precision), ending in a newline.
std::string RigCalibrationToJson(const RigCalibration& rig);

// Parses and validates; `name_for_errors` (usually the path) starts every message.
// kInvalidArgument for malformed JSON (with line and column), a bad key or value.
StatusOr<RigCalibration> ParseRigCalibrationJson(std::string_view text, std::string_view name_for_errors);

// Writes RigCalibrationToJson atomically (io/file_util.h).
Status WriteRigCalibration(const std::filesystem::path& path, const RigCalibration& rig);

// ReadFileToString + ParseRigCalibrationJson (errors start with the path).
StatusOr<RigCalibration> ReadRigCalibration(const std::filesystem::path& path);

}  // namespace kinmocap
