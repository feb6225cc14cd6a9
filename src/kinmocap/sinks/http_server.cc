#include "kinmocap/sinks/http_server.h"

#include "kinmocap/util/latency_window.h"

#include <algorithm>
#include <atomic>
#include <boost/asio/ip/address.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/system/error_code.hpp>
#include <cctype>
#include <chrono>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>
#include <vector>

namespace kinmocap {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

constexpr std::size_t kMaxHeaderBytes = 16 * 1024;
constexpr std::size_t kMaxBodyBytes = 64 * 1024;

// Constant-time comparison (the token must not leak through timing).
bool SameToken(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  const std::size_t n = std::max(a.size(), b.size());
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

// The value of `key` in a target's query string ("" when absent); no percent-decoding (tokens are
// URL-safe by construction: the viewer makes them from [0-9a-f]).
std::string QueryValue(std::string_view target, std::string_view key) {
  const std::size_t q = target.find('?');
  if (q == std::string_view::npos) return "";
  std::string_view query = target.substr(q + 1);
  while (!query.empty()) {
    const std::size_t amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    const std::size_t eq = pair.find('=');
    if (eq != std::string_view::npos && pair.substr(0, eq) == key) return std::string(pair.substr(eq + 1));
    if (amp == std::string_view::npos) break;
    query.remove_prefix(amp + 1);
  }
  return "";
}

std::string Lower(std::string_view text) {
  std::string lower(text);
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return lower;
}

std::int64_t SteadyNowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// The latencies of the last kLatencyWindow messages written (ms), for percentiles.
constexpr std::size_t kLatencyWindow = 4096;

}  // namespace

bool IsLoopbackAddress(const std::string& address) {
  boost::system::error_code error;
  const asio::ip::address parsed = asio::ip::make_address(address, error);
  return !error && parsed.is_loopback();
}

Status HttpServerOptions::Check() const {
  boost::system::error_code error;
  asio::ip::make_address(bind_address, error);
  if (error) return InvalidArgumentError("bind address '" + bind_address + "' is not an IP address");
  if (!IsLoopbackAddress(bind_address) && token.empty()) {
    return InvalidArgumentError("bind address " + bind_address +
                                " is not loopback: a token is required to expose the server");
  }
  if (!(idle_timeout_s > 0.0)) return InvalidArgumentError("idle timeout must be > 0 s");
  if (max_connections <= 0) return InvalidArgumentError("max connections must be > 0");
  return Status::Ok();
}

struct HttpServer::Impl {
  struct WsSession;
  // One WebSocket endpoint: its options, its clients (server thread only) and counters.
  struct WsEndpoint {
    WebSocketEndpoint options;
    std::map<std::uint64_t, std::weak_ptr<WsSession>> clients;  // server thread only
    std::uint64_t next_id = 0;                                  // server thread only
    std::atomic<int> connected{0};
    std::atomic<std::uint64_t> accepted{0}, refused{0}, published{0}, sent{0}, dropped{0};
    LatencyWindow latency{kLatencyWindow};
    void AddLatency(double ms) { latency.Add(ms); }
  };

  // Declared before the io_context: its destructor destroys pending sessions, which count down here.
  std::map<std::string, HttpResource> resources;
  std::map<std::string, std::unique_ptr<WsEndpoint>> websockets;  // fixed once started
  HttpServerOptions options;
  std::atomic<int> connections{0};
  std::atomic<std::uint64_t> requests{0}, responses_ok{0}, responses_refused{0};
  std::atomic<bool> started{false};
  bool stopped = false;  // after Stop: a server starts once
  asio::io_context io{1};
  std::unique_ptr<tcp::acceptor> acceptor;  // destroyed before the io_context
  std::thread thread;

