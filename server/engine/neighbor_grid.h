// Uniform background grid for the neighbour search (the lecture's "grid size = h, 9 cells in 2D,
// 27 in 3D").
//
// Particles are kept sorted by cell (by the cell's linear index, stably), so the particles of
// one cell are a contiguous index range of the particle arrays. CellRanges finds that range in
// one of two layouts with the same ranges (and so the same particle order, neighbour lists and
// bits): dense, an offset per grid cell (memory follows the domain's volume), or sparse, the
// occupied cells only, found through a hash table (memory follows the particle count: compact
// hashing in the manner of Ihmsen et al. 2011). dense_cells_fit() chooses. The neighbour search
// (neighbor_search.h) walks the 3^d ranges around each particle once per step and stores what it
// finds as the step's neighbour lists (neighbor_list.h); the pair stages walk those lists, not the
// grid. Along a periodic axis the grid wraps, and the candidates of a wrapped cell are tested
// against the periodic image of the query point, so the cell walk computes no minimum image per
// candidate (the pair loops over the lists take one per pair, min_image()).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "server/engine/types.h"

namespace sph {

template <int Dim>
struct GridGeometry {
  Vec<Dim> origin = Vec<Dim>::Zero();     // lower corner of cell (0, ..., 0), m
  Vec<Dim> cell_size = Vec<Dim>::Ones();  // >= the support radius (up to rounding), m
  Vec<Dim> inv_cell_size = Vec<Dim>::Ones();
  IVec<Dim> counts = IVec<Dim>::Ones();  // cells per axis (>= 3 along periodic axes)
  std::array<bool, Dim> periodic{};
  Vec<Dim> period = Vec<Dim>::Zero();  // domain length along periodic axes, m
  bool sparse = false;  // CellRanges keep the occupied cells only (dense_cells_fit())
  // Sparse grids: the origin of the single-precision positions of the candidate test (near the
  // particles, the centre of their initial box, so that a float keeps its precision however
  // far the domain reaches); dense grids use `origin`. See float_origin().
  Vec<Dim> sparse_float_origin = Vec<Dim>::Zero();

  const Vec<Dim>& float_origin() const { return sparse ? sparse_float_origin : origin; }

  bool any_periodic() const {
    for (int d = 0; d < Dim; ++d) {
      if (periodic[d]) return true;
    }
    return false;
  }

  int64_t num_cells() const {
    int64_t n = 1;
    for (int d = 0; d < Dim; ++d) n *= counts[d];
    return n;
  }

  // Cell coordinates of a point. Points outside the grid are clamped into the edge cells along
  // every axis: integrate() wraps positions into the domain along periodic axes, and the
  // stability monitor reports particles that leave it across a wall.
  IVec<Dim> cell_of(const Vec<Dim>& x) const {
    IVec<Dim> c;
    for (int d = 0; d < Dim; ++d) {
      const Real f = (x[d] - origin[d]) * inv_cell_size[d];
      // Negative, NaN and huge values land in an edge cell; the monitor diagnoses them.
      if (!(f >= 0)) {
        c[d] = 0;
      } else if (f >= counts[d]) {
        c[d] = counts[d] - 1;
      } else {
        c[d] = static_cast<int>(f);
      }
    }
    return c;
  }

