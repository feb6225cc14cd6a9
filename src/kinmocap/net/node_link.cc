#include "kinmocap/net/node_link.h"

#include "kinmocap/model/live_frame.h"
#include "kinmocap/net/dds_take.h"

#include <unistd.h>

namespace kinmocap {
namespace {

bool ValidNodeName(const std::string& name) {
  if (name.empty() || name.size() > kRigMessageNameBytes) return false;
  for (char c : name) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
                    c == '.' || c == '-';
    if (!ok) return false;
  }
  return true;
}

StatusOr<dds_entity_t> MakeWriter(DdsParticipant& dds,
                                  const dds_topic_descriptor_t* type,
                                  const char* name,
                                  TopicKind kind) {
  KINMOCAP_ASSIGN_OR_RETURN(const dds_entity_t topic, dds.Topic(type, name));
  dds_qos_t* qos = TopicQos(kind);
  const dds_entity_t writer = dds_create_writer(dds.participant(), topic, qos, nullptr);
  dds_delete_qos(qos);
  if (writer < 0) return InternalError(std::string("DDS writer of ") + name + ": " + DdsError(writer));
  return writer;
}

Status Written(dds_return_t result, const char* what) {
  if (result < 0)
    return UnavailableError(std::string("DDS: ") + what + " not published: " + DdsError(result));
  return Status::Ok();
}

}  // namespace

StatusOr<std::unique_ptr<NodeLink>> NodeLink::Create(const DdsOptions& options, const std::string& node) {
  if (!ValidNodeName(node)) {
    return InvalidArgumentError("node name '" + node + "': 1 to 64 characters of A-Z a-z 0-9 _ . -");
  }
  std::unique_ptr<NodeLink> link(new NodeLink());
  KINMOCAP_ASSIGN_OR_RETURN(link->dds_, DdsParticipant::Create(options));
  link->node_ = node;
  link->boot_id_ = (HostNowUs() << 8) ^ static_cast<std::int64_t>(::getpid());
  DdsParticipant& dds = *link->dds_;
  KINMOCAP_ASSIGN_OR_RETURN(
      link->state_writer_,
      MakeWriter(dds, &kinmocap_msgs_msg_dds__NodeState__desc, "nodes", TopicKind::kNodeState));
  KINMOCAP_ASSIGN_OR_RETURN(
      link->frame_writer_,
      MakeWriter(dds, &kinmocap_msgs_msg_dds__BodyFrame__desc, "body_frames", TopicKind::kBodyFrames));
  KINMOCAP_ASSIGN_OR_RETURN(link->imu_writer_,
                            MakeWriter(dds, &kinmocap_msgs_msg_dds__ImuBatch__desc, "imu", TopicKind::kImu));
  KINMOCAP_ASSIGN_OR_RETURN(
      link->health_writer_,
      MakeWriter(dds, &kinmocap_msgs_msg_dds__NodeHealth__desc, "health", TopicKind::kHealth));
  KINMOCAP_ASSIGN_OR_RETURN(const dds_entity_t control_topic,
                            dds.Topic(&kinmocap_msgs_msg_dds__Control__desc, "control"));
  dds_qos_t* qos = TopicQos(TopicKind::kControl);
  link->control_reader_ = dds_create_reader(dds.participant(), control_topic, qos, nullptr);
  dds_delete_qos(qos);
  if (link->control_reader_ < 0) {
    return InternalError("DDS reader of control: " + DdsError(link->control_reader_));
  }
  KINMOCAP_ASSIGN_OR_RETURN(const dds_entity_t clock_topic,
                            dds.Topic(&kinmocap_msgs_msg_dds__Clock__desc, "clock"));
  qos = TopicQos(TopicKind::kClock);
  // A listener takes each probe as it arrives, so its arrival time is the node's receive time.
  dds_listener_t* listener = dds_create_listener(link.get());
  dds_lset_data_available(listener, &NodeLink::OnClock);
  link->clock_reader_ = dds_create_reader(dds.participant(), clock_topic, qos, listener);
  dds_delete_listener(listener);
  dds_delete_qos(qos);
  if (link->clock_reader_ < 0) return InternalError("DDS reader of clock: " + DdsError(link->clock_reader_));
  return link;
}

