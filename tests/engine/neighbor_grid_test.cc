// The cell-grid neighbour search (neighbor_grid.h) against an O(n^2) brute force, with walls,
// with periodic axes (minimum image), at the smallest periodic grid (3 cells) and with cells
// larger than the search radius; plus the invariants of sort_by_cell and a check through the
// real pipeline (compile_scene_as).

#include "server/engine/neighbor_grid.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "server/engine/compile_scene.h"
#include "server/engine/model.h"
#include "server/engine/scene.h"
#include "server/engine/types.h"

namespace sph {
namespace {

template <int D>
struct GridSpec {
  Vec<D> origin;
  Vec<D> cell_size;
  IVec<D> counts;
  std::array<bool, D> periodic{};
};

template <int D>
GridGeometry<D> MakeGrid(const GridSpec<D>& s) {
  GridGeometry<D> g;
  g.origin = s.origin;
  g.cell_size = s.cell_size;
  g.counts = s.counts;
  g.periodic = s.periodic;
  for (int d = 0; d < D; ++d) {
    g.inv_cell_size[d] = 1 / s.cell_size[d];
    g.period[d] = s.periodic[d] ? s.counts[d] * s.cell_size[d] : 0;
  }
  return g;
}

template <int D>
Vec<D> GridHi(const GridGeometry<D>& g) {
  Vec<D> hi;
  for (int d = 0; d < D; ++d) hi[d] = g.origin[d] + g.counts[d] * g.cell_size[d];
  return hi;
}

// Random particles in the grid's box plus the hard ones: every corner, points on every face and
// edge, at lo, at hi, just below hi, and on the interior cell boundaries.
template <int D>
VecArray<D> MakeParticles(const GridGeometry<D>& g, int n_random, uint32_t seed) {
  std::mt19937 rng(seed);
  const Vec<D> lo = g.origin, hi = GridHi(g);
  VecArray<D> x;
  auto random_point = [&] {
    Vec<D> p;
    for (int d = 0; d < D; ++d) p[d] = std::uniform_real_distribution<double>(lo[d], hi[d])(rng);
    return p;
  };
  for (int k = 0; k < n_random; ++k) x.push_back(random_point());
  // Special coordinate values along each axis.
  std::array<std::vector<double>, D> special;
  for (int d = 0; d < D; ++d) {
    special[d] = {lo[d], hi[d], std::nextafter(hi[d], lo[d]), std::nextafter(lo[d], hi[d])};
    for (int c = 1; c < g.counts[d]; ++c) special[d].push_back(lo[d] + c * g.cell_size[d]);
  }
  // Corners (lo / hi / just below hi on every axis).
  std::array<int, D> k{};
  while (true) {
    Vec<D> p;
    for (int d = 0; d < D; ++d) p[d] = special[d][k[d]];
    x.push_back(p);
    int d = 0;
    while (d < D && ++k[d] == 3) k[d++] = 0;
    if (d == D) break;
  }
  // Points on faces and edges: one or more coordinates special, the others random.
  for (int rep = 0; rep < 6; ++rep) {
    for (int d = 0; d < D; ++d) {
      for (const double v : special[d]) {
        Vec<D> p = random_point();
        p[d] = v;
        x.push_back(p);
        if (D > 1) {  // an edge: a second coordinate on a face too
          const int e = (d + 1) % D;
          Vec<D> q = p;
          q[e] = special[e][rep % special[e].size()];
          x.push_back(q);
        }
      }
    }
  }
  // A duplicate point: coincident particles are neighbours of each other.
  x.push_back(x.front());
  return x;
}

struct Sorted {
  std::vector<uint32_t> order;
  CellRanges ranges;
};

template <int D>
Sorted SortByCell(const GridGeometry<D>& g, const VecArray<D>& x) {
  Sorted s;
  std::vector<uint32_t> scratch;
  sort_by_cell<D>(g, x, &s.order, &scratch, &s.ranges);
  return s;
}

// Brute force: original indices j with |x_i - x_j| < radius, using the minimum image on
// periodic axes.
template <int D>
std::vector<uint32_t> BruteForce(const GridGeometry<D>& g, const VecArray<D>& x, const Vec<D>& xi,
                                 double radius) {
  std::vector<uint32_t> out;
  for (size_t j = 0; j < x.size(); ++j) {
    Vec<D> r;
    for (int d = 0; d < D; ++d) {
      r[d] = xi[d] - x[j][d];
      if (g.periodic[d]) {
        for (const double s : {g.period[d], -g.period[d]}) {
          const double alt = (xi[d] + s) - x[j][d];
          if (std::abs(alt) < std::abs(r[d])) r[d] = alt;
        }
      }
    }
    if (r.squaredNorm() < radius * radius) out.push_back(static_cast<uint32_t>(j));
  }
  return out;
}

// Pairs within a rounding error of h (|r| = h exactly in real arithmetic, e.g. particles on
// cell faces or on a lattice of pitch h/2) may fall either side of r < h; they are left out of
// the comparison. Everything clearly inside h must be found, nothing clearly outside.
constexpr double kBand = 1e-9;

// Compares the grid's list with brute force: required subset of got, got subset of allowed, no
// particle listed twice.
bool ExpectSameNeighbours(const std::vector<uint32_t>& got, const std::vector<uint32_t>& required,
                          const std::vector<uint32_t>& allowed, const std::string& what) {
  const bool unique = std::adjacent_find(got.begin(), got.end()) == got.end();
  const bool complete = std::includes(got.begin(), got.end(), required.begin(), required.end());
  const bool exact = std::includes(allowed.begin(), allowed.end(), got.begin(), got.end());
  EXPECT_TRUE(unique) << what << ": a neighbour is visited twice";
  EXPECT_TRUE(complete) << what << ": the grid misses a neighbour";
  EXPECT_TRUE(exact) << what << ": the grid reports a non-neighbour";
  return unique && complete && exact;
}

// Through the grid: the same set, as original indices, sorted. Duplicates are kept, so a
// particle reached twice shows up as a mismatch.
template <int D>
std::vector<uint32_t> ViaGrid(const GridGeometry<D>& g, const Sorted& s, const VecArray<D>& xs,
                              const Vec<D>& xi, double h) {
  std::vector<uint32_t> out;
  for_each_neighbor_cell<D>(g, s.ranges, xi, [&](uint32_t b, uint32_t e, const Vec<D>& xq) {
    ASSERT_LE(b, e);
    ASSERT_LE(e, xs.size());
    for (uint32_t j = b; j < e; ++j) {
      if ((xq - xs[j]).squaredNorm() < h * h) out.push_back(s.order[j]);
    }
  });
  std::sort(out.begin(), out.end());
  return out;
}

// Checks the neighbours of the point xi among x (sorted into xs by s) and returns how many
// neighbours brute force requires.
template <int D>
size_t CheckQuery(const GridGeometry<D>& g, const Sorted& s, const VecArray<D>& x,
                  const VecArray<D>& xs, const Vec<D>& xi, double h, const std::string& what,
                  bool* ok) {
  const std::vector<uint32_t> got = ViaGrid(g, s, xs, xi, h);
  const std::vector<uint32_t> required = BruteForce(g, x, xi, h * (1 - kBand));
  const std::vector<uint32_t> allowed = BruteForce(g, x, xi, h * (1 + kBand));
  *ok = ExpectSameNeighbours(got, required, allowed, what) && *ok;
  return required.size();
}

template <int D>
void CheckSortInvariants(const GridGeometry<D>& g, const VecArray<D>& x, const Sorted& s) {
  const size_t n = x.size();
  ASSERT_EQ(s.order.size(), n);
  ASSERT_TRUE(s.ranges.built_for(g));
  EXPECT_EQ(s.ranges.sparse(), g.sparse);
  // The cells' ranges tile [0, n) in cell order.
  uint32_t next = 0;
  for (int64_t c = 0; c < g.num_cells(); ++c) {
    const auto [b, e] = s.ranges.cell(c);
    ASSERT_LE(b, e) << "cell " << c;
    if (b == e) continue;
    ASSERT_EQ(b, next) << "cell " << c;
    next = e;
  }
  EXPECT_EQ(next, n);
  // A permutation.
  std::vector<bool> seen(n, false);
  for (const uint32_t o : s.order) {
    ASSERT_LT(o, n);
    ASSERT_FALSE(seen[o]) << "index " << o << " appears twice";
    seen[o] = true;
  }
  // Every particle sits in the range of its own cell, and within a cell the original indices
  // increase (stability).
  for (int64_t c = 0; c < g.num_cells(); ++c) {
    const auto [b, e] = s.ranges.cell(c);
    for (uint32_t k = b; k < e; ++k) {
      ASSERT_EQ(g.linear_index(g.cell_of(x[s.order[k]])), c) << "sorted position " << k;
      if (k > b) {
        ASSERT_LT(s.order[k - 1], s.order[k]) << "not stable in cell " << c;
      }
    }
  }
}

// The cell ranges of every cell, to compare two layouts.
template <int D>
std::vector<std::pair<uint32_t, uint32_t>> AllRanges(const GridGeometry<D>& g, const Sorted& s) {
  std::vector<std::pair<uint32_t, uint32_t>> out;
  for (int64_t c = 0; c < g.num_cells(); ++c) {
    const auto r = s.ranges.cell(c);
    out.push_back(r.first == r.second ? std::pair<uint32_t, uint32_t>{0, 0} : r);
  }
  return out;
}

template <int D>
void CheckLayoutAgainstBruteForce(const GridSpec<D>& spec, double h, int n_random, uint32_t seed,
                                  bool sparse);

// Both layouts (dense and sparse) against brute force, and against each other: the same
// permutation and the same ranges.
template <int D>
void CheckAgainstBruteForce(const GridSpec<D>& spec, double h, int n_random, uint32_t seed) {
  for (const bool sparse : {false, true}) {
    SCOPED_TRACE(sparse ? "sparse" : "dense");
    CheckLayoutAgainstBruteForce<D>(spec, h, n_random, seed, sparse);
  }
  GridGeometry<D> g = MakeGrid(spec);
  const VecArray<D> x = MakeParticles(g, n_random, seed);
  const Sorted dense = SortByCell(g, x);
  g.sparse = true;
  const Sorted sparse = SortByCell(g, x);
  EXPECT_EQ(dense.order, sparse.order);
  EXPECT_EQ(AllRanges(g, dense), AllRanges(g, sparse));
}

template <int D>
void CheckLayoutAgainstBruteForce(const GridSpec<D>& spec, double h, int n_random, uint32_t seed,
                                  bool sparse) {
  GridGeometry<D> g = MakeGrid(spec);
  g.sparse = sparse;
  for (int d = 0; d < D; ++d) {
    ASSERT_GE(g.cell_size[d], h) << "test setup: cells must not be smaller than h";
    if (g.periodic[d]) {
      ASSERT_GE(g.counts[d], 3) << "test setup";
    }
  }
  const VecArray<D> x = MakeParticles(g, n_random, seed);
  const Sorted s = SortByCell(g, x);
  CheckSortInvariants(g, x, s);
  VecArray<D> xs(x.size());
  for (size_t k = 0; k < x.size(); ++k) xs[k] = x[s.order[k]];

  size_t pairs = 0, periodic_pairs = 0;
  bool ok = true;
  for (size_t k = 0; k < xs.size(); ++k) {
    const uint32_t i = s.order[k];
    std::ostringstream what;
    what << "particle " << i << " at " << x[i].transpose();
    pairs += CheckQuery(g, s, x, xs, xs[k], h, what.str(), &ok);
    if (!ok) return;
    for (const uint32_t j : BruteForce(g, x, x[i], h)) {
      periodic_pairs += (x[i] - x[j]).squaredNorm() >= h * h;
    }
  }
  // The case must be non-trivial: many pairs, and across periodic boundaries where there are any.
  EXPECT_GT(pairs, 3 * x.size());
  bool any_periodic = false;
  for (int d = 0; d < D; ++d) any_periodic |= g.periodic[d];
  if (any_periodic) {
    EXPECT_GT(periodic_pairs, 20u);
  }
}

// ---- 2D ----

TEST(NeighborGrid2D, AllWalls) {
  GridSpec<2> s{Vec<2>(-0.3, 0.1), Vec<2>(0.1, 0.1), IVec<2>(7, 5), {false, false}};
  CheckAgainstBruteForce<2>(s, 0.1, 500, 1);
}

TEST(NeighborGrid2D, AllWallsCellsLargerThanH) {
  GridSpec<2> s{Vec<2>(0, 0), Vec<2>(0.13, 0.11), IVec<2>(6, 4), {false, false}};
  CheckAgainstBruteForce<2>(s, 0.1, 500, 2);
}

TEST(NeighborGrid2D, PeriodicX) {
  GridSpec<2> s{Vec<2>(0.5, -1), Vec<2>(0.1, 0.1), IVec<2>(6, 5), {true, false}};
  CheckAgainstBruteForce<2>(s, 0.1, 500, 3);
}

TEST(NeighborGrid2D, PeriodicY) {
  GridSpec<2> s{Vec<2>(0, 0), Vec<2>(0.1, 0.1), IVec<2>(5, 7), {false, true}};
  CheckAgainstBruteForce<2>(s, 0.1, 500, 4);
}

TEST(NeighborGrid2D, AllPeriodicThreeCells) {
  GridSpec<2> s{Vec<2>(0, 0), Vec<2>(0.1, 0.1), IVec<2>(3, 3), {true, true}};
  CheckAgainstBruteForce<2>(s, 0.1, 300, 5);
}

TEST(NeighborGrid2D, AllPeriodicThreeCellsMixed) {
  GridSpec<2> s{Vec<2>(-0.2, 0.3), Vec<2>(0.1, 0.1), IVec<2>(3, 8), {true, true}};
  CheckAgainstBruteForce<2>(s, 0.1, 500, 6);
}

// Period / h not an integer: L = 1 with h = 0.3 gives 3 cells of 1/3 > h; L = 1.37 gives 4.
TEST(NeighborGrid2D, AllPeriodicNonIntegerRatio) {
  const double h = 0.3;
  GridSpec<2> s{Vec<2>(0, 0), Vec<2>(1.0 / 3, 1.37 / 4), IVec<2>(3, 4), {true, true}};
  CheckAgainstBruteForce<2>(s, h, 500, 7);
}

// Particles slightly outside the grid along wall axes are clamped into the edge cells; they
// must still see all their neighbours (everything within h of them lies in the edge cells).
TEST(NeighborGrid2D, ParticlesJustOutsideWallAxes) {
  const GridGeometry<2> g =
      MakeGrid<2>({Vec<2>(0, 0), Vec<2>(0.1, 0.1), IVec<2>(5, 4), {false, false}});
  VecArray<2> x = MakeParticles(g, 300, 8);
  const Vec<2> hi = GridHi(g);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(0, 1), out(0, 0.05);
  for (int k = 0; k < 40; ++k) {
    x.push_back(Vec<2>(-out(rng), u(rng) * hi[1]));
    x.push_back(Vec<2>(hi[0] + out(rng), u(rng) * hi[1]));
    x.push_back(Vec<2>(u(rng) * hi[0], -out(rng)));
    x.push_back(Vec<2>(u(rng) * hi[0], hi[1] + out(rng)));
  }
  const Sorted s = SortByCell(g, x);
  CheckSortInvariants(g, x, s);
  VecArray<2> xs(x.size());
  for (size_t k = 0; k < x.size(); ++k) xs[k] = x[s.order[k]];
  bool ok = true;
  for (size_t k = 0; k < xs.size(); ++k) {
    std::ostringstream what;
    what << "particle at " << xs[k].transpose();
    CheckQuery(g, s, x, xs, xs[k], 0.1, what.str(), &ok);
    if (!ok) return;
  }
}

TEST(NeighborGrid2D, SortIsStableWithManyParticlesPerCell) {
  const GridGeometry<2> g =
      MakeGrid<2>({Vec<2>(0, 0), Vec<2>(1, 1), IVec<2>(3, 3), {false, false}});
  // Many particles per cell, inserted in an interleaved order.
  VecArray<2> x;
  std::mt19937 rng(10);
  std::uniform_real_distribution<double> u(0, 3);
  for (int k = 0; k < 2000; ++k) x.push_back(Vec<2>(u(rng), u(rng)));
  const Sorted s = SortByCell(g, x);
  CheckSortInvariants(g, x, s);
  // Deterministic: the same input gives the same permutation.
  const Sorted again = SortByCell(g, x);
  EXPECT_EQ(again.order, s.order);
  EXPECT_EQ(AllRanges(g, again), AllRanges(g, s));
  // The sparse layout: the same permutation and ranges.
  GridGeometry<2> gs = g;
  gs.sparse = true;
  const Sorted sparse = SortByCell(gs, x);
  CheckSortInvariants(gs, x, sparse);
  EXPECT_EQ(sparse.order, s.order);
  EXPECT_EQ(AllRanges(gs, sparse), AllRanges(g, s));
}

TEST(NeighborGrid2D, EmptyInput) {
  for (const bool sparse : {false, true}) {
    GridGeometry<2> g = MakeGrid<2>({Vec<2>(0, 0), Vec<2>(1, 1), IVec<2>(4, 3), {true, false}});
    g.sparse = sparse;
    const Sorted s = SortByCell(g, VecArray<2>{});
    EXPECT_TRUE(s.order.empty());
    EXPECT_TRUE(s.ranges.built_for(g));
    for (int64_t c = 0; c < g.num_cells(); ++c) {
      EXPECT_EQ(s.ranges.cell(c).first, s.ranges.cell(c).second) << "cell " << c;
    }
    int calls = 0;
    for_each_neighbor_cell<2>(g, s.ranges, Vec<2>(0.5, 0.5),
                              [&](uint32_t, uint32_t, const Vec<2>&) { ++calls; });
    EXPECT_EQ(calls, 0) << "empty cells are skipped";
  }
}

// A sparse grid far too large to hold densely (1e10 cells in 2D, 1e15 in 3D) with a few clusters
// of particles, one at the far corner: brute force agrees, and the ranges' memory follows the
// particle count.
template <int D>
void CheckHugeSparseGrid() {
  const double h = 0.1;
  GridGeometry<D> g;
  g.sparse = true;
  for (int d = 0; d < D; ++d) {
    g.origin[d] = -1;
    g.cell_size[d] = h;
    g.inv_cell_size[d] = 1 / h;
    g.counts[d] = 100000;
  }
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(0, 0.5);
  VecArray<D> x;
  for (const double at : {0.0, 3000.0, 9998.0}) {
    for (int k = 0; k < 300; ++k) {
      Vec<D> p;
      for (int d = 0; d < D; ++d) p[d] = at + u(rng);
      x.push_back(p);
    }
  }
  const Sorted s = SortByCell(g, x);
  ASSERT_TRUE(s.ranges.built_for(g));
  EXPECT_LE(s.ranges.stored_cells(), x.size());
  EXPECT_LT(s.ranges.capacity_bytes(), 64 * x.size());
  VecArray<D> xs(x.size());
  for (size_t k = 0; k < x.size(); ++k) xs[k] = x[s.order[k]];
  bool ok = true;
  size_t pairs = 0;
  for (size_t k = 0; k < xs.size() && ok; ++k) {
    std::ostringstream what;
    what << "particle at " << xs[k].transpose();
    pairs += CheckQuery(g, s, x, xs, xs[k], h, what.str(), &ok);
  }
  EXPECT_GT(pairs, 3 * x.size());
}

TEST(NeighborGrid2D, HugeSparseGrid) { CheckHugeSparseGrid<2>(); }
TEST(NeighborGrid3D, HugeSparseGrid) { CheckHugeSparseGrid<3>(); }

// ---- 3D ----

TEST(NeighborGrid3D, AllWalls) {
  GridSpec<3> s{Vec<3>(-0.2, 0, 0.4), Vec<3>(0.1, 0.1, 0.1), IVec<3>(5, 4, 6), {}};
  CheckAgainstBruteForce<3>(s, 0.1, 700, 11);
}

TEST(NeighborGrid3D, PeriodicX) {
  GridSpec<3> s{Vec<3>(0, 0, 0), Vec<3>(0.1, 0.1, 0.1), IVec<3>(4, 4, 4), {true, false, false}};
  CheckAgainstBruteForce<3>(s, 0.1, 700, 12);
}

TEST(NeighborGrid3D, PeriodicZThreeCells) {
  GridSpec<3> s{Vec<3>(0, 0, 0), Vec<3>(0.1, 0.1, 0.1), IVec<3>(4, 5, 3), {false, false, true}};
  CheckAgainstBruteForce<3>(s, 0.1, 700, 13);
}

TEST(NeighborGrid3D, PeriodicXYWallZ) {
  GridSpec<3> s{Vec<3>(0, -0.5, 0), Vec<3>(0.1, 0.1, 0.1), IVec<3>(3, 4, 4), {true, true, false}};
  CheckAgainstBruteForce<3>(s, 0.1, 700, 14);
}

TEST(NeighborGrid3D, AllPeriodicThreeCells) {
  GridSpec<3> s{Vec<3>(0, 0, 0), Vec<3>(0.1, 0.1, 0.1), IVec<3>(3, 3, 3), {true, true, true}};
  CheckAgainstBruteForce<3>(s, 0.1, 500, 15);
}

TEST(NeighborGrid3D, AllPeriodicNonIntegerRatio) {
  const double h = 0.3;
  GridSpec<3> s{Vec<3>(0.1, 0.2, -0.3),
                Vec<3>(1.0 / 3, 1.37 / 4, 1.0 / 3),
                IVec<3>(3, 4, 3),
                {true, true, true}};
  CheckAgainstBruteForce<3>(s, h, 700, 16);
}

// ---- Through the real pipeline ----

// Neighbours of the `query` points among `targets` (sorted by cell of the model's grid, with
// `order` the permutation from their original order and `ranges` the cell offsets), via the
// grid and by brute force. Returns the number of required pairs.
template <int D>
size_t CheckModelGrid(const Model<D>& m, const VecArray<D>& query, const VecArray<D>& targets,
                      const CellRanges& ranges, const std::vector<uint32_t>& order) {
  const Sorted s{order, ranges};
  VecArray<D> original(targets.size());
  for (size_t k = 0; k < targets.size(); ++k) original[order[k]] = targets[k];
  size_t pairs = 0;
  bool ok = true;
  for (size_t i = 0; i < query.size(); ++i) {
    std::ostringstream what;
    what << "query " << i << " at " << query[i].transpose();
    pairs += CheckQuery(m.grid, s, original, targets, query[i], m.h, what.str(), &ok);
    if (!ok) break;
  }
  return pairs;
}

std::vector<uint32_t> Identity(size_t n) {
  std::vector<uint32_t> id(n);
  for (size_t k = 0; k < n; ++k) id[k] = static_cast<uint32_t>(k);
  return id;
}

Scene TaylorGreenScene() {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {1, 1, 0}};
  s.periodic = {true, true, false};
  s.particle_spacing = 0.02;
  s.gravity = {0, 0, 0};
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 10;
  s.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = 0.01};
  FluidBlock b;
  b.shape = BoxShape{s.domain.lo, s.domain.hi};
  s.fluid_blocks.push_back(b);
  return s;
}

