// The node's and the server's DDS links in one process (two participants on loopback, a rig name of this test
// run's own so that parallel tests never mix): durable announcements for a late server, body frames as sent,
// the durable start barrier for a late node, a node that leaves, bad messages counted, rigs kept apart.
#include "kinmocap/net/node_link.h"
#include "kinmocap/net/server_link.h"

#include <chrono>
#include <functional>
#include <gtest/gtest.h>
#include <string>
#include <thread>
#include <unistd.h>

namespace kinmocap {
namespace {

DdsOptions TestOptions(const std::string& suffix) {
  DdsOptions options;
  options.rig = "test" + std::to_string(::getpid()) + suffix;
  return options;
}

// Polls `server` until `done(received so far)` or `seconds` pass.
bool PollUntil(ServerLink* server,
               ServerLink::Received* received,
               const std::function<bool(const ServerLink::Received&)>& done,
               double seconds = 10.0) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    server->Poll(std::chrono::milliseconds(50), received);
    if (done(*received)) return true;
  }
  return false;
}

NodeState Waiting() {
  NodeState state;
  state.state = "waiting";
  NodeDevice& d = state.devices.emplace_back();
  d.serial = "SIM000000001";
  d.sync_in = true;
  d.info.serial = d.serial;
  d.info.role = DeviceRole::kSubordinate;
  return state;
}

TEST(DdsLinkTest, OptionsAreChecked) {
  DdsOptions options;
  options.rig = "1rig";
  EXPECT_FALSE(DdsParticipant::Create(options).ok());
  options.rig = "lab";
  options.network_interface = "eth0";
  StatusOr<std::unique_ptr<DdsParticipant>> exposed = DdsParticipant::Create(options);
  ASSERT_FALSE(exposed.ok());
  EXPECT_NE(exposed.status().message().find("needs DDS Security"), std::string::npos);
  options.network_interface = "lo";  // loopback by its name: no security needed
  EXPECT_NE(CycloneConfigXml(options).find("<Peers><Peer address=\"127.0.0.1\"/></Peers>"),
            std::string::npos);
  options.network_interface.clear();
  options.secure = true;  // without keys
  StatusOr<std::unique_ptr<DdsParticipant>> keyless = DdsParticipant::Create(options);
  ASSERT_FALSE(keyless.ok());
  EXPECT_NE(keyless.status().message().find("needs the rig's keys folder"), std::string::npos);
  options.keys = "/nonexistent";
  options.identity = "pc1";
  StatusOr<std::unique_ptr<DdsParticipant>> no_keys = DdsParticipant::Create(options);
  ASSERT_FALSE(no_keys.ok());
  EXPECT_NE(no_keys.status().message().find("/nonexistent/identity_ca.pem: the rig's identity CA is missing"),
            std::string::npos)
      << no_keys.status().message();
  EXPECT_EQ(RigTopicName("lab", "fused"), "rt/kinmocap/lab/fused");
  const std::string xml = CycloneConfigXml(DdsOptions());
  EXPECT_NE(xml.find("<NetworkInterface name=\"lo\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>"), std::string::npos);
  EXPECT_FALSE(NodeLink::Create(DdsOptions(), "bad name").ok());
}

// The QoS of docs/live.md "DDS topics and QoS", read back from the QoS objects.
TEST(DdsLinkTest, TopicQosAsDocumented) {
  struct Row {
    TopicKind kind;
    dds_reliability_kind_t reliability;
    dds_durability_kind_t durability;
    int32_t depth;
  };
  const Row rows[] = {
      {TopicKind::kNodeState, DDS_RELIABILITY_RELIABLE, DDS_DURABILITY_TRANSIENT_LOCAL, 1},
      {TopicKind::kControl, DDS_RELIABILITY_RELIABLE, DDS_DURABILITY_TRANSIENT_LOCAL, 1},
      {TopicKind::kBodyFrames, DDS_RELIABILITY_RELIABLE, DDS_DURABILITY_VOLATILE, 64},
      {TopicKind::kImu, DDS_RELIABILITY_BEST_EFFORT, DDS_DURABILITY_VOLATILE, 8},
      {TopicKind::kHealth, DDS_RELIABILITY_RELIABLE, DDS_DURABILITY_VOLATILE, 4},
      {TopicKind::kClock, DDS_RELIABILITY_BEST_EFFORT, DDS_DURABILITY_VOLATILE, 1},
      {TopicKind::kFused, DDS_RELIABILITY_RELIABLE, DDS_DURABILITY_VOLATILE, 32},
  };
  for (const Row& row : rows) {
    dds_qos_t* qos = TopicQos(row.kind);
    dds_reliability_kind_t reliability{};
    dds_duration_t blocking = 0;
    dds_durability_kind_t durability{};
    dds_history_kind_t history{};
    int32_t depth = 0;
    ASSERT_TRUE(dds_qget_reliability(qos, &reliability, &blocking));
    ASSERT_TRUE(dds_qget_durability(qos, &durability));
    ASSERT_TRUE(dds_qget_history(qos, &history, &depth));
    dds_delete_qos(qos);
    const int k = static_cast<int>(row.kind);
    EXPECT_EQ(reliability, row.reliability) << k;
    EXPECT_EQ(durability, row.durability) << k;
    EXPECT_EQ(history, DDS_HISTORY_KEEP_LAST) << k;
    EXPECT_EQ(depth, row.depth) << k;
  }
}

