#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/recording_summary.h"
#include "kinmocap/io/session_store.h"
#include "kinmocap/pipeline/session.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <nlohmann/json.hpp>

namespace kinmocap {
namespace {

// The master colour camera in a world frame: its height above the floor (mm) and the pitch of its optical
// axis (degrees, negative: looking down).
struct MasterCameraInWorld {
  double height_mm = 0.0;
  double pitch_deg = 0.0;
};
MasterCameraInWorld MasterCameraIn(const WorldFrame& world) {
  const Eigen::Vector3d up =
      world.up_axis == WorldUpAxis::kY ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d axis = world.world_from_master_color.rotation * Eigen::Vector3d::UnitZ();
  return {world.world_from_master_color.translation_mm.dot(up),
          std::asin(std::clamp(axis.dot(up), -1.0, 1.0)) * 180.0 / 3.14159265358979323846};
}

using internal::Fixed;
namespace fs = std::filesystem;

// `kinmocap info calib.json`: per device the pose, method, quality figures and depth offset.
Status DescribeRigCalibration(const fs::path& path, const RigCalibration& rig, bool json, std::ostream& out) {
  if (json) {
    nlohmann::ordered_json devices = nlohmann::ordered_json::array();
    for (const DeviceExtrinsics& d : rig.devices) {
      const Rigid3d& t = d.master_depth_from_device_depth;
      devices.push_back(
          {{"serial", d.serial},
           {"role", DeviceRoleName(d.role)},
           {"method", d.method},
           {"translation_mm", {t.translation_mm.x(), t.translation_mm.y(), t.translation_mm.z()}},
           {"rotation_deg", RotationDistanceDeg(t, Rigid3d::Identity())},
           {"residual_rms_mm", d.residual_rms_mm},
           {"reprojection_rms_px", d.reprojection_rms_px},
           {"translation_sigma_mm", d.translation_sigma_mm},
           {"rotation_sigma_deg", d.rotation_sigma_deg},
           {"depth_offset_mm", d.depth_offset_mm},
           {"depth_offset_sigma_mm", d.depth_offset_sigma_mm}});
    }
    nlohmann::ordered_json world = nullptr;
    if (rig.world) {
      const MasterCameraInWorld camera = MasterCameraIn(*rig.world);
      world = {{"up_axis", rig.world->up_axis == WorldUpAxis::kY ? "y" : "z"},
               {"up_source", rig.world->up_source},
               {"origin", rig.world->origin},
               {"floor_rms_mm", rig.world->floor_rms_mm},
               {"floor_contacts", rig.world->floor_contacts},
               {"master_color_height_mm", camera.height_mm},
               {"master_color_pitch_deg", camera.pitch_deg}};
    }
    out << nlohmann::ordered_json{{"file", path.string()},
                                  {"kind", "rig calibration"},
                                  {"devices", devices},
                                  {"has_master_factory_calibration", rig.master_factory.has_value()},
                                  {"world_frame", world}}
               .dump(2)
        << "\n";
    return Status::Ok();
  }
  out << path.string() << " (rig calibration, " << rig.devices.size() << " devices)\n";
  for (const DeviceExtrinsics& d : rig.devices) {
    const Rigid3d& t = d.master_depth_from_device_depth;
    out << "  " << d.serial << " (" << DeviceRoleName(d.role) << ", " << (d.method.empty() ? "?" : d.method)
        << "): translation (" << Fixed(t.translation_mm.x(), 1) << ", " << Fixed(t.translation_mm.y(), 1)
        << ", " << Fixed(t.translation_mm.z(), 1) << ") mm, rotation "
        << Fixed(RotationDistanceDeg(t, Rigid3d::Identity()), 2) << " deg";
    if (d.residual_rms_mm > 0.0) out << ", joint residual RMS " << Fixed(d.residual_rms_mm, 1) << " mm";
    if (d.reprojection_rms_px > 0.0) out << ", reprojection RMS " << Fixed(d.reprojection_rms_px, 2) << " px";
    if (d.translation_sigma_mm > 0.0) {
      out << ", 1-sigma " << Fixed(d.translation_sigma_mm, 2) << " mm / " << Fixed(d.rotation_sigma_deg, 3)
          << " deg";
    }
    if (d.depth_offset_mm != 0.0) {
      out << ", depth offset " << Fixed(d.depth_offset_mm, 1) << " +- " << Fixed(d.depth_offset_sigma_mm, 1)
          << " mm";
    }
    out << "\n";
  }
  out << "  master colour from depth: factory calibration " << (rig.master_factory ? "included" : "absent")
      << "\n";
  if (rig.world) {
    const MasterCameraInWorld camera = MasterCameraIn(*rig.world);
    out << "  world frame: " << (rig.world->up_axis == WorldUpAxis::kY ? "Y" : "Z") << " up from "
        << rig.world->up_source << ", origin " << rig.world->origin << ", floor RMS "
        << Fixed(rig.world->floor_rms_mm, 1) << " mm over " << rig.world->floor_contacts
        << " foot contacts; the master colour camera " << Fixed(camera.height_mm, 0)
        << " mm above the floor, looking " << Fixed(std::abs(camera.pitch_deg), 1) << " deg "
        << (camera.pitch_deg < 0.0 ? "down" : "up") << "\n";
  } else {
    out << "  world frame: none (calibrate on a walk to get one)\n";
  }
  return Status::Ok();
}

// `kinmocap info take.kmsession`: state, devices (serial, role, frames), duration, IMU samples, events,
// sets, fused frames, whether a rig calibration is stored.
Status DescribeSession(const fs::path& path, bool json, std::ostream& out) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::unique_ptr<SessionReader> session, SessionReader::Open(path));
  const SessionReader::Counts counts = session->counts();
  std::int64_t first = 0, last = 0;
  bool any = false;
  for (std::size_t d = 0; d < session->devices().size(); ++d) {
    if (counts.frames_per_device[d] == 0) continue;
    // Host time: device clocks may restart within a session (a device unplugged and plugged back).
    first = any ? std::min(first, counts.host_range_us[d].first) : counts.host_range_us[d].first;
    last = any ? std::max(last, counts.host_range_us[d].second) : counts.host_range_us[d].second;
    any = true;
  }
  const double duration_s = (last - first) * 1e-6;
  if (json) {
    nlohmann::ordered_json devices = nlohmann::ordered_json::array();
    for (std::size_t d = 0; d < session->devices().size(); ++d) {
      const DeviceInfo& info = session->devices()[d];
      devices.push_back({{"serial", info.serial},
                         {"role", DeviceRoleName(info.role)},
                         {"frames", counts.frames_per_device[d]},
                         {"has_factory_calibration", info.calibration.has_value()}});
    }
    out << nlohmann::ordered_json{{"file", path.string()},
                                  {"kind", "session"},
                                  {"state", session->state()},
                                  {"created_utc", session->header().created_utc},
                                  {"source", session->header().source},
                                  {"devices", devices},
                                  {"duration_s", duration_s},
                                  {"imu_samples", counts.imu_samples},
                                  {"events", counts.events},
                                  {"sets", counts.sets},
                                  {"fused_frames", counts.fused},
                                  {"has_rig_calibration", session->rig_calibration().has_value()}}
               .dump(2)
        << "\n";
    return Status::Ok();
  }
  out << path.string() << " (session, " << session->devices().size() << " devices)\n";
  out << "  state        " << session->state() << (session->recovered() ? " (writer killed: recovered)" : "")
      << "\n";
  out << "  created      " << session->header().created_utc << " from " << session->header().source << "\n";
  for (std::size_t d = 0; d < session->devices().size(); ++d) {
    const DeviceInfo& info = session->devices()[d];
    out << "  device " << d << "     " << info.serial << " (" << DeviceRoleName(info.role) << "), "
        << counts.frames_per_device[d] << " frames\n";
  }
  out << "  duration     " << Fixed(duration_s, 2) << " s\n";
  out << "  IMU samples  " << counts.imu_samples << "\n";
  out << "  events       " << counts.events << "\n";
  out << "  sets         " << counts.sets << ", fused frames " << counts.fused << "\n";
  out << "  rig calib.   " << (session->rig_calibration() ? "stored" : "none") << "\n";
  return Status::Ok();
}

}  // namespace

