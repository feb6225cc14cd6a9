#include "kinmocap/net/dds_participant.h"

#include "kinmocap/util/check.h"

#include <cmath>
#include <map>
#include <stdexcept>

namespace kinmocap {
namespace {

bool ValidRigName(std::string_view rig) {
  if (rig.empty() || rig.size() > 32) return false;
  const auto alpha = [](char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z'); };
  if (!alpha(rig[0])) return false;
  for (char c : rig) {
    if (!alpha(c) && !(c >= '0' && c <= '9') && c != '_') return false;
  }
  return true;
}

bool ValidInterfaceName(std::string_view name) {
  if (name.empty() || name.size() > 15) return false;  // IFNAMSIZ - 1
  for (char c : name) {
    if (c == '<' || c == '>' || c == '&' || c == '"' || c == '\'' || c == ' ' || c == '/') return false;
  }
  return true;
}

// The domains this process made, by id, with the configuration each was made with: Cyclone allows one
// domain object per id in a process, so participants of one process share it.
struct DomainRegistry {
  std::mutex mutex;
  struct Entry {
    dds_entity_t domain = 0;
    std::string config;
    int users = 0;
  };
  std::map<int, Entry> domains;
};
DomainRegistry& Domains() {
  static DomainRegistry registry;
  return registry;
}

}  // namespace

void DdsOptions::Check() const {
  THROW_CHECK(ValidRigName(rig), "rig: '" + rig + "' is not a rig name ([A-Za-z][A-Za-z0-9_]{0,31})");
  THROW_CHECK(domain_id >= 0 && domain_id <= 230, "domain_id must be in [0, 230]");
  THROW_CHECK(network_interface.empty() || ValidInterfaceName(network_interface),
              "network_interface: '" + network_interface + "' is not an interface name");
  THROW_CHECK(std::isfinite(lease_s) && lease_s > 0.05 && lease_s <= 60.0, "lease_s must be in (0.05, 60] s");
  THROW_CHECK(max_participants >= 1 && max_participants <= 120, "max_participants must be in [1, 120]");
}

std::string RigTopicName(std::string_view rig, std::string_view topic) {
  return "rt/kinmocap/" + std::string(rig) + "/" + std::string(topic);
}

std::string CycloneConfigXml(const DdsOptions& options) {
  options.Check();
  const bool loopback = options.network_interface.empty();
  std::string xml = "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"";
  xml += loopback ? std::string("lo") : options.network_interface;
  xml += "\"/></Interfaces>";
  // Loopback has no multicast: discovery by unicast to the host's own participant indices.
  xml += loopback ? "<AllowMulticast>false</AllowMulticast>" : "<AllowMulticast>spdp</AllowMulticast>";
  xml += "</General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>";
  xml += std::to_string(options.max_participants);
  xml += "</MaxAutoParticipantIndex>";
  if (loopback) xml += "<Peers><Peer address=\"127.0.0.1\"/></Peers>";
  xml += "</Discovery></Domain></CycloneDDS>";
  return xml;
}

std::string DdsError(dds_return_t code) {
  const char* text = dds_strretcode(code);
  return text != nullptr ? std::string(text) : "DDS error " + std::to_string(code);
}

struct DdsParticipant::Topics {
  std::map<std::string, dds_entity_t> by_name;
};

StatusOr<std::unique_ptr<DdsParticipant>> DdsParticipant::Create(const DdsOptions& options) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    return InvalidArgumentError(e.what());
  }
  if (options.secure) {
    return UnimplementedError(
        "DDS Security (--secure) is not in this version of kinmocap: run the rig on loopback, or behind "
        "your own network isolation (docs/live.md \"Security\")");
  }
  if (!options.network_interface.empty()) {
    return FailedPreconditionError(
        "--interface " + options.network_interface +
        ": DDS beyond the loopback interface needs DDS Security, which this version of kinmocap does not "
        "have yet; the rig runs on one host's loopback (docs/live.md \"Security\")");
  }
  std::unique_ptr<DdsParticipant> dds(new DdsParticipant());
  dds->options_ = options;
  dds->topics_ = std::make_unique<Topics>();
  const std::string config = CycloneConfigXml(options);
  {
    DomainRegistry& registry = Domains();
    std::lock_guard<std::mutex> lock(registry.mutex);
    DomainRegistry::Entry& entry = registry.domains[options.domain_id];
    if (entry.users > 0 && entry.config != config) {
      return FailedPreconditionError("DDS domain " + std::to_string(options.domain_id) +
                                     " is already in use in this process with other settings");
    }
    if (entry.users == 0) {
      const dds_entity_t domain =
          dds_create_domain(static_cast<dds_domainid_t>(options.domain_id), config.c_str());
      if (domain < 0) {
        registry.domains.erase(options.domain_id);
        return UnavailableError("DDS domain " + std::to_string(options.domain_id) +
                                " cannot be made: " + DdsError(domain));
      }
      entry.domain = domain;
      entry.config = config;
      dds->domain_ = domain;
    }
    ++entry.users;
  }
  dds_qos_t* qos = dds_create_qos();
  // The participant's lease (Cyclone takes it from the participant's liveliness): how long a killed or
  // paused node's entities stay alive for the others.
  dds_qset_liveliness(
      qos, DDS_LIVELINESS_AUTOMATIC, static_cast<dds_duration_t>(std::llround(options.lease_s * 1e9)));
  dds->participant_ = dds_create_participant(static_cast<dds_domainid_t>(options.domain_id), qos, nullptr);
  dds_delete_qos(qos);
  if (dds->participant_ < 0) {
    const dds_return_t code = dds->participant_;
    dds->participant_ = 0;
    return UnavailableError("DDS participant in domain " + std::to_string(options.domain_id) +
                            " cannot be made: " + DdsError(code));
  }
  return dds;
}

DdsParticipant::~DdsParticipant() {
  if (participant_ > 0) dds_delete(participant_);
  DomainRegistry& registry = Domains();
  std::lock_guard<std::mutex> lock(registry.mutex);
  auto it = registry.domains.find(options_.domain_id);
  if (it != registry.domains.end() && --it->second.users == 0) {
    dds_delete(it->second.domain);
    registry.domains.erase(it);
  }
}

StatusOr<dds_entity_t> DdsParticipant::Topic(const dds_topic_descriptor_t* type, std::string_view name) {
  const std::string full = RigTopicName(options_.rig, name);
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = topics_->by_name.find(full);
  if (it != topics_->by_name.end()) return it->second;
  const dds_entity_t topic = dds_create_topic(participant_, type, full.c_str(), nullptr, nullptr);
  if (topic < 0) return InternalError("DDS topic " + full + " cannot be made: " + DdsError(topic));
  topics_->by_name.emplace(full, topic);
  return topic;
}

dds_qos_t* TopicQos(TopicKind kind) {
  dds_qos_t* qos = dds_create_qos();
  const dds_duration_t block = DDS_MSECS(100);
  switch (kind) {
    case TopicKind::kNodeState:
    case TopicKind::kControl:
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, block);
      dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
      break;
    case TopicKind::kBodyFrames:
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, block);
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 64);
      break;
    case TopicKind::kImu:
      dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 8);
      break;
    case TopicKind::kClock:
      dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
      break;
    case TopicKind::kHealth:
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, block);
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 4);
      break;
    case TopicKind::kFused:
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, block);
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 32);
      break;
  }
  return qos;
}

}  // namespace kinmocap
