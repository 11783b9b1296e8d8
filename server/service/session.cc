#include "server/service/session.h"

#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "google/protobuf/util/time_util.h"
#include "server/convert/convert.h"
#include "server/engine/step.h"
#include "server/service/memory_estimate.h"
#include "spdlog/spdlog.h"

namespace sph::service {
namespace {

using google::protobuf::util::TimeUtil;

google::protobuf::Timestamp to_timestamp(std::chrono::system_clock::time_point t) {
  return TimeUtil::NanosecondsToTimestamp(
      std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count());
}

// Most probe samples one frame header carries (the newest ones when more are pending; the rest
// are left to GetProbes), so that a header stays well under 1 MiB.
int64_t max_frame_probe_samples(size_t num_probes) {
  constexpr int64_t kHeaderProbeBytes = 512 << 10;
  return std::max<int64_t>(1, kHeaderProbeBytes / static_cast<int64_t>(18 + 9 * num_probes));
}

}  // namespace

FieldMask& FieldMask::operator|=(const FieldMask& o) {
  position |= o.position;
  velocity |= o.velocity;
  density |= o.density;
  pressure |= o.pressure;
  kind |= o.kind;
  id |= o.id;
  solids |= o.solids;
  return *this;
}

FieldMask FieldMask::of(const v1::FrameRequestOptions& options) {
  FieldMask m;
  // A surface is made from the fluid's positions.
  if (options.fields().empty() || options.has_surface()) m.position = true;
  for (int f : options.fields()) {
    switch (f) {
      case v1::FIELD_POSITION:
        m.position = true;
        break;
      case v1::FIELD_VELOCITY:
        m.velocity = true;
        break;
      case v1::FIELD_DENSITY:
        m.density = true;
        break;
      case v1::FIELD_PRESSURE:
        m.pressure = true;
        break;
      case v1::FIELD_KIND:
        m.kind = true;
        break;
      case v1::FIELD_ID:
        m.id = true;
        break;
      default:
        break;
    }
  }
  m.solids = options.particles() == v1::PARTICLE_SET_ALL;
  return m;
}

template <int Dim>
void Session::init(const ModelPtr<Dim>& m, int64_t max_probe_samples) {
  facts_ = convert::compiled_facts(
      *m, static_cast<int64_t>(estimate_session_bytes(session_size(*m), max_probe_samples)));
  if (!m->probes.empty()) {
    probe_log_ = std::make_unique<ProbeLog>(m->probes.names, max_probe_samples);
  }
  num_particles_ = static_cast<int64_t>(m->num_fluid() + m->num_solid());
  estimated_bytes_ = facts_.estimated_bytes();
  checkpoint_bytes_ = static_cast<int64_t>(
      estimate_checkpoint_bytes(session_size(*m), max_probe_samples, scene_.ByteSizeLong()));
  last_use_ = std::chrono::steady_clock::now();
  last_use_wall_ = created_;
}

Session::Session(std::string name, v1::Scene scene, AnyModel model, int threads,
                 int64_t max_probe_samples)
    : name_(std::move(name)),
      scene_(std::move(scene)),
      threads_(threads),
      created_(std::chrono::system_clock::now()) {
  std::visit(
      [&](const auto& m) {
        using M = std::decay_t<decltype(*m)>;
        constexpr int D = std::decay_t<decltype(m->domain_lo)>::RowsAtCompileTime;
        static_assert(std::is_same_v<M, Model<D>>);
        run_ = Run<D>{m, make_initial_state(*m), {}, {}};
        init(m, max_probe_samples);
      },
      model);
  std::lock_guard lock(run_mutex_);
  if (probe_log_) std::visit([&](auto& run) { take_probe_sample(&run); }, run_);
  refresh_summary_locked();
}

Session::Session(std::string name, v1::Scene scene, AnyContinuation start, int threads,
                 int64_t max_probe_samples)
    : name_(std::move(name)),
      scene_(std::move(scene)),
      threads_(threads),
      created_(std::chrono::system_clock::now()) {
  std::visit(
      [&](auto& c) {
        constexpr int D = std::decay_t<decltype(c.model->domain_lo)>::RowsAtCompileTime;
        init(c.model, max_probe_samples);
        parent_ = std::move(c.run.parent);
        parent_step_ = c.run.parent_step;
        total_wall_ = c.run.total_wall_seconds;
        if (probe_log_) {
          probe_log_->restore(c.run.probes);
          // A cursor older than the samples kept here starts at the oldest kept (as GetProbes).
          frame_probe_cursor_ = std::max(c.run.probe_frame_cursor, probe_log_->first_kept());
        }
        if (c.run.create_unix_nanos != 0) {
          created_ = std::chrono::system_clock::time_point(
              std::chrono::duration_cast<std::chrono::system_clock::duration>(
                  std::chrono::nanoseconds(c.run.create_unix_nanos)));
        }
        run_ = Run<D>{std::move(c.model), std::move(c.run.state), {}, {}};
      },
      start);
  std::lock_guard lock(run_mutex_);
  refresh_summary_locked();
}

std::string Session::checkpoint(const std::string& server_version) {
  std::lock_guard lock(run_mutex_);
  return checkpoint_locked(server_version);
}

std::string Session::checkpoint_locked(const std::string& server_version) {
  std::lock_guard probe_lock(probe_mutex_);
  double wall;
  {
    std::lock_guard summary(summary_mutex_);
    wall = total_wall_;
  }
  return std::visit(
      [&](const auto& run) {
        constexpr int D = std::decay_t<decltype(run.model->domain_lo)>::RowsAtCompileTime;
        CheckpointSource<D> src;
        src.scene = &scene_;
        src.model = run.model.get();
        src.state = &run.state;
        src.probes = probe_log_.get();
        src.probe_frame_cursor = frame_probe_cursor_;
        src.total_wall_seconds = wall;
        src.server_version = server_version;
        src.session = name_;
        src.session_parent = parent_;
        src.session_parent_step = parent_step_;
        src.session_create_unix_nanos =
            std::chrono::duration_cast<std::chrono::nanoseconds>(created_.time_since_epoch())
                .count();
        return write_checkpoint(src);
      },
      run_);
}

template <int Dim>
void Session::take_probe_sample(Run<Dim>* run) {
  Parallel par;
  par.threads = threads_;
  run->probe_values.resize(run->model->probes.size());
  evaluate_probes(*run->model, run->state, par, &run->probe_scratch,
                  std::span<Real>(run->probe_values));
  // The unstepped-state copy is needed at step 0 only.
  if (!run->probe_scratch.fresh.x.empty()) run->probe_scratch.fresh = State<Dim>();
  std::lock_guard lock(probe_mutex_);
  probe_log_->append(run->state.step, run->state.time, run->probe_values);
}

// The stepping loop, compiled with and without probes so a scene without them has no probe
// branch per step.
template <bool kProbes, int Dim>
void Session::advance_run(Run<Dim>* run, int64_t max_steps, double until_time,
                          const std::function<bool()>& should_stop, AdvanceResult* result) {
  AdvanceResult& r = *result;
  StepOptions o;
  o.parallel.threads = threads_;
  auto& s = run->state;
  const int64_t every = run->model->probes.every_steps;
  const Real tol = 1e-12 * std::max<Real>(1, std::abs(until_time));
  while (true) {
    if (s.diverged()) {
      r.reason = StopReason::kDiverged;
      break;
    }
    if (std::isfinite(until_time) && s.time >= until_time - tol) {
      r.reason = StopReason::kReached;
      break;
    }
    if (r.steps >= max_steps) {
      r.reason = std::isfinite(until_time) ? StopReason::kStepLimit : StopReason::kReached;
      break;
    }
    if (should_stop && should_stop()) {
      r.reason = StopReason::kStopped;
      break;
    }
    o.dt_limit =
        std::isfinite(until_time) ? until_time - s.time : std::numeric_limits<Real>::infinity();
    if (!step(*run->model, &s, o)) {
      r.reason = StopReason::kDiverged;
      break;
    }
    ++r.steps;
    if constexpr (kProbes) {
      if (s.step % every == 0) take_probe_sample(run);
    }
    // The file is written here, between steps, so that a long call keeps it current.
    if (store_ != nullptr && (save_requested_.load(std::memory_order_relaxed) ||
                              (save_every_steps_ > 0 && s.step % save_every_steps_ == 0))) {
      (void)save_locked();
    }
  }
}

AdvanceResult Session::advance(int64_t max_steps, double until_time,
                               const std::function<bool()>& should_stop) {
  std::lock_guard lock(run_mutex_);
  AdvanceResult r;
  const auto t0 = std::chrono::steady_clock::now();
  std::visit(
      [&](auto& run) {
        if (probe_log_) {
          advance_run<true>(&run, max_steps, until_time, should_stop, &r);
        } else {
          advance_run<false>(&run, max_steps, until_time, should_stop, &r);
        }
      },
      run_);
  r.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  {
    std::lock_guard s(summary_mutex_);
    total_wall_ += r.wall_seconds;
  }
  refresh_summary_locked();
  return r;
}

void Session::reset() {
  std::lock_guard lock(run_mutex_);
  std::visit(
      [&](auto& run) {
        run.state = make_initial_state(*run.model);
        ++resets_;
        if (probe_log_) {
          {
            std::lock_guard probe_lock(probe_mutex_);
            probe_log_->clear();
            frame_probe_cursor_ = 0;
          }
          take_probe_sample(&run);
        }
      },
      run_);
  refresh_summary_locked();
}

AnyContinuation Session::continuation() {
  std::lock_guard lock(run_mutex_);
  return std::visit(
      [&](const auto& run) -> AnyContinuation {
        constexpr int D = std::decay_t<decltype(run.model->domain_lo)>::RowsAtCompileTime;
        Continuation<D> c;
        c.model = run.model;
        c.run.state = copy_state_proper(run.state);
        {
          std::lock_guard probe_lock(probe_mutex_);
          if (probe_log_) {
            c.run.probes = probe_log_->kept_samples();
            c.run.probe_frame_cursor = frame_probe_cursor_;
          }
        }
        {
          std::lock_guard summary(summary_mutex_);
          c.run.total_wall_seconds = total_wall_;
        }
        c.run.parent = name_;
        c.run.parent_step = run.state.step;
        return c;
      },
      run_);
}

std::shared_ptr<const FrameData> Session::snapshot(const FieldMask& mask, SnapshotProbes probes) {
  std::lock_guard lock(run_mutex_);
  auto out = std::make_shared<FrameData>();
  FrameData& f = *out;
  if (probe_log_) {
    std::lock_guard probe_lock(probe_mutex_);
    const ProbeLog& log = *probe_log_;
    if (probes == SnapshotProbes::kSinceLastFrame) {
      const int64_t cap = max_frame_probe_samples(log.num_probes());
      const int64_t since = std::max(frame_probe_cursor_, log.total() - cap);
      frame_probe_cursor_ = log.copy(since, cap, &f.probes);
    } else {
      log.copy(log.total() - 1, 1, &f.probes);
    }
  }
  std::visit(
      [&](const auto& run) {
        const auto& m = *run.model;
        const auto& s = run.state;
        constexpr int D = std::decay_t<decltype(m.domain_lo)>::RowsAtCompileTime;
        const size_t nf = s.num_fluid();
        const size_t ns = mask.solids ? m.num_solid() : 0;
        const size_t n = nf + ns;
        f.dimension = D;
        f.step = s.step;
        f.time = s.time;
        f.num_particles = static_cast<int64_t>(n);
        f.num_fluid = static_cast<int64_t>(nf);
        for (int d = 0; d < D; ++d) {
          f.domain_lo[d] = m.domain_lo[d];
          f.domain_hi[d] = m.domain_hi[d];
        }
        f.spacing = m.spacing;
        f.diagnostics = convert::to_proto(s.last);
        for (size_t k = 0; k < m.bodies.size(); ++k) {
          const auto& b = s.bodies[k];
          v1::BodyPose& pose = f.bodies.emplace_back();
          pose.set_name(m.scene.bodies[k].name.empty() ? absl::StrCat("bodies[", k, "]")
                                                       : m.scene.bodies[k].name);
          const auto vec = [&](const auto& v, int n, int first, v1::Vec3* out) {
            double c[3] = {0, 0, 0};
            for (int d = 0; d < n; ++d) c[first + d] = v[d];
            out->set_x(c[0]), out->set_y(c[1]), out->set_z(c[2]);
          };
          vec(b.center, D, 0, pose.mutable_center());
          Eigen::Quaternion<double> q = b.orientation.q;
          if constexpr (D == 2) {
            q = Eigen::AngleAxis<double>(b.orientation.angle, Eigen::Vector3d::UnitZ());
          }
          pose.set_qw(q.w()), pose.set_qx(q.x()), pose.set_qy(q.y()), pose.set_qz(q.z());
          vec(b.velocity, D, 0, pose.mutable_velocity());
          vec(b.omega, 3, 0, pose.mutable_angular_velocity());
          vec(b.force, D, 0, pose.mutable_force());
          vec(b.torque, 3, 0, pose.mutable_torque());
          pose.set_dynamic(m.bodies[k].dynamic);
        }
        // at[i]: the state's (cell-sorted) row of the frame's row i, the fluid particles in
        // increasing id order (all of them, or those left when open faces removed some).
        const size_t n_model = m.num_fluid();
        std::vector<uint32_t> at;
        {
          constexpr uint32_t kGone = UINT32_MAX;
          std::vector<uint32_t> row_of_id(n_model, kGone);
          for (size_t k = 0; k < nf; ++k) row_of_id[s.id[k]] = static_cast<uint32_t>(k);
          at.reserve(nf);
          for (uint32_t r : row_of_id) {
            if (r != kGone) at.push_back(r);
          }
        }
        // Density and pressure exist once a step has run; at t = 0 they are the rest values, or
        // with continuity density the state's initial densities and their pressures.
        const bool has_rho = s.rho.size() == nf, has_p = s.p.size() == nf;
        const auto eos_p = [&](Real rho) {
          return std::visit([&](const auto& e) { return e.pressure(rho); }, m.eos);
        };
        if (mask.position) {
          f.position.resize(n * D);
          for (size_t i = 0; i < nf; ++i) {
            for (int d = 0; d < D; ++d) f.position[i * D + d] = s.x[at[i]][d];
          }
          for (size_t b = 0; b < ns; ++b) {
            for (int d = 0; d < D; ++d) f.position[(nf + b) * D + d] = m.solids.x[b][d];
          }
        }
        if (mask.velocity) {
          f.velocity.assign(n * D, 0.0);
          for (size_t i = 0; i < nf; ++i) {
            for (int d = 0; d < D; ++d) f.velocity[i * D + d] = s.v[at[i]][d];
          }
        }
        if (mask.density) {
          f.density.assign(n, m.rho0);
          if (has_rho) {
            for (size_t i = 0; i < nf; ++i) f.density[i] = s.rho[at[i]];
          }
        }
        if (mask.pressure) {
          f.pressure.assign(n, eos_p(m.rho0));
          if (has_p) {
            for (size_t i = 0; i < nf; ++i) f.pressure[i] = s.p[at[i]];
          } else if (has_rho) {
            for (size_t i = 0; i < nf; ++i) f.pressure[i] = eos_p(s.rho[at[i]]);
          }
          // Solid particles mirror the pressure of the fluid next to them; they carry 0 here.
          for (size_t b = 0; b < ns; ++b) f.pressure[nf + b] = 0;
        }
        if (mask.kind) {
          f.kind.assign(n, 0);
          std::fill(f.kind.begin() + static_cast<std::ptrdiff_t>(nf), f.kind.end(), 1);
        }
        if (mask.id) {
          // A fluid particle's id; the solid particles numbered on from the model's fluid count.
          f.id.resize(n);
          for (size_t i = 0; i < nf; ++i) f.id[i] = s.id[at[i]];
          for (size_t b = 0; b < ns; ++b) f.id[nf + b] = static_cast<uint32_t>(n_model + b);
        }
      },
      run_);
  return out;
}

void Session::refresh_summary_locked() {
  std::visit(
      [&](const auto& run) {
        const auto& s = run.state;
        std::lock_guard lock(summary_mutex_);
        diagnostics_ = convert::to_proto(s.last);  // s.last carries the state's step and time
        diverged_ = s.diverged();
        diagnosis_ = diverged_ ? convert::to_proto(s.diagnosis) : v1::Diagnosis();
        time_ = s.time;
      },
      run_);
}

int64_t Session::probe_samples(int64_t since, int64_t max_samples, v1::ProbeSamples* out) const {
  std::lock_guard lock(probe_mutex_);
  if (!probe_log_) {
    out->Clear();
    return 0;
  }
  return probe_log_->copy(since, max_samples, out);
}

v1::ProbeSamples Session::newest_probe_sample() const {
  v1::ProbeSamples out;
  std::lock_guard lock(probe_mutex_);
  if (probe_log_) probe_log_->copy(probe_log_->total() - 1, 1, &out);
  return out;
}

double Session::time() const {
  std::lock_guard lock(summary_mutex_);
  return time_;
}

int64_t Session::current_step() const {
  std::lock_guard lock(summary_mutex_);
  return diagnostics_.step();
}

bool Session::diverged() const {
  std::lock_guard lock(summary_mutex_);
  return diverged_;
}

v1::Diagnosis Session::diagnosis() const {
  std::lock_guard lock(summary_mutex_);
  return diagnosis_;
}

void Session::touch() {
  std::lock_guard lock(summary_mutex_);
  last_use_ = std::chrono::steady_clock::now();
  last_use_wall_ = std::chrono::system_clock::now();
}

double Session::idle_seconds() const {
  std::lock_guard lock(summary_mutex_);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - last_use_).count();
}

