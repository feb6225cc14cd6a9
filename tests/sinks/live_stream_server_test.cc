// The WebSocket live stream end to end on loopback: Boost.Beast's client side against LiveStreamServer on an
// HttpServer (messages, origin / host / token rules, a bad client closed alone, a slow client dropping only
// its own frames), and the message functions against known values.
#include "kinmocap/sinks/live_stream_server.h"

#include "kinmocap/sinks/http_server.h"

#include <atomic>
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cmath>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

namespace kinmocap {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

// A blocking WebSocket client.
class Client {
 public:
  // Connects and upgrades; `origin` empty: no Origin header. ok() tells whether the upgrade succeeded.
  Client(std::uint16_t port,
         const std::string& target = "/live",
         const std::string& origin = "",
         const std::string& host = "",
         int receive_buffer_bytes = 0)
      : ws_(io_) {
    tcp::socket& socket = beast::get_lowest_layer(ws_).socket();
    socket.open(tcp::v4());
    // Before connecting, so that the TCP window is negotiated small.
    if (receive_buffer_bytes > 0)
      socket.set_option(asio::socket_base::receive_buffer_size(receive_buffer_bytes));
    socket.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
    ws_.set_option(websocket::stream_base::decorator([origin](websocket::request_type& request) {
      if (!origin.empty()) request.set(beast::http::field::origin, origin);
    }));
    beast::error_code error;
    ws_.handshake(host.empty() ? "127.0.0.1:" + std::to_string(port) : host, target, error);
    ok_ = !error;
  }
  bool ok() const { return ok_; }

  // The next message, or nullopt when the connection closed (close_code() then says why) or after `timeout`
  // (the client is then unusable: a cancelled WebSocket read ends the stream).
  std::optional<nlohmann::json> Read(std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
    beast::flat_buffer buffer;
    bool done = false;
    beast::error_code error;
    ws_.async_read(buffer, [&](beast::error_code e, std::size_t) {
      done = true;
      error = e;
    });
    io_.restart();
    io_.run_for(timeout);
    if (!done) {
      beast::get_lowest_layer(ws_).cancel();
      io_.restart();
      io_.run();
      return std::nullopt;
    }
    if (error) return std::nullopt;
    return nlohmann::json::parse(beast::buffers_to_string(buffer.data()));
  }
  // The next message of `type`, skipping others.
  std::optional<nlohmann::json> ReadType(const std::string& type) {
    for (int i = 0; i < 1000; ++i) {
      std::optional<nlohmann::json> message = Read();
      if (!message) return std::nullopt;
      if ((*message)["type"] == type) return message;
    }
    return std::nullopt;
  }
  void Send(const std::string& text) {
    beast::error_code error;
    ws_.text(true);
    ws_.write(asio::buffer(text), error);
  }
  int close_code() const { return static_cast<int>(ws_.reason().code); }

 private:
  asio::io_context io_;
  websocket::stream<beast::tcp_stream> ws_;
  bool ok_ = false;
};

LiveStreamInfo TwoDeviceInfo() {
  LiveStreamInfo info;
  info.device_serials = {"000111", "000222"};
  // World from master colour: a 90° turn about Z and a 1 m lift, so the axes of the JSON are checked.
  info.world_from_master_color =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())), {0, 0, 1000});
  info.world_note = "world frame: test";
  return info;
}

std::shared_ptr<const LiveFrame> FrameWithBody(std::int64_t timestamp_us,
                                               std::uint32_t person,
                                               int bodies = 1) {
  LiveFrame frame;
  frame.fused.timestamp = std::chrono::microseconds(timestamp_us);
  frame.fused.devices_present = 0b11;
  FusedBody body;
  body.person_id = person;
  for (int j = 0; j < kNumJoints; ++j) {
    body.joints[j].position_mm = Eigen::Vector3f(10.0f * j, 100.0f, 2000.0f);
    body.joints[j].confidence = Confidence::kMedium;
    body.joints[j].sigma_mm = 12.5f;
  }
  for (int b = 0; b < bodies; ++b) frame.fused.bodies.push_back(body);
  AngleRow row;
  row.timestamp = frame.fused.timestamp;
  row.person_id = person;
  row.angles_deg[0] = 91.25;
  frame.angles.push_back(row);
  frame.fused_host_us = HostNowUs();
  return std::make_shared<const LiveFrame>(std::move(frame));
}

