#include "server/engine/forces.h"

#include <cmath>
#include <numbers>
#include <span>
#include <type_traits>

#include "server/engine/check.h"

namespace sph {
namespace {

enum class SolidCoupling { kNone, kPressure, kPressureAndViscosity };

// Below this fluid fraction sum_j V_j W_ij a particle counts as on a free surface and is not
// shifted (shifting there would push the surface outwards).
constexpr Real kShiftSurfaceFraction = 0.85;

// One particle's sums over its neighbour list, in a loop the compiler vectorises (AVX2: four
// pairs per instruction, the neighbours' fields gathered): the kernel in its branch-free form,
// one division per pair for the viscosity term, and selects instead of branches.
// Artificial viscosity's constants as the pair loops use them (zero for the other terms).
struct ArtificialCoefficients {
  Real l = 0, alpha_c0 = 0, beta = 0;
  template <class Visc>
  explicit ArtificialCoefficients(const Visc& visc) {
    if constexpr (std::is_same_v<Visc, ArtificialViscosity>) {
      l = visc.l;
      alpha_c0 = visc.alpha * visc.c0;
      beta = visc.beta;
    }
  }
};

struct PairSums {
  Real a[3] = {0, 0, 0};     // acceleration
  Real grad[3] = {0, 0, 0};  // shifting: the weighted concentration gradient
  Real fraction = 0;         // shifting: sum V_j W_ij
};

template <int Dim, class K, class Visc, bool kShift, bool kPeriodic>
inline void fluid_pairs(const K& kernel, const Visc& visc, const GridGeometry<Dim>& grid,
                        const std::span<const uint32_t> list, const Real* x, const Real* v,
                        const Real* mass, const Real* rho, const Real* pr, const Real* xi,
                        const Real* vi, Real pri, Real rhoi, Real lap2, Real eps, Real inv_wdx,
                        PairSums* out) {
  constexpr bool kLaminar = std::is_same_v<Visc, LaminarViscosity>;
  constexpr bool kArtificial = std::is_same_v<Visc, ArtificialViscosity>;
  const uint32_t* js = list.data();
  const int64_t nn = static_cast<int64_t>(list.size());
  const PeriodicShift ps(grid);
  const ArtificialCoefficients av(visc);
  Real a0 = 0, a1 = 0, a2 = 0, g0 = 0, g1 = 0, g2 = 0, fr = 0;
#pragma omp simd if(simd : kVectorPairs<Dim>) reduction(+ : a0, a1, a2, g0, g1, g2, fr)
  for (int64_t k = 0; k < nn; ++k) {
    const int64_t j = js[k];
    Real r[3] = {0, 0, 0}, vr_ij[3] = {0, 0, 0};
    for (int d = 0; d < Dim; ++d) {
      r[d] = xi[d] - x[Dim * j + d];
      if constexpr (kPeriodic) r[d] -= ps.per[d] * std::nearbyint(r[d] * ps.inv_per[d]);
      vr_ij[d] = vi[d] - v[Dim * j + d];
    }
    Real r2 = 0, vr = 0;
    for (int d = 0; d < Dim; ++d) {
      r2 += r[d] * r[d];
      vr += vr_ij[d] * r[d];
    }
    const Real dist = std::sqrt(r2);
    const Real F = kernel.grad_factor_simd(dist);  // grad W_ij = F r
    const Real mj = mass[j];
    Real coef = -mj * (pri + pr[j]);
    if constexpr (kLaminar) {
      coef += lap2 * mj * vr / ((rhoi + rho[j]) * (r2 + eps));
    }
    if constexpr (kArtificial) {
      // Pi_ij = (-alpha c0 mu + beta mu^2) / rho_bar, mu = l vr / (r2 + eps), for vr < 0.
      const Real s = r2 + eps;
      const Real lv = av.l * vr;
      const Real pi_ij = 2 * lv * (-av.alpha_c0 * s + av.beta * lv) / (s * s * (rhoi + rho[j]));
      coef -= vr < 0 ? mj * pi_ij : Real{0};
    }
    const Real cf = coef * F;
    a0 += cf * r[0];
    if constexpr (Dim > 1) a1 += cf * r[1];
    if constexpr (Dim > 2) a2 += cf * r[2];
    if constexpr (kShift) {
      const Real w = kernel.W_simd(dist);
      const Real vj = mj / rho[j];
      const Real q = w * inv_wdx, q2 = q * q;
      const Real gf = vj * (1 + Real{0.2} * q2 * q2) * F;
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

template <int Dim, class K, class Visc, SolidCoupling kSolids, bool kShift, bool kPeriodic>
inline void solid_pairs(const K& kernel, const Visc& visc, const GridGeometry<Dim>& grid,
                        const std::span<const uint32_t> list, const Real* x, const Real* psi,
                        const Real* xi, const Real* vi, Real pri, Real rhoi, Real rho0, Real lap2,
                        Real eps, Real inv_wdx, Real inv_rho0, PairSums* out) {
  constexpr bool kLaminar = std::is_same_v<Visc, LaminarViscosity>;
  constexpr bool kArtificial = std::is_same_v<Visc, ArtificialViscosity>;
  constexpr bool kViscous = kSolids == SolidCoupling::kPressureAndViscosity;
  const uint32_t* ks = list.data();
  const int64_t nn = static_cast<int64_t>(list.size());
  const PeriodicShift ps(grid);
  const ArtificialCoefficients av(visc);
  [[maybe_unused]] const Real visc_rho = rhoi + rho0;
  Real a0 = 0, a1 = 0, a2 = 0, g0 = 0, g1 = 0, g2 = 0, fr = 0;
#pragma omp simd if(simd : kVectorPairs<Dim>) reduction(+ : a0, a1, a2, g0, g1, g2, fr)
  for (int64_t n = 0; n < nn; ++n) {
    const int64_t k = ks[n];
    Real r[3] = {0, 0, 0};
    for (int d = 0; d < Dim; ++d) {
      r[d] = xi[d] - x[Dim * k + d];
      if constexpr (kPeriodic) r[d] -= ps.per[d] * std::nearbyint(r[d] * ps.inv_per[d]);
    }
    Real r2 = 0, vr = 0;
    for (int d = 0; d < Dim; ++d) {
      r2 += r[d] * r[d];
      vr += vi[d] * r[d];
    }
    const Real dist = std::sqrt(r2);
    const Real F = kernel.grad_factor_simd(dist);
    const Real pk = psi[k];
    Real coef = -pk * 2 * pri;
    if constexpr (kViscous && kLaminar) {
      coef += lap2 * pk * vr / (visc_rho * (r2 + eps));
    }
    if constexpr (kViscous && kArtificial) {
      const Real s = r2 + eps;
      const Real lv = av.l * vr;
      const Real pi_ib = 2 * lv * (-av.alpha_c0 * s + av.beta * lv) / (s * s * visc_rho);
      coef -= vr < 0 ? pk * pi_ib : Real{0};
    }
    const Real cf = coef * F;
    a0 += cf * r[0];
    if constexpr (Dim > 1) a1 += cf * r[1];
    if constexpr (Dim > 2) a2 += cf * r[2];
    if constexpr (kShift) {
      const Real w = kernel.W_simd(dist);
      const Real vb = pk * inv_rho0;
      const Real q = w * inv_wdx, q2 = q * q;
      const Real gf = vb * (1 + Real{0.2} * q2 * q2) * F;
      g0 += gf * r[0];
      if constexpr (Dim > 1) g1 += gf * r[1];
      if constexpr (Dim > 2) g2 += gf * r[2];
      fr += vb * w;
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

template <int Dim, class K, class Visc, SolidCoupling kSolids, bool kShift>
void force_loop(const Model<Dim>& model, const K& kernel, const Visc& visc, const Vec<Dim>& g,
                const Parallel& par, State<Dim>* s) {
  constexpr bool kLaminar = std::is_same_v<Visc, LaminarViscosity>;
  const GridGeometry<Dim>& grid = model.grid;
  const bool periodic = grid.any_periodic();
  const NeighborLists& lists = s->neighbors;
  const int64_t n = static_cast<int64_t>(s->x.size());
  SPH_CHECK(lists.size() == n, "compute_forces: neighbour lists for ", lists.size(),
            " particles, the state has ", n, " (build_neighbor_lists() did not run)");
  const Real* x = n > 0 ? s->x[0].data() : nullptr;
  const Real* v = n > 0 ? s->v[0].data() : nullptr;
  const Real* mass = s->m.data();
  const Real* rho = s->rho.data();
  const Real* pr = s->p_over_rho2.data();
  const Real* xs = model.num_solid() > 0 ? model.solids.x[0].data() : nullptr;
  const Real* psi = model.solids.psi.data();
  Real lap2 = 0, eps = 0;
  if constexpr (kLaminar) {
    lap2 = 4 * (Dim + 2) * visc.nu;  // 2 * (2 (d + 2) nu)
    eps = visc.eps_h2;
  }
  if constexpr (std::is_same_v<Visc, ArtificialViscosity>) eps = visc.eps_h2;
  const Real inv_wdx = model.shifting_inv_w_dx;
  const Real inv_rho0 = 1 / model.rho0;
  s->a.resize(n);
  if constexpr (kShift) s->shift.resize(n);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    const Real* xi = x + Dim * i;
    const Real* vi = v + Dim * i;
    const Real pri = pr[i], rhoi = rho[i];
    PairSums sum;
    if (periodic) {
      fluid_pairs<Dim, K, Visc, kShift, true>(kernel, visc, grid, lists.fluid(i), x, v, mass, rho,
                                              pr, xi, vi, pri, rhoi, lap2, eps, inv_wdx, &sum);
    } else {
      fluid_pairs<Dim, K, Visc, kShift, false>(kernel, visc, grid, lists.fluid(i), x, v, mass, rho,
                                               pr, xi, vi, pri, rhoi, lap2, eps, inv_wdx, &sum);
    }
    if constexpr (kSolids != SolidCoupling::kNone) {
      if (periodic) {
        solid_pairs<Dim, K, Visc, kSolids, kShift, true>(kernel, visc, grid, lists.solid(i), xs,
                                                         psi, xi, vi, pri, rhoi, model.rho0, lap2,
                                                         eps, inv_wdx, inv_rho0, &sum);
      } else {
        solid_pairs<Dim, K, Visc, kSolids, kShift, false>(kernel, visc, grid, lists.solid(i), xs,
                                                          psi, xi, vi, pri, rhoi, model.rho0, lap2,
                                                          eps, inv_wdx, inv_rho0, &sum);
      }
    }
    Vec<Dim> acc;
    for (int d = 0; d < Dim; ++d) acc[d] = sum.a[d] + g[d];
    s->a[i] = acc;
    if constexpr (kShift) {
      Vec<Dim> grad;
      for (int d = 0; d < Dim; ++d) grad[d] = sum.grad[d];
      s->shift[i] = sum.fraction < kShiftSurfaceFraction ? Vec<Dim>::Zero() : grad;
    }
  }
}

template <int Dim, class K, class Visc, bool kShift>
void dispatch_solids(const Model<Dim>& model, const K& kernel, const Visc& visc, const Vec<Dim>& g,
                     const Parallel& par, State<Dim>* s) {
  if (!model.terms.solids) {
    force_loop<Dim, K, Visc, SolidCoupling::kNone, kShift>(model, kernel, visc, g, par, s);
  } else if (std::is_same_v<Visc, NoViscosity> || !model.terms.solid_no_slip) {
    force_loop<Dim, K, Visc, SolidCoupling::kPressure, kShift>(model, kernel, visc, g, par, s);
  } else {
    force_loop<Dim, K, Visc, SolidCoupling::kPressureAndViscosity, kShift>(model, kernel, visc, g,
                                                                          par, s);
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
  std::visit(
      [&](const auto& kernel, const auto& visc) {
        using K = std::decay_t<decltype(kernel)>;
        using V = std::decay_t<decltype(visc)>;
        if (model.terms.shifting) {
          dispatch_solids<Dim, K, V, true>(model, kernel, visc, g, par, state);
        } else {
          dispatch_solids<Dim, K, V, false>(model, kernel, visc, g, par, state);
        }
      },
      model.kernel, model.viscosity);
}

template Vec<2> body_force_at<2>(const Model<2>&, Real);
template Vec<3> body_force_at<3>(const Model<3>&, Real);
template void compute_forces<2>(const Model<2>&, const Parallel&, State<2>*);
template void compute_forces<3>(const Model<3>&, const Parallel&, State<3>*);

}  // namespace sph
