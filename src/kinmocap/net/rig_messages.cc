#include "kinmocap/net/rig_messages.h"

#include "kinmocap/io/device_sidecar.h"
#include "kinmocap/skeleton/joints.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace kinmocap {
namespace {

// Copies `text` into a fixed char[N + 1] field (idlc's string<N>), cut at N bytes.
template <std::size_t Size>
void SetName(char (&field)[Size], const std::string& text) {
  const std::size_t n = std::min(text.size(), Size - 1);
  std::memcpy(field, text.data(), n);
  field[n] = '\0';
}

// A bounded string field as received: the deserializer bounds it, but the terminator is checked here too.
template <std::size_t Size>
StatusOr<std::string> GetName(const char (&field)[Size], const std::string& what, bool allow_empty = false) {
  const char* end = static_cast<const char*>(std::memchr(field, '\0', Size));
  if (end == nullptr) return InvalidArgumentError(what + ": not terminated");
  std::string text(field, end);
  if (text.empty() && !allow_empty) return InvalidArgumentError(what + ": empty");
  return text;
}

bool Finite(const float* values, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(values[i])) return false;
  }
  return true;
}

template <typename Sequence>
void Borrow(Sequence* sequence, auto* data, std::size_t n) {
  sequence->_maximum = static_cast<std::uint32_t>(n);
  sequence->_length = static_cast<std::uint32_t>(n);
  sequence->_buffer = n > 0 ? data : nullptr;
  sequence->_release = false;
}

// A received boolean read as its byte: Cyclone's deserializer makes it 0 or 1, and a sample made some other
// way (a fuzzer's) must not be undefined behaviour to read.
bool Flag(const bool& value) { return reinterpret_cast<const unsigned char&>(value) != 0; }

// A received sequence within its bound (the IDL's; Cyclone's deserializer enforces it too) and with its data.
template <typename Sequence>
Status CheckSequence(const Sequence& sequence, std::size_t most, const std::string& what) {
  if (sequence._length > most || (sequence._length > 0 && sequence._buffer == nullptr)) {
    return InvalidArgumentError(what + ": " + std::to_string(sequence._length) + " (at most " +
                                std::to_string(most) + ")");
  }
  return Status::Ok();
}

void EncodeJoint(const Joint& joint, kinmocap_msgs_msg_dds__Joint_* out) {
  for (int k = 0; k < 3; ++k) out->position_mm[k] = joint.position_mm[k];
  out->orientation_wxyz[0] = joint.orientation.w();
  out->orientation_wxyz[1] = joint.orientation.x();
  out->orientation_wxyz[2] = joint.orientation.y();
  out->orientation_wxyz[3] = joint.orientation.z();
  out->confidence = static_cast<std::uint8_t>(joint.confidence);
}

Status CheckVersion(std::uint32_t version, const std::string& what) {
  if (version != kRigMessageVersion) {
    return InvalidArgumentError(what + ": version " + std::to_string(version) + ", this kinmocap reads " +
                                std::to_string(kRigMessageVersion));
  }
  return Status::Ok();
}

Status DecodeJoint(const kinmocap_msgs_msg_dds__Joint_& in, int j, const std::string& what, Joint* out) {
  const std::string name = what + ", joint " + std::string(JointName(JointFromIndex(j)));
  if (in.confidence >= kNumConfidenceLevels) {
    return InvalidArgumentError(name + ": confidence " + std::to_string(in.confidence) + " not in 0..3");
  }
  if (!Finite(in.position_mm, 3) || !Finite(in.orientation_wxyz, 4)) {
    return InvalidArgumentError(name + ": position or orientation is not finite");
  }
  out->position_mm = Eigen::Vector3f(in.position_mm[0], in.position_mm[1], in.position_mm[2]);
  out->orientation = Eigen::Quaternionf(
      in.orientation_wxyz[0], in.orientation_wxyz[1], in.orientation_wxyz[2], in.orientation_wxyz[3]);
  out->confidence = static_cast<Confidence>(in.confidence);
  return Status::Ok();
}

