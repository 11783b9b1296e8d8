// With no walls and no gravity every pair force is antisymmetric, so total linear momentum is
// conserved to round-off, whatever the viscosity term and across periodic axes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// Two blocks colliding obliquely in a box too large for them to reach a wall.
Scene colliding_blocks(int dim, const ViscosityChoice& visc) {
  Scene s;
  s.dimension = dim;
  s.domain = {{-2, -2, dim == 3 ? -2.0 : 0.0}, {2, 2, dim == 3 ? 2.0 : 0.0}};
  s.particle_spacing = dim == 3 ? 0.05 : 0.025;
  s.gravity = {0, 0, 0};
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 30;
  s.fluid.viscosity = visc;
  s.walls = ReflectWallsParams{};
  const Real z0 = dim == 3 ? -0.2 : 0, z1 = dim == 3 ? 0.2 : 0;
  FluidBlock a;
  a.shape = BoxShape{{-0.6, -0.2, z0}, {-0.1, 0.2, z1}};
  a.velocity = {2, 0.5, 0};
  FluidBlock b;
  b.shape = SphereShape{{0.3, 0.05, 0}, 0.2};
  b.velocity = {-1.5, 0, 0};
  s.fluid_blocks = {a, b};
  return s;
}

template <int Dim>
void expect_momentum_conserved(const Scene& scene, int steps) {
  auto model = testing::compile_or_die<Dim>(scene);
  State<Dim> s = make_initial_state(*model);
  const Vec<Dim> P0 = testing::total_momentum(s);
  Real scale = 0;  // sum m |v|: the size of the round-off
  for (size_t i = 0; i < s.num_fluid(); ++i) scale += s.m[i] * s.v[i].norm();
  StepOptions o;
  o.parallel.threads = 2;
  Real ke0 = 0;
  for (size_t i = 0; i < model->num_fluid(); ++i)
    ke0 += 0.5 * model->m0[i] * model->v0[i].squaredNorm();
  // The run did something: the particles exchanged momentum (kinetic energy changed at some
  // point; a nearly elastic collision may bring it back close to ke0 by the last step).
  Real ke_change = 0;
  for (int k = 0; k < steps; ++k) {
    ASSERT_TRUE(step(*model, &s, o)) << s.diagnosis.message;
    ke_change = std::max(ke_change, std::abs(s.last.kinetic_energy - ke0));
  }
  const Vec<Dim> P = testing::total_momentum(s);
  EXPECT_LT((P - P0).norm(), 1e-11 * scale)
      << "P0 = " << P0.transpose() << ", P = " << P.transpose();
  EXPECT_GT(ke_change, 1e-3 * ke0);
}

TEST(Momentum, Conserved2dNoViscosity) {
  expect_momentum_conserved<2>(colliding_blocks(2, NoViscosityParams{}), 600);
}
TEST(Momentum, Conserved2dLaminar) {
  expect_momentum_conserved<2>(colliding_blocks(2, LaminarViscosityParams{.kinematic_viscosity = 0.01}), 600);
}
TEST(Momentum, Conserved2dArtificial) {
  expect_momentum_conserved<2>(colliding_blocks(2, ArtificialViscosityParams{.alpha = 0.1}), 600);
}
TEST(Momentum, Conserved3dArtificial) {
  expect_momentum_conserved<3>(colliding_blocks(3, ArtificialViscosityParams{.alpha = 0.1}), 150);
}

TEST(Momentum, ConservedAcrossPeriodicAxes) {
  // A sheared periodic box: every particle interacts across the seams.
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {1, 1, 0}};
  s.periodic = {true, true, false};
  s.particle_spacing = 0.025;
  s.gravity = {0, 0, 0};
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 20;
  s.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = 0.01};
  s.fluid.clamp_negative_pressure = false;
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {1, 1, 0}};
  b.velocity = {0.3, 0.1, 0};
  b.velocity_gradient[1] = 1.0;  // vx += y - 0.5
  s.fluid_blocks = {b};
  expect_momentum_conserved<2>(s, 400);
}

}  // namespace
}  // namespace sph
