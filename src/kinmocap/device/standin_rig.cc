#include "kinmocap/device/standin_rig.h"

#include "kinmocap/device/standin/standin_rig_format.h"

#include <fstream>
#include <limits>

namespace kinmocap {
namespace {

double OrNan(const std::optional<double>& value) {
  return value ? *value : std::numeric_limits<double>::quiet_NaN();
}

standin::StandinBody ToStandin(const Body& body) {
  standin::StandinBody out{};
  out.id = body.id;
  for (std::size_t j = 0; j < standin::kRigJoints; ++j) {
    const Joint& joint = body.joints[j];
    for (int k = 0; k < 3; ++k) out.joints[j].position_mm[k] = joint.position_mm[k];
    out.joints[j].orientation_wxyz[0] = joint.orientation.w();
    out.joints[j].orientation_wxyz[1] = joint.orientation.x();
    out.joints[j].orientation_wxyz[2] = joint.orientation.y();
    out.joints[j].orientation_wxyz[3] = joint.orientation.z();
    out.joints[j].confidence = static_cast<std::uint32_t>(joint.confidence);
  }
  return out;
}

}  // namespace

Status WriteStandinRig(const std::filesystem::path& path, const StandinRig& rig) {
  static_assert(kNumJoints == static_cast<int>(standin::kRigJoints));
  if (rig.devices.size() > standin::kRigMaxDevices) {
    return InvalidArgumentError("a stand-in rig has at most 9 devices, got " +
                                std::to_string(rig.devices.size()));
  }
  standin::StandinRigScript script;
  for (const StandinDevice& d : rig.devices) {
    standin::StandinDeviceScript& s = script.devices.emplace_back();
    s.serial = d.serial;
    s.sync_in = d.sync_in;
    s.sync_out = d.sync_out;
    s.no_sync_signal = d.no_sync_signal;
    for (int k = 0; k < 3; ++k) {
      s.firmware_color[k] = d.firmware_color[k];
      s.firmware_depth[k] = d.firmware_depth[k];
      s.firmware_audio[k] = d.firmware_audio[k];
    }
    s.calibration_json = FactoryCalibrationToJson(d.calibration);
    s.imu_rate_hz = d.imu_rate_hz;
    s.unplug_at_s = OrNan(d.unplug_at_s);
    s.replug_at_s = OrNan(d.replug_at_s);
    s.replug_clock_jump_us = d.replug_clock_jump_us;
    s.tracker_stall_at_s = OrNan(d.tracker_stall_at_s);
    s.tracker_stall_s = d.tracker_stall_s;
    s.tracker_latency_ms = d.tracker_latency_ms;
    s.dropped_capture_indices = d.dropped_capture_indices;
    for (const BodyFrame& frame : d.stream.frames) {
      standin::StandinFrame& f = s.frames.emplace_back();
      f.device_timestamp_us = frame.device_timestamp.count();
      if (frame.bodies.size() > standin::kRigMaxBodies) {
        return InvalidArgumentError("device " + d.serial + ": a stand-in frame has at most 16 bodies");
      }
      for (const Body& body : frame.bodies) f.bodies.push_back(ToStandin(body));
    }
  }
  const std::string bytes = standin::EncodeStandinRig(script);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) return InternalError("cannot write the stand-in rig script " + path.string());
  return Status::Ok();
}

}  // namespace kinmocap