DeviceRole RoleFromByte(std::uint8_t role) {
  return role == 1 ? DeviceRole::kMaster : role == 2 ? DeviceRole::kSubordinate : DeviceRole::kStandalone;
}
std::uint8_t RoleByte(DeviceRole role) {
  return role == DeviceRole::kMaster ? 1 : role == DeviceRole::kSubordinate ? 2 : 0;
}

}  // namespace

void EncodeBodyFrame(const BodyFrameMessage& in,
                     BodyFrameStorage* storage,
                     kinmocap_msgs_msg_dds__BodyFrame_* msg) {
  msg->version = kRigMessageVersion;
  SetName(msg->node, in.node);
  SetName(msg->serial, in.serial);
  msg->device_timestamp_us = in.frame.frame.device_timestamp.count();
  msg->capture_index = in.frame.sequence;
  msg->host_timestamp_us = in.frame.host_timestamp_us;
  msg->tracker_latency_us = in.frame.tracker_latency_us;
  msg->publish_host_us = in.publish_host_us;
  const std::size_t n = std::min(in.frame.frame.bodies.size(), kRigMessageMaxBodies);
  storage->bodies.resize(n);
  for (std::size_t b = 0; b < n; ++b) {
    const Body& body = in.frame.frame.bodies[b];
    storage->bodies[b].id = body.id;
    for (int j = 0; j < kNumJoints; ++j) EncodeJoint(body.joints[j], &storage->bodies[b].joints[j]);
  }
  Borrow(&msg->bodies, storage->bodies.data(), n);
}

StatusOr<BodyFrameMessage> DecodeBodyFrame(const kinmocap_msgs_msg_dds__BodyFrame_& msg) {
  BodyFrameMessage out;
  KINMOCAP_ASSIGN_OR_RETURN(out.node, GetName(msg.node, "body frame: node"));
  const std::string what = "body frame from node '" + out.node + "'";
  KINMOCAP_RETURN_IF_ERROR(CheckVersion(msg.version, what));
  KINMOCAP_ASSIGN_OR_RETURN(out.serial, GetName(msg.serial, what + ": serial"));
  if (msg.device_timestamp_us < 0) return InvalidArgumentError(what + ": device timestamp is negative");
  if (msg.capture_index < 0) return InvalidArgumentError(what + ": capture index is negative");
  KINMOCAP_RETURN_IF_ERROR(CheckSequence(msg.bodies, kRigMessageMaxBodies, what + ": bodies"));
  out.frame.frame.device_timestamp = std::chrono::microseconds(msg.device_timestamp_us);
  out.frame.sequence = msg.capture_index;
  out.frame.host_timestamp_us = msg.host_timestamp_us;
  out.frame.tracker_latency_us = msg.tracker_latency_us;
  out.publish_host_us = msg.publish_host_us;
  out.frame.frame.bodies.resize(msg.bodies._length);
  for (std::uint32_t b = 0; b < msg.bodies._length; ++b) {
    const kinmocap_msgs_msg_dds__Body_& in = msg.bodies._buffer[b];
    Body& body = out.frame.frame.bodies[b];
    body.id = in.id;
    for (int j = 0; j < kNumJoints; ++j) {
      KINMOCAP_RETURN_IF_ERROR(DecodeJoint(
          in.joints[j], j, what + " (" + out.serial + "): body " + std::to_string(b), &body.joints[j]));
    }
  }
  return out;
}

