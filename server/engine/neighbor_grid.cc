#include "server/engine/neighbor_grid.h"

namespace sph {

// Counting sort on the linear cell index: O(n + cells), stable, serial (so deterministic).
template <int Dim>
void sort_by_cell(const GridGeometry<Dim>& grid, const VecArray<Dim>& x,
                  std::vector<uint32_t>* order, std::vector<uint32_t>* cell_scratch,
                  CellRanges* ranges) {
  const size_t n = x.size();
  const int64_t num_cells = grid.num_cells();
  std::vector<uint32_t>& start = ranges->start;
  start.assign(num_cells + 1, 0);
  cell_scratch->resize(n);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t c = static_cast<uint32_t>(grid.linear_index(grid.cell_of(x[i])));
    (*cell_scratch)[i] = c;
    ++start[c + 1];
  }
  for (int64_t c = 0; c < num_cells; ++c) start[c + 1] += start[c];
  order->resize(n);
  // Scatter using a running cursor per cell; start[c] is restored afterwards.
  for (size_t i = 0; i < n; ++i) (*order)[start[(*cell_scratch)[i]]++] = static_cast<uint32_t>(i);
  for (int64_t c = num_cells; c > 0; --c) start[c] = start[c - 1];
  start[0] = 0;
}

template void sort_by_cell<2>(const GridGeometry<2>&, const VecArray<2>&, std::vector<uint32_t>*,
                              std::vector<uint32_t>*, CellRanges*);
template void sort_by_cell<3>(const GridGeometry<3>&, const VecArray<3>&, std::vector<uint32_t>*,
                              std::vector<uint32_t>*, CellRanges*);

}  // namespace sph
