// The adaptive step follows the signal speed the flow actually has: the sound speed of the most
// compressed particle (Tait), the particles' speed, and Monaghan's artificial-viscosity terms.
#include "server/engine/time_step.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// Two particles 1.5 spacings apart in an open periodic-free box, no gravity.
Scene pair_scene() {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {1, 1, 0}};
  s.particle_spacing = 0.02;
  s.gravity = {0, 0, 0};
  s.walls = ReflectWallsParams{};
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 50;
  FluidBlock a, b;
  a.shape = BoxShape{{0.5, 0.5, 0}, {0.52, 0.52, 0}};
  b.shape = BoxShape{{0.53, 0.5, 0}, {0.55, 0.52, 0}};
  s.fluid_blocks = {a, b};
  return s;
}

// A state ready for choose_time_step: sorted, with density, pressure and forces.
State<2> prepared(const Model<2>& model) {
  State<2> s = make_initial_state(model);
  EXPECT_TRUE(step(model, &s)) << s.diagnosis.message;
  return s;
}

TEST(TimeStep, AtRestTheAcousticStepIsCflTimesLOverC0) {
  auto model = testing::compile_or_die<2>(pair_scene());
  State<2> s = prepared(*model);
  for (auto& v : s.v) v.setZero();
  for (auto& a : s.a) a.setZero();
  for (auto& r : s.rho) r = model->rho0;
  const TimeStepChoice c = choose_time_step(*model, {}, s);
  EXPECT_EQ(c.reason, DtReason::kAcoustic);
  EXPECT_DOUBLE_EQ(c.dt, 0.4 * model->smoothing_length / 50);
  EXPECT_DOUBLE_EQ(c.max_sound_speed, 50);
}

TEST(TimeStep, CompressionRaisesTheTaitSoundSpeed) {
  // c_i = c0 (rho_i/rho0)^((gamma-1)/2): 1.5^3 = 3.375 c0 at 50 % compression with gamma 7.
  auto model = testing::compile_or_die<2>(pair_scene());
  State<2> s = prepared(*model);
  for (auto& v : s.v) v.setZero();
  for (auto& a : s.a) a.setZero();
  for (auto& r : s.rho) r = model->rho0;
  s.rho[1] = 1.5 * model->rho0;
  s.rho[0] = 0.5 * model->rho0;  // expansion never lowers the signal speed below c0
  const TimeStepChoice c = choose_time_step(*model, {}, s);
  EXPECT_NEAR(c.max_sound_speed, 50 * 3.375, 1e-9);
  EXPECT_NEAR(c.dt, 0.4 * model->smoothing_length / (50 * 3.375), 1e-15);
  EXPECT_EQ(limiting_particle(*model, s, c.reason), 1);

  Scene linear = pair_scene();
  linear.fluid.equation_of_state = LinearEosParams{.stiffness = 2500};  // c0 = 50 m/s at any density
  auto lm = testing::compile_or_die<2>(linear);
  State<2> ls = prepared(*lm);
  for (auto& r : ls.rho) r = 1.5 * lm->rho0;
  EXPECT_DOUBLE_EQ(choose_time_step(*lm, {}, ls).max_sound_speed, 50);
}

TEST(TimeStep, ArtificialViscosityAddsAlphaAndBetaSignalTerms) {
  Scene scene = pair_scene();
  scene.fluid.viscosity = ArtificialViscosityParams{.alpha = 1, .beta = 2};
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = prepared(*model);
  for (auto& a : s.a) a.setZero();
  for (auto& r : s.rho) r = model->rho0;
  // Receding: only alpha counts. dt = cfl l / (c0 + |v|max + 0.6 alpha c0).
  s.v[0] = {-1, 0};
  s.v[1] = {1, 0};
  const Real l = model->smoothing_length;
  const auto apart = choose_time_step(*model, {}, s);
  EXPECT_NEAR(apart.dt, 0.4 * l / (50 + 1 + 0.6 * 50), 1e-15);
  // Approaching: + 0.6 beta max mu, mu = l |v_ij . r_ij| / (r^2 + 0.01 l^2).
  const Vec<2> r = s.x[0] - s.x[1];
  s.v[0] = 1 * r.normalized() * -1;
  s.v[1] = 1 * r.normalized();
  const Real mu = l * 2 * r.norm() / (r.squaredNorm() + 0.01 * l * l);
  const auto closing = choose_time_step(*model, {}, s);
  EXPECT_NEAR(closing.dt, 0.4 * l / (50 + 1 + 0.6 * 50 + 0.6 * 2 * mu), 1e-15);
  EXPECT_LT(closing.dt, apart.dt);
}

// Step 0's diagnostics name the criterion that chose the first step (dt_initial), as every later
// step's do; it was kFixed in every scene.
TEST(TimeStep, StepZeroReportsTheCriterionOfTheFirstStep) {
  const auto reason_at_step_0 = [](const Scene& scene) {
    auto model = testing::compile_or_die<2>(scene);
    const State<2> s = make_initial_state(*model);
    EXPECT_EQ(s.last.dt, model->dt_initial);
    EXPECT_EQ(s.last.dt_reason, initial_dt_reason(*model));
    return s.last.dt_reason;
  };
  EXPECT_EQ(reason_at_step_0(pair_scene()), DtReason::kAcoustic);
  Scene viscous = pair_scene();
  viscous.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = 1};  // l^2/8 s
  EXPECT_EQ(reason_at_step_0(viscous), DtReason::kViscous);
  Scene capped = pair_scene();
  std::get<AdaptiveTimeStep>(capped.time_step).dt_max = 1e-6;
  EXPECT_EQ(reason_at_step_0(capped), DtReason::kCap);
  Scene fixed = pair_scene();
  fixed.time_step = FixedTimeStep{.dt = 1e-5};
  EXPECT_EQ(reason_at_step_0(fixed), DtReason::kFixed);
}

