// The server's sessions: creation against the limits, look-up by name, expiry.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/service/session.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

struct Limits {
  int max_sessions = 64;
  int64_t max_particles_per_session = 2'000'000;
  int64_t max_total_particles = 8'000'000;
  int64_t max_steps_per_call = 1'000'000;
  double idle_timeout_seconds = 3600;   // 0 = never expire
  int64_t max_probe_samples = 200'000;  // newest probe samples kept per session, >= 1
};

class SessionManager {
 public:
  SessionManager(Limits limits, int threads_per_session);

  // Converts and compiles the scene, then registers the session. INVALID_ARGUMENT (field path
  // in the message) for a bad scene; RESOURCE_EXHAUSTED naming max_sessions,
  // max_particles_per_session or max_total_particles.
  absl::StatusOr<std::shared_ptr<Session>> create(const v1::Scene& scene);
  // INVALID_ARGUMENT for a malformed name, NOT_FOUND for an unknown one.
  absl::StatusOr<std::shared_ptr<Session>> get(const std::string& name) const;
  std::vector<std::shared_ptr<Session>> list() const;
  absl::Status remove(const std::string& name);
  // Deletes sessions idle for longer than the limit; returns their names.
  std::vector<std::string> expire_idle();
  // Ends every session's streams (shutdown).
  void close_all();

  int size() const;
  int64_t total_particles() const;
  const Limits& limits() const { return limits_; }

 private:
  absl::Status check_name(const std::string& name) const;
  std::string new_name();

  const Limits limits_;
  const int threads_per_session_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<Session>> sessions_;
  int64_t total_particles_ = 0;
  std::mt19937_64 rng_;
};

}  // namespace sph::service
