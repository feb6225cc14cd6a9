#include "kinmocap/sinks/dds_fused_publisher.h"

#include "kinmocap/model/live_frame.h"
#include "kinmocap/net/rig_messages.h"

#include <chrono>

namespace kinmocap {

StatusOr<std::unique_ptr<DdsFusedPublisher>> DdsFusedPublisher::Create(const DdsOptions& options,
                                                                       std::size_t queue_frames) {
  if (queue_frames < 1) return InvalidArgumentError("DdsFusedPublisher: queue_frames must be at least 1");
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<DdsParticipant> dds, DdsParticipant::Create(options));
  KINMOCAP_ASSIGN_OR_RETURN(const dds_entity_t topic,
                            dds->Topic(&kinmocap_msgs_msg_dds__FusedFrame__desc, "fused"));
  dds_qos_t* qos = TopicQos(TopicKind::kFused);
  const dds_entity_t writer = dds_create_writer(dds->participant(), topic, qos, nullptr);
  dds_delete_qos(qos);
  if (writer < 0) return InternalError("DDS writer of fused: " + DdsError(writer));
  return std::unique_ptr<DdsFusedPublisher>(new DdsFusedPublisher(std::move(dds), writer, queue_frames));
}

DdsFusedPublisher::DdsFusedPublisher(std::unique_ptr<DdsParticipant> dds,
                                     dds_entity_t writer,
                                     std::size_t queue_frames)
    : dds_(std::move(dds)), writer_(writer), queue_(queue_frames) {}

DdsFusedPublisher::~DdsFusedPublisher() { Stop(); }

void DdsFusedPublisher::Begin(const LiveStreamInfo& /*info*/) {
  if (begun_.exchange(true)) return;
  thread_ = std::thread([this] { Run(); });
}

void DdsFusedPublisher::Offer(std::shared_ptr<const LiveFrame> frame) {
  offered_.fetch_add(1);
  if (!begun_.load() || stopped_.load() || frame == nullptr) {
    errors_.fetch_add(1);
    return;
  }
  queue_.Push(Item{std::move(frame), HostNowUs()});
}

void DdsFusedPublisher::Run() {
  FusedFrameStorage storage;
  Item item;
  while (queue_.Pop(&item, std::chrono::milliseconds(100)) != PopResult::kClosed) {
    if (item.frame == nullptr) continue;
    kinmocap_msgs_msg_dds__FusedFrame_ msg{};
    EncodeFusedFrame(item.frame->fused, index_.fetch_add(1), HostNowUs(), &storage, &msg);
    if (dds_write(writer_, &msg) < 0) {
      errors_.fetch_add(1);
      continue;
    }
    sent_.fetch_add(1);
    latency_.Add(static_cast<double>(HostNowUs() - item.offered_us) * 1e-3);
    item.frame.reset();
  }
}

void DdsFusedPublisher::Stop() {
  if (stopped_.exchange(true)) return;
  queue_.Close();
  if (thread_.joinable()) thread_.join();
}

int DdsFusedPublisher::readers() const {
  dds_publication_matched_status_t status{};
  if (dds_get_publication_matched_status(writer_, &status) < 0) return 0;
  return static_cast<int>(status.current_count);
}

LiveSinkStats DdsFusedPublisher::Stats() const {
  LiveSinkStats stats;
  stats.name = "dds " + RigTopicName(dds_->options().rig, "fused");
  stats.clients = readers();
  stats.offered = offered_.load();
  stats.sent = sent_.load();
  stats.dropped = queue_.dropped() + errors_.load();
  const LatencyWindow::Summary latency = latency_.Summarize();
  stats.latency_p50_ms = latency.p50_ms;
  stats.latency_p99_ms = latency.p99_ms;
  return stats;
}

}  // namespace kinmocap