  struct Session;
  void Accept();
  // The refusal (403) of a request that fails the token or Host rules, or of a WebSocket upgrade from a
  // foreign Origin; nullopt when it may go on.
  std::optional<http::response<http::string_body>> Refusal(const http::request<http::string_body>& request,
                                                           bool websocket);
  bool HostAllowed(std::string_view host) const;
  http::response<http::string_body> Respond(const http::request<http::string_body>& request);
  // The one 400 for a request the parser refused (malformed, or over the limits); closes the connection.
  http::response<http::string_body> BadRequest(const beast::error_code& error);
};

http::response<http::string_body> HttpServer::Impl::BadRequest(const beast::error_code& error) {
  ++responses_refused;
  http::response<http::string_body> response;
  response.result(http::status::bad_request);
  response.version(11);
  response.set(http::field::content_type, "text/plain; charset=utf-8");
  response.body() = "bad request: " + error.message() + "\n";
  response.keep_alive(false);
  response.prepare_payload();
  return response;
}

// One WebSocket client: reads its messages, writes the queue one message at a time (server thread only).
struct HttpServer::Impl::WsSession : std::enable_shared_from_this<WsSession> {
  WsSession(Impl* server_in, WsEndpoint* endpoint_in, tcp::socket socket)
      : server(server_in), endpoint(endpoint_in), ws(std::move(socket)) {
    ++server->connections;
  }
  ~WsSession() {
    if (registered) --endpoint->connected;
    --server->connections;
  }

  Impl* server;
  WsEndpoint* endpoint;
  websocket::stream<beast::tcp_stream> ws;
  beast::flat_buffer buffer;
  std::uint64_t id = 0;
  bool registered = false;
  std::uint32_t topics = 0;
  struct Outgoing {
    std::shared_ptr<const std::string> message;
    std::int64_t published_us = 0;
  };
  std::deque<Outgoing> queue;  // waiting
  Outgoing writing;            // being written (its bytes must live until the write completes)
  bool write_pending = false;
  bool closing = false;

  void Run(http::request<http::string_body> request) {
    beast::get_lowest_layer(ws).expires_never();
    // Frames go out as they come: no Nagle delay behind an unacknowledged one.
    beast::error_code ignored;
    beast::get_lowest_layer(ws).socket().set_option(tcp::no_delay(true), ignored);
    ws.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& response) { response.set(http::field::server, "kinmocap"); }));
    ws.read_message_max(endpoint->options.max_client_message_bytes);
    ws.async_accept(request, [self = shared_from_this()](beast::error_code error) { self->OnAccept(error); });
  }

  void OnAccept(beast::error_code error) {
    if (error) return;
    id = ++endpoint->next_id;
    topics = endpoint->options.initial_topics;
    endpoint->clients[id] = weak_from_this();
    registered = true;
    ++endpoint->connected;
    ++endpoint->accepted;
    if (endpoint->options.hello) {
      std::shared_ptr<const std::string> hello = endpoint->options.hello();
      if (hello) Enqueue(std::move(hello), SteadyNowUs(), /*counted=*/false);
    }
    Read();
  }

  void Read() {
    ws.async_read(buffer,
                  [self = shared_from_this()](beast::error_code error, std::size_t) { self->OnRead(error); });
  }

  void OnRead(beast::error_code error) {
    if (error == websocket::error::message_too_big) {
      Close(websocket::close_code::too_big, "message too big");
      return;
    }
    if (error) {
      Unregister();
      return;
    }
    if (!ws.got_text()) {
      Close(websocket::close_code::policy_error, "text messages only");
      return;
    }
    const std::string message = beast::buffers_to_string(buffer.data());
    buffer.consume(buffer.size());
    StatusOr<std::uint32_t> next =
        endpoint->options.on_message ? endpoint->options.on_message(message, topics)
                                     : StatusOr<std::uint32_t>(InvalidArgumentError("no messages expected"));
    if (!next.ok()) {
      Close(websocket::close_code::policy_error, std::string(next.status().message()));
      return;
    }
    topics = *next;
    Read();
  }

  // `counted`: a published message (counts in sent / dropped / latency), not the hello.
  void Enqueue(std::shared_ptr<const std::string> message, std::int64_t published_us, bool counted = true) {
    if (closing) return;
    if (queue.size() >= endpoint->options.queue_messages) {
      queue.pop_front();
      ++endpoint->dropped;
    }
    queue.push_back({std::move(message), counted ? published_us : -1});
    if (!write_pending) WriteNext();
  }

  void WriteNext() {
    if (queue.empty() || closing) {
      write_pending = false;
      return;
    }
    writing = std::move(queue.front());
    queue.pop_front();
    write_pending = true;
    ws.text(true);
    ws.async_write(
        asio::buffer(*writing.message),
        [self = shared_from_this()](beast::error_code error, std::size_t) { self->OnWrite(error); });
  }

  void OnWrite(beast::error_code error) {
    write_pending = false;
    if (error) {
      Unregister();
      return;
    }
    if (writing.published_us >= 0) {
      ++endpoint->sent;
      endpoint->AddLatency(static_cast<double>(SteadyNowUs() - writing.published_us) / 1e3);
    }
    writing = {};
    WriteNext();
  }

  // Closes this client only, with a close frame saying why.
  void Close(websocket::close_code code, const std::string& reason) {
    if (closing) return;
    ++endpoint->refused;
    closing = true;
    queue.clear();
    Unregister();
    websocket::close_reason why(code, reason.substr(0, 120));  // a control frame holds at most 123 bytes
    ws.async_close(why, [self = shared_from_this()](beast::error_code) {});
  }

  void Unregister() {
    if (id != 0) endpoint->clients.erase(id);
    id = 0;
  }
};

