// Stage 7: symplectic Euler (the lecture's "v_i += dt a_i; x_i += dt v_i"), then the domain:
// wrap along periodic axes; on kReflect walls the lecture's rule (clamp to the wall, reverse the
// normal velocity and keep the walls' damping of it; terms/walls.h). With particle shifting, each position then
// moves by -A l |v|max dt state->shift[i] (at most 0.1 l), before the domain rules.
//
// Writes into state->x_next and state->v_next, leaving x and v as they were, so that a step the
// monitor rejects leaves the state exactly as before it.
#pragma once

#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

template <int Dim>
void integrate(const Model<Dim>& model, const Parallel& par, Real dt, Real max_speed,
               State<Dim>* state);

}  // namespace sph
