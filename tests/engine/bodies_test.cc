// Moving and floating bodies (server/engine/bodies.h): a scene without bodies steps as before,
// bit for bit; kinematic bodies push the fluid and keep it out; dynamic bodies move under the
// fluid's forces and gravity, conserve momentum with the fluid, float at Archimedes' draft and
// rest on the floor.
#include "server/engine/bodies.h"

#include <gtest/gtest.h>

#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <map>
#include <utility>

#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// FNV-1a over the bytes of the state proper's arrays and the clock.
template <int Dim>
uint64_t state_hash(const State<Dim>& s) {
  uint64_t h = 1469598103934665603ull;
  const auto add = [&](const void* p, size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (size_t k = 0; k < n; ++k) h = (h ^ b[k]) * 1099511628211ull;
  };
  add(&s.time, sizeof s.time);
  add(s.x.data(), s.x.size() * sizeof s.x[0]);
  add(s.v.data(), s.v.size() * sizeof s.v[0]);
  add(s.rho.data(), s.rho.size() * sizeof(Real));
  add(s.id.data(), s.id.size() * sizeof(uint32_t));
  return h;
}

template <int Dim>
uint64_t run_hash(const Scene& scene, int steps, int threads) {
  auto model = testing::compile_or_die<Dim>(scene);
  State<Dim> s = make_initial_state(*model);
  StepOptions o;
  o.parallel.threads = threads;
  EXPECT_EQ(step_n(*model, &s, steps, o), steps) << s.diagnosis.message;
  return state_hash(s);
}

// Scenes without bodies step to the bits they stepped to before bodies existed: the hashes were
// taken on main (ed1a0f3) with this build's instruction set (x86-64-v3, the project's default),
// before any body code was added. Another SPH_ARCH gives other bits, so the check runs only there.
TEST(Bodies, ScenesWithoutBodiesStepAsBefore) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.04;
  opt.viscosity = LaminarViscosityParams{.kinematic_viscosity = 0.01};
  const uint64_t dam2 = run_hash<2>(scenes::dam_break_2d(opt), 300, 2);
  scenes::DamBreakOptions opt3;
  opt3.spacing = 0.1;
  const uint64_t dam3 = run_hash<3>(scenes::dam_break_3d(opt3, true), 60, 2);
  const uint64_t demo = run_hash<2>(scenes::lecture_demo(), 200, 1);
  std::printf("hashes: dam2 %016" PRIx64 " dam3 %016" PRIx64 " demo %016" PRIx64 "\n", dam2, dam3,
              demo);
#if defined(__AVX2__) && defined(__FMA__) && !defined(__AVX512F__)
  EXPECT_EQ(dam2, 0xa6f15895bd17eaaeull);
  EXPECT_EQ(dam3, 0x9c14b6fc36b1df91ull);
  EXPECT_EQ(demo, 0xb4c059aa3dccfa22ull);
#else
  GTEST_SKIP() << "the stored hashes are for an x86-64-v3 build";
#endif
}

// A 2D or 3D tank of still water at hydrostatic rest: [0, width] x [0, height] (x [0, width] in
// 3D, depth along y in 2D and z in 3D), water `depth` deep.
Scene tank(int dim, Real dx, Real width, Real height, Real depth, Real g = 9.81) {
  Scene s;
  s.dimension = dim;
  s.particle_spacing = dx;
  const int up = dim - 1;
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {width, dim == 2 ? height : width, dim == 3 ? height : 0};
  s.gravity = {0, 0, 0};
  s.gravity[up] = -g;
  s.fluid.equation_of_state = TaitParams{.gamma = 7, .sound_speed = 10 * std::sqrt(2 * g * depth)};
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.1};
  Vec3 hi = s.domain.hi;
  hi[up] = depth;
  FluidBlock b = testing::box_block({0, 0, 0}, hi);
  b.hydrostatic = true;
  s.fluid_blocks.push_back(b);
  return s;
}

