// Stage 5: choose the time step (criteria from ../shared/refdata/wcsph_timestep_criteria.csv,
// with l = h/2 the smoothing length):
//   acoustic  dt <= cfl * l / (c0 (1 + 0.6 alpha) + |v|max)  (Monaghan 1992; alpha only with
//             artificial viscosity)
//   force     dt <= force_factor * sqrt(l / |a|max)           (Monaghan 1989)
//   viscous   dt <= viscous_factor * l^2 / nu                 (Morris, Fox & Zhu 1997)
// then the scene's cap time_step.dt and the caller's limit.
#pragma once

#include <limits>

#include "server/engine/diagnostics.h"
#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

struct TimeStepChoice {
  Real dt = 0;  // s
  DtReason reason = DtReason::kFixed;
  Real max_speed = 0;  // |v|max at the step's start, m/s
  Real max_accel = 0;  // |a|max, m/s^2
};

// Needs state->a of this step. `limit` is the caller's upper bound (for example the time left
// to an end time), seconds.
template <int Dim>
TimeStepChoice choose_time_step(const Model<Dim>& model, const Parallel& par,
                                const State<Dim>& state,
                                Real limit = std::numeric_limits<Real>::infinity());

}  // namespace sph
