// The example scenes: the files of scenes/*.json, the one copy of each, embedded at build time.
// sphd's offline mode runs them by name; the tests and benchmarks start from them and change what
// they vary.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/engine/scene.h"

namespace sph::scenes {

// The example names (paths under scenes/ without ".json", e.g. "dam_break_2d",
// "benchmarks/dam_break_3d"), in a stable order.
std::vector<std::string> names();

// The example `name` as its file has it, or NOT_FOUND listing the names.
absl::StatusOr<Scene> by_name(const std::string& name);

// The example `name`; aborts naming it when there is none or its file does not parse (the
// files are checked by tests/client/scene_files_test.cc). For tests and benchmarks.
Scene example(const std::string& name);

// Variations the tests and benchmarks use, each the example of its name with these changes.
struct DamBreakOptions {
  Real spacing = 0.02;   // particle spacing, m
  Real sound_speed = 0;  // c0, m/s; 0 = the file's (10 sqrt(2 g H), H the column height)
  ViscosityChoice viscosity = ArtificialViscosityParams{.alpha = 0.02};
  WallsChoice walls = SolidParticleWallsParams{};
  bool probes = false;  // keep the file's probes
};

// dam_break_2d.json: Martin & Moyce (1952) geometry, column height twice its width, a 1 m x 2 m
// water column against the back wall of a 5 m x 3 m tank.
Scene dam_break_2d(const DamBreakOptions& options = {});

// dam_break_3d.json: a 1 x 2 x 1 m column at the back of a 4 x 2.5 x 1 m tank, with an obstacle
// box in the flow's way (removed when !with_obstacle).
Scene dam_break_3d(const DamBreakOptions& options = {}, bool with_obstacle = true);

// hydrostatic_tank.json (Adami, Hu & Adams 2012; PySPH hydrostatic_tank.py) at `spacing`,
// without its probes: a 2 x 1 m tank, water depth 0.9 m, |g| = 1 m/s^2, started at hydrostatic
// equilibrium.
Scene hydrostatic_tank_2d(Real spacing = 0.02);

// lecture_demo.json: the lecture's demo, two blocks of water thrown into a 10.24 m square box.
Scene lecture_demo();

// benchmarks/dam_break_{2d,3d}.json, SPlisHSPlasH's WCSPH comparison scenes, at particle radius
// r (spacing 2r, support 4r) and laminar viscosity nu (0 = none).
Scene benchmark_dam_break_2d(Real r, Real nu = 0.01);
Scene benchmark_dam_break_3d(Real r, Real nu = 0.01);

// `scene` with reflecting walls and its domain grown `factor` times from its lower corner (the
// fluid stays where it was): at factor 1000 a small body of water in a huge, empty domain, whose
// neighbour grid is sparse (neighbor_grid.h); at factor 1 the same water in its own box.
Scene in_large_domain(Scene scene, Real factor);

}  // namespace sph::scenes
