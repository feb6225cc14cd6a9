#include "commands/world_frame_choice.h"

#include "kinmocap/calib/world_frame.h"

#include "commands/command_util.h"

#include <chrono>
#include <spdlog/spdlog.h>

namespace kinmocap::internal {
namespace {

// The master colour frame (+X right, +Y down, +Z forward) turned upright when the calibration has no
// world frame: Z up (-Y of the camera), X toward the camera (-Z), Y = the camera's +X; origin in the camera.
Rigid3d UprightCameraFrame() {
  Eigen::Matrix3d world_from_camera;
  world_from_camera << 0, 0, -1, 1, 0, 0, 0, -1, 0;
  return Rigid3d::FromRotationMatrix(world_from_camera, Eigen::Vector3d::Zero());
}

// A Y-up world (+Y up, +Z forward, +X left) as the Z-up one (+Z up, +X forward, +Y left).
Rigid3d ZUpFromYUp() {
  Eigen::Matrix3d z_from_y;
  z_from_y << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  return Rigid3d::FromRotationMatrix(z_from_y, Eigen::Vector3d::Zero());
}

}  // namespace

ChosenWorldFrame ChooseWorldFrame(const std::optional<RigCalibration>& rig,
                                  const std::filesystem::path& calib_path,
                                  const FusedSession& session,
                                  const std::string& command) {
  if (rig) {
    if (rig->world) {
      const bool y_up = rig->world->up_axis == WorldUpAxis::kY;
      return ChosenWorldFrame{(y_up ? ZUpFromYUp() : Rigid3d()) * rig->world->world_from_master_color,
                              "the world frame of " + calib_path.string() + " (up from " +
                                  rig->world->up_source + ", origin " + rig->world->origin + ")",
                              false};
    }
    spdlog::warn("{}: {} has no world frame (calibrate with a walk to get one); using the fused feet",
                 command,
                 calib_path.string());
  }
  WorldFrameInput input;
  input.device_positions_mm = {
      Eigen::Vector3d::Zero()};  // the master colour camera: the fused frame's origin
  for (const FusedFrame& frame : session.frames) {
    const double time_s = std::chrono::duration<double>(frame.timestamp).count();
    for (const FusedBody& body : frame.bodies) {
      const FusedJoint& pelvis = body.joint(JointId::kPelvis);
      if (!input.pelvis_start_mm && pelvis.confidence >= Confidence::kMedium) {
        input.pelvis_start_mm = pelvis.position_mm.cast<double>();
      }
      for (JointId j : {JointId::kAnkleLeft, JointId::kAnkleRight, JointId::kFootLeft, JointId::kFootRight}) {
        const FusedJoint& joint = body.joint(j);
        if (joint.confidence == Confidence::kNone || !joint.position_mm.allFinite()) continue;
        input.feet.push_back({time_s,
                              j,
                              joint.position_mm.cast<double>(),
                              joint.confidence,
                              static_cast<int>(body.person_id)});
      }
    }
  }
  WorldFrameOptions options;
  options.origin = WorldOrigin::kPelvis;
  if (input.pelvis_start_mm) {
    const StatusOr<WorldFrameResult> world = EstimateWorldFrame(input, options);
    if (world.ok()) {
      return ChosenWorldFrame{world->world_from_master_color,
                              "the floor of the fused feet (" + std::to_string(world->inliers) +
                                  " contacts, RMS " + Fixed(world->floor_rms_mm, 1) +
                                  " mm), origin below the first pelvis, X toward the master camera",
                              false};
    }
    spdlog::info("{}: no floor from the fused feet: {}", command, world.status().message());
  }
  return ChosenWorldFrame{
      UprightCameraFrame(),
      "no world frame (no --calib world frame, no floor from the feet): the master camera's "
      "axes turned upright, not levelled (calibrate on a walk for a floor-aligned frame)",
      true};
}

}  // namespace kinmocap::internal
