// The sparse layout of the neighbour grid (neighbor_grid.h) through the real pipeline: a small
// body of water in a domain 1000 times its size compiles to a sparse grid, steps, and gives the
// bits of the same water in its own box (the grids share their origin, so the cells, the
// particle order and the neighbours are the same; 3D to round-off, see expect_close); a dense
// scene forced onto the sparse layout gives its dense run too; and the thread count changes no
// bit.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "server/engine/probes.h"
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
  EXPECT_EQ(std::memcmp(a.p.data(), b.p.data(), a.p.size() * sizeof(Real)), 0);
  EXPECT_EQ(std::memcmp(&a.last.dt, &b.last.dt, sizeof(Real)), 0);
  EXPECT_EQ(std::memcmp(&a.last.kinetic_energy, &b.last.kinetic_energy, sizeof(Real)), 0);
}

// The same run to round-off: in 3D the pair loops are vectorised, and a list that holds other
// entries past h (weighed 0; the candidate test rounds relative to another float origin) groups
// the pairs into other vector lanes, so the sums' order differs.
template <int Dim>
void expect_close(const State<Dim>& a, const State<Dim>& b, Real h) {
  ASSERT_EQ(a.num_fluid(), b.num_fluid());
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.id, b.id);
  Real dx = 0, dv = 0, drho = 0, vmax = 0;
  for (size_t i = 0; i < a.num_fluid(); ++i) {
    dx = std::max(dx, (a.x[i] - b.x[i]).norm());
    dv = std::max(dv, (a.v[i] - b.v[i]).norm());
    drho = std::max(drho, std::abs(a.rho[i] - b.rho[i]) / a.rho[i]);
    vmax = std::max(vmax, a.v[i].norm());
  }
  std::printf("largest difference: |dx| %.3g h, |dv| %.3g |v|max, drho/rho %.3g\n", dx / h,
              dv / vmax, drho);
  EXPECT_LT(dx, 1e-12 * h);
  EXPECT_LT(dv, 1e-10 * vmax);
  EXPECT_LT(drho, 1e-12);
  EXPECT_NEAR(a.time, b.time, 1e-12 * a.time);
}

template <int Dim>
void expect_same_run(const State<Dim>& a, const State<Dim>& b, Real h) {
  if constexpr (kVectorPairs<Dim>) {
    expect_close(a, b, h);
  } else {
    expect_bitwise_equal(a, b);  // scalar loops: an entry past h adds an exact 0
  }
}

// The same water in its own box (dense) and in a domain 1000x its size (sparse).
template <int Dim>
void check_drop_in_huge_domain(const Scene& base, int steps) {
  const Scene tight = scenes::in_large_domain(base, 1);
  const Scene huge = scenes::in_large_domain(base, 1000);
  auto dense = testing::compile_or_die<Dim>(tight);
  auto sparse = testing::compile_or_die<Dim>(huge);
  EXPECT_FALSE(dense->grid.sparse);
  ASSERT_TRUE(sparse->grid.sparse);
  EXPECT_GT(static_cast<double>(sparse->grid.num_cells()), 1e9);
  EXPECT_EQ(dense->num_fluid(), sparse->num_fluid());
  const State<Dim> a = run(*dense, 2, steps);
  const State<Dim> b = run(*sparse, 2, steps);
  EXPECT_TRUE(b.cells.sparse());
  EXPECT_LE(b.cells.stored_cells(), b.num_fluid());
  // The fluid moved (the column collapses), and stayed clear of the tight box's far walls.
  EXPECT_GT(b.last.max_speed, 0.05);
  expect_same_run(a, b, dense->h);
  expect_bitwise_equal(b, run(*sparse, 1, steps));
}

TEST(SparseGrid, DropIn1000xDomainEqualsTightDomain2d) {
  check_drop_in_huge_domain<2>(scenes::benchmark_dam_break_2d(0.02), 150);
}

TEST(SparseGrid, DropIn1000xDomainEqualsTightDomain3d) {
  check_drop_in_huge_domain<3>(scenes::benchmark_dam_break_3d(0.05), 60);
}

// Dense scenes with solid walls (Akinci weights, extrapolated pressure), an obstacle and
// periodic axes, compiled once dense and once sparse (max_grid_cells = 0 allows no dense grid):
// the same run (bits in 2D).
template <int Dim>
void check_forced_sparse(const Scene& scene, int steps) {
  auto dense = testing::compile_or_die<Dim>(scene);
  auto sparse_model = compile_scene_as<Dim>(scene, CompileOptions{.max_grid_cells = 0});
  ASSERT_TRUE(sparse_model.ok()) << sparse_model.status();
  const Model<Dim>& sparse = **sparse_model;
  EXPECT_FALSE(dense->grid.sparse);
  ASSERT_TRUE(sparse.grid.sparse);
  const State<Dim> a = run(*dense, 2, steps);
  const State<Dim> b = run(sparse, 2, steps);
  expect_same_run(a, b, dense->h);
}

TEST(SparseGrid, ForcedSparseGivesTheDenseRun) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.05;
  SCOPED_TRACE("dam_break_2d extrapolated");
  Scene extrapolated = scenes::dam_break_2d(opt);
  extrapolated.boundary.pressure = ExtrapolatedPressure{};
  check_forced_sparse<2>(extrapolated, 60);
  SCOPED_TRACE("benchmark_dam_break_2d");
  check_forced_sparse<2>(scenes::benchmark_dam_break_2d(0.02), 100);  // Akinci solids
  SCOPED_TRACE("dam_break_3d");
  opt.spacing = 0.1;
  check_forced_sparse<3>(scenes::dam_break_3d(opt, true), 20);
  auto tg = scenes::by_name("taylor_green");
  ASSERT_TRUE(tg.ok()) << tg.status();
  tg->particle_spacing = 0.05;
  SCOPED_TRACE("taylor_green");
  check_forced_sparse<2>(*tg, 50);
}

// Probes on a sparse grid: the dam break's front, water height (a column up the whole 3 km
// domain: more cells than the grid holds, so the occupied cells are visited instead), pressure and
// kinetic energy read what they read in the tank, to round-off (the water height sums its
// cells in another order).
TEST(SparseGrid, ProbesReadTheSameInAHugeDomain) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.05;
  opt.probes = true;
  const Scene base = scenes::dam_break_2d(opt);
  auto tight = testing::compile_or_die<2>(scenes::in_large_domain(base, 1));
  auto huge = testing::compile_or_die<2>(scenes::in_large_domain(base, 1000));
  ASSERT_TRUE(huge->grid.sparse);
  ASSERT_EQ(tight->probes.size(), 4u);
  const State<2> a = run(*tight, 2, 200);
  const State<2> b = run(*huge, 2, 200);
  std::vector<Real> va(4), vb(4);
  ProbeScratch<2> scratch;
  evaluate_probes(*tight, a, {}, &scratch, va);
  evaluate_probes(*huge, b, {}, &scratch, vb);
  for (size_t k = 0; k < va.size(); ++k) {
    SCOPED_TRACE(tight->probes.names[k]);
    EXPECT_TRUE(std::isfinite(va[k]));
    EXPECT_NEAR(va[k], vb[k], 1e-9 * std::abs(va[k]) + 1e-12);
  }
  EXPECT_GT(va[1], 0.5);  // the column's height at the back wall (m)
}

}  // namespace
}  // namespace sph
