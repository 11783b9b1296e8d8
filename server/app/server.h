// sphd's server: options (filled from flags in main.cc) and the function that builds, starts
// and runs it until a shutdown signal.
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "server/service/session_manager.h"

namespace sph {

struct ServerOptions {
  std::string listen = "127.0.0.1:50051";  // host:port; port 0 picks a free one
  std::string port_file;                   // if set, the bound port is written here
  int core_budget = 0;                     // cores for stepping; 0 = all
  int threads_per_session = 1;             // OpenMP threads of one session's step
  service::Limits limits;
  int64_t frame_chunk_bytes = 1 << 20;
  int max_receive_message_bytes = 4 << 20;
  std::string auth_token;                   // empty: no authentication
  std::string tls_cert_file, tls_key_file;  // both or neither
  double shutdown_grace_seconds = 5;        // open calls get this long after SIGTERM
  // Sessions kept on disk: empty, none. Otherwise each session is a checkpoint file in this
  // directory, written every checkpoint_every_seconds of wall time and every
  // checkpoint_every_steps steps (0: not by that measure) and at shutdown, and restored when the
  // server starts. limits.max_state_bytes 0: the file system's free space at start plus the
  // files already there.
  std::string state_dir;
  double checkpoint_every_seconds = 300;
  int64_t checkpoint_every_steps = 0;
};

// Builds and starts the server, serves until SIGTERM or SIGINT, then shuts down gracefully
// (streams end with UNAVAILABLE, no new calls, at most shutdown_grace_seconds; with a state
// directory every session is then written). With a state directory it restores the sessions
// found there before it listens. Returns an error if it cannot start (bad address, unreadable
// TLS files, port in use, a state directory it cannot create or that another server holds).
absl::Status run_server(const ServerOptions& options);

}  // namespace sph
