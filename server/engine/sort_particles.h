// Stage 1 of a step: re-sort the fluid particles by grid cell and rebuild the cell ranges.
#pragma once

#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

// Permutes every per-particle array of the state proper (x, v, m, id) into cell order and fills
// state->cells. Keeps neighbours close in memory and makes each cell a contiguous range.
template <int Dim>
void sort_particles_by_cell(const Model<Dim>& model, const Parallel& par, State<Dim>* state);

}  // namespace sph
