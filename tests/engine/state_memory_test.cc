// The engine's memory estimate (state_memory.h) is within 10 % of what a State and its Model's
// per-particle arrays really hold (their capacity(), the neighbour lists' buffers included)
// after 20 steps, for every example scene and the benchmark scenes at a small r, in 2D and 3D,
// with and without continuity density and particle shifting; and the estimate made from the
// scene before it is built is the one made from the built model.
#include "server/engine/state_memory.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

template <class T>
double bytes(const std::vector<T>& v) {
  return static_cast<double>(v.capacity() * sizeof(T));
}

template <int Dim>
double bytes(const AxisArraysF<Dim>& a) {
  double b = 0;
  for (int d = 0; d < Dim; ++d) b += bytes(a[d]);
  return b;
}

// Every per-particle (and per-cell) array of the state.
template <int Dim>
double state_capacity(const State<Dim>& s) {
  return bytes(s.x) + bytes(s.v) + bytes(s.m) + bytes(s.id) + bytes(s.rho) +
         static_cast<double>(s.cells.capacity_bytes()) + bytes(s.x_axes) +
         static_cast<double>(s.neighbors.capacity_bytes()) + bytes(s.rho_before_update) +
         bytes(s.p) + bytes(s.p_over_rho2) + bytes(s.a) + bytes(s.shift) + bytes(s.x_next) +
         bytes(s.v_next) + bytes(s.order) + bytes(s.cell_scratch) + bytes(s.scratch_real) +
         bytes(s.scratch_id);
}

template <int Dim>
double model_capacity(const Model<Dim>& m) {
  return bytes(m.x0) + bytes(m.v0) + bytes(m.m0) + bytes(m.rho_init) + bytes(m.solids.x) +
         bytes(m.solids.x_axes) + bytes(m.solids.psi) +
         static_cast<double>(m.solids.cells.capacity_bytes());
}

template <int Dim>
void expect_estimate_close(const std::string& name, const Scene& scene) {
  SCOPED_TRACE(name);
  SceneSize size;
  ASSERT_TRUE(validate_scene(scene, {}, &size).ok());
  auto model = testing::compile_or_die<Dim>(scene);
  State<Dim> s = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &s, 20), 20) << s.diagnosis.message;
  const StateCounts counts = state_counts(*model);
  const StateBytes estimate = estimate_state_bytes(counts);
  const double state = state_capacity(s), built = model_capacity(*model);
  const double pairs = static_cast<double>(s.neighbors.entries()) / counts.fluid;
  std::printf(
      "%-34s fluid %7.0f solid %7.0f  state %9.0f est %9.0f (%+5.1f%%)  model %8.0f est %8.0f "
      "(%+5.1f%%)  total %+5.1f%%  pairs %5.1f est %5.1f\n",
      name.c_str(), counts.fluid, counts.solid, state, estimate.state,
      100 * (estimate.state / state - 1), built, estimate.model, 100 * (estimate.model / built - 1),
      100 * (estimate.total() / (state + built) - 1), pairs, counts.pairs_per_particle);
  EXPECT_NEAR(estimate.total() / (state + built), 1, 0.1)
      << estimate.total() << " estimated, " << state + built << " held";
  // Before building, from the validator's counts: the same formula.
  const StateBytes before = estimate_state_bytes(state_counts(terms_of(scene), size));
  EXPECT_NEAR(before.total() / estimate.total(), 1, 0.1);
}

Scene with_continuity_and_shifting(Scene s) {
  s.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  s.fluid.shifting = ParticleShiftingParams{.coefficient = 4};
  return s;
}

void expect_both_variants_close(const std::string& name, const Scene& scene) {
  const Scene variant = with_continuity_and_shifting(scene);
  // Bodies take summation density without shifting only (docs/bodies.md).
  const bool variant_ok = scene.bodies.empty();
  if (scene.dimension == 2) {
    expect_estimate_close<2>(name, scene);
    if (variant_ok) expect_estimate_close<2>(name + " +continuity+shifting", variant);
  } else {
    expect_estimate_close<3>(name, scene);
    if (variant_ok) expect_estimate_close<3>(name + " +continuity+shifting", variant);
  }
}

