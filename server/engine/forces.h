// Stage 5: accelerations from the momentum equation (the lecture's
// dv_i/dt = g - (1/rho_i) grad p_i + nu laplacian v_i).
//
// Pressure, the symmetric form (Monaghan 1992), which conserves linear momentum:
//   a_i -= sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij
// Solid particles mirror the fluid particle's pressure (p_b = p_i, rho_b = rho_i):
//   a_i -= sum_b psi_b 2 p_i/rho_i^2 grad W_ib
// The viscosity term as its header in terms/ gives it, against solid particles (v_b = 0, rho_b =
// rho0) only when the scene asks for no-slip walls; particle shifting's sum (terms/
// particle_shifting.h) in the same loop. The body force g may be ramped in time (scene.h).
//
// One pair loop serves fluid and solid neighbours (pair_neighbors.h); dispatch() (terms/
// term_set.h) instantiates it per kernel, viscosity, solid coupling, shifting and periodicity,
// so a term the scene does not have is not in the code that runs.
#pragma once

#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

// The body force at simulated time t, m/s^2.
template <int Dim>
Vec<Dim> body_force_at(const Model<Dim>& model, Real t);

// Fills state->a (and state->shift with particle shifting). Needs rho, p_over_rho2 and the
// neighbour lists of this step (build_neighbor_lists()).
template <int Dim>
void compute_forces(const Model<Dim>& model, const Parallel& par, State<Dim>* state);

}  // namespace sph
