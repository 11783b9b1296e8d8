// The lecture's laminar viscosity nu laplacian(v) in Monaghan's (2005) pairwise form: its scene
// parameters. The compiled term is LaminarViscosity (viscosity.h).
#pragma once

#include <string_view>

#include "server/engine/schema.h"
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

}  // namespace sph
