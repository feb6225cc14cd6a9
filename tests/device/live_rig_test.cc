// The live rig (device/live_rig.h) against kinmocap's stand-in SDKs (device/standin: libk4a.so.1.4 and
// libk4abt.so.1.1) driven by small rig scripts made here (device/standin_rig.h): PlanRig's rules, the
// configuration and start order as the stand-in logged them, frames with the script's timestamps and bodies,
// the SDK's rejections, and faults (unplug / replug, no sync signal, a stalled tracker, a missing libk4abt).
// Real time: each rig runs 1-3 s.
#include "kinmocap/device/live_rig.h"

#include "kinmocap/device/standin_rig.h"

#include "device/standin_test_rig.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <gtest/gtest.h>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

const std::string kK4aStandin = KINMOCAP_K4A_STANDIN;      // build/standin/libk4a.so.1.4
const std::string kK4abtStandin = KINMOCAP_K4ABT_STANDIN;  // build/standin/libk4abt.so.1.1
constexpr std::int64_t kPeriodUs = 33333;

// Device d's frame i: timestamp base + i * period (+ 160 µs per device, as the delays would), one body whose
// pelvis says (d, i).
BodyFrame ScriptFrame(int d, int i) {
  BodyFrame frame;
  frame.device_index = d;
  frame.device_timestamp = std::chrono::microseconds(1000000 + i * kPeriodUs + d * 160);
  Body& body = frame.bodies.emplace_back();
  body.id = 7 + static_cast<std::uint32_t>(d);
  for (Joint& joint : body.joints) joint.confidence = Confidence::kMedium;
  body.joint(JointId::kPelvis).position_mm = {static_cast<float>(100 * d), static_cast<float>(i), 2500.0f};
  body.joint(JointId::kHead).confidence = Confidence::kLow;
  return frame;
}

// A daisy chain: device 0 master (sync-out only), then in+out, the last sync-in only.
StandinRig Chain(int devices, double seconds) { return testing::StandinChain(devices, seconds, ScriptFrame); }

class LiveRigTest : public testing::StandinRigTest {
 protected:
  std::unique_ptr<LiveRig> OpenRig(const LiveRigOptions& options) {
    StatusOr<std::shared_ptr<const K4aLibrary>> k4a = K4aLibrary::Load(kK4aStandin);
    EXPECT_TRUE(k4a.ok()) << k4a.status().message();
    if (!k4a.ok()) return nullptr;
    StatusOr<std::shared_ptr<const K4abtLibrary>> k4abt = K4abtLibrary::Load(*k4a, kK4abtStandin);
    EXPECT_TRUE(k4abt.ok()) << k4abt.status().message();
    if (!k4abt.ok()) return nullptr;
    EXPECT_TRUE((*k4abt)->is_standin());
    StatusOr<std::unique_ptr<LiveRig>> rig = LiveRig::Open(*k4a, *k4abt, options);
    EXPECT_TRUE(rig.ok()) << rig.status().message();
    return rig.ok() ? std::move(*rig) : nullptr;
  }
};

// "key=value" of a log line.
std::string Field(const std::string& line, const std::string& key) {
  const std::size_t at = line.find(" " + key + "=");
  if (at == std::string::npos) return "";
  const std::size_t begin = at + key.size() + 2;
  return line.substr(begin, line.find(' ', begin) - begin);
}
bool Is(const std::string& line, const std::string& function) {
  return line.find(" " + function + " ") != std::string::npos;
}

std::vector<RigEvent> Drain(BoundedQueue<RigEvent>& events) {
  std::vector<RigEvent> all;
  for (RigEvent event; events.TryPop(&event);) all.push_back(event);
  return all;
}

ConnectedDevice Connected(std::uint32_t index, const std::string& serial, bool sync_in, bool sync_out) {
  ConnectedDevice d;
  d.index = index;
  d.serial = serial;
  d.sync_in = sync_in;
  d.sync_out = sync_out;
  d.role = RoleFromSyncJacks(sync_in, sync_out);
  return d;
}

