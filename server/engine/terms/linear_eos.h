// The lecture's linear equation of state: its scene parameters. The compiled law is LinearEos
// (eos.h).
#pragma once

#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/types.h"

namespace sph {

struct LinearEosParams {
  static constexpr std::string_view kName = "linear";
  static constexpr std::string_view kDoc = "p = k (rho - rho0), the lecture's; c0 = sqrt(k)";
  Real stiffness = 0;  // k

  template <class V>
  void visit(V& v) {
    v("stiffness", &stiffness,
      {.unit = "Pa m^3/kg", .range = schema::Range::positive(), .doc = "k", .required = true});
  }
};

}  // namespace sph