class LiveStreamServerTest : public ::testing::Test {
 protected:
  std::uint16_t Start(LiveStreamOptions stream_options = {}, const std::string& token = "") {
    stream_ = std::make_unique<LiveStreamServer>(&server_, stream_options);
    server_.AddResource("/", {"text/html", std::make_shared<const std::string>("<p>page</p>")});
    stream_->Begin(TwoDeviceInfo());
    HttpServerOptions options;
    options.port = 0;
    options.token = token;
    const StatusOr<std::uint16_t> port = server_.Start(options);
    EXPECT_TRUE(port.ok()) << port.status().message();
    return port.ok() ? *port : 0;
  }
  // Waits until the server counts `n` clients (the upgrade completes on its thread).
  void WaitForClients(int n) {
    for (int i = 0; i < 500 && stream_->Stats().clients != n; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ASSERT_EQ(stream_->Stats().clients, n);
  }
  HttpServer server_;
  std::unique_ptr<LiveStreamServer> stream_;
};

TEST_F(LiveStreamServerTest, SendsHelloThenEveryFrameInTheWorldFrame) {
  const std::uint16_t port = Start();
  Client client(port);
  ASSERT_TRUE(client.ok());
  const std::optional<nlohmann::json> hello = client.Read();
  ASSERT_TRUE(hello);
  EXPECT_EQ((*hello)["type"], "hello");
  EXPECT_EQ((*hello)["format"], "kinmocap live");
  EXPECT_EQ((*hello)["version"], 1);
  EXPECT_EQ((*hello)["device_serials"], nlohmann::json::array({"000111", "000222"}));
  EXPECT_EQ((*hello)["joint_names"].size(), 32u);
  EXPECT_EQ((*hello)["joint_names"][0], "PELVIS");
  EXPECT_EQ((*hello)["bones"].size(), 31u);
  EXPECT_EQ((*hello)["angle_names"][0], "A_right_elbow");
  WaitForClients(1);

  for (int k = 0; k < 5; ++k) stream_->Offer(FrameWithBody(1000 + k, 7));
  for (int k = 0; k < 5; ++k) {
    const std::optional<nlohmann::json> frame = client.Read();
    ASSERT_TRUE(frame);
    EXPECT_EQ((*frame)["type"], "frame");
    EXPECT_EQ((*frame)["seq"], k + 1);
    EXPECT_EQ((*frame)["t"], 1000 + k);
    EXPECT_EQ((*frame)["devices"], 3);
    const nlohmann::json& body = (*frame)["bodies"][0];
    EXPECT_EQ(body["id"], 7);
    // Joint 3 at (30, 100, 2000) in the master colour frame -> world (-100, 30, 3000) after the 90° turn and
    // lift -> JSON axes (x = y_w, y = z_w, z = x_w) = (30, 3000, -100).
    EXPECT_NEAR(body["p"][9].get<double>(), 30.0, 0.051);
    EXPECT_NEAR(body["p"][10].get<double>(), 3000.0, 0.051);
    EXPECT_NEAR(body["p"][11].get<double>(), -100.0, 0.051);
    EXPECT_EQ(body["c"][3], 2);
    EXPECT_NEAR(body["s"][3].get<double>(), 12.5, 0.051);
    EXPECT_NEAR(body["a"][0].get<double>(), 91.2, 0.051);  // 1 decimal (91.25 rounds to even)
    EXPECT_TRUE(body["a"][1].is_null());                   // an angle not measured
    EXPECT_GT((*frame)["wall_ms"].get<double>(), 1.6e12);
  }
  // A frame counts as sent when its write completes on the server's thread, which may come just after the
  // client has read it (CI's ASan run once read the stats at 4 of 5).
  LiveSinkStats stats = stream_->Stats();
  for (int i = 0; i < 200 && stats.sent < 5; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    stats = stream_->Stats();
  }
  EXPECT_EQ(stats.name, "websocket");
  EXPECT_EQ(stats.offered, 5);
  EXPECT_EQ(stats.sent, 5);
  EXPECT_EQ(stats.dropped, 0);
  EXPECT_GT(stats.latency_p99_ms, 0.0);
}

TEST_F(LiveStreamServerTest, HealthOnlyForClientsThatSubscribe) {
  const std::uint16_t port = Start();
  Client subscribed(port), plain(port);
  ASSERT_TRUE(subscribed.ok() && plain.ok());
  ASSERT_TRUE(subscribed.ReadType("hello"));
  ASSERT_TRUE(plain.ReadType("hello"));
  subscribed.Send(R"({"type":"subscribe","topics":["frames","health"]})");
  WaitForClients(2);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the subscription is read on the server
  LiveHealth health;
  health.fused_fps = 29.5;
  health.devices.push_back({"000111", true, 30.0, 12.0, 3});
  health.devices.push_back({"000222", false, 0.0, 0.0, 0});
  stream_->OfferHealth(health);
  stream_->Offer(FrameWithBody(5, 1));
  const std::optional<nlohmann::json> got = subscribed.ReadType("health");
  ASSERT_TRUE(got);
  EXPECT_DOUBLE_EQ((*got)["fused_fps"].get<double>(), 29.5);
  EXPECT_EQ((*got)["devices"][0]["dropped"], 3);
  EXPECT_EQ((*got)["devices"][1]["connected"], false);
  EXPECT_EQ((*got)["stream"]["clients"], 2);
  // The plain client's next message is the frame: no health for it.
  const std::optional<nlohmann::json> next = plain.Read();
  ASSERT_TRUE(next);
  EXPECT_EQ((*next)["type"], "frame");
}

TEST_F(LiveStreamServerTest, RefusesForeignOriginsHostsAndMissingTokens) {
  const std::uint16_t port = Start({}, "s3cret");
  const std::string self = "http://127.0.0.1:" + std::to_string(port);
  EXPECT_FALSE(Client(port, "/live").ok());  // no token
  EXPECT_TRUE(Client(port, "/live?token=s3cret").ok());
  EXPECT_TRUE(Client(port, "/live?token=s3cret", self).ok());  // the page this server serves
  EXPECT_FALSE(Client(port, "/live?token=s3cret", "http://evil.example").ok());
  EXPECT_FALSE(Client(port, "/live?token=s3cret", "null").ok());  // a sandboxed or file:// page
  // DNS rebinding: a foreign name that resolves to 127.0.0.1, same-origin from the browser's view.
  const std::string rebound = "evil.example:" + std::to_string(port);
  EXPECT_FALSE(Client(port, "/live?token=s3cret", "http://" + rebound, rebound).ok());
  EXPECT_TRUE(Client(port,
                     "/live?token=s3cret",
                     "http://localhost:" + std::to_string(port),
                     "localhost:" + std::to_string(port))
                  .ok());
  // Through a tunnel (ssh -L 9000:127.0.0.1:PORT) the browser names localhost with the tunnel's port.
  EXPECT_TRUE(Client(port, "/live?token=s3cret", "http://localhost:9000", "localhost:9000").ok());
  // The origin must still be the page's own (the Host the browser used).
  EXPECT_FALSE(Client(port, "/live?token=s3cret", "http://localhost:9000", "localhost:9001").ok());
  EXPECT_GE(server_.websocket_stats(kLiveStreamPath).refused, 5u);
}

TEST_F(LiveStreamServerTest, ABadClientMessageClosesThatClientOnly) {
  const std::uint16_t port = Start();
  Client bad(port), too_long(port), good(port);
  ASSERT_TRUE(bad.ok() && too_long.ok() && good.ok());
  for (Client* client : {&bad, &too_long, &good}) ASSERT_TRUE(client->ReadType("hello"));
  WaitForClients(3);
  bad.Send("this is not JSON");
  too_long.Send(R"({"type":"subscribe","topics":[)" + std::string(2000, ' ') + "]}");
  EXPECT_FALSE(bad.Read());
  EXPECT_EQ(bad.close_code(), 1008);  // policy violation
  EXPECT_FALSE(too_long.Read());
  EXPECT_EQ(too_long.close_code(), 1009);  // message too big
  WaitForClients(1);
  stream_->Offer(FrameWithBody(1, 1));
  const std::optional<nlohmann::json> frame = good.Read();
  ASSERT_TRUE(frame);
  EXPECT_EQ((*frame)["seq"], 1);
}

TEST_F(LiveStreamServerTest, ASlowClientDropsItsOwnOldestFramesOnly) {
  LiveStreamOptions options;
  options.client_queue_frames = 8;
  const std::uint16_t port = Start(options);
  Client slow(port, "/live", "", "", 4096), fast(port);
  ASSERT_TRUE(slow.ok() && fast.ok());
  ASSERT_TRUE(slow.ReadType("hello"));
  ASSERT_TRUE(fast.ReadType("hello"));
  WaitForClients(2);
  // ~12 kB per frame (5 bodies); 2000 frames: far more than the slow client's socket buffers hold.
  // The producer never runs more than kWindow frames ahead of the fast client (fewer than its queue
  // holds), so the fast client loses nothing however slow this machine or a sanitizer makes the
  // server, while the slow client, which reads nothing until the end, must lose frames.
  constexpr int kFrames = 2000;
  constexpr int kWindow = 4;
  std::atomic<int> received{0};
  std::atomic<bool> reader_done{false};
  std::thread producer([&] {
    for (int k = 0; k < kFrames && !reader_done; ++k) {
      while (k - received.load() > kWindow && !reader_done) {
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
      stream_->Offer(FrameWithBody(k, 1, 5));
    }
  });
  std::int64_t last_seq = 0, gaps = 0;
  while (received < kFrames) {
    const std::optional<nlohmann::json> frame = fast.Read();
    if (!frame) break;
    const std::int64_t seq = (*frame)["seq"];
    gaps += seq - last_seq - 1;
    last_seq = seq;
    ++received;
  }
  reader_done = true;
  producer.join();
  EXPECT_EQ(received.load(), kFrames);
  EXPECT_EQ(gaps, 0);
  const LiveSinkStats stats = stream_->Stats();
  EXPECT_GT(stats.dropped, 0);  // the slow client's
  EXPECT_EQ(stats.clients, 2);  // nobody was disconnected for being slow
  // What the slow client then reads has gaps (its oldest frames were dropped), and ends with the newest.
  std::int64_t slow_last = 0, slow_gaps = 0;
  while (true) {
    const std::optional<nlohmann::json> frame = slow.Read(std::chrono::milliseconds(500));
    if (!frame) break;
    const std::int64_t seq = (*frame)["seq"];
    if (slow_last > 0) slow_gaps += seq - slow_last - 1;
    slow_last = seq;
  }
  EXPECT_GT(slow_gaps, 0);
  EXPECT_EQ(slow_last, kFrames);
}

TEST(LiveStreamMessages, ClientMessages) {
  EXPECT_EQ(*ParseLiveClientMessage(R"({"type":"subscribe","topics":["frames","health"]})"),
            kLiveTopicFrames | kLiveTopicHealth);
  EXPECT_EQ(*ParseLiveClientMessage(R"({"topics":["health"],"type":"subscribe"})"), kLiveTopicHealth);
  EXPECT_EQ(*ParseLiveClientMessage(R"({"type":"subscribe","topics":[]})"), 0u);
  EXPECT_FALSE(ParseLiveClientMessage("").ok());
  EXPECT_FALSE(ParseLiveClientMessage("[]").ok());
  EXPECT_FALSE(ParseLiveClientMessage(R"({"type":"unsubscribe","topics":[]})").ok());
  EXPECT_FALSE(ParseLiveClientMessage(R"({"type":"subscribe","topics":["video"]})").ok());
  EXPECT_FALSE(ParseLiveClientMessage(R"({"type":"subscribe","topics":"frames"})").ok());
  EXPECT_FALSE(ParseLiveClientMessage(R"({"type":"subscribe","topics":[1]})").ok());
  EXPECT_FALSE(ParseLiveClientMessage(R"({"type":"subscribe","topics":[],"more":1})").ok());
  EXPECT_FALSE(ParseLiveClientMessage(R"({"type":"subscribe","topics":["frames"])").ok());
}

TEST(LiveStreamMessages, NonFiniteJointsAreSentAsUnseen) {
  LiveFrame frame = *FrameWithBody(0, 2);
  frame.fused.bodies[0].joints[5].position_mm.x() = std::numeric_limits<float>::quiet_NaN();
  frame.fused.bodies[0].joints[6].sigma_mm = std::numeric_limits<float>::infinity();
  const nlohmann::json json = nlohmann::json::parse(LiveFrameJson(frame, 9, Rigid3d::Identity(), 1.0));
  const nlohmann::json& body = json["bodies"][0];
  EXPECT_EQ(body["c"][5], 0);
  EXPECT_EQ(body["p"][15], 0.0);
  EXPECT_TRUE(body["s"][6].is_null());
  EXPECT_EQ(body["c"][4], 2);
  EXPECT_EQ(json["seq"], 9);
}

}  // namespace
}  // namespace kinmocap
