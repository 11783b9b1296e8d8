#include "server/engine/density.h"

#include <cmath>
#include <span>
#include <utility>

#include "server/engine/check.h"
#include "server/engine/pair_neighbors.h"

namespace sph {
namespace {

// T, or a reference to it.
template <bool kCopy, class T>
using Held = std::conditional_t<kCopy, T, const T&>;

// sum_j w_j W(|x_i - x_j|) over one neighbour list (w: masses, or the solids' psi), in a loop the
// compiler vectorises. The summation density's pair sum (terms/summation_density.h).
template <int Dim, class K, class Nb, bool kPeriodic>
inline Real weighted_kernel_sum(const K& kernel_in, const PeriodicShift& ps_in, const Nb& nb_in,
                                std::span<const uint32_t> list, const Real* xi) {
  // The vectorised loop reads its constants from local copies (forces.cc says why).
  constexpr bool kCopy = kVectorPairs<Dim>;
  const Held<kCopy, K> kernel = kernel_in;
  const Held<kCopy, PeriodicShift> ps = ps_in;
  const Held<kCopy, Nb> nb = nb_in;
  const uint32_t* idx = list.data();
  const uint32_t count = static_cast<uint32_t>(list.size());
  Real sum = 0;
#pragma omp simd if(simd : kVectorPairs<Dim>) reduction(+ : sum)
  for (uint32_t k = 0; k < count; ++k) {
    const int64_t j = idx[k];
    Real r2 = 0;
    for (int d = 0; d < Dim; ++d) {
      Real r = xi[d] - nb.position(j, d);
      if constexpr (kPeriodic) r -= ps.per[d] * std::nearbyint(r * ps.inv_per[d]);
      r2 += r * r;
    }
    sum += nb.weight(j) * kernel.W_simd(std::sqrt(r2));
  }
  return sum;
}

// The continuity sums of particle i over one neighbour list (terms/continuity_density.h):
// sum_j w_j F (v_i - v_j) . r into *div and, for fluid neighbours with kDiffusion, the
// diffusion's -sum_j V_j F (rho_j - rho_i - ghyd . r) into *diff; coincident pairs left out.
template <int Dim, class K, class Nb, bool kPeriodic, bool kDiffusion>
inline void continuity_sums(const K& kernel_in, const PeriodicShift& ps_in, const Nb& nb_in,
                            std::span<const uint32_t> list, const Real* xi, const Real* vi,
                            Real rhoi, const Real* ghyd, Real* div_out, Real* diff_out) {
  // Copies would change how GCC vectorises this loop, and so the order of its sums (bit for
  // bit against the build before the terms refactor); the references cost nothing here.
  constexpr bool kCopy = false;
  const Held<kCopy, K> kernel = kernel_in;
  const Held<kCopy, PeriodicShift> ps = ps_in;
  const Held<kCopy, Nb> nb = nb_in;
  constexpr bool kDiffuse = kDiffusion && Nb::kFluid;
  const uint32_t* idx = list.data();
  const uint32_t count = static_cast<uint32_t>(list.size());
  Real div = 0, diff = 0;
#pragma omp simd if(simd : kVectorPairs<Dim>) reduction(+ : div, diff)
  for (uint32_t k = 0; k < count; ++k) {
    const int64_t j = idx[k];
    Real r2 = 0, vr = 0, gr = 0;
    for (int d = 0; d < Dim; ++d) {
      Real r = xi[d] - nb.position(j, d);
      if constexpr (kPeriodic) r -= ps.per[d] * std::nearbyint(r * ps.inv_per[d]);
      r2 += r * r;
      if constexpr (Nb::kMoving) {
        vr += (vi[d] - nb.velocity(j, d)) * r;
      } else {
        vr += vi[d] * r;
      }
      if constexpr (kDiffuse) gr += ghyd[d] * r;
    }
    const Real F = r2 > 0 ? kernel.grad_factor_simd(std::sqrt(r2)) : Real{0};
    div += nb.weight(j) * F * vr;
    if constexpr (kDiffuse) {
      diff -= ContinuityDensity::diffusion_pair(nb.volume(j), F, nb.density(j), rhoi, gr);
    }
  }
  *div_out += div;
  if constexpr (kDiffuse) *diff_out += diff;
}

FluidNeighbors<2> fluid_of(const State<2>& s) {
  const bool any = s.num_fluid() > 0;
  return {.x = any ? s.x[0].data() : nullptr,
          .v = any ? s.v[0].data() : nullptr,
          .mass = s.m.data(),
          .rho = s.rho.data()};
}
FluidNeighbors<3> fluid_of(const State<3>& s) {
  const bool any = s.num_fluid() > 0;
  return {.x = any ? s.x[0].data() : nullptr,
          .v = any ? s.v[0].data() : nullptr,
          .mass = s.m.data(),
          .rho = s.rho.data()};
}

template <int Dim>
SolidNeighbors<Dim, false> solids_of(const Model<Dim>& m) {
  return {.x = m.num_solid() > 0 ? m.solids.x[0].data() : nullptr,
          .psi = m.solids.psi.data(),
          .rho0 = m.rho0,
          .inv_rho0 = 1 / m.rho0};
}

template <int Dim>
void check_lists(const State<Dim>& s) {
  SPH_CHECK(s.neighbors.size() == static_cast<int64_t>(s.num_fluid()),
            "compute_density: neighbour lists for ", s.neighbors.size(),
            " particles, the state has ", s.num_fluid(), " (build_neighbor_lists() did not run)");
}

// rho_i over particle i's neighbour lists, fluid then solid.
template <int Dim, class K, bool kSolids, bool kPeriodic>
void summation_loop(const Model<Dim>& model, const K& kernel, const Parallel& par,
                    State<Dim>* s) {
  check_lists(*s);
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  s->rho.resize(n);
  const FluidNeighbors<Dim> fluid = fluid_of(*s);
  const SolidNeighbors<Dim, false> solid = solids_of(model);
  const PeriodicShift ps(model.grid);
  // Each thread works on its own copies of the constants (forces.cc says why).
#pragma omp parallel num_threads(par.threads)
  {
    const K kern = kernel;
    const FluidNeighbors<Dim> fl = fluid;
    const SolidNeighbors<Dim, false> so = solid;
    const PeriodicShift pshift = ps;
#pragma omp for schedule(static)
    for (int64_t i = 0; i < n; ++i) {
      const Real* xi = fl.x + Dim * i;
      Real rho = weighted_kernel_sum<Dim, K, FluidNeighbors<Dim>, kPeriodic>(
          kern, pshift, fl, s->neighbors.fluid(i), xi);
      if constexpr (kSolids) {
        rho += weighted_kernel_sum<Dim, K, SolidNeighbors<Dim, false>, kPeriodic>(
            kern, pshift, so, s->neighbors.solid(i), xi);
      }
      s->rho[i] = rho;
    }
  }
}

// d rho/dt over particle i's lists (terms/continuity_density.h gives the equation), then the
// pending update of rho by the previous step's dt.
template <int Dim, class K, bool kSolids, bool kDiffusion, bool kPeriodic>
void continuity_loop(const Model<Dim>& model, const ContinuityDensity& term, const K& kernel,
                     const Parallel& par, State<Dim>* s) {
  check_lists(*s);
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  const FluidNeighbors<Dim> fluid = fluid_of(*s);
  const SolidNeighbors<Dim, false> solid = solids_of(model);
  const PeriodicShift ps(model.grid);
  [[maybe_unused]] const Real dcoef = term.diffusion_coef;
  const Real ghyd[3] = {term.hydrostatic_gradient.x, term.hydrostatic_gradient.y,
                        term.hydrostatic_gradient.z};
  // d rho/dt first (see State::rho_before_update).
  RealArray& rate = s->rho_before_update;
  rate.resize(n);
#pragma omp parallel num_threads(par.threads)
  {
    const K& kern = kernel;
    const FluidNeighbors<Dim>& fl = fluid;
    const SolidNeighbors<Dim, false>& so = solid;
    const PeriodicShift& pshift = ps;
    const Real* g = ghyd;
#pragma omp for schedule(static)
    for (int64_t i = 0; i < n; ++i) {
      const Real* xi = fl.x + Dim * i;
      const Real* vi = fl.v + Dim * i;
      Real div = 0;
      Real diff = 0;
      continuity_sums<Dim, K, FluidNeighbors<Dim>, kPeriodic, kDiffusion>(
          kern, pshift, fl, s->neighbors.fluid(i), xi, vi, fl.rho[i], g, &div, &diff);
      if constexpr (kSolids) {
        continuity_sums<Dim, K, SolidNeighbors<Dim, false>, kPeriodic, kDiffusion>(
            kern, pshift, so, s->neighbors.solid(i), xi, vi, fl.rho[i], g, &div, &diff);
      }
      if constexpr (kDiffusion) {
        rate[i] = div + dcoef * diff;
      } else {
        rate[i] = div;
      }
    }
  }
  // The pending update, applied only now so every pair above saw the same densities; each
  // particle's rate, once spent, makes room for its density from before the update.
  const Real dt = s->pending_rho_dt;
  RealArray& before = s->rho_before_update;  // (the same array as rate)
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    const Real old = s->rho[i];
    s->rho[i] = old + dt * rate[i];
    before[i] = old;
  }
}

}  // namespace

template <int Dim>
void compute_density(const Model<Dim>& model, const Parallel& par, State<Dim>* state) {
  const ActiveTerms& t = model.terms;
  dispatch(
      [&](const auto& kernel, const auto& method, auto solids, auto diffusion, auto periodic) {
        using K = std::decay_t<decltype(kernel)>;
        using M = std::decay_t<decltype(method)>;
        constexpr bool kSolids = decltype(solids)::value, kPeriodic = decltype(periodic)::value;
        if constexpr (std::is_same_v<M, SummationDensity>) {
          if constexpr (!decltype(diffusion)::value) {
            summation_loop<Dim, K, kSolids, kPeriodic>(model, kernel, par, state);
          }
        } else {
          continuity_loop<Dim, K, kSolids, decltype(diffusion)::value, kPeriodic>(
              model, method, kernel, par, state);
        }
      },
      model.kernel, model.density, t.solids, t.density_diffusion, model.grid.any_periodic());
}

template void compute_density<2>(const Model<2>&, const Parallel&, State<2>*);
template void compute_density<3>(const Model<3>&, const Parallel&, State<3>*);

}  // namespace sph
