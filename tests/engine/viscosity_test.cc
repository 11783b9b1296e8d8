// The laminar viscosity term (terms/laminar_viscosity.h): a shear wave in a periodic box decays
// at the rate nu k^2 of the Navier-Stokes equations, whatever the kernel's support, because the
// pairwise sum is divided by what it gives on the particles' lattice (sampling.h).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

#include "server/engine/sampling.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// u = U sin(k y), v = 0 in the periodic unit square: divergence-free, so the density stays at
// rest and the wave decays as exp(-nu k^2 t).
Scene shear_wave(Real dx, Real support, Real nu) {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {1, 1, 0}};
  s.periodic = {true, true, false};
  s.particle_spacing = dx;
  s.support_factor = support;
  s.gravity = {0, 0, 0};
  s.fluid.rest_density = 1;
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 1;  // 10 x U = 0.1
  std::get<TaitParams>(s.fluid.equation_of_state).gamma = 1;
  s.fluid.clamp_negative_pressure = false;
  s.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = nu};
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {1, 1, 0}};
  s.fluid_blocks = {b};
  return s;
}

// The wave's amplitude: 2 <u sin(k y)> over the particles.
Real amplitude(const State<2>& s, Real k) {
  Real sum = 0;
  for (size_t i = 0; i < s.num_fluid(); ++i) sum += s.v[i].x() * std::sin(k * s.x[i].y());
  return 2 * sum / static_cast<Real>(s.num_fluid());
}

TEST(LaminarViscosity, LatticeFactorIsOneInTheContinuumAndBelowItOnACoarseLattice) {
  for (Real support : {2.0, 3.0, 4.0}) {
    auto model = testing::compile_or_die<2>(shear_wave(0.05, support, 0.01));
    const Real c = lattice_laplacian_factor(model->kernel, model->spacing, 0);
    std::printf("support %g dx: lattice factor %.4f\n", support, c);
    EXPECT_LT(c, 1.0);
    EXPECT_GT(c, support >= 4 ? 0.97 : 0.6);
  }
}

TEST(LaminarViscosity, AShearWaveDecaysAtNuKSquaredAtEverySupportFactor) {
  const Real nu = 0.01, U = 0.01, k = 2 * std::numbers::pi, t_end = 0.5;
  for (Real support : {2.0, 3.0}) {
    auto model = testing::compile_or_die<2>(shear_wave(0.025, support, nu));
    State<2> s = make_initial_state(*model);
    for (size_t i = 0; i < s.num_fluid(); ++i) {
      s.v[i] = Vec<2>(U * std::sin(k * s.x[i].y()), 0);
    }
    const Real a0 = amplitude(s, k);
    step_until(*model, &s, t_end, {.parallel = {.threads = 2}});
    ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
    const Real rate = -std::log(amplitude(s, k) / a0) / s.time;
    const Real exact = nu * k * k;
    std::printf("support %g dx: decay rate %.5f 1/s, exact %.5f (%+.2f %%)\n", support, rate, exact,
                100 * (rate / exact - 1));
    EXPECT_NEAR(rate / exact, 1.0, 0.03) << "support " << support << " dx";
  }
}

}  // namespace
}  // namespace sph
