// File: dds_participant.h
// -----------------------------------------------------------------------------
// The DDS transport of a rig spread over several PCs (docs/live.md "A rig over
// several PCs"): one Eclipse Cyclone DDS participant per process (capture node,
// fusion server, or a test's reader) in the rig's domain, through Cyclone's C
// API (DDS 1.4, DDSI-RTPS 2.3 as Cyclone DDS 0.10 implements them).
//
// Rig name -> DDS: every topic of a rig is rt/kinmocap/<rig>/<name>, as ROS 2
// names topic /kinmocap/<rig>/<name> on DDS, so two rigs on one network (or one
// machine) never mix even in the same domain; the domain id (--domain) separates
// further. The rig name is a ROS 2 name token: [A-Za-z][A-Za-z0-9_]{0,31}.
//
// Network: by default DDS runs on the loopback interface only (Cyclone's
// General/Interfaces, multicast off, unicast discovery of the host's own
// participants): nothing leaves the machine. `network_interface` names another
// interface (discovery by multicast there), which kinmocap only allows together
// with DDS Security (`secure`).
//
// Security (`secure`, docs/live.md "Security"): DDS Security's builtin plugins
// (net/rig_keys.h), loaded by Cyclone from KINMOCAP_DDS_SECURITY_DIR, with this
// participant's identity (`identity`) from the rig's keys folder (`keys`, made by
// `kinmocap rig-keys`): only participants with a certificate of the rig's CA
// are matched, payloads are encrypted, and each identity may use only its
// role's topics.
//
// Liveliness: the participant's lease (lease_s, default 0.5 s; Cyclone's default
// is 10 s) is how long a silent participant (killed, paused) still counts as
// alive, so a server sees a lost node within the lease plus one announcement.
// Cyclone announces a participant (SPDP) well within its lease.
//
// Participants per host: on loopback Cyclone gives each participant a port pair
// by participant index and discovers peers by probing indices 0..N; N is 9 by
// default (MaxAutoParticipantIndex), raised here to max_participants (40): a
// 16-device rig on 8 nodes, a server and readers fits.
//
// Example:
//   DdsOptions options;  options.rig = "lab";
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<DdsParticipant> dds, DdsParticipant::Create(options));
//   dds_entity_t topic = dds->Topic(&kinmocap_msgs_msg_dds__BodyFrame__desc, "body_frames");
#pragma once

#include "kinmocap/util/status.h"

#include <dds/dds.h>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

namespace kinmocap {

struct DdsOptions {
  std::string rig = "rig";        // [A-Za-z][A-Za-z0-9_]{0,31}
  int domain_id = 0;              // 0..230 (DDSI's port mapping)
  std::string network_interface;  // empty or "lo": loopback only; else an interface name (requires secure)
  bool secure = false;            // DDS Security (requires keys and identity)
  std::string keys;               // secure: the rig's keys folder (net/rig_keys.h)
  std::string identity;           // secure: this participant's identity in it
  double lease_s = 0.5;           // participant lease, s: > 0.05, <= 60
  int max_participants = 40;      // per host on loopback (Cyclone's MaxAutoParticipantIndex): 1..120

  void Check() const;  // throws std::invalid_argument naming the field
};

// A rig's name: [A-Za-z][A-Za-z0-9_]{0,31} (a ROS 2 name token).
bool ValidRigName(std::string_view rig);

// "rt/kinmocap/<rig>/<topic>".
std::string RigTopicName(std::string_view rig, std::string_view topic);

// Cyclone DDS's XML configuration for `options` (what CYCLONEDDS_URI would hold), documented in
// docs/live.md.
std::string CycloneConfigXml(const DdsOptions& options);

// One participant in the rig's domain, and the entities made from it (deleted with it).
class DdsParticipant {
 public:
  // Errors: options not allowed (Check), keys missing, of another rig or identity, or expired
  // (CheckRigSecurityFiles), the domain cannot be made (another configuration of the same domain id in
  // this process), Cyclone's own errors (named).
  static StatusOr<std::unique_ptr<DdsParticipant>> Create(const DdsOptions& options);
  ~DdsParticipant();
  DdsParticipant(const DdsParticipant&) = delete;
  DdsParticipant& operator=(const DdsParticipant&) = delete;

  const DdsOptions& options() const { return options_; }
  dds_entity_t participant() const { return participant_; }

  // The rig's topic `name` (RigTopicName) of a type; made once per name. Errors name the topic.
  StatusOr<dds_entity_t> Topic(const dds_topic_descriptor_t* type, std::string_view name);

 private:
  DdsParticipant() = default;
  DdsOptions options_;
  dds_entity_t domain_ = 0;  // the domain this participant made (0: it existed)
  bool registered_ = false;  // counted as a user of its domain (DomainRegistry)
  dds_entity_t participant_ = 0;
  std::mutex mutex_;
  struct Topics;
  std::unique_ptr<Topics> topics_;
};

// A Cyclone return code as text, e.g. "DDS_RETCODE_PRECONDITION_NOT_MET".
std::string DdsError(dds_return_t code);

// The QoS of each kind of topic (docs/live.md "DDS topics and QoS"); the caller deletes it (dds_delete_qos).
enum class TopicKind {
  kNodeState,   // reliable, transient-local, keep last 1 per node (key)
  kControl,     // reliable, transient-local, keep last 1
  kBodyFrames,  // reliable, volatile, keep last 64 (a slow reader loses the oldest; the writer never blocks)
  kImu,         // best effort, volatile, keep last 8
  kHealth,      // reliable, volatile, keep last 4
  kFused,       // reliable, volatile, keep last 32
  kClock,       // best effort, volatile, keep last 1
};
dds_qos_t* TopicQos(TopicKind kind);

}  // namespace kinmocap
