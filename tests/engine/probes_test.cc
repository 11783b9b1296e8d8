// Probes measure what they claim: a tank at rest gives rho0 g depth and the fill height, the
// global probes equal the diagnostics, and probing never changes the trajectory.
#include "server/engine/probes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

ProbeSpec probe(std::string name, ProbeKind kind, Vec3 point = {}, Vec3 direction = {1, 0, 0}) {
  ProbeSpec p;
  p.name = std::move(name);
  switch (kind) {
    case ProbeKind::kPressure:
      p.kind = PressureProbe{point};
      break;
    case ProbeKind::kWaterHeight:
      p.kind = WaterHeightProbe{point};
      break;
    case ProbeKind::kFront:
      p.kind = FrontProbe{direction};
      break;
    case ProbeKind::kKineticEnergy:
      p.kind = KineticEnergyProbe{};
      break;
    case ProbeKind::kMaxDensityError:
      p.kind = MaxDensityErrorProbe{};
      break;
    case ProbeKind::kMeanDensityError:
      p.kind = MeanDensityErrorProbe{};
      break;
    case ProbeKind::kWallPressure:
      p.kind = WallPressureProbe{point};
      break;
  }
  return p;
}

template <int Dim>
std::vector<Real> evaluate(const Model<Dim>& model, const State<Dim>& s, int threads = 1) {
  ProbeScratch<Dim> scratch;
  std::vector<Real> v(model.probes.size());
  Parallel par;
  par.threads = threads;
  evaluate_probes(model, s, par, &scratch, std::span<Real>(v));
  return v;
}

// The hydrostatic tank (2 x 1 m, depth H = 0.9 m, |g| = 1 m/s^2) with probes on x = 1.
struct Tank {
  static constexpr Real kH = 0.9, kG = 1.0, kSpacing = 0.03;
  static constexpr Real kDepthY[3] = {0.2, 0.45, 0.7};  // pressure probe heights, m
  ModelPtr<2> model;
  Tank() {
    Scene scene = scenes::hydrostatic_tank_2d(kSpacing);
    for (int k = 0; k < 3; ++k) {
      scene.probes.push_back(
          probe("p" + std::to_string(k), ProbeKind::kPressure, {1.0, kDepthY[k], 0}));
    }
    scene.probes.push_back(probe("height", ProbeKind::kWaterHeight, {1.0, 0.1, 0}));
    scene.probes.push_back(probe("ke", ProbeKind::kKineticEnergy));
    scene.probes.push_back(probe("max_err", ProbeKind::kMaxDensityError));
    scene.probes.push_back(probe("mean_err", ProbeKind::kMeanDensityError));
    scene.probes.push_back(probe("front", ProbeKind::kFront, {}, {2, 0, 0}));
    scene.probes.push_back(probe("diag", ProbeKind::kFront, {}, {1, 1, 0}));
    model = testing::compile_or_die<2>(scene);
  }
};

TEST(Probes, TankAtRestGivesHydrostaticPressureAndFillHeight) {
  Tank tank;
  const Model<2>& m = *tank.model;
  State<2> s = make_initial_state(m);
  // Step 0 (no step yet): the hydrostatic start already holds rho0 g depth.
  const std::vector<Real> v0 = evaluate(m, s);
  for (int k = 0; k < 3; ++k) {
    const Real expected = m.rho0 * Tank::kG * (Tank::kH - Tank::kDepthY[k]);
    EXPECT_NEAR(v0[k], expected, 0.04 * expected) << "step-0 pressure probe " << k;
  }
  EXPECT_NEAR(v0[3], Tank::kH, 0.5 * Tank::kSpacing) << "step-0 water height";
  std::printf("tank probes at step 0: p = %.1f, %.1f, %.1f Pa, height %.4f m\n", v0[0], v0[1],
              v0[2], v0[3]);

  StepOptions o;
  o.parallel.threads = 2;
  step_until(m, &s, 0.5, o);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  // The column breathes acoustically (period 4 H / c0 = 0.38 s): average over 0.76 s.
  const int samples = 38;
  std::vector<Real> mean(3, 0);
  Real height = 0;
  for (int i = 1; i <= samples; ++i) {
    step_until(m, &s, 0.5 + 0.02 * i, o);
    ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
    const std::vector<Real> v = evaluate(m, s);
    for (int k = 0; k < 3; ++k) {
      // The grid search finds exactly the particles a brute-force sum over all of them does.
      const Real brute = testing::interpolate_pressure(m, s, Vec<2>(1.0, Tank::kDepthY[k]));
      EXPECT_NEAR(v[k], brute, 1e-9 * std::abs(brute)) << "probe " << k << " vs brute force";
      mean[k] += v[k] / samples;
    }
    height += v[3] / samples;
  }
  std::printf("tank probes: p = %.1f, %.1f, %.1f Pa (expected %.0f, %.0f, %.0f), height %.4f m\n",
              mean[0], mean[1], mean[2], 700.0, 450.0, 200.0, height);
  for (int k = 0; k < 3; ++k) {
    const Real expected = m.rho0 * Tank::kG * (Tank::kH - Tank::kDepthY[k]);
    EXPECT_NEAR(mean[k], expected, 0.04 * expected)
        << "mean pressure at y = " << Tank::kDepthY[k] << " m";
  }
  EXPECT_NEAR(height, Tank::kH, 0.5 * Tank::kSpacing) << "mean water height";
}