TEST(PlanRig, MasterFirstRolesFromTheJacksAndDelaysPerScheme) {
  // Cabled out of k4a index order: index 2 is the master.
  const std::vector<ConnectedDevice> devices = {
      Connected(0, "B", true, true), Connected(1, "C", true, false), Connected(2, "A", false, true)};
  LiveRigOptions options;
  StatusOr<std::vector<RigDevicePlan>> plan = PlanRig(devices, options);
  ASSERT_TRUE(plan.ok()) << plan.status().message();
  ASSERT_EQ(plan->size(), 3u);
  EXPECT_EQ((*plan)[0].serial, "A");
  EXPECT_EQ((*plan)[0].k4a_index, 2u);
  EXPECT_EQ((*plan)[0].role, DeviceRole::kMaster);
  EXPECT_EQ((*plan)[1].serial, "B");
  EXPECT_EQ((*plan)[2].role, DeviceRole::kSubordinate);
  for (int s = 0; s < 3; ++s) {
    EXPECT_EQ((*plan)[s].depth_delay_off_color_us, 160 * s);
    EXPECT_EQ((*plan)[s].subordinate_delay_off_master_us, 0);
  }
  options.delay_scheme = DelayScheme::kSubordinateDelay;
  options.delay_step_us = 200;
  plan = PlanRig(devices, options);
  ASSERT_TRUE(plan.ok());
  for (int s = 0; s < 3; ++s) {
    EXPECT_EQ((*plan)[s].subordinate_delay_off_master_us, 200 * s);
    EXPECT_EQ((*plan)[s].depth_delay_off_color_us, 0);
  }
  // One device alone is standalone.
  plan = PlanRig({Connected(0, "A", false, false)}, LiveRigOptions());
  ASSERT_TRUE(plan.ok());
  EXPECT_EQ((*plan)[0].role, DeviceRole::kStandalone);
}

TEST(PlanRig, PartOfAChainTakesRolesFromTheJacksAlone) {
  LiveRigOptions options;
  options.chain_part = true;
  // Two subordinates of a chain whose master is on another PC: no master needed, delays left to the server.
  StatusOr<std::vector<RigDevicePlan>> plan =
      PlanRig({Connected(0, "S1", true, true), Connected(1, "S2", true, false)}, options);
  ASSERT_TRUE(plan.ok()) << plan.status().message();
  ASSERT_EQ(plan->size(), 2u);
  EXPECT_EQ((*plan)[0].role, DeviceRole::kSubordinate);
  EXPECT_EQ((*plan)[1].role, DeviceRole::kSubordinate);
  EXPECT_EQ((*plan)[1].depth_delay_off_color_us, 0);
  // The same two as a whole chain: no master.
  EXPECT_FALSE(
      PlanRig({Connected(0, "S1", true, true), Connected(1, "S2", true, false)}, LiveRigOptions()).ok());
  // The master, when it is here, first.
  plan = PlanRig({Connected(0, "S1", true, false), Connected(1, "M", false, true)}, options);
  ASSERT_TRUE(plan.ok());
  EXPECT_EQ((*plan)[0].serial, "M");
  EXPECT_EQ((*plan)[0].role, DeviceRole::kMaster);
  EXPECT_EQ((*plan)[0].k4a_index, 1u);
  // A device without any sync cable is not in a chain; two masters are not one chain.
  plan = PlanRig({Connected(0, "X", false, false)}, options);
  ASSERT_FALSE(plan.ok());
  EXPECT_NE(plan.status().message().find("has no sync cable"), std::string::npos);
  EXPECT_FALSE(PlanRig({Connected(0, "M1", false, true), Connected(1, "M2", false, true)}, options).ok());
}

