// Uniform background grid for the neighbour search (the lecture's "grid size = h, 9 cells in 2D,
// 27 in 3D").
//
// Particles are kept sorted by cell, so the particles of one cell are a contiguous index range
// [start[c], start[c+1]) of the particle arrays. The neighbour search (neighbor_search.h) walks
// the 3^d ranges around each particle once per step and stores what it finds as the step's
// neighbour lists (neighbor_list.h); the pair stages walk those lists, not the grid. Along a
// periodic axis the grid wraps, and the candidates of a wrapped cell are tested against the
// periodic image of the query point, so the cell walk computes no minimum image per candidate
// (the pair loops over the lists take one per pair, min_image()).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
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

// Offsets of the particles of each cell: cell c holds [start[c], start[c+1]).
struct CellRanges {
  std::vector<uint32_t> start;
};

// Sorts particles by cell: fills `order` with the stable permutation (order[k] = old index of
// the k-th particle after sorting) and `ranges` with the cell offsets. Deterministic: the same
// input gives the same permutation whatever the thread count.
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
        const int64_t first = grid.linear_index(c);
        const uint32_t b = ranges.start[first], e = ranges.start[first + nx];
        if (b != e) fn(b, e, xq);
        continue;
      }
      for (int kx = 0; kx < nx; ++kx) {
        c[0] = cell[0][kx];
        xq[0] = xi[0] + shift[0][kx];
        const int64_t idx = grid.linear_index(c);
        const uint32_t b = ranges.start[idx], e = ranges.start[idx + 1];
        if (b != e) fn(b, e, xq);
      }
    }
  }
}

}  // namespace sph
