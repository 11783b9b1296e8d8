// Continuity density, delta-SPH density diffusion and particle shifting (scene.h FluidParams):
// what each must do and what it must leave alone.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "server/engine/compile_scene.h"
#include "server/engine/density.h"
#include "server/engine/neighbor_search.h"
#include "server/engine/sort_particles.h"
#include "server/engine/step.h"
#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// A periodic 1 x 0.5 m box of water at rest, continuity density, c0 = 20 m/s.
Scene periodic_box(Real dx) {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {1, 0.5, 0}};
  s.periodic = {true, true, false};
  s.particle_spacing = dx;
  s.gravity = {0, 0, 0};
  s.fluid.rest_density = 1000;
  s.fluid.equation_of_state = TaitParams{.sound_speed = 20};
  s.fluid.clamp_negative_pressure = false;
  s.fluid.density = ContinuityDensityParams{};
  s.fluid_blocks = {testing::box_block(s.domain.lo, s.domain.hi)};
  return s;
}

TEST(ContinuityDensity, UniformTranslationKeepsTheDensity) {
  Scene scene = periodic_box(0.05);
  scene.fluid_blocks[0].velocity = {0.7, -0.3, 0};
  scene.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &s, 50), 50);
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    ASSERT_NEAR(s.rho[i], 1000, 1e-9) << "particle " << i;
    ASSERT_NEAR(s.v[i].x(), 0.7, 1e-9);
  }
}

// A standing sound wave in a periodic box: the integrated density follows the summation
// density (the two discretise the same continuity equation), and the wave's energy does not
// grow: the density update uses the velocities that moved the particles. Using the velocities
// from before the kick instead (explicit Euler for the pair rho, v) doubles it within a few
// hundred steps.
TEST(ContinuityDensity, SoundWaveMatchesSummationAndStaysBounded) {
  const Real dx = 0.025, U = 0.2;
  auto run = [&](DensityChoice method, int steps, Real* ke_max_late, RealArray* rho_by_id) {
    Scene scene = periodic_box(dx);
    scene.fluid.density = method;
    auto model = testing::compile_or_die<2>(scene);
    State<2> s = make_initial_state(*model);
    for (size_t i = 0; i < s.num_fluid(); ++i) {
      s.v[i].x() = U * std::sin(2 * std::numbers::pi * s.x[i].x());
    }
    Real ke0 = 0;
    for (size_t i = 0; i < s.num_fluid(); ++i) ke0 += 0.5 * s.m[i] * s.v[i].squaredNorm();
    *ke_max_late = 0;
    for (int k = 0; k < steps; ++k) {
      EXPECT_TRUE(step(*model, &s)) << s.diagnosis.message;
      if (k > steps / 2) *ke_max_late = std::max(*ke_max_late, s.last.kinetic_energy / ke0);
    }
    rho_by_id->assign(s.num_fluid(), 0);
    for (size_t i = 0; i < s.num_fluid(); ++i) (*rho_by_id)[s.id[i]] = s.rho[i];
  };
  Real late_c = 0, late_s = 0;
  RealArray rho_c, rho_s;
  run(ContinuityDensityParams{}, 40, &late_c, &rho_c);
  run(SummationDensityParams{}, 40, &late_s, &rho_s);
  // After 40 steps the wave has compressed the fluid by about U / c0 = 1 %.
  Real diff = 0, swing = 0;
  for (size_t i = 0; i < rho_c.size(); ++i) {
    diff = std::max(diff, std::abs(rho_c[i] - rho_s[i]));
    swing = std::max(swing, std::abs(rho_s[i] - 1000));
  }
  EXPECT_GT(swing, 1.0);  // the wave really compressed the fluid (kg/m^2)
  EXPECT_LT(diff, 0.1 * swing) << "continuity and summation densities disagree";

  run(ContinuityDensityParams{.diffusion = 0.1}, 1500, &late_c, &rho_c);
  run(ContinuityDensityParams{}, 1500, &late_s, &rho_s);
  EXPECT_LT(late_c, 1.0) << "the sound wave gained energy; without diffusion: " << late_s;
}

