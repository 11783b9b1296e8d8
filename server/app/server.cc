#include "server/app/server.h"

#include <pthread.h>
#include <signal.h>
#include <sys/statvfs.h>

#include <chrono>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include "absl/strings/str_format.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "server/app/reflection_service.h"
#include "server/service/simulation_service.h"
#include "server/service/state_store.h"
#include "server/service/step_pool.h"
#include "spdlog/spdlog.h"

namespace sph {
namespace {

// The health service's name for the state directory: SERVING while every session's last write
// succeeded.
constexpr char kStateDirHealth[] = "sph.v1.StateDir";

absl::StatusOr<std::string> read_file(const std::string& path, const char* what) {
  std::ifstream f(path);
  if (!f) return absl::InvalidArgumentError(absl::StrFormat("%s: cannot read %s", what, path));
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace

absl::Status run_server(const ServerOptions& o) {
  // Signals are taken by one thread with sigwait(); every other thread (gRPC's, the workers,
  // OpenMP's) inherits the blocked mask from here.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  const int cores = o.core_budget > 0
                        ? o.core_budget
                        : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (o.threads_per_session < 1 || o.threads_per_session > cores) {
    return absl::InvalidArgumentError(
        absl::StrFormat("--threads_per_session: must be in [1, core_budget = %d], got %d", cores,
                        o.threads_per_session));
  }
  if (o.frame_chunk_bytes < 1024 || o.frame_chunk_bytes > (1 << 20)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "--frame_chunk_bytes: must be in [1024, 1048576], got %d", o.frame_chunk_bytes));
  }
  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  if (!o.tls_cert_file.empty() || !o.tls_key_file.empty()) {
    if (o.tls_cert_file.empty() || o.tls_key_file.empty()) {
      return absl::InvalidArgumentError("--tls_cert_file and --tls_key_file go together");
    }
    auto cert = read_file(o.tls_cert_file, "--tls_cert_file");
    if (!cert.ok()) return cert.status();
    auto key = read_file(o.tls_key_file, "--tls_key_file");
    if (!key.ok()) return key.status();
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    creds = grpc::SslServerCredentials(ssl);
  }

  if (o.checkpoint_every_seconds < 0 || o.checkpoint_every_steps < 0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("--checkpoint_every, --checkpoint_every_steps: must be >= 0, got %g and %d",
                        o.checkpoint_every_seconds, o.checkpoint_every_steps));
  }
  service::ServiceOptions so;
  // The state directory is locked before anything else, so a second server on it stops here.
  std::unique_ptr<service::StateStore> store;
  service::Limits limits = o.limits;
  if (!o.state_dir.empty()) {
    absl::StatusOr<std::unique_ptr<service::StateStore>> opened =
        service::StateStore::open(o.state_dir);
    if (!opened.ok()) return opened.status();
    store = *std::move(opened);
    if (limits.max_state_bytes == 0) {
      struct statvfs fs {};
      int64_t have = 0;
      if (::statvfs(store->dir().c_str(), &fs) == 0) {
        have = static_cast<int64_t>(fs.f_bavail) * static_cast<int64_t>(fs.f_frsize);
      }
      for (const auto& f : store->list()) have += f.bytes;
      limits.max_state_bytes = std::max<int64_t>(have, 1);
    }
  }
  service::DurableOptions durable;
  durable.store = store.get();
  durable.every_seconds = o.checkpoint_every_seconds;
  durable.every_steps = o.checkpoint_every_steps;
  durable.server_version = so.version;
  service::SessionManager sessions(limits, o.threads_per_session, durable);
  if (store) {
    const service::SessionManager::StartupRestore r = sessions.restore_from_store();
    spdlog::info(
        "state dir {}: {} sessions restored, {} files moved to quarantine/ ({:.2f} s); writing "
        "each session every {} s and every {} steps (0: not), {} bytes at most",
        store->dir(), r.restored, r.quarantined, r.seconds, o.checkpoint_every_seconds,
        o.checkpoint_every_steps, limits.max_state_bytes);
  }
  service::StepPool pool(cores / o.threads_per_session);
  so.frame_chunk_bytes = o.frame_chunk_bytes;
  so.auth_token = o.auth_token;
  so.core_budget = cores;
  so.threads_per_session = o.threads_per_session;
  service::SimulationServiceImpl service(&sessions, &pool, so);

