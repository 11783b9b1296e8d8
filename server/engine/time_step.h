// Stage 6: choose the time step (criteria from ../shared/refdata/wcsph_timestep_criteria.csv,
// with l = h/2 the smoothing length):
//   acoustic  dt <= cfl * l / (c_max + |v|max + 0.6 (alpha c0 + beta max_ij mu_ij))
//             (Monaghan 1992; alpha, beta only with artificial viscosity), where c_max is the
//             largest local sound speed: for Tait c_i = c0 (rho_i/rho0)^((gamma-1)/2), which a
//             compressed particle raises (3.4 c0 at 50 % compression with gamma 7), and
//             mu_ij = l |v_ij . r_ij| / (r_ij^2 + eps h^2) over approaching pairs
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
  Real max_speed = 0;        // |v|max at the step's start, m/s
  Real max_accel = 0;        // |a|max, m/s^2
  Real max_sound_speed = 0;  // c_max, the largest local sound speed, m/s
  // The adaptive rule's acoustic and force bounds, s (0: not a bound: a fixed step, or no
  // acceleration).
  Real dt_acoustic = 0, dt_force = 0;
  // The fluid particle that set the step, by index in the state's order at the step's start
  // (-1: none; the viscous bound, the cap, the caller's limit and a fixed step depend on no
  // particle), and its position then. kForce: the largest |a|. kAcoustic: the fastest particle,
  // or the densest one (the largest local sound speed) where compression adds more to the signal
  // speed (c_max - c0) than speed does (|v|max); the artificial viscosity's pair term is not
  // traced. Ties go to the first in the state's order, so the thread count changes nothing.
  int64_t particle = -1;
  Vec3 particle_x;  // m (z = 0 in 2D)
};

// Needs state->a of this step. `limit` is the caller's upper bound (for example the time left
// to an end time), seconds.
template <int Dim>
TimeStepChoice choose_time_step(const Model<Dim>& model, const Parallel& par,
                                const State<Dim>& state,
                                Real limit = std::numeric_limits<Real>::infinity());

// The criterion behind Model::dt_initial, the step the adaptive rule gives the fluid at rest
// (compile_scene.cc): kFixed for a fixed step, else kAcoustic, kViscous or kCap. Step 0's
// diagnostics report it.
template <int Dim>
DtReason initial_dt_reason(const Model<Dim>& model);

// Index (in the state's current order) of the fluid particle that sets a criterion: the largest
// |a| for kForce, else the largest c_i + |v_i|. -1 with no particles. Serial; for diagnoses.
template <int Dim>
int64_t limiting_particle(const Model<Dim>& model, const State<Dim>& state, DtReason reason);

}  // namespace sph
