// libFuzzer target for the servers' request handling (sinks/http_server.h HttpServer::Answer: Boost.Beast's
// parser with kinmocap's limits, then the routing and token rules): never crash; every answer is an HTTP/1.x
// response with one of the statuses the server gives (200, 400, 403, 404, 405); a 200 only for a GET or HEAD
// of a served path by a request that carries the token.
#include "kinmocap/sinks/http_server.h"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

namespace {

constexpr std::string_view kToken = "0123456789abcdef0123456789abcdef";

kinmocap::HttpServer& Server() {
  static kinmocap::HttpServer* server = [] {
    auto* s = new kinmocap::HttpServer();
    s->AddResource("/", {"text/html; charset=utf-8", std::make_shared<const std::string>("<p>page</p>")});
    s->AddResource("/take.json", {"application/json", std::make_shared<const std::string>("{}")});
    return s;
  }();
  return *server;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view request(reinterpret_cast<const char*>(data), size);
  kinmocap::HttpServerOptions options;
  options.token = std::string(kToken);
  const std::string answer = Server().Answer(request, options);
  if (answer.empty()) return 0;  // an incomplete request
  if (answer.rfind("HTTP/1.", 0) != 0 || answer.size() < 12) __builtin_trap();
  const std::string status = answer.substr(9, 3);
  if (status != "200" && status != "400" && status != "403" && status != "404" && status != "405")
    __builtin_trap();
  if (status == "200" && request.find(kToken) == std::string_view::npos) __builtin_trap();
  return 0;
}
