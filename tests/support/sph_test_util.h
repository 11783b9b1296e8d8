// Helpers shared by the engine's physics tests.
#pragma once

#include <gtest/gtest.h>

#include <cmath>

#include "server/engine/compile_scene.h"
#include "server/engine/terms/term_sets.h"
#include "server/engine/state.h"
#include "server/engine/step.h"

namespace sph::testing {

// A box-shaped fluid block.
inline FluidBlock box_block(const Vec3& lo, const Vec3& hi) {
  FluidBlock b;
  b.shape = BoxShape{lo, hi};
  return b;
}
// The scene's Tait law, its time-step criteria (both the defaults' kind).
inline TaitParams& tait(Scene& s) { return std::get<TaitParams>(s.fluid.equation_of_state); }
inline AdaptiveTimeStep& adaptive(Scene& s) { return std::get<AdaptiveTimeStep>(s.time_step); }

// Compiles a scene that must be valid; fails the test otherwise.
template <int Dim>
ModelPtr<Dim> compile_or_die(const Scene& scene) {
  auto model = compile_scene_as<Dim>(scene);
  EXPECT_TRUE(model.ok()) << model.status();
  if (!model.ok()) std::abort();
  return *model;
}

// Shepard-normalised SPH interpolation of the pressure at a point:
//   p(x) = sum_j (m_j/rho_j) p_j W(x - x_j) / sum_j (m_j/rho_j) W(x - x_j)
// over the fluid particles (brute force; for probes in tests).
template <int Dim>
Real interpolate_pressure(const Model<Dim>& model, const State<Dim>& s, const Vec<Dim>& at) {
  return std::visit(
      [&](const auto& kernel) {
        Real num = 0, den = 0;
        for (size_t j = 0; j < s.num_fluid(); ++j) {
          const Real w = kernel.W((at - s.x[j]).norm());
          if (w == 0) continue;
          const Real vol = s.m[j] / s.rho[j];
          num += vol * s.p[j] * w;
          den += vol * w;
        }
        return den > 0 ? num / den : Real(0);
      },
      model.kernel);
}

template <int Dim>
Vec<Dim> total_momentum(const State<Dim>& s) {
  Vec<Dim> P = Vec<Dim>::Zero();
  for (size_t i = 0; i < s.num_fluid(); ++i) P += s.m[i] * s.v[i];
  return P;
}

}  // namespace sph::testing
