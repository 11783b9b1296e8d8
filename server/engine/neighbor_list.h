// Compact per-step neighbour lists.
//
// The neighbour search (neighbor_search.h, the stage after the sort) walks the 3^d grid cells
// around each fluid particle once per step and keeps the fluid and solid particles that lie
// within the support radius (self included); the pair stages of the same step (density, forces,
// shifting, the artificial-viscosity time-step term) walk these lists instead of the cells. The
// cells hold about 3 candidates per neighbour in 2D and 6.4 in 3D (27 h^3 against 4/3 pi h^3), and
// a rejected candidate in a branchy loop is a likely branch miss, so the cell walk is the costly
// part of a pair loop; the lists pay it once.
//
// Lists are kept per block of kBlock consecutive (cell-sorted) particles, each block's lists
// concatenated in one buffer: blocks are built in parallel with no prefix pass, and the buffers
// keep their capacity between steps. Entries are in the cell walk's order, so a sum over a list
// adds its terms in the same order as a sum over the cells.
//
// A list names the neighbour, not the periodic image it was found through: along a periodic
// axis, a user takes the minimum image of x_i - x_j (min_image()), which is unique for pairs
// within h because the grid has at least three cells of at least h along such an axis.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "server/engine/candidate_test.h"
#include "server/engine/neighbor_grid.h"
#include "server/engine/types.h"

namespace sph {

class NeighborLists {
  struct Block {
    std::vector<uint32_t> fluid, solid;
  };

 public:
  static constexpr int64_t kBlock = 256;

  // Sizes the per-particle offsets for n particles (the buffers keep their capacity).
  void resize(int64_t n) {
    fluid_end_.resize(n);
    solid_end_.resize(n);
    blocks_.resize((n + kBlock - 1) / kBlock);
    n_ = n;
  }
  int64_t size() const { return n_; }
  int64_t num_blocks() const { return static_cast<int64_t>(blocks_.size()); }

  std::span<const uint32_t> fluid(int64_t i) const {
    const uint32_t b = (i % kBlock) == 0 ? 0 : fluid_end_[i - 1];
    return {blocks_[i / kBlock].fluid.data() + b, fluid_end_[i] - b};
  }
  std::span<const uint32_t> solid(int64_t i) const {
    const uint32_t b = (i % kBlock) == 0 ? 0 : solid_end_[i - 1];
    return {blocks_[i / kBlock].solid.data() + b, solid_end_[i] - b};
  }

  // Entries (fluid + solid) in all lists, and the bytes the buffers hold.
  size_t entries() const {
    size_t total = 0;
    for (int64_t b = 0; b < num_blocks(); ++b) {
      const int64_t last = std::min(n_, (b + 1) * kBlock) - 1;
      if (last >= b * kBlock) total += fluid_end_[last] + solid_end_[last];
    }
    return total;
  }
  size_t capacity_bytes() const {
    size_t total = (fluid_end_.capacity() + solid_end_.capacity()) * sizeof(uint32_t);
    for (const Block& b : blocks_) total += (b.fluid.capacity() + b.solid.capacity()) * sizeof(uint32_t);
    return total;
  }

  // Builds the lists of one block: its particles are added in order, each with add_fluid() and
  // add_solid() (either may be skipped), then finish().
  template <int Dim>
  class BlockWriter {
   public:
    BlockWriter(NeighborLists* lists, int64_t block)
        : lists_(lists), buf_(&lists->blocks_[block]), next_(block * kBlock) {}

    // Appends the particles j in the cells around xi that pass the candidate test, and returns
    // their count: the test is on single-precision positions (`xf`, relative to the grid origin)
    // against a radius widened by the rounding they can carry (`h2f`, see candidate_radius2()),
    // so the list holds every particle within h and, at most, a few just past it, which the
    // kernels weigh 0. The cell ranges to test are found once per cell (the particles are
    // sorted by cell, so consecutive particles share them); the test runs over each range with
    // compact_candidates().
    uint32_t add_fluid(const GridGeometry<Dim>& grid, const CellRanges& cells,
                       const AxisArraysF<Dim>& xf, const Vec<Dim>& xi, float h2f) {
      return add(grid, cells, xf, xi, h2f, &fluid_rows_, &buf_->fluid, &fluid_size_);
    }
    uint32_t add_solid(const GridGeometry<Dim>& grid, const CellRanges& cells,
                       const AxisArraysF<Dim>& xf, const Vec<Dim>& xi, float h2f) {
      return add(grid, cells, xf, xi, h2f, &solid_rows_, &buf_->solid, &solid_size_);
    }
    void finish() {
      lists_->fluid_end_[next_] = static_cast<uint32_t>(fluid_size_);
      lists_->solid_end_[next_] = static_cast<uint32_t>(solid_size_);
      ++next_;
    }

   private:
    // The candidate ranges around one cell, with the periodic image offset of each (x_query -
    // x_i as for_each_neighbor_cell gives it).
    struct CellRows {
      int64_t cell = -1;
      int n = 0;
      uint32_t total = 0;
      std::array<uint32_t, 27> begin{}, end{};
      std::array<Vec<Dim>, 27> shift{};
    };

