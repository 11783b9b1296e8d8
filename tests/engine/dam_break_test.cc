// A 2D dam break against solid boundary particles: no fluid particle crosses a wall or enters
// an obstacle, and the surge front moves as a dam-break front must.
#include <gtest/gtest.h>

#include <cmath>

#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

TEST(DamBreak2d, NoParticleCrossesASolidWall) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.04;
  Scene scene = scenes::dam_break_2d(opt);
  // An obstacle on the floor in the surge's way.
  scene.obstacles.push_back({{{2.5, 0, 0}, {2.8, 0.3, 0}}});
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  StepOptions o;
  o.parallel.threads = 2;
  const Box ob = scene.obstacles[0].box;
  Real front_at_half = 0;
  int checks = 0;
  // Past t = 1.2 s the surge has hit the far wall and run up it.
  while (s.time < 1.5) {
    ASSERT_EQ(step_n(*model, &s, 25, o), 25) << s.diagnosis.message;
    for (size_t i = 0; i < s.num_fluid(); ++i) {
      const Vec<2>& x = s.x[i];
      // Not past the walls' first solid layer, half a spacing behind each face.
      const Real t = 0.5 * opt.spacing;
      ASSERT_TRUE(x.x() >= -t && x.x() <= 5 + t && x.y() >= -t && x.y() <= 3 + t)
          << "particle " << s.id[i] << " at " << x.transpose() << ", t = " << s.time;
      // Never past the obstacle's first solid layer (half a spacing inside its face).
      const Real d = 0.5 * opt.spacing;
      ASSERT_FALSE(x.x() > ob.lo.x + d && x.x() < ob.hi.x - d && x.y() < ob.hi.y - d)
          << "particle " << s.id[i] << " inside the obstacle at " << x.transpose();
    }
    ++checks;
    if (front_at_half == 0 && s.time >= 0.5) {
      for (const auto& x : s.x) front_at_half = std::max(front_at_half, x.x());
    }
  }
  EXPECT_GT(checks, 100);
  // Martin & Moyce (a = 1 m, T = t sqrt(2 g / a)): at t = 0.5 s, T = 2.2 and the measured
  // front is Z = 2.56; inviscid SPH runs ahead of it, Ritter's 1 + 2T = 5.4 bounds it above.
  EXPECT_GT(front_at_half, 2.3);
  EXPECT_LT(front_at_half, 3.6);
}

}  // namespace
}  // namespace sph