void EncodeNodeState(const NodeState& in, NodeStateStorage* storage, kinmocap_msgs_msg_dds__NodeState_* msg) {
  msg->version = kRigMessageVersion;
  SetName(msg->node, in.node);
  msg->boot_id = in.boot_id;
  SetName(msg->state, in.state);
  SetName(msg->text, in.text);
  msg->host_now_us = in.host_now_us;
  const std::size_t n = std::min(in.devices.size(), kRigMessageMaxDevices);
  storage->devices.resize(n);
  storage->info_json.resize(n);
  for (std::size_t d = 0; d < n; ++d) {
    SetName(storage->devices[d].serial, in.devices[d].serial);
    storage->devices[d].sync_in = in.devices[d].sync_in;
    storage->devices[d].sync_out = in.devices[d].sync_out;
    storage->info_json[d] = FormatDeviceSidecar(in.devices[d].info);
    storage->devices[d].info_json = storage->info_json[d].data();
  }
  Borrow(&msg->devices, storage->devices.data(), n);
}

StatusOr<NodeState> DecodeNodeState(const kinmocap_msgs_msg_dds__NodeState_& msg) {
  NodeState out;
  KINMOCAP_ASSIGN_OR_RETURN(out.node, GetName(msg.node, "node state: node"));
  const std::string what = "node state of '" + out.node + "'";
  KINMOCAP_RETURN_IF_ERROR(CheckVersion(msg.version, what));
  out.boot_id = msg.boot_id;
  KINMOCAP_ASSIGN_OR_RETURN(out.state, GetName(msg.state, what + ": state"));
  if (out.state != "waiting" && out.state != "started" && out.state != "stopped" && out.state != "failed") {
    return InvalidArgumentError(what + ": unknown state '" + out.state + "'");
  }
  KINMOCAP_ASSIGN_OR_RETURN(out.text, GetName(msg.text, what + ": text", true));
  out.host_now_us = msg.host_now_us;
  KINMOCAP_RETURN_IF_ERROR(CheckSequence(msg.devices, kRigMessageMaxDevices, what + ": devices"));
  for (std::uint32_t d = 0; d < msg.devices._length; ++d) {
    const kinmocap_msgs_msg_dds__NodeDevice_& in = msg.devices._buffer[d];
    NodeDevice& device = out.devices.emplace_back();
    KINMOCAP_ASSIGN_OR_RETURN(device.serial,
                              GetName(in.serial, what + ": device " + std::to_string(d) + " serial"));
    device.sync_in = Flag(in.sync_in);
    device.sync_out = Flag(in.sync_out);
    const std::string name = what + ": device " + device.serial + " metadata";
    if (in.info_json == nullptr) return InvalidArgumentError(name + ": missing");
    KINMOCAP_ASSIGN_OR_RETURN(const DeviceSidecar sidecar, ParseDeviceSidecar(in.info_json, name));
    if (!sidecar.serial || *sidecar.serial != device.serial) {
      return InvalidArgumentError(name + ": its serial is not " + device.serial);
    }
    device.info.serial = device.serial;
    KINMOCAP_RETURN_IF_ERROR(ApplyDeviceSidecar(sidecar, name, &device.info));
    device.info.notes.clear();  // ApplyDeviceSidecar's note names a file; this came from the node
    device.info.source = "kinmocap node " + out.node;
  }
  for (std::size_t a = 0; a < out.devices.size(); ++a) {
    for (std::size_t b = a + 1; b < out.devices.size(); ++b) {
      if (out.devices[a].serial == out.devices[b].serial) {
        return InvalidArgumentError(what + ": device " + out.devices[a].serial + " twice");
      }
    }
  }
  return out;
}

void EncodeNodeHealth(const NodeHealth& in,
                      NodeHealthStorage* storage,
                      kinmocap_msgs_msg_dds__NodeHealth_* msg) {
  msg->version = kRigMessageVersion;
  SetName(msg->node, in.node);
  msg->boot_id = in.boot_id;
  msg->host_now_us = in.host_now_us;
  msg->echo_server_host_us = in.echo_server_host_us;
  msg->echo_received_host_us = in.echo_received_host_us;
  const std::size_t n = std::min(in.devices.size(), kRigMessageMaxDevices);
  storage->devices.resize(n);
  for (std::size_t d = 0; d < n; ++d) {
    const DeviceHealthMessage& h = in.devices[d];
    kinmocap_msgs_msg_dds__DeviceHealth_& out = storage->devices[d];
    SetName(out.serial, h.serial);
    out.connected = h.connected;
    out.fps = h.fps;
    out.tracker_latency_ms = h.tracker_latency_ms;
    out.tracker_dropped = h.tracker_dropped;
    out.frames_published = h.frames_published;
    out.frames_dropped = h.frames_dropped;
  }
  Borrow(&msg->devices, storage->devices.data(), n);
}

