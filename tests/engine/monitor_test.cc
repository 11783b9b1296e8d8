// A run that cannot be integrated stops with a diagnosis, leaves a finite state, and refuses
// further steps; it never throws and never hands out NaN.
#include "server/engine/monitor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <tuple>

#include "absl/strings/str_format.h"
#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

template <int Dim>
void expect_finite(const State<Dim>& s) {
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    ASSERT_TRUE(s.x[i].allFinite() && s.v[i].allFinite()) << "particle " << i;
    ASSERT_TRUE(std::isfinite(s.rho[i]) && s.rho[i] > 0) << "particle " << i << " rho " << s.rho[i];
    if (!s.p.empty()) {
      ASSERT_TRUE(std::isfinite(s.p[i])) << "particle " << i << " p " << s.p[i];
    }
  }
}

// Positions, velocities and densities by particle id (a failed step may have re-sorted them).
template <int Dim>
std::map<uint32_t, std::tuple<Vec<Dim>, Vec<Dim>, Real>> by_id(const State<Dim>& s) {
  std::map<uint32_t, std::tuple<Vec<Dim>, Vec<Dim>, Real>> out;
  for (size_t i = 0; i < s.num_fluid(); ++i) out[s.id[i]] = {s.x[i], s.v[i], s.rho[i]};
  return out;
}

TEST(Monitor, FixedStepFarPastTheCflLimitDiverges) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.05;
  Scene scene = scenes::dam_break_2d(opt);
  auto stable = testing::compile_or_die<2>(scene);
  scene.time_step = FixedTimeStep{.dt = 20 * stable->dt_initial};  // 20x the acoustic limit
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

// With continuity density the step that fails has already applied the previous step's density
// update (and made NaN of it here); the diverged state must be the last good one, bit for bit.
TEST(Monitor, AFailedContinuityStepLeavesTheLastGoodStateExactly) {
  // A periodic box (no particle can leave) whose velocity alternates every two particles
  // (v_x = 10 m/s sin(2 pi x / 4 dx)), stepped at 5 times the acoustic limit: the second step
  // applies the first one's density update, which takes the expanding particles below zero.
  Scene scene;
  scene.dimension = 2;
  scene.domain = {{0, 0, 0}, {1, 0.5, 0}};
  scene.periodic = {true, true, false};
  scene.particle_spacing = 0.05;
  scene.gravity = {0, 0, 0};
  std::get<TaitParams>(scene.fluid.equation_of_state).sound_speed = 20;
  scene.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  FluidBlock b;
  b.shape = BoxShape{scene.domain.lo, scene.domain.hi};
  scene.fluid_blocks = {b};
  auto stable = testing::compile_or_die<2>(scene);
  scene.time_step = FixedTimeStep{.dt = 5 * stable->dt_initial};
  scene.monitor.max_compression = 100;
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    s.v[i].x() = 10 * std::sin(2 * M_PI * s.x[i].x() / (4 * scene.particle_spacing));
  }
  State<2> good = copy_state_proper(s);
  int64_t taken = 0;
  while (taken < 5000 && step(*model, &s)) {
    good = copy_state_proper(s);
    ++taken;
  }
  ASSERT_TRUE(s.diverged()) << "a step 20x past the CFL limit should not survive";
  EXPECT_NE(s.diagnosis.check, DivergenceCheck::kNone) << s.diagnosis.message;
  ASSERT_GT(s.step, 0) << "the failed step must be one that applies a density update";
  expect_finite(s);
  EXPECT_EQ(s.step, good.step);
  EXPECT_EQ(s.time, good.time);
  EXPECT_TRUE(by_id(s) == by_id(good)) << "the diverged state differs from the last good one";
}

