// Summation density, the lecture's rho_i = sum_j m_j W_ij (self-contribution included), with the
// solid particles' weights psi_b (Akinci et al. 2012) where the scene has them:
//   rho_i = sum_{j fluid} m_j W(x_i - x_j) + sum_{b solid} psi_b W(x_i - x_b)
// recomputed from the positions each step (compute_density(), density.cc).
#pragma once

#include <string_view>

#include "server/engine/terms/term_set.h"

namespace sph {

struct SummationDensityParams {
  static constexpr std::string_view kName = "summation";
  static constexpr std::string_view kDoc =
      "the lecture's rho_i = sum_j m_j W_ij, recomputed from the positions each step";
  template <class V>
  void visit(V&) {}
};

struct SummationDensity {
  using Params = SummationDensityParams;
  static SummationDensity compile(const Params&, const TermContext&) { return {}; }
};

}  // namespace sph
