#include "kinmocap/sinks/http_server.h"

#include <atomic>
#include <boost/asio/ip/address.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/system/error_code.hpp>
#include <chrono>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

namespace kinmocap {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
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
  // Declared before the io_context: its destructor destroys pending sessions, which count down here.
  std::map<std::string, HttpResource> resources;
  HttpServerOptions options;
  std::atomic<int> connections{0};
  std::atomic<std::uint64_t> requests{0}, responses_ok{0}, responses_refused{0};
  bool started = false;
  bool stopped = false;  // after Stop: a server starts once
  asio::io_context io{1};
  std::unique_ptr<tcp::acceptor> acceptor;  // destroyed before the io_context
  std::thread thread;

  struct Session;
  void Accept();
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
    const http::request<http::string_body> request = parser->release();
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
  if (!options.token.empty()) {
    std::string presented = QueryValue(target, "token");
    const auto authorization = request.find(http::field::authorization);
    if (presented.empty() && authorization != request.end()) {
      const std::string_view value(authorization->value().data(), authorization->value().size());
      if (value.starts_with("Bearer ")) presented = std::string(value.substr(7));
    }
    if (!SameToken(presented, options.token))
      return refuse(http::status::forbidden, "forbidden: token required");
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

HttpServerStats HttpServer::stats() const {
  return {impl_->requests.load(), impl_->responses_ok.load(), impl_->responses_refused.load()};
}

}  // namespace kinmocap
