// sphd: the WCSPH simulation server (sph.v1.SimulationService over gRPC).
//
//   sphd [--listen HOST:PORT] [--port_file F] [--core_budget N] [--threads_per_session N]
//        [--state_dir DIR [--checkpoint_every S]] ...
//   sphd --example NAME [--until S] [--every S] [--out DIR]   (offline: no server, CSV frames)
#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "server/app/offline_run.h"
#include "server/app/server.h"
#include "server/engine/cpu_features.h"
#include "server/scenes/example_scenes.h"
#include "spdlog/spdlog.h"

ABSL_FLAG(std::string, listen, "127.0.0.1:50051",
          "address to listen on, HOST:PORT (port 0: any free port)");
ABSL_FLAG(std::string, port_file, "", "write the bound port to this file once listening");
ABSL_FLAG(int, core_budget, 0, "cores for stepping sessions (0 = all cores)");
ABSL_FLAG(
    int, threads_per_session, 1,
    "OpenMP threads per stepping session; core_budget / threads_per_session sessions step at once");
ABSL_FLAG(int, max_sessions, 64, "open sessions at most");
ABSL_FLAG(int64_t, max_particles_per_session, 2'000'000,
          "fluid + solid particles of one session at most");
ABSL_FLAG(int64_t, max_total_particles, 8'000'000, "particles of all open sessions at most");
ABSL_FLAG(int64_t, max_steps_per_call, 1'000'000, "steps one StepSession call may take");
ABSL_FLAG(int64_t, max_session_bytes, int64_t{2} << 30,
          "estimated memory one session may take, bytes (judged from the scene before it is "
          "built: state, model, grid, probe log, three frames)");
ABSL_FLAG(int64_t, max_total_bytes, 0,
          "estimated memory of all open sessions together, bytes (0 = half the machine's "
          "memory, or of the cgroup's limit when lower)");
ABSL_FLAG(int64_t, max_probe_samples, 200'000,
          "newest probe samples kept per session (older ones are dropped and counted)");
ABSL_FLAG(double, idle_timeout, 3600,
          "seconds a session may sit unused before it is deleted (0 = never)");
ABSL_FLAG(int64_t, frame_chunk_bytes, 1 << 20, "payload bytes per frame chunk, in [1024, 1048576]");
ABSL_FLAG(int, max_receive_message_bytes, 4 << 20, "largest request message accepted");
ABSL_FLAG(
    std::string, auth_token_file, "",
    "require 'authorization: Bearer <token>' with the token in this file (or in $SPHD_AUTH_TOKEN)");
ABSL_FLAG(std::string, tls_cert_file, "", "TLS certificate chain (PEM); with --tls_key_file");
ABSL_FLAG(std::string, tls_key_file, "", "TLS private key (PEM); with --tls_cert_file");
ABSL_FLAG(double, shutdown_grace, 5, "seconds open calls get after SIGTERM/SIGINT");
ABSL_FLAG(std::string, state_dir, "",
          "keep every session as a checkpoint file in this directory (created if missing, locked "
          "against a second sphd), written every --checkpoint_every seconds and at shutdown, "
          "removed on delete; on start, restore the sessions found there before serving (empty: "
          "sessions live in memory only)");
ABSL_FLAG(double, checkpoint_every, 300,
          "with --state_dir: wall-clock seconds between writes of a session that changed (0 = "
          "not by time)");
ABSL_FLAG(int64_t, checkpoint_every_steps, 0,
          "with --state_dir: also write a session whenever its step count reaches a multiple of "
          "this (0 = not by steps)");
ABSL_FLAG(int64_t, max_state_bytes, 0,
          "with --state_dir: estimated checkpoint bytes of all sessions together, plus room to "
          "rewrite the largest (0 = the file system's free space at start plus the files "
          "already there); a session past it is refused");
ABSL_FLAG(std::string, log_level, "info", "trace, debug, info, warn, error or off");
ABSL_FLAG(std::string, example, "", "offline: run this example scene in-process, no server");
ABSL_FLAG(double, until, 1.0, "offline: simulated end time, seconds");
ABSL_FLAG(double, every, 0.05, "offline: simulated time between frames, seconds");
ABSL_FLAG(std::string, out, "frames", "offline: folder for the CSV frames");
ABSL_FLAG(int, threads, 0, "offline: OpenMP threads (0 = all cores)");

namespace {

// Half of the memory this process may use: the machine's, or its cgroup's (v2) limit if lower.
int64_t default_total_bytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  int64_t mem = pages > 0 && page > 0 ? static_cast<int64_t>(pages) * page : int64_t{8} << 30;
  std::ifstream cg("/sys/fs/cgroup/memory.max");
  int64_t limit = 0;
  if (cg >> limit && limit > 0) mem = std::min(mem, limit);
  return mem / 2;
}

