// File: dds_fused_publisher.h
// -----------------------------------------------------------------------------
// The fused bodies on DDS: rt/kinmocap/<rig>/fused, one kinmocap_msgs FusedFrame_
// per fused frame (net/msg/kinmocap_msgs.idl, docs/formats.md "DDS messages";
// QoS: reliable, volatile, keep last 32), which any DDS participant of the rig's
// domain can read — another kinmocap, a small C program on Cyclone's API, or a
// ROS 2 node on rmw_cyclonedds subscribing to /kinmocap/<rig>/fused with the
// kinmocap_msgs package of net/msg/ros2 (ROS 2's name mapping; Debian 12 has no
// ROS 2 to try it with). Positions in the master colour camera's frame, mm, as
// fused.jsonl.
//
// A LiveSink (sinks/live_sink.h): Offer queues the frame (drop-oldest, counted)
// for the sender's thread, which writes it; Offer never blocks.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<DdsFusedPublisher> dds,
//   DdsFusedPublisher::Create(dds_options)); LiveOutputs outputs({dds.get()});
#pragma once

#include "kinmocap/net/dds_participant.h"
#include "kinmocap/sinks/live_sink.h"
#include "kinmocap/util/bounded_queue.h"
#include "kinmocap/util/latency_window.h"
#include "kinmocap/util/status.h"

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

namespace kinmocap {

class DdsFusedPublisher final : public LiveSink {
 public:
  // A participant of its own in options' domain (the rig's topics).
  static StatusOr<std::unique_ptr<DdsFusedPublisher>> Create(const DdsOptions& options,
                                                             std::size_t queue_frames = 32);
  ~DdsFusedPublisher() override;

  void Begin(const LiveStreamInfo& info) override;
  void Offer(std::shared_ptr<const LiveFrame> frame) override;
  LiveSinkStats Stats() const override;
  int readers() const;  // matched readers now
  void Stop();          // idempotent; what is queued is written first

 private:
  struct Item {
    std::shared_ptr<const LiveFrame> frame;
    std::int64_t offered_us = 0;
  };
  DdsFusedPublisher(std::unique_ptr<DdsParticipant> dds, dds_entity_t writer, std::size_t queue_frames);
  void Run();

  std::unique_ptr<DdsParticipant> dds_;
  dds_entity_t writer_ = 0;
  BoundedQueue<Item> queue_;
  LatencyWindow latency_{1024};
  std::thread thread_;
  std::atomic<bool> begun_{false}, stopped_{false};
  std::atomic<std::int64_t> offered_{0}, sent_{0}, errors_{0}, index_{0};
};

}  // namespace kinmocap
