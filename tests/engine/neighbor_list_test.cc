// The per-step neighbour lists (neighbor_list.h) and their vectorised candidate test
// (candidate_test.h) against brute force: every pair within h is listed exactly once, in the
// cell walk's order, and nothing past the widened radius is; with walls and periodic axes, at
// lengths that are not a multiple of the vector width, and far from the grid origin where the
// single-precision coordinates round most. Also the kernels' branch-free forms the vectorised
// pair loops use, and the CPU-feature check.

#include "server/engine/neighbor_list.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <set>
#include <vector>

#include "server/engine/candidate_test.h"
#include "server/engine/cpu_features.h"
#include "server/engine/terms/term_sets.h"
#include "server/engine/neighbor_grid.h"
#include "server/engine/types.h"

namespace sph {
namespace {

TEST(CompactCandidates, MatchesScalarTestAtEveryLength) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1, 1);
  for (uint32_t len = 0; len <= 37; ++len) {
    std::vector<float> x0(len + kAxisPadding), x1(len + kAxisPadding), x2(len + kAxisPadding);
    for (uint32_t k = 0; k < len + kAxisPadding; ++k) {
      x0[k] = u(rng);
      x1[k] = u(rng);
      x2[k] = u(rng);
    }
    const float q[3] = {0.1f, -0.2f, 0.05f};
    const float r2 = 0.5f;
    std::vector<uint32_t> out(len + kLanes, 0xffffffffu);
    const uint32_t m = compact_candidates<3>(q, x0.data(), x1.data(), x2.data(), len, r2, 100,
                                             out.data());
    std::vector<uint32_t> want;
    for (uint32_t k = 0; k < len; ++k) {
      const float a = q[0] - x0[k], b = q[1] - x1[k], c = q[2] - x2[k];
      if (a * a + b * b + c * c < r2) want.push_back(100 + k);
    }
    ASSERT_EQ(m, want.size()) << "len " << len;
    for (uint32_t k = 0; k < m; ++k) EXPECT_EQ(out[k], want[k]) << "len " << len << " k " << k;
  }
}

TEST(CompactCandidates, NanCoordinatesAreNeverCandidates) {
  std::vector<float> x(8 + kAxisPadding, 0.0f);
  x[3] = std::nanf("");
  const float q[3] = {0, 0, 0};
  std::vector<uint32_t> out(8 + kLanes);
  const uint32_t m = compact_candidates<1>(q, x.data(), x.data(), x.data(), 8, 1.0f, 0, out.data());
  EXPECT_EQ(m, 7u);
  for (uint32_t k = 0; k < m; ++k) EXPECT_NE(out[k], 3u);
}

template <int D>
GridGeometry<D> MakeGrid(const Vec<D>& origin, Real cell, const IVec<D>& counts,
                         std::array<bool, D> periodic) {
  GridGeometry<D> g;
  g.origin = origin;
  g.cell_size = Vec<D>::Constant(cell);
  g.inv_cell_size = Vec<D>::Constant(1 / cell);
  g.counts = counts;
  g.periodic = periodic;
  for (int d = 0; d < D; ++d) g.period[d] = periodic[d] ? counts[d] * cell : 0;
  return g;
}