// One fluid particle at (0.5, 0.025) m (half a spacing above the floor of a 1 m x 1 m tank,
// spacing 0.05 m), thrown at `velocity` with no gravity, stepped at a fixed 4 ms: alone, its
// density is below rho0 and its clamped pressure 0, so nothing pushes it back.
Scene lone_particle(const Vec3& velocity) {
  Scene scene;
  scene.dimension = 2;
  scene.domain = {{0, 0, 0}, {1, 1, 0}};
  scene.particle_spacing = 0.05;
  scene.gravity = {0, 0, 0};
  std::get<TaitParams>(scene.fluid.equation_of_state).sound_speed = 20;
  scene.time_step = FixedTimeStep{.dt = 0.004};
  FluidBlock b;
  b.shape = BoxShape{{0.475, 0, 0}, {0.525, 0.05, 0}};
  b.velocity = velocity;
  scene.fluid_blocks = {b};
  return scene;
}

TEST(Monitor, AParticleIntoAWallsLayersIsAPenetrationNamingTheWall) {
  // 15 m/s down for 4 ms: 1.2 spacings, 0.7 past the floor's face, past the centres of its
  // first layer (0.5) but not of the outermost (1.5), where it would have left the domain.
  auto model = testing::compile_or_die<2>(lone_particle({0, -15, 0}));
  ASSERT_EQ(model->num_fluid(), 1u);
  State<2> s = make_initial_state(*model);
  EXPECT_FALSE(step(*model, &s));
  EXPECT_EQ(s.diagnosis.check, DivergenceCheck::kWallPenetration) << s.diagnosis.message;
  EXPECT_EQ(s.diagnosis.particle, 0);
  EXPECT_TRUE(s.diagnosis.message.starts_with(
      "WALL_PENETRATION: particle 0 entered the wall at y = 0 (the domain's lower y face), 0.7 "
      "particle spacings past its face (among its solid particles) in step 0"))
      << s.diagnosis.message;
  EXPECT_NE(s.diagnosis.message.find("1 fluid particle(s) inside solids"), std::string::npos)
      << s.diagnosis.message;
  EXPECT_EQ(s.x[0], model->x0[0]) << "a diverged state is the last good one";

  // The upper x face, at 30 m/s: 2.4 spacings, past the outermost of the two layers.
  Scene far = lone_particle({0, 0, 0});
  far.fluid_blocks[0].shape = BoxShape{{0.95, 0.5, 0}, {1, 0.55, 0}};
  far.fluid_blocks[0].velocity = {30, 0, 0};
  auto through = testing::compile_or_die<2>(far);
  State<2> t = make_initial_state(*through);
  EXPECT_FALSE(step(*through, &t));
  EXPECT_EQ(t.diagnosis.check, DivergenceCheck::kLeftDomain) << t.diagnosis.message;

  // Between the face and the first layer's centres it is pressed against the wall, not in it:
  // the walls' contact rule puts it back on the face and counts it.
  auto touching = testing::compile_or_die<2>(lone_particle({0, -10, 0}));  // 0.3 past the face
  State<2> u = make_initial_state(*touching);
  EXPECT_TRUE(step(*touching, &u)) << u.diagnosis.message;
  EXPECT_EQ(u.x[0].y(), 0);
  EXPECT_EQ(u.wall_contacts, 1);

  // A reflecting wall holds it: no solid, no penetration.
  Scene reflect = lone_particle({0, -15, 0});
  reflect.walls = ReflectWallsParams{};
  auto held = testing::compile_or_die<2>(reflect);
  State<2> r = make_initial_state(*held);
  EXPECT_TRUE(step(*held, &r)) << r.diagnosis.message;
  EXPECT_GE(r.x[0].y(), 0);
}

TEST(Monitor, AParticleIntoAnObstacleIsAPenetrationNamingIt) {
  // Obstacle 1 fills y in [0.1, 0.3] m under the particle (obstacle 0 is elsewhere); the
  // particle starts 0.025 m above it and moves 0.06 m down in the first step.
  Scene scene = lone_particle({0, -15, 0});
  scene.fluid_blocks[0].shape = BoxShape{{0.475, 0.3, 0}, {0.525, 0.35, 0}};
  scene.obstacles = {SolidBox{.box = {{0.8, 0.8, 0}, {0.9, 0.9, 0}}},
                     SolidBox{.box = {{0.3, 0.1, 0}, {0.7, 0.3, 0}}}};
  auto model = testing::compile_or_die<2>(scene);
  ASSERT_EQ(model->num_fluid(), 1u);
  State<2> s = make_initial_state(*model);
  EXPECT_FALSE(step(*model, &s));
  EXPECT_EQ(s.diagnosis.check, DivergenceCheck::kWallPenetration) << s.diagnosis.message;
  EXPECT_TRUE(s.diagnosis.message.starts_with(
      "WALL_PENETRATION: particle 0 entered obstacles[1], 0.7 particle spacings past its face"))
      << s.diagnosis.message;
}

