#include "server/engine/density.h"

#include <cmath>

namespace sph {
namespace {

template <int Dim, class K, bool kSolids>
void density_loop(const Model<Dim>& model, const K& kernel, const Parallel& par, State<Dim>* s) {
  const Real h2 = model.h * model.h;
  const VecArray<Dim>& x = s->x;
  const RealArray& mass = s->m;
  const SolidParticles<Dim>& solids = model.solids;
  const int64_t n = static_cast<int64_t>(x.size());
  s->rho.resize(n);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    Real rho = 0;
    for_each_neighbor_cell<Dim>(model.grid, s->cells, x[i],
                                [&](uint32_t b, uint32_t e, const Vec<Dim>& xq) {
                                  for (uint32_t j = b; j < e; ++j) {
                                    const Real r2 = (xq - x[j]).squaredNorm();
                                    if (r2 < h2) rho += mass[j] * kernel.W(std::sqrt(r2));
                                  }
                                });
    if constexpr (kSolids) {
      for_each_neighbor_cell<Dim>(model.grid, solids.cells, x[i],
                                  [&](uint32_t b, uint32_t e, const Vec<Dim>& xq) {
                                    for (uint32_t k = b; k < e; ++k) {
                                      const Real r2 = (xq - solids.x[k]).squaredNorm();
                                      if (r2 < h2) rho += solids.psi[k] * kernel.W(std::sqrt(r2));
                                    }
                                  });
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
template <int Dim, class K, bool kSolids, bool kDiffusion>
void continuity_loop(const Model<Dim>& model, const K& kernel, const Parallel& par,
                     State<Dim>* s) {
  const Real h2 = model.h * model.h;
  const VecArray<Dim>& x = s->x;
  const VecArray<Dim>& v = s->v;
  const RealArray& mass = s->m;
  const RealArray& rho = s->rho;
  const SolidParticles<Dim>& solids = model.solids;
  [[maybe_unused]] const Real dcoef = model.diffusion_coef;
  [[maybe_unused]] const Vec<Dim> ghyd = model.hydrostatic_density_gradient;
  const int64_t n = static_cast<int64_t>(x.size());
  s->drho.resize(n);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    const Vec<Dim> vi = v[i];
    [[maybe_unused]] const Real rhoi = rho[i];
    Real div = 0;
    [[maybe_unused]] Real diff = 0;
    for_each_neighbor_cell<Dim>(model.grid, s->cells, x[i],
                                [&](uint32_t b, uint32_t e, const Vec<Dim>& xq) {
                                  for (uint32_t j = b; j < e; ++j) {
                                    const Vec<Dim> r = xq - x[j];
                                    const Real r2 = r.squaredNorm();
                                    if (r2 >= h2 || r2 == 0) continue;
                                    const Real F = kernel.grad_factor(std::sqrt(r2));
                                    div += mass[j] * F * (vi - v[j]).dot(r);
                                    if constexpr (kDiffusion) {
                                      diff -= mass[j] / rho[j] * F *
                                              (rho[j] - rhoi - ghyd.dot(r));
                                    }
                                  }
                                });
    if constexpr (kSolids) {
      for_each_neighbor_cell<Dim>(model.grid, solids.cells, x[i],
                                  [&](uint32_t b, uint32_t e, const Vec<Dim>& xq) {
                                    for (uint32_t k = b; k < e; ++k) {
                                      const Vec<Dim> r = xq - solids.x[k];
                                      const Real r2 = r.squaredNorm();
                                      if (r2 >= h2 || r2 == 0) continue;
                                      div += solids.psi[k] * kernel.grad_factor(std::sqrt(r2)) *
                                             vi.dot(r);
                                    }
                                  });
    }
    if constexpr (kDiffusion) {
      s->drho[i] = div + dcoef * diff;
    } else {
      s->drho[i] = div;
    }
  }
  // The pending update, applied only now so every pair above saw the same densities.
  const Real dt = s->rho_dt;
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) s->rho[i] += dt * s->drho[i];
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