TEST(Probes, GlobalProbesEqualDiagnosticsAndPositions) {
  Tank tank;
  const Model<2>& m = *tank.model;
  State<2> s = make_initial_state(m);
  StepOptions o;
  o.parallel.threads = 2;
  step_n(m, &s, 20, o);
  ASSERT_FALSE(s.diverged());
  const std::vector<Real> v = evaluate(m, s);
  EXPECT_EQ(v[4], s.last.kinetic_energy);
  EXPECT_EQ(v[5], s.last.max_density_error);
  EXPECT_EQ(v[6], s.last.mean_density_error);
  Real front = -INFINITY, diag = -INFINITY;
  for (const Vec<2>& x : s.x) {
    front = std::max(front, x.x());
    diag = std::max(diag, (x.x() + x.y()) / std::sqrt(2.0));
  }
  EXPECT_EQ(v[7], front) << "the direction is normalised";
  EXPECT_NEAR(v[8], diag, 1e-12);
}

TEST(Probes, ResultDoesNotDependOnThreadCount) {
  Tank tank;
  const Model<2>& m = *tank.model;
  State<2> s = make_initial_state(m);
  EXPECT_EQ(evaluate(m, s, 1), evaluate(m, s, 2)) << "step 0";
  StepOptions o;
  step_n(m, &s, 10, o);
  EXPECT_EQ(evaluate(m, s, 1), evaluate(m, s, 2)) << "after steps";
}

TEST(Probes, WaterHeightWithoutFluidIsTheDomainFloor) {
  Scene scene = scenes::hydrostatic_tank_2d(0.05);
  scene.fluid_blocks[0].shape = BoxShape{{0, 0, 0}, {0.5, 0.5, 0}};
  scene.probes.push_back(probe("dry", ProbeKind::kWaterHeight, {1.5, 0.5, 0}));
  scene.probes.push_back(probe("wet", ProbeKind::kWaterHeight, {0.25, 0.9, 0}));
  auto model = testing::compile_or_die<2>(scene);
  const State<2> s = make_initial_state(*model);
  const std::vector<Real> v = evaluate(*model, s);
  EXPECT_EQ(v[0], 0.0) << "the domain's lower bound along up";
  EXPECT_NEAR(v[1], 0.5, 0.5 * 0.05);
}

