#include "server/engine/step.h"

#include <algorithm>
#include <chrono>
#include <string>
#include <utility>

#include "absl/strings/str_format.h"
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

class Lap {
 public:
  double next() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    return s;
  }

 private:
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

template <int Dim>
void fill_diagnostics(const Model<Dim>& model, const Parallel& par, Real dt, DtReason reason,
                      State<Dim>* s) {
  Diagnostics& d = s->last;
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  d.step = s->step;
  d.time = s->time;
  d.dt = dt;
  d.dt_reason = reason;
  d.num_fluid = n;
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
// failed step made, NaN included.
template <int Dim>
void diverge(const Model<Dim>& model, const Parallel& par, State<Dim>* s, Diagnosis d) {
  undo_density_update(model, s);
  if (model.terms.continuity) compute_pressure(model, par, s);
  s->status = RunStatus::kDiverged;
  s->diagnosis = std::move(d);
}

}  // namespace

template <int Dim>
bool step(const Model<Dim>& model, State<Dim>* s, const StepOptions& options) {
  if (s->diverged()) return false;
  const Parallel& par = options.parallel;
  StageTimes t;
  Lap lap;
  sort_particles_by_cell(model, par, s);
  t.sort = lap.next();
  build_neighbor_lists(model, par, s);
  t.neighbors = lap.next();
  compute_density(model, par, s);
  t.density = lap.next();
  compute_pressure(model, par, s);
  t.pressure = lap.next();
  compute_forces(model, par, s);
  t.forces = lap.next();
  const TimeStepChoice dt = choose_time_step(model, par, *s, options.dt_limit);
  t.time_step = lap.next();
  // The floor guards the adaptive rule only; a fixed step is the user's choice.
  const bool adaptive = model.time_step.mode == TimeStepMode::kAdaptive;
  if (adaptive && dt.reason != DtReason::kLimit && !(dt.dt >= model.dt_floor)) {
    Diagnosis d;
    d.check = DivergenceCheck::kTimeStepFloor;
    d.step = s->step;
    d.time = s->time;
    const int64_t k = limiting_particle(model, *s, dt.reason);
    std::string who = "no particle";
    if (k >= 0) {
      d.particle = s->id[k];
      const Vec<Dim>& x = s->x[k];
      who = absl::StrFormat(
          "particle %d at (%g, %g, %g), |v| = %g m/s, |a| = %g m/s^2, "
          "rho = %g",
          d.particle, x[0], x[1], Dim > 2 ? x[2 % Dim] : 0, s->v[k].norm(), s->a[k].norm(),
          s->rho[k]);
    }
    d.message = absl::StrFormat(
        "TIME_STEP_FLOOR: time step %g s (set by the %s criterion, |v|max = %g m/s, |a|max = "
        "%g m/s^2, c_max = %g m/s) fell below the floor %g s in step %d (t = %g s); the limiting "
        "%s",
        dt.dt, to_string(dt.reason), dt.max_speed, dt.max_accel, dt.max_sound_speed, model.dt_floor,
        s->step, s->time, who);
    diverge(model, par, s, std::move(d));
    return false;
  }
  // A step the clock cannot register (zero, negative, NaN, or below the resolution of t) would
  // repeat forever without reaching any end time; whatever set it, the run cannot go on.
  if (!(s->time + dt.dt > s->time)) {
    Diagnosis d;
    d.check = DivergenceCheck::kTimeStepFloor;
    d.step = s->step;
    d.time = s->time;
    d.message = absl::StrFormat(
        "TIME_STEP_FLOOR: time step %g s (set by the %s criterion, |v|max = %g m/s, |a|max = %g "
        "m/s^2) does not advance the time t = %g s in step %d",
        dt.dt, to_string(dt.reason), dt.max_speed, dt.max_accel, s->time, s->step);
    diverge(model, par, s, std::move(d));
    return false;
  }
  integrate(model, par, dt.dt, dt.max_speed, s);
  t.integrate = lap.next();
  Diagnosis d = check_state(model, par, *s, dt.dt);
  t.monitor = lap.next();
  if (d.check != DivergenceCheck::kNone) {
    diverge(model, par, s, std::move(d));
    return false;
  }
  std::swap(s->x, s->x_next);
  std::swap(s->v, s->v_next);
  s->rho_dt = dt.dt;
  s->step += 1;
  s->time += dt.dt;
  fill_diagnostics(model, par, dt.dt, dt.reason, s);
  t.monitor += lap.next();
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
