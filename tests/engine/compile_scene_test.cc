// compile_scene(): every kind of invalid scene is refused with INVALID_ARGUMENT (or
// RESOURCE_EXHAUSTED for the size limits) and a message that starts with the offending field's
// path; a valid scene compiles into a model whose particles, masses, support radius and solid
// weights follow from the scene's definition.

#include "server/engine/compile_scene.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <set>
#include <string>
#include <tuple>
#include <variant>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "server/engine/terms/term_sets.h"
#include "server/engine/model.h"
#include "server/engine/scene.h"

namespace sph {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// A small valid 2D scene: the unit box, spacing 0.05, fluid in [0, 0.5]^2.
Scene BaseScene() {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {1, 1, 0}};
  s.particle_spacing = 0.05;
  s.fluid.equation_of_state = TaitParams{.sound_speed = 20};
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {0.5, 0.5, 0}};
  s.fluid_blocks.push_back(b);
  return s;
}

// The parts of a scene the cases change.
TaitParams& Tait(Scene& s) { return std::get<TaitParams>(s.fluid.equation_of_state); }
AdaptiveTimeStep& Adaptive(Scene& s) { return std::get<AdaptiveTimeStep>(s.time_step); }
BoxShape& BlockBox(Scene& s, size_t i = 0) { return std::get<BoxShape>(s.fluid_blocks[i].shape); }

Scene BaseScene3D() {
  Scene s = BaseScene();
  s.dimension = 3;
  s.domain.hi.z = 1;
  BlockBox(s).hi.z = 0.5;
  return s;
}

FluidBlock Sphere(Vec3 center, double radius) {
  FluidBlock b;
  b.shape = SphereShape{center, radius};
  return b;
}

template <int D>
ModelPtr<D> CompileOrDie(const Scene& s) {
  auto m = compile_scene_as<D>(s);
  EXPECT_TRUE(m.ok()) << m.status();
  return m.ok() ? *m : nullptr;
}

// Summation density sum_j m_j W(x_i - x_j) over the model's fluid particles, by brute force.
template <int D>
double FluidDensityAt(const Model<D>& m, const Vec<D>& xi) {
  return std::visit(
      [&](const auto& w) {
        double rho = 0;
        for (size_t j = 0; j < m.num_fluid(); ++j) rho += m.m0[j] * w.W((xi - m.x0[j]).norm());
        return rho;
      },
      m.kernel);
}

// The fluid particle nearest to p.
template <int D>
size_t NearestFluid(const Model<D>& m, const Vec<D>& p) {
  size_t best = 0;
  for (size_t i = 1; i < m.num_fluid(); ++i) {
    if ((m.x0[i] - p).norm() < (m.x0[best] - p).norm()) best = i;
  }
  return best;
}

// ---- Rejected scenes ----

struct BadCase {
  std::string name;
  std::function<void(Scene&)> mutate;
  absl::StatusCode code;
  std::string path;      // the message must start with "<path>: "
  std::string contains;  // and contain this (the received value, a limit's name), if not empty
  CompileOptions options = {};
};

