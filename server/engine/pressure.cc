#include "server/engine/pressure.h"

#include <algorithm>
#include <cmath>

#include "server/engine/check.h"
#include "server/engine/forces.h"
#include "server/engine/neighbor_grid.h"

namespace sph {
namespace {

// Adami, Hu & Adams (2012, eq. 27, a wall at rest): each solid particle b takes the pressure of
// the fluid within h of it, Shepard-weighted, plus the hydrostatic part of the distance,
//   p_b = (sum_f p_f W_bf + g . sum_f rho_f (x_b - x_f) W_bf) / sum_f W_bf,
// and the density the equation of state gives that pressure. A wall pushes and never pulls
// (p_b >= 0); a solid particle with no fluid around it has p_b = 0. Gathered per solid particle
// over the fluid's cells, so the sums' order, and the bits, do not depend on the thread count.
template <int Dim, class K, class E>
void extrapolate_solid_pressure(const Model<Dim>& model, const K& kernel, const E& eos,
                                const Vec<Dim>& g, const Parallel& par, State<Dim>* s) {
  const int64_t nb = static_cast<int64_t>(model.num_solid());
  s->solid_p_over_rho2.resize(nb);
  const Real h2 = model.h * model.h;
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t b = 0; b < nb; ++b) {
    Real sw = 0, spw = 0, sgw = 0;
    for_each_neighbor_cell(model.grid, s->cells, model.solids.x[b],
                           [&](uint32_t begin, uint32_t end, const Vec<Dim>& xb) {
                             for (uint32_t f = begin; f < end; ++f) {
                               const Vec<Dim> r = xb - s->x[f];
                               const Real r2 = r.squaredNorm();
                               if (r2 >= h2) continue;
                               const Real w = kernel.W(std::sqrt(r2));
                               sw += w;
                               spw += s->p[f] * w;
                               sgw += s->rho[f] * g.dot(r) * w;
                             }
                           });
    const Real p = sw > 0 ? std::max<Real>(0, (spw + sgw) / sw) : 0;
    const Real rho = eos.density(p);
    s->solid_p_over_rho2[b] = p / (rho * rho);
  }
}

}  // namespace

template <int Dim>
void compute_pressure(const Model<Dim>& model, const Parallel& par, State<Dim>* s) {
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  s->p.resize(n);
  s->p_over_rho2.resize(n);
  std::visit(
      [&](const auto& eos) {
#pragma omp parallel for num_threads(par.threads) schedule(static)
        for (int64_t i = 0; i < n; ++i) {
          const Real rho = s->rho[i];
          const Real p = eos.pressure(rho);
          s->p[i] = p;
          s->p_over_rho2[i] = p / (rho * rho);
        }
      },
      model.eos);
}

template <int Dim>
void compute_solid_pressure(const Model<Dim>& model, const Parallel& par, State<Dim>* s) {
  if (!model.terms.solid_pressure) return;
  SPH_CHECK(s->cells.built_for(model.grid),
            "compute_solid_pressure: the fluid is not sorted by cell (sort_particles_by_cell() "
            "did not run)");
  const Vec<Dim> g = body_force_at(model, s->time);
  std::visit(
      [&](const auto& kernel, const auto& eos) {
        extrapolate_solid_pressure(model, kernel, eos, g, par, s);
      },
      model.kernel, model.eos);
}

template void compute_pressure<2>(const Model<2>&, const Parallel&, State<2>*);
template void compute_pressure<3>(const Model<3>&, const Parallel&, State<3>*);
template void compute_solid_pressure<2>(const Model<2>&, const Parallel&, State<2>*);
template void compute_solid_pressure<3>(const Model<3>&, const Parallel&, State<3>*);

}  // namespace sph
