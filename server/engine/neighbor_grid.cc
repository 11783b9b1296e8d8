#include "server/engine/neighbor_grid.h"

#include <bit>

#include "server/engine/check.h"

namespace sph {
namespace {

// Counting sort on the linear cell index: O(n + cells), stable, serial (so deterministic).
template <int Dim>
void sort_dense(const GridGeometry<Dim>& grid, const VecArray<Dim>& x, std::vector<uint32_t>* order,
                std::vector<uint32_t>* cell_scratch, std::vector<uint32_t>* start_out) {
  const size_t n = x.size();
  const int64_t num_cells = grid.num_cells();
  std::vector<uint32_t>& start = *start_out;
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

}  // namespace

// Sparse: an LSD radix sort of the particles' 64-bit keys (11 bits a pass, as many passes as the
// cell count needs: O(n) each, stable, serial), so the permutation is the dense counting sort's;
// then the occupied cells in key order and a hash table of them at most half full.
template <int Dim>
void sort_by_cell(const GridGeometry<Dim>& grid, const VecArray<Dim>& x,
                  std::vector<uint32_t>* order, std::vector<uint32_t>* cell_scratch,
                  CellRanges* ranges) {
  ranges->sparse_ = grid.sparse;
  ranges->num_cells_ = grid.num_cells();
  if (!grid.sparse) {
    sort_dense(grid, x, order, cell_scratch, &ranges->start_);
    ranges->keys_.clear();
    ranges->begin_.clear();
    ranges->table_.clear();
    return;
  }
  ranges->start_.clear();
  const size_t n = x.size();
  SPH_CHECK(n < CellRanges::kEmpty, "sort_by_cell: too many particles (", n, ")");
  std::vector<uint64_t>& key = ranges->particle_keys_;
  key.resize(n);
  for (size_t i = 0; i < n; ++i)
    key[i] = static_cast<uint64_t>(grid.linear_index(grid.cell_of(x[i])));
  std::vector<uint32_t>* a = order;
  std::vector<uint32_t>* b = cell_scratch;
  a->resize(n);
  b->resize(n);
  for (size_t i = 0; i < n; ++i) (*a)[i] = static_cast<uint32_t>(i);
  const int key_bits =
      std::bit_width(static_cast<uint64_t>(std::max<int64_t>(1, grid.num_cells() - 1)));
  constexpr int kDigit = 11;
  constexpr uint64_t kMask = (uint64_t{1} << kDigit) - 1;
  std::vector<uint32_t> count(kMask + 2);
  for (int shift = 0; shift < key_bits && n > 0; shift += kDigit) {
    std::fill(count.begin(), count.end(), 0);
    for (size_t k = 0; k < n; ++k) ++count[((key[(*a)[k]] >> shift) & kMask) + 1];
    // A digit every particle shares leaves the order as it is.
    if (count[((key[(*a)[0]] >> shift) & kMask) + 1] == n) continue;
    for (size_t d = 0; d <= kMask; ++d) count[d + 1] += count[d];
    for (size_t k = 0; k < n; ++k) {
      const uint32_t i = (*a)[k];
      (*b)[count[(key[i] >> shift) & kMask]++] = i;
    }
    std::swap(a, b);
  }
  if (a != order) std::swap(*order, *cell_scratch);  // the result is in *order
  // Occupied cells and their offsets.
  std::vector<uint64_t>& keys = ranges->keys_;
  std::vector<uint32_t>& begin = ranges->begin_;
  keys.clear();
  begin.clear();
  for (size_t k = 0; k < n; ++k) {
    const uint64_t c = key[(*order)[k]];
    if (keys.empty() || keys.back() != c) {
      keys.push_back(c);
      begin.push_back(static_cast<uint32_t>(k));
    }
  }
  begin.push_back(static_cast<uint32_t>(n));
  // The table: a power of two, at least twice the occupied cells.
  const int bits = std::max(1, static_cast<int>(std::bit_width(2 * keys.size())));
  ranges->table_.assign(size_t{1} << bits, CellRanges::kEmpty);
  ranges->table_mask_ = (uint64_t{1} << bits) - 1;
  ranges->hash_shift_ = 64 - bits;
  for (size_t k = 0; k < keys.size(); ++k) {
    uint64_t h = (keys[k] * 0x9e3779b97f4a7c15ull) >> ranges->hash_shift_;
    while (ranges->table_[h] != CellRanges::kEmpty) h = (h + 1) & ranges->table_mask_;
    ranges->table_[h] = static_cast<uint32_t>(k);
  }
}

template void sort_by_cell<2>(const GridGeometry<2>&, const VecArray<2>&, std::vector<uint32_t>*,
                              std::vector<uint32_t>*, CellRanges*);
template void sort_by_cell<3>(const GridGeometry<3>&, const VecArray<3>&, std::vector<uint32_t>*,
                              std::vector<uint32_t>*, CellRanges*);

}  // namespace sph