struct HttpServer::Impl::Session : std::enable_shared_from_this<Session> {
  Session(Impl* server_in, tcp::socket socket) : server(server_in), stream(std::move(socket)) {}
  ~Session() { --server->connections; }

  Impl* server;
  beast::tcp_stream stream;
  beast::flat_buffer buffer;
  std::unique_ptr<http::request_parser<http::string_body>> parser;
  http::response<http::string_body> response;

  void Read() {
    parser = std::make_unique<http::request_parser<http::string_body>>();
    parser->header_limit(kMaxHeaderBytes);
    parser->body_limit(kMaxBodyBytes);
    stream.expires_after(
        std::chrono::milliseconds(static_cast<long long>(server->options.idle_timeout_s * 1e3)));
    http::async_read(
        stream, buffer, *parser, [self = shared_from_this()](beast::error_code error, std::size_t) {
          self->OnRead(error);
        });
  }

  void OnRead(beast::error_code error) {
    if (error == http::error::end_of_stream || error == beast::error::timeout ||
        error == asio::error::operation_aborted) {
      Close();
      return;
    }
    if (error) {
      // A malformed or oversized request: one 400, then the connection is closed.
      response = server->BadRequest(error);
      Write(false);
      return;
    }
    ++server->requests;
    http::request<http::string_body> request = parser->release();
    if (websocket::is_upgrade(request)) {
      const std::string_view target(request.target().data(), request.target().size());
      const auto endpoint = server->websockets.find(std::string(target.substr(0, target.find('?'))));
      if (endpoint != server->websockets.end()) {
        if (std::optional<http::response<http::string_body>> refusal = server->Refusal(request, true)) {
          ++endpoint->second->refused;
          response = std::move(*refusal);
          Write(false);
          return;
        }
        ++server->responses_ok;
        std::make_shared<WsSession>(server, endpoint->second.get(), stream.release_socket())
            ->Run(std::move(request));
        return;
      }
    }
    response = server->Respond(request);
    response.keep_alive(request.keep_alive());
    Write(request.keep_alive());
  }

  void Write(bool keep_alive) {
    http::async_write(
        stream, response, [self = shared_from_this(), keep_alive](beast::error_code error, std::size_t) {
          if (error || !keep_alive) {
            self->Close();
            return;
          }
          self->Read();
        });
  }

  void Close() {
    beast::error_code ignored;
    stream.socket().shutdown(tcp::socket::shutdown_send, ignored);
    stream.socket().close(ignored);
  }
};

void HttpServer::Impl::Accept() {
  acceptor->async_accept(asio::make_strand(io), [this](beast::error_code error, tcp::socket socket) {
    if (error == asio::error::operation_aborted || !acceptor->is_open()) return;
    if (!error) {
      if (connections.load() >= options.max_connections) {
        beast::error_code ignored;
        socket.close(ignored);
      } else {
        ++connections;
        std::make_shared<Session>(this, std::move(socket))->Read();
      }
    }
    Accept();
  });
}

bool HttpServer::Impl::HostAllowed(std::string_view host) const {
  // The name only: a rebinding page names its own host, whatever the port; a tunnel (ssh -L
  // 9000:127.0.0.1:8080) names localhost with its own port.
  std::string_view name = host;
  if (name.starts_with('[')) {
    const std::size_t close = name.find(']');
    if (close == std::string_view::npos) return false;
    name = name.substr(1, close - 1);
  } else {
    const std::size_t colon = name.rfind(':');
    if (colon != std::string_view::npos) name = name.substr(0, colon);
  }
  return Lower(name) == "localhost" || IsLoopbackAddress(std::string(name));
}

