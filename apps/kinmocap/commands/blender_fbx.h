// File: blender_fbx.h
// -----------------------------------------------------------------------------
// FBX through Blender's own FBX exporter: `kinmocap export --format fbx` writes the BVH (io/bvh_writer.h)
// to a temporary folder and runs Blender headless on it with an embedded script that imports it with
// Blender's BVH importer (the 'rU' work-around of Debian's Blender 3.4 under Python 3.11, as
// tests/blender/bvh_positions.py), names the armature "kinmocap" and exports it with
// bpy.ops.export_scene.fbx: the armature only, every frame baked, no leaf bones added, FBX axes Y up and
// -Z forward (what Unity and MotionBuilder expect), lengths in the FBX's centimetres. Blender is found on
// PATH (Debian's `blender`, installed by scripts/install-deps) or given with --blender.
//
// Example:
//   KINMOCAP_RETURN_IF_ERROR(ConvertBvhToFbx(bvh_text, 0.01, outputs.Staged("take.fbx"), "blender"));
#pragma once

#include "kinmocap/util/status.h"

#include <filesystem>
#include <string>
#include <string_view>

namespace kinmocap {

// Converts BVH text (lengths in units of `metres_per_unit`) to an FBX file at `fbx`. kUnavailable when
// Blender cannot be run (naming it and how to install it), kInternal with Blender's last error line
// when the conversion fails. The temporary folder is removed in every case.
Status ConvertBvhToFbx(std::string_view bvh_text,
                       double metres_per_unit,
                       const std::filesystem::path& fbx,
                       const std::string& blender);

}  // namespace kinmocap
