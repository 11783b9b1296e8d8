// Open faces (Scene.open_faces): no wall there, and a fluid particle that crosses one leaves the
// state, counted, never a divergence. The walls next to an open face end at its plane; mass is
// conserved as what is left plus what was removed; a state with removed particles reads (probes),
// copies and restores like any other, bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "server/engine/compile_scene.h"
#include "server/engine/probes.h"
#include "server/engine/step.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// A 1 x 1 m tank, spacing 0.05, water 0.5 m deep over the middle, its floor open.
Scene OpenFloorTank() {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {1, 1, 0}};
  s.particle_spacing = 0.05;
  s.gravity = {0, -9.81, 0};
  s.fluid.equation_of_state = TaitParams{.gamma = 7, .sound_speed = 35};
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.05};
  FluidBlock b;
  b.shape = BoxShape{{0.25, 0, 0}, {0.75, 0.5, 0}};
  s.fluid_blocks.push_back(b);
  s.open_faces = {false, false, true, false, false, false};  // y_min
  return s;
}

TEST(OpenFaces, NoWallOnAnOpenFace) {
  auto closed_scene = OpenFloorTank();
  closed_scene.open_faces = {};
  auto closed = testing::compile_or_die<2>(closed_scene);
  auto open = testing::compile_or_die<2>(OpenFloorTank());
  EXPECT_TRUE(open->terms.open_faces);
  EXPECT_FALSE(closed->terms.open_faces);
  EXPECT_LT(open->num_solid(), closed->num_solid());
  for (const Vec<2>& x : open->solids.x) {
    EXPECT_GT(x.y(), 0.0) << "no solid particle below the open floor, nor under the side walls";
  }
  EXPECT_FALSE(open->solid_wall_face[1][0]);
  EXPECT_TRUE(open->solid_wall_face[1][1]);
  EXPECT_EQ(open->axis_outside_domain(Vec<2>(0.5, -10.0)), -1) << "past an open face: removed";
  EXPECT_TRUE(open->past_open_face(Vec<2>(0.5, -1e-9)));
  EXPECT_FALSE(open->past_open_face(Vec<2>(0.5, 0.0)));
  EXPECT_EQ(open->axis_outside_domain(Vec<2>(0.5, 10.0)), 1) << "the roof is still a wall";
}

TEST(OpenFaces, ValidationNamesTheFace) {
  Scene s = OpenFloorTank();
  s.periodic = {true, false, false};
  s.open_faces = {false, true, false, false, false, false};
  auto m = compile_scene(s);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(std::string(m.status().message()).substr(0, 36),
            "open_faces[1]: the x axis is periodi");
  s = OpenFloorTank();
  s.open_faces = {false, false, false, false, false, true};
  m = compile_scene(s);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(std::string(m.status().message()).substr(0, 31), "open_faces[5]: must be false in");
}

// The water drains through the open floor: every step keeps num_fluid + num_removed = N and
// the mass left plus the mass removed = the total, and at the end all of it has left, with no
// divergence on the way.
TEST(OpenFaces, WaterDrainsOutAndIsCounted) {
  auto m = testing::compile_or_die<2>(OpenFloorTank());
  State<2> s = make_initial_state(*m);
  const size_t n0 = s.num_fluid();
  Real total = 0;
  for (Real mass : m->m0) total += mass;
  StepOptions o;
  o.parallel.threads = 2;
  int64_t last_removed = 0;
  bool some_removed_midway = false;
  while (s.time < 0.6) {
    ASSERT_TRUE(step(*m, &s, o)) << s.diagnosis.message;
    ASSERT_EQ(s.last.num_fluid + s.last.num_removed, static_cast<int64_t>(n0));
    ASSERT_GE(s.last.num_removed, last_removed) << "a removed particle never comes back";
    last_removed = s.last.num_removed;
    some_removed_midway |= s.last.num_removed > 0 && s.num_fluid() > 0;
    Real left = 0;
    for (Real mass : s.m) left += mass;
    Real gone = 0;
    std::vector<bool> present(n0, false);
    for (uint32_t id : s.id) present[id] = true;
    for (size_t i = 0; i < n0; ++i) gone += present[i] ? 0 : m->m0[i];
    ASSERT_NEAR(left + gone, total, 1e-12 * total);
    for (const Vec<2>& x : s.x) ASSERT_GE(x.y(), 0.0) << "nothing past the open face is kept";
  }
  EXPECT_TRUE(some_removed_midway);
  // Free fall from 0.5 m takes 0.32 s: by 0.6 s the column has left.
  EXPECT_EQ(s.num_fluid(), 0u) << s.last.num_removed << " of " << n0 << " removed";
  EXPECT_EQ(s.last.num_removed, static_cast<int64_t>(n0));
  ASSERT_TRUE(step(*m, &s, o)) << "an empty state steps on";
}