v1::Session Session::describe(bool with_scene) const {
  v1::Session out;
  if (store_) *out.mutable_durability() = durability();
  out.set_name(name_);
  if (with_scene) *out.mutable_scene() = scene_;
  *out.mutable_facts() = facts_;
  *out.mutable_create_time() = to_timestamp(created_);
  std::lock_guard lock(summary_mutex_);
  out.set_state(diverged_ ? v1::SESSION_STATE_DIVERGED : v1::SESSION_STATE_READY);
  *out.mutable_diagnostics() = diagnostics_;
  if (diverged_) *out.mutable_diagnosis() = diagnosis_;
  *out.mutable_last_use_time() = to_timestamp(last_use_wall_);
  out.set_total_wall_seconds(total_wall_);
  out.set_parent(parent_);
  out.set_parent_step(parent_step_);
  return out;
}

void Session::make_durable(StateStore* store, int64_t every_steps, std::string server_version,
                           double error_log_every_seconds) {
  store_ = store;
  save_every_steps_ = every_steps;
  server_version_ = std::move(server_version);
  error_log_every_seconds_ = error_log_every_seconds;
}

Session::SaveKey Session::save_key_locked() const {
  return std::visit(
      [&](const auto& run) {
        return SaveKey{run.state.step, resets_, run.state.diverged()};
      },
      run_);
}