// Builds the lists for x (sorted by cell first) and checks each particle's list against brute
// force: all pairs with |r| < h (minimum image along periodic axes) present once, nothing
// past twice the candidate radius's widening, and the entries in increasing index order (the cell walk's
// order for a grid without wrapped x ranges).
template <int D>
void CheckLists(const GridGeometry<D>& g, Real h, VecArray<D> x, bool check_order) {
  std::vector<uint32_t> order, scratch;
  CellRanges cells;
  sort_by_cell(g, x, &order, &scratch, &cells);
  VecArray<D> sorted(x.size());
  for (size_t k = 0; k < x.size(); ++k) sorted[k] = x[order[k]];
  x = sorted;
  AxisArraysF<D> xf;
  split_axes_f(x, g.float_origin(), kAxisPadding, &xf);
  Real reach = 0;  // (sparse grids: candidate_radius2's bound, as build_neighbor_lists finds it)
  for (const Vec<D>& p : x) reach = std::max(reach, (p - g.float_origin()).cwiseAbs().maxCoeff());
  for (int d = 0; d < D; ++d) reach += g.period[d];
  const float h2f = candidate_radius2(g, h, reach);
  ASSERT_GE(h2f, h * h);
  NeighborLists lists;
  const int64_t n = static_cast<int64_t>(x.size());
  lists.resize(n);
  for (int64_t blk = 0; blk < lists.num_blocks(); ++blk) {
    NeighborLists::BlockWriter<D> w(&lists, blk);
    const int64_t end = std::min(n, (blk + 1) * NeighborLists::kBlock);
    for (int64_t i = blk * NeighborLists::kBlock; i < end; ++i) {
      w.add_fluid(g, cells, xf, x[i], h2f);
      w.finish();
    }
  }
  size_t listed = 0, within = 0;
  for (int64_t i = 0; i < n; ++i) {
    const auto list = lists.fluid(i);
    listed += list.size();
    std::multiset<uint32_t> got(list.begin(), list.end());
    for (int64_t j = 0; j < n; ++j) {
      const Real r2 = min_image(g, Vec<D>(x[i] - x[j])).squaredNorm();
      const size_t c = got.count(static_cast<uint32_t>(j));
      if (r2 < h * h) {
        ++within;
        ASSERT_EQ(c, 1u) << "particle " << i << " misses or repeats " << j << " at r/h "
                         << std::sqrt(r2) / h;
      } else if (r2 >= h * h + 2 * (static_cast<Real>(h2f) - h * h)) {
        // (The float test rounds by no more than the widening, so nothing lies past twice it.)
        ASSERT_EQ(c, 0u) << "particle " << i << " lists " << j << " at r/h " << std::sqrt(r2) / h;
      }
    }
    if (check_order) {
      ASSERT_TRUE(std::is_sorted(list.begin(), list.end())) << "particle " << i;
    }
  }
  EXPECT_EQ(lists.entries(), listed);
  // The widened radius adds at most a sliver of pairs.
  EXPECT_LE(listed, within + within / 100 + 1);
}

template <int D>
VecArray<D> RandomIn(const GridGeometry<D>& g, int n, uint32_t seed) {
  std::mt19937 rng(seed);
  VecArray<D> x(n);
  for (auto& p : x) {
    for (int d = 0; d < D; ++d) {
      std::uniform_real_distribution<Real> u(g.origin[d], g.origin[d] + g.counts[d] * g.cell_size[d]);
      p[d] = u(rng);
    }
  }
  return x;
}

TEST(NeighborLists, Walls2dMatchBruteForce) {
  const auto g = MakeGrid<2>(Vec<2>(-0.3, 0.2), 0.1, IVec<2>(9, 7), {false, false});
  CheckLists<2>(g, 0.1, RandomIn(g, 900, 1), true);
}

TEST(NeighborLists, Walls3dMatchBruteForce) {
  const auto g = MakeGrid<3>(Vec<3>(0, 0, 0), 0.1, IVec<3>(6, 5, 4), {false, false, false});
  CheckLists<3>(g, 0.1, RandomIn(g, 1500, 2), true);
}

TEST(NeighborLists, PeriodicAxesMatchBruteForce) {
  // The smallest periodic grid (3 cells) along x, periodic y too; order is not the index order
  // where a wrapped x range splits.
  const auto g2 = MakeGrid<2>(Vec<2>(0, 0), 0.1, IVec<2>(3, 5), {true, true});
  CheckLists<2>(g2, 0.1, RandomIn(g2, 600, 3), false);
  const auto g3 = MakeGrid<3>(Vec<3>(0, 0, 0), 0.1, IVec<3>(4, 3, 5), {false, true, true});
  CheckLists<3>(g3, 0.1, RandomIn(g3, 1200, 4), false);
}

