// Stage 4: pressure from density through the scene's equation of state (terms/tait_eos.h, terms/linear_eos.h).
#pragma once

#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

// Fills state->p and state->p_over_rho2 (p / rho^2, the factor of the symmetric gradient).
template <int Dim>
void compute_pressure(const Model<Dim>& model, const Parallel& par, State<Dim>* state);

// With extrapolated solid pressure (terms/solid_boundary.h; Model::terms.solid_pressure), fills
// state->solid_p_over_rho2 from the fluid's pressures and densities around each solid particle
// (needs the fluid sorted by cell); else does nothing.
template <int Dim>
void compute_solid_pressure(const Model<Dim>& model, const Parallel& par, State<Dim>* state);

}  // namespace sph
