#include "server/engine/time_step.h"

#include <algorithm>
#include <cmath>
#include <span>

#include "server/engine/pair_neighbors.h"

namespace sph {
namespace {

// Largest Tait sound speed over the fluid: c_i = c0 (rho_i / rho0)^((gamma - 1) / 2), the
// local dp/drho, never below c0. The linear law has dp/drho = k everywhere.
template <int Dim>
Real max_sound_speed(const Model<Dim>& model, const State<Dim>&, Real rho_max) {
  const auto* tait = std::get_if<TaitEos>(&model.eos);
  if (tait == nullptr || !(rho_max > model.rho0)) return model.c0;
  return model.c0 * std::pow(rho_max / model.rho0, 0.5 * (tait->gamma - 1));
}

// max over the approaching pairs of one neighbour list (Nb, pair_neighbors.h) of
// -v_ij . r_ij / (r_ij^2 + eps h^2).
template <int Dim, class Nb>
Real max_approach(const GridGeometry<Dim>& grid, bool periodic, const Nb& nb,
                  std::span<const uint32_t> list, const Vec<Dim>& xi, const Vec<Dim>& vi, Real h2,
                  Real eps_h2) {
  Real m = 0;
  for (const uint32_t j : list) {
    Vec<Dim> xj, vj;
    for (int d = 0; d < Dim; ++d) {
      xj[d] = nb.position(j, d);
      vj[d] = nb.velocity(j, d);
    }
    const Vec<Dim> r = periodic ? min_image(grid, Vec<Dim>(xi - xj)) : Vec<Dim>(xi - xj);
    const Real r2 = r.squaredNorm();
    if (r2 >= h2) continue;  // (a list may hold pairs just past h)
    const Real vr = Nb::kMoving ? (vi - vj).dot(r) : vi.dot(r);
    if (vr < 0) m = std::max(m, -vr / (r2 + eps_h2));
  }
  return m;
}

// max over approaching pairs of |mu_ij| = l |v_ij . r_ij| / (r_ij^2 + eps h^2), the quadratic
// (beta) term's share of the signal speed (Monaghan 1992); solid neighbours count with no-slip
// walls, where the viscosity acts on them.
template <int Dim>
Real max_mu(const Model<Dim>& model, const Parallel& par, const State<Dim>& s,
            const ArtificialViscosity& av) {
  const GridGeometry<Dim>& grid = model.grid;
  const bool periodic = grid.any_periodic();
  const Real h2 = model.h * model.h;
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  const FluidNeighbors<Dim> fluid{.x = n > 0 ? s.x[0].data() : nullptr,
                                  .v = n > 0 ? s.v[0].data() : nullptr};
  const SolidNeighbors<Dim, true> solid{
      .x = model.num_solid() > 0 ? model.solids.x[0].data() : nullptr};
  Real mu_max = 0;
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(max : mu_max)
  for (int64_t i = 0; i < n; ++i) {
    Real m = max_approach(grid, periodic, fluid, s.neighbors.fluid(i), s.x[i], s.v[i], h2,
                          av.eps_h2);
    if (model.terms.solid_no_slip) {
      m = std::max(m, max_approach(grid, periodic, solid, s.neighbors.solid(i), s.x[i], s.v[i],
                                   h2, av.eps_h2));
    }
    mu_max = std::max(mu_max, m);
  }
  return av.l * mu_max;
}

// The first particle in the state's order whose value(i) equals `max` (found by a max
// reduction), -1 if none: a min reduction over indices, so the same whatever the thread count.
template <class F>
int64_t first_at_max(int64_t n, const Parallel& par, Real max, F&& value) {
  int64_t first = n;
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(min : first)
  for (int64_t i = 0; i < n; ++i) {
    if (value(i) == max) first = std::min(first, i);
  }
  return first < n ? first : -1;
}

}  // namespace

template <int Dim>
int64_t limiting_particle(const Model<Dim>& model, const State<Dim>& s, DtReason reason) {
  int64_t best = -1;
  Real best_value = -1;
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    Real value;
    if (reason == DtReason::kForce) {
      value = s.a[i].squaredNorm();
    } else {
      // The particle's own share of the acoustic signal speed.
      value = max_sound_speed(model, s, s.rho[i]) + s.v[i].norm();
    }
    if (std::isnan(value)) return static_cast<int64_t>(i);
    if (value > best_value) {
      best = static_cast<int64_t>(i);
      best_value = value;
    }
  }
  return best;
}