TEST(Monitor, SoftFluidCompressionIsDiagnosed) {
  // Blocks thrown at 20 m/s at a fluid whose sound speed is 3 m/s.
  Scene scene = scenes::lecture_demo();
  std::get<TaitParams>(scene.fluid.equation_of_state).stiffness = 0;
  std::get<TaitParams>(scene.fluid.equation_of_state).sound_speed = 3;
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
  scene.time_step = AdaptiveTimeStep{};
  // A floor just above the step the scene needs: the first step already violates it.
  auto probe = testing::compile_or_die<2>(scene);
  testing::adaptive(scene).dt_min = 2 * probe->dt_initial;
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
  scene.time_step = FixedTimeStep{.dt = 1e-5 * probe->dt_initial};
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &s, 50), 50) << s.diagnosis.message;
  EXPECT_NEAR(s.time, 50 * std::get<FixedTimeStep>(scene.time_step).dt, 1e-12 * s.time);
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
  // Every stage is timed, and the step's wall time is theirs.
  const StageTimes& t = d.stages;
  for (const double stage : {t.sort, t.neighbors, t.density, t.pressure, t.forces, t.time_step,
                             t.integrate, t.monitor}) {
    EXPECT_GT(stage, 0);
  }
  EXPECT_EQ(d.wall_seconds, t.total());
}

TEST(Monitor, TimeStepChecksBuildTheirMessages) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.05;
  auto model = testing::compile_or_die<2>(scenes::dam_break_2d(opt));
  State<2> s = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &s, 3), 3) << s.diagnosis.message;
  TimeStepChoice dt;
  dt.dt = model->dt_initial;
  dt.reason = DtReason::kAcoustic;
  EXPECT_EQ(check_time_step(*model, s, dt).check, DivergenceCheck::kNone);
  // The caller's limit is not held to the floor, but a step the clock cannot register stops the
  // run whatever set it.
  dt = {.dt = 1e-30, .reason = DtReason::kLimit, .max_speed = 1.5, .max_accel = 2.5};
  s.time = 2;
  Diagnosis d = check_time_step(*model, s, dt);
  EXPECT_EQ(d.check, DivergenceCheck::kTimeStepFloor);
  EXPECT_EQ(d.step, 3);
  EXPECT_EQ(d.particle, -1);
  EXPECT_EQ(d.message,
            "TIME_STEP_FLOOR: time step 1e-30 s (set by the limit criterion, |v|max = 1.5 m/s, "
            "|a|max = 2.5 m/s^2) does not advance the time t = 2 s in step 3");
  // Below the floor: the criterion and the particle that set it are named.
  dt = {.dt = 0.25 * model->dt_floor, .reason = DtReason::kForce, .max_accel = 9.81};
  d = check_time_step(*model, s, dt);
  EXPECT_EQ(d.check, DivergenceCheck::kTimeStepFloor);
  ASSERT_GE(d.particle, 0);
  EXPECT_EQ(d.message.rfind("TIME_STEP_FLOOR: time step ", 0), 0u) << d.message;
  EXPECT_NE(d.message.find("(set by the force criterion, |v|max = 0 m/s, |a|max = 9.81 m/s^2, "
                           "c_max = 0 m/s) fell below the floor"),
            std::string::npos)
      << d.message;
  EXPECT_NE(d.message.find(
                absl::StrFormat("in step 3 (t = 2 s); the limiting particle %d at (", d.particle)),
            std::string::npos)
      << d.message;
}

}  // namespace
}  // namespace sph
