#include "kinmocap/net/dds_participant.h"

#include "kinmocap/net/rig_keys.h"
#include "kinmocap/util/check.h"

#include <cmath>
#include <ctime>
#include <filesystem>
#include <map>
#include <stdexcept>

namespace kinmocap {

bool ValidRigName(std::string_view rig) {
  if (rig.empty() || rig.size() > 32) return false;
  const auto alpha = [](char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z'); };
  if (!alpha(rig[0])) return false;
  for (char c : rig) {
    if (!alpha(c) && !(c >= '0' && c <= '9') && c != '_') return false;
  }
  return true;
}

namespace {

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
    std::string security;  // the participants' keys and identity; empty: open
    int users = 0;
  };
  std::map<int, Entry> domains;
};
DomainRegistry& Domains() {
  static DomainRegistry registry;
  return registry;
}

// DDS Security's builtin plugins (Cyclone's libdds_security_*), and the participant's documents, as the
// participant QoS properties of DDS Security 1.1 section 9.3.1 / 9.4.1.
void SetSecurityProperties(const RigSecurityFiles& files, dds_qos_t* qos) {
  const std::string plugins = KINMOCAP_DDS_SECURITY_DIR;
  dds_qset_prop(qos, "dds.sec.auth.library.path", (plugins + "/libdds_security_auth.so").c_str());
  dds_qset_prop(qos, "dds.sec.auth.library.init", "init_authentication");
  dds_qset_prop(qos, "dds.sec.auth.library.finalize", "finalize_authentication");
  dds_qset_prop(qos, "dds.sec.crypto.library.path", (plugins + "/libdds_security_crypto.so").c_str());
  dds_qset_prop(qos, "dds.sec.crypto.library.init", "init_crypto");
  dds_qset_prop(qos, "dds.sec.crypto.library.finalize", "finalize_crypto");
  dds_qset_prop(qos, "dds.sec.access.library.path", (plugins + "/libdds_security_ac.so").c_str());
  dds_qset_prop(qos, "dds.sec.access.library.init", "init_access_control");
  dds_qset_prop(qos, "dds.sec.access.library.finalize", "finalize_access_control");
  const auto uri = [](const std::filesystem::path& path) {
    return "file:" + std::filesystem::absolute(path).lexically_normal().string();
  };
  dds_qset_prop(qos, "dds.sec.auth.identity_ca", uri(files.identity_ca).c_str());
  dds_qset_prop(qos, "dds.sec.auth.identity_certificate", uri(files.identity_certificate).c_str());
  dds_qset_prop(qos, "dds.sec.auth.private_key", uri(files.private_key).c_str());
  dds_qset_prop(qos, "dds.sec.access.permissions_ca", uri(files.permissions_ca).c_str());
  dds_qset_prop(qos, "dds.sec.access.governance", uri(files.governance).c_str());
  dds_qset_prop(qos, "dds.sec.access.permissions", uri(files.permissions).c_str());
}

}  // namespace

void DdsOptions::Check() const {
  THROW_CHECK(ValidRigName(rig), "rig: '" + rig + "' is not a rig name ([A-Za-z][A-Za-z0-9_]{0,31})");
  THROW_CHECK(domain_id >= 0 && domain_id <= 230, "domain_id must be in [0, 230]");
  THROW_CHECK(network_interface.empty() || ValidInterfaceName(network_interface),
              "network_interface: '" + network_interface + "' is not an interface name");
  THROW_CHECK(secure || network_interface.empty() || network_interface == "lo",
              "network_interface: DDS beyond the loopback interface needs DDS Security (secure, with the "
              "rig's keys)");
  THROW_CHECK(!secure || (!keys.empty() && !identity.empty()),
              "secure: DDS Security needs the rig's keys folder (keys) and this participant's identity");
  THROW_CHECK(std::isfinite(lease_s) && lease_s > 0.05 && lease_s <= 60.0, "lease_s must be in (0.05, 60] s");
  THROW_CHECK(max_participants >= 1 && max_participants <= 120, "max_participants must be in [1, 120]");
}

std::string RigTopicName(std::string_view rig, std::string_view topic) {
  return "rt/kinmocap/" + std::string(rig) + "/" + std::string(topic);
}

std::string CycloneConfigXml(const DdsOptions& options) {
  options.Check();
  const bool loopback = options.network_interface.empty() || options.network_interface == "lo";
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
  std::string message = text != nullptr ? std::string(text) : "DDS error " + std::to_string(code);
  if (code == DDS_RETCODE_NOT_ALLOWED_BY_SECURITY) {
    message += " (the permissions of this identity do not grant it: the right --identity, keys of this rig?)";
  }
  return message;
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
  RigSecurityFiles security_files;
  if (options.secure) {
    security_files = RigSecurityFilesOf(options.keys, options.identity);
    KINMOCAP_RETURN_IF_ERROR(
        CheckRigSecurityFiles(security_files, options.rig, options.identity, std::time(nullptr)));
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
    // Cyclone DDS 0.10 checks the access control of every participant of a domain in one process against
    // one participant's permissions (found by trying: the second identity's writers were refused). So a
    // process holds one security identity per domain, which kinmocap's commands never exceed.
    const std::string security = options.secure ? options.keys + "\n" + options.identity : std::string();
    if (entry.users > 0 && entry.security != security) {
      return FailedPreconditionError(
          "DDS domain " + std::to_string(options.domain_id) + " is already used in this process " +
          (entry.security.empty() ? std::string("without DDS Security") : "by another security identity") +
          ": one process holds one identity per domain (Cyclone DDS applies one participant's permissions "
          "to the domain's entities in a process)");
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
      entry.security = security;
      dds->domain_ = domain;
    }
    ++entry.users;
    dds->registered_ = true;
  }
  dds_qos_t* qos = dds_create_qos();
  // The participant's lease (Cyclone takes it from the participant's liveliness): how long a killed or
  // paused node's entities stay alive for the others.
  dds_qset_liveliness(
      qos, DDS_LIVELINESS_AUTOMATIC, static_cast<dds_duration_t>(std::llround(options.lease_s * 1e9)));
  if (options.secure) SetSecurityProperties(security_files, qos);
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
  if (!registered_) return;  // refused before it used the domain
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
  struct Qos {
    TopicKind kind;
    bool reliable;
    bool transient_local;
    int depth;  // keep last
  };
  // docs/live.md "DDS topics and QoS" gives the reasons.
  static constexpr Qos kTable[] = {
      {TopicKind::kNodeState, true, true, 1},
      {TopicKind::kControl, true, true, 1},
      {TopicKind::kBodyFrames, true, false, 64},
      {TopicKind::kImu, false, false, 8},
      {TopicKind::kHealth, true, false, 4},
      {TopicKind::kFused, true, false, 32},
      {TopicKind::kClock, false, false, 1},
  };
  dds_qos_t* qos = dds_create_qos();
  for (const Qos& q : kTable) {
    if (q.kind != kind) continue;
    // Reliable with a max_blocking_time of 100 ms (a keep-last writer replaces its oldest sample, never
    // waits).
    dds_qset_reliability(qos,
                         q.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                         q.reliable ? DDS_MSECS(100) : 0);
    dds_qset_durability(qos, q.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
    dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, q.depth);
  }
  return qos;
}

}  // namespace kinmocap