// A block of water that is not connected to the floor (a splash above the tank) is not water
// height, and a lone particle (whose summation density is its own) is not water.
TEST(Probes, WaterHeightIgnoresSprayAboveTheColumn) {
  constexpr Real dx = 0.05;
  Scene scene = scenes::hydrostatic_tank_2d(dx);
  scene.fluid_blocks[0].shape = BoxShape{{0, 0, 0}, {2, 0.5, 0}};
  FluidBlock splash;  // 4 x 4 particles, 0.2 m above the surface
  splash.shape = BoxShape{{0.9, 0.7, 0}, {0.9 + 4 * dx, 0.7 + 4 * dx, 0}};
  scene.fluid_blocks.push_back(splash);
  FluidBlock drop;  // one particle over a dry floor
  drop.shape = BoxShape{{1.7, 0.05, 0}, {1.7 + dx, 0.05 + dx, 0}};
  scene.fluid_blocks[0].shape = BoxShape{{0, 0, 0}, {1.5, 0.5, 0}};
  scene.fluid_blocks.push_back(drop);
  scene.probes.push_back(probe("under_splash", ProbeKind::kWaterHeight, {1.0, 0.1, 0}));
  scene.probes.push_back(probe("drop", ProbeKind::kWaterHeight, {1.7 + 0.5 * dx, 0.5, 0}));
  scene.probes.push_back(probe("clear", ProbeKind::kWaterHeight, {0.5, 0.1, 0}));
  auto model = testing::compile_or_die<2>(scene);
  const std::vector<Real> v = evaluate(*model, make_initial_state(*model));
  EXPECT_NEAR(v[0], 0.5, 0.5 * dx) << "the splash 0.2 m above the column is not water";
  EXPECT_NEAR(v[2], 0.5, 0.5 * dx);
  EXPECT_NEAR(v[0], v[2], 1e-9) << "the same column with and without the splash";
  EXPECT_EQ(v[1], 0.0) << "a lone particle over a dry floor";
}

// Over an obstacle the column stands on the obstacle's top; an obstacle above the water is dry.
TEST(Probes, WaterHeightStandsOnObstacles) {
  constexpr Real dx = 0.05;
  Scene scene = scenes::hydrostatic_tank_2d(dx);
  scene.fluid_blocks[0].shape = BoxShape{{0, 0, 0}, {2, 0.5, 0}};
  scene.fluid_blocks[0].hydrostatic = false;
  scene.obstacles.push_back({.box = {{0.4, 0, 0}, {0.6, 0.3, 0}}});
  scene.obstacles.push_back({.box = {{1.4, 0, 0}, {1.6, 0.8, 0}}});
  scene.probes.push_back(probe("wet", ProbeKind::kWaterHeight, {0.5, 0.4, 0}));
  scene.probes.push_back(probe("dry", ProbeKind::kWaterHeight, {1.5, 0.9, 0}));
  scene.probes.push_back(probe("beside", ProbeKind::kWaterHeight, {1.0, 0.9, 0}));
  auto model = testing::compile_or_die<2>(scene);
  EXPECT_EQ(model->probes.probes[0].s_floor, 0.3);
  EXPECT_EQ(model->probes.probes[1].s_floor, 0.8);
  EXPECT_EQ(model->probes.probes[2].s_floor, 0.0) << "a vertical beside the obstacles";
  const std::vector<Real> v = evaluate(*model, make_initial_state(*model));
  EXPECT_NEAR(v[0], 0.5, 0.5 * dx) << "water over the low obstacle";
  EXPECT_EQ(v[1], 0.8) << "the top of the obstacle that stands out of the water";
  EXPECT_NEAR(v[2], 0.5, 0.5 * dx);
}

// A particle flying ahead of the column is spray: the front with the neighbour filter is the
// column's face, without it the particle.
TEST(Probes, FrontIgnoresSprayAhead) {
  constexpr Real dx = 0.05;
  Scene scene = scenes::hydrostatic_tank_2d(dx);
  scene.fluid_blocks[0].shape = BoxShape{{0, 0, 0}, {1, 0.5, 0}};
  FluidBlock drop;
  drop.shape = BoxShape{{1.6, 0.3, 0}, {1.6 + dx, 0.3 + dx, 0}};
  scene.fluid_blocks.push_back(drop);
  scene.probes.push_back(probe("front", ProbeKind::kFront));
  ProbeSpec all = probe("all", ProbeKind::kFront);
  std::get<FrontProbe>(all.kind).min_neighbor_fraction = 0;
  scene.probes.push_back(all);
  auto model = testing::compile_or_die<2>(scene);
  // h = 2 dx: 8 lattice neighbours (|k| < 2), a fifth of them rounded up.
  EXPECT_EQ(model->probes.probes[0].min_neighbors, 2);
  EXPECT_EQ(model->probes.probes[1].min_neighbors, 0);
  const std::vector<Real> v = evaluate(*model, make_initial_state(*model));
  EXPECT_NEAR(v[0], 1 - 0.5 * dx, 1e-9) << "the column's last particles";
  EXPECT_NEAR(v[1], 1.6 + 0.5 * dx, 1e-9) << "the drop";
  EXPECT_EQ(evaluate(*model, make_initial_state(*model), 2), v) << "thread count";
}

