#include "server/service/session_manager.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "google/protobuf/util/time_util.h"
#include "server/convert/convert.h"
#include "server/engine/compile_scene.h"
#include "server/service/checkpoint.h"
#include "server/service/memory_estimate.h"
#include "spdlog/spdlog.h"

namespace sph::service {
namespace {

constexpr std::string_view kPrefix = "sessions/";
constexpr size_t kMaxNameLength = 64;

absl::Status check_session_id(const std::string& id) {
  const size_t max = kMaxNameLength - kPrefix.size();
  bool ok = !id.empty() && id.size() <= max;
  for (char c : id) {
    ok &= (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
          c == '_' || c == '-';
  }
  if (!ok || id == "." || id == "..") {
    return absl::InvalidArgumentError(
        absl::StrFormat("session_id: must be 1-%d characters of [A-Za-z0-9._-], got \"%s\"", max,
                        id.substr(0, 80)));
  }
  return absl::OkStatus();
}

// The engine names its own option when a scene is too large; say which server limit it is.
absl::Status name_server_limit(const absl::Status& st, int64_t max_particles) {
  if (st.code() != absl::StatusCode::kResourceExhausted) return st;
  return absl::ResourceExhaustedError(
      absl::StrCat(std::string(st.message()),
                   absl::StrFormat(" (max_particles_per_session = %d)", max_particles)));
}

}  // namespace

SessionManager::Reservation::~Reservation() {
  std::lock_guard lock(manager_->mutex_);
  manager_->pending_bytes_ -= bytes_;
  manager_->pending_state_bytes_ -= state_bytes_;
  --manager_->pending_sessions_;
}

SessionManager::SessionManager(Limits limits, int threads_per_session, DurableOptions durable)
    : limits_(limits),
      threads_per_session_(threads_per_session),
      durable_(std::move(durable)),
      rng_(std::random_device{}()) {}

absl::StatusOr<SessionManager::CheckedScene> SessionManager::check_scene(
    const v1::Scene& proto) const {
  absl::StatusOr<Scene> scene = convert::scene_from_proto(proto);
  if (!scene.ok()) return scene.status();
  CompileOptions options;
  options.max_particles = limits_.max_particles_per_session;
  absl::StatusOr<ValidScene> valid = validate(*std::move(scene), options);
  if (!valid.ok()) return name_server_limit(valid.status(), limits_.max_particles_per_session);
  const SceneSize& size = valid->size();
  const SessionSize session = session_size(valid->scene(), size);
  const double bytes = estimate_session_bytes(session, limits_.max_probe_samples);
  const double state_bytes =
      estimate_checkpoint_bytes(session, limits_.max_probe_samples, proto.ByteSizeLong());
  if (bytes > static_cast<double>(limits_.max_session_bytes)) {
    const size_t probes = valid->scene().probes.size();
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_session_bytes: the scene needs an estimated %s (%.3g fluid + %.3g solid particles, "
        "%.3g grid cells%s%s), over the limit of %s (%d bytes) per session",
        human_bytes(bytes), size.fluid, size.solid, size.grid_cells,
        size.sparse_cells ? ", sparse" : "",
        probes == 0
            ? ""
            : absl::StrFormat(", %d probes x %d samples", probes, limits_.max_probe_samples),
        human_bytes(limits_.max_session_bytes), limits_.max_session_bytes));
  }
  if (durable()) {
    // Alone, with room to rewrite it.
    if (absl::Status st = check_state_bytes(state_bytes, 0, state_bytes); !st.ok()) {
      return st;
    }
  }
  return CheckedScene{*std::move(valid), bytes, state_bytes};
}

absl::Status SessionManager::check_state_bytes(double state_bytes, double held,
                                               double largest) const {
  if (!durable()) return absl::OkStatus();
  const double need = held + state_bytes + std::max(largest, state_bytes);
  if (need <= static_cast<double>(limits_.max_state_bytes)) return absl::OkStatus();
  return absl::ResourceExhaustedError(absl::StrFormat(
      "max_state_bytes: the session cannot be made durable: its checkpoint needs an estimated %s "
      "in the state directory %s, which holds an estimated %s and keeps room to rewrite its "
      "largest file (%s); together over the limit of %s (%d bytes)",
      human_bytes(state_bytes), durable_.store->dir(), human_bytes(held),
      human_bytes(std::max(largest, state_bytes)), human_bytes(limits_.max_state_bytes),
      limits_.max_state_bytes));
}

absl::Status SessionManager::check_counts_locked(double bytes, double state_bytes) const {
  const int sessions = static_cast<int>(sessions_.size()) + pending_sessions_;
  if (sessions >= limits_.max_sessions) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_sessions: the server holds %d sessions, its limit", limits_.max_sessions));
  }
  const double held = static_cast<double>(total_bytes_) + pending_bytes_;
  if (held + bytes > static_cast<double>(limits_.max_total_bytes)) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_total_bytes: open sessions hold an estimated %s; this one's %s would pass the "
        "server's limit of %s (%d bytes)",
        human_bytes(held), human_bytes(bytes), human_bytes(limits_.max_total_bytes),
        limits_.max_total_bytes));
  }
  if (durable()) {
    double largest = 0;
    for (const auto& [name, s] : sessions_) {
      largest = std::max(largest, static_cast<double>(s->estimated_checkpoint_bytes()));
    }
    return check_state_bytes(
        state_bytes, static_cast<double>(total_state_bytes_) + pending_state_bytes_, largest);
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<SessionManager::Reservation>> SessionManager::reserve(
    double bytes, double state_bytes, const std::string& session_id) {
  std::lock_guard lock(mutex_);
  if (absl::Status st = check_counts_locked(bytes, state_bytes); !st.ok()) return st;
  if (!session_id.empty()) {
    if (absl::Status st = check_session_id(session_id); !st.ok()) return st;
    const std::string name = std::string(kPrefix) + session_id;
    if (sessions_.count(name)) return absl::AlreadyExistsError("session " + name + " exists");
  }
  pending_bytes_ += bytes;
  pending_state_bytes_ += state_bytes;
  ++pending_sessions_;
  return std::make_unique<Reservation>(this, bytes, state_bytes);
}

absl::StatusOr<std::string> SessionManager::name_for_locked(const std::string& session_id) {
  if (session_id.empty()) return new_name();
  if (absl::Status st = check_session_id(session_id); !st.ok()) return st;
  std::string name = std::string(kPrefix) + session_id;
  if (sessions_.count(name)) return absl::AlreadyExistsError("session " + name + " exists");
  return name;
}

absl::StatusOr<std::shared_ptr<Session>> SessionManager::add_locked(
    std::shared_ptr<Session> session) {
  // The reservation of this session still counts in pending_*; compare without it.
  if (static_cast<int>(sessions_.size()) >= limits_.max_sessions) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_sessions: the server holds %d sessions, its limit", limits_.max_sessions));
  }
  if (total_particles_ + session->num_particles() > limits_.max_total_particles) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_total_particles: %d particles in open sessions plus %d would pass the limit %d",
        total_particles_, session->num_particles(), limits_.max_total_particles));
  }
  if (session->estimated_bytes() > limits_.max_session_bytes) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_session_bytes: the session needs an estimated %s, over the limit of %s (%d bytes) "
        "per session",
        human_bytes(session->estimated_bytes()), human_bytes(limits_.max_session_bytes),
        limits_.max_session_bytes));
  }
  if (total_bytes_ + session->estimated_bytes() > limits_.max_total_bytes) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_total_bytes: open sessions hold an estimated %s; this one's %s would pass the "
        "server's limit of %s (%d bytes)",
        human_bytes(total_bytes_), human_bytes(session->estimated_bytes()),
        human_bytes(limits_.max_total_bytes), limits_.max_total_bytes));
  }
  if (durable()) {
    double largest = 0;
    for (const auto& [name, s] : sessions_) {
      largest = std::max(largest, static_cast<double>(s->estimated_checkpoint_bytes()));
    }
    if (absl::Status st =
            check_state_bytes(static_cast<double>(session->estimated_checkpoint_bytes()),
                              static_cast<double>(total_state_bytes_), largest);
        !st.ok()) {
      return st;
    }
    session->make_durable(durable_.store, durable_.every_steps, durable_.server_version,
                          durable_.error_log_every_seconds);
  }
  total_particles_ += session->num_particles();
  total_bytes_ += session->estimated_bytes();
  total_state_bytes_ += session->estimated_checkpoint_bytes();
  sessions_[session->name()] = session;
  return session;
}