std::vector<BadCase> BadCases() {
  using C = absl::StatusCode;
  const C kInvalid = C::kInvalidArgument;
  std::vector<BadCase> v = {
      // Dimension and geometry.
      {"dimension_1", [](Scene& s) { s.dimension = 1; }, kInvalid, "dimension", "got 1"},
      {"dimension_4", [](Scene& s) { s.dimension = 4; }, kInvalid, "dimension", "got 4"},
      {"domain_hi_below_lo", [](Scene& s) { s.domain.hi.x = -1; }, kInvalid, "domain", "-1"},
      {"domain_empty_y", [](Scene& s) { s.domain.hi.y = 0; }, kInvalid, "domain", ""},
      {"domain_nan", [](Scene& s) { s.domain.lo.y = kNaN; }, kInvalid, "domain.lo.y", "nan"},
      {"domain_z_in_2d", [](Scene& s) { s.domain.hi.z = 1; }, kInvalid, "domain.hi.z", "got 1"},
      {"domain_thinner_than_spacing",
       [](Scene& s) {
         s.domain.hi.y = 0.04;
         BlockBox(s).hi.y = 0.04;
       },
       kInvalid, "domain", "0.04"},
      {"particle_spacing_zero", [](Scene& s) { s.particle_spacing = 0; }, kInvalid,
       "particle_spacing", "got 0"},
      {"particle_spacing_negative", [](Scene& s) { s.particle_spacing = -0.01; }, kInvalid,
       "particle_spacing", "got -0.01"},
      {"particle_spacing_nan", [](Scene& s) { s.particle_spacing = kNaN; }, kInvalid,
       "particle_spacing", ""},
      {"particle_spacing_inf", [](Scene& s) { s.particle_spacing = kInf; }, kInvalid,
       "particle_spacing", ""},
      {"support_factor_low", [](Scene& s) { s.support_factor = 1.1; }, kInvalid, "support_factor",
       "got 1.1"},
      {"support_factor_high", [](Scene& s) { s.support_factor = 4.5; }, kInvalid, "support_factor",
       "got 4.5"},
      {"support_factor_nan", [](Scene& s) { s.support_factor = kNaN; }, kInvalid, "support_factor",
       ""},
      {"gravity_z_in_2d", [](Scene& s) { s.gravity.z = -9.81; }, kInvalid, "gravity.z",
       "got -9.81"},
      {"gravity_x_nan", [](Scene& s) { s.gravity.x = kNaN; }, kInvalid, "gravity.x", ""},
      {"gravity_y_inf", [](Scene& s) { s.gravity.y = -kInf; }, kInvalid, "gravity.y", ""},
      // Found by checkpoint_fuzzer: |g| overflowed, "up" became 0 and a probe's cells NaN.
      {"gravity_huge", [](Scene& s) { s.gravity.y = -1e300; }, kInvalid, "gravity.y",
       "within +-1e+06"},
      {"gravity_ramp_negative", [](Scene& s) { s.gravity_ramp_time = -1; }, kInvalid,
       "gravity_ramp_time", "got -1"},
      {"periodic_z_in_2d", [](Scene& s) { s.periodic[2] = true; }, kInvalid, "periodic[2]", ""},
      // Fluid.
      {"rest_density_zero", [](Scene& s) { s.fluid.rest_density = 0; }, kInvalid,
       "fluid.rest_density", "got 0"},
      {"rest_density_negative", [](Scene& s) { s.fluid.rest_density = -1000; }, kInvalid,
       "fluid.rest_density", "got -1000"},
      {"rest_density_nan", [](Scene& s) { s.fluid.rest_density = kNaN; }, kInvalid,
       "fluid.rest_density", ""},
      // Found by scene_proto_fuzzer: rho0^2 overflowed and a density of inf reached a frame.
      {"rest_density_huge", [](Scene& s) { s.fluid.rest_density = 4.37e245; }, kInvalid,
       "fluid.rest_density", "got 4.37e+245"},
      {"rest_density_past_the_bound", [](Scene& s) { s.fluid.rest_density = 1.01e6; }, kInvalid,
       "fluid.rest_density", "[0.001, 1e+06]"},
      {"rest_density_tiny", [](Scene& s) { s.fluid.rest_density = 1e-4; }, kInvalid,
       "fluid.rest_density", "got 0.0001"},
      {"gamma_low", [](Scene& s) { Tait(s).gamma = 0.5; }, kInvalid,
       "fluid.equation_of_state.tait.gamma", "got 0.5"},
      {"gamma_high", [](Scene& s) { Tait(s).gamma = 11; }, kInvalid,
       "fluid.equation_of_state.tait.gamma", "got 11"},
      {"sound_speed_and_stiffness", [](Scene& s) { Tait(s).stiffness = 1e5; }, kInvalid,
       "fluid.equation_of_state.tait.sound_speed", "not both"},
      {"neither_sound_speed_nor_stiffness", [](Scene& s) { Tait(s).sound_speed = 0; }, kInvalid,
       "fluid.equation_of_state.tait.sound_speed", ""},
      {"sound_speed_negative", [](Scene& s) { Tait(s).sound_speed = -20; }, kInvalid,
       "fluid.equation_of_state.tait.sound_speed", "got -20"},
      {"tait_stiffness_negative",
       [](Scene& s) {
         Tait(s).sound_speed = 0;
         Tait(s).stiffness = -1;
       },
       kInvalid, "fluid.equation_of_state.tait.stiffness", "got -1"},
      {"sound_speed_past_the_bound", [](Scene& s) { Tait(s).sound_speed = 2e6; }, kInvalid,
       "fluid.equation_of_state.tait.sound_speed", "at most 1e+06"},
      {"linear_eos_without_stiffness",
       [](Scene& s) { s.fluid.equation_of_state = LinearEosParams{}; }, kInvalid,
       "fluid.equation_of_state.linear.stiffness", "got 0"},
      {"linear_eos_stiffness_nan",
       [](Scene& s) { s.fluid.equation_of_state = LinearEosParams{.stiffness = kNaN}; }, kInvalid,
       "fluid.equation_of_state.linear.stiffness", ""},
      {"laminar_viscosity_zero", [](Scene& s) { s.fluid.viscosity = LaminarViscosityParams{}; },
       kInvalid, "fluid.viscosity.laminar.kinematic_viscosity", "got 0"},
      {"laminar_viscosity_negative",
       [](Scene& s) { s.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = -0.01}; },
       kInvalid, "fluid.viscosity.laminar.kinematic_viscosity", "got -0.01"},
      {"artificial_without_coefficients",
       [](Scene& s) { s.fluid.viscosity = ArtificialViscosityParams{}; }, kInvalid,
       "fluid.viscosity.artificial.alpha", ""},
      {"artificial_alpha_high",
       [](Scene& s) { s.fluid.viscosity = ArtificialViscosityParams{.alpha = 11}; }, kInvalid,
       "fluid.viscosity.artificial.alpha", "got 11"},
      {"artificial_beta_negative",
       [](Scene& s) { s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.1, .beta = -1}; },
       kInvalid, "fluid.viscosity.artificial.beta", "got -1"},
      {"density_diffusion_negative",
       [](Scene& s) { s.fluid.density = ContinuityDensityParams{.diffusion = -0.1}; }, kInvalid,
       "fluid.density.continuity.diffusion", "got -0.1"},
      {"density_diffusion_above_one",
       [](Scene& s) { s.fluid.density = ContinuityDensityParams{.diffusion = 2}; }, kInvalid,
       "fluid.density.continuity.diffusion", "got 2"},
      {"shifting_coefficient_zero",
       [](Scene& s) { s.fluid.shifting = ParticleShiftingParams{.coefficient = 0}; }, kInvalid,
       "fluid.shifting.coefficient", "got 0"},
      {"shifting_coefficient_high",
       [](Scene& s) { s.fluid.shifting = ParticleShiftingParams{.coefficient = 11}; }, kInvalid,
       "fluid.shifting.coefficient", "got 11"},
      // Time stepping.
      {"fixed_dt_zero", [](Scene& s) { s.time_step = FixedTimeStep{}; }, kInvalid,
       "time_step.fixed.dt", "got 0"},
      {"fixed_dt_nan", [](Scene& s) { s.time_step = FixedTimeStep{.dt = kNaN}; }, kInvalid,
       "time_step.fixed.dt", ""},
      {"adaptive_dt_max_negative", [](Scene& s) { Adaptive(s).dt_max = -1e-4; }, kInvalid,
       "time_step.adaptive.dt_max", "got -0.0001"},
      {"cfl_zero", [](Scene& s) { Adaptive(s).cfl = 0; }, kInvalid, "time_step.adaptive.cfl",
       "got 0"},
      {"cfl_above_one", [](Scene& s) { Adaptive(s).cfl = 1.5; }, kInvalid,
       "time_step.adaptive.cfl", "got 1.5"},
      {"cfl_nan", [](Scene& s) { Adaptive(s).cfl = kNaN; }, kInvalid, "time_step.adaptive.cfl",
       ""},
      {"force_factor_zero", [](Scene& s) { Adaptive(s).force_factor = 0; }, kInvalid,
       "time_step.adaptive.force_factor", ""},
      {"viscous_factor_high", [](Scene& s) { Adaptive(s).viscous_factor = 2; }, kInvalid,
       "time_step.adaptive.viscous_factor", "got 2"},
      {"dt_min_negative", [](Scene& s) { Adaptive(s).dt_min = -1; }, kInvalid,
       "time_step.adaptive.dt_min", "got -1"},
      {"dt_min_above_dt_max",
       [](Scene& s) {
         Adaptive(s).dt_max = 1e-4;
         Adaptive(s).dt_min = 1e-3;
       },
       kInvalid, "time_step.adaptive.dt_min", "0.001"},
      // Boundaries and monitor.
      {"layers_negative", [](Scene& s) { s.boundary.layers = -1; }, kInvalid, "boundary.layers",
       "got -1"},
      {"layers_too_many", [](Scene& s) { s.boundary.layers = 17; }, kInvalid, "boundary.layers",
       "got 17"},
      {"reflect_damping_negative", [](Scene& s) { s.walls = ReflectWallsParams{.damping = -0.1}; },
       kInvalid, "walls.reflect.damping", "got -0.1"},
      {"reflect_damping_above_one", [](Scene& s) { s.walls = ReflectWallsParams{.damping = 1.5}; },
       kInvalid, "walls.reflect.damping", "got 1.5"},
      {"no_slip_without_viscosity", [](Scene& s) { s.boundary.no_slip = true; }, kInvalid,
       "boundary.no_slip", ""},
      {"max_compression_zero", [](Scene& s) { s.monitor.max_compression = 0; }, kInvalid,
       "monitor.max_compression", "got 0"},
      {"max_compression_nan", [](Scene& s) { s.monitor.max_compression = kNaN; }, kInvalid,
       "monitor.max_compression", ""},
      // Fluid blocks.
      {"no_fluid_blocks", [](Scene& s) { s.fluid_blocks.clear(); }, kInvalid, "fluid_blocks", ""},
      {"block_outside_domain", [](Scene& s) { BlockBox(s).hi.x = 1.5; }, kInvalid,
       "fluid_blocks[0].shape.box", "1.5"},
      {"block_below_domain", [](Scene& s) { BlockBox(s).lo.y = -0.1; }, kInvalid,
       "fluid_blocks[0].shape.box", "-0.1"},
      {"block_hi_equals_lo", [](Scene& s) { BlockBox(s).hi.y = 0; }, kInvalid,
       "fluid_blocks[0].shape.box", ""},
      {"block_hi_below_lo",
       [](Scene& s) {
         BlockBox(s).lo.x = 0.4;
         BlockBox(s).hi.x = 0.2;
       },
       kInvalid, "fluid_blocks[0].shape.box", "0.2"},
      {"block_z_in_2d", [](Scene& s) { BlockBox(s).hi.z = 0.5; }, kInvalid,
       "fluid_blocks[0].shape.box.hi.z", ""},
      {"block_nan", [](Scene& s) { BlockBox(s).lo.x = kNaN; }, kInvalid,
       "fluid_blocks[0].shape.box.lo.x", ""},
      {"sphere_radius_zero",
       [](Scene& s) {
         s.fluid_blocks.push_back(Sphere({0.7, 0.7, 0}, 0));
       },
       kInvalid, "fluid_blocks[1].shape.sphere.radius", "got 0"},
      {"sphere_radius_negative",
       [](Scene& s) {
         s.fluid_blocks.push_back(Sphere({0.7, 0.7, 0}, -0.1));
       },
       kInvalid, "fluid_blocks[1].shape.sphere.radius", "got -0.1"},
      {"sphere_pokes_out",
       [](Scene& s) {
         s.fluid_blocks.push_back(Sphere({0.7, 0.7, 0}, 0.4));
       },
       kInvalid, "fluid_blocks[1].shape.sphere.radius", ""},
      {"sphere_center_z_in_2d",
       [](Scene& s) {
         s.fluid_blocks.push_back(Sphere({0.7, 0.7, 0.1}, 0.1));
       },
       kInvalid, "fluid_blocks[1].shape.sphere.center.z", ""},
      {"block_spacing_negative", [](Scene& s) { s.fluid_blocks[0].spacing = -0.01; }, kInvalid,
       "fluid_blocks[0].spacing", "got -0.01"},
      {"block_spacing_too_large", [](Scene& s) { s.fluid_blocks[0].spacing = 0.25; }, kInvalid,
       "fluid_blocks[0].spacing", "0.25"},
      {"block_spacing_too_small", [](Scene& s) { s.fluid_blocks[0].spacing = 0.01; }, kInvalid,
       "fluid_blocks[0].spacing", "0.01"},
      {"hydrostatic_with_gravity_ramp",
       [](Scene& s) {
         s.fluid_blocks[0].hydrostatic = true;
         s.gravity_ramp_time = 1;
       },
       kInvalid, "fluid_blocks[0].hydrostatic", "gravity_ramp_time"},
      {"taylor_green_wavelength_negative",
       [](Scene& s) { s.fluid_blocks[0].taylor_green = TaylorGreenVortex{1, -1}; }, kInvalid,
       "fluid_blocks[0].taylor_green.wavelength", "got -1"},
      {"taylor_green_speed_nan",
       [](Scene& s) { s.fluid_blocks[0].taylor_green = TaylorGreenVortex{kNaN, 0}; }, kInvalid,
       "fluid_blocks[0].taylor_green.speed", ""},
      {"block_velocity_nan", [](Scene& s) { s.fluid_blocks[0].velocity.x = kNaN; }, kInvalid,
       "fluid_blocks[0].velocity.x", ""},
      {"block_velocity_z_in_2d", [](Scene& s) { s.fluid_blocks[0].velocity.z = 1; }, kInvalid,
       "fluid_blocks[0].velocity.z", ""},
      {"velocity_gradient_z_in_2d", [](Scene& s) { s.fluid_blocks[0].velocity_gradient[2] = 1; },
       kInvalid, "fluid_blocks[0].velocity_gradient[2]", ""},
      {"velocity_gradient_zz_in_2d", [](Scene& s) { s.fluid_blocks[0].velocity_gradient[8] = 1; },
       kInvalid, "fluid_blocks[0].velocity_gradient[8]", ""},
      {"velocity_gradient_nan", [](Scene& s) { s.fluid_blocks[0].velocity_gradient[1] = kNaN; },
       kInvalid, "fluid_blocks[0].velocity_gradient[1]", ""},
      {"block_without_particles_in_obstacle",
       [](Scene& s) {
         s.obstacles.push_back({{{0, 0, 0}, {0.6, 0.6, 0}}});
       },
       kInvalid, "fluid_blocks[0]", ""},
      {"block_thinner_than_spacing", [](Scene& s) { BlockBox(s).hi.y = 0.01; }, kInvalid,
       "fluid_blocks[0]", "0.05"},
      {"second_block_without_particles",
       [](Scene& s) {
         FluidBlock b;
         b.shape = BoxShape{{0.7, 0.7, 0}, {0.8, 0.8, 0}};
         s.fluid_blocks.push_back(b);
         s.obstacles.push_back({{{0.65, 0.65, 0}, {0.85, 0.85, 0}}});
       },
       kInvalid, "fluid_blocks[1]", ""},
      // Obstacles.
      {"obstacle_outside_domain",
       [](Scene& s) {
         s.obstacles.push_back({{{0.8, 0.8, 0}, {1.2, 0.9, 0}}});
       },
       kInvalid, "obstacles[0].box", "1.2"},
      {"obstacle_hi_below_lo",
       [](Scene& s) {
         s.obstacles.push_back({{{0.8, 0.8, 0}, {0.7, 0.9, 0}}});
       },
       kInvalid, "obstacles[0].box", ""},
      {"second_obstacle_bad",
       [](Scene& s) {
         s.obstacles.push_back({{{0.8, 0.8, 0}, {0.9, 0.9, 0}}});
         s.obstacles.push_back({{{0.8, 0.8, 0}, {0.9, kNaN, 0}}});
       },
       kInvalid, "obstacles[1].box.hi.y", ""},
      // Periodic axes.
      {"periodic_axis_too_short",
       [](Scene& s) {
         s.periodic[0] = true;
         s.domain.hi.x = 0.25;  // 3 h = 0.3
         BlockBox(s).hi.x = 0.25;
       },
       kInvalid, "domain", "0.25"},
      {"spacing_does_not_divide_periodic_extent",
       [](Scene& s) {
         s.periodic[1] = true;
         s.domain.hi.y = 0.99;
       },
       kInvalid, "particle_spacing", "0.99"},
  };
  // Size limits.
  BadCase few_particles{"max_particles", [](Scene&) {}, C::kResourceExhausted, "fluid_blocks",
                        "max_particles"};
  few_particles.options = CompileOptions{.max_particles = 100};
  v.push_back(few_particles);
  // Past max_grid_cells the grid is sparse (LimitsAreLimits); past the sparse grid's keys (2^30
  // cells along an axis) the domain is refused.
  v.push_back({"domain_past_sparse_keys", [](Scene& s) { s.domain.hi.x = 1e12; },
               C::kResourceExhausted, "domain", "sparse grid's limit"});
  BadCase huge{"huge_scene", [](Scene& s) { s.particle_spacing = 1e-5; }, C::kResourceExhausted, "",
               "max_"};
  huge.options = CompileOptions{};
  v.push_back(huge);
  return v;
}