TEST(NeighborLists, FarFromTheOriginWhereFloatsRound) {
  // A long grid (2000 h) whose particles sit in its far end: float coordinates there carry
  // ~1e-4 h of rounding, which the widened radius must cover.
  const auto g = MakeGrid<2>(Vec<2>(0, 0), 0.01, IVec<2>(2000, 4), {false, false});
  std::mt19937 rng(5);
  std::uniform_real_distribution<Real> ux(19.90, 20.0), uy(0, 0.04);
  VecArray<2> x(800);
  for (auto& p : x) p = Vec<2>(ux(rng), uy(rng));
  // Pairs placed exactly at (and just inside) the support radius.
  x.push_back(Vec<2>(19.95, 0.02));
  x.push_back(Vec<2>(19.95 + 0.01 * (1 - 1e-9), 0.02));
  x.push_back(Vec<2>(19.95 - 0.01, 0.02));
  CheckLists<2>(g, 0.01, x, true);
}

TEST(NeighborLists, SparseGridFarFromItsOrigin) {
  // A sparse grid 20 km wide (4e12 cells) whose particles sit near (10 km, 10 km): relative to
  // the grid's origin a float would round by ~1e-3 m (0.1 h), relative to the sparse grid's
  // float origin (next to them) by ~1e-9 m, so the widened radius stays a sliver (CheckLists
  // asserts at most 1 % more entries than pairs within h), and every pair within h is found.
  auto g = MakeGrid<2>(Vec<2>(0, 0), 0.01, IVec<2>(2000000, 2000000), {false, false});
  g.sparse = true;
  g.sparse_float_origin = Vec<2>(10000.05, 10000.05);
  std::mt19937 rng(6);
  std::uniform_real_distribution<Real> u(10000, 10000.1);
  VecArray<2> x(900);
  for (auto& p : x) p = Vec<2>(u(rng), u(rng));
  CheckLists<2>(g, 0.01, x, true);
  // The dense rule would have widened h^2 by 80 %.
  EXPECT_GT(candidate_radius2(
                MakeGrid<2>(Vec<2>(0, 0), 0.01, IVec<2>(2000000, 2000000), {false, false}), 0.01),
            1.5 * 0.01 * 0.01);
}

TEST(NeighborLists, EmptyAndSingle) {
  const auto g = MakeGrid<3>(Vec<3>(0, 0, 0), 1, IVec<3>(3, 3, 3), {false, false, false});
  CheckLists<3>(g, 1, {}, true);
  CheckLists<3>(g, 1, {Vec<3>(1.5, 1.5, 1.5)}, true);
}

template <class K>
void CheckBranchFree(const K& k, Real h) {
  for (int s = 0; s <= 2000; ++s) {
    const Real r = h * 1.2 * s / 2000;
    const Real w = k.W(r), f = k.grad_factor(r);
    EXPECT_NEAR(k.W_simd(r), w, 1e-12 * std::abs(k.W(0))) << "r/h " << r / h;
    EXPECT_NEAR(k.grad_factor_simd(r), f, 1e-12 * std::abs(k.grad_factor(0)) + 1e-12)
        << "r/h " << r / h;
    if (r >= h) {
      EXPECT_EQ(k.W_simd(r), 0);
      EXPECT_EQ(k.grad_factor_simd(r), 0);
    }
  }
}

TEST(Kernels, BranchFreeFormsEqualThePiecewiseOnes) {
  CheckBranchFree(CubicSpline<2>(0.3), 0.3);
  CheckBranchFree(CubicSpline<3>(0.04), 0.04);
  CheckBranchFree(WendlandC2<2>(0.3), 0.3);
  CheckBranchFree(WendlandC2<3>(0.04), 0.04);
}

TEST(CpuFeatures, ThisMachineRunsThisBuild) {
  EXPECT_EQ(missing_cpu_features(), "");
  EXPECT_FALSE(build_cpu_features().empty());
}

}  // namespace
}  // namespace sph
