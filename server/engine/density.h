// Stage 2: summation density (the lecture's rho_i = sum_j m_j W_ij, self-contribution included),
// with the solid particles' weights psi_b (Akinci et al. 2012) where the scene has them:
//   rho_i = sum_{j fluid} m_j W(x_i - x_j) + sum_{b solid} psi_b W(x_i - x_b)
#pragma once

#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

// Fills state->rho. Needs state->cells from sort_particles_by_cell().
template <int Dim>
void compute_density(const Model<Dim>& model, const Parallel& par, State<Dim>* state);

}  // namespace sph
