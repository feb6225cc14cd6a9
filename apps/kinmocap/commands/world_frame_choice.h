// File: world_frame_choice.h
// -----------------------------------------------------------------------------
// The world frame a command shows or writes a fused take in (export, view):
// the rig calibration's (calibrate's floor / gravity frame), else the floor of
// the fused feet themselves (calib/world_frame.h; origin below the first
// pelvis, forward toward the master camera), else the master camera turned
// upright, not levelled (with a warning). Always Z up, X forward, Y left.
// Internal to the CLI.
#pragma once

#include "kinmocap/model/fused_body.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/skeleton/rigid.h"

#include <filesystem>
#include <optional>
#include <string>

namespace kinmocap::internal {

struct ChosenWorldFrame {
  Rigid3d world_from_master_color;  // Z up, X forward (toward the master), Y left
  std::string note;                 // what the frame is, for the user
  bool fallback = false;            // not levelled: the caller warns
};

// `rig`: the calibration read from `calib_path` (nullopt without --calib); `command`: for messages.
ChosenWorldFrame ChooseWorldFrame(const std::optional<RigCalibration>& rig,
                                  const std::filesystem::path& calib_path,
                                  const FusedSession& session,
                                  const std::string& command);

}  // namespace kinmocap::internal