StatusOr<NodeHealth> DecodeNodeHealth(const kinmocap_msgs_msg_dds__NodeHealth_& msg) {
  NodeHealth out;
  KINMOCAP_ASSIGN_OR_RETURN(out.node, GetName(msg.node, "node health: node"));
  const std::string what = "health of node '" + out.node + "'";
  KINMOCAP_RETURN_IF_ERROR(CheckVersion(msg.version, what));
  out.boot_id = msg.boot_id;
  out.host_now_us = msg.host_now_us;
  out.echo_server_host_us = msg.echo_server_host_us;
  out.echo_received_host_us = msg.echo_received_host_us;
  KINMOCAP_RETURN_IF_ERROR(CheckSequence(msg.devices, kRigMessageMaxDevices, what + ": devices"));
  for (std::uint32_t d = 0; d < msg.devices._length; ++d) {
    const kinmocap_msgs_msg_dds__DeviceHealth_& in = msg.devices._buffer[d];
    DeviceHealthMessage& h = out.devices.emplace_back();
    KINMOCAP_ASSIGN_OR_RETURN(h.serial,
                              GetName(in.serial, what + ": device " + std::to_string(d) + " serial"));
    if (!std::isfinite(in.fps) || in.fps < 0 || !std::isfinite(in.tracker_latency_ms) ||
        in.tracker_latency_ms < 0) {
      return InvalidArgumentError(what + ": device " + h.serial +
                                  ": fps or tracker latency not a number >= 0");
    }
    h.connected = Flag(in.connected);
    h.fps = in.fps;
    h.tracker_latency_ms = in.tracker_latency_ms;
    h.tracker_dropped = in.tracker_dropped;
    h.frames_published = in.frames_published;
    h.frames_dropped = in.frames_dropped;
  }
  return out;
}

void EncodeChainControl(const ChainControl& in,
                        ChainControlStorage* storage,
                        kinmocap_msgs_msg_dds__Control_* msg) {
  msg->version = kRigMessageVersion;
  msg->server_boot_id = in.server_boot_id;
  SetName(msg->command, in.command);
  const std::size_t n = std::min(in.chain.size(), kRigMessageMaxDevices);
  storage->chain.resize(n);
  for (std::size_t d = 0; d < n; ++d) {
    SetName(storage->chain[d].serial, in.chain[d].serial);
    storage->chain[d].role = RoleByte(in.chain[d].role);
    storage->chain[d].depth_delay_off_color_us = in.chain[d].depth_delay_off_color_us;
    storage->chain[d].subordinate_delay_off_master_us = in.chain[d].subordinate_delay_off_master_us;
  }
  Borrow(&msg->chain, storage->chain.data(), n);
}

