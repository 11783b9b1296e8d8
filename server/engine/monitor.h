// Stage 8: the stability monitor, run on the step's result before it is committed, and the time
// step's own checks before anything moves. Every divergence message is built here.
//
// check_state checks, per fluid particle and in this order: finite density, acceleration, velocity
// and position; position inside the domain box (LEFT_DOMAIN past a solid wall's outermost layer,
// Model::domain_tolerance beyond its face); outside every solid (WALL_PENETRATION: among a
// solid-particle wall's layers, or inside an obstacle box; Model::solid_at); compression within
// the scene's bound. The first failing particle (lowest index, so the answer does not depend on
// the thread count) is named in the diagnosis, one line starting with the check's name, with the
// particle's position, the step, the time and the step size.
#pragma once

#include "server/engine/diagnostics.h"
#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"
#include "server/engine/time_step.h"

namespace sph {

// Returns a diagnosis with check == kNone when the proposed x_next/v_next are sound. `dt` is
// the step that produced them (s), named in the diagnosis.
template <int Dim>
Diagnosis check_state(const Model<Dim>& model, const Parallel& par, const State<Dim>& state,
                      Real dt);

// Returns a diagnosis with check == kNone when the step `dt` chose may be taken. Else
// TIME_STEP_FLOOR: with the adaptive rule, a step below the floor (naming the criterion and the
// particle that set it), or, whatever set it, a step that does not advance the clock.
template <int Dim>
Diagnosis check_time_step(const Model<Dim>& model, const State<Dim>& state,
                          const TimeStepChoice& dt);

}  // namespace sph
