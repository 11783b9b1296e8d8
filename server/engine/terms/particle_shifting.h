// Particle shifting (Lind et al. 2012, with the anti-clustering weight of Sun et al. 2017): its
// scene parameters and the compiled term. After each step every particle away from a free surface
// moves by
//   dr_i = -A l |v|max dt sum_j V_j (1 + 0.2 (W_ij / W(dx))^4) grad W_ij,
// which keeps the particles evenly spread where the flow stretches them, at most 0.1 l per step.
// The sum runs in compute_forces()'s pair loop (its pair weight here), the move in integrate().
#pragma once

#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/terms/term_set.h"
#include "server/engine/types.h"

namespace sph {

struct ParticleShiftingParams {
  // A; 4 is Sun et al.'s CFL Ma (2h)^2 scaling.
  Real coefficient = 4;

  template <class V>
  void visit(V& v) {
    v("coefficient", &coefficient,
      {.range = {.lo = 0, .hi = 10, .lo_open = true},
       .doc = "A (4: Sun et al. 2017's CFL Ma (2h)^2 scaling)"});
  }
};

struct ParticleShifting {
  using Params = ParticleShiftingParams;
  // Below this fluid fraction sum_j V_j W_ij a particle counts as on a free surface and is not
  // shifted (shifting there would push the surface outwards).
  static constexpr Real kSurfaceFraction = 0.85;
  Real coef = 0;        // A l, m
  Real inv_w_dx = 0;    // 1 / W(dx), m^d
  Real max_shift2 = 0;  // (0.1 l)^2, the largest move of one step squared, m^2

  // `w_dx`: the kernel at the spacing, W(dx).
  static ParticleShifting make(const Params& p, const TermContext& c, Real w_dx) {
    return {p.coefficient * c.l, 1 / w_dx, 0.01 * c.l * c.l};
  }
  // The pair's weight of grad W_ij in the sum: V_j (1 + 0.2 (W_ij / W(dx))^4) F (grad W = F r).
  Real gradient_weight(Real w, Real F, Real volume) const {
    const Real q = w * inv_w_dx, q2 = q * q;
    return volume * (1 + Real{0.2} * q2 * q2) * F;
  }
  // The factor of the step's move -factor sum(...): A l |v|max dt, m^2.
  Real step_factor(Real max_speed, Real dt) const { return coef * max_speed * dt; }
};

}  // namespace sph