std::string VersionString() { return KINMOCAP_VERSION; }  // the CMake project version

Status RunInfoImpl(const InfoCommandOptions& command, std::ostream& out) {
  std::string extension = command.file.extension().string();
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (extension == ".mkv") {
    KINMOCAP_ASSIGN_OR_RETURN(RecordingSummary summary, SummarizeRecording(command.file));
    out << (command.json ? RecordingSummaryToJson(summary) + "\n" : FormatRecordingSummary(summary));
    return Status::Ok();
  }
  if (IsSessionPath(command.file)) return DescribeSession(command.file, command.json, out);
  if (extension == ".json") {
    // A rig calibration (kinmocap calibrate), else an offline_processor body-tracking export.
    KINMOCAP_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(command.file));
    if (text.find("\"kinmocap rig calibration\"") != std::string::npos) {
      KINMOCAP_ASSIGN_OR_RETURN(const RigCalibration rig,
                                ParseRigCalibrationJson(text, command.file.string()));
      return DescribeRigCalibration(command.file, rig, command.json, out);
    }
  }
  KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, LoadDeviceStream(command.file, {command.strict}));
  std::int64_t bodies = 0;
  std::array<std::int64_t, kNumConfidenceLevels> by_level{};
  for (const BodyFrame& frame : stream.frames) {
    bodies += static_cast<std::int64_t>(frame.bodies.size());
    for (const Body& body : frame.bodies) {
      for (const Joint& joint : body.joints) ++by_level[static_cast<int>(joint.confidence)];
    }
  }
  const std::int64_t first = stream.frames.empty() ? 0 : stream.frames.front().device_timestamp.count();
  const std::int64_t last = stream.frames.empty() ? 0 : stream.frames.back().device_timestamp.count();
  if (command.json) {
    nlohmann::ordered_json j = {
        {"file", command.file.string()},
        {"serial", stream.info.serial},
        {"role", DeviceRoleName(stream.info.role)},
        {"subordinate_delay_off_master_us", stream.info.subordinate_delay_off_master_us},
        {"depth_delay_off_color_us", stream.info.depth_delay_off_color_us},
        {"depth_mode", DepthModeName(stream.info.depth_mode)},
        {"color_resolution", ColorResolutionName(stream.info.color_resolution)},
        {"fps", stream.info.fps},
        {"frames", stream.frames.size()},
        {"bodies", bodies},
        {"first_timestamp_us", first},
        {"last_timestamp_us", last},
        {"joints_by_confidence",
         {{"NONE", by_level[0]}, {"LOW", by_level[1]}, {"MEDIUM", by_level[2]}, {"HIGH", by_level[3]}}},
        {"has_factory_calibration", stream.info.calibration.has_value()},
        {"notes", stream.info.notes}};
    out << j.dump(2) << "\n";
    return Status::Ok();
  }
  out << command.file.string() << "\n";
  out << "  device       " << stream.info.serial << " (" << DeviceRoleName(stream.info.role) << ")\n";
  out << "  delays       subordinate " << stream.info.subordinate_delay_off_master_us
      << " us, depth off colour " << stream.info.depth_delay_off_color_us << " us\n";
  out << "  modes        depth " << DepthModeName(stream.info.depth_mode) << ", colour "
      << ColorResolutionName(stream.info.color_resolution) << ", " << Fixed(stream.info.fps, 1) << " fps\n";
  out << "  frames       " << stream.frames.size() << " (" << bodies << " bodies), " << first << " .. "
      << last << " us (" << Fixed((last - first) * 1e-6, 2) << " s)\n";
  out << "  joints       MEDIUM " << by_level[2] << ", LOW " << by_level[1] << ", NONE " << by_level[0]
      << ", HIGH " << by_level[3] << "\n";
  if (stream.info.calibration) {
    const CameraIntrinsics depth = stream.info.calibration->DepthIntrinsics(
        stream.info.depth_mode == DepthMode::kOff ? DepthMode::kNfovUnbinned : stream.info.depth_mode);
    out << "  depth intr.  fx " << Fixed(depth.fx, 2) << " fy " << Fixed(depth.fy, 2) << " cx "
        << Fixed(depth.cx, 2) << " cy " << Fixed(depth.cy, 2) << " (" << depth.width << "x" << depth.height
        << ")\n";
  } else {
    out << "  calibration  none\n";
  }
  for (const std::string& note : stream.info.notes) out << "  note         " << note << "\n";
  return Status::Ok();
}

}  // namespace kinmocap