TEST(NeighborGridPipeline, PeriodicTaylorGreenBox) {
  auto compiled = compile_scene_as<2>(TaylorGreenScene());
  ASSERT_TRUE(compiled.ok()) << compiled.status();
  const Model<2>& m = **compiled;
  ASSERT_EQ(m.num_fluid(), 2500u);
  EXPECT_EQ(m.num_solid(), 0u);
  for (int d = 0; d < 2; ++d) {
    EXPECT_TRUE(m.grid.periodic[d]);
    EXPECT_GE(m.grid.counts[d], 3);
    EXPECT_GE(m.grid.cell_size[d], m.h * (1 - 1e-12));
    EXPECT_NEAR(m.grid.period[d], 1.0, 1e-12);
    EXPECT_NEAR(m.grid.origin[d], 0.0, 1e-12);
    EXPECT_NEAR(m.grid.counts[d] * m.grid.cell_size[d], 1.0, 1e-12);
  }
  const Sorted s = SortByCell(m.grid, m.x0);
  CheckSortInvariants(m.grid, m.x0, s);
  VecArray<2> xs(m.x0.size());
  for (size_t k = 0; k < xs.size(); ++k) xs[k] = m.x0[s.order[k]];
  // A uniform periodic lattice of pitch h/2: every particle has the same neighbours, the lattice
  // points strictly inside the disc of radius 2 pitches (|k|^2 < 4: 9 of them, itself included).
  bool ok = true;
  for (size_t k = 0; k < xs.size(); ++k) {
    std::ostringstream what;
    what << "particle " << s.order[k] << " at " << xs[k].transpose();
    ASSERT_EQ(CheckQuery(m.grid, s, m.x0, xs, xs[k], m.h, what.str(), &ok), 9u) << what.str();
    if (!ok) return;
  }
}

