// File: bvh_writer.h
// -----------------------------------------------------------------------------
// Writes a fitted skeleton animation (kinematics/skeleton_fit.h) as a
// Biovision Hierarchy file: the 32 SDK joints by their SDK names, ROOT PELVIS
// with 6 channels (Xposition Yposition Zposition Zrotation Yrotation
// Xrotation), every other joint with 3 (Zrotation Yrotation Xrotation), so a
// joint's local rotation is R = Rz(z) Ry(y) Rx(x) in degrees, as CMU's and most
// tools' files use it. Leaf joints (hand tips, thumbs, feet, nose, eyes, ears)
// are JOINTs too, each with an End Site one quarter of its bone's length
// further along the bone (at least 20 mm), so every SDK joint is a named bone
// in Blender, MotionBuilder or Unity.
//
// Axes: Y up, the rest pose (a T-pose) faces +Z, the character's left is +X.
// Lengths in the file are in `length_unit` (cm by default, as MotionBuilder
// and Brekel write; Blender imports 1 unit = 1 m unless scaled). Angles are
// continuous over the take: of the two Z-Y-X triples of a rotation, each frame
// takes the one closest to the previous frame's, unwrapped by 360. Numbers are written with 6 decimals.
// Format references: Meredith & Maddock, "Motion capture file formats explained" (2001); the CMU files of the
// test data. docs/formats.md "BVH" has an example.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(SkeletonAnimation animation, FitSkeletonAnimation(targets, {}));
//   KINMOCAP_RETURN_IF_ERROR(WriteBvhFile("walk.bvh", animation, {.frame_time_s = 1.0 / 30}));
#pragma once

#include "kinmocap/kinematics/skeleton_fit.h"
#include "kinmocap/util/status.h"

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace kinmocap {

enum class BvhLengthUnit { kMillimetre, kCentimetre, kMetre };
std::string_view BvhLengthUnitName(BvhLengthUnit unit);  // "mm", "cm", "m"
std::optional<BvhLengthUnit> BvhLengthUnitFromName(std::string_view name);
double MillimetresPerUnit(BvhLengthUnit unit);

struct BvhWriteOptions {
  double frame_time_s = 1.0 / 30.0;  // "Frame Time:", s. (0, 10].
  BvhLengthUnit length_unit = BvhLengthUnit::kCentimetre;

  void Check() const;
};

// The whole file as text (ends in a newline). Precondition: at least one frame.
std::string BvhToText(const SkeletonAnimation& animation, const BvhWriteOptions& options);

// BvhToText written atomically (io/file_util.h).
Status WriteBvhFile(const std::filesystem::path& path,
                    const SkeletonAnimation& animation,
                    const BvhWriteOptions& options);

// The End Site offset of a leaf joint whose bone (its rest offset) is `bone_mm`: along the bone, a quarter
// of its length and at least 20 mm (+Y for a zero-length bone), mm.
Eigen::Vector3d BvhEndSiteOffsetMm(const Eigen::Vector3d& bone_mm);

// Z-Y-X Euler angles (degrees) of a rotation, R = Rz(z) Ry(y) Rx(x); returned as (z, y, x).
Eigen::Vector3d ZyxEulerDegrees(const Eigen::Quaterniond& rotation);

}  // namespace kinmocap