  int64_t linear_index(const IVec<Dim>& c) const {
    int64_t idx = c[Dim - 1];
    for (int d = Dim - 2; d >= 0; --d) idx = idx * counts[d] + c[d];
    return idx;
  }
};

// The layout rule: a grid is dense while its cells are at most kDenseCellsPerParticle per
// particle (fluid and solid, as validate_scene() estimates them) or at most kDenseCellsFloor, and
// within the dense limit max_dense_cells (CompileOptions::max_grid_cells); else sparse. A dense
// cell costs 4 bytes (twice with solids) and an occupied sparse one about 28 (the estimate charges
// one per particle, state_memory.h), so at the bound the dense layout costs at most what the sparse
// one would; below it, the dense lookups are the cheaper (a load against a hash probe).
inline constexpr double kDenseCellsPerParticle = 8;
inline constexpr double kDenseCellsFloor = 4096;
inline bool dense_cells_fit(double cells, double particles, double max_dense_cells) {
  return cells <= max_dense_cells &&
         (cells <= kDenseCellsFloor || cells <= kDenseCellsPerParticle * particles);
}
// The sparse layout's limits: cell coordinates are ints, linear indices 62-bit keys.
inline constexpr double kMaxCellsPerAxis = double(int64_t{1} << 30);
inline constexpr double kMaxSparseCells = double(int64_t{1} << 62);

// The particles of each cell, sorted by cell: cell c holds the index range cell(c).
class CellRanges {
 public:
  // [begin, end) of the particles of cells first .. first + n - 1 (consecutive linear indices,
  // n <= 3, within one row of the grid); begin == end when they are all empty.
  std::pair<uint32_t, uint32_t> run(int64_t first, int n) const {
    if (!sparse_) return {start_[first], start_[first + n]};
    return sparse_run(static_cast<uint64_t>(first), n);
  }
  std::pair<uint32_t, uint32_t> cell(int64_t c) const { return run(c, 1); }

  // Whether sort_by_cell() built it for this grid (the layout and the cell count agree).
  template <int Dim>
  bool built_for(const GridGeometry<Dim>& grid) const {
    return num_cells_ == grid.num_cells() && sparse_ == grid.sparse;
  }
  bool sparse() const { return sparse_; }
  // Occupied cells (sparse layout; the dense one counts every cell).
  size_t stored_cells() const {
    return sparse_ ? keys_.size() : start_.size() - (start_.empty() ? 0 : 1);
  }
  // The bytes its arrays hold (capacity).
  size_t capacity_bytes() const {
    return start_.capacity() * sizeof(uint32_t) + keys_.capacity() * sizeof(uint64_t) +
           begin_.capacity() * sizeof(uint32_t) + table_.capacity() * sizeof(uint32_t) +
           particle_keys_.capacity() * sizeof(uint64_t);
  }
  // Sparse layout: fn(linear index, begin, end) for each occupied cell, in increasing index.
  template <class Fn>
  void for_each_occupied(Fn&& fn) const {
    for (size_t k = 0; k < keys_.size(); ++k)
      fn(static_cast<int64_t>(keys_[k]), begin_[k], begin_[k + 1]);
  }
  // Frees the sort's scratch (for ranges that are built once, the solids').
  void release_scratch() { particle_keys_ = {}; }
  // Open faces: particles left the sorted arrays, which kept their order; removed_before[k] is
  // the number removed among [0, k) of the n there were.
  void remove_particles(const std::vector<uint32_t>& removed_before, size_t n) {
    for (uint32_t& s : start_) s -= removed_before[std::min<size_t>(s, n)];
    for (uint32_t& s : begin_) s -= removed_before[std::min<size_t>(s, n)];
  }

 private:
  template <int Dim>
  friend void sort_by_cell(const GridGeometry<Dim>&, const VecArray<Dim>&, std::vector<uint32_t>*,
                           std::vector<uint32_t>*, CellRanges*);
  static constexpr uint32_t kEmpty = 0xffffffffu;

  // The slot of an occupied cell in keys_, or -1.
  int64_t find(uint64_t key) const {
    uint64_t h = (key * 0x9e3779b97f4a7c15ull) >> hash_shift_;
    while (true) {
      const uint32_t slot = table_[h];
      if (slot == kEmpty) return -1;
      if (keys_[slot] == key) return slot;
      h = (h + 1) & table_mask_;
    }
  }
  std::pair<uint32_t, uint32_t> sparse_run(uint64_t first, int n) const {
    // The occupied cells of the run are consecutive in keys_ (sorted): the first one found,
    // then those that follow it below first + n.
    for (int k = 0; k < n; ++k) {
      const int64_t slot = find(first + k);
      if (slot < 0) continue;
      int64_t last = slot;
      const int64_t m = static_cast<int64_t>(keys_.size());
      while (last + 1 < m && keys_[last + 1] < first + n) ++last;
      return {begin_[slot], begin_[last + 1]};
    }
    return {0, 0};
  }

