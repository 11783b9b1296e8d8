// The lecture's linear equation of state: the scene's parameters and the compiled law.
#pragma once

#include <algorithm>
#include <cmath>
#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/terms/term_set.h"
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

// The lecture's linear law: p = k (rho - rho0); c0 = sqrt(k).
struct LinearEos {
  using Params = LinearEosParams;
  static LinearEos compile(const Params& p, const TermContext& c) {
    return {c.rho0, p.stiffness, c.clamp_negative_pressure};
  }
  Real rho0 = 1000;  // kg/m^3
  Real k = 0;        // Pa m^3/kg
  bool clamp = true;
  Real pressure(Real rho) const {
    const Real p = k * (rho - rho0);
    return clamp ? std::max<Real>(0, p) : p;
  }
  Real sound_speed() const { return std::sqrt(k); }
  Real density(Real p) const { return rho0 + p / k; }
};

}  // namespace sph
