#include "kinmocap/sinks/vmc_sender.h"

#include "kinmocap/util/statistics.h"

#include <algorithm>
#include <chrono>
#include <lo/lo.h>
#include <spdlog/spdlog.h>
#include <utility>

namespace kinmocap {
namespace {

constexpr std::size_t kMaxPeople = 8;  // rest estimates kept (the least recently sent is forgotten)

lo_address Address(void* address) { return static_cast<lo_address>(address); }

// One /VMC/Ext/Bone/Pos or /VMC/Ext/Root/Pos: name, position (m), rotation (x y z w), Unity's frame.
void AddTransform(lo_bundle bundle,
                  const char* path,
                  const char* name,
                  const Eigen::Vector3d& position_m,
                  const Eigen::Quaterniond& rotation) {
  lo_message message = lo_message_new();
  lo_message_add_string(message, name);
  lo_message_add_float(message, static_cast<float>(position_m.x()));
  lo_message_add_float(message, static_cast<float>(position_m.y()));
  lo_message_add_float(message, static_cast<float>(position_m.z()));
  lo_message_add_float(message, static_cast<float>(rotation.x()));
  lo_message_add_float(message, static_cast<float>(rotation.y()));
  lo_message_add_float(message, static_cast<float>(rotation.z()));
  lo_message_add_float(message, static_cast<float>(rotation.w()));
  lo_bundle_add_message(bundle, path, message);
}

}  // namespace

Status VmcSenderOptions::Check() const {
  if (host.empty()) return InvalidArgumentError("vmc: the host is empty");
  if (port == 0) return InvalidArgumentError("vmc: the port must not be 0");
  if (queue_frames < 1 || queue_frames > 256)
    return InvalidArgumentError("vmc: queue_frames must be in [1, 256]");
  if (latency_window < 1) return InvalidArgumentError("vmc: latency_window must be at least 1");
  return humanoid.Check().WithPrefix("vmc");
}

StatusOr<std::unique_ptr<VmcSender>> VmcSender::Create(const VmcSenderOptions& options) {
  KINMOCAP_RETURN_IF_ERROR(options.Check());
  const std::string port = std::to_string(options.port);
  lo_address address = lo_address_new(options.host.c_str(), port.c_str());
  if (address == nullptr) return InvalidArgumentError("vmc: cannot make an address for " + options.host);
  return std::unique_ptr<VmcSender>(new VmcSender(options, address));
}

VmcSender::VmcSender(const VmcSenderOptions& options, void* address)
    : options_(options), address_(address), queue_(options.queue_frames), latency_(options.latency_window) {}

VmcSender::~VmcSender() {
  Stop();
  lo_address_free(Address(address_));
}

void VmcSender::Begin(const LiveStreamInfo& info) {
  std::lock_guard<std::mutex> lock(lifecycle_mutex_);
  if (begun_.load() || stopped_) return;
  world_from_master_color_ = info.world_from_master_color;
  begin_us_ = HostNowUs();
  thread_ = std::thread([this] { Run(); });
  begun_.store(true);
}

void VmcSender::Offer(std::shared_ptr<const LiveFrame> frame) {
  offered_.fetch_add(1);
  if (!begun_.load() || frame == nullptr || !queue_.Push(Item{std::move(frame), HostNowUs()})) {
    refused_.fetch_add(1);
  }
}

void VmcSender::Stop() {
  std::lock_guard<std::mutex> lock(lifecycle_mutex_);
  if (stopped_) return;
  stopped_ = true;
  queue_.Close();
  if (thread_.joinable()) thread_.join();
}

void VmcSender::Run() {
  Item item;
  while (true) {
    const PopResult result = queue_.Pop(&item, std::chrono::milliseconds(200));
    if (result == PopResult::kClosed) break;
    if (result == PopResult::kTimeout) continue;
    Send(item);
    item = Item{};
  }
}

void VmcSender::Send(const Item& item) {
  const FusedFrame& fused = item.frame->fused;
  ++frames_;
  // The selected person.
  const FusedBody* body = nullptr;
  for (const FusedBody& candidate : fused.bodies) {
    if (options_.person_id ? candidate.person_id == *options_.person_id
                           : (body == nullptr || candidate.person_id < body->person_id)) {
      body = &candidate;
    }
  }
  const HumanoidJoints joints =
      body != nullptr ? HumanoidJointsInWorld(*body, world_from_master_color_) : HumanoidJoints{};
  if (body != nullptr && joints.confidence[Index(JointId::kPelvis)] == Confidence::kNone) body = nullptr;

  lo_bundle bundle = lo_bundle_new(LO_TT_IMMEDIATE);
  if (body != nullptr) {
    auto found = people_.find(body->person_id);
    if (found == people_.end()) {
      if (people_.size() >= kMaxPeople) {
        people_.erase(std::min_element(people_.begin(), people_.end(), [](const auto& a, const auto& b) {
          return a.second.last_frame < b.second.last_frame;
        }));
      }
      found = people_.emplace(body->person_id, Person{HumanoidRestEstimator(options_.humanoid), {}, false, 0})
                  .first;
    }
    Person& person = found->second;
    person.estimator.Add(joints);
    person.pose = ComputeHumanoidPose(
        joints, person.estimator.Rest(), options_.humanoid, person.has_pose ? &person.pose : nullptr);
    person.has_pose = true;
    person.last_frame = frames_;

    AddTransform(
        bundle, "/VMC/Ext/Root/Pos", "root", Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity());
    for (const HumanoidBoneDefinition& definition : HumanoidBones()) {
      const HumanoidBonePose& bone = person.pose.bones[Index(definition.bone)];
      const std::string name(definition.name);
      AddTransform(bundle,
                   "/VMC/Ext/Bone/Pos",
                   name.c_str(),
                   UnityFromWorldPoint(bone.local_position_mm),
                   UnityFromWorldRotation(bone.local_rotation));
    }
  }
  lo_message time = lo_message_new();
  lo_message_add_float(time, static_cast<float>((HostNowUs() - begin_us_) * 1e-6));
  lo_bundle_add_message(bundle, "/VMC/Ext/T", time);
  lo_message ok = lo_message_new();
  lo_message_add_int32(ok, body != nullptr ? 1 : 0);
  lo_bundle_add_message(bundle, "/VMC/Ext/OK", ok);

  const int result = lo_send_bundle(Address(address_), bundle);
  const std::int64_t sent_us = HostNowUs();
  lo_bundle_free_recursive(bundle);
  if (result < 0) {
    if (send_errors_.fetch_add(1) == 0) {
      const char* error = lo_address_errstr(Address(address_));
      spdlog::warn("vmc: sending to {}:{} failed: {} (counted as dropped; further errors are not logged)",
                   options_.host,
                   options_.port,
                   error != nullptr ? error : "unknown error");
    }
    return;
  }
  sent_.fetch_add(1);
  if (body != nullptr) bodies_sent_.fetch_add(1);
  RecordLatency(static_cast<double>(sent_us - item.offered_us) * 1e-3);
}

void VmcSender::RecordLatency(double ms) { latency_.Add(ms); }

LiveSinkStats VmcSender::Stats() const {
  LiveSinkStats stats;
  stats.name = "vmc " + options_.host + ":" + std::to_string(options_.port);
  stats.clients = 1;
  stats.offered = offered_.load();
  stats.sent = sent_.load();
  stats.dropped = queue_.dropped() + refused_.load() + send_errors_.load();
  const LatencyWindow::Summary latency = latency_.Summarize();
  stats.latency_p50_ms = latency.p50_ms;
  stats.latency_p99_ms = latency.p99_ms;
  return stats;
}

VmcSenderCounters VmcSender::Counters() const {
  VmcSenderCounters counters;
  counters.bundles_sent = sent_.load();
  counters.bodies_sent = bodies_sent_.load();
  counters.send_errors = send_errors_.load();
  return counters;
}

}  // namespace kinmocap