BodySpec box_body(const Vec3& center, const Vec3& size, BodyMotionChoice motion) {
  BodySpec b;
  b.shape = BodyBoxShape{.size = size};
  b.center = center;
  b.motion = motion;
  return b;
}
BodySpec sphere_body(const Vec3& center, Real radius, BodyMotionChoice motion) {
  BodySpec b;
  b.shape = BodySphereShape{.radius = radius};
  b.center = center;
  b.motion = motion;
  return b;
}

// How many fluid particles are inside a body by more than `depth` (m).
template <int Dim>
int64_t inside_bodies(const Model<Dim>& model, const State<Dim>& s, Real depth) {
  Model<Dim> probe = model;  // the same bodies, another margin
  probe.solid_margin = depth;
  int64_t n = 0;
  for (const Vec<Dim>& x : s.x) n += body_at(probe, s.bodies, x).body >= 0 ? 1 : 0;
  return n;
}

template <int Dim>
void push_fluid_with_kinematic_body(const Scene& scene, Real t_end) {
  auto model = testing::compile_or_die<Dim>(scene);
  ASSERT_TRUE(model->terms.bodies);
  ASSERT_GT(model->body_particles.size(), 0u);
  State<Dim> s = make_initial_state(*model);
  EXPECT_EQ(inside_bodies(*model, s, 0), 0);
  StepOptions o;
  o.parallel.threads = 2;
  const Real dx = scene.particle_spacing;
  Real max_compression = 0, drag = 0, ahead = 0;
  int64_t inside_max = 0;
  const Real vx = std::get<KinematicBody>(scene.bodies[0].motion).velocity.x;
  const Real reach = model->bodies[0].bound;
  for (int k = 1; k <= 10; ++k) {
    step_until(*model, &s, t_end * k / 10, o);
    ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
    // Pressure keeps the fluid out: none is deeper than a quarter spacing inside.
    inside_max = std::max(inside_max, inside_bodies(*model, s, 0.25 * dx));
    max_compression = std::max(max_compression, s.last.max_density_error);
    drag += s.bodies[0].force[0] / 10;
    // The fluid just ahead of the body moves with it.
    Real sum = 0;
    int count = 0;
    for (size_t i = 0; i < s.num_fluid(); ++i) {
      const Vec<Dim> r = s.x[i] - s.bodies[0].center;
      if (r[0] > reach && r[0] < reach + 4 * dx && r.tail(Dim - 1).norm() < 0.5 * reach) {
        sum += s.v[i][0];
        ++count;
      }
    }
    if (count > 0) ahead += sum / count / 10;
  }
  const Vec<Dim> c = s.bodies[0].center;
  std::printf(
      "t = %g s: body at (%g, %g), mean drag %g N, fluid ahead %g m/s (body %g), max "
      "compression %.4f, %lld contacts, %lld steps\n",
      s.time, c[0], c[1], drag, ahead, vx, max_compression, static_cast<long long>(s.wall_contacts),
      static_cast<long long>(s.step));
  EXPECT_EQ(inside_max, 0);
  // It moved where its motion says and pushed the water ahead of it along (the drag, printed,
  // is small and noisy: in a closed tank a steady potential flow has none).
  EXPECT_NEAR(c[0], scene.bodies[0].center.x + vx * s.time, 1e-9);
  EXPECT_GT(ahead, 0.2 * vx);
  EXPECT_LT(max_compression, 0.1);
}

TEST(Bodies, KinematicBoxPushesStillWater2d) {
  Scene s = tank(2, 0.025, 1.5, 0.8, 0.5);
  s.bodies.push_back(
      box_body({0.4, 0.25, 0}, {0.2, 0.2, 0}, KinematicBody{.velocity = {0.5, 0, 0}}));
  push_fluid_with_kinematic_body<2>(s, 0.5);
}

TEST(Bodies, KinematicRotatedBoxPushesStillWater2d) {
  Scene s = tank(2, 0.025, 1.5, 0.8, 0.5);
  BodySpec b = box_body({0.4, 0.25, 0}, {0.3, 0.1, 0},
                        KinematicBody{.velocity = {0.4, 0, 0}, .angular_velocity = {0, 0, 2}});
  b.rotation = {0, 0, 0.3};
  s.bodies.push_back(b);
  push_fluid_with_kinematic_body<2>(s, 0.5);
}

