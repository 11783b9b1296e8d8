// Solid boundary particles (the walls' layers, obstacle shells): how they act on the fluid. The
// layers are sampled by compile_scene() (sampling.h); the pair terms are in density.cc and
// forces.cc.
#pragma once

#include <string_view>
#include <variant>

#include "server/engine/schema.h"
#include "server/engine/types.h"

namespace sph {

// How a solid particle's weight psi_b in the density sum is computed.
struct RestDensitySolids {
  static constexpr std::string_view kName = "rest_density";
  static constexpr std::string_view kDoc =
      "the lecture's padding: rest mass, density rho0, velocity 0";
  template <class V>
  void visit(V&) {}
};
struct AkinciSolids {
  static constexpr std::string_view kName = "akinci";
  static constexpr std::string_view kDoc =
      "Akinci et al. (2012): psi_b = rho0 / sum_k W_bk, for a single layer on the surface";
  template <class V>
  void visit(V&) {}
};

// What pressure a solid particle has in the fluid's momentum equation.
struct MirrorPressure {
  static constexpr std::string_view kName = "mirror";
  static constexpr std::string_view kDoc =
      "p_b = p_i: each solid particle mirrors the pressure of the fluid particle it acts on";
  template <class V>
  void visit(V&) {}
};
struct ExtrapolatedPressure {
  static constexpr std::string_view kName = "extrapolated";
  static constexpr std::string_view kDoc =
      "Adami, Hu & Adams (2012): p_b = (sum_f p_f W_bf + g . sum_f rho_f (x_b - x_f) W_bf) / "
      "sum_f W_bf, from the fluid around it with the hydrostatic term, rho_b from the equation "
      "of state; needs layers covering the support";
  template <class V>
  void visit(V&) {}
};

struct BoundaryParams {
  std::variant<RestDensitySolids, AkinciSolids> model;
  std::variant<MirrorPressure, ExtrapolatedPressure> pressure;
  // Layers behind each face and in obstacle shells; 0 = automatic: enough to cover the support
  // (ceil(h / spacing)) for rest_density, one for akinci.
  int layers = 0;
  bool no_slip = false;  // viscous coupling of fluid to solid particles (needs a viscosity term)

  template <class V>
  void visit(V& v) {
    v("model", &model, {.doc = "the solid particles' weight in the density sum"});
    v("pressure", &pressure, {.doc = "the solid particles' pressure in the momentum equation"});
    v("layers", &layers,
      {.range = schema::Range::closed(0, 16),
       .doc = "solid layers behind each wall face and in obstacle shells; 0 = enough to cover "
              "the support (rest_density), one (akinci)"});
    v("no_slip", &no_slip,
      {.doc = "viscous coupling of the fluid to solid particles (needs a viscosity)"});
  }
};

}  // namespace sph