NodeLink::~NodeLink() {
  // First (before the members the clock listener uses): deleting the participant stops its listeners, and
  // unregisters the node's instance, so the server sees it gone at once.
  dds_.reset();
}

void NodeLink::OnClock(dds_entity_t /*reader*/, void* arg) { static_cast<NodeLink*>(arg)->TakeClock(); }

Status NodeLink::PublishState(const NodeState& state) {
  NodeState copy = state;
  copy.node = node_;
  copy.boot_id = boot_id_;
  copy.host_now_us = HostNowUs();
  NodeStateStorage storage;
  kinmocap_msgs_msg_dds__NodeState_ msg{};
  EncodeNodeState(copy, &storage, &msg);
  return Written(dds_write(state_writer_, &msg), "node state");
}

Status NodeLink::PublishFrame(BodyFrameMessage message) {
  message.node = node_;
  message.publish_host_us = HostNowUs();
  BodyFrameStorage storage;
  kinmocap_msgs_msg_dds__BodyFrame_ msg{};
  EncodeBodyFrame(message, &storage, &msg);
  return Written(dds_write(frame_writer_, &msg), "body frame");
}

Status NodeLink::PublishImu(const std::string& serial, const std::vector<LiveImuSample>& samples) {
  ImuBatchStorage storage;
  kinmocap_msgs_msg_dds__ImuBatch_ msg{};
  EncodeImuBatch(node_, serial, samples, &storage, &msg);
  return Written(dds_write(imu_writer_, &msg), "IMU batch");
}

void NodeLink::TakeClock() {
  internal::TakeAll(clock_reader_, [&](void* sample, const dds_sample_info_t& info) {
    const std::int64_t received = HostNowUs();
    if (!info.valid_data) return;
    const auto& msg = *static_cast<const kinmocap_msgs_msg_dds__Clock_*>(sample);
    if (msg.version == kRigMessageVersion && msg.server_host_us > 0) {
      std::lock_guard<std::mutex> lock(probe_mutex_);
      probe_server_us_ = msg.server_host_us;
      probe_received_us_ = received;
    } else {
      ++bad_messages_;
    }
  });
}

Status NodeLink::PublishHealth(const NodeHealth& health) {
  NodeHealth copy = health;
  copy.node = node_;
  copy.boot_id = boot_id_;
  {
    std::lock_guard<std::mutex> lock(probe_mutex_);
    copy.echo_server_host_us = probe_server_us_;
    copy.echo_received_host_us = probe_received_us_;
  }
  copy.host_now_us = HostNowUs();
  NodeHealthStorage storage;
  kinmocap_msgs_msg_dds__NodeHealth_ msg{};
  EncodeNodeHealth(copy, &storage, &msg);
  return Written(dds_write(health_writer_, &msg), "node health");
}

std::optional<ChainControl> NodeLink::TakeControl() {
  std::optional<ChainControl> newest;
  internal::TakeAll(control_reader_, [&](void* sample, const dds_sample_info_t& info) {
    if (!info.valid_data) return;
    StatusOr<ChainControl> control =
        DecodeChainControl(*static_cast<const kinmocap_msgs_msg_dds__Control_*>(sample));
    if (control.ok()) {
      newest = std::move(*control);
    } else {
      ++bad_messages_;
    }
  });
  return newest;
}

int NodeLink::MatchedServers() const {
  dds_publication_matched_status_t status{};
  if (dds_get_publication_matched_status(frame_writer_, &status) < 0) return 0;
  return static_cast<int>(status.current_count);
}

}  // namespace kinmocap