TEST(PlanRig, ErrorsNameTheDevicesAndTheCables) {
  const auto message = [](const std::vector<ConnectedDevice>& devices, const LiveRigOptions& options) {
    StatusOr<std::vector<RigDevicePlan>> plan = PlanRig(devices, options);
    EXPECT_FALSE(plan.ok());
    return plan.ok() ? std::string() : plan.status().message();
  };
  const LiveRigOptions defaults;
  std::string m = message({Connected(0, "A", true, false), Connected(1, "B", true, false)}, defaults);
  EXPECT_NE(m.find("no master"), std::string::npos) << m;
  EXPECT_NE(m.find("A (sync-in connected, sync-out free)"), std::string::npos) << m;
  m = message({Connected(0, "A", false, true), Connected(1, "B", false, true)}, defaults);
  EXPECT_NE(m.find("two masters: A and B"), std::string::npos) << m;
  m = message({Connected(0, "A", false, true), Connected(1, "B", false, false)}, defaults);
  EXPECT_NE(m.find("subordinate B"), std::string::npos) << m;
  EXPECT_NE(m.find("sync-in jack"), std::string::npos) << m;
  std::vector<ConnectedDevice> ten;
  for (std::uint32_t i = 0; i < 10; ++i) ten.push_back(Connected(i, "D" + std::to_string(i), i > 0, i < 9));
  m = message(ten, defaults);
  EXPECT_NE(m.find("at most 9"), std::string::npos) << m;
  LiveRigOptions named;
  named.master_serial = "Z";
  m = message({Connected(0, "A", false, true), Connected(1, "B", true, false)}, named);
  EXPECT_NE(m.find("master Z is not connected (connected: A, B)"), std::string::npos) << m;
  named.master_serial = "B";
  m = message({Connected(0, "A", false, true), Connected(1, "B", true, false)}, named);
  EXPECT_NE(m.find("sync-out jack"), std::string::npos) << m;
  LiveRigOptions wide;
  wide.delay_step_us = 20000;  // 2 devices: 20 ms fine; 3: 40 ms beyond 33.3 ms
  EXPECT_TRUE(PlanRig({Connected(0, "A", false, true), Connected(1, "B", true, false)}, wide).ok());
  m = message({Connected(0, "A", false, true), Connected(1, "B", true, true), Connected(2, "C", true, false)},
              wide);
  EXPECT_NE(m.find("beyond one frame period"), std::string::npos) << m;
  EXPECT_FALSE(PlanRig({}, defaults).ok());
  LiveRigOptions bad;
  bad.fps = 25;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
}

TEST(LiveRigNames, RoundTrip) {
  for (TrackerProcessingMode mode : {TrackerProcessingMode::kGpu,
                                     TrackerProcessingMode::kCpu,
                                     TrackerProcessingMode::kCuda,
                                     TrackerProcessingMode::kTensorRt}) {
    EXPECT_EQ(TrackerProcessingModeFromName(TrackerProcessingModeName(mode)), mode);
  }
  EXPECT_EQ(TrackerProcessingModeFromName("TensorRT"), TrackerProcessingMode::kTensorRt);
  EXPECT_FALSE(TrackerProcessingModeFromName("directml").has_value());
  EXPECT_EQ(TrackerModelFromName("lite"), TrackerModel::kLite);
  EXPECT_EQ(DelaySchemeFromName("subordinate"), DelayScheme::kSubordinateDelay);
  for (SensorOrientation orientation : {SensorOrientation::kDefault,
                                        SensorOrientation::kClockwise90,
                                        SensorOrientation::kCounterClockwise90,
                                        SensorOrientation::kFlip180}) {
    EXPECT_EQ(SensorOrientationFromName(SensorOrientationName(orientation)), orientation);
  }
  EXPECT_FALSE(SensorOrientationFromName("upside-down").has_value());
  EXPECT_EQ(DefaultColorExposureUs(50), 10000);
  EXPECT_EQ(DefaultColorExposureUs(60), 8330);
}

