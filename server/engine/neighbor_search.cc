#include "server/engine/neighbor_search.h"

#include <algorithm>

namespace sph {
namespace {

// Blocks are built in parallel, each by one thread, in particle order (neighbor_list.h).
// Sparse grids: the largest |x - float_origin()| along an axis over the fluid (a max, so the
// same whatever the thread count) and the solids, plus the largest period (the query points'
// periodic images).
template <int Dim>
Real candidate_reach(const Model<Dim>& model, const Parallel& par, const State<Dim>& s) {
  const GridGeometry<Dim>& grid = model.grid;
  const Vec<Dim> o = grid.float_origin();
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  Real reach = model.solids.reach;
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(max : reach)
  for (int64_t i = 0; i < n; ++i) reach = std::max(reach, (s.x[i] - o).cwiseAbs().maxCoeff());
  Real period = 0;
  for (int d = 0; d < Dim; ++d) period = std::max(period, grid.period[d]);
  return reach + period;
}

template <int Dim, bool kSolids>
void build_lists(const Model<Dim>& model, const Parallel& par, State<Dim>* s) {
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  NeighborLists& lists = s->neighbors;
  lists.resize(n);
  const GridGeometry<Dim>& grid = model.grid;
  const SolidParticles<Dim>& solids = model.solids;
  const float h2f =
      candidate_radius2(grid, model.h, grid.sparse ? candidate_reach(model, par, *s) : 0);
  const int64_t blocks = lists.num_blocks();
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t blk = 0; blk < blocks; ++blk) {
    NeighborLists::BlockWriter<Dim> w(&lists, blk);
    const int64_t end = std::min(n, (blk + 1) * NeighborLists::kBlock);
    for (int64_t i = blk * NeighborLists::kBlock; i < end; ++i) {
      w.add_fluid(grid, s->cells, s->x_axes, s->x[i], h2f);
      if constexpr (kSolids) w.add_solid(grid, solids.cells, solids.x_axes, s->x[i], h2f);
      w.finish();
    }
  }
}

}  // namespace

template <int Dim>
void build_neighbor_lists(const Model<Dim>& model, const Parallel& par, State<Dim>* state) {
  split_axes_f(state->x, model.grid.float_origin(), kAxisPadding, &state->x_axes, par.threads);
  if (model.terms.solids) {
    build_lists<Dim, true>(model, par, state);
  } else {
    build_lists<Dim, false>(model, par, state);
  }
}

template void build_neighbor_lists<2>(const Model<2>&, const Parallel&, State<2>*);
template void build_neighbor_lists<3>(const Model<3>&, const Parallel&, State<3>*);

}  // namespace sph
