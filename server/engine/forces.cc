#include "server/engine/forces.h"

#include <cmath>
#include <numbers>
#include <type_traits>

namespace sph {
namespace {

enum class SolidCoupling { kNone, kPressure, kPressureAndViscosity };

// Below this fluid fraction sum_j V_j W_ij a particle counts as on a free surface and is not
// shifted (shifting there would push the surface outwards).
constexpr Real kShiftSurfaceFraction = 0.85;

template <int Dim, class K, class Visc, SolidCoupling kSolids, bool kShift>
void force_loop(const Model<Dim>& model, const K& kernel, const Visc& visc, const Vec<Dim>& g,
                const Parallel& par, State<Dim>* s) {
  constexpr bool kLaminar = std::is_same_v<Visc, LaminarViscosity>;
  constexpr bool kArtificial = std::is_same_v<Visc, ArtificialViscosity>;
  const Real h2 = model.h * model.h;
  const VecArray<Dim>& x = s->x;
  const VecArray<Dim>& v = s->v;
  const RealArray& mass = s->m;
  const RealArray& rho = s->rho;
  const RealArray& pr = s->p_over_rho2;
  const SolidParticles<Dim>& solids = model.solids;
  [[maybe_unused]] Real lap_coef = 0, eps = 0;
  if constexpr (kLaminar) {
    lap_coef = 2 * (Dim + 2) * visc.nu;
    eps = visc.eps_h2;
  }
  if constexpr (kArtificial) eps = visc.eps_h2;
  [[maybe_unused]] const Real inv_wdx = model.shifting_inv_w_dx;
  [[maybe_unused]] const Real inv_rho0 = 1 / model.rho0;
  const int64_t n = static_cast<int64_t>(x.size());
  s->a.resize(n);
  if constexpr (kShift) s->shift.resize(n);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    const Vec<Dim> vi = v[i];
    const Real pri = pr[i];
    [[maybe_unused]] const Real rhoi = rho[i];
    Vec<Dim> acc = Vec<Dim>::Zero();
    [[maybe_unused]] Vec<Dim> grad_c = Vec<Dim>::Zero();
    [[maybe_unused]] Real fraction = 0;
    for_each_neighbor_cell<Dim>(
        model.grid, s->cells, x[i], [&](uint32_t b, uint32_t e, const Vec<Dim>& xq) {
          for (uint32_t j = b; j < e; ++j) {
            const Vec<Dim> r = xq - x[j];
            const Real r2 = r.squaredNorm();
            if (r2 >= h2) continue;
            const Real dist = std::sqrt(r2);
            const Real F = kernel.grad_factor(dist);  // grad W_ij = F r
            Real coef = -mass[j] * (pri + pr[j]);
            if constexpr (kLaminar) {
              coef += lap_coef * 2 * mass[j] / (rhoi + rho[j]) * (vi - v[j]).dot(r) / (r2 + eps);
            }
            if constexpr (kArtificial) {
              const Real vr = (vi - v[j]).dot(r);
              if (vr < 0) {
                const Real mu = visc.l * vr / (r2 + eps);
                const Real pi_ij =
                    (-visc.alpha * visc.c0 * mu + visc.beta * mu * mu) / (0.5 * (rhoi + rho[j]));
                coef -= mass[j] * pi_ij;
              }
            }
            acc += (coef * F) * r;
            if constexpr (kShift) {
              const Real w = kernel.W(dist);
              const Real vj = mass[j] / rho[j];
              const Real q = w * inv_wdx, q2 = q * q;
              grad_c += (vj * (1 + 0.2 * q2 * q2) * F) * r;
              fraction += vj * w;
            }
          }
        });
    if constexpr (kSolids != SolidCoupling::kNone) {
      for_each_neighbor_cell<Dim>(
          model.grid, solids.cells, x[i], [&](uint32_t b, uint32_t e, const Vec<Dim>& xq) {
            for (uint32_t k = b; k < e; ++k) {
              const Vec<Dim> r = xq - solids.x[k];
              const Real r2 = r.squaredNorm();
              if (r2 >= h2) continue;
              const Real dist = std::sqrt(r2);
              const Real F = kernel.grad_factor(dist);
              Real coef = -solids.psi[k] * 2 * pri;
              if constexpr (kSolids == SolidCoupling::kPressureAndViscosity) {
                if constexpr (kLaminar) {
                  coef +=
                      lap_coef * 2 * solids.psi[k] / (rhoi + model.rho0) * vi.dot(r) / (r2 + eps);
                }
                if constexpr (kArtificial) {
                  const Real vr = vi.dot(r);
                  if (vr < 0) {
                    const Real mu = visc.l * vr / (r2 + eps);
                    const Real pi_ib = (-visc.alpha * visc.c0 * mu + visc.beta * mu * mu) /
                                       (0.5 * (rhoi + model.rho0));
                    coef -= solids.psi[k] * pi_ib;
                  }
                }
              }
              acc += (coef * F) * r;
              if constexpr (kShift) {
                const Real w = kernel.W(dist);
                const Real vb = solids.psi[k] * inv_rho0;
                const Real q = w * inv_wdx, q2 = q * q;
                grad_c += (vb * (1 + 0.2 * q2 * q2) * F) * r;
                fraction += vb * w;
              }
            }
          });
    }
    s->a[i] = acc + g;
    if constexpr (kShift) {
      s->shift[i] = fraction < kShiftSurfaceFraction ? Vec<Dim>::Zero() : grad_c;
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