TEST_F(LiveRigTest, ConfigurationAndStartOrderAsTheSdkLoggedThem) {
  Script(Chain(3, 1.5));
  LiveRigOptions options;
  options.processing_mode = TrackerProcessingMode::kCpu;
  options.model = TrackerModel::kLite;
  std::unique_ptr<LiveRig> rig = OpenRig(options);
  ASSERT_NE(rig, nullptr);
  ASSERT_EQ(rig->devices().size(), 3u);
  EXPECT_EQ(rig->devices()[0].role, DeviceRole::kMaster);
  EXPECT_EQ(rig->devices()[2].depth_delay_off_color_us, 320);
  ASSERT_TRUE(rig->devices()[1].calibration.has_value());
  EXPECT_EQ(rig->devices()[1].calibration->serial, "SIM000000001");
  EXPECT_NEAR(rig->devices()[1].calibration->color_from_depth.translation_mm.x(), -32.0, 1e-6);
  const Status started = rig->Start();
  ASSERT_TRUE(started.ok()) << started.message();
  std::this_thread::sleep_for(milliseconds(300));
  rig->Stop();
  rig->Stop();  // idempotent

  const std::vector<std::string> lines = LogLines();
  std::map<std::string, int> start_line, exposure_line, powerline_line;
  int trackers = 0, master_start = -1;
  for (int n = 0; n < static_cast<int>(lines.size()); ++n) {
    const std::string& line = lines[static_cast<std::size_t>(n)];
    const std::string serial = Field(line, "serial");
    if (Is(line, "k4a_device_set_color_control") && Field(line, "mode") == "1") {
      if (Field(line, "command") == "0" && Field(line, "value") == "8330") exposure_line[serial] = n;
      if (Field(line, "command") == "9" && Field(line, "value") == "2") powerline_line[serial] = n;
    }
    if (Is(line, "k4abt_tracker_create")) {
      ++trackers;
      EXPECT_EQ(Field(line, "processing_mode"), "1") << line;
      EXPECT_EQ(Field(line, "model_path"), kLiteModelFile) << line;
      EXPECT_EQ(Field(line, "depth_mode"), "2") << line;
    }
    if (!Is(line, "k4a_device_start_cameras")) continue;
    EXPECT_EQ(Field(line, "result"), "SUCCEEDED") << line;
    EXPECT_EQ(start_line.count(serial), 0u) << "started twice: " << line;
    start_line[serial] = n;
    EXPECT_EQ(Field(line, "depth_mode"), "2") << line;  // NFOV unbinned everywhere
    EXPECT_EQ(Field(line, "camera_fps"), "2") << line;  // 30 fps everywhere
    EXPECT_EQ(Field(line, "color_resolution"), "1") << line;
    const int d = serial.back() - '0';
    EXPECT_EQ(Field(line, "wired_sync_mode"), d == 0 ? "1" : "2") << line;
    EXPECT_EQ(Field(line, "depth_delay_off_color_usec"), std::to_string(160 * d)) << line;
    EXPECT_EQ(Field(line, "subordinate_delay_off_master_usec"), "0") << line;
    if (d == 0) master_start = n;
  }
  EXPECT_EQ(trackers, 3);
  ASSERT_EQ(start_line.size(), 3u);
  for (const auto& [serial, n] : start_line) {
    if (serial != "SIM000000000") {
      EXPECT_LT(n, master_start) << serial << " started after the master";
    }
    ASSERT_EQ(exposure_line.count(serial), 1u) << serial << ": no manual exposure";
    EXPECT_LT(exposure_line[serial], n) << serial << ": exposure set after the start";
    ASSERT_EQ(powerline_line.count(serial), 1u) << serial;
  }
  // IMU started after each device's cameras; everything stopped and closed.
  int closes = 0, imu_starts = 0;
  for (const std::string& line : lines) {
    closes += Is(line, "k4a_device_close");
    imu_starts += Is(line, "k4a_device_start_imu") && Field(line, "result") == "SUCCEEDED";
  }
  EXPECT_EQ(imu_starts, 3);
  EXPECT_EQ(closes, 3 + 3);  // ListConnectedDevices' probe, then the session
  EXPECT_TRUE(rig->frames().closed());
}

TEST_F(LiveRigTest, FramesCarryTheScriptsTimestampsAndBodies) {
  StandinRig script = Chain(2, 1.0);
  script.devices[1].dropped_capture_indices = {10, 11};  // never delivered
  Script(script);
  LiveRigOptions options;
  options.delay_scheme = DelayScheme::kSubordinateDelay;
  std::unique_ptr<LiveRig> rig = OpenRig(options);
  ASSERT_NE(rig, nullptr);
  ASSERT_TRUE(rig->Start().ok());
  std::map<int, std::vector<LiveBodyFrame>> by_device;
  const std::int64_t end_us = HostNowUs() + 1400000;
  LiveBodyFrame frame;
  while (HostNowUs() < end_us) {
    if (rig->frames().Pop(&frame, milliseconds(50)) == PopResult::kItem)
      by_device[frame.frame.device_index].push_back(frame);
  }
  const std::vector<LiveRig::DeviceHealth> health = rig->health();
  std::vector<LiveImuSample> imu;
  for (LiveImuSample sample; rig->imu().TryPop(&sample);) imu.push_back(sample);
  rig->Stop();
  for (int d = 0; d < 2; ++d) {
    const std::vector<LiveBodyFrame>& frames = by_device[d];
    // 30 scripted (device 1: 28 delivered); the first may be due before the start.
    ASSERT_GE(frames.size(), d == 0 ? 28u : 26u) << "device " << d;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const LiveBodyFrame& f = frames[k];
      const int i = static_cast<int>(f.frame.bodies.at(0).joint(JointId::kPelvis).position_mm.y());
      if (d == 1) {
        EXPECT_TRUE(i != 10 && i != 11) << "a dropped capture was delivered";
      }
      EXPECT_EQ(f.frame.device_timestamp, ScriptFrame(d, i).device_timestamp);
      EXPECT_EQ(f.frame.bodies[0].id, 7u + d);
      EXPECT_FLOAT_EQ(f.frame.bodies[0].joint(JointId::kPelvis).position_mm.x(), 100.0f * d);
      EXPECT_EQ(f.frame.bodies[0].joint(JointId::kHead).confidence, Confidence::kLow);
      EXPECT_EQ(f.sequence, static_cast<std::int64_t>(k));
      EXPECT_GE(f.tracker_latency_us, 14000);  // the stand-in tracker's 15 ms
      if (k > 0) {
        EXPECT_GT(f.frame.device_timestamp, frames[k - 1].frame.device_timestamp);
      }
    }
    EXPECT_EQ(health[static_cast<std::size_t>(d)].tracker_dropped, 0);
    EXPECT_GE(health[static_cast<std::size_t>(d)].frames, d == 0 ? 28 : 26);
    EXPECT_GE(health[static_cast<std::size_t>(d)].tracker_latency_ms, 14.0);
  }
  ASSERT_GT(imu.size(), 100u);  // 200 Hz for ~1.4 s, two devices
  EXPECT_NEAR(imu.back().acc_mps2.norm(), 9.81, 0.1);
  EXPECT_GT(imu.back().acc_timestamp_us, 1000000);  // on the device clock
  const std::vector<RigEvent> events = Drain(rig->events());
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.front().kind, RigEventKind::kStarted);
  EXPECT_EQ(events.back().kind, RigEventKind::kStopped);
}