absl::StatusOr<std::shared_ptr<Session>> SessionManager::create(const v1::Scene& proto,
                                                                const std::string& session_id) {
  // The scene is converted and validated once; its model is compiled from what was validated.
  absl::StatusOr<CheckedScene> checked = check_scene(proto);
  if (!checked.ok()) return checked.status();
  auto reservation = reserve(checked->bytes, checked->state_bytes, session_id);
  if (!reservation.ok()) return reservation.status();
  absl::StatusOr<AnyModel> model = compile_scene(checked->scene);
  if (!model.ok()) return name_server_limit(model.status(), limits_.max_particles_per_session);
  std::lock_guard lock(mutex_);
  absl::StatusOr<std::string> name = name_for_locked(session_id);
  if (!name.ok()) return name.status();
  return add_locked(std::make_shared<Session>(*name, proto, *std::move(model), threads_per_session_,
                                              limits_.max_probe_samples));
}

absl::StatusOr<SessionManager::CheckedScene> SessionManager::check_checkpoint(
    const v1::CheckpointHeader& header, uint64_t file_bytes) const {
  if (!header.has_scene()) return absl::InvalidArgumentError("checkpoint: the header has no scene");
  absl::StatusOr<CheckedScene> checked = check_scene(header.scene());
  if (!checked.ok() && checked.status().code() == absl::StatusCode::kInvalidArgument) {
    return absl::InvalidArgumentError(
        absl::StrCat("checkpoint: scene.", checked.status().message()));
  }
  if (!checked.ok()) return checked.status();
  if (file_bytes > static_cast<uint64_t>(limits_.max_session_bytes)) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "max_session_bytes: the checkpoint is %s, over the limit of %s (%d bytes) per session",
        human_bytes(static_cast<double>(file_bytes)), human_bytes(limits_.max_session_bytes),
        limits_.max_session_bytes));
  }
  return checked;
}

