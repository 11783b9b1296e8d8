// The Tait equation of state (Monaghan 1994; Becker & Teschner 2007): its scene parameters. The
// compiled law is TaitEos (eos.h).
#pragma once

#include <string_view>

#include "server/engine/schema.h"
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

}  // namespace sph