TEST(StateMemory, EstimateIsWithinTenPercentOfTheExampleScenes) {
  for (const std::string& name : scenes::names()) {
    if (name.starts_with("benchmarks/")) continue;  // the next test, at a smaller size
    auto scene = scenes::by_name(name);
    ASSERT_TRUE(scene.ok()) << scene.status();
    expect_both_variants_close(name, *scene);
  }
}

TEST(StateMemory, EstimateIsWithinTenPercentOfTheBenchmarkScenes) {
  expect_both_variants_close("benchmark_dam_break_2d r=0.01", scenes::benchmark_dam_break_2d(0.01));
  expect_both_variants_close("benchmark_dam_break_3d r=0.025",
                             scenes::benchmark_dam_break_3d(0.025));
  Scene shifting_only = scenes::benchmark_dam_break_3d(0.025);
  shifting_only.fluid.shifting = ParticleShiftingParams{.coefficient = 4};
  expect_estimate_close<3>("benchmark_dam_break_3d r=0.025 +shifting", shifting_only);
  Scene continuity_only = scenes::benchmark_dam_break_2d(0.01);
  continuity_only.fluid.density = ContinuityDensityParams{};
  expect_estimate_close<2>("benchmark_dam_break_2d r=0.01 +continuity", continuity_only);
}

// A small body of water in a domain 1000x its size: the grid is sparse, and the estimate (before
// and after building) and the memory really held after 20 steps follow the particle count, as
// for the same water in its own box; a dense grid would need 4e10 (2D) or 8e15 (3D) bytes.
template <int Dim>
void expect_sparse_domain_small(const Scene& base) {
  const Scene tight = scenes::in_large_domain(base, 1);
  const Scene huge = scenes::in_large_domain(base, 1000);
  SceneSize size;
  ASSERT_TRUE(validate_scene(huge, {}, &size).ok());
  EXPECT_TRUE(size.sparse_cells);
  EXPECT_GT(size.grid_cells, 1e9);
  const double est_huge = estimate_state_bytes(state_counts(terms_of(huge), size)).total();
  SceneSize tight_size;
  ASSERT_TRUE(validate_scene(tight, {}, &tight_size).ok());
  EXPECT_FALSE(tight_size.sparse_cells);
  const double est_tight = estimate_state_bytes(state_counts(terms_of(tight), tight_size)).total();
  auto model = testing::compile_or_die<Dim>(huge);
  State<Dim> s = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &s, 20), 20) << s.diagnosis.message;
  const double held = state_capacity(s) + model_capacity(*model);
  const double particles = static_cast<double>(model->num_fluid());
  std::printf(
      "%dD 1000x domain: %.0f particles, %.3g cells, estimate %.0f B (own box %.0f B), "
      "held %.0f B = %.0f B per particle\n",
      Dim, particles, size.grid_cells, est_huge, est_tight, held, held / particles);
  // The sparse cells are charged at one per particle (the bound), so the estimate is above what
  // is held, and above the dense estimate of the water's own box, by little.
  EXPECT_LT(est_huge, 1.25 * est_tight);
  EXPECT_LT(held, 600 * particles);
  EXPECT_LT(held, est_huge);
  EXPECT_GT(held, 0.7 * est_huge);
}

TEST(StateMemory, SparseDomainFollowsTheParticleCount) {
  expect_sparse_domain_small<2>(scenes::benchmark_dam_break_2d(0.02));
  expect_sparse_domain_small<3>(scenes::benchmark_dam_break_3d(0.025));
}

TEST(StateMemory, FullSupportPairs) {
  // pi (h/dx)^2 and 4/3 pi (h/dx)^3: 12.6 and 33.5 at the usual h = 2 dx, against 13 and 33
  // lattice points with |k| <= 2.
  EXPECT_NEAR(full_support_pairs(2, 2), 12.566, 1e-3);
  EXPECT_NEAR(full_support_pairs(3, 2), 33.510, 1e-3);
}

}  // namespace
}  // namespace sph
