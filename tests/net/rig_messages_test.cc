#include "kinmocap/net/rig_messages.h"

#include "kinmocap/camera/calibration.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <gtest/gtest.h>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

namespace kinmocap {
namespace {

const char kFactory[] =
    KINMOCAP_TEST_DATA_DIR "/azure-kinect-calibrations/factory_calibration_001514394512.json";

Body MakeBody(std::uint32_t id, float offset) {
  Body body;
  body.id = id;
  for (int j = 0; j < kNumJoints; ++j) {
    Joint& joint = body.joints[j];
    joint.position_mm = Eigen::Vector3f(10.0f * j + offset, -5.0f * j, 2000.0f + j);
    joint.orientation = Eigen::Quaternionf(Eigen::AngleAxisf(0.01f * j, Eigen::Vector3f::UnitY()));
    joint.confidence = static_cast<Confidence>(j % 4);
  }
  return body;
}

BodyFrameMessage MakeFrame() {
  BodyFrameMessage m;
  m.node = "pc2";
  m.serial = "000123412312";
  m.frame.frame.device_timestamp = std::chrono::microseconds(1'234'567);
  m.frame.sequence = 37;
  m.frame.host_timestamp_us = 99'000'111;
  m.frame.tracker_latency_us = 15'000;
  m.frame.frame.bodies = {MakeBody(1, 0.0f), MakeBody(4, 300.0f)};
  m.publish_host_us = 99'000'222;
  return m;
}

TEST(RigMessagesTest, BodyFrameRoundTrip) {
  const BodyFrameMessage in = MakeFrame();
  BodyFrameStorage storage;
  kinmocap_msgs_msg_dds__BodyFrame_ msg{};
  EncodeBodyFrame(in, &storage, &msg);
  EXPECT_EQ(msg.version, kRigMessageVersion);
  EXPECT_EQ(msg.bodies._length, 2u);
  StatusOr<BodyFrameMessage> out = DecodeBodyFrame(msg);
  ASSERT_TRUE(out.ok()) << out.status().message();
  EXPECT_EQ(out->node, "pc2");
  EXPECT_EQ(out->serial, "000123412312");
  EXPECT_EQ(out->frame.frame.device_timestamp.count(), 1'234'567);
  EXPECT_EQ(out->frame.sequence, 37);
  EXPECT_EQ(out->frame.host_timestamp_us, 99'000'111);
  EXPECT_EQ(out->frame.tracker_latency_us, 15'000);
  EXPECT_EQ(out->publish_host_us, 99'000'222);
  ASSERT_EQ(out->frame.frame.bodies.size(), 2u);
  for (std::size_t b = 0; b < 2; ++b) {
    EXPECT_EQ(out->frame.frame.bodies[b].id, in.frame.frame.bodies[b].id);
    for (int j = 0; j < kNumJoints; ++j) {
      const Joint& a = in.frame.frame.bodies[b].joints[j];
      const Joint& o = out->frame.frame.bodies[b].joints[j];
      EXPECT_EQ(o.position_mm, a.position_mm);
      EXPECT_EQ(o.orientation.coeffs(), a.orientation.coeffs());
      EXPECT_EQ(o.confidence, a.confidence);
    }
  }
}

TEST(RigMessagesTest, BadBodyFramesNameTheField) {
  BodyFrameMessage in = MakeFrame();
  BodyFrameStorage storage;
  kinmocap_msgs_msg_dds__BodyFrame_ msg{};
  EncodeBodyFrame(in, &storage, &msg);
  storage.bodies[1].joints[Index(JointId::kHandLeft)].confidence = 7;
  StatusOr<BodyFrameMessage> out = DecodeBodyFrame(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("node 'pc2'"), std::string::npos) << out.status().message();
  EXPECT_NE(out.status().message().find("body 1, joint HAND_LEFT: confidence 7 not in 0..3"),
            std::string::npos)
      << out.status().message();

  EncodeBodyFrame(in, &storage, &msg);
  storage.bodies[0].joints[3].position_mm[1] = std::numeric_limits<float>::quiet_NaN();
  out = DecodeBodyFrame(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("not finite"), std::string::npos);

  EncodeBodyFrame(in, &storage, &msg);
  msg.version = 2;
  out = DecodeBodyFrame(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("version 2"), std::string::npos);

  EncodeBodyFrame(in, &storage, &msg);
  msg.serial[0] = '\0';
  out = DecodeBodyFrame(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("serial: empty"), std::string::npos);

  EncodeBodyFrame(in, &storage, &msg);
  msg.device_timestamp_us = -1;
  EXPECT_FALSE(DecodeBodyFrame(msg).ok());

  EncodeBodyFrame(in, &storage, &msg);
  msg.bodies._length = 17;  // beyond the IDL bound
  EXPECT_FALSE(DecodeBodyFrame(msg).ok());

  EncodeBodyFrame(in, &storage, &msg);
  std::memset(msg.node, 'x', sizeof(msg.node));  // no terminator
  out = DecodeBodyFrame(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("not terminated"), std::string::npos);
}

TEST(RigMessagesTest, MoreBodiesThanTheBoundAreCutAtEncoding) {
  BodyFrameMessage in = MakeFrame();
  in.frame.frame.bodies.assign(20, MakeBody(3, 0.0f));
  BodyFrameStorage storage;
  kinmocap_msgs_msg_dds__BodyFrame_ msg{};
  EncodeBodyFrame(in, &storage, &msg);
  EXPECT_EQ(msg.bodies._length, kRigMessageMaxBodies);
  EXPECT_TRUE(DecodeBodyFrame(msg).ok());
}

NodeState MakeState() {
  std::ifstream file(kFactory);
  const std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  StatusOr<FactoryCalibration> factory = ParseFactoryCalibrationJson(text);
  EXPECT_TRUE(factory.ok()) << factory.status().message();
  NodeState state;
  state.node = "pc1";
  state.boot_id = 42;
  state.state = "waiting";
  state.host_now_us = 5;
  NodeDevice& d = state.devices.emplace_back();
  d.serial = "001514394512";
  d.sync_in = true;
  d.sync_out = false;
  d.info.serial = d.serial;
  d.info.role = DeviceRole::kSubordinate;
  d.info.depth_delay_off_color_us = 160;
  d.info.fps = 30;
  if (factory.ok()) d.info.calibration = *factory;
  return state;
}

TEST(RigMessagesTest, NodeStateRoundTripCarriesTheFactoryCalibration) {
  const NodeState in = MakeState();
  NodeStateStorage storage;
  kinmocap_msgs_msg_dds__NodeState_ msg{};
  EncodeNodeState(in, &storage, &msg);
  StatusOr<NodeState> out = DecodeNodeState(msg);
  ASSERT_TRUE(out.ok()) << out.status().message();
  EXPECT_EQ(out->node, "pc1");
  EXPECT_EQ(out->boot_id, 42);
  EXPECT_EQ(out->state, "waiting");
  ASSERT_EQ(out->devices.size(), 1u);
  const NodeDevice& d = out->devices[0];
  EXPECT_EQ(d.serial, "001514394512");
  EXPECT_TRUE(d.sync_in);
  EXPECT_FALSE(d.sync_out);
  EXPECT_EQ(d.info.role, DeviceRole::kSubordinate);
  EXPECT_EQ(d.info.depth_delay_off_color_us, 160);
  EXPECT_EQ(d.info.source, "kinmocap node pc1");
  ASSERT_TRUE(d.info.calibration.has_value());
  ASSERT_TRUE(in.devices[0].info.calibration.has_value());
  // The same calibration: every number equal up to the last bits of a rotation the sidecar's JSON round trip
  // recomputes (1e-15).
  const nlohmann::json got = nlohmann::json::parse(FactoryCalibrationToJson(*d.info.calibration));
  const nlohmann::json sent =
      nlohmann::json::parse(FactoryCalibrationToJson(*in.devices[0].info.calibration));
  const nlohmann::json patch = nlohmann::json::diff(sent, got);
  for (const nlohmann::json& op : patch) {
    ASSERT_EQ(op.at("op"), "replace") << op.dump();
    const nlohmann::json& before = sent.at(nlohmann::json::json_pointer(op.at("path").get<std::string>()));
    ASSERT_TRUE(before.is_number() && op.at("value").is_number()) << op.dump();
    EXPECT_NEAR(before.get<double>(), op.at("value").get<double>(), 1e-12) << op.at("path");
  }
  EXPECT_EQ(got.at("CalibrationInformation").at("Cameras").size(), 2u);
}

TEST(RigMessagesTest, BadNodeStatesAreRefused) {
  NodeState in = MakeState();
  NodeStateStorage storage;
  kinmocap_msgs_msg_dds__NodeState_ msg{};
  EncodeNodeState(in, &storage, &msg);
  std::string broken = "{\"serial\": \"001514394512\", \"role\": \"SLAVE\"}";
  storage.devices[0].info_json = broken.data();
  StatusOr<NodeState> out = DecodeNodeState(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("device 001514394512 metadata"), std::string::npos)
      << out.status().message();

  std::string other = "{\"serial\": \"999\"}";
  storage.devices[0].info_json = other.data();
  out = DecodeNodeState(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("its serial is not 001514394512"), std::string::npos);

  std::string garbage = "{not json";
  storage.devices[0].info_json = garbage.data();
  EXPECT_FALSE(DecodeNodeState(msg).ok());

  EncodeNodeState(in, &storage, &msg);
  std::strcpy(msg.state, "dancing");
  out = DecodeNodeState(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("unknown state 'dancing'"), std::string::npos);

  in.devices.push_back(in.devices[0]);
  EncodeNodeState(in, &storage, &msg);
  out = DecodeNodeState(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("twice"), std::string::npos);
}

TEST(RigMessagesTest, ChainControlRoundTripAndChecks) {
  ChainControl in;
  in.server_boot_id = 9;
  in.command = "start-subordinates";
  in.chain.push_back({0, "M", DeviceRole::kMaster, 0, 0});
  in.chain.push_back({0, "S1", DeviceRole::kSubordinate, 160, 0});
  in.chain.push_back({0, "S2", DeviceRole::kSubordinate, 320, 0});
  ChainControlStorage storage;
  kinmocap_msgs_msg_dds__Control_ msg{};
  EncodeChainControl(in, &storage, &msg);
  StatusOr<ChainControl> out = DecodeChainControl(msg);
  ASSERT_TRUE(out.ok()) << out.status().message();
  EXPECT_EQ(out->server_boot_id, 9);
  EXPECT_EQ(out->command, "start-subordinates");
  ASSERT_EQ(out->chain.size(), 3u);
  EXPECT_EQ(out->chain[0].role, DeviceRole::kMaster);
  EXPECT_EQ(out->chain[2].serial, "S2");
  EXPECT_EQ(out->chain[2].depth_delay_off_color_us, 320);

  storage.chain[1].role = 1;  // a second master
  out = DecodeChainControl(msg);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("two masters"), std::string::npos);
  EncodeChainControl(in, &storage, &msg);
  storage.chain[2].depth_delay_off_color_us = 400'000;
  EXPECT_FALSE(DecodeChainControl(msg).ok());
  EncodeChainControl(in, &storage, &msg);
  std::strcpy(msg.command, "reboot");
  EXPECT_FALSE(DecodeChainControl(msg).ok());
}

TEST(RigMessagesTest, HealthImuAndFusedRoundTrip) {
  NodeHealth health;
  health.node = "pc3";
  health.boot_id = 1;
  health.host_now_us = 100;
  health.echo_server_host_us = 90;
  health.echo_received_host_us = 95;
  health.devices.push_back({"S", true, 29.5f, 14.0f, 2, 300, 1});
  NodeHealthStorage health_storage;
  kinmocap_msgs_msg_dds__NodeHealth_ health_msg{};
  EncodeNodeHealth(health, &health_storage, &health_msg);
  StatusOr<NodeHealth> health_out = DecodeNodeHealth(health_msg);
  ASSERT_TRUE(health_out.ok()) << health_out.status().message();
  EXPECT_EQ(health_out->echo_server_host_us, 90);
  EXPECT_EQ(health_out->echo_received_host_us, 95);
  ASSERT_EQ(health_out->devices.size(), 1u);
  EXPECT_FLOAT_EQ(health_out->devices[0].fps, 29.5f);
  EXPECT_EQ(health_out->devices[0].frames_published, 300);
  health_storage.devices[0].fps = -1.0f;
  EXPECT_FALSE(DecodeNodeHealth(health_msg).ok());

  std::vector<LiveImuSample> imu(3);
  for (int i = 0; i < 3; ++i) {
    imu[i].acc_timestamp_us = 1000 + i;
    imu[i].gyro_timestamp_us = 1000 + i;
    imu[i].acc_mps2 = Eigen::Vector3f(-9.81f, 0.01f * i, 0);
    imu[i].temperature_c = 30;
  }
  ImuBatchStorage imu_storage;
  kinmocap_msgs_msg_dds__ImuBatch_ imu_msg{};
  EncodeImuBatch("pc3", "S", imu, &imu_storage, &imu_msg);
  std::string serial;
  StatusOr<std::vector<LiveImuSample>> imu_out = DecodeImuBatch(imu_msg, &serial);
  ASSERT_TRUE(imu_out.ok()) << imu_out.status().message();
  EXPECT_EQ(serial, "S");
  ASSERT_EQ(imu_out->size(), 3u);
  EXPECT_EQ((*imu_out)[2].acc_mps2, imu[2].acc_mps2);
  imu_storage.samples[1].gyro_radps[0] = std::numeric_limits<float>::infinity();
  EXPECT_FALSE(DecodeImuBatch(imu_msg, &serial).ok());

  FusedFrame fused;
  fused.timestamp = std::chrono::microseconds(777);
  fused.devices_present = 0b101;
  FusedBody& body = fused.bodies.emplace_back();
  body.person_id = 2;
  for (int j = 0; j < kNumJoints; ++j) {
    body.joints[j].position_mm = Eigen::Vector3f(j, 2 * j, 3 * j);
    body.joints[j].confidence = Confidence::kMedium;
    body.joints[j].sigma_mm = 4.5f;
    body.joints[j].contributing_devices = 0b101;
    body.joints[j].predicted = j == 7;
  }
  FusedFrameStorage fused_storage;
  kinmocap_msgs_msg_dds__FusedFrame_ fused_msg{};
  EncodeFusedFrame(fused, 11, 12345, &fused_storage, &fused_msg);
  std::int64_t index = -1;
  StatusOr<FusedFrame> fused_out = DecodeFusedFrame(fused_msg, &index);
  ASSERT_TRUE(fused_out.ok()) << fused_out.status().message();
  EXPECT_EQ(index, 11);
  EXPECT_EQ(fused_out->timestamp.count(), 777);
  EXPECT_EQ(fused_out->devices_present, 0b101u);
  ASSERT_EQ(fused_out->bodies.size(), 1u);
  EXPECT_EQ(fused_out->bodies[0].person_id, 2u);
  EXPECT_EQ(fused_out->bodies[0].joints[9].position_mm, Eigen::Vector3f(9, 18, 27));
  EXPECT_TRUE(fused_out->bodies[0].joints[7].predicted);
  EXPECT_FALSE(fused_out->bodies[0].joints[8].predicted);
  EXPECT_FLOAT_EQ(fused_out->bodies[0].joints[9].sigma_mm, 4.5f);
}

}  // namespace
}  // namespace kinmocap