StatusOr<ChainControl> DecodeChainControl(const kinmocap_msgs_msg_dds__Control_& msg) {
  const std::string what = "server control";
  KINMOCAP_RETURN_IF_ERROR(CheckVersion(msg.version, what));
  ChainControl out;
  out.server_boot_id = msg.server_boot_id;
  KINMOCAP_ASSIGN_OR_RETURN(out.command, GetName(msg.command, what + ": command"));
  if (out.command != "start-subordinates" && out.command != "start-master") {
    return InvalidArgumentError(what + ": unknown command '" + out.command + "'");
  }
  KINMOCAP_RETURN_IF_ERROR(CheckSequence(msg.chain, kRigMessageMaxDevices, what + ": devices in the chain"));
  int masters = 0;
  for (std::uint32_t d = 0; d < msg.chain._length; ++d) {
    const kinmocap_msgs_msg_dds__ChainDevice_& in = msg.chain._buffer[d];
    RigDevicePlan& plan = out.chain.emplace_back();
    KINMOCAP_ASSIGN_OR_RETURN(plan.serial, GetName(in.serial, what + ": chain device " + std::to_string(d)));
    if (in.role > 2) return InvalidArgumentError(what + ": device " + plan.serial + ": unknown role");
    plan.role = RoleFromByte(in.role);
    masters += plan.role == DeviceRole::kMaster ? 1 : 0;
    if (in.depth_delay_off_color_us < 0 || in.depth_delay_off_color_us >= 200000 ||
        in.subordinate_delay_off_master_us < 0 || in.subordinate_delay_off_master_us >= 200000) {
      return InvalidArgumentError(what + ": device " + plan.serial + ": delays beyond a frame period");
    }
    plan.depth_delay_off_color_us = in.depth_delay_off_color_us;
    plan.subordinate_delay_off_master_us = in.subordinate_delay_off_master_us;
  }
  if (masters > 1) return InvalidArgumentError(what + ": two masters in the chain");
  return out;
}

void EncodeImuBatch(const std::string& node,
                    const std::string& serial,
                    const std::vector<LiveImuSample>& samples,
                    ImuBatchStorage* storage,
                    kinmocap_msgs_msg_dds__ImuBatch_* msg) {
  msg->version = kRigMessageVersion;
  SetName(msg->node, node);
  SetName(msg->serial, serial);
  const std::size_t n = std::min<std::size_t>(samples.size(), 4096);
  storage->samples.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const LiveImuSample& s = samples[i];
    kinmocap_msgs_msg_dds__ImuSample_& out = storage->samples[i];
    out.acc_timestamp_us = s.acc_timestamp_us;
    out.gyro_timestamp_us = s.gyro_timestamp_us;
    for (int k = 0; k < 3; ++k) {
      out.acc_mps2[k] = s.acc_mps2[k];
      out.gyro_radps[k] = s.gyro_radps[k];
    }
    out.temperature_c = s.temperature_c;
  }
  Borrow(&msg->samples, storage->samples.data(), n);
}

StatusOr<std::vector<LiveImuSample>> DecodeImuBatch(const kinmocap_msgs_msg_dds__ImuBatch_& msg,
                                                    std::string* serial) {
  KINMOCAP_ASSIGN_OR_RETURN(const std::string node, GetName(msg.node, "IMU batch: node"));
  const std::string what = "IMU batch from node '" + node + "'";
  KINMOCAP_RETURN_IF_ERROR(CheckVersion(msg.version, what));
  KINMOCAP_ASSIGN_OR_RETURN(*serial, GetName(msg.serial, what + ": serial"));
  KINMOCAP_RETURN_IF_ERROR(CheckSequence(msg.samples, 4096, what + ": samples"));
  std::vector<LiveImuSample> out(msg.samples._length);
  for (std::uint32_t i = 0; i < msg.samples._length; ++i) {
    const kinmocap_msgs_msg_dds__ImuSample_& in = msg.samples._buffer[i];
    if (!Finite(in.acc_mps2, 3) || !Finite(in.gyro_radps, 3) || !std::isfinite(in.temperature_c)) {
      return InvalidArgumentError(what + ": sample " + std::to_string(i) + " is not finite");
    }
    out[i].acc_timestamp_us = in.acc_timestamp_us;
    out[i].gyro_timestamp_us = in.gyro_timestamp_us;
    out[i].acc_mps2 = Eigen::Vector3f(in.acc_mps2[0], in.acc_mps2[1], in.acc_mps2[2]);
    out[i].gyro_radps = Eigen::Vector3f(in.gyro_radps[0], in.gyro_radps[1], in.gyro_radps[2]);
    out[i].temperature_c = in.temperature_c;
  }
  return out;
}

