// The walls' contact rule (Model::put_back_on_face), the last line behind their pressure: a fluid
// particle that crosses a solid-particle wall's face, or enters an obstacle, is put back on the
// face with its velocity into the solid removed, and counted (Diagnostics.wall_contacts). Where
// the pressure holds the fluid the rule never acts.
#include <gtest/gtest.h>

#include <cmath>

#include "server/engine/compile_scene.h"
#include "server/engine/step.h"
#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// A 1 x 1 m tank with solid-particle walls, spacing 0.05, an obstacle on its floor.
Scene TankWithObstacle() {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {1, 1, 0}};
  s.particle_spacing = 0.05;
  s.gravity = {0, -9.81, 0};
  s.fluid.equation_of_state = TaitParams{.gamma = 7, .sound_speed = 35};
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.05};
  s.obstacles.push_back({.box = {{0.4, 0, 0}, {0.6, 0.2, 0}}});
  // One particle, thrown at the floor.
  FluidBlock b;
  b.shape = BoxShape{{0.175, 0.5, 0}, {0.225, 0.55, 0}};
  b.velocity = {1, -10, 0};
  s.fluid_blocks.push_back(b);
  return s;
}

TEST(WallContact, PutsAParticleBackOnTheFaceItCrossed) {
  auto m = testing::compile_or_die<2>(TankWithObstacle());
  ASSERT_TRUE(m->terms.wall_contact);
  Vec<2> x(0.2, -0.01), v(1, -3);
  EXPECT_TRUE(m->put_back_on_face(&x, &v));
  EXPECT_EQ(x, Vec<2>(0.2, 0));
  EXPECT_EQ(v, Vec<2>(1, 0)) << "the velocity into the floor goes, the rest stays";
  x = {0.2, 0.01};
  v = {1, -3};
  EXPECT_FALSE(m->put_back_on_face(&x, &v)) << "in front of the face: nothing to do";
  EXPECT_EQ(v, Vec<2>(1, -3));
  x = {1.02, 0.5};
  v = {-2, 1};
  EXPECT_TRUE(m->put_back_on_face(&x, &v));
  EXPECT_EQ(x, Vec<2>(1, 0.5));
  EXPECT_EQ(v, Vec<2>(-2, 1)) << "already leaving the wall: the velocity stays";
  // Into the obstacle through its left face: back on that face.
  x = {0.41, 0.1};
  v = {2, -1};
  EXPECT_TRUE(m->put_back_on_face(&x, &v));
  EXPECT_EQ(x, Vec<2>(0.4, 0.1));
  EXPECT_EQ(v, Vec<2>(0, -1));
  // In the obstacle's corner on the floor: its bottom face stands on the floor, so the way out
  // is the nearest other face, the left one 0.01 m away (not the floor, 0.005 m).
  x = {0.41, 0.005};
  v = {1, -1};
  EXPECT_TRUE(m->put_back_on_face(&x, &v));
  EXPECT_EQ(x, Vec<2>(0.4, 0.005));
  EXPECT_EQ(v, Vec<2>(0, -1));
  // Next to the floor but 0.04 m (0.8 spacings) from every side: not deep enough for the
  // monitor (0.005 m past the bottom face), so the rule puts it out through the left face.
  x = {0.44, 0.005};
  v = {0, 0};
  EXPECT_FALSE(m->solid_at(x).any());
  EXPECT_TRUE(m->put_back_on_face(&x, &v));
  EXPECT_EQ(x, Vec<2>(0.4, 0.005));
  // Deeper than the first layer's centres (half a spacing) in one step is a step gone wrong:
  // the rule leaves it to the monitor.
  x = {0.2, -0.04};
  v = {0, -30};
  EXPECT_FALSE(m->put_back_on_face(&x, &v));
  x = {0.5, 0.1};
  EXPECT_FALSE(m->put_back_on_face(&x, &v));
  EXPECT_TRUE(m->solid_at(x).any());
}

TEST(WallContact, AParticleThrownAtTheFloorNeverEntersItAndIsCounted) {
  Scene scene = TankWithObstacle();
  auto m = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*m);
  ASSERT_EQ(s.num_fluid(), 1u);
  for (int k = 0; k < 400; ++k) {
    ASSERT_TRUE(step(*m, &s)) << "step " << k << ": " << s.diagnosis.message;
    ASSERT_GE(s.x[0].y(), 0.0) << "step " << k;
    ASSERT_FALSE(m->solid_at(s.x[0]).any()) << "step " << k;
  }
  EXPECT_GT(s.wall_contacts, 0) << "a lone particle has no pressure: only the rule stops it";
  EXPECT_EQ(s.last.wall_contacts, s.wall_contacts);
}

TEST(WallContact, NeverActsWhereThePressureHoldsTheFluid) {
  Scene scene = scenes::hydrostatic_tank_2d(0.04);
  auto m = testing::compile_or_die<2>(scene);
  ASSERT_TRUE(m->terms.wall_contact);
  State<2> s = make_initial_state(*m);
  ASSERT_GT(step_until(*m, &s, 1.0, {}, 100000), 0);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  EXPECT_EQ(s.wall_contacts, 0);
}

TEST(WallContact, ReflectingWallsAndPeriodicBoxesHaveNoContactRule) {
  Scene periodic = scenes::example("taylor_green");
  EXPECT_FALSE(testing::compile_or_die<2>(periodic)->terms.wall_contact);
  Scene reflect = TankWithObstacle();
  reflect.obstacles.clear();
  reflect.walls = ReflectWallsParams{};
  EXPECT_FALSE(testing::compile_or_die<2>(reflect)->terms.wall_contact);
}

}  // namespace
}  // namespace sph
