// Monaghan's (1992) artificial viscosity: its scene parameters. The compiled term is
// ArtificialViscosity (viscosity.h).
#pragma once

#include <string_view>

#include "server/engine/schema.h"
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

}  // namespace sph