TEST(Bodies, KinematicSpherePushesStillWater3d) {
  Scene s = tank(3, 0.04, 0.8, 0.5, 0.36);
  s.domain.hi.y = 0.48;
  s.fluid_blocks[0].shape = BoxShape{{0, 0, 0}, {0.8, 0.48, 0.36}};
  s.bodies.push_back(sphere_body({0.25, 0.24, 0.18}, 0.1, KinematicBody{.velocity = {0.5, 0, 0}}));
  push_fluid_with_kinematic_body<3>(s, 0.3);
}

TEST(Bodies, BadBodiesAreRejectedByName) {
  Scene s = tank(2, 0.02, 2, 1, 0.6);
  s.bodies.push_back(box_body({0.5, 0.3, 0}, {0.2, 0, 0}, KinematicBody{}));
  auto m = compile_scene_as<2>(s);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(std::string(m.status().message()).find("bodies[0].shape.box.size"), std::string::npos)
      << m.status();
  s.bodies[0] = box_body({2.5, 0.3, 0}, {0.2, 0.2, 0}, KinematicBody{});
  m = compile_scene_as<2>(s);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(std::string(m.status().message()).find("bodies[0].center"), std::string::npos)
      << m.status();
  s.bodies[0] = box_body({0.5, 0.3, 0}, {0.2, 0.2, 0}, DynamicBody{});
  m = compile_scene_as<2>(s);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(std::string(m.status().message()).find("exactly one of density and mass"),
            std::string::npos)
      << m.status();
}

// A fully periodic box of fluid with no gravity: nothing but the fluid acts on the body, and
// the pair reactions are exact, so fluid + body momentum stays what it was to round-off.
template <int Dim>
void momentum_conserved(const Scene& scene, int steps) {
  auto model = testing::compile_or_die<Dim>(scene);
  State<Dim> s = make_initial_state(*model);
  const Vec<Dim> P0 = total_momentum_with_bodies(*model, s);
  StepOptions o;
  o.parallel.threads = 2;
  ASSERT_EQ(step_n(*model, &s, steps, o), steps) << s.diagnosis.message;
  const Vec<Dim> P = total_momentum_with_bodies(*model, s);
  const Real body_p = model->bodies[0].mass * s.bodies[0].velocity.norm();
  const Real err = (P - P0).norm() / P0.norm();
  std::printf(
      "after %d steps: body momentum %g of %g at t = 0, |P - P0| / |P0| = %.3g, %lld "
      "contacts\n",
      steps, body_p, P0.norm(), err, static_cast<long long>(s.wall_contacts));
  // The fluid took momentum from the body (the test is not vacuous) ...
  EXPECT_LT(body_p, 0.99 * P0.norm());
  // ... and the sum kept it (the contact rule, where it acted, gave the body the momentum it took
  // from the fluid).
  EXPECT_LT(err, 1e-12);
}

Scene periodic_box(int dim, Real dx, Real L) {
  Scene s;
  s.dimension = dim;
  s.particle_spacing = dx;
  s.domain.lo = {0, 0, 0};
  s.domain.hi = {L, L, dim == 3 ? L : 0};
  s.periodic = {true, true, dim == 3};
  s.gravity = {0, 0, 0};
  s.fluid.equation_of_state = TaitParams{.gamma = 7, .sound_speed = 10};
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.1};
  s.fluid_blocks.push_back(testing::box_block(s.domain.lo, s.domain.hi));
  return s;
}

TEST(Bodies, FluidPlusBodyMomentumConserved2d) {
  Scene s = periodic_box(2, 0.02, 1);
  s.bodies.push_back(
      sphere_body({0.5, 0.5, 0}, 0.12, DynamicBody{.density = 800, .velocity = {0.6, 0.3, 0}}));
  momentum_conserved<2>(s, 400);
}