// After particles have left: the probes read the state the grid describes (the shifted cell
// ranges find the same particles as a brute-force sum), and a copy restored like a checkpoint
// continues bit for bit.
TEST(OpenFaces, StateWithRemovedParticlesReadsAndRestores) {
  Scene scene = OpenFloorTank();
  ProbeSpec p;
  p.name = "p";
  p.kind = PressureProbe{{0.5, 0.2, 0}};
  scene.probes.push_back(p);
  auto m = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*m);
  StepOptions o;
  o.parallel.threads = 2;
  while (s.last.num_removed == 0 || s.last.num_removed < 20) {
    ASSERT_TRUE(step(*m, &s, o)) << s.diagnosis.message;
    ASSERT_LT(s.time, 1.0);
  }
  ASSERT_GT(s.num_fluid(), 0u);
  ProbeScratch<2> scratch;
  std::vector<Real> v(1);
  evaluate_probes(*m, s, o.parallel, &scratch, std::span<Real>(v));
  const Real brute = testing::interpolate_pressure(*m, s, Vec<2>(0.5, 0.2));
  EXPECT_NEAR(v[0], brute, 1e-9 * std::max<Real>(1, std::abs(brute)));

  State<2> restored = copy_state_proper(s);
  restored.m.clear();
  ASSERT_TRUE(complete_restored_state(*m, true, &restored).ok());
  EXPECT_EQ(restored.num_removed, s.num_removed);
  for (int k = 0; k < 20; ++k) {
    ASSERT_TRUE(step(*m, &s, o));
    ASSERT_TRUE(step(*m, &restored, o));
  }
  ASSERT_EQ(s.x.size(), restored.x.size());
  EXPECT_EQ(0, std::memcmp(s.x.data(), restored.x.data(), s.x.size() * sizeof(Vec<2>)));
  EXPECT_EQ(0, std::memcmp(s.v.data(), restored.v.data(), s.v.size() * sizeof(Vec<2>)));
  EXPECT_EQ(s.last.num_removed, restored.last.num_removed);
  // A state with more particles than the model, or an id twice, is refused.
  State<2> bad = copy_state_proper(s);
  bad.id[0] = bad.id[1];
  EXPECT_FALSE(complete_restored_state(*m, true, &bad).ok());
}

// Walls that reflect (the lecture's rule) do not reflect on an open face.
TEST(OpenFaces, ReflectingWallsLetTheOpenFaceGo) {
  Scene scene = OpenFloorTank();
  scene.walls = ReflectWallsParams{.damping = 0.3};
  auto m = testing::compile_or_die<2>(scene);
  EXPECT_EQ(m->num_solid(), 0u);
  State<2> s = make_initial_state(*m);
  StepOptions o;
  while (s.time < 0.6) ASSERT_TRUE(step(*m, &s, o)) << s.diagnosis.message;
  EXPECT_EQ(s.num_fluid(), 0u);
}

}  // namespace
}  // namespace sph
