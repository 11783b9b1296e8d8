// The stability envelope's quick subset (validation/stability_cases.py has the full matrix):
// each stiff or extreme scene ends stable, or diverged with a diagnosis that names the check,
// the particle, where and when, or is rejected naming the field; never a crash, a hang or a
// non-finite value in the state.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "server/engine/compile_scene.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

constexpr Real kG = 9.81;
constexpr Real kH = 0.6;    // column height, m
constexpr Real kDx = 0.04;  // spacing, m
const Real kVPeak = std::sqrt(2 * kG * kH);

FluidBlock box_block(Real x0, Real y0, Real x1, Real y1, Real vx = 0, Real vy = 0) {
  FluidBlock b;
  b.shape = BoxShape{{x0, y0, 0}, {x1, y1, 0}};
  b.velocity = {vx, vy, 0};
  return b;
}

// The coarse dam break of the matrix: a 0.6 m column (225 particles) in a 2.4 m x 1.2 m tank.
Scene dam_break(Real c0 = 10 * kVPeak) {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {2.4, 1.2, 0}};
  s.particle_spacing = kDx;
  s.gravity = {0, -kG, 0};
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = c0;
  s.fluid_blocks = {box_block(0, 0, kH, kH)};
  return s;
}

void expect_finite(const State<2>& s) {
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    ASSERT_TRUE(s.x[i].allFinite() && s.v[i].allFinite()) << "particle " << i;
    ASSERT_TRUE(std::isfinite(s.rho[i]) && std::isfinite(s.p[i])) << "particle " << i;
  }
}

bool inside(const Model<2>& m, const State<2>& s) {
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    for (int d = 0; d < 2; ++d) {
      if (s.x[i][d] < m.domain_lo[d] - m.domain_tolerance ||
          s.x[i][d] > m.domain_hi[d] + m.domain_tolerance) {
        return false;
      }
    }
  }
  return true;
}

// Runs to t_end; returns the final state.
State<2> run(const Model<2>& model, Real t_end) {
  State<2> s = make_initial_state(model);
  step_until(model, &s, t_end, {}, 200000);
  return s;
}

void expect_stable(const Model<2>& model, const State<2>& s, Real t_end) {
  EXPECT_FALSE(s.diverged()) << s.diagnosis.message;
  EXPECT_NEAR(s.time, t_end, 1e-9);
  EXPECT_TRUE(inside(model, s));
  expect_finite(s);
}

// A diagnosis names the check, the particle, its position, the step and the time.
void expect_diagnosed(const State<2>& s, DivergenceCheck check, const char* name) {
  ASSERT_TRUE(s.diverged());
  EXPECT_EQ(s.diagnosis.check, check) << s.diagnosis.message;
  const std::string& m = s.diagnosis.message;
  EXPECT_EQ(m.rfind(name, 0), 0u) << m;
  EXPECT_NE(m.find("particle " + std::to_string(s.diagnosis.particle)), std::string::npos) << m;
  EXPECT_NE(m.find(" at ("), std::string::npos) << m;
  EXPECT_NE(m.find("step " + std::to_string(s.diagnosis.step)), std::string::npos) << m;
  EXPECT_NE(m.find("t = "), std::string::npos) << m;
  EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  EXPECT_GE(s.diagnosis.particle, 0);
  EXPECT_EQ(s.diagnosis.step, s.step);
  expect_finite(s);
}

TEST(Stability, StiffFluidWithTheAdaptiveStepStaysStable) {
  auto model = testing::compile_or_die<2>(dam_break(100 * kVPeak));
  const State<2> s = run(*model, 0.1);
  expect_stable(*model, s, 0.1);
  EXPECT_LT(s.last.max_density_error, 5e-3);  // Mach 0.01
}

TEST(Stability, SoftIsothermalFluidStaysStable) {
  Scene scene = dam_break(10 * kVPeak);
  std::get<TaitParams>(scene.fluid.equation_of_state).gamma = 1;
  auto model = testing::compile_or_die<2>(scene);
  expect_stable(*model, run(*model, 0.3), 0.3);
}

