#include "server/engine/density.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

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

// Both density loops build the step's neighbour lists (neighbor_list.h) as they go: for each
// particle, the cell walk appends its neighbours, and the density sum then runs over them.
template <int Dim, class K, bool kSolids>
void density_loop(const Model<Dim>& model, const K& kernel, const Parallel& par, State<Dim>* s) {
  const VecArray<Dim>& x = s->x;
  const RealArray& mass = s->m;
  const SolidParticles<Dim>& solids = model.solids;
  const int64_t n = static_cast<int64_t>(x.size());
  NeighborLists& lists = s->neighbors;
  lists.resize(n);
  s->rho.resize(n);
  const GridGeometry<Dim>& grid = model.grid;
  const bool periodic = grid.any_periodic();
  const PeriodicShift ps(grid);
  const float h2f = candidate_radius2(grid, model.h);
  const Real* xall = n > 0 ? x[0].data() : nullptr;
  const Real* xsol = solids.size() > 0 ? solids.x[0].data() : nullptr;
  const int64_t blocks = lists.num_blocks();
#pragma omp parallel num_threads(par.threads)
  {
#pragma omp for schedule(static)
    for (int64_t blk = 0; blk < blocks; ++blk) {
      NeighborLists::BlockWriter<Dim> w(&lists, blk);
      const int64_t end = std::min(n, (blk + 1) * NeighborLists::kBlock);
      for (int64_t i = blk * NeighborLists::kBlock; i < end; ++i) {
        const Vec<Dim> xi = x[i];
        Real rho = 0;
        const uint32_t nf = w.add_fluid(grid, s->cells, s->x_axes, xi, h2f);
        const Real* xp = x[i].data();
        rho += periodic ? weighted_kernel_sum<Dim, K, true>(kernel, ps, w.fluid_tail(nf), nf,
                                                            xall, mass.data(), xp)
                        : weighted_kernel_sum<Dim, K, false>(kernel, ps, w.fluid_tail(nf), nf,
                                                             xall, mass.data(), xp);
        if constexpr (kSolids) {
          const uint32_t nb = w.add_solid(grid, solids.cells, solids.x_axes, xi, h2f);
          rho += periodic ? weighted_kernel_sum<Dim, K, true>(kernel, ps, w.solid_tail(nb), nb,
                                                              xsol, solids.psi.data(), xp)
                          : weighted_kernel_sum<Dim, K, false>(kernel, ps, w.solid_tail(nb), nb,
                                                               xsol, solids.psi.data(), xp);
        }
        s->rho[i] = rho;
        w.finish();
      }
    }
  }
}