TEST(CompileSceneTest, BaseSceneIsValid) {
  const Scene s = BaseScene();
  EXPECT_TRUE(validate_scene(s).ok()) << validate_scene(s);
  auto m = compile_scene(s);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_TRUE(std::holds_alternative<ModelPtr<2>>(*m));
  auto m3 = compile_scene(BaseScene3D());
  ASSERT_TRUE(m3.ok()) << m3.status();
  EXPECT_TRUE(std::holds_alternative<ModelPtr<3>>(*m3));
}

TEST(CompileSceneTest, RejectsEveryBadField) {
  for (const BadCase& c : BadCases()) {
    SCOPED_TRACE(c.name);
    Scene s = BaseScene();
    c.mutate(s);
    auto m = compile_scene(s, c.options);
    ASSERT_FALSE(m.ok()) << "accepted";
    const absl::Status st = m.status();
    EXPECT_EQ(st.code(), c.code) << st;
    if (!c.path.empty()) {
      EXPECT_TRUE(absl::StartsWith(st.message(), c.path + ": ")) << st;
    }
    if (!c.contains.empty()) {
      EXPECT_TRUE(absl::StrContains(st.message(), c.contains)) << st;
    }
    // The typed entry point agrees (where the dimension itself is valid).
    if (s.dimension == 2) {
      auto typed = compile_scene_as<2>(s, c.options);
      ASSERT_FALSE(typed.ok());
      EXPECT_EQ(typed.status(), st);
    }
    // validate_scene() reports the same error, except for blocks found empty only by sampling.
    const absl::Status v = validate_scene(s, c.options);
    if (c.path.rfind("fluid_blocks[", 0) == 0 && c.path.back() == ']') {
      EXPECT_TRUE(v.ok() || v == st) << v;
    } else {
      EXPECT_EQ(v, st);
    }
  }
}

