// libFuzzer target for kinmocap's DDS message decoders (net/rig_messages.h), what a server or node does with
// every sample another participant sends: the first byte picks the message type, the rest fills the sample —
// its fixed fields byte for byte (strings without a terminator, any version, any confidence or float), its
// sequences with any length up to the data there is, a device's metadata as arbitrary text. The CDR framing
// before that is Cyclone DDS's (its deserializer bounds strings and sequences by the IDL). Never crash; a
// decoded message respects the bounds and the rules the decoders promise.
#include "kinmocap/net/rig_messages.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

namespace {

// Consumes the input front to back.
struct Input {
  const std::uint8_t* data;
  std::size_t size;
  void Fill(void* out, std::size_t n) {
    const std::size_t k = std::min(n, size);
    std::memset(out, 0, n);
    std::memcpy(out, data, k);
    data += k;
    size -= k;
  }
  std::uint32_t Count(std::uint32_t most) {
    std::uint8_t byte = 0;
    Fill(&byte, 1);
    return std::min<std::uint32_t>(byte, most);
  }
};

// A sequence of `count` elements filled from the input (storage kept by the caller).
template <typename Sequence, typename Element>
void FillSequence(Input& in, Sequence* sequence, std::vector<Element>* storage, std::uint32_t most) {
  static_assert(std::is_trivially_copyable_v<Element>);
  const std::uint32_t count = in.Count(most);
  storage->assign(count, Element{});
  for (Element& e : *storage) in.Fill(&e, sizeof(Element));
  sequence->_length = count;
  sequence->_maximum = count;
  sequence->_buffer = storage->empty() ? nullptr : storage->data();
  sequence->_release = false;
}

void CheckBody(const kinmocap::Body& body) {
  for (const kinmocap::Joint& joint : body.joints) {
    if (static_cast<int>(joint.confidence) >= kinmocap::kNumConfidenceLevels) __builtin_trap();
    if (!joint.position_mm.allFinite() || !joint.orientation.coeffs().allFinite()) __builtin_trap();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  Input in{data + 1, size - 1};
  switch (data[0] % 6) {
    case 0: {
      kinmocap_msgs_msg_dds__BodyFrame_ msg;
      in.Fill(&msg, sizeof(msg));
      std::vector<kinmocap_msgs_msg_dds__Body_> bodies;
      FillSequence(in, &msg.bodies, &bodies, 20);  // beyond the bound of 16 too
      const kinmocap::StatusOr<kinmocap::BodyFrameMessage> out = kinmocap::DecodeBodyFrame(msg);
      if (out.ok()) {
        if (out->frame.frame.bodies.size() > kinmocap::kRigMessageMaxBodies || out->serial.empty())
          __builtin_trap();
        if (out->frame.frame.device_timestamp.count() < 0) __builtin_trap();
        for (const kinmocap::Body& body : out->frame.frame.bodies) CheckBody(body);
      } else if (out.status().message().empty()) {
        __builtin_trap();
      }
      break;
    }
    case 1: {
      kinmocap_msgs_msg_dds__NodeState_ msg;
      in.Fill(&msg, sizeof(msg));
      std::vector<kinmocap_msgs_msg_dds__NodeDevice_> devices;
      FillSequence(in, &msg.devices, &devices, 10);
      // Each device's metadata: text up to the next 0xff byte.
      std::vector<std::string> texts(devices.size());
      for (std::size_t d = 0; d < devices.size(); ++d) {
        const std::uint8_t* end = static_cast<const std::uint8_t*>(std::memchr(in.data, 0xff, in.size));
        const std::size_t n = end != nullptr ? static_cast<std::size_t>(end - in.data) : in.size;
        texts[d].assign(reinterpret_cast<const char*>(in.data), n);
        in.data += std::min(n + 1, in.size);
        in.size -= std::min(n + 1, in.size);
        devices[d].info_json = texts[d].data();
      }
      const kinmocap::StatusOr<kinmocap::NodeState> out = kinmocap::DecodeNodeState(msg);
      if (out.ok() && out->devices.size() > kinmocap::kRigMessageMaxDevices) __builtin_trap();
      break;
    }
    case 2: {
      kinmocap_msgs_msg_dds__NodeHealth_ msg;
      in.Fill(&msg, sizeof(msg));
      std::vector<kinmocap_msgs_msg_dds__DeviceHealth_> devices;
      FillSequence(in, &msg.devices, &devices, 10);
      const kinmocap::StatusOr<kinmocap::NodeHealth> out = kinmocap::DecodeNodeHealth(msg);
      if (out.ok()) {
        for (const kinmocap::DeviceHealthMessage& d : out->devices) {
          if (!std::isfinite(d.fps) || d.fps < 0) __builtin_trap();
        }
      }
      break;
    }
    case 3: {
      kinmocap_msgs_msg_dds__Control_ msg;
      in.Fill(&msg, sizeof(msg));
      std::vector<kinmocap_msgs_msg_dds__ChainDevice_> chain;
      FillSequence(in, &msg.chain, &chain, 10);
      const kinmocap::StatusOr<kinmocap::ChainControl> out = kinmocap::DecodeChainControl(msg);
      if (out.ok()) {
        int masters = 0;
        for (const kinmocap::RigDevicePlan& p : out->chain)
          masters += p.role == kinmocap::DeviceRole::kMaster;
        if (masters > 1 || out->chain.size() > kinmocap::kRigMessageMaxDevices) __builtin_trap();
      }
      break;
    }
    case 4: {
      kinmocap_msgs_msg_dds__ImuBatch_ msg;
      in.Fill(&msg, sizeof(msg));
      std::vector<kinmocap_msgs_msg_dds__ImuSample_> samples;
      FillSequence(in, &msg.samples, &samples, 255);
      std::string serial;
      const kinmocap::StatusOr<std::vector<kinmocap::LiveImuSample>> out =
          kinmocap::DecodeImuBatch(msg, &serial);
      if (out.ok()) {
        for (const kinmocap::LiveImuSample& s : *out) {
          if (!s.acc_mps2.allFinite() || !s.gyro_radps.allFinite()) __builtin_trap();
        }
      }
      break;
    }
    default: {
      kinmocap_msgs_msg_dds__FusedFrame_ msg;
      in.Fill(&msg, sizeof(msg));
      std::vector<kinmocap_msgs_msg_dds__FusedBody_> bodies;
      FillSequence(in, &msg.bodies, &bodies, 20);
      std::int64_t index = 0;
      const kinmocap::StatusOr<kinmocap::FusedFrame> out = kinmocap::DecodeFusedFrame(msg, &index);
      if (out.ok() && out->bodies.size() > kinmocap::kRigMessageMaxBodies) __builtin_trap();
      break;
    }
  }
  return 0;
}
