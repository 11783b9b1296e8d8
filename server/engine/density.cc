#include "server/engine/density.h"

#include <cmath>
#include <span>
#include <utility>

#include "server/engine/check.h"

namespace sph {
namespace {

// sum_k w[idx_k] W(|x_i - x_idx_k|) over a neighbour list (w: masses or solid weights), in a
// loop the compiler vectorises.
template <int Dim, class K, bool kPeriodic>
inline Real weighted_kernel_sum(const K& kernel, const PeriodicShift& ps, const uint32_t* idx,
                                uint32_t count, const Real* x, const Real* w, const Real* xi) {
  Real sum = 0;
#pragma omp simd if(simd : kVectorPairs<Dim>) reduction(+ : sum)
  for (uint32_t k = 0; k < count; ++k) {
    const int64_t j = idx[k];
    Real r2 = 0;
    for (int d = 0; d < Dim; ++d) {
      Real r = xi[d] - x[Dim * j + d];
      if constexpr (kPeriodic) r -= ps.per[d] * std::nearbyint(r * ps.inv_per[d]);
      r2 += r * r;
    }
    sum += w[j] * kernel.W_simd(std::sqrt(r2));
  }
  return sum;
}

// The continuity sums of particle i over its fluid neighbours: sum_j m_j F (v_i - v_j) . r and,
// for the diffusion, -sum_j V_j F (rho_j - rho_i - ghyd . r), with coincident pairs left out.
template <int Dim, class K, bool kPeriodic, bool kDiffusion>
inline void continuity_fluid_sums(const K& kernel, const PeriodicShift& ps, const uint32_t* idx,
                                  uint32_t count, const Real* x, const Real* v, const Real* mass,
                                  const Real* rho, const Real* xi, const Real* vi, Real rhoi,
                                  const Real* ghyd, Real* div_out, Real* diff_out) {
  Real div = 0, diff = 0;
#pragma omp simd if(simd : kVectorPairs<Dim>) reduction(+ : div, diff)
  for (uint32_t k = 0; k < count; ++k) {
    const int64_t j = idx[k];
    Real r2 = 0, vr = 0, gr = 0;
    for (int d = 0; d < Dim; ++d) {
      Real r = xi[d] - x[Dim * j + d];
      if constexpr (kPeriodic) r -= ps.per[d] * std::nearbyint(r * ps.inv_per[d]);
      r2 += r * r;
      vr += (vi[d] - v[Dim * j + d]) * r;
      gr += ghyd[d] * r;
    }
    const Real F = r2 > 0 ? kernel.grad_factor_simd(std::sqrt(r2)) : Real{0};
    div += mass[j] * F * vr;
    if constexpr (kDiffusion) diff -= mass[j] / rho[j] * F * (rho[j] - rhoi - gr);
  }
  *div_out += div;
  *diff_out += diff;
}

// sum_b psi_b F v_i . r over the solid neighbours.
template <int Dim, class K, bool kPeriodic>
inline Real continuity_solid_sum(const K& kernel, const PeriodicShift& ps, const uint32_t* idx,
                                 uint32_t count, const Real* x, const Real* psi, const Real* xi,
                                 const Real* vi) {
  Real div = 0;
#pragma omp simd if(simd : kVectorPairs<Dim>) reduction(+ : div)
  for (uint32_t k = 0; k < count; ++k) {
    const int64_t b = idx[k];
    Real r2 = 0, vr = 0;
    for (int d = 0; d < Dim; ++d) {
      Real r = xi[d] - x[Dim * b + d];
      if constexpr (kPeriodic) r -= ps.per[d] * std::nearbyint(r * ps.inv_per[d]);
      r2 += r * r;
      vr += vi[d] * r;
    }
    const Real F = r2 > 0 ? kernel.grad_factor_simd(std::sqrt(r2)) : Real{0};
    div += psi[b] * F * vr;
  }
  return div;
}

// rho_i over particle i's neighbour lists, fluid then solid.
template <int Dim, class K, bool kSolids, bool kPeriodic>
void density_loop(const Model<Dim>& model, const K& kernel, const Parallel& par, State<Dim>* s) {
  const SolidParticles<Dim>& solids = model.solids;
  const NeighborLists& lists = s->neighbors;
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  SPH_CHECK(lists.size() == n, "compute_density: neighbour lists for ", lists.size(),
            " particles, the state has ", n, " (build_neighbor_lists() did not run)");
  s->rho.resize(n);
  const PeriodicShift ps(model.grid);
  const Real* xall = n > 0 ? s->x[0].data() : nullptr;
  const Real* xsol = solids.size() > 0 ? solids.x[0].data() : nullptr;
  const Real* mass = s->m.data();
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    const Real* xp = xall + Dim * i;
    const std::span<const uint32_t> fluid = lists.fluid(i);
    Real rho = weighted_kernel_sum<Dim, K, kPeriodic>(
        kernel, ps, fluid.data(), static_cast<uint32_t>(fluid.size()), xall, mass, xp);
    if constexpr (kSolids) {
      const std::span<const uint32_t> solid = lists.solid(i);
      rho += weighted_kernel_sum<Dim, K, kPeriodic>(kernel, ps, solid.data(),
                                                    static_cast<uint32_t>(solid.size()), xsol,
                                                    solids.psi.data(), xp);
    }
    s->rho[i] = rho;
  }
}

// The continuity equation (Monaghan 1992) with, when kDiffusion, the delta-SPH term (Molteni &
// Colagrossi 2009) less its hydrostatic part (Fourtakas et al. 2019):
//   d rho_i/dt = sum_j m_j v_ij . grad W_ij + sum_b psi_b v_i . grad W_ib
//              + 2 delta l c0 sum_j V_j (rho_j - rho_i - rho0 g . x_ij / c0^2) x_ji . grad W_ij
//                / |x_ij|^2
// With grad W_ij = F x_ij the last factor is -F.
template <int Dim, class K, bool kSolids, bool kDiffusion, bool kPeriodic>
void continuity_loop(const Model<Dim>& model, const K& kernel, const Parallel& par, State<Dim>* s) {
  const SolidParticles<Dim>& solids = model.solids;
  const NeighborLists& lists = s->neighbors;
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  SPH_CHECK(lists.size() == n, "compute_density: neighbour lists for ", lists.size(),
            " particles, the state has ", n, " (build_neighbor_lists() did not run)");
  const PeriodicShift ps(model.grid);
  const Real* xall = n > 0 ? s->x[0].data() : nullptr;
  const Real* vall = n > 0 ? s->v[0].data() : nullptr;
  const Real* xsol = solids.size() > 0 ? solids.x[0].data() : nullptr;
  const Real* mass = s->m.data();
  const Real* rho = s->rho.data();
  [[maybe_unused]] const Real dcoef = model.diffusion_coef;
  [[maybe_unused]] const Vec<Dim> ghyd = model.hydrostatic_density_gradient;
  // d rho/dt first (see State::rho_before_update).
  RealArray& rate = s->rho_before_update;
  rate.resize(n);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    const Real* xp = xall + Dim * i;
    const Real* vp = vall + Dim * i;
    Real div = 0;
    Real diff = 0;
    const std::span<const uint32_t> fluid = lists.fluid(i);
    continuity_fluid_sums<Dim, K, kPeriodic, kDiffusion>(
        kernel, ps, fluid.data(), static_cast<uint32_t>(fluid.size()), xall, vall, mass, rho, xp,
        vp, rho[i], ghyd.data(), &div, &diff);
    if constexpr (kSolids) {
      const std::span<const uint32_t> solid = lists.solid(i);
      div += continuity_solid_sum<Dim, K, kPeriodic>(kernel, ps, solid.data(),
                                                     static_cast<uint32_t>(solid.size()), xsol,
                                                     solids.psi.data(), xp, vp);
    }
    if constexpr (kDiffusion) {
      rate[i] = div + dcoef * diff;
    } else {
      rate[i] = div;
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

// Turns the runtime terms into template arguments: a term the scene does not have is not in the
// loop that runs.
template <int Dim, class K, bool kSolids, bool kPeriodic>
void dispatch_method(const Model<Dim>& model, const K& kernel, const Parallel& par, State<Dim>* s) {
  if (!model.terms.continuity) {
    density_loop<Dim, K, kSolids, kPeriodic>(model, kernel, par, s);
  } else if (model.terms.density_diffusion) {
    continuity_loop<Dim, K, kSolids, true, kPeriodic>(model, kernel, par, s);
  } else {
    continuity_loop<Dim, K, kSolids, false, kPeriodic>(model, kernel, par, s);
  }
}

template <int Dim, class K, bool kSolids>
void dispatch_periodic(const Model<Dim>& model, const K& kernel, const Parallel& par,
                       State<Dim>* s) {
  if (model.grid.any_periodic()) {
    dispatch_method<Dim, K, kSolids, true>(model, kernel, par, s);
  } else {
    dispatch_method<Dim, K, kSolids, false>(model, kernel, par, s);
  }
}

}  // namespace

template <int Dim>
void compute_density(const Model<Dim>& model, const Parallel& par, State<Dim>* state) {
  std::visit(
      [&](const auto& kernel) {
        using K = std::decay_t<decltype(kernel)>;
        if (model.terms.solids) {
          dispatch_periodic<Dim, K, true>(model, kernel, par, state);
        } else {
          dispatch_periodic<Dim, K, false>(model, kernel, par, state);
        }
      },
      model.kernel);
}

template void compute_density<2>(const Model<2>&, const Parallel&, State<2>*);
template void compute_density<3>(const Model<3>&, const Parallel&, State<3>*);

}  // namespace sph