// A sensor on the floor reads the bottom pressure rho0 g H; one on the side wall reads
// rho0 g (H - y); one above the water is dry (NaN). The plain pressure probe at the floor reads
// the fluid a third of a support radius up: the extrapolation to the face is what a transducer
// in the wall measures. (With walls whose particles keep the rest density, the fluid's own
// pressure next to the wall is too low, and the sensor reads that: the walls of Adami et al.
// give the fluid the right pressure to read.)
TEST(Probes, WallPressureSensorReadsTheFacePressure) {
  constexpr Real dx = 0.02, H = 0.9, g = 1.0;
  Scene scene = scenes::hydrostatic_tank_2d(dx);
  scene.boundary.pressure = ExtrapolatedPressure{};
  scene.probes.push_back(probe("floor", ProbeKind::kWallPressure, {1.0, 0.004, 0}));
  ProbeSpec disc = probe("floor_disc", ProbeKind::kWallPressure, {1.0, 0, 0});
  std::get<WallPressureProbe>(disc.kind).diameter = 0.2;
  scene.probes.push_back(disc);
  scene.probes.push_back(probe("side", ProbeKind::kWallPressure, {2.0, 0.3, 0}));
  scene.probes.push_back(probe("dry", ProbeKind::kWallPressure, {0.0, 0.97, 0}));
  scene.probes.push_back(probe("interp", ProbeKind::kPressure, {1.0, 0.0, 0}));
  auto model = testing::compile_or_die<2>(scene);
  const CompiledProbe<2>& c = model->probes.probes[0];
  EXPECT_EQ(c.point, Vec<2>(1.0, 0.0)) << "snapped onto the floor";
  EXPECT_EQ(c.axis, Vec<2>(0, 1)) << "the floor's normal into the fluid";
  EXPECT_EQ(model->probes.probes[2].axis, Vec<2>(-1, 0));
  EXPECT_EQ(model->probes.probes[1].samples.size(), 41u) << "0.2 m at a quarter of 0.02 m";
  State<2> s = make_initial_state(*model);
  const Real p_floor = model->rho0 * g * H, p_side = model->rho0 * g * (H - 0.3);
  std::vector<Real> v = evaluate(*model, s);
  EXPECT_TRUE(std::isnan(v[3])) << "above the water: dry, not 0 Pa";
  // The column breathes acoustically (period 4 H / c0 = 0.38 s): average over two periods.
  StepOptions o;
  o.parallel.threads = 2;
  step_until(*model, &s, 0.4, o);
  std::vector<Real> mean(5, 0);
  const int samples = 38;
  for (int i = 1; i <= samples; ++i) {
    step_until(*model, &s, 0.4 + 0.02 * i, o);
    ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
    v = evaluate(*model, s);
    EXPECT_TRUE(std::isnan(v[3])) << "dry at t = " << s.time;
    for (int k : {0, 1, 2, 4}) mean[k] += v[k] / samples;
  }
  std::printf(
      "wall sensors, mean over 0.4-1.16 s: floor %.2f, disc %.2f, side %.2f (exact %.0f, "
      "%.0f); interpolated at the floor %.2f Pa\n",
      mean[0], mean[1], mean[2], p_floor, p_side, mean[4]);
  // A point reads the particle-scale pressure pattern next to the wall (some %); a disc of
  // ten spacings averages it out, as a transducer's face does.
  EXPECT_NEAR(mean[0], p_floor, 0.05 * p_floor) << "a point sensor";
  EXPECT_NEAR(mean[1], p_floor, 0.01 * p_floor) << "the disc";
  EXPECT_NEAR(mean[2], p_side, 0.01 * p_floor);
  EXPECT_LT(std::abs(mean[0] - p_floor), std::abs(mean[4] - p_floor))
      << "extrapolated to the face, not read a third of a support up";
}

TEST(Probes, ThreeDimensionalUpIsMinusGravity) {
  Scene scene = scenes::dam_break_3d({.spacing = 0.1}, false);
  scene.probes.push_back(probe("h", ProbeKind::kWaterHeight, {0.5, 1.0, 0.5}));
  auto model = testing::compile_or_die<3>(scene);
  const std::vector<Real> v = evaluate(*model, make_initial_state(*model));
  // The column is 2 m tall along y (gravity -y).
  EXPECT_NEAR(v[0], 2.0, 0.5 * 0.1);
}

