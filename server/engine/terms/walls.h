// What the domain's non-periodic faces are: the scene's choice. Solid-particle walls are layers
// of solid particles behind each face (sampled by compile_scene(), acting as BoundaryParams
// says); reflecting walls apply the lecture's rule in integrate().
#pragma once

#include <string_view>

#include "server/engine/schema.h"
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

}  // namespace sph