// ---- Which particle set the step (TimeStepChoice::particle, Diagnostics::dt_particle) ----

TEST(TimeStep, TheDensestParticleSetsTheStepWhenCompressionDominates) {
  auto model = testing::compile_or_die<2>(pair_scene());
  State<2> s = prepared(*model);
  for (auto& v : s.v) v.setZero();
  for (auto& a : s.a) a.setZero();
  for (auto& r : s.rho) r = model->rho0;
  s.rho[1] = 1.5 * model->rho0;  // c_max - c0 = 119 m/s, no particle moves
  ASSERT_EQ(s.num_fluid(), 2u);
  s.v[0] = Vec<2>(3, 4);  // 5 m/s: less than compression adds
  TimeStepChoice c = choose_time_step(*model, {}, s);
  EXPECT_EQ(c.reason, DtReason::kAcoustic);
  EXPECT_EQ(c.particle, 1);
  EXPECT_EQ(c.particle_x.x, s.x[1][0]);
  EXPECT_EQ(c.particle_x.y, s.x[1][1]);
  EXPECT_EQ(c.dt_acoustic, c.dt);
  s.v[0] = Vec<2>(300, 400);  // 500 m/s: now the fastest particle dominates
  c = choose_time_step(*model, {}, s);
  EXPECT_EQ(c.particle, 0);
}

// A block at rest with no gravity, one particle thrown at 20 m/s (c0 = 50): the step is
// acoustic and its diagnostics name that particle, by id, where it was at the step's start, on
// one thread and on two.
TEST(TimeStep, DiagnosticsNameTheFastParticle) {
  Scene scene = pair_scene();
  scene.fluid_blocks.resize(1);
  std::get<BoxShape>(scene.fluid_blocks[0].shape) = {{0.3, 0.3, 0}, {0.6, 0.6, 0}};
  auto model = testing::compile_or_die<2>(scene);
  for (const int threads : {1, 2}) {
    State<2> s = make_initial_state(*model);
    StepOptions o;
    o.parallel.threads = threads;
    ASSERT_EQ(step_n(*model, &s, 3, o), 3) << s.diagnosis.message;
    const uint32_t fast_id = 77;
    size_t k = 0;
    while (s.id[k] != fast_id) ++k;
    s.v[k] = Vec<2>(0, 20);
    const Vec<2> x0 = s.x[k];
    ASSERT_TRUE(step(*model, &s, o)) << s.diagnosis.message;
    EXPECT_EQ(s.last.dt_reason, DtReason::kAcoustic);
    EXPECT_EQ(s.last.dt_particle, fast_id) << threads << " threads";
    EXPECT_EQ(s.last.dt_particle_position.x, x0[0]);
    EXPECT_EQ(s.last.dt_particle_position.y, x0[1]);
    EXPECT_EQ(s.last.dt_particle_position.z, 0);
    EXPECT_EQ(s.last.dt_acoustic, s.last.dt);
    EXPECT_NEAR(s.last.dt, 0.4 * model->smoothing_length / (50 + 20), 0.05 * s.last.dt);
    EXPECT_GT(s.last.dt_force, s.last.dt);
  }
}

// Gravity of 1e5 m/s^2 makes the force bound the smaller: the step is FORCE, and the particle it
// names has the largest |a| of the step.
TEST(TimeStep, DiagnosticsNameTheParticleOfLargestAcceleration) {
  Scene scene = pair_scene();
  scene.fluid_blocks.resize(1);
  std::get<BoxShape>(scene.fluid_blocks[0].shape) = {{0.3, 0, 0}, {0.6, 0.3, 0}};
  scene.gravity = {0, -1e5, 0};
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &s, 2), 2) << s.diagnosis.message;
  EXPECT_EQ(s.last.dt_reason, DtReason::kForce);
  ASSERT_GE(s.last.dt_particle, 0);
  size_t k = 0;
  while (s.id[k] != s.last.dt_particle) ++k;
  Real a2max = 0;
  for (const auto& a : s.a) a2max = std::max(a2max, a.squaredNorm());
  EXPECT_EQ(s.a[k].squaredNorm(), a2max);
  EXPECT_EQ(s.last.dt_force, s.last.dt);
  EXPECT_DOUBLE_EQ(s.last.dt, 0.25 * std::sqrt(model->smoothing_length / std::sqrt(a2max)));
  EXPECT_GT(s.last.dt_acoustic, s.last.dt);
}

TEST(TimeStep, NoParticleSetsAFixedOrCappedStep) {
  Scene fixed = pair_scene();
  fixed.time_step = FixedTimeStep{.dt = 1e-5};
  auto model = testing::compile_or_die<2>(fixed);
  State<2> s = make_initial_state(*model);
  ASSERT_TRUE(step(*model, &s));
  EXPECT_EQ(s.last.dt_reason, DtReason::kFixed);
  EXPECT_EQ(s.last.dt_particle, -1);
  EXPECT_EQ(s.last.dt_acoustic, 0);
  Scene capped = pair_scene();
  std::get<AdaptiveTimeStep>(capped.time_step).dt_max = 1e-6;
  model = testing::compile_or_die<2>(capped);
  s = make_initial_state(*model);
  ASSERT_TRUE(step(*model, &s));
  EXPECT_EQ(s.last.dt_reason, DtReason::kCap);
  EXPECT_EQ(s.last.dt_particle, -1);
  EXPECT_GT(s.last.dt_acoustic, s.last.dt);  // the bound it capped
}

}  // namespace
}  // namespace sph