// The base scene is valid (BaseSceneIsValid), so each case fails because of its mutation alone.
TEST(CompileSceneTest, TableIsLargeAndNamesAreUnique) {
  EXPECT_GT(BadCases().size(), 75u);
  std::set<std::string> names;
  for (const BadCase& c : BadCases()) EXPECT_TRUE(names.insert(c.name).second) << c.name;
}

TEST(CompileSceneTest, TypedEntryPointChecksTheDimension) {
  auto m = compile_scene_as<3>(BaseScene());
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StartsWith(m.status().message(), "dimension: ")) << m.status();
  auto m2 = compile_scene_as<2>(BaseScene3D());
  ASSERT_FALSE(m2.ok());
  EXPECT_TRUE(absl::StartsWith(m2.status().message(), "dimension: ")) << m2.status();
}

TEST(CompileSceneTest, LimitsAreLimits) {
  // A generous limit compiles; the refusal depends on the limit, not on the scene.
  const Scene s = BaseScene();
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  const int64_t n = static_cast<int64_t>(m->num_fluid() + m->num_solid());
  EXPECT_TRUE(compile_scene(s, CompileOptions{.max_particles = 2 * n}).ok());
  EXPECT_EQ(compile_scene(s, CompileOptions{.max_particles = n / 3}).status().code(),
            absl::StatusCode::kResourceExhausted);
  // max_grid_cells bounds the dense grid: past it the grid is sparse.
  const int64_t cells = m->grid.num_cells();
  EXPECT_FALSE(m->grid.sparse);
  auto dense = compile_scene_as<2>(s, CompileOptions{.max_grid_cells = 2 * cells});
  ASSERT_TRUE(dense.ok()) << dense.status();
  EXPECT_FALSE((*dense)->grid.sparse);
  auto sparse = compile_scene_as<2>(s, CompileOptions{.max_grid_cells = cells / 3});
  ASSERT_TRUE(sparse.ok()) << sparse.status();
  EXPECT_TRUE((*sparse)->grid.sparse);
  EXPECT_EQ((*sparse)->grid.num_cells(), cells);
}