absl::StatusOr<std::unique_ptr<SessionManager::Reservation>> SessionManager::reserve_restore(
    const v1::CheckpointHeader& header, uint64_t file_bytes, const std::string& session_id) {
  absl::StatusOr<CheckedScene> checked = check_checkpoint(header, file_bytes);
  if (!checked.ok()) return checked.status();
  return reserve(checked->bytes, checked->state_bytes, session_id);
}

absl::StatusOr<std::shared_ptr<Session>> SessionManager::restore(
    std::string_view bytes, const std::string& session_id, std::unique_ptr<Reservation> reserved) {
  return restore_impl(bytes, session_id, std::move(reserved), false);
}

absl::StatusOr<std::shared_ptr<Session>> SessionManager::restore_impl(
    std::string_view bytes, const std::string& session_id, std::unique_ptr<Reservation> reserved,
    bool as_itself) {
  absl::StatusOr<CheckpointFile> file = read_checkpoint_file(bytes);
  if (!file.ok()) return file.status();
  const v1::CheckpointHeader& header = file->header;
  absl::StatusOr<CheckedScene> checked = check_checkpoint(header, bytes.size());
  if (!checked.ok()) return checked.status();
  if (!reserved) {
    auto reservation = reserve(checked->bytes, checked->state_bytes, session_id);
    if (!reservation.ok()) return reservation.status();
    reserved = *std::move(reservation);
  }
  absl::StatusOr<AnyModel> model = compile_scene(checked->scene);
  if (!model.ok()) return name_server_limit(model.status(), limits_.max_particles_per_session);
  absl::StatusOr<AnyContinuation> start = std::visit(
      [&](const auto& m) -> absl::StatusOr<AnyContinuation> {
        constexpr int D = std::decay_t<decltype(m->domain_lo)>::RowsAtCompileTime;
        auto run = restore_run<D>(*m, *file);
        if (!run.ok()) return run.status();
        if (as_itself) {
          run->parent = header.session_parent();
          run->parent_step = header.session_parent_step();
          if (header.has_session_create_time()) {
            run->create_unix_nanos = google::protobuf::util::TimeUtil::TimestampToNanoseconds(
                header.session_create_time());
          }
        }
        return AnyContinuation(Continuation<D>{m, *std::move(run)});
      },
      *model);
  if (!start.ok()) return start.status();
  std::lock_guard lock(mutex_);
  absl::StatusOr<std::string> name = name_for_locked(session_id);
  if (!name.ok()) return name.status();
  return add_locked(std::make_shared<Session>(*name, header.scene(), *std::move(start),
                                              threads_per_session_, limits_.max_probe_samples));
}

