// File: vmc_sender.h
// -----------------------------------------------------------------------------
// The fused stream as VMC (Virtual Motion Capture protocol: OSC over UDP, the
// "performer -> marionette" direction, default port 39539; issue 16 item 4,
// docs/formats.md "VMC"): a LiveSink (sinks/live_sink.h) that drives one Unity
// humanoid avatar (VSeeFace, Warudo, VMC's own receivers, EVMC4U, ...) with one
// person's pose (kinematics/humanoid_pose.h), sent with liblo.
//
// Per fused frame, ONE OSC bundle (time tag "immediately"):
//   /VMC/Ext/Root/Pos ,sfffffff  "root", position 0 0 0, rotation 0 0 0 1 — the avatar's root stays at
//                                 Unity's origin (the rig's world origin) and Hips carries the position
//   /VMC/Ext/Bone/Pos ,sfffffff  x22: HumanBodyBones name, local position (m), local rotation (x y z w),
//                                 Unity's frame (metres, Y up, left-handed); Hips: the pelvis's position
//                                 in the world, the other bones their rest offsets (the person's own bone
//                                 lengths; receivers usually apply only their rotations)
//   /VMC/Ext/T ,f                 seconds since Begin (the sender's clock when the bundle is made: the spec's
//                                 "sender's relative time", mainly a sign of life)
//   /VMC/Ext/OK ,i                1 (loaded: bones are being sent)
// A frame without the selected person sends only /VMC/Ext/T and /VMC/Ext/OK 0 (the spec's "loaded" = 0:
// no bone data follows); the avatar keeps its last pose. The V2.5 form of OK (with VMC's own tracker
// calibration state and mode) is not sent: kinmocap has no such calibration, and receivers accept the
// one-argument form.
//
// Person: VmcSenderOptions::person_id, or by default the lowest person id in the frame. Each person has its
// own rest estimate (HumanoidRestEstimator: running means of their bone lengths) and previous pose.
//
// Threads: Offer never blocks: it pushes onto a small drop-oldest queue (BoundedQueue); the sender's own
// thread pops, computes the pose and sends. A frame dropped from the queue, offered after Stop, or whose
// send failed counts as dropped, so after Stop sent + dropped == offered. Send errors are counted and the
// first one logged; they never stop the sender (UDP: a receiver that is not running costs nothing, or an
// ICMP error on loopback).
//
// Address: any host liblo can resolve. A host other than loopback is allowed — the sender only sends, it
// opens no listening port — but the pose goes over the network unencrypted. One bundle is about 1.9 kB,
// more than one Ethernet frame: it travels as fragmented UDP, fine on a LAN (VMC receivers expect bundles).
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<VmcSender> vmc, VmcSender::Create({}));  // 127.0.0.1:39539
//   vmc->Begin(info);
//   vmc->Offer(frame);   // per fused frame, from the pipeline
//   vmc->Stop();         // sends what is queued, joins the thread
#pragma once

#include "kinmocap/kinematics/humanoid_pose.h"
#include "kinmocap/sinks/live_sink.h"
#include "kinmocap/util/bounded_queue.h"
#include "kinmocap/util/latency_window.h"
#include "kinmocap/util/status.h"

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace kinmocap {

inline constexpr std::uint16_t kVmcDefaultPort = 39539;

struct VmcSenderOptions {
  std::string host = "127.0.0.1";          // name or address of the receiver (not empty)
  std::uint16_t port = kVmcDefaultPort;    // not 0
  std::optional<std::uint32_t> person_id;  // the person to send; nullopt: the lowest id in each frame
  std::size_t queue_frames = 4;            // [1, 256]; drop-oldest
  std::size_t latency_window = 1024;       // the last this many Offer -> sent latencies give p50 / p99; >= 1
  HumanoidOptions humanoid;

  Status Check() const;
};

// What the sender did so far, beyond LiveSinkStats.
struct VmcSenderCounters {
  std::int64_t bundles_sent = 0;  // bundles handed to the socket (frames with and without a body)
  std::int64_t bodies_sent = 0;   // of which carried a body (OK 1)
  std::int64_t send_errors = 0;   // lo_send_bundle failures (those frames count as dropped)
};

class VmcSender final : public LiveSink {
 public:
  // Checks the options and prepares the address (liblo resolves the host when it first sends).
  static StatusOr<std::unique_ptr<VmcSender>> Create(const VmcSenderOptions& options);
  ~VmcSender() override;  // Stop()
  VmcSender(const VmcSender&) = delete;
  VmcSender& operator=(const VmcSender&) = delete;

  // Starts the sender's thread (once; a second call is ignored). Frames offered before Begin count as
  // dropped.
  void Begin(const LiveStreamInfo& info) override;
  void Offer(std::shared_ptr<const LiveFrame> frame) override;
  LiveSinkStats Stats() const override;
  VmcSenderCounters Counters() const;
  // Sends what is queued, then joins the thread. Idempotent; later Offers count as dropped.
  void Stop();

 private:
  struct Item {
    std::shared_ptr<const LiveFrame> frame;
    std::int64_t offered_us = 0;  // HostNowUs() in Offer
  };
  struct Person {
    HumanoidRestEstimator estimator;
    HumanoidPose pose;
    bool has_pose = false;
    std::int64_t last_frame = 0;  // the frame count when last sent (the oldest is forgotten first)
  };

  explicit VmcSender(const VmcSenderOptions& options, void* address);
  void Run();
  void Send(const Item& item);
  void RecordLatency(double ms);

  const VmcSenderOptions options_;
  void* address_;  // lo_address, used by the sender's thread only
  BoundedQueue<Item> queue_;
  Rigid3d world_from_master_color_;
  std::int64_t begin_us_ = 0;
  std::thread thread_;
  std::mutex lifecycle_mutex_;  // Begin / Stop
  std::atomic<bool> begun_{false};
  bool stopped_ = false;  // guarded by lifecycle_mutex_

  std::map<std::uint32_t, Person> people_;  // sender thread only
  std::int64_t frames_ = 0;                 // sender thread only

  std::atomic<std::int64_t> offered_{0};
  std::atomic<std::int64_t> refused_{0};  // offered before Begin or after Stop
  std::atomic<std::int64_t> sent_{0};
  std::atomic<std::int64_t> bodies_sent_{0};
  std::atomic<std::int64_t> send_errors_{0};
  LatencyWindow latency_;  // the last options_.latency_window
};

}  // namespace kinmocap
