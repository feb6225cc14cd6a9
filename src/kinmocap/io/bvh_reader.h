// File: bvh_reader.h
// -----------------------------------------------------------------------------
// Reads Biovision Hierarchy (BVH) motion files into the simulator's in-memory
// BvhMotion (sim/bvh_motion.h): the HIERARCHY section (ROOT / JOINT / End Site
// blocks with OFFSET and CHANNELS) and the MOTION section ("Frames: N",
// "Frame Time: t", then N lines of channel values, one frame per line).
// Channels may be listed in any order per joint (0..6 of X/Y/Z position and
// rotation). Values are stored as read (BVH length units, degrees); units and
// axes are applied by the mapping (MapBvhToAzure).
//
// Errors are kInvalidArgument and name the source and 1-based line, e.g.
// "131_01.bvh:188: frame 1 has 95 values, expected 96" or
// "x.bvh:12: expected OFFSET, got 'CHANNELS'".
//
// Example:
//   StatusOr<BvhMotion> motion = ReadBvhFile(data_dir / "cmu-bvh-131" / "131_02.bvh");
//   if (!motion.ok()) return motion.status();
//   std::cout << motion->num_frames() << " frames at " << 1 / motion->frame_time_s << " Hz\n";
#pragma once

#include "kinmocap/sim/bvh_motion.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <string_view>

namespace kinmocap {

// Parses BVH text. `name_for_errors` (usually the file name) starts every error message; if empty,
// messages start with "line N:".
StatusOr<BvhMotion> ParseBvh(std::string_view text, std::string_view name_for_errors = "");

// ReadFileToString + ParseBvh with the path as the error name.
StatusOr<BvhMotion> ReadBvhFile(const std::filesystem::path& path);

}  // namespace kinmocap
