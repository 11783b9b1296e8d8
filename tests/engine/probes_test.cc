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
