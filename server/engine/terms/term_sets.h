// The physics terms the engine has, kind by kind (term_set.h says what a term is). The order of
// each list is the order of its scene choice's alternatives; the first is the scene's default.
// Adding a term of an existing kind: its header in terms/, its name in the list here, and the
// alternative in proto/sph/v1/scene.proto (check_schema() in tests/convert finds a mismatch).
#pragma once

#include <variant>

#include "server/engine/terms/artificial_viscosity.h"
#include "server/engine/terms/continuity_density.h"
#include "server/engine/terms/cubic_spline.h"
#include "server/engine/terms/laminar_viscosity.h"
#include "server/engine/terms/linear_eos.h"
#include "server/engine/terms/no_viscosity.h"
#include "server/engine/terms/particle_shifting.h"
#include "server/engine/terms/solid_boundary.h"
#include "server/engine/terms/summation_density.h"
#include "server/engine/terms/tait_eos.h"
#include "server/engine/terms/term_set.h"
#include "server/engine/terms/walls.h"
#include "server/engine/terms/wendland_c2.h"
#include "server/engine/terms/wendland_c4.h"

namespace sph {

// The smoothing kernel, of compact support h.
using KernelTerms = DimTermSet<CubicSpline, WendlandC2, WendlandC4>;
// The equation of state p(rho).
using EosTerms = TermSet<TaitEos, LinearEos>;
// The viscosity term of the momentum equation.
using ViscosityTerms = TermSet<NoViscosity, LaminarViscosity, ArtificialViscosity>;
// How the fluid density is obtained.
using DensityTerms = TermSet<SummationDensity, ContinuityDensity>;
// What the domain's non-periodic faces are.
using WallTerms = TermSet<SolidParticleWalls, ReflectWalls>;

template <int Dim>
using Kernel = KernelTerms::Compiled<Dim>;
using Eos = EosTerms::Compiled;
using Viscosity = ViscosityTerms::Compiled;
using DensityMethod = DensityTerms::Compiled;
using Walls = WallTerms::Compiled;

// The law's speed of sound at rest, m/s, and its inverse without the clamp: the density at which
// it gives pressure p, kg/m^d.
inline Real sound_speed(const Eos& eos) {
  return std::visit([](const auto& e) { return e.sound_speed(); }, eos);
}
inline Real density_at_pressure(const Eos& eos, Real p) {
  return std::visit([p](const auto& e) { return e.density(p); }, eos);
}

}  // namespace sph
