// Stage 7: the stability monitor, run on the step's result before it is committed.
//
// Checks, per fluid particle and in this order: finite density, acceleration, velocity and
// position; position inside the domain box (past a solid wall's face by at most half a spacing,
// i.e. not beyond its first solid layer); compression within the scene's bound. The first failing
// particle (lowest index, so the answer does not depend on the thread count) is named in the
// diagnosis.
#pragma once

#include "server/engine/diagnostics.h"
#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

// Returns a diagnosis with check == kNone when the proposed x_next/v_next are sound.
template <int Dim>
Diagnosis check_state(const Model<Dim>& model, const Parallel& par, const State<Dim>& state);

}  // namespace sph