TEST(CompileSceneTest, GridLayoutFollowsCellsPerParticle) {
  // The base scene's grid is dense; grown until its cells pass kDenseCellsPerParticle per
  // particle (and kDenseCellsFloor), sparse.
  Scene s = BaseScene();
  SceneSize size;
  ASSERT_TRUE(validate_scene(s, {}, &size).ok());
  EXPECT_FALSE(size.sparse_cells);
  EXPECT_EQ(size.sparse_cells, !dense_cells_fit(size.grid_cells, size.fluid + size.solid,
                                                double(CompileOptions{}.max_grid_cells)));
  s.walls = ReflectWallsParams{};
  s.domain.hi.x *= 100;
  s.domain.hi.y *= 100;
  ASSERT_TRUE(validate_scene(s, {}, &size).ok());
  EXPECT_GT(size.grid_cells, kDenseCellsPerParticle * (size.fluid + size.solid));
  EXPECT_TRUE(size.sparse_cells);
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  EXPECT_TRUE(m->grid.sparse);
}

// ---- The compiled model ----

// Particle masses are the rest masses of the lattice: a particle with its whole support inside
// the block has exactly the rest density (sampling.h: lattice_mass), which is rho0 dx^d up to the
// kernel's discrete partition-of-unity error (well under 1% for the cubic spline).
TEST(CompiledModelTest, MassesAndSupportRadius) {
  Scene s = BaseScene();
  s.fluid.rest_density = 998;
  s.support_factor = 2.5;
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  const double dx = 0.05, rho0 = 998, plain = rho0 * dx * dx;
  ASSERT_EQ(m->m0.size(), m->num_fluid());
  for (const double mass : m->m0) {
    EXPECT_EQ(mass, m->m0[0]) << "one block, one mass";
    EXPECT_NEAR(mass, plain, 0.01 * plain);
  }
  EXPECT_EQ(m->mass_min, m->m0[0]);
  EXPECT_EQ(m->mass_max, m->m0[0]);
  EXPECT_DOUBLE_EQ(m->spacing, dx);
  EXPECT_NEAR(m->h, 2.5 * dx, 1e-15);
  EXPECT_NEAR(m->smoothing_length, 0.5 * m->h, 1e-15);
  EXPECT_EQ(m->rho0, rho0);
  // The centre particle of the 10 x 10 block has a full support (h = 2.5 dx): rest density.
  const size_t c = NearestFluid<2>(*m, Vec<2>(0.25, 0.25));
  EXPECT_NEAR(FluidDensityAt<2>(*m, m->x0[c]), rho0, 1e-9 * rho0);
  // The kernel has the model's support; Tait with c0 = 20 gives back c0 = 20.
  std::visit([&](const auto& w) { EXPECT_NEAR(w.support(), m->h, 1e-15); }, m->kernel);
  EXPECT_TRUE(std::holds_alternative<CubicSpline<2>>(m->kernel));
  EXPECT_NEAR(m->c0, 20, 1e-12);
  ASSERT_EQ(m->v0.size(), m->num_fluid());
  for (const Vec<2>& v : m->v0) EXPECT_EQ(v, Vec<2>::Zero());
  // Default gravity.
  EXPECT_EQ(m->gravity, Vec<2>(0, -9.81));
  EXPECT_TRUE(m->terms.gravity);
  EXPECT_FALSE(m->terms.periodic);
}

TEST(CompiledModelTest, CoarserBlockSetsSupportRadius) {
  Scene s = BaseScene();
  FluidBlock coarse;
  coarse.shape = BoxShape{{0.5, 0.0, 0}, {1.0, 0.5, 0}};
  coarse.spacing = 0.1;
  s.fluid_blocks.push_back(coarse);
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  // h = support_factor * the largest fluid spacing.
  EXPECT_NEAR(m->h, 2 * 0.1, 1e-15);
  ASSERT_EQ(m->num_fluid(), 100u + 25u);
  for (size_t i = 0; i < m->num_fluid(); ++i) {
    const double dx = m->x0[i][0] > 0.5 ? 0.1 : 0.05;
    EXPECT_NEAR(m->m0[i], 1000 * dx * dx, 0.01 * 1000 * dx * dx) << "particle " << i;
  }
  EXPECT_NEAR(m->mass_max / m->mass_min, 4, 0.04);
  // The centre of the coarse 5 x 5 block has a full support of coarse particles.
  const size_t c = NearestFluid<2>(*m, Vec<2>(0.75, 0.25));
  EXPECT_NEAR(FluidDensityAt<2>(*m, m->x0[c]), 1000, 1e-9 * 1000);
}

TEST(CompiledModelTest, BoxBlockIsTheCellCentredLattice) {
  const ModelPtr<2> m = CompileOrDie<2>(BaseScene());
  ASSERT_NE(m, nullptr);
  // [0, 0.5]^2 at 0.05: 10 x 10 particles at (i + 1/2, j + 1/2) dx.
  ASSERT_EQ(m->num_fluid(), 100u);
  std::set<std::pair<int, int>> cells;
  for (const Vec<2>& x : m->x0) {
    for (int d = 0; d < 2; ++d) {
      EXPECT_GT(x[d], 0);
      EXPECT_LT(x[d], 0.5);
    }
    const double fi = x[0] / 0.05 - 0.5, fj = x[1] / 0.05 - 0.5;
    EXPECT_NEAR(fi, std::round(fi), 1e-9);
    EXPECT_NEAR(fj, std::round(fj), 1e-9);
    cells.insert({static_cast<int>(std::lround(fi)), static_cast<int>(std::lround(fj))});
  }
  EXPECT_EQ(cells.size(), 100u) << "no two particles on the same site";
}

TEST(CompiledModelTest, SphereBlockFillsTheBall) {
  Scene s = BaseScene();
  const double r = 0.21, dx = 0.05;  // (r / dx)^2 = 17.64: no lattice point on the circle
  s.fluid_blocks = {Sphere({0.5, 0.55, 0}, r)};
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  int expected = 0;
  for (int i = -5; i <= 5; ++i) {
    for (int j = -5; j <= 5; ++j) expected += (i * i + j * j) * dx * dx <= r * r;
  }
  EXPECT_EQ(m->num_fluid(), static_cast<size_t>(expected));
  const Vec<2> c(0.5, 0.55);
  Vec<2> sum = Vec<2>::Zero();
  for (const Vec<2>& x : m->x0) {
    EXPECT_LE((x - c).norm(), r) << x.transpose();
    sum += x;
  }
  // The lattice is centred on the sphere, so the particles' centroid is the centre.
  EXPECT_NEAR((sum / m->num_fluid() - c).norm(), 0, 1e-12);
}

