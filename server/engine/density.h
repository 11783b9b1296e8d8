// Stage 3: summation density (the lecture's rho_i = sum_j m_j W_ij, self-contribution included),
// with the solid particles' weights psi_b (Akinci et al. 2012) where the scene has them:
//   rho_i = sum_{j fluid} m_j W(x_i - x_j) + sum_{b solid} psi_b W(x_i - x_b)
//
// With continuity density the density is integrated instead (terms/continuity_density.h gives the
// equation, with the optional delta-SPH diffusion). The pair sums run over the step's neighbour
// lists, fluid and solid neighbours through one loop (pair_neighbors.h).
#pragma once

#include <utility>

#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

// Summation density: fills state->rho. Continuity density (model.terms.continuity): state->rho
// is state; this evaluates d rho/dt (density.cc) at the current positions and velocities and
// advances rho by the previous step's dt (state->pending_rho_dt); afterwards
// state->rho_before_update holds the densities from before that update (undo_density_update puts
// them back). Pairing the density with the velocities that moved the particles keeps the scheme
// symplectic; using the velocities from before the kick (explicit Euler for the acoustic pair
// rho, v) grows every sound wave. Needs this step's neighbour lists (build_neighbor_lists()).
template <int Dim>
void compute_density(const Model<Dim>& model, const Parallel& par, State<Dim>* state);

// For a step that fails after compute_density(): puts back the densities from before the
// continuity update, so that the state is again exactly what the last successful step left
// (summation densities need nothing: they follow from the unchanged positions).
template <int Dim>
void undo_density_update(const Model<Dim>& model, State<Dim>* state) {
  if (model.terms.continuity) std::swap(state->rho, state->rho_before_update);
}

}  // namespace sph