template <int Dim>
DtReason initial_dt_reason(const Model<Dim>& model) {
  const TimeStepParams& tp = model.time_step;
  if (tp.mode == TimeStepMode::kFixed) return DtReason::kFixed;
  // As compile_scene.cc chooses dt_initial: acoustic at rest, the viscous limit, the cap.
  const Real l = model.smoothing_length;
  Real dt = tp.cfl * l / model.signal_speed;
  DtReason reason = DtReason::kAcoustic;
  if (const auto* lv = std::get_if<LaminarViscosity>(&model.viscosity)) {
    if (const Real dt_v = lv->time_step_limit(tp.viscous_factor, l); dt_v < dt) {
      dt = dt_v;
      reason = DtReason::kViscous;
    }
  }
  if (tp.dt > 0 && tp.dt < dt) reason = DtReason::kCap;
  return reason;
}

template <int Dim>
TimeStepChoice choose_time_step(const Model<Dim>& model, const Parallel& par, const State<Dim>& s,
                                Real limit) {
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  Real v2max = 0, a2max = 0, rho_max = 0;
#pragma omp parallel for num_threads(par.threads) schedule(static) \
    reduction(max                                                  \
              : v2max, a2max, rho_max)
  for (int64_t i = 0; i < n; ++i) {
    v2max = std::max(v2max, s.v[i].squaredNorm());
    a2max = std::max(a2max, s.a[i].squaredNorm());
    rho_max = std::max(rho_max, s.rho[i]);
  }
  TimeStepChoice c;
  c.max_speed = std::sqrt(v2max);
  c.max_accel = std::sqrt(a2max);
  c.max_sound_speed = max_sound_speed(model, s, rho_max);
  const TimeStepParams& tp = model.time_step;
  if (tp.mode == TimeStepMode::kFixed) {
    c.dt = tp.dt;
    c.reason = DtReason::kFixed;
  } else {
    const Real l = model.smoothing_length;
    // Acoustic: l / (c + |v|max + 0.6 (alpha c0 + beta max mu)), with the compressed sound speed.
    Real signal = c.max_sound_speed + c.max_speed;
    if (const auto* av = std::get_if<ArtificialViscosity>(&model.viscosity)) {
      signal += 0.6 * av->alpha * av->c0;
      if (av->beta > 0) signal += 0.6 * av->beta * max_mu(model, par, s, *av);
    }
    c.dt = tp.cfl * l / signal;
    c.dt_acoustic = c.dt;
    c.reason = DtReason::kAcoustic;
    if (c.max_accel > 0) {
      const Real dt_f = tp.force_factor * std::sqrt(l / c.max_accel);
      c.dt_force = dt_f;
      if (dt_f < c.dt) {
        c.dt = dt_f;
        c.reason = DtReason::kForce;
      }
    }
    if (const auto* lv = std::get_if<LaminarViscosity>(&model.viscosity)) {
      const Real dt_v = lv->time_step_limit(tp.viscous_factor, l);
      if (dt_v < c.dt) {
        c.dt = dt_v;
        c.reason = DtReason::kViscous;
      }
    }
    if (tp.dt > 0 && tp.dt < c.dt) {
      c.dt = tp.dt;
      c.reason = DtReason::kCap;
    }
  }
  if (limit < c.dt) {
    c.dt = limit;
    c.reason = DtReason::kLimit;
  }
  // The particle behind the criterion: one more pass over one array, for the criterion that won.
  if (c.reason == DtReason::kForce) {
    c.particle = first_at_max(n, par, a2max, [&](int64_t i) { return s.a[i].squaredNorm(); });
  } else if (c.reason == DtReason::kAcoustic) {
    if (c.max_sound_speed - model.c0 > c.max_speed) {
      c.particle = first_at_max(n, par, rho_max, [&](int64_t i) { return s.rho[i]; });
    } else {
      c.particle = first_at_max(n, par, v2max, [&](int64_t i) { return s.v[i].squaredNorm(); });
    }
  }
  if (c.particle >= 0) {
    for (int d = 0; d < Dim; ++d) c.particle_x[d] = s.x[c.particle][d];
  }
  return c;
}

#define SPH_INSTANTIATE(D)                                                                       \
  template TimeStepChoice choose_time_step<D>(const Model<D>&, const Parallel&, const State<D>&, \
                                              Real);                                             \
  template int64_t limiting_particle<D>(const Model<D>&, const State<D>&, DtReason);             \
  template DtReason initial_dt_reason<D>(const Model<D>&);
SPH_INSTANTIATE(2)
SPH_INSTANTIATE(3)
#undef SPH_INSTANTIATE

}  // namespace sph
