// Viscosity terms: a closed set, chosen when the scene is compiled. The force loop is
// instantiated once per term, so a scene without viscosity carries no viscosity code at all.
#pragma once

#include <variant>

#include "server/engine/types.h"

namespace sph {

struct NoViscosity {};

// The lecture's nu * laplacian(v) in the pairwise form of Monaghan (2005), eq. (6.13), also used
// by the seed's code:
//   a_i += 2 (d + 2) nu sum_j (m_j / rho_ij) (v_ij . r_ij) / (|r_ij|^2 + eps h^2) grad W_ij
// with rho_ij = (rho_i + rho_j) / 2 (the seed divides by rho_j, which breaks the pair symmetry),
// so it conserves linear and angular momentum.
struct LaminarViscosity {
  Real nu = 0;      // kinematic viscosity, m^2/s
  Real eps_h2 = 0;  // 0.01 h^2 regulariser, m^2
};

// Monaghan (1992) artificial viscosity, acting only on approaching pairs:
//   mu_ij = l (v_ij . r_ij) / (|r_ij|^2 + eps h^2),  Pi_ij = (-alpha c0 mu_ij + beta mu_ij^2) /
//   rho_ij a_i -= sum_j m_j Pi_ij grad W_ij,  rho_ij = (rho_i + rho_j) / 2, l the smoothing length.
struct ArtificialViscosity {
  Real alpha = 0;
  Real beta = 0;
  Real c0 = 0;      // speed of sound, m/s
  Real l = 0;       // smoothing length (h / 2), m
  Real eps_h2 = 0;  // m^2
};

using Viscosity = std::variant<NoViscosity, LaminarViscosity, ArtificialViscosity>;

}  // namespace sph