void Session::mark_saved(int64_t file_bytes) {
  std::lock_guard lock(run_mutex_);
  saved_key_ = save_key_locked();
  const double t = std::visit([](const auto& run) { return double(run.state.time); }, run_);
  std::lock_guard d(durable_mutex_);
  saved_step_ = saved_key_.step;
  saved_time_ = std::chrono::system_clock::now();
  saved_bytes_ = file_bytes;
  ever_attempted_ = true;
  last_attempt_ = std::chrono::steady_clock::now();
  last_save_ = SaveResult{false, store_->path_of(name_), saved_step_, t, file_bytes, 0};
}

absl::Status Session::save() {
  if (!store_) return absl::OkStatus();
  std::lock_guard lock(run_mutex_);
  return save_locked();
}

absl::Status Session::save_locked() {
  if (!store_) return absl::OkStatus();
  save_requested_.store(false, std::memory_order_relaxed);
  // Every save_now() request made before this point sees the state written (or found current)
  // here.
  const int64_t serves = save_requests_.load();
  const auto served = [&](absl::Status st, const SaveResult* result) {
    {
      std::lock_guard d(durable_mutex_);
      saves_served_ = std::max(saves_served_, serves);
      last_save_status_ = std::move(st);
      if (result != nullptr) last_save_ = *result;
      if (last_save_status_.ok()) last_save_.written = result != nullptr && result->written;
    }
    save_done_.notify_all();
  };
  const SaveKey key = save_key_locked();
  {
    std::lock_guard d(durable_mutex_);
    ever_attempted_ = true;
    last_attempt_ = std::chrono::steady_clock::now();
  }
  bool removed;
  {
    std::lock_guard f(file_mutex_);
    removed = removed_;
  }
  if (removed) {
    served(absl::NotFoundError("session " + name_ + " was deleted"), nullptr);
    return absl::OkStatus();
  }
  if (key == saved_key_) {
    served(absl::OkStatus(), nullptr);
    return absl::OkStatus();
  }
  const auto t0 = std::chrono::steady_clock::now();
  const std::string bytes = checkpoint_locked(server_version_);
  const double sim_time = std::visit([](const auto& run) { return double(run.state.time); }, run_);
  absl::Status st;
  {
    std::lock_guard f(file_mutex_);
    if (removed_) {
      served(absl::NotFoundError("session " + name_ + " was deleted"), nullptr);
      return absl::OkStatus();
    }
    st = store_->write(name_, bytes);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int64_t failed_before = 0, kept_step = -1;
  // A failed write is logged when it starts a run of failures or the rate limit's interval has
  // passed since the last line (a full disk under --checkpoint_every_steps 1 would otherwise
  // log every step); `not_logged` failures were left out in between.
  bool log_error = false;
  int64_t not_logged = 0;
  double since_logged = 0;
  {
    std::lock_guard d(durable_mutex_);
    failed_before = failed_writes_;
    if (!st.ok()) {
      const auto now = std::chrono::steady_clock::now();
      since_logged = std::chrono::duration<double>(now - error_logged_).count();
      log_error = failed_writes_ == 0 || since_logged >= error_log_every_seconds_;
      if (log_error) {
        not_logged = failed_writes_ == 0 ? 0 : errors_not_logged_;
        error_logged_ = now;
        errors_not_logged_ = 0;
      } else {
        ++errors_not_logged_;
      }
    } else {
      errors_not_logged_ = 0;
    }
    if (st.ok()) {
      saved_step_ = key.step;
      saved_time_ = std::chrono::system_clock::now();
      saved_bytes_ = static_cast<int64_t>(bytes.size());
      saved_write_seconds_ = seconds;
      last_error_.clear();
      failed_writes_ = 0;
    } else {
      last_error_ = std::string(st.message());
      last_error_time_ = std::chrono::system_clock::now();
      ++failed_writes_;
    }
    kept_step = saved_step_;
  }
  if (st.ok()) {
    saved_key_ = key;
    const SaveResult written{
        true,   store_->path_of(name_), key.step, sim_time, static_cast<int64_t>(bytes.size()),
        seconds};
    served(absl::OkStatus(), &written);
    spdlog::debug("{} written at step {}: {} bytes in {:.1f} ms", name_, key.step, bytes.size(),
                  1e3 * seconds);
    if (failed_before > 0) {
      spdlog::info("{} written again at step {} after {} failed writes", name_, key.step,
                   failed_before);
    }
  } else {
    served(st, nullptr);
    if (log_error) {
      spdlog::error("{}: checkpoint at step {} not written; {}: {}{}", name_, key.step,
                    kept_step < 0 ? std::string("there is no file yet")
                                  : "the file keeps step " + std::to_string(kept_step),
                    std::string(st.message()),
                    failed_before == 0
                        ? std::string()
                        : absl::StrFormat(" (%d failed writes in a row; %d more in the last "
                                          "%.3g s not logged)",
                                          failed_before + 1, not_logged, since_logged));
    }
  }
  return st;
}

absl::StatusOr<Session::SaveResult> Session::save_now(const std::function<absl::Status()>& stop) {
  if (!store_) {
    return absl::FailedPreconditionError(
        "this server keeps no state directory (start sphd with --state_dir DIR); "
        "CheckpointSession (sphctl checkpoint) saves a checkpoint to a file of your own");
  }
  const int64_t ticket = save_requests_.fetch_add(1) + 1;
  while (true) {
    {
      std::unique_lock lock(run_mutex_, std::try_to_lock);
      if (lock.owns_lock()) {
        (void)save_locked();
      } else {
        // A call holds the run: its stepping loop writes after its current step.
        save_requested_.store(true, std::memory_order_relaxed);
      }
    }
    std::unique_lock d(durable_mutex_);
    // Polled: the call holding the run may end without another step (and so without writing).
    save_done_.wait_for(d, std::chrono::milliseconds(20), [&] { return saves_served_ >= ticket; });
    if (saves_served_ >= ticket) {
      if (!last_save_status_.ok()) return last_save_status_;
      return last_save_;
    }
    d.unlock();
    if (stop) {
      if (absl::Status st = stop(); !st.ok()) return st;
    }
  }
}

void Session::save_if_due(double every_seconds) {
  if (!store_) return;
  {
    std::lock_guard d(durable_mutex_);
    if (ever_attempted_) {
      const double since =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - last_attempt_).count();
      if (every_seconds <= 0 || since < every_seconds) return;
    }
  }
  std::unique_lock lock(run_mutex_, std::try_to_lock);
  if (!lock.owns_lock()) {
    save_requested_.store(true, std::memory_order_relaxed);
    return;
  }
  (void)save_locked();
}

