#include "server/engine/state.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "server/engine/bodies.h"
#include "server/engine/pressure.h"
#include "server/engine/time_step.h"

namespace sph {

template <int Dim>
State<Dim> make_initial_state(const Model<Dim>& model) {
  State<Dim> s;
  s.x = model.x0;
  s.v = model.v0;
  s.m = model.m0;
  s.rho = model.rho_init;
  s.id.resize(model.num_fluid());
  for (size_t i = 0; i < s.id.size(); ++i) s.id[i] = static_cast<uint32_t>(i);
  s.bodies = initial_body_states(model);
  s.last.num_fluid = static_cast<int64_t>(model.num_fluid());
  s.last.num_solid = static_cast<int64_t>(model.num_solid());
  s.last.dt = model.dt_initial;
  s.last.dt_reason = initial_dt_reason(model);
  // Step 0 already has a speed and an energy when blocks start moving.
  for (size_t i = 0; i < s.x.size(); ++i) {
    const Real v2 = s.v[i].squaredNorm();
    s.last.kinetic_energy += 0.5 * s.m[i] * v2;
    s.last.max_speed = std::max(s.last.max_speed, std::sqrt(v2));
  }
  return s;
}

template <int Dim>
State<Dim> copy_state_proper(const State<Dim>& s) {
  State<Dim> c;
  c.step = s.step;
  c.time = s.time;
  c.x = s.x;
  c.v = s.v;
  c.m = s.m;
  c.id = s.id;
  c.rho = s.rho;
  c.pending_rho_dt = s.pending_rho_dt;
  c.num_removed = s.num_removed;
  c.wall_contacts = s.wall_contacts;
  c.bodies = s.bodies;
  c.body_wall_contacts = s.body_wall_contacts;
  c.status = s.status;
  c.diagnosis = s.diagnosis;
  c.last = s.last;
  c.p = s.p;
  return c;
}

template <int Dim>
absl::Status complete_restored_state(const Model<Dim>& model, bool has_pressure, State<Dim>* s) {
  const size_t n_model = model.num_fluid();
  const auto bad = [](const char* what, const std::string& why) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s", what, why));
  };
  // With open faces the state may hold fewer particles than the model: the rest were removed.
  const size_t n = s->x.size();
  if (model.terms.open_faces ? n > n_model : n != n_model) {
    return bad("position",
               absl::StrFormat("%d particles, the model has %d%s", n, n_model,
                               model.terms.open_faces ? " (at most, with open faces)" : ""));
  }
  if (s->v.size() != n) {
    return bad("velocity", absl::StrFormat("%d particles, the positions have %d", s->v.size(), n));
  }
  if (s->id.size() != n) {
    return bad("id", absl::StrFormat("%d particles, the positions have %d", s->id.size(), n));
  }
  const bool has_rho = !s->rho.empty();
  if (has_rho && s->rho.size() != n) {
    return bad("density", absl::StrFormat("%d particles, the positions have %d", s->rho.size(), n));
  }
  if (!has_rho && (model.terms.continuity || has_pressure)) {
    return bad("density", model.terms.continuity ? "missing (continuity density integrates it)"
                                                 : "missing (the pressures need it)");
  }
  if (s->step < 0) return bad("step", absl::StrFormat("must be >= 0, got %d", s->step));
  if (!std::isfinite(s->time) || s->time < 0) {
    return bad("time", absl::StrFormat("must be finite and >= 0, got %g", s->time));
  }
  // Named as the checkpoint names it.
  if (!std::isfinite(s->pending_rho_dt) || s->pending_rho_dt < 0) {
    return bad("rho_dt", absl::StrFormat("must be finite and >= 0, got %g", s->pending_rho_dt));
  }
  std::vector<bool> seen(n_model, false);
  for (size_t k = 0; k < n; ++k) {
    const uint32_t i = s->id[k];
    if (i >= n_model || seen[i]) {
      return bad("id",
                 absl::StrFormat("%s 0..%d: entry %d is %d%s",
                                 n == n_model ? "not a permutation of" : "not distinct ids among",
                                 n_model - 1, k, i, i < n_model ? " again" : ""));
    }
    seen[i] = true;
  }
  s->num_removed = static_cast<int64_t>(n_model - n);
  for (size_t k = 0; k < n; ++k) {
    if (!s->x[k].allFinite()) return bad("position", absl::StrFormat("entry %d is not finite", k));
    // Where the stability monitor lets a committed particle be.
    if (const int d = model.axis_outside_domain(s->x[k]); d >= 0) {
      return bad("position", absl::StrFormat("entry %d is outside the domain along %c: %g", k,
                                             "xyz"[d], s->x[k][d]));
    }
    if (model.solid_at(s->x[k]).any()) {
      return bad("position", absl::StrFormat("entry %d is inside a solid (a wall or an obstacle)",
                                             k));
    }
    if (!s->v[k].allFinite()) return bad("velocity", absl::StrFormat("entry %d is not finite", k));
    if (has_rho && !(s->rho[k] > 0 && std::isfinite(s->rho[k]))) {
      return bad("density", absl::StrFormat("entry %d is %g, not finite and > 0", k, s->rho[k]));
    }
  }
  s->m.resize(n);
  for (size_t k = 0; k < n; ++k) s->m[k] = model.m0[s->id[k]];
  // The densities must give finite pressures (the next step, or a failed one that puts them
  // back, computes them), whether or not the checkpoint had pressures yet.
  if (has_rho) {
    compute_pressure(model, Parallel{}, s);
    for (size_t k = 0; k < n; ++k) {
      if (!std::isfinite(s->p[k])) {
        return bad("density", absl::StrFormat("entry %d, %g, gives the pressure %g", k, s->rho[k],
                                              s->p[k]));
      }
    }
  }
  if (!has_pressure) {
    s->p.clear();
    s->p_over_rho2.clear();
  }
  return absl::OkStatus();
}

template State<2> make_initial_state<2>(const Model<2>&);
template State<3> make_initial_state<3>(const Model<3>&);
template State<2> copy_state_proper<2>(const State<2>&);
template State<3> copy_state_proper<3>(const State<3>&);
template absl::Status complete_restored_state<2>(const Model<2>&, bool, State<2>*);
template absl::Status complete_restored_state<3>(const Model<3>&, bool, State<3>*);

}  // namespace sph
