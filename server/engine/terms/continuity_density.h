// Continuity density (Monaghan 1992) with, when diffusion > 0, the delta-SPH term (Molteni &
// Colagrossi 2009) less its hydrostatic part (Fourtakas et al. 2019):
//   d rho_i/dt = sum_j m_j v_ij . grad W_ij + sum_b psi_b v_i . grad W_ib
//              + 2 delta l c0 sum_j V_j (rho_j - rho_i + rho0 g . x_ij / c0^2) x_ji . grad W_ij
//                / |x_ij|^2
// With grad W_ij = F x_ij the last factor is -F. The density is state, integrated by
// compute_density() (density.cc) with the previous step's dt.
#pragma once

#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/terms/term_set.h"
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

struct ContinuityDensity {
  using Params = ContinuityDensityParams;
  bool diffusion = false;   // delta > 0
  Real diffusion_coef = 0;  // 2 delta l c0, m^2/s
  // rho0 g / c0^2: the hydrostatic density gradient the diffusion leaves alone, kg/m^(d+1).
  Vec3 hydrostatic_gradient;

  static ContinuityDensity compile(const Params& p, const TermContext& c) {
    ContinuityDensity t;
    t.diffusion = p.diffusion > 0;
    t.diffusion_coef = 2 * p.diffusion * c.l * c.c0;
    const Real k = c.rho0 / (c.c0 * c.c0);
    t.hydrostatic_gradient = {c.gravity.x * k, c.gravity.y * k, c.gravity.z * k};
    return t;
  }
  // A fluid pair's share of the diffusion sum: V_j F (rho_j - rho_i + ghyd . x_ij), which the
  // sum subtracts (x_ji . grad W_ij = -F |x_ij|^2). In a hydrostatic field rho_j - rho_i =
  // ghyd . x_ji, so the bracket vanishes.
  static Real diffusion_pair(Real volume, Real F, Real rho_j, Real rho_i, Real ghyd_r) {
    return volume * F * (rho_j - rho_i + ghyd_r);
  }
};

}  // namespace sph
