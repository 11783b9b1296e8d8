// Stage 2: the neighbour search. For every fluid particle, the fluid and solid particles within
// the support radius h (self included), found by walking the 3^d grid cells around it once per
// step and kept as this step's neighbour lists (neighbor_list.h). The pair stages after it
// (density, forces with shifting, the time step's artificial-viscosity term) walk the lists.
#pragma once

#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

// Fills state->x_axes (the positions in single precision, for the candidate test) and
// state->neighbors from state->x. Needs the cell order and state->cells of
// sort_particles_by_cell().
template <int Dim>
void build_neighbor_lists(const Model<Dim>& model, const Parallel& par, State<Dim>* state);

}  // namespace sph