std::optional<http::response<http::string_body>> HttpServer::Impl::Refusal(
    const http::request<http::string_body>& request, bool websocket_upgrade) {
  const auto refuse = [&](const std::string& text) {
    ++responses_refused;
    http::response<http::string_body> response;
    response.version(request.version());
    response.result(http::status::forbidden);
    response.set(http::field::server, "kinmocap");
    response.set(http::field::cache_control, "no-store");
    response.set(http::field::content_type, "text/plain; charset=utf-8");
    response.body() = text + "\n";
    response.prepare_payload();
    return std::optional<http::response<http::string_body>>(std::move(response));
  };
  const std::string_view target(request.target().data(), request.target().size());
  if (!options.token.empty()) {
    std::string presented = QueryValue(target, "token");
    const auto authorization = request.find(http::field::authorization);
    if (presented.empty() && authorization != request.end()) {
      const std::string_view value(authorization->value().data(), authorization->value().size());
      if (value.starts_with("Bearer ")) presented = std::string(value.substr(7));
    }
    if (!SameToken(presented, options.token)) return refuse("forbidden: token required");
  }
  const auto host = request.find(http::field::host);
  const std::string_view host_value = host == request.end()
                                          ? std::string_view()
                                          : std::string_view(host->value().data(), host->value().size());
  if (IsLoopbackAddress(options.bind_address) && host != request.end() && !HostAllowed(host_value)) {
    return refuse("forbidden: this server answers to 127.0.0.1, localhost or [::1] only");
  }
  if (websocket_upgrade) {
    const auto origin = request.find(http::field::origin);
    if (origin != request.end()) {
      const std::string presented = Lower(std::string_view(origin->value().data(), origin->value().size()));
      if (host == request.end() || presented != "http://" + Lower(host_value)) {
        return refuse("forbidden: a WebSocket from another page's origin");
      }
    }
  }
  return std::nullopt;
}

http::response<http::string_body> HttpServer::Impl::Respond(const http::request<http::string_body>& request) {
  http::response<http::string_body> response;
  response.version(request.version());
  response.set(http::field::server, "kinmocap");
  response.set(http::field::cache_control, "no-store");
  response.set("X-Content-Type-Options", "nosniff");
  const auto refuse = [&](http::status status, const std::string& text) {
    ++responses_refused;
    response.result(status);
    response.set(http::field::content_type, "text/plain; charset=utf-8");
    response.body() = text + "\n";
    response.prepare_payload();
    return response;
  };
  const std::string_view target(request.target().data(), request.target().size());
  if (std::optional<http::response<http::string_body>> refusal = Refusal(request, false)) {
    refusal->keep_alive(request.keep_alive());
    return std::move(*refusal);
  }
  if (request.method() != http::verb::get && request.method() != http::verb::head) {
    response.set(http::field::allow, "GET, HEAD");
    return refuse(http::status::method_not_allowed, "method not allowed");
  }
  const std::string path(target.substr(0, target.find('?')));
  const auto it = resources.find(path);
  if (it == resources.end()) return refuse(http::status::not_found, "not found: " + path);
  ++responses_ok;
  response.result(http::status::ok);
  response.set(http::field::content_type, it->second.content_type);
  if (request.method() == http::verb::head) {
    response.content_length(it->second.body->size());
  } else {
    response.body() = *it->second.body;
    response.prepare_payload();
  }
  return response;
}

HttpServer::HttpServer() : impl_(std::make_unique<Impl>()) {}
HttpServer::~HttpServer() { Stop(); }

void HttpServer::AddResource(const std::string& path, HttpResource resource) {
  impl_->resources[path] = std::move(resource);
}