TEST(Stability, FixedStepTenTimesTheAcousticLimitIsDiagnosed) {
  Scene scene = dam_break();
  auto probe = testing::compile_or_die<2>(scene);
  scene.time_step = FixedTimeStep{.dt = 10 * probe->smoothing_length / probe->c0};  // Courant number 10
  auto model = testing::compile_or_die<2>(scene);
  const State<2> s = run(*model, 0.4);
  ASSERT_TRUE(s.diverged());
  EXPECT_LT(s.step, 10);
  EXPECT_EQ(s.diagnosis.check, DivergenceCheck::kLeftDomain) << s.diagnosis.message;
  expect_diagnosed(s, DivergenceCheck::kLeftDomain, "LEFT_DOMAIN:");
  EXPECT_TRUE(inside(*model, s));  // left at its last good step
}

TEST(Stability, ViolentImpactsEndStable) {
  for (const WallsChoice& walls : {WallsChoice(SolidParticleWallsParams{}),
                                   WallsChoice(ReflectWallsParams{})}) {
    // A block at 20 m/s into the right wall, and two blocks at 20 m/s into each other.
    for (bool two : {false, true}) {
      Scene scene = dam_break(200);
      scene.walls = walls;
      scene.fluid_blocks = {box_block(1.2, 0.3, 1.6, 0.7, 20)};
      if (two) {
        scene.fluid_blocks = {box_block(0.3, 0.3, 0.7, 0.7, 20),
                              box_block(1.7, 0.3, 2.1, 0.7, -20)};
      }
      auto model = testing::compile_or_die<2>(scene);
      SCOPED_TRACE(std::string(schema::choice_name(walls)) + (two ? ", two blocks" : ", wall"));
      const State<2> s = run(*model, 0.1);
      expect_stable(*model, s, 0.1);
      EXPECT_LT(s.last.max_density_error, 0.3);
    }
  }
}

TEST(Stability, CoincidentBlocksAreDiagnosedAtTheStart) {
  Scene scene = dam_break();
  scene.fluid_blocks.push_back(scene.fluid_blocks[0]);
  auto model = testing::compile_or_die<2>(scene);
  const State<2> s = run(*model, 0.2);
  expect_diagnosed(s, DivergenceCheck::kCompression, "COMPRESSION:");
  EXPECT_EQ(s.step, 0);
  EXPECT_NE(s.diagnosis.message.find("overlap"), std::string::npos) << s.diagnosis.message;
  for (size_t i = 0; i < s.num_fluid(); ++i) EXPECT_EQ(s.v[i], Vec<2>::Zero());
}

TEST(Stability, CoincidentPairAndOneParticleFallToTheFloor) {
  for (int copies : {1, 2}) {
    Scene scene = dam_break();
    scene.fluid_blocks = {};
    for (int k = 0; k < copies; ++k) {
      scene.fluid_blocks.push_back(box_block(1.0, 0.5, 1.0 + kDx, 0.5 + kDx));
    }
    auto model = testing::compile_or_die<2>(scene);
    ASSERT_EQ(model->num_fluid(), static_cast<size_t>(copies));
    const State<2> s = run(*model, 0.5);
    expect_stable(*model, s, 0.5);
    // It fell 0.5 m, bounced off the floor (the wall particles act as a spring) and gained
    // no height; the twins stay together (their pair force is zero at r = 0).
    for (size_t i = 0; i < s.num_fluid(); ++i) {
      EXPECT_LT(s.x[i][1], 0.5 + kDx / 2) << copies;
      EXPECT_GT(s.x[i][1], -model->domain_tolerance) << copies;
      EXPECT_EQ(s.x[i], s.x[0]) << copies;
    }
  }
}

TEST(Stability, ZeroGravityColumnStaysAtRest) {
  Scene scene = dam_break();
  scene.gravity = {0, 0, 0};
  auto model = testing::compile_or_die<2>(scene);
  const State<2> s = run(*model, 0.2);
  expect_stable(*model, s, 0.2);
  EXPECT_LT(s.last.max_speed, 1e-9);
}

