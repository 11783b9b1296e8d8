// Monaghan (1992) artificial viscosity, acting only on approaching pairs:
//   mu_ij = l (v_ij . r_ij) / (|r_ij|^2 + eps h^2),  Pi_ij = (-alpha c0 mu_ij + beta mu_ij^2) / rho_ij
//   a_i -= sum_j m_j Pi_ij grad W_ij,  rho_ij = (rho_i + rho_j) / 2, l the smoothing length.
// Against solid particles (no-slip walls) v_b = 0, rho_b = rho0 and m_b = psi_b. It widens the
// acoustic signal speed by 0.6 (alpha c0 + beta max mu) (time_step.h).
#pragma once

#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/terms/term_set.h"
#include "server/engine/types.h"
#include "server/engine/validate.h"

namespace sph {

struct ArtificialViscosityParams {
  static constexpr std::string_view kName = "artificial";
  static constexpr std::string_view kDoc =
      "Monaghan's (1992) Pi_ij = (-alpha c0 mu + beta mu^2) / rho_ij on approaching pairs";
  Real alpha = 0;
  Real beta = 0;

  template <class V>
  void visit(V& v) {
    v("alpha", &alpha, {.range = schema::Range::closed(0, 10), .doc = "linear coefficient"});
    v("beta", &beta, {.range = schema::Range::closed(0, 10), .doc = "quadratic coefficient"});
  }
  void check(Checker* c) const {
    if (alpha == 0 && beta == 0) c->fail("alpha", "artificial viscosity needs alpha > 0 or beta > 0");
  }
};

struct ArtificialViscosity {
  using Params = ArtificialViscosityParams;
  static constexpr bool kPairTerm = true;
  Real alpha = 0;
  Real beta = 0;
  Real c0 = 0;        // speed of sound, m/s
  Real l = 0;         // smoothing length (h / 2), m
  Real eps_h2 = 0;    // m^2
  Real alpha_c0 = 0;  // alpha c0, m/s

  static ArtificialViscosity compile(const Params& p, const TermContext& c) {
    return {p.alpha, p.beta, c.c0, c.l, c.eps_h2, p.alpha * c.c0};
  }
  // Adds the pair's Pi_ij term to *coef (a_i += coef grad_factor r_ij), with the arguments of
  // LaminarViscosity::add_pair; the select, not a branch, keeps the loop vectorisable.
  void add_pair(Real w, Real vr, Real r2, Real rho_sum, Real* coef) const {
    const Real s = r2 + eps_h2;
    const Real lv = l * vr;
    const Real pi_ij = 2 * lv * (-alpha_c0 * s + beta * lv) / (s * s * rho_sum);
    *coef -= vr < 0 ? w * pi_ij : Real{0};
  }
};

}  // namespace sph