TEST(DdsLinkTest, AParticipantRefusedForItsDomainLeavesTheOthersWorking) {
  DdsOptions options = TestOptions("r");
  options.domain_id = 21;
  StatusOr<std::unique_ptr<NodeLink>> first = NodeLink::Create(options, "pc1");
  ASSERT_TRUE(first.ok()) << first.status().message();
  DdsOptions other = options;
  other.max_participants = 20;  // another configuration of the same domain in this process
  EXPECT_FALSE(NodeLink::Create(other, "pc2").ok());
  // The refused one did not release the domain the first one uses.
  EXPECT_TRUE((*first)->PublishState(Waiting()).ok());
  StatusOr<std::unique_ptr<ServerLink>> server = ServerLink::Create(options);
  ASSERT_TRUE(server.ok()) << server.status().message();
  ServerLink::Received received;
  EXPECT_TRUE(
      PollUntil(server->get(), &received, [](const ServerLink::Received& r) { return !r.states.empty(); }));
}

TEST(DdsLinkTest, ALateServerGetsTheStateAndFramesFlow) {
  const DdsOptions options = TestOptions("a");
  StatusOr<std::unique_ptr<NodeLink>> node = NodeLink::Create(options, "pc1");
  ASSERT_TRUE(node.ok()) << node.status().message();
  ASSERT_TRUE((*node)->PublishState(Waiting()).ok());
  // The server starts after the node announced itself: the state is durable.
  StatusOr<std::unique_ptr<ServerLink>> server = ServerLink::Create(options);
  ASSERT_TRUE(server.ok()) << server.status().message();
  ServerLink::Received received;
  ASSERT_TRUE(
      PollUntil(server->get(), &received, [](const ServerLink::Received& r) { return !r.states.empty(); }));
  EXPECT_EQ(received.states[0].node, "pc1");
  EXPECT_EQ(received.states[0].boot_id, (*node)->boot_id());
  ASSERT_EQ(received.states[0].devices.size(), 1u);
  EXPECT_EQ(received.states[0].devices[0].serial, "SIM000000001");
  EXPECT_TRUE(received.states[0].devices[0].sync_in);

  // Body frames, once the node sees the server's reader.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while ((*node)->MatchedServers() < 1 && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ((*node)->MatchedServers(), 1);
  for (int i = 0; i < 50; ++i) {
    BodyFrameMessage m;
    m.serial = "SIM000000001";
    m.frame.frame.device_timestamp = std::chrono::microseconds(33'333 * i);
    m.frame.sequence = i;
    m.frame.frame.bodies.resize(1);
    m.frame.frame.bodies[0].id = 5;
    ASSERT_TRUE((*node)->PublishFrame(m).ok());
  }
  ASSERT_TRUE(PollUntil(
      server->get(), &received, [](const ServerLink::Received& r) { return r.frames.size() >= 50; }));
  ASSERT_EQ(received.frames.size(), 50u);  // reliable: none lost, in order
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(received.frames[i].frame.sequence, i);
    EXPECT_EQ(received.frames[i].node, "pc1");
    EXPECT_EQ(received.frames[i].frame.frame.device_timestamp.count(), 33'333 * i);
    EXPECT_GT(received.frames[i].publish_host_us, 0);
  }

  // Health answers the server's clock probe; on one host the offset is about 0.
  ASSERT_TRUE((*server)->PublishClockProbe().ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ASSERT_TRUE((*node)->PublishHealth(NodeHealth()).ok());
  ASSERT_TRUE(
      PollUntil(server->get(), &received, [](const ServerLink::Received& r) { return !r.health.empty(); }));
  const NodeHealth& health = received.health.back();
  EXPECT_GT(health.echo_server_host_us, 0);
  EXPECT_GE(health.echo_received_host_us, health.echo_server_host_us);  // one steady clock on this host
  EXPECT_LT(health.echo_received_host_us - health.echo_server_host_us, 250'000);

  // The node leaves: its instance is no longer alive.
  node->reset();
  ASSERT_TRUE(PollUntil(
      server->get(), &received, [](const ServerLink::Received& r) { return !r.lost_nodes.empty(); }));
  EXPECT_EQ(received.lost_nodes[0], "pc1");
  EXPECT_EQ((*server)->stats().bad, 0);
}

TEST(DdsLinkTest, ALateNodeReadsTheNewestControl) {
  const DdsOptions options = TestOptions("b");
  StatusOr<std::unique_ptr<ServerLink>> server = ServerLink::Create(options);
  ASSERT_TRUE(server.ok()) << server.status().message();
  ChainControl control;
  control.command = "start-subordinates";
  control.chain.push_back({0, "M", DeviceRole::kMaster, 0, 0});
  ASSERT_TRUE((*server)->PublishControl(control).ok());
  control.command = "start-master";
  ASSERT_TRUE((*server)->PublishControl(control).ok());
  StatusOr<std::unique_ptr<NodeLink>> node = NodeLink::Create(options, "late");
  ASSERT_TRUE(node.ok()) << node.status().message();
  std::optional<ChainControl> got;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!got && std::chrono::steady_clock::now() < until) {
    got = (*node)->TakeControl();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->command, "start-master");  // keep-last 1: the newest step only
  EXPECT_EQ(got->server_boot_id, (*server)->boot_id());
  ASSERT_EQ(got->chain.size(), 1u);
  EXPECT_EQ(got->chain[0].serial, "M");
}

TEST(DdsLinkTest, TwoRigsNeverMix) {
  StatusOr<std::unique_ptr<NodeLink>> node = NodeLink::Create(TestOptions("c"), "pc1");
  ASSERT_TRUE(node.ok());
  ASSERT_TRUE((*node)->PublishState(Waiting()).ok());
  StatusOr<std::unique_ptr<ServerLink>> other = ServerLink::Create(TestOptions("d"));
  ASSERT_TRUE(other.ok());
  ServerLink::Received received;
  EXPECT_FALSE(PollUntil(
      other->get(), &received, [](const ServerLink::Received& r) { return !r.states.empty(); }, 1.5));
}

}  // namespace
}  // namespace kinmocap