TEST(Bodies, FluidPlusSpinningBoxMomentumConserved3d) {
  Scene s = periodic_box(3, 0.05, 0.6);
  BodySpec b = box_body(
      {0.3, 0.3, 0.3}, {0.2, 0.15, 0.15},
      DynamicBody{.density = 1200, .velocity = {0.5, 0.2, -0.1}, .angular_velocity = {1, 2, 3}});
  b.rotation = {0.3, -0.2, 0.5};
  s.bodies.push_back(b);
  momentum_conserved<3>(s, 150);
}

// The water line of the tank far from the body (the top fluid particle of each column outside
// |x - body| < 2 body widths, plus half a spacing, averaged).
template <int Dim>
Real water_level(const State<Dim>& s, Real dx, Real away_from, Real band) {
  std::map<int64_t, Real> top;
  for (const Vec<Dim>& x : s.x) {
    if (std::abs(x[0] - away_from) < band) continue;
    const int64_t col = std::llround(x[0] / dx);
    auto [it, fresh] = top.emplace(col, x[Dim - 1]);
    if (!fresh) it->second = std::max(it->second, x[Dim - 1]);
  }
  Real sum = 0;
  for (const auto& [col, y] : top) sum += y;
  return sum / top.size() + 0.5 * dx;
}

struct Floating {
  Real draft = 0, draft_expected = 0, heave_early = 0, heave_late = 0;
  int64_t contacts = 0;
};

// A 2D box of density rho_b floating in a tank, released `offset` above its equilibrium draft.
Floating floating_box(Real dx, Real rho_b, Real t_end) {
  const Real width = 0.3, height = 0.2, depth = 0.4;
  Scene scene = tank(2, dx, 1.2, 0.8, depth);
  const Real draft = rho_b / 1000 * height;
  const Real offset = 0.02;
  scene.bodies.push_back(box_body({0.6, depth - draft + offset + 0.5 * height, 0},
                                  {width, height, 0}, DynamicBody{.density = rho_b}));
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  StepOptions o;
  o.parallel.threads = 2;
  Floating f;
  f.draft_expected = draft;
  Real lo_e = 1e9, hi_e = -1e9, lo_l = 1e9, hi_l = -1e9, draft_sum = 0;
  int draft_n = 0;
  const int samples = 60;
  for (int k = 1; k <= samples; ++k) {
    const Real t = t_end * k / samples;
    step_until(*model, &s, t, o);
    EXPECT_FALSE(s.diverged()) << s.diagnosis.message;
    if (s.diverged()) return f;
    const Real y = s.bodies[0].center[1];
    if (t <= t_end / 3) lo_e = std::min(lo_e, y), hi_e = std::max(hi_e, y);
    if (t > 2 * t_end / 3) {
      lo_l = std::min(lo_l, y), hi_l = std::max(hi_l, y);
      draft_sum += water_level(s, dx, s.bodies[0].center[0], width) - (y - 0.5 * height);
      ++draft_n;
    }
  }
  f.draft = draft_sum / draft_n;
  f.heave_early = hi_e - lo_e;
  f.heave_late = hi_l - lo_l;
  f.contacts = s.wall_contacts;
  std::printf(
      "dx %g: draft %.4f m (Archimedes %.4f, %+.1f %%), heave range %.4f m in the first "
      "third, %.4f m in the last, %lld contacts, %lld steps\n",
      dx, f.draft, draft, 100 * (f.draft / draft - 1), f.heave_early, f.heave_late,
      static_cast<long long>(f.contacts), static_cast<long long>(s.step));
  return f;
}

TEST(Bodies, FloatingBoxSettlesAtArchimedesDraft2d) {
  const Floating f = floating_box(0.025, 500, 3);
  // At this coarse test resolution the box floats 11 % high (the draft converges as dx falls:
  // docs/bodies.md gives the figures), well away from the fully sunk or fully afloat box.
  EXPECT_NEAR(f.draft, f.draft_expected, 0.15 * f.draft_expected);
  EXPECT_LT(f.heave_late, 0.5 * f.heave_early);
}

// Finer resolutions, for the report (slow: run with --gtest_also_run_disabled_tests).
TEST(Bodies, DISABLED_FloatingBoxDraftConvergence2d) {
  for (Real dx : {0.025, 0.0125, 0.00625}) floating_box(dx, 500, 3);
}

