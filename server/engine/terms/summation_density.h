// Summation density (the lecture's rho_i = sum_j m_j W_ij): the scene's name for it. The stage is
// compute_density() (density.h).
#pragma once

#include <string_view>

namespace sph {

struct SummationDensityParams {
  static constexpr std::string_view kName = "summation";
  static constexpr std::string_view kDoc =
      "the lecture's rho_i = sum_j m_j W_ij, recomputed from the positions each step";
  template <class V>
  void visit(V&) {}
};

}  // namespace sph
