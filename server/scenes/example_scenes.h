// Example scenes built in code: used by sphd's offline mode, the tests and the benchmark.
//
// Each function returns a Scene ready for compile_scene(); the parameters scale resolution or
// switch options without changing the physical set-up.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/engine/scene.h"

namespace sph::scenes {

// The lecture's demo (taichi_sph): two blocks of water thrown with initial velocities into a
// 10.24 m square box, Tait with c0 = 200 m/s (the seed's B = 5e4 Pa is Mach 1 for these
// throws), gamma = 7, nu = 0.05, reflecting walls. 2700 particles.
Scene lecture_demo();

struct DamBreakOptions {
  Real spacing = 0.02;   // particle spacing, m
  Real sound_speed = 0;  // c0, m/s; 0 = 10 sqrt(2 g H), H the column height
  ViscosityKind viscosity = ViscosityKind::kArtificial;
  Real viscosity_value = 0.02;  // alpha for kArtificial, nu (m^2/s) for kLaminar
  WallKind walls = WallKind::kSolidParticles;
};

// Martin & Moyce (1952) geometry, column height twice its width: a 1 m x 2 m water column
// against the back wall of a 5 m x 3 m tank.
Scene dam_break_2d(const DamBreakOptions& options = {});

// 3D dam break: a 1 x 2 x 1 m column at the back of a 4 x 2.5 x 1 m tank, with an obstacle box
// in the flow's way when `with_obstacle`.
Scene dam_break_3d(const DamBreakOptions& options = {}, bool with_obstacle = true);

// Hydrostatic tank (Adami, Hu & Adams 2012; PySPH hydrostatic_tank.py): 2 x 1 m tank, water
// depth 0.9 m, |g| = 1 m/s^2, rho0 = 1000, c0 = 10 sqrt(g H), gamma = 1, alpha = 0.25,
// started at hydrostatic equilibrium (PySPH ramps gravity over 1 s instead).
Scene hydrostatic_tank_2d(Real spacing = 0.02);

// The benchmark scenes of SPlisHSPlasH's WCSPH comparison: spacing 2r, support 4r, Tait
// stiffness 5e4 with gamma 7, laminar nu = 0.01 (0 = none), solid particles on the tank walls.
// 2D: tank 4 x 4 m with a 1.5 x 1.5 m water block in a corner.
// 3D: tank 4 x 3 x 1.5 m with a 1 x 1 x 1 m water block in a corner.
Scene benchmark_dam_break_2d(Real r, Real nu = 0.01);
Scene benchmark_dam_break_3d(Real r, Real nu = 0.01);

// Names accepted by by_name(), in a stable order.
std::vector<std::string> names();

// An example by name with its default parameters, or NOT_FOUND listing the names.
absl::StatusOr<Scene> by_name(const std::string& name);

}  // namespace sph::scenes