TEST(Bodies, DenseBodySinksAndRestsOnTheFloor2d) {
  const Real dx = 0.025;
  Scene scene = tank(2, dx, 1.2, 0.8, 0.4);
  scene.bodies.push_back(box_body({0.6, 0.25, 0}, {0.2, 0.1, 0}, DynamicBody{.density = 2000}));
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  StepOptions o;
  o.parallel.threads = 2;
  Real lowest = 1e9;  // the lowest body particle centre seen
  for (int k = 1; k <= 40; ++k) {
    step_until(*model, &s, 2.0 * k / 40, o);
    ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
    const auto R = rotation_matrix<2>(s.bodies[0].orientation);
    for (const Vec<2>& p : model->body_particles.local) {
      lowest = std::min(lowest, (s.bodies[0].center + R * p)[1]);
    }
    EXPECT_EQ(inside_bodies(*model, s, 0.25 * dx), 0);
  }
  const BodyState<2>& b = s.bodies[0];
  std::printf(
      "t = %g s: bottom at %.5f m, |v| %.4f m/s, lowest body particle %.5f m, %lld "
      "body-wall contacts, %lld fluid contacts\n",
      s.time, b.center[1] - 0.05, b.velocity.norm(), lowest,
      static_cast<long long>(s.body_wall_contacts), static_cast<long long>(s.wall_contacts));
  // It reached the floor and rests there (on a film of water thinner than a spacing, or on the
  // floor itself), no particle of it past the floor's face (y = 0).
  EXPECT_LT(b.center[1] - 0.05, dx);
  EXPECT_GE(b.center[1] - 0.05, -1e-12);
  EXPECT_GT(lowest, 0);
  EXPECT_LT(b.velocity.norm(), 0.05);
}

template <int Dim>
void expect_same_bits(const State<Dim>& a, const State<Dim>& b) {
  EXPECT_EQ(state_hash(a), state_hash(b));
  ASSERT_EQ(a.bodies.size(), b.bodies.size());
  for (size_t k = 0; k < a.bodies.size(); ++k) {
    EXPECT_EQ(std::memcmp(a.bodies[k].center.data(), b.bodies[k].center.data(), sizeof(Real) * Dim),
              0);
    EXPECT_EQ(
        std::memcmp(a.bodies[k].velocity.data(), b.bodies[k].velocity.data(), sizeof(Real) * Dim),
        0);
    EXPECT_EQ(std::memcmp(a.bodies[k].omega.data(), b.bodies[k].omega.data(), sizeof(Real) * 3), 0);
    EXPECT_EQ(
        std::memcmp(&a.bodies[k].orientation.angle, &b.bodies[k].orientation.angle, sizeof(Real)),
        0);
    EXPECT_EQ(std::memcmp(a.bodies[k].orientation.q.coeffs().data(),
                          b.bodies[k].orientation.q.coeffs().data(), 4 * sizeof(Real)),
              0);
  }
}

TEST(Bodies, OneAndTwoThreadsBitwiseIdenticalWithBodies) {
  Scene scene = tank(2, 0.025, 1.2, 0.8, 0.4);
  scene.bodies.push_back(box_body({0.5, 0.4, 0}, {0.3, 0.2, 0}, DynamicBody{.density = 500}));
  scene.bodies.push_back(sphere_body(
      {0.9, 0.2, 0}, 0.08,
      KinematicBody{.angular_velocity = {0, 0, 3}, .amplitude = {0.05, 0, 0}, .frequency = 1}));
  auto model = testing::compile_or_die<2>(scene);
  State<2> a = make_initial_state(*model), b = a;
  StepOptions one, two;
  two.parallel.threads = 2;
  ASSERT_EQ(step_n(*model, &a, 300, one), 300) << a.diagnosis.message;
  ASSERT_EQ(step_n(*model, &b, 300, two), 300) << b.diagnosis.message;
  expect_same_bits(a, b);
}