void EncodeFusedFrame(const FusedFrame& in,
                      std::int64_t frame_index,
                      std::int64_t publish_host_us,
                      FusedFrameStorage* storage,
                      kinmocap_msgs_msg_dds__FusedFrame_* msg) {
  msg->version = kRigMessageVersion;
  msg->frame_index = frame_index;
  msg->timestamp_us = in.timestamp.count();
  msg->devices_present = in.devices_present;
  msg->publish_host_us = publish_host_us;
  const std::size_t n = std::min(in.bodies.size(), kRigMessageMaxBodies);
  storage->bodies.resize(n);
  for (std::size_t b = 0; b < n; ++b) {
    const FusedBody& body = in.bodies[b];
    kinmocap_msgs_msg_dds__FusedBody_& out = storage->bodies[b];
    out.person_id = body.person_id;
    for (int j = 0; j < kNumJoints; ++j) {
      const FusedJoint& joint = body.joints[j];
      kinmocap_msgs_msg_dds__FusedJoint_& o = out.joints[j];
      for (int k = 0; k < 3; ++k) o.position_mm[k] = joint.position_mm[k];
      o.orientation_wxyz[0] = joint.orientation.w();
      o.orientation_wxyz[1] = joint.orientation.x();
      o.orientation_wxyz[2] = joint.orientation.y();
      o.orientation_wxyz[3] = joint.orientation.z();
      o.confidence = static_cast<std::uint8_t>(joint.confidence);
      o.sigma_mm = joint.sigma_mm;
      o.contributing_devices = joint.contributing_devices;
      o.predicted = joint.predicted;
    }
  }
  Borrow(&msg->bodies, storage->bodies.data(), n);
}

StatusOr<FusedFrame> DecodeFusedFrame(const kinmocap_msgs_msg_dds__FusedFrame_& msg,
                                      std::int64_t* frame_index) {
  const std::string what = "fused frame";
  KINMOCAP_RETURN_IF_ERROR(CheckVersion(msg.version, what));
  KINMOCAP_RETURN_IF_ERROR(CheckSequence(msg.bodies, kRigMessageMaxBodies, what + ": bodies"));
  FusedFrame out;
  *frame_index = msg.frame_index;
  out.timestamp = std::chrono::microseconds(msg.timestamp_us);
  out.devices_present = msg.devices_present;
  out.bodies.resize(msg.bodies._length);
  for (std::uint32_t b = 0; b < msg.bodies._length; ++b) {
    const kinmocap_msgs_msg_dds__FusedBody_& in = msg.bodies._buffer[b];
    FusedBody& body = out.bodies[b];
    body.person_id = in.person_id;
    for (int j = 0; j < kNumJoints; ++j) {
      const kinmocap_msgs_msg_dds__FusedJoint_& i = in.joints[j];
      if (i.confidence >= kNumConfidenceLevels || !Finite(i.position_mm, 3) ||
          !Finite(i.orientation_wxyz, 4) || !std::isfinite(i.sigma_mm)) {
        return InvalidArgumentError(what + ": body " + std::to_string(b) + ", joint " +
                                    std::string(JointName(JointFromIndex(j))) +
                                    ": not finite or confidence not in 0..3");
      }
      FusedJoint& joint = body.joints[j];
      joint.position_mm = Eigen::Vector3f(i.position_mm[0], i.position_mm[1], i.position_mm[2]);
      joint.orientation = Eigen::Quaternionf(
          i.orientation_wxyz[0], i.orientation_wxyz[1], i.orientation_wxyz[2], i.orientation_wxyz[3]);
      joint.confidence = static_cast<Confidence>(i.confidence);
      joint.sigma_mm = i.sigma_mm;
      joint.contributing_devices = i.contributing_devices;
      joint.predicted = Flag(i.predicted);
    }
  }
  return out;
}

}  // namespace kinmocap
