// Continuity density with optional delta-SPH diffusion: its scene parameters. The stage is
// compute_density() (density.h), which gives the equation.
#pragma once

#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/types.h"

namespace sph {

struct ContinuityDensityParams {
  static constexpr std::string_view kName = "continuity";
  static constexpr std::string_view kDoc =
      "integrated from d rho_i/dt = sum_j m_j (v_i - v_j) . grad W_ij";
  // delta of the density diffusion term (delta-SPH; Molteni & Colagrossi 2009, with the
  // hydrostatic correction of Fourtakas et al. 2019); 0 = off, 0.1 is the usual value.
  Real diffusion = 0;

  template <class V>
  void visit(V& v) {
    v("diffusion", &diffusion,
      {.range = schema::Range::closed(0, 1),
       .doc = "delta of the delta-SPH diffusion term (Molteni & Colagrossi 2009); 0 = off, 0.1 "
              "usual"});
  }
};

}  // namespace sph
