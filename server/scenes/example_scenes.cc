#include "server/scenes/example_scenes.h"

#include <cstdio>
#include <cstdlib>

#include "absl/status/status.h"
#include "absl/strings/str_join.h"
#include "server/convert/convert.h"
#include "server/scenes/embedded_scenes.h"

namespace sph::scenes {
namespace {

Scene with_options(Scene s, const DamBreakOptions& o) {
  s.particle_spacing = o.spacing;
  if (o.sound_speed > 0) std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = o.sound_speed;
  s.fluid.viscosity = o.viscosity;
  s.walls = o.walls;
  if (!o.probes) {
    s.probes.clear();
    s.probe_every_steps = 1;
  }
  return s;
}

Scene benchmark(const std::string& name, Real r, Real nu) {
  Scene s = example(name);
  s.particle_spacing = 2 * r;
  if (nu > 0) {
    s.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = nu};
  } else {
    s.fluid.viscosity = NoViscosityParams{};
  }
  return s;
}

}  // namespace

std::vector<std::string> names() {
  std::vector<std::string> out;
  for (const EmbeddedScene& e : embedded_scenes()) out.emplace_back(e.name);
  return out;
}

absl::StatusOr<Scene> by_name(const std::string& name) {
  for (const EmbeddedScene& e : embedded_scenes()) {
    if (e.name != name) continue;
    absl::StatusOr<Scene> s = convert::scene_from_json(std::string(e.json));
    if (!s.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("scenes/", name, ".json: ", s.status().message()));
    }
    return s;
  }
  return absl::NotFoundError("unknown example scene '" + name +
                             "'; known: " + absl::StrJoin(names(), ", "));
}

Scene example(const std::string& name) {
  absl::StatusOr<Scene> s = by_name(name);
  if (!s.ok()) {
    std::fprintf(stderr, "example scene: %s\n", std::string(s.status().message()).c_str());
    std::abort();
  }
  return *std::move(s);
}

Scene dam_break_2d(const DamBreakOptions& o) { return with_options(example("dam_break_2d"), o); }

Scene dam_break_3d(const DamBreakOptions& o, bool with_obstacle) {
  Scene s = with_options(example("dam_break_3d"), o);
  if (!with_obstacle) s.obstacles.clear();
  return s;
}

Scene hydrostatic_tank_2d(Real spacing) {
  Scene s = example("hydrostatic_tank");
  s.particle_spacing = spacing;
  s.probes.clear();
  s.probe_every_steps = 1;
  return s;
}

Scene lecture_demo() { return example("lecture_demo"); }

Scene benchmark_dam_break_2d(Real r, Real nu) { return benchmark("benchmarks/dam_break_2d", r, nu); }
Scene benchmark_dam_break_3d(Real r, Real nu) { return benchmark("benchmarks/dam_break_3d", r, nu); }

Scene in_large_domain(Scene s, Real factor) {
  s.walls = ReflectWallsParams{};
  for (int d = 0; d < s.dimension; ++d) {
    s.domain.hi[d] = s.domain.lo[d] + factor * (s.domain.hi[d] - s.domain.lo[d]);
  }
  return s;
}

}  // namespace sph::scenes