TEST(CompiledModelTest, SphereBlock3D) {
  Scene s = BaseScene3D();
  const double r = 0.16, dx = 0.05;  // (r / dx)^2 = 10.24
  s.fluid_blocks = {Sphere({0.5, 0.5, 0.5}, r)};
  const ModelPtr<3> m = CompileOrDie<3>(s);
  ASSERT_NE(m, nullptr);
  int expected = 0;
  for (int i = -4; i <= 4; ++i) {
    for (int j = -4; j <= 4; ++j) {
      for (int k = -4; k <= 4; ++k) expected += (i * i + j * j + k * k) * dx * dx <= r * r;
    }
  }
  EXPECT_EQ(m->num_fluid(), static_cast<size_t>(expected));
  for (const Vec<3>& x : m->x0) EXPECT_LE((x - Vec<3>(0.5, 0.5, 0.5)).norm(), r);
}

TEST(CompiledModelTest, InitialVelocityField) {
  Scene s = BaseScene();
  s.fluid_blocks[0].velocity = {1, -2, 0};
  // A rigid rotation about the block centre: v = v0 + omega x (x - c), omega = 3.
  s.fluid_blocks[0].velocity_gradient = {0, -3, 0, 3, 0, 0, 0, 0, 0};
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  const Vec<2> c(0.25, 0.25);
  for (size_t i = 0; i < m->num_fluid(); ++i) {
    const Vec<2> r = m->x0[i] - c;
    const Vec<2> expected(1 - 3 * r[1], -2 + 3 * r[0]);
    EXPECT_NEAR((m->v0[i] - expected).norm(), 0, 1e-12) << "particle " << i;
  }
}

template <int D>
bool OutsideBox(const Vec<D>& x, const Vec<D>& lo, const Vec<D>& hi) {
  for (int d = 0; d < D; ++d) {
    if (x[d] < lo[d] || x[d] > hi[d]) return true;
  }
  return false;
}

TEST(CompiledModelTest, SolidWallsLieOutsideTheDomain) {
  Scene s = BaseScene();
  s.walls = SolidParticleWallsParams{};
  s.boundary.model = RestDensitySolids{};
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  ASSERT_GT(m->num_solid(), 0u);
  EXPECT_TRUE(m->terms.solids);
  EXPECT_FALSE(m->terms.reflect_walls);
  // Enough layers to cover the support: some solid lies at least h - dx behind every face.
  std::array<double, 4> deepest{};  // behind x lo, x hi, y lo, y hi
  for (const Vec<2>& x : m->solids.x) {
    EXPECT_TRUE(OutsideBox<2>(x, m->domain_lo, m->domain_hi)) << x.transpose();
    deepest[0] = std::max(deepest[0], m->domain_lo[0] - x[0]);
    deepest[1] = std::max(deepest[1], x[0] - m->domain_hi[0]);
    deepest[2] = std::max(deepest[2], m->domain_lo[1] - x[1]);
    deepest[3] = std::max(deepest[3], x[1] - m->domain_hi[1]);
  }
  for (const double d : deepest) EXPECT_GE(d, m->h - m->spacing - 1e-12);
  // The wall particles sit on a lattice of pitch dx: no two closer than dx.
  for (size_t a = 0; a < m->num_solid(); ++a) {
    for (size_t b = a + 1; b < m->num_solid(); ++b) {
      ASSERT_GT((m->solids.x[a] - m->solids.x[b]).norm(), 0.05 * (1 - 1e-9));
    }
  }
  // Akinci's model samples a single layer by default (scene.h), also outside the domain.
  s.boundary.model = AkinciSolids{};
  const ModelPtr<2> ma = CompileOrDie<2>(s);
  ASSERT_NE(ma, nullptr);
  ASSERT_GT(ma->num_solid(), 0u);
  for (const Vec<2>& x : ma->solids.x) {
    EXPECT_TRUE(OutsideBox<2>(x, ma->domain_lo, ma->domain_hi)) << x.transpose();
    double behind = 0;
    for (int d = 0; d < 2; ++d) {
      behind = std::max({behind, ma->domain_lo[d] - x[d], x[d] - ma->domain_hi[d]});
    }
    EXPECT_NEAR(behind, 0.5 * 0.05, 1e-9) << "one layer, half a spacing behind the face";
  }
  // The 3D scene too.
  const ModelPtr<3> m3 = CompileOrDie<3>(BaseScene3D());
  ASSERT_NE(m3, nullptr);
  ASSERT_GT(m3->num_solid(), 0u);
  for (const Vec<3>& x : m3->solids.x) {
    EXPECT_TRUE(OutsideBox<3>(x, m3->domain_lo, m3->domain_hi)) << x.transpose();
  }
}

TEST(CompiledModelTest, ReflectWallsHaveNoSolids) {
  Scene s = BaseScene();
  s.walls = ReflectWallsParams{};
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->num_solid(), 0u);
  EXPECT_FALSE(m->terms.solids);
  EXPECT_TRUE(m->terms.reflect_walls);
  // With an obstacle, its shell is the only solid: all of it inside the obstacle box.
  s.obstacles.push_back({{{0.6, 0.1, 0}, {0.8, 0.3, 0}}});
  const ModelPtr<2> mo = CompileOrDie<2>(s);
  ASSERT_NE(mo, nullptr);
  ASSERT_GT(mo->num_solid(), 0u);
  for (const Vec<2>& x : mo->solids.x) {
    EXPECT_FALSE(OutsideBox<2>(x, Vec<2>(0.6, 0.1), Vec<2>(0.8, 0.3))) << x.transpose();
  }
}

TEST(CompiledModelTest, PeriodicBoxHasNoSolidsAndWholeCells) {
  Scene s = BaseScene();
  s.periodic = {true, true, false};
  BlockBox(s) = BoxShape{s.domain.lo, s.domain.hi};
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->num_solid(), 0u);
  EXPECT_TRUE(m->terms.periodic);
  EXPECT_EQ(m->num_fluid(), 400u);
  for (int d = 0; d < 2; ++d) {
    EXPECT_GE(m->grid.counts[d], 3);
    EXPECT_GE(m->grid.cell_size[d], m->h * (1 - 1e-12));
    EXPECT_NEAR(m->grid.counts[d] * m->grid.cell_size[d], 1.0, 1e-12);
  }
  // One periodic axis: solids only behind the y faces.
  s.periodic = {true, false, false};
  const ModelPtr<2> m1 = CompileOrDie<2>(s);
  ASSERT_NE(m1, nullptr);
  ASSERT_GT(m1->num_solid(), 0u);
  for (const Vec<2>& x : m1->solids.x) {
    EXPECT_GE(x[0], 0);
    EXPECT_LT(x[0], 1);
    EXPECT_TRUE(x[1] < 0 || x[1] > 1) << x.transpose();
  }
}

