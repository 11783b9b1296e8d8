// OpenMP loops write only their own particle and reductions are blocked, so the thread count
// does not change a single bit; models share no mutable state, so concurrent runs of different
// scenes match their solo runs.
#include <gtest/gtest.h>

#include <cstring>
#include <thread>

#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

template <int Dim>
State<Dim> run(const Model<Dim>& model, int threads, int steps) {
  State<Dim> s = make_initial_state(model);
  StepOptions o;
  o.parallel.threads = threads;
  EXPECT_EQ(step_n(model, &s, steps, o), steps) << s.diagnosis.message;
  return s;
}

template <int Dim>
void expect_bitwise_equal(const State<Dim>& a, const State<Dim>& b) {
  ASSERT_EQ(a.num_fluid(), b.num_fluid());
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(std::memcmp(&a.time, &b.time, sizeof a.time), 0);
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(std::memcmp(a.x.data(), b.x.data(), a.x.size() * sizeof a.x[0]), 0);
  EXPECT_EQ(std::memcmp(a.v.data(), b.v.data(), a.v.size() * sizeof a.v[0]), 0);
  EXPECT_EQ(std::memcmp(a.rho.data(), b.rho.data(), a.rho.size() * sizeof(Real)), 0);
  EXPECT_EQ(std::memcmp(&a.last.kinetic_energy, &b.last.kinetic_energy, sizeof(Real)), 0);
}

TEST(Determinism, OneAndTwoThreadsBitwiseIdentical2d) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.04;
  opt.viscosity = LaminarViscosityParams{.kinematic_viscosity = 0.01};
  auto model = testing::compile_or_die<2>(scenes::dam_break_2d(opt));
  expect_bitwise_equal(run(*model, 1, 300), run(*model, 2, 300));
}

// The same with continuity density, delta-SPH diffusion and particle shifting (their loops
// write only their own particle too).
TEST(Determinism, OneAndTwoThreadsBitwiseIdenticalWithDensityDiffusionAndShifting) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.04;
  Scene scene = scenes::dam_break_2d(opt);
  scene.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  scene.fluid.shifting = ParticleShiftingParams{.coefficient = 4};
  auto model = testing::compile_or_die<2>(scene);
  expect_bitwise_equal(run(*model, 1, 300), run(*model, 2, 300));
}

TEST(Determinism, OneAndTwoThreadsBitwiseIdentical3d) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.1;
  auto model = testing::compile_or_die<3>(scenes::dam_break_3d(opt, true));
  expect_bitwise_equal(run(*model, 1, 60), run(*model, 2, 60));
}

TEST(Determinism, ConcurrentModelsMatchSoloRuns) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.05;
  auto dam = testing::compile_or_die<2>(scenes::dam_break_2d(opt));
  auto demo = testing::compile_or_die<2>(scenes::lecture_demo());
  const State<2> dam_solo = run(*dam, 1, 200);
  const State<2> demo_solo = run(*demo, 1, 200);
  State<2> dam_conc, demo_conc;
  std::thread t1([&] { dam_conc = run(*dam, 2, 200); });
  std::thread t2([&] { demo_conc = run(*demo, 1, 200); });
  t1.join();
  t2.join();
  expect_bitwise_equal(dam_solo, dam_conc);
  expect_bitwise_equal(demo_solo, demo_conc);
  // And the two really are different runs.
  EXPECT_NE(dam_solo.num_fluid(), demo_solo.num_fluid());
}

}  // namespace
}  // namespace sph