// With density diffusion a tank started at rest stays at rest and hydrostatic. (At this
// tank's weak stratification, 1 % over the depth, the hydrostatic correction changes the
// pressure bias by only 0.5 % of the head; the bias left is the walls'.)
TEST(DensityDiffusion, HydrostaticTankStaysAtRest) {
  Scene scene = scenes::hydrostatic_tank_2d(0.04);
  scene.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  ASSERT_GT(step_until(*model, &s, 3.0, {}, 100000), 0);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  const Real g = 1.0, H = 0.9, rho0 = 1000;
  EXPECT_LT(s.last.max_speed, 0.05 * std::sqrt(g * H));
  // Every particle's pressure is still its hydrostatic head (the summed error would drift by
  // the whole head if the diffusion flattened the density).
  Real bias = 0, spread = 0;
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    const Real e = (s.p[i] - rho0 * g * (H - s.x[i].y())) / (rho0 * g * H);
    bias += e;
    spread += std::abs(e);
  }
  bias /= s.num_fluid();
  spread /= s.num_fluid();
  EXPECT_LT(std::abs(bias), 0.04);
  EXPECT_LT(spread, 0.06);
}

// The diffusion's hydrostatic correction: in a hydrostatic density field every pair's bracket
// rho_j - rho_i + rho0 g . x_ij / c0^2 is zero, so the diffusion leaves the field exactly
// alone, next to the walls and the free surface too, where the kernel is cut off and a
// wrongly signed correction (which doubles the pair's difference instead of cancelling it)
// drains or heaps density. A strongly stratified tank (9 % over the depth: linear equation of
// state, c0 = 10 m/s, g = 9.81) at rest: d rho/dt is the diffusion alone.
TEST(DensityDiffusion, LeavesAHydrostaticFieldAloneAtWallsAndSurface) {
  Scene scene = scenes::hydrostatic_tank_2d(0.04);
  scene.gravity = {0, -9.81, 0};
  scene.fluid.equation_of_state = TaitParams{.gamma = 1, .sound_speed = 10};
  scene.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  const Parallel par;
  sort_particles_by_cell(*model, par, &s);
  build_neighbor_lists(*model, par, &s);
  s.pending_rho_dt = 1;  // rho then moves by d rho/dt itself
  compute_density(*model, par, &s);
  Real top = 0, bottom = 1e9, worst = 0;
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    top = std::max(top, s.rho_before_update[i]);
    bottom = std::min(bottom, s.rho_before_update[i]);
    worst = std::max(worst, std::abs(s.rho[i] - s.rho_before_update[i]));
  }
  ASSERT_GT(top - bottom, 80) << "the tank is not stratified";
  // Round-off of the brackets (1e-13 of rho) times the diffusion's weights; a sign error in
  // the correction gives rates of hundreds of kg/m^3/s at the surface and the floor.
  EXPECT_LT(worst, 1e-6) << "kg/m^3/s";
}

// What the sign of that correction did to a flow: a sheet of water three particles deep at rest
// on a floor (3D, periodic across, continuity density with delta = 0.1, c0 = 33 m/s, Adami's
// walls). With the correction's sign wrong its bottom layer sank from half a spacing above the
// face to 0.43 of one in 1 s (and a two-layer sheet into the floor); now it stays.
TEST(DensityDiffusion, AThinSheetAtRestKeepsItsBottomLayerOffTheFloor) {
  Scene s;
  s.dimension = 3;
  s.domain = {{0, 0, 0}, {0.5, 0.5, 0.5}};
  s.periodic = {true, true, false};
  s.particle_spacing = 0.05;
  s.gravity = {0, 0, -9.81};
  s.fluid.equation_of_state = TaitParams{.gamma = 7, .sound_speed = 33};
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.02};
  s.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  s.boundary.pressure = ExtrapolatedPressure{};
  s.fluid_blocks = {testing::box_block({0, 0, 0}, {0.5, 0.5, 0.15})};
  auto model = testing::compile_or_die<3>(s);
  State<3> st = make_initial_state(*model);
  ASSERT_GT(step_until(*model, &st, 1.0, {}, 100000), 0);
  ASSERT_FALSE(st.diverged()) << st.diagnosis.message;
  Real z_min = 1;
  for (const Vec<3>& x : st.x) z_min = std::min(z_min, x.z());
  EXPECT_GT(z_min, 0.47 * 0.05) << "the bottom layer sank towards the floor";
  EXPECT_EQ(st.wall_contacts, 0);
}