TEST(Stability, WideSupportDamBreakFrontSinkingIntoTheFloorIsHeldByTheContactRule) {
  // With support 4 dx the slow (1.3 m/s) front particle sinks towards the 4-layer floor: at the
  // free surface its (clamped) pressure is 0, and so is the push of wall particles that mirror
  // it. Before the walls' contact rule it was half a spacing into the floor by t = 0.08 s
  // (WALL_PENETRATION); now the rule holds it on the face, and counts it. (The wall's pressure
  // should hold it: issue 15.)
  Scene scene = dam_break();
  scene.support_factor = 4;
  scene.kernel = WendlandC2Params{};
  auto model = testing::compile_or_die<2>(scene);
  EXPECT_NEAR(model->domain_tolerance, 3.5 * kDx, 1e-12);  // to the outermost layer
  const State<2> s = run(*model, 0.2);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  EXPECT_GT(s.wall_contacts, 0);
  for (size_t i = 0; i < s.num_fluid(); ++i) {
    ASSERT_GE(s.x[i].y(), 0.0) << "particle " << i;
    ASSERT_FALSE(model->solid_at(s.x[i]).any()) << "particle " << i;
  }
}

TEST(Stability, AbsurdSpeedHitsTheFloorNamingTheParticle) {
  Scene scene = dam_break();
  scene.fluid_blocks[0].velocity = {1e6, 0, 0};
  auto model = testing::compile_or_die<2>(scene);
  const State<2> s = run(*model, 0.1);
  expect_diagnosed(s, DivergenceCheck::kTimeStepFloor, "TIME_STEP_FLOOR:");
  EXPECT_NE(s.diagnosis.message.find("acoustic"), std::string::npos) << s.diagnosis.message;
}

TEST(Stability, StepThatCannotAdvanceTheClockDiverges) {
  // Regression: a step below the resolution of t used to "succeed" forever without time
  // moving, so stepping to an end time never returned.
  Scene scene = dam_break();
  scene.time_step = FixedTimeStep{.dt = 1e-5};
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  s.time = 1e12;  // 1e12 + 1e-5 == 1e12 in double precision
  EXPECT_EQ(step_until(*model, &s, 2e12, {}, 1000), 0);
  ASSERT_TRUE(s.diverged());
  EXPECT_EQ(s.diagnosis.check, DivergenceCheck::kTimeStepFloor);
  EXPECT_NE(s.diagnosis.message.find("does not advance"), std::string::npos) << s.diagnosis.message;
}

TEST(Stability, DegenerateScenesAreRejectedNamingTheField) {
  struct Case {
    const char* field;
    Scene scene;
  };
  std::vector<Case> cases;
  Scene s = dam_break();
  s.fluid_blocks = {box_block(2.5, 0.1, 2.9, 0.5)};
  cases.push_back({"fluid_blocks[0].shape.box", s});
  s = dam_break();
  s.fluid_blocks = {box_block(-0.5, -0.5, 3.0, 2.0)};
  cases.push_back({"fluid_blocks[0].shape.box", s});
  s = dam_break();
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = std::nan("");
  cases.push_back({"fluid.equation_of_state.tait.sound_speed", s});
  // Regression: 1e200 m/s made B infinite and every pressure NaN; 1e308 Pa gave a step of
  // 1e-155 s that never reached any end time.
  s = dam_break();
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 1e200;
  cases.push_back({"fluid.equation_of_state.tait.sound_speed", s});
  s = dam_break();
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 0;
  std::get<TaitParams>(s.fluid.equation_of_state).stiffness = 1e308;
  cases.push_back({"fluid.equation_of_state.tait.stiffness", s});
  s = dam_break();
  s.fluid.equation_of_state = LinearEosParams{.stiffness = 1e300};
  cases.push_back({"fluid.equation_of_state.linear.stiffness", s});
  // A 100 km domain is held on a sparse grid (sparse_grid_test); one past the sparse grid's
  // keys (2^30 cells along an axis) is refused.
  s = dam_break();
  s.domain = {{0, 0, 0}, {1e12, 1e5, 0}};
  s.walls = ReflectWallsParams{};
  cases.push_back({"domain", s});
  for (const Case& c : cases) {
    auto m = compile_scene_as<2>(c.scene);
    ASSERT_FALSE(m.ok()) << c.field;
    EXPECT_EQ(std::string(m.status().message()).rfind(std::string(c.field) + ":", 0), 0u)
        << m.status();
  }
  s.domain = {{0, 0, 0}, {1e5, 1e5, 0}};
  auto sparse = compile_scene_as<2>(s);
  ASSERT_TRUE(sparse.ok()) << sparse.status();
  EXPECT_TRUE((*sparse)->grid.sparse);
  // The largest allowed sound speed still compiles.
  s = dam_break(kMaxSoundSpeed);
  EXPECT_TRUE(compile_scene_as<2>(s).ok());
}

}  // namespace
}  // namespace sph
