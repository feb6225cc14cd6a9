// File: rig_messages.h
// -----------------------------------------------------------------------------
// kinmocap's DDS messages (msg/kinmocap_msgs.idl, compiled by idlc into
// kinmocap_msgs.h; docs/formats.md "DDS messages") to and from kinmocap's own
// types. Encoding fills an idlc sample that borrows the caller's storage;
// decoding checks everything a sender could get wrong — the message version,
// names within their bounds and not empty, confidences 0..3, finite positions
// and orientations, a device's metadata that parses as a device sidecar — and
// says which field is wrong, so a receiver drops and counts a bad message and
// never uses it. The DDS deserializer has checked the CDR before (bounds of
// strings and sequences, lengths).
//
// This header exposes the generated C types: it is for kinmocap_net's own code,
// its tests and fuzz targets; the rest of kinmocap uses net/node_link.h and
// net/server_link.h.
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/device/live_rig.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/model/live_frame.h"
#include "kinmocap/util/status.h"

#include "kinmocap_msgs.h"

#include <cstdint>
#include <string>
#include <vector>

namespace kinmocap {

inline constexpr std::uint32_t kRigMessageVersion = kinmocap_msgs_msg_dds__kVersion;
inline constexpr std::size_t kRigMessageMaxBodies = 16;  // BodyFrame_ / FusedFrame_ bodies bound
inline constexpr std::size_t kRigMessageMaxDevices = 9;  // one sync chain
inline constexpr std::size_t kRigMessageNameBytes = 64;  // node and serial bounds (string<64>)

// A node's device as it announces it.
struct NodeDevice {
  std::string serial;
  bool sync_in = false, sync_out = false;  // cables in its jacks
  DeviceInfo info;                         // metadata and factory calibration
};

// A node: who, which run, its state, its devices.
struct NodeState {
  std::string node;
  std::int64_t boot_id = 0;
  std::string state;  // "waiting", "started", "stopped", "failed"
  std::string text;   // why, for "failed"
  std::int64_t host_now_us = 0;
  std::vector<NodeDevice> devices;
};

struct DeviceHealthMessage {
  std::string serial;
  bool connected = true;
  float fps = 0.0f;
  float tracker_latency_ms = 0.0f;
  std::int64_t tracker_dropped = 0;
  std::int64_t frames_published = 0;
  std::int64_t frames_dropped = 0;
};

struct NodeHealth {
  std::string node;
  std::int64_t boot_id = 0;
  std::int64_t host_now_us = 0;            // the node's clock when sent
  std::int64_t echo_server_host_us = 0;    // the newest clock probe's server send time (0: none yet)
  std::int64_t echo_received_host_us = 0;  // the node's clock when that probe arrived
  std::vector<DeviceHealthMessage> devices;
};

// The server's start barrier: the chain's plan (every device of every node, master first), and the step.
struct ChainControl {
  std::int64_t server_boot_id = 0;
  std::string command;               // "start-subordinates", "start-master"
  std::vector<RigDevicePlan> chain;  // k4a_index unused (0)
};

// A body frame as it travels: the device's frame and the node's times.
struct BodyFrameMessage {
  std::string node, serial;
  LiveBodyFrame frame;  // frame.device_index: unset (0); the server assigns it from the serial
  std::int64_t publish_host_us = 0;
};

// --- Encoding: fills `msg` with pointers into `storage` (which must outlive the write). ---
struct BodyFrameStorage {
  std::vector<kinmocap_msgs_msg_dds__Body_> bodies;
};
void EncodeBodyFrame(const BodyFrameMessage& in,
                     BodyFrameStorage* storage,
                     kinmocap_msgs_msg_dds__BodyFrame_* msg);

struct NodeStateStorage {
  std::vector<kinmocap_msgs_msg_dds__NodeDevice_> devices;
  std::vector<std::string> info_json;
};
void EncodeNodeState(const NodeState& in, NodeStateStorage* storage, kinmocap_msgs_msg_dds__NodeState_* msg);

struct NodeHealthStorage {
  std::vector<kinmocap_msgs_msg_dds__DeviceHealth_> devices;
};
void EncodeNodeHealth(const NodeHealth& in,
                      NodeHealthStorage* storage,
                      kinmocap_msgs_msg_dds__NodeHealth_* msg);

struct ChainControlStorage {
  std::vector<kinmocap_msgs_msg_dds__ChainDevice_> chain;
};
void EncodeChainControl(const ChainControl& in,
                        ChainControlStorage* storage,
                        kinmocap_msgs_msg_dds__Control_* msg);

struct ImuBatchStorage {
  std::vector<kinmocap_msgs_msg_dds__ImuSample_> samples;
};
void EncodeImuBatch(const std::string& node,
                    const std::string& serial,
                    const std::vector<LiveImuSample>& samples,
                    ImuBatchStorage* storage,
                    kinmocap_msgs_msg_dds__ImuBatch_* msg);

struct FusedFrameStorage {
  std::vector<kinmocap_msgs_msg_dds__FusedBody_> bodies;
};
void EncodeFusedFrame(const FusedFrame& in,
                      std::int64_t frame_index,
                      std::int64_t publish_host_us,
                      FusedFrameStorage* storage,
                      kinmocap_msgs_msg_dds__FusedFrame_* msg);

// --- Decoding: an error names the message and the field, e.g.
// "body frame from node 'pc2': body 0, joint HAND_LEFT: confidence 7 not in 0..3". ---
StatusOr<BodyFrameMessage> DecodeBodyFrame(const kinmocap_msgs_msg_dds__BodyFrame_& msg);
StatusOr<NodeState> DecodeNodeState(const kinmocap_msgs_msg_dds__NodeState_& msg);
StatusOr<NodeHealth> DecodeNodeHealth(const kinmocap_msgs_msg_dds__NodeHealth_& msg);
StatusOr<ChainControl> DecodeChainControl(const kinmocap_msgs_msg_dds__Control_& msg);
// IMU samples keep device_index 0.
StatusOr<std::vector<LiveImuSample>> DecodeImuBatch(const kinmocap_msgs_msg_dds__ImuBatch_& msg,
                                                    std::string* serial);
StatusOr<FusedFrame> DecodeFusedFrame(const kinmocap_msgs_msg_dds__FusedFrame_& msg,
                                      std::int64_t* frame_index);

}  // namespace kinmocap