void Session::forget_file() {
  if (!store_) return;
  std::lock_guard f(file_mutex_);
  removed_ = true;
  if (absl::Status st = store_->remove(name_); !st.ok()) {
    spdlog::error("{} deleted, but its file stays: {}", name_, std::string(st.message()));
  }
}

bool Session::last_save_failed() const {
  std::lock_guard d(durable_mutex_);
  return failed_writes_ > 0;
}

std::string Session::last_save_error() const {
  std::lock_guard d(durable_mutex_);
  return last_error_;
}

v1::Durability Session::durability() const {
  v1::Durability out;
  if (!store_) return out;
  int64_t step;
  {
    std::lock_guard lock(summary_mutex_);
    step = diagnostics_.step();
  }
  out.set_path(store_->path_of(name_));
  out.set_estimated_bytes(checkpoint_bytes_);
  std::lock_guard d(durable_mutex_);
  out.set_saved_step(saved_step_);
  if (saved_step_ >= 0) {
    *out.mutable_saved_time() = to_timestamp(saved_time_);
    out.set_saved_bytes(saved_bytes_);
    out.set_saved_write_seconds(saved_write_seconds_);
  }
  out.set_unsaved_steps(std::max<int64_t>(0, step - std::max<int64_t>(0, saved_step_)));
  out.set_last_error(last_error_);
  if (!last_error_.empty()) *out.mutable_last_error_time() = to_timestamp(last_error_time_);
  out.set_failed_writes(failed_writes_);
  return out;
}

}  // namespace sph::service
