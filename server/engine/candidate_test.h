// The neighbour search's inner kernel: which of a contiguous range of candidates lie within a
// squared radius of a query point, written out as a compact list of their indices.
//
// The candidates' coordinates are single-precision arrays by axis; the test runs kLanes
// candidates at a time (AVX2: 8, SSE2: 4, else 1), turns the comparison into a bit mask and
// stores the indices the mask selects with one vector store, through a table of the 2^kLanes
// compactions. There is no branch on a candidate and no store that a later load of the same
// loop reads back.
//
// Contract: x0, x1, x2 are readable for kLanes - 1 floats past `len` (the arrays are padded),
// and `out` has room for len + kLanes - 1 entries. Axes past Dim are not read.
#pragma once

#include <array>
#include <cstdint>

#if defined(__AVX2__)
#include <immintrin.h>
#define SPH_CANDIDATE_AVX2 1
#elif defined(__SSE2__)
#include <emmintrin.h>
#define SPH_CANDIDATE_SSE2 1
#endif

namespace sph {

#if defined(SPH_CANDIDATE_AVX2)
inline constexpr int kLanes = 8;
#elif defined(SPH_CANDIDATE_SSE2)
inline constexpr int kLanes = 4;
#else
inline constexpr int kLanes = 1;
#endif

// Padding of the single-precision coordinate arrays (entries past the last particle).
inline constexpr int kAxisPadding = 8;

namespace detail {

// For each mask of kLanes bits, the lane numbers of its set bits in order (then zeros), and
// their count.
struct CompactionTable {
  alignas(32) std::array<std::array<uint32_t, kLanes>, (1 << kLanes)> lanes{};
  std::array<uint8_t, (1 << kLanes)> count{};
  constexpr CompactionTable() {
    for (int mask = 0; mask < (1 << kLanes); ++mask) {
      int n = 0;
      for (int l = 0; l < kLanes; ++l) {
        if (mask & (1 << l)) lanes[mask][n++] = static_cast<uint32_t>(l);
      }
      count[mask] = static_cast<uint8_t>(n);
    }
  }
};
inline constexpr CompactionTable kCompaction{};

}  // namespace detail

// Writes first + k to out[0..m) for each k < len with |q - x_k|^2 < r2, in order of k, and
// returns m.
template <int Dim>
inline uint32_t compact_candidates(const float q[3], const float* x0, const float* x1,
                                   const float* x2, uint32_t len, float r2, uint32_t first,
                                   uint32_t* out) {
  uint32_t m = 0;
#if defined(SPH_CANDIDATE_AVX2)
  const __m256 q0 = _mm256_set1_ps(q[0]), q1 = _mm256_set1_ps(q[1]), q2 = _mm256_set1_ps(q[2]);
  const __m256 rv = _mm256_set1_ps(r2);
  for (uint32_t k = 0; k < len; k += 8) {
    const __m256 d0 = _mm256_sub_ps(q0, _mm256_loadu_ps(x0 + k));
    __m256 s = _mm256_mul_ps(d0, d0);
    if constexpr (Dim > 1) {
      const __m256 d1 = _mm256_sub_ps(q1, _mm256_loadu_ps(x1 + k));
      s = _mm256_add_ps(s, _mm256_mul_ps(d1, d1));
    }
    if constexpr (Dim > 2) {
      const __m256 d2 = _mm256_sub_ps(q2, _mm256_loadu_ps(x2 + k));
      s = _mm256_add_ps(s, _mm256_mul_ps(d2, d2));
    }
    int mask = _mm256_movemask_ps(_mm256_cmp_ps(s, rv, _CMP_LT_OQ));
    if (len - k < 8) mask &= (1 << (len - k)) - 1;
    const __m256i lanes = _mm256_load_si256(
        reinterpret_cast<const __m256i*>(detail::kCompaction.lanes[mask].data()));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + m),
                        _mm256_add_epi32(lanes, _mm256_set1_epi32(static_cast<int>(first + k))));
    m += detail::kCompaction.count[mask];
  }
#elif defined(SPH_CANDIDATE_SSE2)
  const __m128 q0 = _mm_set1_ps(q[0]), q1 = _mm_set1_ps(q[1]), q2 = _mm_set1_ps(q[2]);
  const __m128 rv = _mm_set1_ps(r2);
  for (uint32_t k = 0; k < len; k += 4) {
    const __m128 d0 = _mm_sub_ps(q0, _mm_loadu_ps(x0 + k));
    __m128 s = _mm_mul_ps(d0, d0);
    if constexpr (Dim > 1) {
      const __m128 d1 = _mm_sub_ps(q1, _mm_loadu_ps(x1 + k));
      s = _mm_add_ps(s, _mm_mul_ps(d1, d1));
    }
    if constexpr (Dim > 2) {
      const __m128 d2 = _mm_sub_ps(q2, _mm_loadu_ps(x2 + k));
      s = _mm_add_ps(s, _mm_mul_ps(d2, d2));
    }
    int mask = _mm_movemask_ps(_mm_cmplt_ps(s, rv));
    if (len - k < 4) mask &= (1 << (len - k)) - 1;
    const __m128i lanes =
        _mm_load_si128(reinterpret_cast<const __m128i*>(detail::kCompaction.lanes[mask].data()));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + m),
                     _mm_add_epi32(lanes, _mm_set1_epi32(static_cast<int>(first + k))));
    m += detail::kCompaction.count[mask];
  }
#else
  for (uint32_t k = 0; k < len; ++k) {
    const float d0 = q[0] - x0[k];
    float s = d0 * d0;
    if constexpr (Dim > 1) {
      const float d1 = q[1] - x1[k];
      s += d1 * d1;
    }
    if constexpr (Dim > 2) {
      const float d2 = q[2] - x2[k];
      s += d2 * d2;
    }
    out[m] = first + k;
    m += s < r2;
  }
#endif
  return m;
}

}  // namespace sph
