// The Tait equation of state (Monaghan 1994; Becker & Teschner 2007): the scene's parameters and
// the compiled law.
#pragma once

#include <algorithm>
#include <cmath>
#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/terms/term_set.h"
#include "server/engine/types.h"
#include "server/engine/validate.h"

namespace sph {

struct TaitParams {
  static constexpr std::string_view kName = "tait";
  static constexpr std::string_view kDoc = "p = B ((rho/rho0)^gamma - 1)";
  Real gamma = 7;
  Real stiffness = 0;    // B; 0 = from sound_speed
  Real sound_speed = 0;  // c0; 0 = from stiffness

  template <class V>
  void visit(V& v) {
    v("gamma", &gamma, {.range = schema::Range::closed(1, 10), .doc = "the exponent"});
    v("stiffness", &stiffness,
      {.unit = "Pa",
       .range = schema::Range::non_negative(),
       .doc = "B; give it or sound_speed (B = rho0 c0^2 / gamma)"});
    v("sound_speed", &sound_speed,
      {.unit = "m/s", .range = schema::Range::non_negative(), .doc = "c0 at rest"});
  }
  void check(Checker* c) const {
    if (stiffness > 0 && sound_speed > 0) {
      c->fail("sound_speed", "give either sound_speed or stiffness, not both");
    } else if (!(stiffness > 0) && !(sound_speed > 0)) {
      c->fail("sound_speed", "the Tait equation of state needs sound_speed > 0 or stiffness > 0");
    }
  }
};

// Tait (Monaghan 1994; Becker & Teschner 2007): p = B ((rho/rho0)^gamma - 1).
// The speed of sound at rest is c0 = sqrt(B gamma / rho0).
struct TaitEos {
  using Params = TaitParams;
  // B = rho0 c0^2 / gamma when the scene gives the sound speed.
  static TaitEos compile(const Params& p, const TermContext& c) {
    TaitEos e{c.rho0, p.stiffness, p.gamma, c.clamp_negative_pressure};
    if (e.B == 0) e.B = c.rho0 * p.sound_speed * p.sound_speed / p.gamma;
    return e;
  }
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

}  // namespace sph