TEST_F(LiveRigTest, SdkRejectionsReachTheUserAsClearErrors) {
  Script(Chain(2, 0.5));
  LiveRigOptions options;
  options.color_resolution = ColorResolution::kOff;  // the SDK needs the master's colour camera
  std::unique_ptr<LiveRig> rig = OpenRig(options);
  ASSERT_NE(rig, nullptr);
  Status status = rig->Start();
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("device 0 (SIM000000000): k4a_device_start_cameras rejected MASTER"),
            std::string::npos)
      << status.message();
  EXPECT_NE(status.message().find("colour OFF"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("only with its colour camera on"), std::string::npos) << status.message();
  EXPECT_TRUE(rig->frames().closed());
  rig.reset();
  // 30 fps WFOV unbinned is beyond the sensor (the SDK rejects it on every device: the first subordinate).
  options = LiveRigOptions();
  options.depth_mode = DepthMode::kWfovUnbinned;
  rig = OpenRig(options);
  ASSERT_NE(rig, nullptr);
  status = rig->Start();
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("SIM000000001"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("WFOV_UNBINNED"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("at 30 fps"), std::string::npos) << status.message();
}

TEST_F(LiveRigTest, AnUnpluggedDeviceIsLostAndRejoinsWhileTheOthersKeepDelivering) {
  StandinRig script = Chain(3, 3.0);
  script.devices[1].unplug_at_s = 0.6;
  script.devices[1].replug_at_s = 1.3;
  script.devices[1].replug_clock_jump_us = 5000000;
  Script(script);
  std::unique_ptr<LiveRig> rig = OpenRig(LiveRigOptions());
  ASSERT_NE(rig, nullptr);
  const std::int64_t start_us = HostNowUs();
  ASSERT_TRUE(rig->Start().ok());
  std::map<int, std::vector<LiveBodyFrame>> by_device;
  std::vector<RigEvent> events;
  const std::int64_t end_us = start_us + 2600000;
  LiveBodyFrame frame;
  bool lost_health_seen = false;
  while (HostNowUs() < end_us) {
    if (rig->frames().Pop(&frame, milliseconds(20)) == PopResult::kItem) {
      by_device[frame.frame.device_index].push_back(frame);
    }
    for (RigEvent& event : Drain(rig->events())) events.push_back(event);
    if (!rig->health()[1].connected) lost_health_seen = true;
  }
  rig->Stop();
  std::int64_t lost_us = -1, rejoined_us = -1;
  for (const RigEvent& event : events) {
    if (event.device_index != 1) continue;
    if (event.kind == RigEventKind::kLost && lost_us < 0) {
      lost_us = event.host_timestamp_us;
      EXPECT_NE(event.text.find("SIM000000001"), std::string::npos) << event.text;
    }
    if (event.kind == RigEventKind::kRejoined) {
      rejoined_us = event.host_timestamp_us;
      EXPECT_NE(event.text.find("clock alignment must be re-estimated"), std::string::npos) << event.text;
    }
  }
  EXPECT_TRUE(lost_health_seen);
  ASSERT_GE(lost_us, 0) << "no lost event";
  EXPECT_LT(lost_us - start_us, 1600000);  // unplugged at 0.6 s, reported within 1 s
  ASSERT_GE(rejoined_us, 0) << "no rejoined event";
  EXPECT_GT(rejoined_us, lost_us);
  // The others delivered throughout, the unplugged one not while it was out.
  for (int d : {0, 2}) {
    int during = 0;
    for (const LiveBodyFrame& f : by_device[d]) {
      const std::int64_t t = f.host_timestamp_us - start_us;
      during += t > 700000 && t < 1200000;
    }
    EXPECT_GE(during, 10) << "device " << d;
  }
  int jumped = 0;
  for (const LiveBodyFrame& f : by_device[1]) {
    const std::int64_t t = f.host_timestamp_us - start_us;
    EXPECT_FALSE(t > 750000 && t < 1250000) << "device 1 delivered while unplugged";
    jumped += f.frame.device_timestamp.count() > 5000000;
  }
  EXPECT_GE(jumped, 5) << "no frame after the replug (with its clock jump)";
}

TEST_F(LiveRigTest, ASubordinateWithoutSyncSignalIsAnErrorNamingItAndTheCable) {
  StandinRig script = Chain(3, 3.0);
  script.devices[2].no_sync_signal = true;
  Script(script);
  std::unique_ptr<LiveRig> rig = OpenRig(LiveRigOptions());
  ASSERT_NE(rig, nullptr);
  const std::int64_t start_us = HostNowUs();
  const Status status = rig->Start();
  const std::int64_t took_us = HostNowUs() - start_us;
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("device 2 (SIM000000002)"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("sync"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("no capture 2 s after the master started"), std::string::npos)
      << status.message();
  EXPECT_LT(took_us, 2500000 + 500000);
  EXPECT_TRUE(rig->frames().closed());  // everything stopped
  int stops = 0;
  for (const std::string& line : LogLines()) stops += Is(line, "k4a_device_stop_cameras");
  EXPECT_EQ(stops, 3);
}

TEST_F(LiveRigTest, AStalledTrackerDropsCapturesAndTheQueueStaysBounded) {
  StandinRig script = Chain(2, 2.0);
  script.devices[0].tracker_stall_at_s = 0.3;
  script.devices[0].tracker_stall_s = 0.8;
  Script(script);
  LiveRigOptions options;
  options.frame_queue_capacity = 8;
  std::unique_ptr<LiveRig> rig = OpenRig(options);
  ASSERT_NE(rig, nullptr);
  const std::int64_t start_us = HostNowUs();
  ASSERT_TRUE(rig->Start().ok());
  // Nobody reads the frames for 1.2 s: the queue drops its oldest.
  std::size_t largest = 0;
  while (HostNowUs() < start_us + 1200000) {
    largest = std::max(largest, rig->frames().size());
    std::this_thread::sleep_for(milliseconds(5));
  }
  std::vector<LiveBodyFrame> frames;
  const std::int64_t end_us = start_us + 1900000;
  LiveBodyFrame frame;
  while (HostNowUs() < end_us) {
    largest = std::max(largest, rig->frames().size());
    if (rig->frames().Pop(&frame, milliseconds(20)) == PopResult::kItem) frames.push_back(frame);
  }
  const std::vector<LiveRig::DeviceHealth> health = rig->health();
  rig->Stop();
  EXPECT_LE(largest, 8u);
  EXPECT_LE(rig->frames().high_water(), 8u);
  EXPECT_GT(rig->frames().dropped(), 0);
  EXPECT_GE(health[0].tracker_dropped, 15);  // ~0.8 s at 30 fps, less the tracker's 3-deep queue
  EXPECT_EQ(health[1].tracker_dropped, 0);
  // The capture thread kept running: device 0 delivered again after the stall, its sequence showing the gap.
  std::int64_t last_sequence = -1;
  for (const LiveBodyFrame& f : frames) {
    if (f.frame.device_index == 0) last_sequence = std::max(last_sequence, f.sequence);
  }
  EXPECT_GE(last_sequence, 45) << "device 0's captures stopped";
  bool warned = false, dropped_event = false;
  for (const RigEvent& event : Drain(rig->events())) {
    warned |= event.kind == RigEventKind::kWarning && event.device_index == 0 &&
              event.text.find("body tracker returned no result") != std::string::npos;
    dropped_event |= event.kind == RigEventKind::kDrop && event.device_index == 0 && event.count > 0;
  }
  EXPECT_TRUE(warned);
  EXPECT_TRUE(dropped_event);
}

TEST_F(LiveRigTest, AMissingLibk4abtNamesTheLibraryAndTheVariable) {
  StatusOr<std::shared_ptr<const K4aLibrary>> k4a = K4aLibrary::Load(kK4aStandin);
  ASSERT_TRUE(k4a.ok());
  StatusOr<std::shared_ptr<const K4abtLibrary>> missing =
      K4abtLibrary::Load(*k4a, "libk4abt-not-here.so.1.1");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("'libk4abt-not-here.so.1.1'"), std::string::npos);
  EXPECT_NE(missing.status().message().find("libk4abt.so.1.1"), std::string::npos);
  EXPECT_NE(missing.status().message().find(kK4abtLibraryVariable), std::string::npos);
  setenv(kK4abtLibraryVariable, kK4abtStandin.c_str(), 1);
  StatusOr<std::shared_ptr<const K4abtLibrary>> from_variable = K4abtLibrary::Load(*k4a);
  ASSERT_TRUE(from_variable.ok()) << from_variable.status().message();
  EXPECT_TRUE((*from_variable)->is_standin());
  EXPECT_NE((*from_variable)->path().find("libk4abt.so.1.1"), std::string::npos);
  // A library without the tracker's functions names the first one missing.
  StatusOr<std::shared_ptr<const K4abtLibrary>> wrong = K4abtLibrary::Load(*k4a, kK4aStandin);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("k4abt_tracker_create"), std::string::npos);
}