TEST(Probes, DoNotChangeTheTrajectory) {
  Scene plain = scenes::dam_break_2d({.spacing = 0.05});
  Scene probed = plain;
  probed.probes.push_back(probe("front", ProbeKind::kFront));
  probed.probes.push_back(probe("height", ProbeKind::kWaterHeight, {0.05, 0.1, 0}));
  probed.probes.push_back(probe("p", ProbeKind::kPressure, {0.05, 0.05, 0}));
  probed.probes.push_back(probe("ke", ProbeKind::kKineticEnergy));
  auto a = testing::compile_or_die<2>(plain);
  auto b = testing::compile_or_die<2>(probed);
  State<2> sa = make_initial_state(*a), sb = make_initial_state(*b);
  ProbeScratch<2> scratch;
  std::vector<Real> values(4);
  StepOptions o;
  o.parallel.threads = 2;
  evaluate_probes(*b, sb, o.parallel, &scratch, std::span<Real>(values));
  for (int i = 0; i < 60; ++i) {
    ASSERT_TRUE(step(*a, &sa, o));
    ASSERT_TRUE(step(*b, &sb, o));
    evaluate_probes(*b, sb, o.parallel, &scratch, std::span<Real>(values));
  }
  ASSERT_EQ(sa.x.size(), sb.x.size());
  EXPECT_EQ(0, std::memcmp(sa.x.data(), sb.x.data(), sa.x.size() * sizeof(Vec<2>)));
  EXPECT_EQ(0, std::memcmp(sa.v.data(), sb.v.data(), sa.v.size() * sizeof(Vec<2>)));
  EXPECT_EQ(sa.time, sb.time);
  EXPECT_GT(values[0], 0.9) << "the front, near the column's face";
}

absl::Status compile_with(const std::vector<ProbeSpec>& probes, int64_t every = 1, int dim = 2) {
  Scene s = dim == 2 ? scenes::hydrostatic_tank_2d(0.05) : scenes::dam_break_3d({.spacing = 0.1});
  s.probes = probes;
  s.probe_every_steps = every;
  return compile_scene(s).status();
}

void expect_error(const absl::Status& st, const std::string& prefix) {
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << st;
  EXPECT_EQ(std::string(st.message()).substr(0, prefix.size()), prefix) << st;
}

TEST(Probes, ValidationNamesTheField) {
  const ProbeSpec ke = probe("ke", ProbeKind::kKineticEnergy);
  EXPECT_TRUE(compile_with({ke}).ok());
  EXPECT_TRUE(compile_with({ke}, 1).ok()) << "every step";
  expect_error(compile_with({ke}, 0), "probe_every_steps: must be >= 1, got 0");
  expect_error(compile_with({ke}, -1), "probe_every_steps: must be >= 1");
  expect_error(compile_with({probe("", ProbeKind::kKineticEnergy)}),
               "probes[0].name: must be 1-64");
  expect_error(compile_with({probe("a b", ProbeKind::kKineticEnergy)}), "probes[0].name:");
  expect_error(compile_with({probe(std::string(65, 'a'), ProbeKind::kKineticEnergy)}),
               "probes[0].name:");
  EXPECT_TRUE(compile_with({probe(std::string(64, 'a'), ProbeKind::kKineticEnergy)}).ok());
  expect_error(compile_with({ke, ke}), "probes[1].name: \"ke\" is already the name of probes[0]");
  expect_error(compile_with({probe("p", ProbeKind::kPressure, {2.5, 0.5, 0})}),
               "probes[0].kind.pressure.point: must lie inside the domain: x = 2.5");
  expect_error(compile_with({probe("p", ProbeKind::kWaterHeight, {1, -0.1, 0})}),
               "probes[0].kind.water_height.point: must lie inside the domain: y = -0.1");
  expect_error(compile_with({probe("p", ProbeKind::kPressure, {1, 0.5, 0.1})}),
               "probes[0].kind.pressure.point.z: must be 0 in a 2D scene");
  expect_error(compile_with({probe("p", ProbeKind::kPressure, {NAN, 0.5, 0})}),
               "probes[0].kind.pressure.point.x: must be finite");
  expect_error(compile_with({probe("f", ProbeKind::kFront, {}, {0, 0, 0})}),
               "probes[0].kind.front.direction: must be non-zero");
  expect_error(compile_with({probe("f", ProbeKind::kFront, {}, {1, 0, 1})}),
               "probes[0].kind.front.direction.z: must be 0 in a 2D scene");
  EXPECT_TRUE(compile_with({probe("f", ProbeKind::kFront, {}, {1, 0, 1})}, 1, 3).ok());
  std::vector<ProbeSpec> many;
  for (int i = 0; i <= 256; ++i) many.push_back({"k" + std::to_string(i), ke.kind});
  expect_error(compile_with(many), "probes: at most 256, got 257");
  many.pop_back();
  EXPECT_TRUE(compile_with(many).ok());
}