    static uint32_t add(const GridGeometry<Dim>& grid, const CellRanges& cells,
                        const AxisArraysF<Dim>& xf, const Vec<Dim>& xi, float h2f,
                        CellRows* rows, std::vector<uint32_t>* out, size_t* size) {
      const int64_t cell = grid.linear_index(grid.cell_of(xi));
      if (cell != rows->cell) {
        rows->cell = cell;
        rows->n = 0;
        rows->total = 0;
        for_each_neighbor_cell<Dim>(grid, cells, xi,
                                    [&](uint32_t b, uint32_t e, const Vec<Dim>& xq) {
                                      rows->begin[rows->n] = b;
                                      rows->end[rows->n] = e;
                                      rows->shift[rows->n] = xq - xi;
                                      rows->total += e - b;
                                      ++rows->n;
                                    });
      }
      const size_t begin = *size;
      // The compaction stores whole vectors: room for kLanes - 1 entries past the last.
      // Grown by a quarter: a block's lists change little from step to step, so the buffer
      // settles just above its need.
      // (reserve() first: resize() alone would double the capacity.)
      if (begin + rows->total + kLanes > out->size()) {
        const size_t want = std::max(begin + rows->total + kLanes, out->size() + out->size() / 4);
        out->reserve(want);
        out->resize(want);
      }
      uint32_t* o = out->data() + begin;
      uint32_t c = 0;
      for (int r = 0; r < rows->n; ++r) {
        const uint32_t b = rows->begin[r];
        float q[3] = {0, 0, 0};
        for (int d = 0; d < Dim; ++d) {
          q[d] = static_cast<float>(xi[d] + rows->shift[r][d] - grid.float_origin()[d]);
        }
        c += compact_candidates<Dim>(q, xf[0].data() + b, xf[Dim > 1 ? 1 : 0].data() + b,
                                     xf[Dim > 2 ? 2 : 0].data() + b, rows->end[r] - b, h2f, b,
                                     o + c);
      }
      *size = begin + c;
      return c;
    }

    NeighborLists* lists_;
    Block* buf_;
    int64_t next_;  // the particle finish() closes
    size_t fluid_size_ = 0, solid_size_ = 0;
    CellRows fluid_rows_, solid_rows_;
  };

 private:
  std::vector<Block> blocks_;
  std::vector<uint32_t> fluid_end_, solid_end_;  // per particle: end offset in its block's buffer
  int64_t n_ = 0;
};

// Whether the pair loops over a neighbour list run vectorised (several pairs per instruction,
// the neighbours' fields gathered): in 3D, where a list holds ~40 pairs; not in 2D, where ~13
// pairs do not pay for the gathers and the vector loop's set-up (measured with sph_bench: the
// vectorised 2D force stage was 1.6x slower than the scalar one, the 3D one 1.3x faster).
template <int Dim>
inline constexpr bool kVectorPairs = Dim >= 3;

// The squared radius of the single-precision candidate test: h^2 widened by 16 times the
// rounding a float coordinate relative to the grid's float_origin() can carry (2^-24 of the
// largest coordinate, for both points, in |r|^2 ~ 2 h |dr|), so no pair within h is dropped.
// The largest coordinate is bounded by the grid's largest extent on a dense grid, and by
// `reach` on a sparse one: the largest |x - float_origin()| over the particles and the query
// points (periodic images included), which build_neighbor_lists() measures each step.
template <int Dim>
float candidate_radius2(const GridGeometry<Dim>& grid, Real h, Real reach = 0) {
  Real extent = 0;
  if (grid.sparse) {
    extent = reach;
  } else {
    for (int d = 0; d < Dim; ++d)
      extent = std::max<Real>(extent, grid.counts[d] * grid.cell_size[d]);
  }
  const Real rel = 16 * 2 * 2 * std::ldexp(Real{1}, -24) * extent / h;  // relative to h^2
  return static_cast<float>(h * h * (1 + rel + 1e-6));
}

// The minimum-image separation along the periodic axes as the vectorised pair loops compute it,
// r[d] -= per[d] * nearbyint(r[d] * inv_per[d]): per[d] = 0 along the other axes leaves them as
// they are.
struct PeriodicShift {
  Real per[3] = {0, 0, 0}, inv_per[3] = {0, 0, 0};
  template <int Dim>
  explicit PeriodicShift(const GridGeometry<Dim>& grid) {
    for (int d = 0; d < Dim; ++d) {
      if (grid.periodic[d]) {
        per[d] = grid.period[d];
        inv_per[d] = 1 / grid.period[d];
      }
    }
  }
};

// x_i - x_j as the nearest periodic image along the periodic axes.
template <int Dim>
inline Vec<Dim> min_image(const GridGeometry<Dim>& grid, Vec<Dim> r) {
  for (int d = 0; d < Dim; ++d) {
    if (grid.periodic[d]) r[d] -= grid.period[d] * std::nearbyint(r[d] / grid.period[d]);
  }
  return r;
}

}  // namespace sph
