#include "server/engine/monitor.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "absl/strings/str_format.h"
#include "server/engine/bodies.h"

namespace sph {
namespace {

template <int Dim>
bool finite_vec(const Vec<Dim>& a) {
  for (int d = 0; d < Dim; ++d) {
    if (!std::isfinite(a[d])) return false;
  }
  return true;
}

template <int Dim>
DivergenceCheck check_particle(const Model<Dim>& model, const State<Dim>& s, int64_t i) {
  if (!std::isfinite(s.rho[i]) || !finite_vec<Dim>(s.a[i]) || !finite_vec<Dim>(s.v_next[i]) ||
      !finite_vec<Dim>(s.x_next[i])) {
    return DivergenceCheck::kNonFinite;
  }
  // An integrated density must stay finite and positive (p / rho^2 divides by it).
  if (model.terms.continuity && !(s.rho[i] > 0)) {
    return DivergenceCheck::kNonFinite;
  }
  // Periodic axes wrap in integrate(), so every axis must be inside the box; a particle past a
  // solid wall's outermost layer has left through it.
  if (model.axis_outside_domain(s.x_next[i]) >= 0) return DivergenceCheck::kLeftDomain;
  // Inside the wall's layers, or in an obstacle: the wall did not hold.
  if (model.solid_at(s.x_next[i]).any()) return DivergenceCheck::kWallPenetration;
  if (model.terms.bodies && body_at(model, s.bodies_next, s.x_next[i]).body >= 0) {
    return DivergenceCheck::kWallPenetration;
  }
  if (s.rho[i] > model.rho0 * (1 + model.max_compression)) return DivergenceCheck::kCompression;
  return DivergenceCheck::kNone;
}

}  // namespace

template <int Dim>
Diagnosis check_state(const Model<Dim>& model, const Parallel& par, const State<Dim>& s, Real dt) {
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  int64_t first = std::numeric_limits<int64_t>::max();
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(min : first)
  for (int64_t i = 0; i < n; ++i) {
    if (i < first && check_particle(model, s, i) != DivergenceCheck::kNone) first = i;
  }
  Diagnosis d;
  if (first == std::numeric_limits<int64_t>::max()) return d;
  d.check = check_particle(model, s, first);
  d.step = s.step;
  d.time = s.time;
  d.particle = s.id[first];
  // Where the check failed: the new position for a particle that left, else the position
  // the step's density and forces were evaluated at.
  const bool moved = d.check == DivergenceCheck::kLeftDomain ||
                     d.check == DivergenceCheck::kWallPenetration;
  const auto& x = moved ? s.x_next[first] : s.x[first];
  const auto& v = s.v_next[first];
  const Real z = Dim > 2 ? x[2 % Dim] : 0;
  const std::string where = absl::StrFormat("at (%g, %g, %g)", x[0], x[1], z);
  switch (d.check) {
    case DivergenceCheck::kNonFinite:
      d.message = absl::StrFormat(
          "NON_FINITE: particle %d %s in step %d (t = %g s) has rho = %g, |a| = %g m/s^2, "
          "|v| = %g m/s after dt = %g s",
          d.particle, where, d.step, d.time, s.rho[first], s.a[first].norm(), v.norm(), dt);
      break;
    case DivergenceCheck::kLeftDomain:
      d.message = absl::StrFormat(
          "LEFT_DOMAIN: particle %d left the domain in step %d (t = %g s, dt = %g s): %s with "
          "|v| = %g m/s",
          d.particle, d.step, d.time, dt, where, v.norm());
      break;
    case DivergenceCheck::kWallPenetration: {
      const typename Model<Dim>::SolidAt at = model.solid_at(x);
      std::string solid;
      if (at.face >= 0) {
        const int axis = at.face / 2;
        const bool upper = at.face % 2;
        solid = absl::StrFormat("the wall at %c = %g (the domain's %s %c face)", "xyz"[axis],
                                upper ? model.domain_hi[axis] : model.domain_lo[axis],
                                upper ? "upper" : "lower", "xyz"[axis]);
      } else if (at.obstacle >= 0) {
        solid = absl::StrFormat("obstacles[%d]", at.obstacle);
      }
      Real depth = at.depth;
      if (!at.any()) {
        const BodyAt in = body_at(model, s.bodies_next, x);
        solid = model.bodies[in.body].label;
        depth = in.depth;
      }
      const auto in_solid = [&](int64_t i) {
        return model.solid_at(s.x_next[i]).any() ||
               (model.terms.bodies && body_at(model, s.bodies_next, s.x_next[i]).body >= 0);
      };
      int64_t inside = 0;
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(+ : inside)
      for (int64_t i = 0; i < n; ++i) inside += in_solid(i) ? 1 : 0;
      d.message = absl::StrFormat(
          "WALL_PENETRATION: particle %d entered %s, %.3g particle spacings past its face "
          "(among its solid particles) in step %d (t = %g s, dt = %g s): %s with |v| = %g m/s; "
          "%d fluid particle(s) inside solids. The wall's pressure did not stop the fluid: a "
          "stiffer fluid (a higher sound speed) or a smaller time step holds it",
          d.particle, solid, depth / model.spacing, d.step, d.time, dt, where, v.norm(), inside);
      break;
    }
    case DivergenceCheck::kCompression:
      if (s.step == 0) {
        // Nothing has moved yet: the scene itself starts compressed.
        d.message = absl::StrFormat(
            "COMPRESSION: particle %d %s starts compressed by %.1f%% (step 0, t = %g s), above "
            "the bound monitor.max_compression = %g; do fluid blocks overlap?",
            d.particle, where, 100 * (s.rho[first] / model.rho0 - 1), d.time,
            model.max_compression);
        break;
      }
      d.message = absl::StrFormat(
          "COMPRESSION: particle %d %s compressed by %.1f%% in step %d (t = %g s, dt = %g s), "
          "above the bound monitor.max_compression = %g; the fluid is too soft for this flow "
          "(raise the "
          "sound speed or stiffness) or the time step too large",
          d.particle, where, 100 * (s.rho[first] / model.rho0 - 1), d.step, d.time, dt,
          model.max_compression);
      break;
    default:
      break;
  }
  return d;
}

template <int Dim>
Diagnosis check_time_step(const Model<Dim>& model, const State<Dim>& s, const TimeStepChoice& dt) {
  Diagnosis d;
  // The floor guards the adaptive rule only; a fixed step is the user's choice.
  const bool adaptive = model.time_step.mode == TimeStepMode::kAdaptive;
  if (adaptive && dt.reason != DtReason::kLimit && !(dt.dt >= model.dt_floor)) {
    d.check = DivergenceCheck::kTimeStepFloor;
    d.step = s.step;
    d.time = s.time;
    const int64_t k = limiting_particle(model, s, dt.reason);
    std::string who = "no particle";
    if (k >= 0) {
      d.particle = s.id[k];
      const Vec<Dim>& x = s.x[k];
      who = absl::StrFormat(
          "particle %d at (%g, %g, %g), |v| = %g m/s, |a| = %g m/s^2, "
          "rho = %g",
          d.particle, x[0], x[1], Dim > 2 ? x[2 % Dim] : 0, s.v[k].norm(), s.a[k].norm(), s.rho[k]);
    }
    d.message = absl::StrFormat(
        "TIME_STEP_FLOOR: time step %g s (set by the %s criterion, |v|max = %g m/s, |a|max = "
        "%g m/s^2, c_max = %g m/s) fell below the floor %g s in step %d (t = %g s); the limiting "
        "%s",
        dt.dt, to_string(dt.reason), dt.max_speed, dt.max_accel, dt.max_sound_speed, model.dt_floor,
        s.step, s.time, who);
    return d;
  }
  // A step the clock cannot register (zero, negative, NaN, or below the resolution of t) would
  // repeat forever without reaching any end time; whatever set it, the run cannot go on.
  if (!(s.time + dt.dt > s.time)) {
    d.check = DivergenceCheck::kTimeStepFloor;
    d.step = s.step;
    d.time = s.time;
    d.message = absl::StrFormat(
        "TIME_STEP_FLOOR: time step %g s (set by the %s criterion, |v|max = %g m/s, |a|max = %g "
        "m/s^2) does not advance the time t = %g s in step %d",
        dt.dt, to_string(dt.reason), dt.max_speed, dt.max_accel, s.time, s.step);
  }
  return d;
}

template Diagnosis check_state<2>(const Model<2>&, const Parallel&, const State<2>&, Real);
template Diagnosis check_state<3>(const Model<3>&, const Parallel&, const State<3>&, Real);
template Diagnosis check_time_step<2>(const Model<2>&, const State<2>&, const TimeStepChoice&);
template Diagnosis check_time_step<3>(const Model<3>&, const State<3>&, const TimeStepChoice&);

}  // namespace sph