absl::StatusOr<std::shared_ptr<Session>> SessionManager::fork(const std::string& source,
                                                              const std::string& session_id) {
  absl::StatusOr<std::shared_ptr<Session>> from = get(source);
  if (!from.ok()) return from.status();
  auto reservation =
      reserve(static_cast<double>((*from)->estimated_bytes()),
              static_cast<double>((*from)->estimated_checkpoint_bytes()), session_id);
  if (!reservation.ok()) return reservation.status();
  AnyContinuation start = (*from)->continuation();
  std::lock_guard lock(mutex_);
  absl::StatusOr<std::string> name = name_for_locked(session_id);
  if (!name.ok()) return name.status();
  return add_locked(std::make_shared<Session>(*name, (*from)->scene(), std::move(start),
                                              threads_per_session_, limits_.max_probe_samples));
}

absl::Status SessionManager::check_name(const std::string& name) const {
  if (name.empty()) return absl::InvalidArgumentError("name: required, e.g. sessions/0123abcd");
  if (!absl::StartsWith(name, std::string(kPrefix)) || name.size() == kPrefix.size() ||
      name.size() > kMaxNameLength) {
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
  }
  // The file goes while the name is still taken, so that no new session of that name loses
  // its file to this removal.
  s->forget_file();
  {
    std::lock_guard lock(mutex_);
    auto it = sessions_.find(name);
    if (it == sessions_.end() || it->second != s) {
      return absl::NotFoundError("session " + name + " not found");
    }
    total_particles_ -= s->num_particles();
    total_bytes_ -= s->estimated_bytes();
    total_state_bytes_ -= s->estimated_checkpoint_bytes();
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
        s->forget_file();
        total_particles_ -= s->num_particles();
        total_bytes_ -= s->estimated_bytes();
        total_state_bytes_ -= s->estimated_checkpoint_bytes();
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

SessionManager::StartupRestore SessionManager::restore_from_store() {
  StartupRestore out;
  if (!durable()) return out;
  const auto t0 = std::chrono::steady_clock::now();
  for (const StateStore::Found& f : durable_.store->list()) {
    const auto t1 = std::chrono::steady_clock::now();
    absl::StatusOr<std::string> bytes = durable_.store->read(f.path);
    absl::Status st = bytes.status();
    if (st.ok()) {
      absl::StatusOr<std::shared_ptr<Session>> s =
          restore_impl(*bytes, f.session_id, nullptr, true);
      if (s.ok()) {
        (*s)->mark_saved(static_cast<int64_t>(bytes->size()));
        ++out.restored;
        spdlog::info(
            "{} restored from {} at step {} ({} bytes, {:.1f} ms)", (*s)->name(), f.path,
            (*s)->describe(false).diagnostics().step(), bytes->size(),
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1)
                .count());
        continue;
      }
      st = s.status();
    }
    ++out.quarantined;
    absl::StatusOr<std::string> moved = durable_.store->quarantine(f.path);
    spdlog::error("{}: not restored ({}: {}); {}", f.path, absl::StatusCodeToString(st.code()),
                  std::string(st.message()),
                  moved.ok() ? "moved to " + *moved
                             : "could not move it aside: " + std::string(moved.status().message()));
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::lock_guard lock(mutex_);
  startup_ = out;
  return out;
}

void SessionManager::save_due() {
  if (!durable()) return;
  for (const auto& s : list()) s->save_if_due(durable_.every_seconds);
}

SessionManager::SaveAll SessionManager::save_all() {
  SaveAll out;
  if (!durable()) return out;
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& s : list()) {
    if (s->save().ok()) {
      ++out.written;
    } else {
      ++out.failed;
    }
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

v1::StateDirStatus SessionManager::state_dir_status() const {
  v1::StateDirStatus out;
  if (!durable()) return out;
  out.set_path(durable_.store->dir());
  out.set_checkpoint_every_seconds(durable_.every_seconds);
  out.set_checkpoint_every_steps(durable_.every_steps);
  for (const auto& s : list()) {
    if (s->last_save_failed()) {
      out.set_sessions_failing(out.sessions_failing() + 1);
      out.set_last_error(s->last_save_error());
    }
  }
  std::lock_guard lock(mutex_);
  out.set_estimated_bytes(total_state_bytes_);
  out.set_restored_at_start(startup_.restored);
  out.set_quarantined_at_start(startup_.quarantined);
  return out;
}

int SessionManager::size() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(sessions_.size());
}

int64_t SessionManager::total_particles() const {
  std::lock_guard lock(mutex_);
  return total_particles_;
}

int64_t SessionManager::total_bytes() const {
  std::lock_guard lock(mutex_);
  return total_bytes_;
}

}  // namespace sph::service