  grpc::EnableDefaultHealthCheckService(true);
  // Reflection describes every service served; gRPC's built-in health service has no descriptor
  // of its own, so ours (grpc/health/v1/health.proto) is linked in by naming its request type.
  (void)grpc::health::v1::HealthCheckRequest::descriptor();
  const std::vector<std::unique_ptr<grpc::Service>> reflection = make_reflection_services(
      {v1::SimulationService::service_full_name(), grpc::health::v1::Health::service_full_name()});
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(o.listen, creds, &port);
  builder.RegisterService(&service);
  for (const auto& r : reflection) builder.RegisterService(r.get());
  builder.SetMaxReceiveMessageSize(o.max_receive_message_bytes);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) {
    return absl::UnavailableError("cannot listen on " + o.listen + " (bad address or port in use)");
  }
  server->GetHealthCheckService()->SetServingStatus(true);
  if (store) server->GetHealthCheckService()->SetServingStatus(kStateDirHealth, true);
  if (!o.port_file.empty()) {
    std::ofstream pf(o.port_file + ".tmp");
    pf << port << "\n";
    pf.close();
    std::rename((o.port_file + ".tmp").c_str(), o.port_file.c_str());
  }
  spdlog::info(
      "sphd listening on {} (port {}), {} workers x {} threads (core budget {}), "
      "auth {}, tls {}",
      o.listen, port, pool.workers(), o.threads_per_session, cores,
      o.auth_token.empty() ? "off" : "on", o.tls_cert_file.empty() ? "off" : "on");
  spdlog::info(
      "limits: {} sessions, {} particles per session, {} in total, {} bytes per session, {} in "
      "total, {} steps per call, idle timeout {} s, frame chunks of {} bytes, {} probe samples "
      "kept per session",
      o.limits.max_sessions, o.limits.max_particles_per_session, o.limits.max_total_particles,
      o.limits.max_session_bytes, o.limits.max_total_bytes, o.limits.max_steps_per_call,
      o.limits.idle_timeout_seconds, o.frame_chunk_bytes, o.limits.max_probe_samples);

  std::mutex m;
  std::condition_variable cv;
  bool stopping = false;
  // Write the sessions that are due, a few times a second, until shutdown; the health service
  // kStateDirHealth is NOT_SERVING while some session's last write failed.
  std::thread checkpointer;
  if (store) {
    checkpointer = std::thread([&] {
      bool healthy = true;
      std::unique_lock lock(m);
      while (!cv.wait_for(lock, std::chrono::milliseconds(200), [&] { return stopping; })) {
        lock.unlock();
        sessions.save_due();
        const bool now_healthy = sessions.state_dir_status().sessions_failing() == 0;
        if (now_healthy != healthy) {
          server->GetHealthCheckService()->SetServingStatus(kStateDirHealth, now_healthy);
          healthy = now_healthy;
        }
        lock.lock();
      }
    });
  }

  // Expire idle sessions once a second until shutdown.
  std::thread reaper([&] {
    std::unique_lock lock(m);
    while (!cv.wait_for(lock, std::chrono::seconds(1), [&] { return stopping; })) {
      lock.unlock();
      for (const std::string& name : sessions.expire_idle()) spdlog::info("{} expired", name);
      lock.lock();
    }
  });

  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("{} received: shutting down (grace {} s)", sig == SIGTERM ? "SIGTERM" : "SIGINT",
               o.shutdown_grace_seconds);
  server->GetHealthCheckService()->SetServingStatus(false);
  service.begin_shutdown();
  sessions.close_all();
  spdlog::debug("streams told to end; shutting down the listener");
  // Our calls end by themselves within a poll interval once told to; wait for them (at most the
  // grace), then shut down with an immediate deadline. (A later deadline would make gRPC wait
  // for idle client connections too.)
  const auto grace_end =
      std::chrono::steady_clock::now() +
      std::chrono::milliseconds(static_cast<int64_t>(1000 * o.shutdown_grace_seconds));
  while (service.calls_in_flight() > 0 && std::chrono::steady_clock::now() < grace_end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  server->Shutdown(std::chrono::system_clock::now());
  {
    std::lock_guard lock(m);
    stopping = true;
  }
  cv.notify_all();
  reaper.join();
  if (checkpointer.joinable()) checkpointer.join();
  spdlog::debug("calls drained; waiting for the server's threads");
  server->Wait();
  if (store) {
    // No call runs now: every session's state is final.
    const service::SessionManager::SaveAll w = sessions.save_all();
    if (w.failed > 0) {
      spdlog::error(
          "state dir {}: {} sessions written, {} could not be (their files keep an "
          "older step), {:.2f} s",
          store->dir(), w.written, w.failed, w.seconds);
    } else {
      spdlog::info("state dir {}: all {} sessions on disk at their last step ({:.2f} s)",
                   store->dir(), w.written, w.seconds);
    }
  }
  spdlog::info("sphd stopped");
  return absl::OkStatus();
}

}  // namespace sph