// The continuity equation (Monaghan 1992) with, when kDiffusion, the delta-SPH term (Molteni &
// Colagrossi 2009) less its hydrostatic part (Fourtakas et al. 2019):
//   d rho_i/dt = sum_j m_j v_ij . grad W_ij + sum_b psi_b v_i . grad W_ib
//              + 2 delta l c0 sum_j V_j (rho_j - rho_i - rho0 g . x_ij / c0^2) x_ji . grad W_ij
//                / |x_ij|^2
// With grad W_ij = F x_ij the last factor is -F.
template <int Dim, class K, bool kSolids, bool kDiffusion>
void continuity_loop(const Model<Dim>& model, const K& kernel, const Parallel& par,
                     State<Dim>* s) {
  const VecArray<Dim>& x = s->x;
  const VecArray<Dim>& v = s->v;
  const RealArray& mass = s->m;
  const RealArray& rho = s->rho;
  const SolidParticles<Dim>& solids = model.solids;
  const GridGeometry<Dim>& grid = model.grid;
  const bool periodic = grid.any_periodic();
  const PeriodicShift ps(grid);
  const Real* xall = x.size() > 0 ? x[0].data() : nullptr;
  const Real* vall = v.size() > 0 ? v[0].data() : nullptr;
  const Real* xsol = solids.size() > 0 ? solids.x[0].data() : nullptr;
  [[maybe_unused]] const Real dcoef = model.diffusion_coef;
  [[maybe_unused]] const Vec<Dim> ghyd = model.hydrostatic_density_gradient;
  const int64_t n = static_cast<int64_t>(x.size());
  NeighborLists& lists = s->neighbors;
  lists.resize(n);
  s->drho.resize(n);
  const float h2f = candidate_radius2(grid, model.h);
  const int64_t blocks = lists.num_blocks();
#pragma omp parallel num_threads(par.threads)
  {
#pragma omp for schedule(static)
    for (int64_t blk = 0; blk < blocks; ++blk) {
      NeighborLists::BlockWriter<Dim> w(&lists, blk);
      const int64_t end = std::min(n, (blk + 1) * NeighborLists::kBlock);
      for (int64_t i = blk * NeighborLists::kBlock; i < end; ++i) {
        const Vec<Dim> xi = x[i];
        const Real rhoi = rho[i];
        Real div = 0;
        Real diff = 0;
        const uint32_t nf = w.add_fluid(grid, s->cells, s->x_axes, xi, h2f);
        const Real* xp = x[i].data();
        const Real* vp = v[i].data();
        if (periodic) {
          continuity_fluid_sums<Dim, K, true, kDiffusion>(kernel, ps, w.fluid_tail(nf), nf, xall,
                                                          vall, mass.data(), rho.data(), xp, vp,
                                                          rhoi, ghyd.data(), &div, &diff);
        } else {
          continuity_fluid_sums<Dim, K, false, kDiffusion>(kernel, ps, w.fluid_tail(nf), nf, xall,
                                                           vall, mass.data(), rho.data(), xp, vp,
                                                           rhoi, ghyd.data(), &div, &diff);
        }
        if constexpr (kSolids) {
          const uint32_t nb = w.add_solid(grid, solids.cells, solids.x_axes, xi, h2f);
          div += periodic ? continuity_solid_sum<Dim, K, true>(kernel, ps, w.solid_tail(nb), nb,
                                                               xsol, solids.psi.data(), xp, vp)
                          : continuity_solid_sum<Dim, K, false>(kernel, ps, w.solid_tail(nb), nb,
                                                                xsol, solids.psi.data(), xp, vp);
        }
        if constexpr (kDiffusion) {
          s->drho[i] = div + dcoef * diff;
        } else {
          s->drho[i] = div;
        }
        w.finish();
      }
    }
  }
  // The pending update, applied only now so every pair above saw the same densities. It is
  // written over drho, which then trades places with rho: drho keeps the densities from before
  // the update, for a step that fails to put back (undo_density_update).
  const Real dt = s->rho_dt;
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) s->drho[i] = s->rho[i] + dt * s->drho[i];
  std::swap(s->rho, s->drho);
}

template <int Dim, class K, bool kSolids>
void continuity_dispatch(const Model<Dim>& model, const K& kernel, const Parallel& par,
                         State<Dim>* s) {
  if (model.terms.density_diffusion) {
    continuity_loop<Dim, K, kSolids, true>(model, kernel, par, s);
  } else {
    continuity_loop<Dim, K, kSolids, false>(model, kernel, par, s);
  }
}

}  // namespace

template <int Dim>
void compute_density(const Model<Dim>& model, const Parallel& par, State<Dim>* state) {
  split_axes_f(state->x, model.grid.origin, kAxisPadding, &state->x_axes);
  std::visit(
      [&](const auto& kernel) {
        using K = std::decay_t<decltype(kernel)>;
        if (model.terms.continuity) {
          if (model.terms.solids) {
            continuity_dispatch<Dim, K, true>(model, kernel, par, state);
          } else {
            continuity_dispatch<Dim, K, false>(model, kernel, par, state);
          }
          return;
        }
        if (model.terms.solids) {
          density_loop<Dim, std::decay_t<decltype(kernel)>, true>(model, kernel, par, state);
        } else {
          density_loop<Dim, std::decay_t<decltype(kernel)>, false>(model, kernel, par, state);
        }
      },
      model.kernel);
}

template void compute_density<2>(const Model<2>&, const Parallel&, State<2>*);
template void compute_density<3>(const Model<3>&, const Parallel&, State<3>*);

}  // namespace sph
