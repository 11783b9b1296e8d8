#include "client/view/view_server.h"

#include <civetweb.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "client/view/view_assets.h"

namespace sph::view {
namespace {

const char* reason(int code) {
  switch (code) {
    case 200:
      return "OK";
    case 403:
      return "Forbidden";
    case 404:
      return "Not Found";
    default:
      return "Bad Request";
  }
}

// `extra`: more header lines, each ending in \r\n.
void reply(mg_connection* conn, int code, const char* mime, const std::string& body,
           const std::string& extra = "") {
  mg_printf(conn,
            "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\n"
            "Cache-Control: no-store\r\n%sConnection: close\r\n\r\n",
            code, reason(code), mime, body.size(), extra.c_str());
  mg_write(conn, body.data(), body.size());
}

bool constant_time_equal(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

struct Connection {
  uint64_t last_sent = 0;  // sequence of the last message sent
};

}  // namespace

absl::StatusOr<std::unique_ptr<ViewServer>> ViewServer::start(ServerOptions options) {
  // civetweb counts these calls; each server holds the library for its life.
  mg_init_library(MG_FEATURES_WEBSOCKET);
  std::unique_ptr<ViewServer> s(new ViewServer());
  s->library_held_ = true;
  s->options_ = std::move(options);
  const std::string ports = absl::StrCat(s->options_.bind, ":", s->options_.port);
  // A worker thread per connection: a WebSocket keeps its thread while it is open.
  const char* config[] = {"listening_ports", ports.c_str(), "num_threads", "32",
                          // A page in a background tab asks for frames rarely; keep it.
                          "websocket_timeout_ms", "86400000", nullptr};
  mg_callbacks callbacks;
  std::memset(&callbacks, 0, sizeof callbacks);
  mg_init_data init;
  std::memset(&init, 0, sizeof init);
  init.callbacks = &callbacks;
  init.user_data = s.get();
  init.configuration_options = config;
  char text[256] = {0};
  unsigned code = 0;
  mg_error_data error;
  error.code = &code;
  error.text = text;
  error.text_buffer_size = sizeof text;
  s->ctx_ = mg_start2(&init, &error);
  if (s->ctx_ == nullptr) {
    return absl::UnavailableError(absl::StrCat(
        "cannot listen on ", ports, ": ", text[0] ? text : "civetweb failed to start",
        s->options_.port != 0 ? " (is the port in use? --port 0 picks a free one)" : ""));
  }
  mg_server_port listening[4];
  const int n = mg_get_server_ports(s->ctx_, 4, listening);
  s->port_ = n > 0 ? listening[0].port : s->options_.port;
  mg_set_request_handler(s->ctx_, "/", &ViewServer::on_http, s.get());
  mg_set_websocket_handler(s->ctx_, "/ws", &ViewServer::on_ws_connect, nullptr,
                           &ViewServer::on_ws_data, &ViewServer::on_ws_close, s.get());
  return s;
}

ViewServer::~ViewServer() {
  {
    std::lock_guard<std::mutex> lock(m_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (ctx_ != nullptr) mg_stop(ctx_);
  if (library_held_) mg_exit_library();
}

std::string ViewServer::url() const {
  const std::string host = options_.bind == "0.0.0.0" ? "127.0.0.1" : options_.bind;
  return absl::StrCat("http://", host, ":", port_, "/",
                      options_.token.empty() ? "" : "?token=" + options_.token);
}

std::string ViewServer::cookie_name() const { return absl::StrCat("sphview_", port_); }

bool ViewServer::authorized(const mg_connection* conn, bool* via_query) const {
  *via_query = false;
  if (options_.token.empty()) return true;
  const mg_request_info* req = mg_get_request_info(conn);
  // A token is 32 hex digits; room for a longer wrong one.
  char got[128] = {0};
  if (req->query_string != nullptr &&
      mg_get_var(req->query_string, std::strlen(req->query_string), "token", got, sizeof got) > 0 &&
      constant_time_equal(got, options_.token)) {
    *via_query = true;
    return true;
  }
  const char* cookies = mg_get_header(conn, "Cookie");
  std::memset(got, 0, sizeof got);
  return cookies != nullptr && mg_get_cookie(cookies, cookie_name().c_str(), got, sizeof got) > 0 &&
         constant_time_equal(got, options_.token);
}

void ViewServer::publish(std::string message) {
  auto m = std::make_shared<const std::string>(std::move(message));
  {
    std::lock_guard<std::mutex> lock(m_);
    latest_ = std::move(m);
    ++sequence_;
  }
  cv_.notify_all();
}

int ViewServer::connections() const {
  std::lock_guard<std::mutex> lock(m_);
  return connections_;
}

bool ViewServer::wait_newer(uint64_t* last, std::shared_ptr<const std::string>* out) {
  std::unique_lock<std::mutex> lock(m_);
  cv_.wait(lock, [&] { return stopping_ || (latest_ != nullptr && sequence_ > *last); });
  if (stopping_) return false;
  *out = latest_;
  *last = sequence_;
  return true;
}

int ViewServer::on_http(mg_connection* conn, void* self_ptr) {
  auto* self = static_cast<ViewServer*>(self_ptr);
  const mg_request_info* req = mg_get_request_info(conn);
  const std::string uri = req->local_uri ? req->local_uri : "/";
  const std::string method = req->request_method ? req->request_method : "GET";
  bool via_query = false;
  if (!self->authorized(conn, &via_query)) {
    reply(conn, 403, "text/plain",
          "this view needs its access token: open the URL sphctl view printed (with ?token=...)\n");
    return 403;
  }
  // The page's scripts and modules load without the query: a cookie carries the token to them.
  const std::string cookie =
      via_query ? absl::StrCat("Set-Cookie: ", self->cookie_name(), "=", self->options_.token,
                               "; Path=/; HttpOnly; SameSite=Strict\r\n")
                : "";
  if (uri == "/api/info") {
    reply(conn, 200, "application/json", self->options_.info ? self->options_.info() : "{}",
          cookie);
    return 200;
  }
  if (uri == "/api/state") {
    reply(conn, 200, "application/json", self->options_.state ? self->options_.state() : "{}",
          cookie);
    return 200;
  }
  if (uri == "/api/control") {
    if (method != "POST") {
      reply(conn, 400, "text/plain", "POST a control: play, pause or color-by NAME\n");
      return 400;
    }
    std::string body;
    char buf[512];
    int got;
    while (body.size() < 4096 && (got = mg_read(conn, buf, sizeof buf)) > 0) body.append(buf, got);
    const absl::Status st =
        self->options_.control
            ? self->options_.control(std::string(absl::StripAsciiWhitespace(body)))
            : absl::UnimplementedError("no controls");
    if (!st.ok()) {
      reply(conn, 400, "text/plain", std::string(st.message()) + "\n");
      return 400;
    }
    reply(conn, 200, "text/plain", "ok\n");
    return 200;
  }
  const std::string path = uri == "/" ? "/index.html" : uri;
  for (const Asset& a : assets()) {
    if (path == a.url) {
      mg_printf(conn,
                "HTTP/1.1 200 OK\r\nContent-Type: %s\r\nContent-Length: %zu\r\n"
                "Cache-Control: no-cache\r\n%sConnection: close\r\n\r\n",
                a.mime, a.size, cookie.c_str());
      mg_write(conn, a.data, a.size);
      return 200;
    }
  }
  reply(conn, 404, "text/plain", "not found: " + uri + "\n");
  return 404;
}

int ViewServer::on_ws_connect(const mg_connection* conn, void* self_ptr) {
  auto* self = static_cast<ViewServer*>(self_ptr);
  bool via_query = false;
  if (!self->authorized(conn, &via_query)) return 1;  // refused: civetweb closes it
  mg_set_user_connection_data(conn, new Connection());
  std::lock_guard<std::mutex> lock(self->m_);
  ++self->connections_;
  return 0;  // accept
}

int ViewServer::on_ws_data(mg_connection* conn, int opcode, char* data, size_t size,
                           void* self_ptr) {
  auto* self = static_cast<ViewServer*>(self_ptr);
  const int op = opcode & 0xf;
  if (op == MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE) return 0;
  if (op != MG_WEBSOCKET_OPCODE_TEXT || std::string(data, size) != "next") return 1;
  auto* c = static_cast<Connection*>(mg_get_user_connection_data(conn));
  std::shared_ptr<const std::string> message;
  // (This connection's own worker thread waits here; the others and the run go on.)
  if (c == nullptr || !self->wait_newer(&c->last_sent, &message)) return 0;
  return mg_websocket_write(conn, MG_WEBSOCKET_OPCODE_BINARY, message->data(), message->size()) > 0
             ? 1
             : 0;
}

void ViewServer::on_ws_close(const mg_connection* conn, void* self_ptr) {
  auto* self = static_cast<ViewServer*>(self_ptr);
  delete static_cast<Connection*>(mg_get_user_connection_data(conn));
  mg_set_user_connection_data(conn, nullptr);
  std::lock_guard<std::mutex> lock(self->m_);
  --self->connections_;
}

}  // namespace sph::view
