// The Taylor-Green vortex (Taylor & Green 1937; ../shared/refdata/taylor_green_2d_re100.csv):
// the initial field is sampled as asked. (Its decay at Re = 100 is the validation suite's case:
// plain WCSPH without dissipation control does not hold it.)
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

Scene taylor_green(Real dx) {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {1, 1, 0}};
  s.periodic = {true, true, false};
  s.particle_spacing = dx;
  s.gravity = {0, 0, 0};
  s.fluid.rest_density = 1;
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 10;  // 10 U
  std::get<TaitParams>(s.fluid.equation_of_state).gamma = 1;
  s.fluid.clamp_negative_pressure = false;  // TG's pressure is negative in places
  s.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = 0.01};  // Re = 100
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {1, 1, 0}};
  b.taylor_green = TaylorGreenVortex{.speed = 1};
  s.fluid_blocks = {b};
  return s;
}

TEST(TaylorGreen, InitialFieldIsTheVortex) {
  auto model = testing::compile_or_die<2>(taylor_green(0.05));
  const Real k = 2 * std::numbers::pi;
  Real vmax = 0;
  for (size_t i = 0; i < model->num_fluid(); ++i) {
    const Vec<2>& x = model->x0[i];
    EXPECT_NEAR(model->v0[i].x(), -std::cos(k * x.x()) * std::sin(k * x.y()), 1e-12);
    EXPECT_NEAR(model->v0[i].y(), std::sin(k * x.x()) * std::cos(k * x.y()), 1e-12);
    vmax = std::max(vmax, model->v0[i].norm());
  }
  EXPECT_NEAR(vmax, 1.0, 0.05);
}

}  // namespace
}  // namespace sph
