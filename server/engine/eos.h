// Equations of state p(rho) for weakly compressible SPH.
#pragma once

#include <algorithm>
#include <cmath>
#include <variant>

#include "server/engine/types.h"

namespace sph {

// Tait (Monaghan 1994; Becker & Teschner 2007): p = B ((rho/rho0)^gamma - 1).
// The speed of sound at rest is c0 = sqrt(B gamma / rho0).
struct TaitEos {
  Real rho0 = 1000;   // rest density, kg/m^3
  Real B = 0;         // stiffness, Pa
  Real gamma = 7;     // exponent
  bool clamp = true;  // p = max(0, p) (the lecture's free-surface fix)
  Real pressure(Real rho) const {
    const Real ratio = rho / rho0;
    // Integer exponents (the common 1 and 7) avoid pow().
    Real pw;
    if (gamma == 7) {
      const Real r2 = ratio * ratio, r3 = r2 * ratio;
      pw = r3 * r3 * ratio;
    } else if (gamma == 1) {
      pw = ratio;
    } else {
      pw = std::pow(ratio, gamma);
    }
    const Real p = B * (pw - 1);
    return clamp ? std::max<Real>(0, p) : p;
  }
  Real sound_speed() const { return std::sqrt(B * gamma / rho0); }
  // The inverse without the clamp: the density at which the law gives pressure p.
  Real density(Real p) const { return rho0 * std::pow(std::max<Real>(0, 1 + p / B), 1 / gamma); }
};

// The lecture's linear law: p = k (rho - rho0); c0 = sqrt(k).
struct LinearEos {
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

using Eos = std::variant<TaitEos, LinearEos>;

inline Real density_at_pressure(const Eos& eos, Real p) {
  return std::visit([p](const auto& e) { return e.density(p); }, eos);
}

inline Real sound_speed(const Eos& eos) {
  return std::visit([](const auto& e) { return e.sound_speed(); }, eos);
}

}  // namespace sph