TEST(Probes, WaterHeightRefusesUpAlongAPeriodicAxis) {
  Scene s = scenes::hydrostatic_tank_2d(0.05);
  s.periodic = {false, true, false};
  s.domain.hi.y = 1.0;
  s.probes.push_back(probe("h", ProbeKind::kWaterHeight, {1, 0.5, 0}));
  expect_error(compile_scene(s).status(), "probes[0].kind: water_height");
}

TEST(Probes, WallPressureSensorMustSitOnOneFace) {
  const auto sensor = [](Vec3 point, Real diameter) {
    ProbeSpec p = probe("s", ProbeKind::kWallPressure, point);
    std::get<WallPressureProbe>(p.kind).diameter = diameter;
    return p;
  };
  EXPECT_TRUE(compile_with({sensor({1, 0, 0}, 0.1)}).ok());
  EXPECT_TRUE(compile_with({sensor({1, 0.02, 0}, 0)}).ok()) << "within half a spacing (0.025)";
  expect_error(compile_with({sensor({1, 0.03, 0}, 0)}),
               "probes[0].kind.wall_pressure.point: (1, 0.03) must lie on a wall or an obstacle "
               "face");
  expect_error(compile_with({sensor({0, 0, 0}, 0)}),
               "probes[0].kind.wall_pressure.point: (0, 0) is as near to 2 faces (the wall x = 0 "
               "and the wall y = 0)");
  // Near a corner, the nearer face takes it: 0.01 m from x = 0, on y = 0.
  EXPECT_TRUE(compile_with({sensor({0.01, 0, 0}, 0)}).ok());
  expect_error(compile_with({sensor({1.95, 0, 0}, 0.2)}),
               "probes[0].kind.wall_pressure.diameter: the disc of diameter 0.2 m about (1.95, 0) "
               "runs off the wall y = 0 along x");
  expect_error(compile_with({sensor({1, 0, 0}, -1)}),
               "probes[0].kind.wall_pressure.diameter: must be");
  // An obstacle's face, in 3D: the disc lies in the face's plane.
  Scene s = scenes::dam_break_3d({.spacing = 0.1}, true);
  ASSERT_FALSE(s.obstacles.empty());
  const Box b = s.obstacles[0].box;
  s.probes = {sensor({b.hi.x, 0.5 * (b.lo.y + b.hi.y), 0.5 * (b.lo.z + b.hi.z)}, 0.05)};
  auto m = testing::compile_or_die<3>(s);
  const CompiledProbe<3>& c = m->probes.probes[0];
  EXPECT_EQ(c.axis, Vec<3>(1, 0, 0));
  for (const Vec<3>& q : c.samples) {
    EXPECT_EQ(q.x(), b.hi.x);
    EXPECT_LE(std::hypot(q.y() - c.point.y(), q.z() - c.point.z()), 0.025 + 1e-12);
  }
  EXPECT_GT(c.samples.size(), 1u);
}

TEST(Probes, CompiledIntoTheModel) {
  Tank tank;
  const Model<2>& m = *tank.model;
  EXPECT_TRUE(m.terms.probes);
  ASSERT_EQ(m.probes.size(), 9u);
  EXPECT_EQ(m.probes.names[3], "height");
  EXPECT_EQ(m.probes.every_steps, 1);
  EXPECT_EQ(m.probes.probes[3].axis, Vec<2>(0, 1));
  EXPECT_EQ(m.probes.probes[3].s_lo, 0.0);
  EXPECT_EQ(m.probes.probes[3].s_hi, 1.0);
  auto plain = testing::compile_or_die<2>(scenes::hydrostatic_tank_2d(0.05));
  EXPECT_FALSE(plain->terms.probes);
  EXPECT_TRUE(plain->probes.empty());
}

}  // namespace
}  // namespace sph
