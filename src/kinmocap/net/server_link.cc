#include "kinmocap/net/server_link.h"

#include "kinmocap/model/live_frame.h"
#include "kinmocap/net/dds_take.h"

#include <cstring>
#include <unistd.h>

namespace kinmocap {
namespace {

StatusOr<dds_entity_t> MakeReader(DdsParticipant& dds,
                                  const dds_topic_descriptor_t* type,
                                  const char* name,
                                  TopicKind kind) {
  KINMOCAP_ASSIGN_OR_RETURN(const dds_entity_t topic, dds.Topic(type, name));
  dds_qos_t* qos = TopicQos(kind);
  const dds_entity_t reader = dds_create_reader(dds.participant(), topic, qos, nullptr);
  dds_delete_qos(qos);
  if (reader < 0) return InternalError(std::string("DDS reader of ") + name + ": " + DdsError(reader));
  return reader;
}

}  // namespace

void ServerLink::Received::clear() {
  states.clear();
  lost_nodes.clear();
  frames.clear();
  imu.clear();
  health.clear();
  health_received_us.clear();
  bad.clear();
}

StatusOr<std::unique_ptr<ServerLink>> ServerLink::Create(const DdsOptions& options) {
  std::unique_ptr<ServerLink> link(new ServerLink());
  KINMOCAP_ASSIGN_OR_RETURN(link->dds_, DdsParticipant::Create(options));
  link->boot_id_ = (HostNowUs() << 8) ^ static_cast<std::int64_t>(::getpid());
  DdsParticipant& dds = *link->dds_;
  KINMOCAP_ASSIGN_OR_RETURN(const dds_entity_t control_topic,
                            dds.Topic(&kinmocap_msgs_msg_dds__Control__desc, "control"));
  dds_qos_t* qos = TopicQos(TopicKind::kControl);
  link->control_writer_ = dds_create_writer(dds.participant(), control_topic, qos, nullptr);
  dds_delete_qos(qos);
  if (link->control_writer_ < 0)
    return InternalError("DDS writer of control: " + DdsError(link->control_writer_));
  KINMOCAP_ASSIGN_OR_RETURN(const dds_entity_t clock_topic,
                            dds.Topic(&kinmocap_msgs_msg_dds__Clock__desc, "clock"));
  qos = TopicQos(TopicKind::kClock);
  link->clock_writer_ = dds_create_writer(dds.participant(), clock_topic, qos, nullptr);
  dds_delete_qos(qos);
  if (link->clock_writer_ < 0) return InternalError("DDS writer of clock: " + DdsError(link->clock_writer_));
  KINMOCAP_ASSIGN_OR_RETURN(
      link->state_reader_,
      MakeReader(dds, &kinmocap_msgs_msg_dds__NodeState__desc, "nodes", TopicKind::kNodeState));
  KINMOCAP_ASSIGN_OR_RETURN(
      link->frame_reader_,
      MakeReader(dds, &kinmocap_msgs_msg_dds__BodyFrame__desc, "body_frames", TopicKind::kBodyFrames));
  KINMOCAP_ASSIGN_OR_RETURN(link->imu_reader_,
                            MakeReader(dds, &kinmocap_msgs_msg_dds__ImuBatch__desc, "imu", TopicKind::kImu));
  KINMOCAP_ASSIGN_OR_RETURN(
      link->health_reader_,
      MakeReader(dds, &kinmocap_msgs_msg_dds__NodeHealth__desc, "health", TopicKind::kHealth));
  link->waitset_ = dds_create_waitset(dds.participant());
  if (link->waitset_ < 0) return InternalError("DDS waitset: " + DdsError(link->waitset_));
  for (dds_entity_t reader :
       {link->state_reader_, link->frame_reader_, link->imu_reader_, link->health_reader_}) {
    const dds_entity_t condition = dds_create_readcondition(reader, DDS_ANY_STATE);
    if (condition < 0) return InternalError("DDS read condition: " + DdsError(condition));
    const dds_return_t attached = dds_waitset_attach(link->waitset_, condition, reader);
    if (attached < 0) return InternalError("DDS waitset: " + DdsError(attached));
  }
  return link;
}

ServerLink::~ServerLink() = default;  // the participant deletes its entities

Status ServerLink::PublishControl(const ChainControl& control) {
  ChainControl copy = control;
  copy.server_boot_id = boot_id_;
  ChainControlStorage storage;
  kinmocap_msgs_msg_dds__Control_ msg{};
  EncodeChainControl(copy, &storage, &msg);
  const dds_return_t result = dds_write(control_writer_, &msg);
  if (result < 0) return UnavailableError("DDS: control not published: " + DdsError(result));
  return Status::Ok();
}

Status ServerLink::PublishClockProbe() {
  kinmocap_msgs_msg_dds__Clock_ msg{};
  msg.version = kRigMessageVersion;
  msg.server_boot_id = boot_id_;
  msg.server_host_us = HostNowUs();
  const dds_return_t result = dds_write(clock_writer_, &msg);
  if (result < 0) return UnavailableError("DDS: clock probe not published: " + DdsError(result));
  return Status::Ok();
}

void ServerLink::Poll(std::chrono::milliseconds timeout, Received* out) {
  dds_attach_t triggered[4];
  (void)dds_waitset_wait(waitset_, triggered, 4, DDS_MSECS(timeout.count()));
  TakeStates(out);
  TakeFrames(out);
  TakeImu(out);
  TakeHealth(out);
}

void ServerLink::TakeStates(Received* out) {
  internal::TakeAll(state_reader_, [&](void* sample, const dds_sample_info_t& info) {
    const auto& msg = *static_cast<const kinmocap_msgs_msg_dds__NodeState_*>(sample);
    if (!info.valid_data) {
      if (info.instance_state != DDS_IST_ALIVE) {
        // The key (the node's name) is filled in an invalid sample.
        const char* end = static_cast<const char*>(std::memchr(msg.node, '\0', sizeof(msg.node)));
        if (end != nullptr && end != msg.node) out->lost_nodes.emplace_back(msg.node, end);
      }
      return;
    }
    StatusOr<NodeState> state = DecodeNodeState(msg);
    if (!state.ok()) {
      ++stats_.bad;
      out->bad.push_back(state.status().message());
      return;
    }
    ++stats_.states;
    out->states.push_back(std::move(*state));
  });
}

void ServerLink::TakeFrames(Received* out) {
  internal::TakeAll(frame_reader_, [&](void* sample, const dds_sample_info_t& info) {
    if (!info.valid_data) return;
    StatusOr<BodyFrameMessage> frame =
        DecodeBodyFrame(*static_cast<const kinmocap_msgs_msg_dds__BodyFrame_*>(sample));
    if (!frame.ok()) {
      ++stats_.bad;
      out->bad.push_back(frame.status().message());
      return;
    }
    ++stats_.frames;
    out->frames.push_back(std::move(*frame));
  });
}

void ServerLink::TakeImu(Received* out) {
  internal::TakeAll(imu_reader_, [&](void* sample, const dds_sample_info_t& info) {
    if (!info.valid_data) return;
    std::string serial;
    StatusOr<std::vector<LiveImuSample>> samples =
        DecodeImuBatch(*static_cast<const kinmocap_msgs_msg_dds__ImuBatch_*>(sample), &serial);
    if (!samples.ok()) {
      ++stats_.bad;
      out->bad.push_back(samples.status().message());
      return;
    }
    ++stats_.imu_batches;
    out->imu.emplace_back(std::move(serial), std::move(*samples));
  });
}

void ServerLink::TakeHealth(Received* out) {
  internal::TakeAll(health_reader_, [&](void* sample, const dds_sample_info_t& info) {
    if (!info.valid_data) return;
    StatusOr<NodeHealth> health =
        DecodeNodeHealth(*static_cast<const kinmocap_msgs_msg_dds__NodeHealth_*>(sample));
    if (!health.ok()) {
      ++stats_.bad;
      out->bad.push_back(health.status().message());
      return;
    }
    ++stats_.health;
    out->health.push_back(std::move(*health));
    out->health_received_us.push_back(HostNowUs());
  });
}

}  // namespace kinmocap
