#include "server/engine/monitor.h"

#include <cmath>
#include <cstdint>
#include <limits>

#include "absl/strings/str_format.h"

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
  // Periodic axes wrap in integrate(), so every axis must be inside the box; across a solid
  // wall a particle may sink to its first layer of solid particles, no further.
  const Real tol = model.domain_tolerance;
  for (int d = 0; d < Dim; ++d) {
    const Real t = model.periodic[d] ? 0 : tol;
    if (s.x_next[i][d] < model.domain_lo[d] - t || s.x_next[i][d] > model.domain_hi[d] + t) {
      return DivergenceCheck::kLeftDomain;
    }
  }
  if (s.rho[i] > model.rho0 * (1 + model.max_compression)) return DivergenceCheck::kCompression;
  return DivergenceCheck::kNone;
}

}  // namespace

template <int Dim>
Diagnosis check_state(const Model<Dim>& model, const Parallel& par, const State<Dim>& s) {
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
  const auto& x = s.x_next[first];
  const auto& v = s.v_next[first];
  const Real z = Dim > 2 ? x[2 % Dim] : 0;
  switch (d.check) {
    case DivergenceCheck::kNonFinite:
      d.message = absl::StrFormat(
          "non-finite value at particle %d in step %d (t = %g s): rho = %g, |a| = %g, |v| = %g",
          d.particle, d.step, d.time, s.rho[first], s.a[first].norm(), v.norm());
      break;
    case DivergenceCheck::kLeftDomain:
      d.message = absl::StrFormat(
          "particle %d left the domain in step %d (t = %g s): at (%g, %g, %g) with |v| = %g m/s",
          d.particle, d.step, d.time, x[0], x[1], z, v.norm());
      break;
    case DivergenceCheck::kCompression:
      d.message = absl::StrFormat(
          "particle %d compressed by %.1f%% in step %d (t = %g s), above the bound "
          "monitor.max_compression = %g; the fluid is too soft for this flow (raise the sound "
          "speed or stiffness) or the time step too large",
          d.particle, 100 * (s.rho[first] / model.rho0 - 1), d.step, d.time, model.max_compression);
      break;
    default:
      break;
  }
  return d;
}

template Diagnosis check_state<2>(const Model<2>&, const Parallel&, const State<2>&);
template Diagnosis check_state<3>(const Model<3>&, const Parallel&, const State<3>&);

}  // namespace sph
