#include "server/engine/sort_particles.h"

#include <utility>

namespace sph {
namespace {

template <class T>
void permute(const std::vector<uint32_t>& order, const Parallel& par, std::vector<T>* a,
             std::vector<T>* scratch) {
  const int64_t n = static_cast<int64_t>(order.size());
  scratch->resize(n);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t k = 0; k < n; ++k) (*scratch)[k] = (*a)[order[k]];
  std::swap(*a, *scratch);
}

}  // namespace

template <int Dim>
void sort_particles_by_cell(const Model<Dim>& model, const Parallel& par, State<Dim>* s) {
  sort_by_cell(model.grid, s->x, &s->order, &s->cell_scratch, &s->cells);
  permute(s->order, par, &s->x, &s->x_next);
  permute(s->order, par, &s->v, &s->v_next);
  permute(s->order, par, &s->m, &s->scratch_real);
  if (model.terms.continuity) permute(s->order, par, &s->rho, &s->scratch_real);
  permute(s->order, par, &s->id, &s->scratch_id);
}

template void sort_particles_by_cell<2>(const Model<2>&, const Parallel&, State<2>*);
template void sort_particles_by_cell<3>(const Model<3>&, const Parallel&, State<3>*);

}  // namespace sph
