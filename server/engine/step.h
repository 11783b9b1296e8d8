// One WCSPH step, composed of the named stages (each in its own file):
//   sort by cell -> neighbour lists -> density -> pressure -> forces -> time step -> integrate
//   -> check -> commit
// and helpers that take many steps.
#pragma once

#include <cstdint>
#include <limits>

#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

struct StepOptions {
  Parallel parallel;
  // Upper bound on this step's dt, seconds (used to land exactly on an end time).
  Real dt_limit = std::numeric_limits<Real>::infinity();
};

// Advances `state` by one step. Returns true on success, with state->last describing the new
// state. Returns false, leaving positions and velocities as they were, when the step fails a
// stability check or the state had diverged already; state->status is then kDiverged and
// state->diagnosis says which check failed, where and when. Never throws.
template <int Dim>
bool step(const Model<Dim>& model, State<Dim>* state, const StepOptions& options = {});

// Takes up to `steps` steps; stops early on divergence. Returns the steps taken.
template <int Dim>
int64_t step_n(const Model<Dim>& model, State<Dim>* state, int64_t steps,
               const StepOptions& options = {});

// Steps until state->time reaches t_end (the last step is shortened to land on it), or the run
// diverges, or max_steps were taken. Returns the steps taken.
template <int Dim>
int64_t step_until(const Model<Dim>& model, State<Dim>* state, Real t_end,
                   const StepOptions& options = {},
                   int64_t max_steps = std::numeric_limits<int64_t>::max());

}  // namespace sph
