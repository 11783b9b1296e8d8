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

}  // namespace

template <int Dim>
void compute_density(const Model<Dim>& model, const Parallel& par, State<Dim>* state) {
  std::visit(
      [&](const auto& kernel) {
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