int run_example(const std::string& example) {
  absl::StatusOr<sph::Scene> scene = sph::scenes::by_name(example);
  if (!scene.ok()) {
    spdlog::error("{}", std::string(scene.status().message()));
    return 2;
  }
  sph::OfflineRunOptions o;
  o.until = absl::GetFlag(FLAGS_until);
  o.every = absl::GetFlag(FLAGS_every);
  o.out_dir = absl::GetFlag(FLAGS_out);
  o.threads = absl::GetFlag(FLAGS_threads);
  if (o.threads == 0)
    o.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const absl::Status st = sph::run_offline(*scene, o);
  if (!st.ok()) {
    spdlog::error("{}", st.ToString());
    return st.code() == absl::StatusCode::kAborted ? 4 : 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (const std::string cpu = sph::missing_cpu_features(); !cpu.empty()) {
    std::fprintf(stderr, "sphd: %s\n", cpu.c_str());
    return 1;
  }
  // Frames allocate megabytes per snapshot and chunk; let malloc reuse freed blocks instead of
  // mapping fresh (page-faulting, kernel-zeroed) memory for each frame. Measured on 200k-particle
  // frames: page faults and zeroing were 60 % of the server's streaming time.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  // --help groups the flags by the file that defines them; name the file as the source tree does
  // (server/app/sphd_main.cc), not by the path it was built at.
  absl::FlagsUsageConfig usage;
  usage.normalize_filename = [](absl::string_view file) {
    const size_t at = file.rfind("server/");
    return std::string(at == absl::string_view::npos ? file.substr(file.rfind('/') + 1)
                                                     : file.substr(at));
  };
  absl::SetFlagsUsageConfig(usage);
  absl::SetProgramUsageMessage(
      "WCSPH simulation server: hosts sph.v1.SimulationService sessions over gRPC.\n\n"
      "  sphd [--listen HOST:PORT] [--core_budget N] [--threads_per_session N] [limits...]\n"
      "       [--state_dir DIR [--checkpoint_every S]]   (sessions kept on disk, restored)\n"
      "  sphd --example NAME [--until S] [--every S] [--out DIR]   (offline, no server)\n\n"
      "Examples: " +
      absl::StrJoin(sph::scenes::names(), ", ") + ".");
  absl::ParseCommandLine(argc, argv);
  const auto level = spdlog::level::from_str(absl::GetFlag(FLAGS_log_level));
  spdlog::set_level(level);

  if (const std::string example = absl::GetFlag(FLAGS_example); !example.empty()) {
    return run_example(example);
  }

  sph::ServerOptions o;
  o.listen = absl::GetFlag(FLAGS_listen);
  o.port_file = absl::GetFlag(FLAGS_port_file);
  o.core_budget = absl::GetFlag(FLAGS_core_budget);
  o.threads_per_session = absl::GetFlag(FLAGS_threads_per_session);
  o.limits.max_sessions = absl::GetFlag(FLAGS_max_sessions);
  o.limits.max_particles_per_session = absl::GetFlag(FLAGS_max_particles_per_session);
  o.limits.max_total_particles = absl::GetFlag(FLAGS_max_total_particles);
  o.limits.max_steps_per_call = absl::GetFlag(FLAGS_max_steps_per_call);
  o.limits.max_probe_samples = absl::GetFlag(FLAGS_max_probe_samples);
  o.limits.max_session_bytes = absl::GetFlag(FLAGS_max_session_bytes);
  o.limits.max_total_bytes = absl::GetFlag(FLAGS_max_total_bytes);
  if (o.limits.max_total_bytes == 0) o.limits.max_total_bytes = default_total_bytes();
  o.limits.idle_timeout_seconds = absl::GetFlag(FLAGS_idle_timeout);
  o.frame_chunk_bytes = absl::GetFlag(FLAGS_frame_chunk_bytes);
  o.max_receive_message_bytes = absl::GetFlag(FLAGS_max_receive_message_bytes);
  o.tls_cert_file = absl::GetFlag(FLAGS_tls_cert_file);
  o.tls_key_file = absl::GetFlag(FLAGS_tls_key_file);
  o.shutdown_grace_seconds = absl::GetFlag(FLAGS_shutdown_grace);
  o.state_dir = absl::GetFlag(FLAGS_state_dir);
  o.checkpoint_every_seconds = absl::GetFlag(FLAGS_checkpoint_every);
  o.checkpoint_every_steps = absl::GetFlag(FLAGS_checkpoint_every_steps);
  o.limits.max_state_bytes = absl::GetFlag(FLAGS_max_state_bytes);
  if (const std::string f = absl::GetFlag(FLAGS_auth_token_file); !f.empty()) {
    std::ifstream in(f);
    if (!in) {
      spdlog::error("--auth_token_file: cannot read {}", f);
      return 2;
    }
    std::stringstream ss;
    ss << in.rdbuf();
    o.auth_token = std::string(absl::StripAsciiWhitespace(ss.str()));
    if (o.auth_token.empty()) {
      spdlog::error("--auth_token_file: {} is empty", f);
      return 2;
    }
  } else if (const char* env = std::getenv("SPHD_AUTH_TOKEN"); env && *env) {
    o.auth_token = std::string(absl::StripAsciiWhitespace(env));
  }
  if (o.limits.max_sessions < 1 || o.limits.max_particles_per_session < 1 ||
      o.limits.max_total_particles < 1 || o.limits.max_steps_per_call < 1 ||
      o.limits.max_probe_samples < 1 || o.limits.idle_timeout_seconds < 0 ||
      o.limits.max_session_bytes < 1 || o.limits.max_total_bytes < 1 ||
      o.limits.max_state_bytes < 0) {
    spdlog::error(
        "limits must be positive (idle_timeout >= 0, max_total_bytes >= 0, max_state_bytes >= 0)");
    return 2;
  }
  const absl::Status st = sph::run_server(o);
  if (!st.ok()) {
    spdlog::error("{}", std::string(st.message()));
    return 1;
  }
  return 0;
}