// A walled 2D scene with wall and obstacle solids: fluid-solid and solid-solid neighbours through
// the model's grid and its stored (sorted) solids match brute force, so the grid covers the
// solid layers behind the walls.
TEST(NeighborGridPipeline, WalledSceneWithSolids) {
  Scene sc;
  sc.dimension = 2;
  sc.domain = {{0, 0, 0}, {0.6, 0.4, 0}};
  sc.particle_spacing = 0.02;
  std::get<TaitParams>(sc.fluid.equation_of_state).sound_speed = 20;
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {0.3, 0.2, 0}};
  sc.fluid_blocks.push_back(b);
  sc.obstacles.push_back({{{0.4, 0.0, 0}, {0.5, 0.1, 0}}});
  auto compiled = compile_scene_as<2>(sc);
  ASSERT_TRUE(compiled.ok()) << compiled.status();
  const Model<2>& m = **compiled;
  ASSERT_GT(m.num_solid(), 0u);
  const std::vector<uint32_t> id = Identity(m.num_solid());
  CheckSortInvariants(m.grid, m.solids.x, Sorted{id, m.solids.cells});
  // Fluid along the left wall and the floor sees solids.
  EXPECT_GT(CheckModelGrid(m, m.x0, m.solids.x, m.solids.cells, id), 50u);
  EXPECT_GT(CheckModelGrid(m, m.solids.x, m.solids.x, m.solids.cells, id), 4 * m.num_solid());
}

