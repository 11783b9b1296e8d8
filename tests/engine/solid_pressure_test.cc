// Solid particles with their own pressure, extrapolated from the fluid around them (Adami, Hu &
// Adams 2012; terms/solid_boundary.h, pressure.h): exact for a fluid in hydrostatic balance, the
// same bits for any thread count, and a tank at rest settles to the hydrostatic pressure with it
// as with the mirrored pressure.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "server/engine/forces.h"
#include "server/engine/neighbor_search.h"
#include "server/engine/pressure.h"
#include "server/engine/sort_particles.h"
#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// p_b from p_b / rho_b^2 (what the state keeps): the root of p / rho(p)^2 = q, which increases
// with p over a liquid's pressures (p << B), by bisection.
Real pressure_from(const Eos& eos, Real q) {
  Real lo = 0, hi = 1e7;
  for (int k = 0; k < 200; ++k) {
    const Real mid = 0.5 * (lo + hi);
    const Real rho = std::visit([&](const auto& e) { return e.density(mid); }, eos);
    (mid / (rho * rho) < q ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Scene tank(Real spacing) {
  Scene scene = scenes::hydrostatic_tank_2d(spacing);
  scene.boundary.pressure = ExtrapolatedPressure{};
  return scene;
}

TEST(SolidPressure, ExactForAFluidInHydrostaticBalance) {
  // Every fluid particle at rho0 and p = rho0 |g| (H - y): the Shepard sum of p_f plus the
  // hydrostatic term rho0 g . (x_b - x_f) is rho0 |g| (H - y_b) at every solid particle that has
  // fluid within h, below the floor and beside the side walls alike; the others have 0.
  const Real H = 0.9, g = 1;  // the tank's column and |g|
  auto model = testing::compile_or_die<2>(tank(0.05));
  ASSERT_TRUE(model->terms.solid_pressure);
  State<2> s = make_initial_state(*model);
  sort_particles_by_cell(*model, Parallel{}, &s);
  s.p.resize(s.num_fluid());
  s.rho.resize(s.num_fluid());
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    s.rho[i] = model->rho0;
    s.p[i] = model->rho0 * g * (H - s.x[i].y());
  }
  compute_solid_pressure(*model, Parallel{.threads = 2}, &s);
  ASSERT_EQ(s.solid_p_over_rho2.size(), model->num_solid());
  int wet = 0;
  for (size_t b = 0; b < model->num_solid(); ++b) {
    const Vec<2>& xb = model->solids.x[b];
    bool near = false;
    for (const Vec<2>& xf : s.x) near |= (xb - xf).norm() < model->h;
    if (!near) {
      EXPECT_EQ(s.solid_p_over_rho2[b], 0) << "solid " << b << " at " << xb.transpose();
      continue;
    }
    ++wet;
    const Real want = std::max<Real>(0, model->rho0 * g * (H - xb.y()));
    EXPECT_NEAR(pressure_from(model->eos, s.solid_p_over_rho2[b]), want, 1e-9 * model->rho0 * H)
        << "solid " << b << " at " << xb.transpose();
  }
  EXPECT_GE(wet, 40 + 2 * 18);  // the floor's first layer (40) and both sides' up to y = H
}

// A wall pushes and never pulls (pair_neighbors.h): a fluid under tension (negative pressure, a
// scene that does not clamp it) is not held to the wall by it, with either wall pressure. The
// tank's water at rest at 0.95 rho0 everywhere, no gravity: every fluid pair pulls, and the row
// on the floor is pulled up by the water above it and not down by the floor, so it comes off.
// (Mirrored, the floor pulled it down as hard as the water pulled it up.)
TEST(SolidPressure, AWallNeverPullsAFluidUnderTension) {
  for (bool extrapolated : {false, true}) {
    Scene scene = scenes::hydrostatic_tank_2d(0.05);
    scene.gravity = Vec3{};
    scene.fluid.clamp_negative_pressure = false;
    scene.fluid.equation_of_state = LinearEosParams{.stiffness = 100};
    scene.fluid.density = ContinuityDensityParams{};
    scene.fluid.viscosity = NoViscosityParams{};
    if (extrapolated) {
      scene.boundary.pressure = ExtrapolatedPressure{};
    } else {
      scene.boundary.pressure = MirrorPressure{};
    }
    auto model = testing::compile_or_die<2>(scene);
    State<2> s = make_initial_state(*model);
    const Parallel par{.threads = 2};
    sort_particles_by_cell(*model, par, &s);
    build_neighbor_lists(*model, par, &s);
    for (Real& rho : s.rho) rho = 0.95 * model->rho0;
    compute_pressure(*model, par, &s);
    compute_solid_pressure(*model, par, &s);
    compute_forces(*model, par, &s);
    const Real dx = model->spacing;
    // The pull's scale: |p| / (rho dx).
    const Real scale = 0.05 * model->rho0 * 100 / (0.95 * model->rho0 * dx);
    int bottom = 0;
    for (size_t i = 0; i < s.num_fluid(); ++i) {
      const Vec<2>& x = s.x[i];
      if (x.y() > dx || x.x() < 3 * dx || x.x() > 2 - 3 * dx) continue;
      ++bottom;
      EXPECT_GT(s.a[i].y(), 0.1 * scale) << (extrapolated ? "extrapolated" : "mirrored")
                                         << " walls, particle at " << x.transpose();
    }
    EXPECT_GE(bottom, 30);
  }
}

TEST(SolidPressure, SameBitsForAnyThreadCount) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.04;
  Scene scene = scenes::dam_break_2d(opt);
  scene.boundary.pressure = ExtrapolatedPressure{};
  auto model = testing::compile_or_die<2>(scene);
  State<2> a = make_initial_state(*model), b = make_initial_state(*model);
  StepOptions one, two;
  one.parallel.threads = 1;
  two.parallel.threads = 2;
  ASSERT_EQ(step_n(*model, &a, 300, one), 300) << a.diagnosis.message;
  ASSERT_EQ(step_n(*model, &b, 300, two), 300) << b.diagnosis.message;
  EXPECT_TRUE(a.x == b.x && a.v == b.v && a.solid_p_over_rho2 == b.solid_p_over_rho2);
}

// The column of hydrostatic_test, its pressure profile and the floor's pressure, time-averaged
// over t in [2, 4] s (the column breathes with period 4 H / c0 = 0.38 s).
TEST(SolidPressure, TankAtRestSettlesToTheHydrostaticPressure) {
  const Real H = 0.9, g = 1;
  // For the record: the residual motion at t = 2 s with either wall pressure.
  for (bool extrapolated : {false, true}) {
    Scene scene = scenes::hydrostatic_tank_2d(0.03);
    if (extrapolated) scene.boundary.pressure = ExtrapolatedPressure{};
    auto m = testing::compile_or_die<2>(scene);
    State<2> s = make_initial_state(*m);
    step_until(*m, &s, 2.0, {.parallel = {.threads = 2}});
    Real mass = 0;
    for (Real mi : s.m) mass += mi;
    std::printf("%s walls: v_rms(t = 2 s) / sqrt(g H) = %.4f\n",
                extrapolated ? "extrapolated" : "mirror",
                std::sqrt(2 * s.last.kinetic_energy / mass) / std::sqrt(g * H));
  }
  auto model = testing::compile_or_die<2>(tank(0.03));
  State<2> s = make_initial_state(*model);
  StepOptions o;
  o.parallel.threads = 2;
  step_until(*model, &s, 2.0, o);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  const int samples = 100;
  Real floor_p = 0, fluid_p = 0;  // the floor's first layer at x in [0.5, 1.5] m; y = 0.3 m
  for (int k = 1; k <= samples; ++k) {
    step_until(*model, &s, 2.0 + 0.02 * k, o);
    ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
    Real sum = 0, want = 0;
    int n = 0;
    for (size_t b = 0; b < model->num_solid(); ++b) {
      const Vec<2>& xb = model->solids.x[b];
      if (xb.y() < 0 && xb.y() > -model->spacing && std::abs(xb.x() - 1) < 0.5) {
        sum += pressure_from(model->eos, s.solid_p_over_rho2[b]);
        want += model->rho0 * g * (H - xb.y());
        ++n;
      }
    }
    ASSERT_GT(n, 0);
    floor_p += sum / want / samples;
    fluid_p += testing::interpolate_pressure(*model, s, Vec<2>(1.0, 0.3)) /
               (model->rho0 * g * (H - 0.3)) / samples;
  }
  std::printf("extrapolated walls: floor p / rho0 g (H - y_b) = %.4f, p(0.3 m) / rho0 g (H - y) "
              "= %.4f\n", floor_p, fluid_p);
  EXPECT_NEAR(floor_p, 1.0, 0.03);
  EXPECT_NEAR(fluid_p, 1.0, 0.03);
}

}  // namespace
}  // namespace sph
