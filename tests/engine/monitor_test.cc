// A run that cannot be integrated stops with a diagnosis, leaves a finite state, and refuses
// further steps; it never throws and never hands out NaN.
#include <gtest/gtest.h>

#include <cmath>

#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

template <int Dim>
void expect_finite(const State<Dim>& s) {
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    ASSERT_TRUE(s.x[i].allFinite() && s.v[i].allFinite()) << "particle " << i;
  }
}

TEST(Monitor, FixedStepFarPastTheCflLimitDiverges) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.05;
  Scene scene = scenes::dam_break_2d(opt);
  auto stable = testing::compile_or_die<2>(scene);
  scene.time_step.mode = TimeStepMode::kFixed;
  scene.time_step.dt = 20 * stable->dt_initial;  // 20x the acoustic limit
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  const int64_t taken = step_n(*model, &s, 5000);
  ASSERT_LT(taken, 5000) << "a step 20x past the CFL limit should not survive";
  ASSERT_TRUE(s.diverged());
  EXPECT_NE(s.diagnosis.check, DivergenceCheck::kNone);
  EXPECT_FALSE(s.diagnosis.message.empty());
  EXPECT_EQ(s.diagnosis.step, taken);
  EXPECT_GE(s.diagnosis.particle, 0);
  expect_finite(s);
  // A diverged state stays put.
  const Vec<2> x0 = s.x[0];
  EXPECT_FALSE(step(*model, &s));
  EXPECT_EQ(s.x[0], x0);
}

TEST(Monitor, SoftFluidCompressionIsDiagnosed) {
  // Blocks thrown at 20 m/s at a fluid whose sound speed is 3 m/s.
  Scene scene = scenes::lecture_demo();
  scene.fluid.tait_stiffness = 0;
  scene.fluid.sound_speed = 3;
  scene.monitor.max_compression = 0.2;
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  step_until(*model, &s, 2.0);
  ASSERT_TRUE(s.diverged());
  EXPECT_EQ(s.diagnosis.check, DivergenceCheck::kCompression) << s.diagnosis.message;
  EXPECT_NE(s.diagnosis.message.find("monitor.max_compression"), std::string::npos);
  expect_finite(s);
}

TEST(Monitor, TimeStepFloorIsDiagnosed) {
  Scene scene = scenes::lecture_demo();
  scene.time_step.mode = TimeStepMode::kAdaptive;
  scene.time_step.dt = 0;
  // A floor just above the step the scene needs: the first step already violates it.
  auto probe = testing::compile_or_die<2>(scene);
  scene.time_step.dt_min = 2 * probe->dt_initial;
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  EXPECT_FALSE(step(*model, &s));
  EXPECT_EQ(s.diagnosis.check, DivergenceCheck::kTimeStepFloor);
  EXPECT_NE(s.diagnosis.message.find("floor"), std::string::npos);
  EXPECT_EQ(s.step, 0);
}

TEST(Monitor, TinyFixedStepIsNotADivergence) {
  // The adaptive floor does not apply to a step the user fixed, however small.
  scenes::DamBreakOptions opt;
  opt.spacing = 0.05;
  Scene scene = scenes::dam_break_2d(opt);
  auto probe = testing::compile_or_die<2>(scene);
  scene.time_step.mode = TimeStepMode::kFixed;
  scene.time_step.dt = 1e-5 * probe->dt_initial;
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &s, 50), 50) << s.diagnosis.message;
  EXPECT_NEAR(s.time, 50 * scene.time_step.dt, 1e-12 * s.time);
  EXPECT_EQ(s.last.dt_reason, DtReason::kFixed);
}

TEST(Monitor, InitialStateReportsItsThrowSpeedAndEnergy) {
  auto model = testing::compile_or_die<2>(scenes::lecture_demo());
  const State<2> s = make_initial_state(*model);
  // Blocks of 1500 and 1200 particles thrown at |(-5, -10)| and 20 m/s.
  Real ke = 0;
  for (size_t i = 0; i < s.num_fluid(); ++i) ke += 0.5 * s.m[i] * s.v[i].squaredNorm();
  EXPECT_NEAR(s.last.kinetic_energy, ke, 1e-9 * ke);
  EXPECT_GT(ke, 0);
  EXPECT_DOUBLE_EQ(s.last.max_speed, 20.0);
  EXPECT_EQ(s.last.step, 0);
}

TEST(Monitor, StableRunReportsDiagnostics) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.05;
  auto model = testing::compile_or_die<2>(scenes::dam_break_2d(opt));
  State<2> s = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &s, 200), 200) << s.diagnosis.message;
  const Diagnostics& d = s.last;
  EXPECT_EQ(d.step, 200);
  EXPECT_NEAR(d.time, s.time, 0);
  EXPECT_GT(d.dt, 0);
  EXPECT_EQ(d.num_fluid, static_cast<int64_t>(model->num_fluid()));
  EXPECT_EQ(d.num_solid, static_cast<int64_t>(model->num_solid()));
  EXPECT_GT(d.max_speed, 0);
  // Kinetic energy is what it says it is.
  Real ke = 0;
  for (size_t i = 0; i < s.num_fluid(); ++i) ke += 0.5 * s.m[i] * s.v[i].squaredNorm();
  EXPECT_NEAR(d.kinetic_energy, ke, 1e-9 * ke);
  EXPECT_GE(d.max_density_error, d.mean_density_error);
  EXPECT_LT(d.max_density_error, 0.05);  // c0 = 10 sqrt(2 g H) keeps it to a few per cent
  EXPECT_GT(d.wall_seconds, 0);
}

}  // namespace
}  // namespace sph