TEST(CompiledModelTest, NoFluidInsideObstacles) {
  Scene s = BaseScene();
  // Obstacle faces on lattice sites (0.175 = 3.5 dx): sites within dx/2 of the obstacle
  // (documented in sampling.h) are left out, i.e. the 4 x 4 sites 0.175 ... 0.325.
  const Vec<2> lo(0.175, 0.175), hi(0.325, 0.325);
  s.obstacles.push_back({{{lo[0], lo[1], 0}, {hi[0], hi[1], 0}}});
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->num_fluid(), 100u - 16u);
  int obstacle_solids = 0;
  for (const Vec<2>& x : m->x0) {
    EXPECT_TRUE(OutsideBox<2>(x, lo, hi)) << "fluid inside the obstacle at " << x.transpose();
  }
  for (const Vec<2>& x : m->solids.x) obstacle_solids += !OutsideBox<2>(x, lo, hi);
  EXPECT_GT(obstacle_solids, 0);
  // No fluid particle closer to a solid particle than half a spacing.
  for (const Vec<2>& x : m->x0) {
    for (const Vec<2>& y : m->solids.x) ASSERT_GE((x - y).norm(), 0.5 * 0.05 - 1e-12);
  }
}

// Akinci et al. (2012): psi_b = rho0 / sum_k W(x_b - x_k) over the solids. Deep inside a flat
// wall the solids form a full square lattice, so psi_b = rho0 / lattice sum ~ rho0 dx^2.
template <int D>
void CheckAkinciWeights(int layers) {
  Scene s = D == 2 ? BaseScene() : BaseScene3D();
  s.boundary.model = AkinciSolids{};
  s.boundary.layers = layers;
  const ModelPtr<D> m = CompileOrDie<D>(s);
  ASSERT_NE(m, nullptr);
  const double dx = 0.05, dv = std::pow(dx, D), rho0 = 1000;
  ASSERT_EQ(m->solids.psi.size(), m->num_solid());
  for (const double psi : m->solids.psi) {
    EXPECT_GT(psi, 0);
    EXPECT_TRUE(std::isfinite(psi));
  }
  // The exact value on a full lattice, from the kernel.
  const CubicSpline<D> w(m->h);
  double lattice_sum = 0;
  const int reach = 3;
  std::array<int, D> k;
  k.fill(-reach);
  while (true) {
    double r2 = 0;
    for (int d = 0; d < D; ++d) r2 += k[d] * k[d] * dx * dx;
    lattice_sum += w.W(std::sqrt(r2));
    int d = 0;
    while (d < D && ++k[d] > reach) k[d++] = -reach;
    if (d == D) break;
  }
  const double psi_full = rho0 / lattice_sum;
  EXPECT_NEAR(psi_full, rho0 * dv, 0.25 * rho0 * dv);
  // Solids below the floor, away from the side walls: depth in layers below y = 0.
  int interior = 0, surface = 0;
  for (size_t b = 0; b < m->num_solid(); ++b) {
    const Vec<D>& x = m->solids.x[b];
    bool central = x[1] < 0;
    for (int d = 0; d < D; ++d) {
      if (d != 1) central = central && x[d] > 0.3 && x[d] < 0.7;
    }
    if (!central) continue;
    const double depth = -x[1] / dx - 0.5;  // 0 for the layer touching the fluid
    const double psi = m->solids.psi[b];
    if (depth > m->h / dx - 0.5 && depth < layers - 0.5 - m->h / dx) {
      // The whole support is solid.
      ++interior;
      EXPECT_NEAR(psi, psi_full, 1e-9 * psi_full) << x.transpose();
      EXPECT_NEAR(psi, rho0 * dv, 0.25 * rho0 * dv) << x.transpose();
    } else if (depth < 0.5) {
      // Half of the support is empty: fewer neighbours, a larger weight.
      ++surface;
      EXPECT_GT(psi, 1.1 * psi_full) << x.transpose();
    }
  }
  EXPECT_GT(interior, 0);
  EXPECT_GT(surface, 0);
}

TEST(CompiledModelTest, AkinciWeights2D) { CheckAkinciWeights<2>(6); }
TEST(CompiledModelTest, AkinciWeights3D) { CheckAkinciWeights<3>(5); }

// kRestDensity solids weigh what a fluid particle of the same lattice weighs: rho0 over the
// full-lattice kernel sum, ~ rho0 dx^2.
TEST(CompiledModelTest, RestDensitySolidModel) {
  Scene s = BaseScene();
  s.boundary.model = RestDensitySolids{};
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  ASSERT_GT(m->num_solid(), 0u);
  const double dx = 0.05, plain = 1000 * dx * dx;
  const CubicSpline<2> w(m->h);
  double lattice_sum = 0;
  for (int a = -4; a <= 4; ++a) {
    for (int b = -4; b <= 4; ++b) lattice_sum += w.W(dx * std::hypot(a, b));
  }
  for (const double psi : m->solids.psi) {
    EXPECT_NEAR(psi * lattice_sum, 1000, 1e-9 * 1000);
    EXPECT_NEAR(psi, plain, 0.01 * plain);
  }
  // Automatic layers cover the support: ceil(h / dx) = 2 layers behind each face.
  double deepest = 0;
  for (const Vec<2>& x : m->solids.x) deepest = std::max(deepest, -x[1]);
  EXPECT_NEAR(deepest, 1.5 * dx, 1e-9);
}

TEST(CompiledModelTest, ThreeDimensionalScene) {
  Scene s = BaseScene3D();
  s.kernel = WendlandC2Params{};
  s.gravity = {0, 0, -9.81};
  const ModelPtr<3> m = CompileOrDie<3>(s);
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->num_fluid(), 1000u);
  // Wendland C2 at h = 2 dx is a 3.4% rough quadrature in 3D: the rest mass differs that much
  // from rho0 dx^3, and the centre particle has exactly the rest density.
  const double plain = 1000 * std::pow(0.05, 3);
  for (const double mass : m->m0) EXPECT_NEAR(mass, plain, 0.05 * plain);
  const size_t c = NearestFluid<3>(*m, Vec<3>(0.25, 0.25, 0.25));
  EXPECT_NEAR(FluidDensityAt<3>(*m, m->x0[c]), 1000, 1e-9 * 1000);
  EXPECT_NEAR(m->h, 0.1, 1e-15);
  EXPECT_TRUE(std::holds_alternative<WendlandC2<3>>(m->kernel));
  EXPECT_EQ(m->gravity, Vec<3>(0, 0, -9.81));
  for (const Vec<3>& x : m->x0) {
    for (int d = 0; d < 3; ++d) {
      EXPECT_GT(x[d], 0);
      EXPECT_LT(x[d], 0.5);
    }
  }
}

