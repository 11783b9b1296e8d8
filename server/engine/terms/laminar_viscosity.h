// The lecture's laminar viscosity nu laplacian(v) in the pairwise form of Monaghan (2005), eq.
// (6.13), also used by the seed's code:
//   a_i += 2 (d + 2) nu sum_j (m_j / rho_ij) (v_ij . r_ij) / (|r_ij|^2 + eps h^2) grad W_ij
// with rho_ij = (rho_i + rho_j) / 2 (the seed divides by rho_j, which breaks the pair symmetry),
// so it conserves linear and angular momentum. Against solid particles (no-slip walls) v_b = 0,
// rho_b = rho0 and m_b = psi_b. The sum is divided by what it gives on the particles' own
// lattice for a field of unit Laplacian (lattice_laplacian_factor, sampling.h: 0.66 for the
// cubic spline at support 2 dx in 2D, 0.95 at 3 dx), so nu means nu at every support factor
// rather than 0.66 nu; the continuum form alone is exact only as the support grows.
// Time-step limit: dt <= viscous_factor l^2 / nu (Morris, Fox & Zhu 1997), times the same
// factor, since the divided sum is that much stiffer.
#pragma once

#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/terms/term_set.h"
#include "server/engine/types.h"

namespace sph {

struct LaminarViscosityParams {
  static constexpr std::string_view kName = "laminar";
  static constexpr std::string_view kDoc =
      "the lecture's nu laplacian(v), Monaghan's (2005) pairwise form";
  Real kinematic_viscosity = 0;  // nu

  template <class V>
  void visit(V& v) {
    v("kinematic_viscosity", &kinematic_viscosity,
      {.unit = "m^2/s", .range = schema::Range::positive(), .doc = "nu", .required = true});
  }
};

struct LaminarViscosity {
  using Params = LaminarViscosityParams;
  static constexpr bool kPairTerm = true;
  Real nu = 0;      // kinematic viscosity, m^2/s
  Real eps_h2 = 0;  // 0.01 l^2 regulariser, m^2
  // 2 (2 (d + 2) nu) / lattice: the 2 of rho_ij = (rho_i + rho_j) / 2 folded in, m^2/s.
  Real lap2 = 0;
  Real lattice = 1;  // the sum's factor on the lattice, set by normalise()

  static LaminarViscosity compile(const Params& p, const TermContext& c) {
    return {p.kinematic_viscosity, c.eps_h2, 4 * (c.dimension + 2) * p.kinematic_viscosity};
  }
  // Divides the sum by its lattice factor (compile_scene, once the kernel is known).
  void normalise(Real lattice_factor) {
    lattice = lattice_factor;
    lap2 /= lattice_factor;
  }
  // Adds the pair's viscous term to *coef (a_i += coef grad_factor r_ij): w = m_j or psi_b,
  // vr = v_ij . r_ij, r2 = |r_ij|^2, rho_sum = rho_i + rho_j.
  void add_pair(Real w, Real vr, Real r2, Real rho_sum, Real* coef) const {
    *coef += lap2 * w * vr / (rho_sum * (r2 + eps_h2));
  }
  // The viscous criterion dt <= factor l^2 / nu, s.
  Real time_step_limit(Real factor, Real l) const { return factor * lattice * l * l / nu; }
};

}  // namespace sph