TEST(NeighborGridPipeline, Periodic3DBox) {
  Scene sc;
  sc.dimension = 3;
  sc.domain = {{0, 0, 0}, {0.3, 0.24, 0.27}};
  sc.periodic = {true, false, true};
  sc.particle_spacing = 0.03;
  sc.support_factor = 2.2;  // period / h is not an integer
  std::get<TaitParams>(sc.fluid.equation_of_state).sound_speed = 20;
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {0.3, 0.12, 0.27}};
  sc.fluid_blocks.push_back(b);
  auto compiled = compile_scene_as<3>(sc);
  ASSERT_TRUE(compiled.ok()) << compiled.status();
  const Model<3>& m = **compiled;
  for (const int d : {0, 2}) {
    EXPECT_GE(m.grid.counts[d], 3);
    EXPECT_GE(m.grid.cell_size[d], m.h);
  }
  const Sorted s = SortByCell(m.grid, m.x0);
  CheckSortInvariants(m.grid, m.x0, s);
  VecArray<3> xs(m.x0.size());
  for (size_t k = 0; k < xs.size(); ++k) xs[k] = m.x0[s.order[k]];
  EXPECT_GT(CheckModelGrid(m, m.x0, xs, s.ranges, s.order), 10 * m.x0.size());
  ASSERT_GT(m.num_solid(), 0u);
  const std::vector<uint32_t> id = Identity(m.num_solid());
  CheckSortInvariants(m.grid, m.solids.x, Sorted{id, m.solids.cells});
  EXPECT_GT(CheckModelGrid(m, m.x0, m.solids.x, m.solids.cells, id), m.x0.size());
}