StatusOr<std::uint16_t> HttpServer::Start(const HttpServerOptions& options) {
  if (impl_->started || impl_->stopped) {
    return FailedPreconditionError("the HTTP server is already started (a server starts once)");
  }
  KINMOCAP_RETURN_IF_ERROR(options.Check());
  Impl& s = *impl_;
  s.options = options;
  beast::error_code error;
  const tcp::endpoint endpoint(asio::ip::make_address(options.bind_address), options.port);
  auto acceptor = std::make_unique<tcp::acceptor>(s.io);
  const auto fail = [&](const char* what) -> Status {
    return UnavailableError(std::string("cannot ") + what + " " + options.bind_address + ":" +
                            std::to_string(options.port) + ": " + error.message());
  };
  acceptor->open(endpoint.protocol(), error);
  if (error) return fail("open a socket for");
  acceptor->set_option(asio::socket_base::reuse_address(true), error);
  acceptor->bind(endpoint, error);
  if (error) return fail("listen on");
  acceptor->listen(asio::socket_base::max_listen_connections, error);
  if (error) return fail("listen on");
  const std::uint16_t port = acceptor->local_endpoint().port();
  s.acceptor = std::move(acceptor);
  s.Accept();
  s.started = true;
  s.thread = std::thread([&s] { s.io.run(); });
  return port;
}

void HttpServer::Stop() {
  Impl& s = *impl_;
  if (!s.started) return;
  asio::post(s.io, [&s] {
    beast::error_code ignored;
    s.acceptor->close(ignored);
  });
  s.io.stop();
  if (s.thread.joinable()) s.thread.join();
  s.started = false;
  s.stopped = true;
}

std::string HttpServer::Answer(std::string_view request_bytes, const HttpServerOptions& options) {
  Impl& s = *impl_;
  if (!s.started) s.options = options;
  http::request_parser<http::string_body> parser;
  parser.header_limit(kMaxHeaderBytes);
  parser.body_limit(kMaxBodyBytes);
  parser.eager(true);
  beast::error_code error;
  std::size_t offset = 0;
  while (!parser.is_done() && offset < request_bytes.size()) {
    const std::size_t used =
        parser.put(asio::buffer(request_bytes.data() + offset, request_bytes.size() - offset), error);
    offset += used;
    if (error == http::error::need_more) {
      if (used == 0) break;
      error = {};
      continue;
    }
    if (error) break;
  }
  http::response<http::string_body> response;
  if (error && error != http::error::need_more) {
    response = s.BadRequest(error);
  } else if (!parser.is_done()) {
    return "";
  } else {
    ++s.requests;
    response = s.Respond(parser.get());
  }
  std::ostringstream text;
  text << response;
  return text.str();
}

void HttpServer::AddWebSocket(const std::string& path, WebSocketEndpoint endpoint) {
  auto state = std::make_unique<Impl::WsEndpoint>();
  state->options = std::move(endpoint);
  impl_->websockets[path] = std::move(state);
}

void HttpServer::Publish(const std::string& path,
                         std::uint32_t topics,
                         std::int64_t published_us,
                         std::function<std::shared_ptr<const std::string>()> make) {
  Impl& s = *impl_;
  const auto it = s.websockets.find(path);
  if (it == s.websockets.end() || !s.started) return;
  Impl::WsEndpoint* endpoint = it->second.get();
  ++endpoint->published;
  asio::post(s.io, [endpoint, topics, published_us, make = std::move(make)] {
    std::shared_ptr<const std::string> message;
    // Enqueue may start a write whose failure unregisters a client: iterate over a copy.
    const auto clients = endpoint->clients;
    for (const auto& [id, weak] : clients) {
      const std::shared_ptr<Impl::WsSession> client = weak.lock();
      if (!client || (client->topics & topics) == 0) continue;
      if (!message) message = make();
      if (!message) return;
      client->Enqueue(message, published_us);
    }
  });
}

WebSocketStats HttpServer::websocket_stats(const std::string& path) const {
  WebSocketStats stats;
  const auto it = impl_->websockets.find(path);
  if (it == impl_->websockets.end()) return stats;
  const Impl::WsEndpoint& e = *it->second;
  stats.clients = e.connected.load();
  stats.accepted = e.accepted.load();
  stats.refused = e.refused.load();
  stats.published = e.published.load();
  stats.sent = e.sent.load();
  stats.dropped = e.dropped.load();
  const LatencyWindow::Summary latency = e.latency.Summarize();
  stats.latency_p50_ms = latency.p50_ms;
  stats.latency_p99_ms = latency.p99_ms;
  stats.latency_max_ms = latency.max_ms;
  return stats;
}

HttpServerStats HttpServer::stats() const {
  return {impl_->requests.load(), impl_->responses_ok.load(), impl_->responses_refused.load()};
}

}  // namespace kinmocap
