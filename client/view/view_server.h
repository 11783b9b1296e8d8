// The live view's local web server (civetweb): the embedded page and assets over HTTP, the
// newest frame message over a WebSocket, and the page's controls. Knows nothing of gRPC: the
// command that owns it publishes messages and answers controls.
//
// HTTP:  GET /, /view.js, /three/...   the embedded assets (view_assets.h)
//        GET /api/info                 JSON given at start (session, scene geometry, fields)
//        GET /api/state                JSON from the state callback (stepping, status line)
//        POST /api/control             body "play", "pause" or "color-by NAME", to the control
//                                      callback; 200 "ok", or 400 with its error message
// Access: with a token (ServerOptions::token, which sphctl sets when it listens beyond this
//        machine) every request, the page's and the WebSocket's alike, must carry it, as the
//        query parameter "token" or as the cookie the server sets when a request carried it
//        there (for the scripts and modules the page loads); others get 403.
// WS:    /ws  latest-only and pull-driven: each text message "next" from the browser is
//        answered with one binary frame message (view_frame.h), the newest one newer than the
//        last it was sent, as soon as there is one. A browser that does not ask gets nothing, so
//        at most one frame is in flight per browser and a slow or stalled browser holds up only
//        its own connection, never the run.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

struct mg_context;
struct mg_connection;

namespace sph::view {

struct ServerOptions {
  std::string bind = "127.0.0.1";  // address to listen on
  int port = 8080;                 // 0 = any free port (see ViewServer::port)
  // Empty: anyone who can reach the address may watch and steer. Otherwise every request must
  // present it (see Access above).
  std::string token;
  // The body of GET /api/info, asked for on each request.
  std::function<std::string()> info;
  // The body of GET /api/state, asked for on each request.
  std::function<std::string()> state;
  // Runs a control ("play", "pause", "color-by NAME"); an error's message goes back to the page.
  std::function<absl::Status(const std::string&)> control;
};

class ViewServer {
 public:
  // Listens on bind:port. UNAVAILABLE naming the address and the system's reason (e.g. the
  // port is in use) when it cannot.
  static absl::StatusOr<std::unique_ptr<ViewServer>> start(ServerOptions options);
  ~ViewServer();  // ends the waits of the connections and stops the server
  ViewServer(const ViewServer&) = delete;
  ViewServer& operator=(const ViewServer&) = delete;

  int port() const { return port_; }
  // "http://ADDR:PORT/", with "?token=..." when a token is required.
  std::string url() const;

  // Makes `message` the newest frame message; browsers waiting for one get it. Never blocks on
  // a browser.
  void publish(std::string message);
  // Browsers connected to /ws now.
  int connections() const;

 private:
  ViewServer() = default;
  static int on_http(mg_connection* conn, void* self);
  static int on_ws_connect(const mg_connection* conn, void* self);
  static int on_ws_data(mg_connection* conn, int opcode, char* data, size_t size, void* self);
  static void on_ws_close(const mg_connection* conn, void* self);
  // Whether the request on `conn` carries the token (always, without one); `via_query` says
  // it came as the query parameter (the reply then sets the cookie).
  bool authorized(const mg_connection* conn, bool* via_query) const;
  std::string cookie_name() const;
  // Waits for a message newer than *last (or the stop); true with it in *out.
  bool wait_newer(uint64_t* last, std::shared_ptr<const std::string>* out);

  ServerOptions options_;
  mg_context* ctx_ = nullptr;
  bool library_held_ = false;  // mg_init_library called, mg_exit_library owed
  int port_ = 0;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::shared_ptr<const std::string> latest_;  // guarded by m_
  uint64_t sequence_ = 0;                      // of latest_; guarded by m_
  bool stopping_ = false;                      // guarded by m_
  int connections_ = 0;                        // guarded by m_
};

}  // namespace sph::view