// A periodic extent of exactly 3 support radii (the smallest validation accepts): 1.17 / 0.39
// rounds to 2.9999999999999996, so the grid may end up with fewer than 3 cells along x. The
// neighbour sets must still be right (each pair is seen through one image only, as L > 2 h).
TEST(NeighborGridPipeline, PeriodicExtentOfExactlyThreeSupportRadii) {
  Scene sc;
  sc.dimension = 2;
  sc.domain = {{0, 0, 0}, {1.17, 1.04, 0}};
  sc.periodic = {true, false, false};
  sc.particle_spacing = 0.13;
  sc.support_factor = 3;
  std::get<TaitParams>(sc.fluid.equation_of_state).sound_speed = 20;
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {1.17, 0.52, 0}};
  sc.fluid_blocks.push_back(b);
  auto compiled = compile_scene_as<2>(sc);
  ASSERT_TRUE(compiled.ok()) << compiled.status();
  const Model<2>& m = **compiled;
  EXPECT_GE(m.grid.cell_size[0], m.h * (1 - 1e-12));  // equal to h up to rounding
  const Sorted s = SortByCell(m.grid, m.x0);
  CheckSortInvariants(m.grid, m.x0, s);
  VecArray<2> xs(m.x0.size());
  for (size_t k = 0; k < xs.size(); ++k) xs[k] = m.x0[s.order[k]];
  EXPECT_GT(CheckModelGrid(m, m.x0, xs, s.ranges, s.order), 5 * m.x0.size());
}

}  // namespace
}  // namespace sph
