#include "server/engine/step.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>

#include "server/engine/bodies.h"
#include "server/engine/density.h"
#include "server/engine/forces.h"
#include "server/engine/integrate.h"
#include "server/engine/monitor.h"
#include "server/engine/neighbor_search.h"
#include "server/engine/pressure.h"
#include "server/engine/sort_particles.h"
#include "server/engine/time_step.h"

namespace sph {
namespace {

// Adds the wall-clock time from its construction to its destruction to *seconds.
class StageTimer {
 public:
  explicit StageTimer(double* seconds) : seconds_(seconds) {}
  StageTimer(const StageTimer&) = delete;
  StageTimer& operator=(const StageTimer&) = delete;
  ~StageTimer() {
    *seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  double* seconds_;
  const std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

// Runs one stage under a StageTimer and returns what the stage returns.
template <class Stage>
auto timed(double* seconds, Stage&& stage) {
  const StageTimer timer(seconds);
  return stage();
}

template <int Dim>
void fill_diagnostics(const Model<Dim>& model, const Parallel& par, const TimeStepChoice& dt,
                      int64_t dt_particle_id, State<Dim>* s) {
  Diagnostics& d = s->last;
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  d.step = s->step;
  d.time = s->time;
  d.dt = dt.dt;
  d.dt_reason = dt.reason;
  d.dt_acoustic = dt.dt_acoustic;
  d.dt_force = dt.dt_force;
  d.dt_particle = dt_particle_id;
  d.dt_particle_position = dt.particle >= 0 ? dt.particle_x : Vec3{};
  d.num_fluid = n;
  d.num_removed = s->num_removed;
  d.wall_contacts = s->wall_contacts;
  d.num_solid = static_cast<int64_t>(model.num_solid());
  Real v2max = 0, emax = 0;
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(max : v2max, emax)
  for (int64_t i = 0; i < n; ++i) {
    v2max = std::max(v2max, s->v[i].squaredNorm());
    emax = std::max(emax, s->rho[i] / model.rho0 - 1);
  }
  d.max_speed = std::sqrt(v2max);
  d.max_density_error = emax;
  const Real inv_rho0 = 1 / model.rho0;
  d.mean_density_error =
      n > 0 ? deterministic_sum(
                  n, par, [&](int64_t i) { return std::max<Real>(0, s->rho[i] * inv_rho0 - 1); }) /
                  n
            : 0;
  d.kinetic_energy =
      deterministic_sum(n, par, [&](int64_t i) { return 0.5 * s->m[i] * s->v[i].squaredNorm(); });
}

// Stops the run in a step that failed after its density stage: the state goes back to what the
// last successful step left (positions and velocities were never replaced; the continuity
// update is undone and the pressures follow), so a diverged session hands out no value the
// failed step made, NaN included. Returns false, what step() returns for a failed step.
template <int Dim>
bool diverge(const Model<Dim>& model, const Parallel& par, Diagnosis d, State<Dim>* s) {
  undo_density_update(model, s);
  if (model.terms.continuity) compute_pressure(model, par, s);
  s->status = RunStatus::kDiverged;
  s->diagnosis = std::move(d);
  return false;
}

// Open faces: the particles that crossed one leave the state. Every per-particle array of the
// step keeps its order (a stable compaction), and the grid's cell ranges are shifted to match,
// so what reads the state between steps (frames, probes, a checkpoint) sees the particles that
// are left, in the order the next step's sort starts from.
template <int Dim>
void remove_past_open_faces(const Model<Dim>& model, State<Dim>* s) {
  const size_t n = s->num_fluid();
  size_t first = 0;
  while (first < n && !model.past_open_face(s->x[first])) ++first;
  if (first == n) return;
  std::vector<uint32_t> removed_before(n + 1, 0);  // removed among [0, k)
  for (size_t k = 0; k < n; ++k) {
    removed_before[k + 1] = removed_before[k] + (model.past_open_face(s->x[k]) ? 1 : 0);
  }
  const auto compact = [&](auto& a) {
    if (a.size() != n) return;  // an array this run does not have
    size_t out = 0;
    for (size_t k = 0; k < n; ++k) {
      if (removed_before[k + 1] == removed_before[k]) a[out++] = a[k];
    }
    a.resize(out);
  };
  // x last: it decides, through removed_before, what the others keep.
  compact(s->v);
  compact(s->m);
  compact(s->id);
  compact(s->rho);
  compact(s->rho_before_update);
  compact(s->p);
  compact(s->p_over_rho2);
  compact(s->a);
  compact(s->shift);
  compact(s->x);
  s->cells.remove_particles(removed_before, n);
  s->num_removed += static_cast<int64_t>(removed_before[n]);
}

// The commit: the proposed positions and velocities become the state, the clock advances, and
// the diagnostics describe the new state.
template <int Dim>
void commit(const Model<Dim>& model, const Parallel& par, const TimeStepChoice& dt, State<Dim>* s) {
  // (The id before the open faces remove particles; positions are the step's start.)
  const int64_t dt_particle_id = dt.particle >= 0 ? static_cast<int64_t>(s->id[dt.particle]) : -1;
  std::swap(s->x, s->x_next);
  std::swap(s->v, s->v_next);
  s->pending_rho_dt = dt.dt;
  s->step += 1;
  s->time += dt.dt;
  s->wall_contacts += s->step_wall_contacts;
  if (model.terms.bodies) {
    std::swap(s->bodies, s->bodies_next);
    s->body_wall_contacts += s->step_body_wall_contacts;
  }
  if (model.terms.open_faces) remove_past_open_faces(model, s);
  fill_diagnostics(model, par, dt, dt_particle_id, s);
}

}  // namespace

template <int Dim>
bool step(const Model<Dim>& model, State<Dim>* s, const StepOptions& options) {
  if (s->diverged()) return false;
  const Parallel& par = options.parallel;
  StageTimes t;
  timed(&t.sort, [&] { sort_particles_by_cell(model, par, s); });
  timed(&t.neighbors, [&] { build_neighbor_lists(model, par, s); });
  const bool bodies = model.terms.bodies;  // each stage's body pass (bodies.h)
  if (bodies) timed(&t.neighbors, [&] { prepare_bodies(model, par, s); });
  timed(&t.density, [&] { compute_density(model, par, s); });
  if (bodies) timed(&t.density, [&] { add_body_density(model, par, s); });
  timed(&t.pressure, [&] { compute_pressure(model, par, s); });
  timed(&t.pressure, [&] { compute_solid_pressure(model, par, s); });
  timed(&t.forces, [&] { compute_forces(model, par, s); });
  if (bodies) timed(&t.forces, [&] { add_body_forces(model, par, s); });
  const TimeStepChoice dt =
      timed(&t.time_step, [&] { return choose_time_step(model, par, *s, options.dt_limit); });
  Diagnosis d = timed(&t.monitor, [&] { return check_time_step(model, *s, dt); });
  if (d.check != DivergenceCheck::kNone) return diverge(model, par, std::move(d), s);
  if (bodies) timed(&t.integrate, [&] { advance_bodies(model, dt.dt, s); });
  timed(&t.integrate, [&] { integrate(model, par, dt.dt, dt.max_speed, s); });
  if (bodies) timed(&t.integrate, [&] { apply_body_contacts(model, par, s); });
  d = timed(&t.monitor, [&] { return check_state(model, par, *s, dt.dt); });
  if (d.check != DivergenceCheck::kNone) return diverge(model, par, std::move(d), s);
  timed(&t.monitor, [&] { commit(model, par, dt, s); });
  s->last.stages = t;
  s->last.wall_seconds = t.total();
  return true;
}

template <int Dim>
int64_t step_n(const Model<Dim>& model, State<Dim>* state, int64_t steps,
               const StepOptions& options) {
  int64_t done = 0;
  while (done < steps && step(model, state, options)) ++done;
  return done;
}

template <int Dim>
int64_t step_until(const Model<Dim>& model, State<Dim>* state, Real t_end,
                   const StepOptions& options, int64_t max_steps) {
  int64_t done = 0;
  StepOptions o = options;
  // Within a relative 1e-12 of the end time counts as arrived (no sliver steps).
  const Real tol = 1e-12 * std::max<Real>(1, std::abs(t_end));
  while (done < max_steps && state->time < t_end - tol) {
    o.dt_limit = std::min(options.dt_limit, t_end - state->time);
    if (!step(model, state, o)) break;
    ++done;
  }
  return done;
}

#define SPH_INSTANTIATE(D)                                                             \
  template bool step<D>(const Model<D>&, State<D>*, const StepOptions&);               \
  template int64_t step_n<D>(const Model<D>&, State<D>*, int64_t, const StepOptions&); \
  template int64_t step_until<D>(const Model<D>&, State<D>*, Real, const StepOptions&, int64_t);
SPH_INSTANTIATE(2)
SPH_INSTANTIATE(3)
#undef SPH_INSTANTIATE

}  // namespace sph