// delta is a coefficient of the continuity equation's diffusion term, in [0, 1].
TEST(DensityDiffusion, DeltaOutOfRangeIsRefused) {
  Scene scene = scenes::hydrostatic_tank_2d(0.04);
  scene.fluid.density = ContinuityDensityParams{.diffusion = 1.5};
  auto m = compile_scene(scene);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().message(), "fluid.density.continuity.diffusion: must be in [0, 1], got 1.5");
}

// The Taylor-Green vortex at Re = 100 (refdata): plain WCSPH lets the particles cluster along
// the stretching directions and the vortex dies several times too fast; shifting holds the
// decay of the peak speed to the exact e^{-8 pi^2 nu t}.
TEST(ParticleShifting, HoldsTheTaylorGreenDecay) {
  auto peak_ratio = [](Real shifting) {
    Scene s;
    s.dimension = 2;
    s.domain = {{0, 0, 0}, {1, 1, 0}};
    s.periodic = {true, true, false};
    s.particle_spacing = 0.04;
    s.support_factor = 3;
    s.gravity = {0, 0, 0};
    s.fluid.rest_density = 1;
    s.fluid.equation_of_state = TaitParams{.gamma = 1, .sound_speed = 10};
    s.fluid.clamp_negative_pressure = false;
    s.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = 0.01};
    if (shifting > 0) s.fluid.shifting = ParticleShiftingParams{.coefficient = shifting};
    FluidBlock b = testing::box_block(s.domain.lo, s.domain.hi);
    b.taylor_green = TaylorGreenVortex{.speed = 1};
    s.fluid_blocks = {b};
    auto model = testing::compile_or_die<2>(s);
    State<2> st = make_initial_state(*model);
    const Real t = 1.0;
    EXPECT_GT(step_until(*model, &st, t, {}, 100000), 0);
    EXPECT_FALSE(st.diverged()) << st.diagnosis.message;
    return st.last.max_speed / std::exp(-8 * std::numbers::pi * std::numbers::pi * 0.01 * t);
  };
  const Real with = peak_ratio(4), without = peak_ratio(0);
  EXPECT_NEAR(with, 1.0, 0.08);
  EXPECT_LT(without, 0.8);  // the plain scheme fails the case (the reason for shifting)
}

// On a uniform lattice there is nothing to correct: shifting moves nobody.
TEST(ParticleShifting, UniformLatticeDoesNotMove) {
  Scene scene = periodic_box(0.05);
  scene.fluid.density = SummationDensityParams{};
  scene.fluid_blocks[0].velocity = {0.5, 0, 0};
  scene.fluid.shifting = ParticleShiftingParams{.coefficient = 4};
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &s, 20), 20);
  const Real dt = s.time / 20;
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    Vec<2> expect = model->x0[s.id[i]] + Vec<2>(0.5 * s.time, 0);
    expect.x() -= std::floor(expect.x());
    Real d = std::abs(s.x[i].x() - expect.x());
    d = std::min(d, 1 - d);
    ASSERT_LT(d, 1e-9 + 1e-6 * dt) << "particle " << s.id[i];
    ASSERT_NEAR(s.x[i].y(), model->x0[s.id[i]].y(), 1e-9);
  }
}

}  // namespace
}  // namespace sph
