// Particle shifting (Lind et al. 2012, with the anti-clustering weight of Sun et al. 2017): its
// scene parameters. After each step every particle away from a free surface moves by
//   dr_i = -A l |v|max dt sum_j V_j (1 + 0.2 (W_ij / W(dx))^4) grad W_ij,
// which keeps the particles evenly spread where the flow stretches them. The shift is computed in
// compute_forces() and applied in integrate().
#pragma once

#include <string_view>

#include "server/engine/schema.h"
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

}  // namespace sph
