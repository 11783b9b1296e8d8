// How a stage may use threads, and reductions whose result does not depend on the thread count.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "server/engine/types.h"

namespace sph {

// Passed into every stage; never read from a global.
struct Parallel {
  int threads = 1;  // OpenMP threads for the per-particle loops, >= 1
};

// sum_{i < n} term(i), summed in fixed blocks in a fixed order, so 1 and N threads give the same
// bits.
template <class Term>
Real deterministic_sum(int64_t n, const Parallel& par, Term&& term) {
  constexpr int64_t kBlock = 2048;
  const int64_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<Real> partial(blocks, 0);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t b = 0; b < blocks; ++b) {
    Real s = 0;
    const int64_t end = std::min(n, (b + 1) * kBlock);
    for (int64_t i = b * kBlock; i < end; ++i) s += term(i);
    partial[b] = s;
  }
  Real total = 0;
  for (Real s : partial) total += s;
  return total;
}

}  // namespace sph
