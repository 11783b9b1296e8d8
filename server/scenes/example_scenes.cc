#include "server/scenes/example_scenes.h"

#include <cmath>

#include "absl/status/status.h"
#include "absl/strings/str_join.h"

namespace sph::scenes {
namespace {

FluidBlock box_block(Vec3 lo, Vec3 hi, Vec3 velocity = {}) {
  FluidBlock b;
  b.shape = FluidShape::kBox;
  b.box = {lo, hi};
  b.velocity = velocity;
  return b;
}

void set_viscosity(const DamBreakOptions& o, FluidParams* f) {
  f->viscosity = o.viscosity;
  if (o.viscosity == ViscosityKind::kArtificial) f->alpha = o.viscosity_value;
  if (o.viscosity == ViscosityKind::kLaminar) f->kinematic_viscosity = o.viscosity_value;
}

}  // namespace

Scene lecture_demo() {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {10.24, 10.24, 0}};
  s.particle_spacing = 0.1;  // particle radius 0.05
  s.support_factor = 2.0;    // support radius 4 r
  s.gravity = {0, -9.8, 0};
  s.fluid.rest_density = 1000;
  s.fluid.eos = EosKind::kTait;
  // The seed's B = 5e4 Pa (c0 = 18.7 m/s) is too soft for blocks thrown at 20 m/s (Mach 1, 50 %
  // compression on impact); c0 = 10 x the throw speed gives the seed's own dt = 2e-4 s.
  s.fluid.sound_speed = 200;
  s.fluid.gamma = 7;
  s.fluid.viscosity = ViscosityKind::kLaminar;
  s.fluid.kinematic_viscosity = 0.05;
  s.boundary.walls = WallKind::kReflect;
  s.boundary.reflect_damping = 0.3;
  s.fluid_blocks.push_back(box_block({6, 2, 0}, {9, 7, 0}, {-5, -10, 0}));
  s.fluid_blocks.push_back(box_block({3, 1, 0}, {5, 7, 0}, {0, -20, 0}));
  return s;
}

Scene dam_break_2d(const DamBreakOptions& o) {
  Scene s;
  s.dimension = 2;
  const Real H = 2.0, g = 9.81;
  s.domain = {{0, 0, 0}, {5, 3, 0}};
  s.particle_spacing = o.spacing;
  s.gravity = {0, -g, 0};
  s.fluid.sound_speed = o.sound_speed > 0 ? o.sound_speed : 10 * std::sqrt(2 * g * H);
  set_viscosity(o, &s.fluid);
  s.boundary.walls = o.walls;
  s.fluid_blocks.push_back(box_block({0, 0, 0}, {1, H, 0}));
  return s;
}

Scene dam_break_3d(const DamBreakOptions& o, bool with_obstacle) {
  Scene s;
  s.dimension = 3;
  const Real H = 2.0, g = 9.81;
  s.domain = {{0, 0, 0}, {4, 2.5, 1}};
  s.particle_spacing = o.spacing;
  s.gravity = {0, -g, 0};
  s.fluid.sound_speed = o.sound_speed > 0 ? o.sound_speed : 10 * std::sqrt(2 * g * H);
  set_viscosity(o, &s.fluid);
  s.boundary.walls = o.walls;
  s.fluid_blocks.push_back(box_block({0, 0, 0}, {1, H, 1}));
  if (with_obstacle) s.obstacles.push_back({{{2.4, 0, 0.35}, {2.7, 0.4, 0.65}}});
  return s;
}

Scene hydrostatic_tank_2d(Real spacing) {
  Scene s;
  s.dimension = 2;
  const Real H = 0.9, g = 1.0;
  s.domain = {{0, 0, 0}, {2, 1, 0}};
  s.particle_spacing = spacing;
  s.support_factor = 2.0;
  s.gravity = {0, -g, 0};
  s.fluid.rest_density = 1000;
  s.fluid.gamma = 1;
  s.fluid.sound_speed = 10 * std::sqrt(g * H);
  s.fluid.viscosity = ViscosityKind::kArtificial;
  s.fluid.alpha = 0.25;
  s.fluid_blocks.push_back(box_block({0, 0, 0}, {2, H, 0}));
  s.fluid_blocks.back().hydrostatic = true;
  return s;
}

namespace {
Scene benchmark_common(int dim, Real r, Real nu) {
  Scene s;
  s.dimension = dim;
  s.particle_spacing = 2 * r;
  s.support_factor = 2.0;
  s.gravity = {0, -9.81, 0};
  s.fluid.tait_stiffness = 5e4;
  s.fluid.gamma = 7;
  if (nu > 0) {
    s.fluid.viscosity = ViscosityKind::kLaminar;
    s.fluid.kinematic_viscosity = nu;
  }
  s.boundary.walls = WallKind::kSolidParticles;
  s.boundary.solid_model = SolidModel::kAkinci;
  return s;
}
}  // namespace

Scene benchmark_dam_break_2d(Real r, Real nu) {
  Scene s = benchmark_common(2, r, nu);
  s.domain = {{0, 0, 0}, {4, 4, 0}};
  s.fluid_blocks.push_back(box_block({0, 0, 0}, {1.5, 1.5, 0}));
  return s;
}

Scene benchmark_dam_break_3d(Real r, Real nu) {
  Scene s = benchmark_common(3, r, nu);
  s.domain = {{0, 0, 0}, {4, 3, 1.5}};
  s.fluid_blocks.push_back(box_block({0, 0, 0}, {1, 1, 1}));
  return s;
}

std::vector<std::string> names() {
  return {"lecture_demo", "dam_break_2d", "dam_break_3d", "hydrostatic_tank_2d"};
}

absl::StatusOr<Scene> by_name(const std::string& name) {
  if (name == "lecture_demo") return lecture_demo();
  if (name == "dam_break_2d") return dam_break_2d();
  if (name == "dam_break_3d") return dam_break_3d({.spacing = 0.05});
  if (name == "hydrostatic_tank_2d") return hydrostatic_tank_2d();
  return absl::NotFoundError("unknown example scene '" + name +
                             "'; known: " + absl::StrJoin(names(), ", "));
}

}  // namespace sph::scenes
