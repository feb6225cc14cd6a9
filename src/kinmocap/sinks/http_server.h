// File: http_server.h
// -----------------------------------------------------------------------------
// A small HTTP/1.1 server for kinmocap's pages (the 3-D viewer, later the live
// streams), built on Boost.Beast (boost/beast/http, RFC 9110/9112 as Beast
// implements them) and one Asio thread. It serves a fixed table of resources
// (path -> content type + bytes) to GET and HEAD; everything else is answered
// with 404 (unknown path), 405 (other methods) or 403 (missing token).
//
// Safety rules (docs/live.md, "Servers"):
//   - binds to 127.0.0.1 by default; any other address needs a token
//     (HttpServerOptions::Check fails without one) and every request must then
//     carry it, as `?token=...` or `Authorization: Bearer ...` (compared in
//     constant time);
//   - requests are bounded (header 16 KiB, body 64 KiB) and idle connections
//     closed after HttpServerOptions::idle_timeout_s; at most max_connections at a
//     time (more are closed at once);
//   - responses carry `Cache-Control: no-store` and `X-Content-Type-Options: nosniff`.
//
// Example:
//   HttpServer server;
//   server.AddResource("/", {"text/html; charset=utf-8", page});
//   KINMOCAP_ASSIGN_OR_RETURN(std::uint16_t port, server.Start({}));  // 127.0.0.1, port 8080
//   ...  // serves on its own thread until
//   server.Stop();
#pragma once

#include "kinmocap/util/status.h"

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

namespace kinmocap {

struct HttpServerOptions {
  std::string bind_address = "127.0.0.1";  // IPv4 or IPv6 literal; not loopback: needs `token`
  std::uint16_t port = 8080;               // 0: any free port (Start returns it)
  std::string token;                       // required from every request when not empty
  double idle_timeout_s = 30.0;            // a connection with no complete request for this long is closed
  int max_connections = 64;

  // The first problem, or Ok: a bad address, a non-loopback address without a token, bounds <= 0.
  Status Check() const;
};

struct HttpResource {
  std::string content_type;
  std::shared_ptr<const std::string> body;
};

// Counters since Start (for tests and the viewer's summary line).
struct HttpServerStats {
  std::uint64_t requests = 0;  // complete requests parsed
  std::uint64_t responses_ok = 0;
  std::uint64_t responses_refused = 0;  // 403, 404, 405, 400
};

class HttpServer {
 public:
  HttpServer();
  ~HttpServer();  // stops the server
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Adds or replaces a resource (before Start; the path starts with '/').
  void AddResource(const std::string& path, HttpResource resource);

  // Binds and starts serving on a background thread; returns the bound port. Once per server.
  StatusOr<std::uint16_t> Start(const HttpServerOptions& options);
  // Closes the listener and every connection, joins the thread. Idempotent.
  void Stop();

  HttpServerStats stats() const;

  // The response (status line, headers, body) the server sends for one request given as raw bytes, parsed
  // with the same limits and rules; no socket, the server need not be started (tests,
  // fuzz/http_request_fuzzer.cc). `options` as for Start (only the token is used). "" when the bytes are an
  // incomplete request.
  std::string Answer(std::string_view request_bytes, const HttpServerOptions& options);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// True for 127.0.0.0/8 and ::1.
bool IsLoopbackAddress(const std::string& address);

}  // namespace kinmocap
