#include "server/engine/forces.h"

#include <cmath>
#include <numbers>
#include <span>
#include <type_traits>

#include "server/engine/check.h"
#include "server/engine/pair_neighbors.h"

namespace sph {
namespace {

// T, or a reference to it.
template <bool kCopy, class T>
using Held = std::conditional_t<kCopy, T, const T&>;

struct PairSums {
  Real a[3] = {0, 0, 0};     // acceleration
  Real grad[3] = {0, 0, 0};  // shifting: the weighted concentration gradient
  Real fraction = 0;         // shifting: sum V_j W_ij
};

// One particle's force sums over one neighbour list, for either kind of neighbour (Nb,
// pair_neighbors.h), in a loop the compiler vectorises (AVX2: four pairs per instruction, the
// neighbours' fields gathered): the kernel in its branch-free form, the viscosity term's pair
// contribution (terms/*_viscosity.h) where the pair has one, and the shifting sum (terms/
// particle_shifting.h) when kShift. Pressure, the symmetric form (Monaghan 1992):
//   coef = -m_j (p_i / rho_i^2 + p_j / rho_j^2),  a_i += coef grad_factor r_ij
template <int Dim, class K, class Visc, class Nb, bool kShift, bool kPeriodic>
inline void force_pairs(const K& kernel_in, const Visc& visc_in,
                        const ParticleShifting& shifting_in, const PeriodicShift& ps_in,
                        const Nb& nb_in, std::span<const uint32_t> list, const Real* xi,
                        const Real* vi, Real pri, Real rhoi, PairSums* out) {
  constexpr bool kViscous = Visc::kPairTerm && Nb::kViscous;
  // The vectorised loop reads its constants from local copies (through the references GCC
  // reloads them: 30 % more instructions in 3D); the scalar one keeps the references (copying
  // per particle costs more than it saves there).
  constexpr bool kCopy = kVectorPairs<Dim>;
  const Held<kCopy, K> kernel = kernel_in;
  const Held<kCopy, Visc> visc = visc_in;
  const Held<kCopy, Nb> nb = nb_in;
  const Held<kCopy, PeriodicShift> ps = ps_in;
  const Held<kCopy && kShift, ParticleShifting> shifting = shifting_in;
  const uint32_t* js = list.data();
  const int64_t nn = static_cast<int64_t>(list.size());
  Real a0 = 0, a1 = 0, a2 = 0, g0 = 0, g1 = 0, g2 = 0, fr = 0;
#pragma omp simd if(simd : kVectorPairs<Dim>) reduction(+ : a0, a1, a2, g0, g1, g2, fr)
  for (int64_t k = 0; k < nn; ++k) {
    const int64_t j = js[k];
    Real r[3] = {0, 0, 0}, vr_ij[3] = {0, 0, 0};
    for (int d = 0; d < Dim; ++d) {
      r[d] = xi[d] - nb.position(j, d);
      if constexpr (kPeriodic) r[d] -= ps.per[d] * std::nearbyint(r[d] * ps.inv_per[d]);
      if constexpr (Nb::kMoving) {
        vr_ij[d] = vi[d] - nb.velocity(j, d);
      } else {
        vr_ij[d] = vi[d];
      }
    }
    Real r2 = 0, vr = 0;
    for (int d = 0; d < Dim; ++d) {
      r2 += r[d] * r[d];
      vr += vr_ij[d] * r[d];
    }
    const Real dist = std::sqrt(r2);
    const Real F = kernel.grad_factor_simd(dist);  // grad W_ij = F r
    const Real wj = nb.weight(j);
    Real coef = -wj * nb.pair_pressure(j, pri);
    if constexpr (kViscous) visc.add_pair(wj, vr, r2, rhoi + nb.density(j), &coef);
    const Real cf = coef * F;
    a0 += cf * r[0];
    if constexpr (Dim > 1) a1 += cf * r[1];
    if constexpr (Dim > 2) a2 += cf * r[2];
    if constexpr (kShift) {
      const Real w = kernel.W_simd(dist);
      const Real vj = nb.volume(j);
      const Real gf = shifting.gradient_weight(w, F, vj);
      g0 += gf * r[0];
      if constexpr (Dim > 1) g1 += gf * r[1];
      if constexpr (Dim > 2) g2 += gf * r[2];
      fr += vj * w;
    }
  }
  out->a[0] += a0;
  out->a[1] += a1;
  out->a[2] += a2;
  out->grad[0] += g0;
  out->grad[1] += g1;
  out->grad[2] += g2;
  out->fraction += fr;
}

// The stage's loop for one combination of terms: every fluid particle's sums over its fluid
// neighbours, then its solid ones (kSolids; viscous with no-slip walls, kNoSlip; with their own
// extrapolated pressure, kOwnPressure), then g.
template <int Dim, class K, class Visc, bool kSolids, bool kNoSlip, bool kOwnPressure, bool kShift,
          bool kPeriodic>
void force_loop(const Model<Dim>& model, const K& kernel, const Visc& visc, const Vec<Dim>& g,
                const Parallel& par, State<Dim>* s) {
  const NeighborLists& lists = s->neighbors;
  const int64_t n = static_cast<int64_t>(s->x.size());
  SPH_CHECK(lists.size() == n, "compute_forces: neighbour lists for ", lists.size(),
            " particles, the state has ", n, " (build_neighbor_lists() did not run)");
  const FluidNeighbors<Dim> fluid{.x = n > 0 ? s->x[0].data() : nullptr,
                                  .v = n > 0 ? s->v[0].data() : nullptr,
                                  .mass = s->m.data(),
                                  .rho = s->rho.data(),
                                  .p_over_rho2 = s->p_over_rho2.data()};
  using Solid = SolidNeighbors<Dim, kNoSlip, kOwnPressure>;
  const Solid solid{
      .x = model.num_solid() > 0 ? model.solids.x[0].data() : nullptr,
      .psi = model.solids.psi.data(),
      .p_over_rho2 = kOwnPressure ? s->solid_p_over_rho2.data() : nullptr,
      .rho0 = model.rho0,
      .inv_rho0 = 1 / model.rho0};
  const ParticleShifting shifting = model.shifting.value_or(ParticleShifting{});
  const PeriodicShift ps(model.grid);
  s->a.resize(n);
  if constexpr (kShift) s->shift.resize(n);
  // Each thread works on its own copies of the constants: the pair loops then keep them in
  // registers instead of reloading them through references for every particle.
#pragma omp parallel num_threads(par.threads)
  {
    const K kern = kernel;
    const Visc vis = visc;
    const FluidNeighbors<Dim> fl = fluid;
    const Solid so = solid;
    const ParticleShifting sh = shifting;
    const PeriodicShift pshift = ps;
    const Vec<Dim> gravity = g;
#pragma omp for schedule(static)
    for (int64_t i = 0; i < n; ++i) {
      const Real* xi = fl.x + Dim * i;
      const Real* vi = fl.v + Dim * i;
      const Real pri = fl.p_over_rho2[i], rhoi = fl.rho[i];
      PairSums sum;
      force_pairs<Dim, K, Visc, FluidNeighbors<Dim>, kShift, kPeriodic>(
          kern, vis, sh, pshift, fl, lists.fluid(i), xi, vi, pri, rhoi, &sum);
      if constexpr (kSolids) {
        force_pairs<Dim, K, Visc, Solid, kShift, kPeriodic>(
            kern, vis, sh, pshift, so, lists.solid(i), xi, vi, pri, rhoi, &sum);
      }
      Vec<Dim> acc;
      for (int d = 0; d < Dim; ++d) acc[d] = sum.a[d] + gravity[d];
      s->a[i] = acc;
      if constexpr (kShift) {
        Vec<Dim> grad;
        for (int d = 0; d < Dim; ++d) grad[d] = sum.grad[d];
        s->shift[i] = sum.fraction < ParticleShifting::kSurfaceFraction ? Vec<Dim>::Zero() : grad;
      }
    }
  }
}

}  // namespace

template <int Dim>
Vec<Dim> body_force_at(const Model<Dim>& model, Real t) {
  const Real T = model.gravity_ramp_time;
  if (T <= 0 || t >= T) return model.gravity;
  return model.gravity * (0.5 * (std::sin(std::numbers::pi * (t / T - 0.5)) + 1));
}

template <int Dim>
void compute_forces(const Model<Dim>& model, const Parallel& par, State<Dim>* state) {
  const Vec<Dim> g = body_force_at(model, state->time);
  const ActiveTerms& t = model.terms;
  const bool viscous = !std::holds_alternative<NoViscosity>(model.viscosity);
  dispatch(
      [&](const auto& kernel, const auto& visc, auto solids, auto no_slip, auto own_pressure,
          auto shift, auto periodic) {
        using K = std::decay_t<decltype(kernel)>;
        using V = std::decay_t<decltype(visc)>;
        constexpr bool kSolids = decltype(solids)::value, kNoSlip = decltype(no_slip)::value;
        constexpr bool kOwnPressure = decltype(own_pressure)::value;
        // No-slip coupling is a viscosity's, against solids, and solid pressures are solids':
        // a scene cannot name them otherwise.
        if constexpr ((!kNoSlip || (kSolids && V::kPairTerm)) && (!kOwnPressure || kSolids)) {
          force_loop<Dim, K, V, kSolids, kNoSlip, kOwnPressure, decltype(shift)::value,
                     decltype(periodic)::value>(model, kernel, visc, g, par, state);
        }
      },
      model.kernel, model.viscosity, t.solids, t.solids && t.solid_no_slip && viscous,
      t.solid_pressure, t.shifting, model.grid.any_periodic());
}

template Vec<2> body_force_at<2>(const Model<2>&, Real);
template Vec<3> body_force_at<3>(const Model<3>&, Real);
template void compute_forces<2>(const Model<2>&, const Parallel&, State<2>*);
template void compute_forces<3>(const Model<3>&, const Parallel&, State<3>*);

}  // namespace sph