// What a body costs per step against the same box as a static obstacle (the same shell of solid
// particles) and against neither, printed (not timed as a test: run with
// --gtest_also_run_disabled_tests on a quiet machine).
TEST(Bodies, DISABLED_CostOfABodyAgainstAnObstacle) {
  const Real dx = 0.01;
  for (int round = 0; round < 3; ++round) {
    for (int variant = 0; variant < 3; ++variant) {
      Scene s = tank(2, dx, 2, 1, 0.6);
      if (variant == 1) s.obstacles.push_back({Box{{0.8, 0.2, 0}, {1.2, 0.4, 0}}});
      if (variant == 2) {
        s.bodies.push_back(box_body({1.0, 0.3, 0}, {0.4, 0.2, 0}, KinematicBody{}));
      }
      auto model = testing::compile_or_die<2>(s);
      State<2> st = make_initial_state(*model);
      StepOptions o;
      o.parallel.threads = 1;
      step_n(*model, &st, 20, o);
      StageTimes total;
      const int steps = 200;
      for (int k = 0; k < steps; ++k) {
        step(*model, &st, o);
        total += st.last.stages;
      }
      const size_t solid = variant == 2 ? model->body_particles.size() : model->num_solid();
      std::printf(
          "%-9s fluid %zu, solid %zu (body %zu): %.3f ms/step (neighbours %.3f, density "
          "%.3f, forces %.3f, integrate %.3f)\n",
          variant == 0   ? "neither"
          : variant == 1 ? "obstacle"
                         : "body",
          st.num_fluid(), solid, model->body_particles.size(), 1e3 * total.total() / steps,
          1e3 * total.neighbors / steps, 1e3 * total.density / steps, 1e3 * total.forces / steps,
          1e3 * total.integrate / steps);
    }
  }
}

// A fast body's surface speed enters the acoustic criterion like the fastest fluid particle's.
TEST(Bodies, AFastBodySetsTheAcousticStep) {
  Scene scene = tank(2, 0.025, 1.5, 0.8, 0.5);
  scene.bodies.push_back(box_body({0.4, 0.25, 0}, {0.2, 0.2, 0}, KinematicBody{}));
  Scene fast = scene;
  std::get<KinematicBody>(fast.bodies[0].motion).velocity = {20, 0, 0};
  const auto first_dt = [](const Scene& s) {
    auto model = testing::compile_or_die<2>(s);
    State<2> st = make_initial_state(*model);
    EXPECT_TRUE(step(*model, &st, StepOptions{})) << st.diagnosis.message;
    return std::pair(st.last.dt_acoustic, model->time_step.cfl * model->smoothing_length);
  };
  const auto [at_rest, cfl_l] = first_dt(scene);
  const auto [moving, cfl_l_again] = first_dt(fast);
  // dt = cfl l / (c_max + max(|v|, the body's speed)), c_max from the body at rest's step (the
  // water is still, so |v| ~ 0 there).
  const Real c_max = cfl_l / at_rest;
  EXPECT_NEAR(moving, cfl_l / (c_max + 20), 1e-3 * moving);
}

// Fluid driven deep into a body in one step is the monitor's WALL_PENETRATION, naming the body.
TEST(Bodies, FluidDeepInsideABodyIsDiagnosedNamingIt) {
  Scene scene = tank(2, 0.025, 1.5, 0.8, 0.5);
  BodySpec ram = box_body({0.4, 0.25, 0}, {0.2, 0.2, 0}, KinematicBody{.velocity = {5, 0, 0}});
  ram.name = "ram";
  scene.bodies.push_back(ram);
  scene.time_step = FixedTimeStep{.dt = 0.01};  // 5 cm, two spacings, in one step
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  EXPECT_FALSE(step_n(*model, &s, 5, StepOptions{}) == 5);
  ASSERT_TRUE(s.diverged());
  EXPECT_EQ(s.diagnosis.check, DivergenceCheck::kWallPenetration);
  EXPECT_NE(s.diagnosis.message.find("entered bodies[0] (ram)"), std::string::npos)
      << s.diagnosis.message;
  // The failed step was not committed: the body is where the last good step left it.
  EXPECT_NEAR(s.bodies[0].center[0], 0.4 + 5 * s.time, 1e-12);
}

}  // namespace
}  // namespace sph
