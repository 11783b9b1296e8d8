// What the domain's non-periodic faces are: the scene's choice and the compiled walls.
// Solid-particle walls are layers of solid particles behind each face (sampled by
// compile_scene(), acting on the fluid as BoundaryParams says); reflecting walls apply the
// lecture's rule to each particle in integrate().
#pragma once

#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/terms/term_set.h"
#include "server/engine/types.h"

namespace sph {

struct SolidParticleWallsParams {
  static constexpr std::string_view kName = "solid_particles";
  static constexpr std::string_view kDoc =
      "layers of static solid particles behind each face (see boundary)";
  template <class V>
  void visit(V&) {}
};

struct ReflectWallsParams {
  static constexpr std::string_view kName = "reflect";
  static constexpr std::string_view kDoc =
      "the lecture's rule: clamp to the face, reflect and damp the normal velocity";
  Real damping = 0.3;  // fraction of the normal speed kept after a bounce

  template <class V>
  void visit(V& v) {
    v("damping", &damping,
      {.range = schema::Range::closed(0, 1),
       .doc = "fraction of the normal speed kept after a bounce"});
  }
};

struct SolidParticleWalls {
  using Params = SolidParticleWallsParams;
  static SolidParticleWalls compile(const Params&, const TermContext&) { return {}; }
};

struct ReflectWalls {
  using Params = ReflectWallsParams;
  Real keep = 0.3;  // fraction of the normal speed kept after a bounce

  static ReflectWalls compile(const Params& p, const TermContext&) { return {p.damping}; }
  // The lecture's rule along one wall axis: a particle closer than `pad` to a face is put back
  // to that distance, and its velocity towards the face reversed and scaled by `keep`.
  void apply(Real lo, Real hi, Real pad, Real* x, Real* v) const {
    if (*x < lo + pad) {
      *x = lo + pad;
      if (*v < 0) *v *= -keep;
    } else if (*x > hi - pad) {
      *x = hi - pad;
      if (*v > 0) *v *= -keep;
    }
  }
};

}  // namespace sph