  bool sparse_ = false;
  int64_t num_cells_ = -1;       // cells of the grid it was built for (-1: never built)
  std::vector<uint32_t> start_;  // dense: cell c holds [start_[c], start_[c + 1])
  std::vector<uint64_t> keys_;   // sparse: the occupied cells' linear indices, increasing
  std::vector<uint32_t> begin_;  // sparse: keys_[k] holds [begin_[k], begin_[k + 1])
  std::vector<uint32_t> table_;  // sparse: open addressing (linear probing), slots of keys_
  uint64_t table_mask_ = 0;
  int hash_shift_ = 64;
  std::vector<uint64_t> particle_keys_;  // sparse: the sort's scratch, a key per particle
};

// Sorts particles by cell: fills `order` with the stable permutation (order[k] = old index of
// the k-th particle after sorting) and `ranges` with the cell offsets, in the grid's layout (the
// same permutation and ranges in either). Deterministic: the same input gives the same
// permutation whatever the thread count.
template <int Dim>
void sort_by_cell(const GridGeometry<Dim>& grid, const VecArray<Dim>& x,
                  std::vector<uint32_t>* order, std::vector<uint32_t>* cell_scratch,
                  CellRanges* ranges);

// Calls fn(begin, end, x_query) for each of the 3^d cells around x_i, where x_query is x_i
// itself or, for a cell reached across a periodic axis, its periodic image on that side, so
// that r_ij = x_query - x_j is the minimum-image separation.
template <int Dim, class Fn>
inline void for_each_neighbor_cell(const GridGeometry<Dim>& grid, const CellRanges& ranges,
                                   const Vec<Dim>& xi, Fn&& fn) {
  const IVec<Dim> ci = grid.cell_of(xi);
  // Per axis, the (cell, shift) pairs to visit; at most 3, fewer at a wall.
  std::array<int, 3> cell[Dim];
  std::array<Real, 3> shift[Dim];
  int n[Dim];
  for (int d = 0; d < Dim; ++d) {
    n[d] = 0;
    for (int o = -1; o <= 1; ++o) {
      int c = ci[d] + o;
      Real s = 0;
      if (c < 0 || c >= grid.counts[d]) {
        if (!grid.periodic[d]) continue;
        if (c < 0) {
          c += grid.counts[d];
          s = grid.period[d];  // neighbours near hi are seen from x_i + L
        } else {
          c -= grid.counts[d];
          s = -grid.period[d];
        }
      }
      cell[d][n[d]] = c;
      shift[d][n[d]] = s;
      ++n[d];
    }
  }
  const int nx = n[0];
  const int ny = Dim > 1 ? n[1 % Dim] : 1;
  const int nz = Dim > 2 ? n[2 % Dim] : 1;
  IVec<Dim> c;
  Vec<Dim> xq;
  for (int kz = 0; kz < nz; ++kz) {
    for (int ky = 0; ky < ny; ++ky) {
      if constexpr (Dim > 2) {
        c[2 % Dim] = cell[2 % Dim][kz];
        xq[2 % Dim] = xi[2 % Dim] + shift[2 % Dim][kz];
      }
      if constexpr (Dim > 1) {
        c[1 % Dim] = cell[1 % Dim][ky];
        xq[1 % Dim] = xi[1 % Dim] + shift[1 % Dim][ky];
      }
      // For fixed (y, z) the cells along x are consecutive, so without a wrap along x their
      // particles form one contiguous range.
      bool wrapped_x = false;
      for (int kx = 0; kx < nx; ++kx) wrapped_x |= shift[0][kx] != 0;
      if (!wrapped_x) {
        c[0] = cell[0][0];
        xq[0] = xi[0];
        const auto [b, e] = ranges.run(grid.linear_index(c), nx);
        if (b != e) fn(b, e, xq);
        continue;
      }
      for (int kx = 0; kx < nx; ++kx) {
        c[0] = cell[0][kx];
        xq[0] = xi[0] + shift[0][kx];
        const auto [b, e] = ranges.cell(grid.linear_index(c));
        if (b != e) fn(b, e, xq);
      }
    }
  }
}

}  // namespace sph