// The stand-in libk4a itself, through the declared API: the SDK's rejections, the chain's pacing, timeouts,
// an unplug leaving the installed list.
TEST_F(LiveRigTest, TheStandinPacesTheChainAndRejectsWhatTheSdkRejects) {
  StandinRig script = Chain(2, 0.3);
  script.devices[1].unplug_at_s = 0.6;
  Script(script);
  StatusOr<std::shared_ptr<const K4aLibrary>> k4a = K4aLibrary::Load(kK4aStandin);
  ASSERT_TRUE(k4a.ok());
  const K4aApi& api = (*k4a)->api();
  ASSERT_EQ(api.device_get_installed_count(), 2u);
  k4a::k4a_device_t master = nullptr, sub = nullptr;
  ASSERT_EQ(api.device_open(0, &master), k4a::K4A_RESULT_SUCCEEDED);
  ASSERT_EQ(api.device_open(1, &sub), k4a::K4A_RESULT_SUCCEEDED);
  k4a::k4a_device_t again = nullptr;
  EXPECT_EQ(api.device_open(1, &again), k4a::K4A_RESULT_FAILED);  // one handle per device
  k4a::k4a_device_configuration_t config{};
  config.color_format = k4a::K4A_IMAGE_FORMAT_COLOR_MJPG;
  config.color_resolution = k4a::K4A_COLOR_RESOLUTION_720P;
  config.depth_mode = k4a::K4A_DEPTH_MODE_NFOV_UNBINNED;
  config.camera_fps = k4a::K4A_FRAMES_PER_SECOND_30;
  const auto start = [&](k4a::k4a_device_t device,
                         k4a::k4a_wired_sync_mode_t mode,
                         std::int32_t depth_delay,
                         std::uint32_t subordinate_delay) {
    k4a::k4a_device_configuration_t c = config;
    c.wired_sync_mode = mode;
    c.depth_delay_off_color_usec = depth_delay;
    c.subordinate_delay_off_master_usec = subordinate_delay;
    return api.device_start_cameras(device, &c);
  };
  // Master 0 has no sync-in cable, subordinate 1 no sync-out cable.
  EXPECT_EQ(start(master, k4a::K4A_WIRED_SYNC_MODE_SUBORDINATE, 0, 0), k4a::K4A_RESULT_FAILED);
  EXPECT_EQ(start(sub, k4a::K4A_WIRED_SYNC_MODE_MASTER, 0, 0), k4a::K4A_RESULT_FAILED);
  EXPECT_EQ(start(sub, k4a::K4A_WIRED_SYNC_MODE_SUBORDINATE, 40000, 0), k4a::K4A_RESULT_FAILED);
  EXPECT_EQ(start(sub, k4a::K4A_WIRED_SYNC_MODE_SUBORDINATE, 0, 40000), k4a::K4A_RESULT_FAILED);
  EXPECT_EQ(start(master, k4a::K4A_WIRED_SYNC_MODE_MASTER, 0, 160), k4a::K4A_RESULT_FAILED);
  k4a::k4a_device_configuration_t no_color = config;
  no_color.color_resolution = k4a::K4A_COLOR_RESOLUTION_OFF;
  no_color.wired_sync_mode = k4a::K4A_WIRED_SYNC_MODE_MASTER;
  EXPECT_EQ(api.device_start_cameras(master, &no_color), k4a::K4A_RESULT_FAILED);
  k4a::k4a_capture_t capture = nullptr;
  EXPECT_EQ(api.device_get_capture(sub, &capture, 0), k4a::K4A_WAIT_RESULT_FAILED);  // not started
  ASSERT_EQ(start(sub, k4a::K4A_WIRED_SYNC_MODE_SUBORDINATE, 160, 0), k4a::K4A_RESULT_SUCCEEDED);
  EXPECT_EQ(start(sub, k4a::K4A_WIRED_SYNC_MODE_SUBORDINATE, 160, 0), k4a::K4A_RESULT_FAILED);  // twice
  // A subordinate delivers nothing before its master starts.
  EXPECT_EQ(api.device_get_capture(sub, &capture, 150), k4a::K4A_WAIT_RESULT_TIMEOUT);
  ASSERT_EQ(start(master, k4a::K4A_WIRED_SYNC_MODE_MASTER, 0, 0), k4a::K4A_RESULT_SUCCEEDED);
  const std::int64_t master_start_us = HostNowUs();
  int captures = 0;
  for (; api.device_get_capture(sub, &capture, captures == 0 ? k4a::K4A_WAIT_INFINITE : 100) ==
         k4a::K4A_WAIT_RESULT_SUCCEEDED;
       ++captures) {
    k4a::k4a_image_t depth = api.capture_get_depth_image(capture);
    ASSERT_NE(depth, nullptr);
    // Paced in real time from the master's first timestamp.
    const std::int64_t timestamp_us = static_cast<std::int64_t>(api.image_get_device_timestamp_usec(depth));
    EXPECT_EQ(timestamp_us, ScriptFrame(1, captures).device_timestamp.count());
    EXPECT_GE(HostNowUs() - master_start_us,
              timestamp_us - ScriptFrame(0, 0).device_timestamp.count() - 2000);
    api.image_release(depth);
    api.capture_release(capture);
  }
  EXPECT_EQ(captures, 9);  // 0.3 s; then the script's frames have run out: a timeout
  EXPECT_EQ(api.device_start_imu(sub), k4a::K4A_RESULT_SUCCEEDED);
  k4a::k4a_imu_sample_t sample{};
  EXPECT_EQ(api.device_get_imu_sample(sub, &sample, 100), k4a::K4A_WAIT_RESULT_SUCCEEDED);
  EXPECT_NEAR(sample.acc_sample.xyz.x, -9.81f, 0.05f);
  // Unplugged at 0.6 s: its handle fails and it leaves the installed list.
  std::this_thread::sleep_for(milliseconds(700) - std::chrono::microseconds(HostNowUs() - master_start_us));
  EXPECT_EQ(api.device_get_capture(sub, &capture, 50), k4a::K4A_WAIT_RESULT_FAILED);
  EXPECT_EQ(api.device_get_imu_sample(sub, &sample, 0), k4a::K4A_WAIT_RESULT_FAILED);
  EXPECT_EQ(api.device_get_installed_count(), 1u);
  api.device_stop_cameras(master);
  api.device_close(sub);
  api.device_close(master);
}

TEST_F(LiveRigTest, ARigScriptRoundTripsAndAnUnreadableOneMeansNoDevices) {
  Script(Chain(2, 0.2));
  StatusOr<std::shared_ptr<const K4aLibrary>> k4a = K4aLibrary::Load(kK4aStandin);
  ASSERT_TRUE(k4a.ok());
  StatusOr<std::vector<ConnectedDevice>> devices = ListConnectedDevices(**k4a);
  ASSERT_TRUE(devices.ok());
  ASSERT_EQ(devices->size(), 2u);
  EXPECT_EQ((*devices)[1].serial, "SIM000000001");
  EXPECT_TRUE((*devices)[1].sync_in);
  EXPECT_FALSE((*devices)[1].sync_out);
  const fs::path broken = dir_ / "broken.kmsr";
  std::ofstream(broken) << "KMSR\x01";
  setenv(kStandinRigVariable, broken.c_str(), 1);
  devices = ListConnectedDevices(**k4a);
  ASSERT_TRUE(devices.ok());
  EXPECT_TRUE(devices->empty());
}

}  // namespace
}  // namespace kinmocap
