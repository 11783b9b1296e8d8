// The neighbour stage (neighbor_search.h) on real states: after the sort, every fluid particle's
// lists hold each fluid and each solid particle within h exactly once (minimum image along
// periodic axes) and none past the candidate radius's widening; the lists do not depend on the
// thread count; and the pair stages refuse to run on a state whose lists were not built.
#include "server/engine/neighbor_search.h"

#include <gtest/gtest.h>

#include <set>
#include <vector>

#include "server/engine/density.h"
#include "server/engine/forces.h"
#include "server/engine/pressure.h"
#include "server/engine/sort_particles.h"
#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// Each entry of `list` once, and exactly the `targets` within h of xi (nothing past the float
// test's widening, which is below 2 (h2f - h^2)).
template <int D>
void expect_list(const Model<D>& m, const Vec<D>& xi, std::span<const uint32_t> list,
                 const VecArray<D>& targets, const char* what, int64_t i) {
  const Real h2 = m.h * m.h;
  const Real past = h2 + 2 * (static_cast<Real>(candidate_radius2(m.grid, m.h)) - h2);
  const std::multiset<uint32_t> got(list.begin(), list.end());
  for (size_t j = 0; j < targets.size(); ++j) {
    const Real r2 = min_image(m.grid, Vec<D>(xi - targets[j])).squaredNorm();
    const size_t c = got.count(static_cast<uint32_t>(j));
    if (r2 < h2) {
      ASSERT_EQ(c, 1u) << what << ": particle " << i << " misses or repeats " << j;
    } else if (r2 >= past) {
      ASSERT_EQ(c, 0u) << what << ": particle " << i << " lists " << j << " at r/h "
                       << std::sqrt(r2 / h2);
    }
  }
}

// Steps the scene a little (so positions are off the lattice), then sorts and builds the lists
// on 1 and on 2 threads and checks them against brute force.
template <int D>
void expect_lists_match_brute_force(const Scene& scene, int steps) {
  auto model = testing::compile_or_die<D>(scene);
  const Model<D>& m = *model;
  State<D> s = make_initial_state(m);
  ASSERT_EQ(step_n(m, &s, steps), steps) << s.diagnosis.message;
  sort_particles_by_cell(m, Parallel{}, &s);
  State<D> two = s;
  build_neighbor_lists(m, Parallel{1}, &s);
  build_neighbor_lists(m, Parallel{2}, &two);
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  ASSERT_EQ(s.neighbors.size(), n);
  size_t solid_pairs = 0;
  for (int64_t i = 0; i < n; ++i) {
    expect_list(m, s.x[i], s.neighbors.fluid(i), s.x, "fluid", i);
    expect_list(m, s.x[i], s.neighbors.solid(i), m.solids.x, "solid", i);
    if (::testing::Test::HasFatalFailure()) return;
    solid_pairs += s.neighbors.solid(i).size();
    const auto a = s.neighbors.fluid(i), b = two.neighbors.fluid(i);
    ASSERT_TRUE(std::equal(a.begin(), a.end(), b.begin(), b.end())) << "particle " << i;
    const auto c = s.neighbors.solid(i), d = two.neighbors.solid(i);
    ASSERT_TRUE(std::equal(c.begin(), c.end(), d.begin(), d.end())) << "particle " << i;
  }
  EXPECT_EQ(solid_pairs > 0, m.num_solid() > 0);
}

TEST(NeighborSearch, WalledDamBreak2dWithSolids) {
  expect_lists_match_brute_force<2>(scenes::dam_break_2d({.spacing = 0.05}), 10);
}

TEST(NeighborSearch, DamBreak3dWithObstacle) {
  expect_lists_match_brute_force<3>(scenes::dam_break_3d({.spacing = 0.1}), 5);
}

TEST(NeighborSearch, PeriodicAxes3d) {
  Scene sc;
  sc.dimension = 3;
  sc.domain = {{0, 0, 0}, {0.3, 0.24, 0.27}};
  sc.periodic = {true, false, true};
  sc.particle_spacing = 0.03;
  sc.support_factor = 2.2;  // period / h is not an integer
  sc.fluid.equation_of_state = TaitParams{.sound_speed = 20};
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {0.3, 0.12, 0.27}};
  sc.fluid_blocks.push_back(b);
  expect_lists_match_brute_force<3>(sc, 5);
}

TEST(NeighborSearchDeathTest, PairStagesNeedTheListsOfThisStep) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  auto model = testing::compile_or_die<2>(scenes::dam_break_2d({.spacing = 0.1}));
  State<2> s = make_initial_state(*model);
  sort_particles_by_cell(*model, Parallel{}, &s);
  EXPECT_DEATH(compute_density(*model, Parallel{}, &s), "build_neighbor_lists\\(\\) did not run");
  build_neighbor_lists(*model, Parallel{}, &s);
  compute_density(*model, Parallel{}, &s);
  compute_pressure(*model, Parallel{}, &s);
  s.neighbors.resize(0);
  EXPECT_DEATH(compute_forces(*model, Parallel{}, &s), "build_neighbor_lists\\(\\) did not run");
}

}  // namespace
}  // namespace sph
