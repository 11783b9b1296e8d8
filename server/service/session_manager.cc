#include "server/service/session_manager.h"

#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "server/engine/compile_scene.h"
#include "server/service/scene_convert.h"

namespace sph::service {

SessionManager::SessionManager(Limits limits, int threads_per_session)
    : limits_(limits), threads_per_session_(threads_per_session), rng_(std::random_device{}()) {}

absl::StatusOr<std::shared_ptr<Session>> SessionManager::create(const v1::Scene& proto) {
  {
    std::lock_guard lock(mutex_);
    if (static_cast<int>(sessions_.size()) >= limits_.max_sessions) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "max_sessions: the server holds %d sessions, its limit", limits_.max_sessions));
    }
  }
  absl::StatusOr<Scene> scene = scene_from_proto(proto);
  if (!scene.ok()) return scene.status();
  CompileOptions options;
  options.max_particles = limits_.max_particles_per_session;
  absl::StatusOr<AnyModel> model = compile_scene(*scene, options);
  if (!model.ok()) {
    if (model.status().code() == absl::StatusCode::kResourceExhausted) {
      // The engine names its own option; say which server limit it is.
      return absl::ResourceExhaustedError(absl::StrCat(
          std::string(model.status().message()),
          absl::StrFormat(" (max_particles_per_session = %d)", limits_.max_particles_per_session)));
    }
    return model.status();
  }
  std::lock_guard lock(mutex_);
  if (static_cast<int>(sessions_.size()) >= limits_.max_sessions) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_sessions: the server holds %d sessions, its limit", limits_.max_sessions));
  }
  std::string name = new_name();
  auto session = std::make_shared<Session>(name, proto, *std::move(model), threads_per_session_,
                                           limits_.max_probe_samples);
  if (total_particles_ + session->num_particles() > limits_.max_total_particles) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_total_particles: %d particles in open sessions plus %d would pass the limit %d",
        total_particles_, session->num_particles(), limits_.max_total_particles));
  }
  total_particles_ += session->num_particles();
  sessions_[name] = session;
  return session;
}

absl::Status SessionManager::check_name(const std::string& name) const {
  constexpr std::string_view kPrefix = "sessions/";
  if (name.empty()) return absl::InvalidArgumentError("name: required, e.g. sessions/0123abcd");
  if (!absl::StartsWith(name, std::string(kPrefix)) || name.size() == kPrefix.size() ||
      name.size() > 64) {
    return absl::InvalidArgumentError(
        absl::StrFormat("name: must look like sessions/{id}, got \"%s\"", name.substr(0, 80)));
  }
  return absl::OkStatus();
}

std::string SessionManager::new_name() {
  while (true) {
    const std::string name = absl::StrFormat("sessions/%012x", rng_() & 0xffffffffffffULL);
    if (!sessions_.count(name)) return name;
  }
}

absl::StatusOr<std::shared_ptr<Session>> SessionManager::get(const std::string& name) const {
  if (absl::Status st = check_name(name); !st.ok()) return st;
  std::lock_guard lock(mutex_);
  auto it = sessions_.find(name);
  if (it == sessions_.end()) return absl::NotFoundError("session " + name + " not found");
  return it->second;
}

std::vector<std::shared_ptr<Session>> SessionManager::list() const {
  std::lock_guard lock(mutex_);
  std::vector<std::shared_ptr<Session>> out;
  for (const auto& [name, s] : sessions_) out.push_back(s);
  return out;
}

absl::Status SessionManager::remove(const std::string& name) {
  if (absl::Status st = check_name(name); !st.ok()) return st;
  std::shared_ptr<Session> s;
  {
    std::lock_guard lock(mutex_);
    auto it = sessions_.find(name);
    if (it == sessions_.end()) return absl::NotFoundError("session " + name + " not found");
    s = it->second;
    total_particles_ -= s->num_particles();
    sessions_.erase(it);
  }
  s->hub().close_all();  // its viewers end; a stream driving it stops at its next frame
  return absl::OkStatus();
}

std::vector<std::string> SessionManager::expire_idle() {
  std::vector<std::string> gone;
  if (limits_.idle_timeout_seconds <= 0) return gone;
  std::vector<std::shared_ptr<Session>> closing;
  {
    std::lock_guard lock(mutex_);
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      const auto& s = it->second;
      if (!s->busy() && s->idle_seconds() > limits_.idle_timeout_seconds) {
        gone.push_back(it->first);
        total_particles_ -= s->num_particles();
        closing.push_back(s);
        it = sessions_.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (const auto& s : closing) s->hub().close_all();
  return gone;
}

void SessionManager::close_all() {
  for (const auto& s : list()) s->hub().close_all();
}

int SessionManager::size() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(sessions_.size());
}

int64_t SessionManager::total_particles() const {
  std::lock_guard lock(mutex_);
  return total_particles_;
}

}  // namespace sph::service