TEST(CompiledModelTest, LinearEosSoundSpeed) {
  Scene s = BaseScene();
  s.fluid.equation_of_state = LinearEosParams{.stiffness = 400};
  const ModelPtr<2> m = CompileOrDie<2>(s);
  ASSERT_NE(m, nullptr);
  EXPECT_NEAR(m->c0, 20, 1e-12);  // c0 = sqrt(k)
  // Tait given B instead of c0: c0 = sqrt(B gamma / rho0).
  Scene t = BaseScene();
  Tait(t) = TaitParams{.stiffness = 1000 * 30.0 * 30.0 / 7};
  const ModelPtr<2> mt = CompileOrDie<2>(t);
  ASSERT_NE(mt, nullptr);
  EXPECT_NEAR(mt->c0, 30, 1e-9);
}

TEST(CompileSceneTest, MessagesNameTheReceivedValue) {
  Scene s = BaseScene();
  s.fluid_blocks[0].spacing = -0.0123;
  const std::string spacing_msg(compile_scene(s).status().message());
  EXPECT_TRUE(absl::StartsWith(spacing_msg, "fluid_blocks[0].spacing: ")) << spacing_msg;
  EXPECT_TRUE(absl::StrContains(spacing_msg, "got -0.0123")) << spacing_msg;
  s = BaseScene();
  s.support_factor = 7.5;
  const std::string msg(compile_scene(s).status().message());
  EXPECT_TRUE(absl::StartsWith(msg, "support_factor: ")) << msg;
  EXPECT_TRUE(absl::StrContains(msg, "7.5")) << msg;
  EXPECT_TRUE(absl::StrContains(msg, "1.2")) << "names the allowed range: " << msg;
  EXPECT_TRUE(absl::StrContains(msg, "4")) << msg;
}

}  // namespace
}  // namespace sph

namespace sph {
namespace {

// The recipe's warnings (docs/recipe.md): each rule fires on the scene that breaks it, names the
// field, and stays quiet on a scene that keeps it.
std::vector<std::string> Warnings(const Scene& s) {
  auto m = compile_scene(s);
  EXPECT_TRUE(m.ok()) << m.status();
  if (!m.ok()) return {};
  return std::visit([](const auto& model) { return model->warnings; }, *m);
}

bool AnyStartsWith(const std::vector<std::string>& w, const std::string& prefix) {
  return std::any_of(w.begin(), w.end(),
                     [&](const std::string& x) { return x.substr(0, prefix.size()) == prefix; });
}

Scene RecipeScene() {
  Scene s = BaseScene();  // 0.5 m of water in a 1 m box: U = sqrt(2 g 0.5) = 3.13 m/s
  s.gravity = {0, -9.81, 0};
  Tait(s).sound_speed = 32;
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.05};
  return s;
}

TEST(RecipeWarnings, QuietOnTheRecipe) {
  EXPECT_EQ(Warnings(RecipeScene()), std::vector<std::string>{});
}

TEST(RecipeWarnings, SoundSpeedBelowTenTimesTheFall) {
  Scene s = RecipeScene();
  Tait(s).sound_speed = 30;
  const std::vector<std::string> w = Warnings(s);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].substr(0, 74),
            "fluid.equation_of_state: the sound speed 30 m/s is below 10 x the flow's s");
  EXPECT_NE(w[0].find("U = 3.13 m/s"), std::string::npos) << w[0];
  EXPECT_NE(w[0].find("c0 >= 10 U = 31.32 m/s"), std::string::npos) << w[0];
  // Thrown at 5 m/s the same water needs sqrt(25 + 2 g 0.5) = 5.9 m/s x 10.
  s = RecipeScene();
  s.fluid_blocks[0].velocity = {5, 0, 0};
  EXPECT_TRUE(AnyStartsWith(Warnings(s), "fluid.equation_of_state: the sound speed 32 m/s"));
  Tait(s).sound_speed = 60;
  EXPECT_FALSE(AnyStartsWith(Warnings(s), "fluid.equation_of_state"));
  // No gravity and no motion: no speed scale, no rule.
  s = RecipeScene();
  s.gravity = {0, 0, 0};
  Tait(s).sound_speed = 1;
  EXPECT_FALSE(AnyStartsWith(Warnings(s), "fluid.equation_of_state"));
}

TEST(RecipeWarnings, ArtificialViscosityOutsideItsRange) {
  Scene s = RecipeScene();
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.25};
  EXPECT_TRUE(AnyStartsWith(Warnings(s), "fluid.viscosity.artificial.alpha: 0.25 is outside"));
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.005};
  EXPECT_TRUE(AnyStartsWith(Warnings(s), "fluid.viscosity.artificial.alpha: 0.005 is outside"));
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.01};
  EXPECT_EQ(Warnings(s), std::vector<std::string>{});
}

TEST(RecipeWarnings, ContinuityWithoutDiffusion) {
  Scene s = RecipeScene();
  s.fluid.density = ContinuityDensityParams{};
  EXPECT_TRUE(AnyStartsWith(Warnings(s), "fluid.density.continuity: without diffusion"));
  s.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  EXPECT_EQ(Warnings(s), std::vector<std::string>{});
}

// A box whose extent is not a whole number of spacings loses the remainder of the lattice.
TEST(RecipeWarnings, BlockThatLosesVolumeToTheLattice) {
  Scene s = RecipeScene();
  BlockBox(s).hi.x = 0.52;  // 10.4 spacings: 10 columns, 3.8 % short
  const std::vector<std::string> w = Warnings(s);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0],
            "fluid_blocks[0]: its 100 particles hold 3.8% less water than its box (0.25 vs 0.26 "
            "m^2) (x: 0.52 m = 10.4 spacings); make the box's extents whole multiples of the "
            "spacing 0.05 m");
  // An obstacle inside the block takes its own volume, not the lattice's.
  s = RecipeScene();
  s.obstacles.push_back({.box = {{0.1, 0, 0}, {0.2, 0.1, 0}}});
  EXPECT_EQ(Warnings(s), std::vector<std::string>{});
}

}  // namespace
}  // namespace sph
