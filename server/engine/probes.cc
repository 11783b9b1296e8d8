#include "server/engine/probes.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

#include "server/engine/check.h"
#include "server/engine/density.h"
#include "server/engine/forces.h"
#include "server/engine/neighbor_search.h"
#include "server/engine/pressure.h"
#include "server/engine/sort_particles.h"

namespace sph {
namespace {

// Bisection steps that refine a water height found on the coarse scan (pitch spacing / 4):
// 2^-10 of the pitch.
constexpr int kBisections = 10;
// The rest-volume fraction at which a point is inside the water (water height), and at which a
// sensing point on a wall is wet (a fifth of a fully wetted face's 0.5).
constexpr Real kWetFraction = 0.5;
constexpr Real kSensorWetFraction = 0.1;

// Calls fn(begin, end, shift) for the fluid particles of each cell in [lo, hi] (inclusive cell
// coordinates). Along periodic axes, coordinates past the grid wrap, and `shift` is the offset
// that moves the wrapped cell's particles to the image next to the query (x_j + shift). Cells
// are visited in a fixed order.
// A sparse grid whose box has more cells than the grid holds visits the occupied cells instead,
// in their index order (then each periodic image in the box), so that a water-height column
// across a huge domain costs the particles, not the cells.
template <int Dim, class Fn>
void for_each_occupied_cell_in(const GridGeometry<Dim>& grid, const CellRanges& ranges,
                               const IVec<Dim>& lo, const IVec<Dim>& hi, Fn&& fn) {
  ranges.for_each_occupied([&](int64_t key, uint32_t b, uint32_t e) {
    // The cell's coordinates, and per axis the image counts k with lo <= c + k n <= hi.
    int first[Dim], last[Dim];
    for (int d = 0; d < Dim; ++d) {
      const int c = static_cast<int>(key % grid.counts[d]);
      key /= grid.counts[d];
      if (!grid.periodic[d]) {
        first[d] = 0;
        last[d] = lo[d] <= c && c <= hi[d] ? 0 : -1;
        continue;
      }
      const int64_t n = grid.counts[d];
      const auto floor_div = [](int64_t a, int64_t m) {
        return a >= 0 ? a / m : -((-a + m - 1) / m);
      };
      first[d] = static_cast<int>(-floor_div(c - lo[d], n));  // ceil((lo - c) / n)
      last[d] = static_cast<int>(floor_div(hi[d] - c, n));
    }
    for (int d = 0; d < Dim; ++d) {
      if (last[d] < first[d]) return;
    }
    int k[Dim];
    for (int d = 0; d < Dim; ++d) k[d] = first[d];
    while (true) {
      Vec<Dim> shift = Vec<Dim>::Zero();
      for (int d = 0; d < Dim; ++d) shift[d] = k[d] * grid.period[d];
      if (b != e) fn(b, e, shift);
      int d = 0;
      for (; d < Dim; ++d) {
        if (++k[d] <= last[d]) break;
        k[d] = first[d];
      }
      if (d == Dim) return;
    }
  });
}

template <int Dim, class Fn>
void for_each_cell_in(const GridGeometry<Dim>& grid, const CellRanges& ranges, const IVec<Dim>& lo,
                      const IVec<Dim>& hi, Fn&& fn) {
  if (ranges.sparse()) {
    double box = 1;
    for (int d = 0; d < Dim; ++d) box *= std::max(0, hi[d] - lo[d] + 1);
    if (box > static_cast<double>(ranges.stored_cells())) {
      for_each_occupied_cell_in<Dim>(grid, ranges, lo, hi, fn);
      return;
    }
  }
  IVec<Dim> c = lo;
  while (true) {
    IVec<Dim> wrapped;
    Vec<Dim> shift = Vec<Dim>::Zero();
    for (int d = 0; d < Dim; ++d) {
      int w = c[d];
      if (grid.periodic[d]) {
        const int n = grid.counts[d];
        const int k = (w >= 0 ? w / n : -((-w + n - 1) / n));  // floor(w / n)
        w -= k * n;
        shift[d] = k * grid.period[d];
      }
      wrapped[d] = w;
    }
    const auto [b, e] = ranges.cell(grid.linear_index(wrapped));
    if (b != e) fn(b, e, shift);
    int d = 0;
    for (; d < Dim; ++d) {
      if (++c[d] <= hi[d]) break;
      c[d] = lo[d];
    }
    if (d == Dim) return;
  }
}

template <int Dim, class K>
Real pressure_at(const Model<Dim>& model, const K& kernel, const State<Dim>& s,
                 const CompiledProbe<Dim>& probe) {
  const Real h2 = model.h * model.h;
  Real num = 0, den = 0;
  for_each_cell_in<Dim>(model.grid, s.cells, probe.cell_lo, probe.cell_hi,
                        [&](uint32_t b, uint32_t e, const Vec<Dim>& shift) {
                          for (uint32_t j = b; j < e; ++j) {
                            const Real r2 = (probe.point - (s.x[j] + shift)).squaredNorm();
                            if (!(r2 < h2)) continue;
                            const Real vw = s.m[j] / s.rho[j] * kernel.W(std::sqrt(r2));
                            num += vw * s.p[j];
                            den += vw;
                          }
                        });
  return den > 0 ? num / den : 0;
}

template <int Dim, class K>
Real water_height_at(const Model<Dim>& model, const K& kernel, const State<Dim>& s,
                     const CompiledProbe<Dim>& probe, ProbeScratch<Dim>* scratch) {
  using Candidate = typename ProbeScratch<Dim>::Candidate;
  const Real h = model.h, h2 = h * h;
  const Vec<Dim>& u = probe.axis;
  const Real s_point = probe.point.dot(u);
  const Real inv_rho0 = 1 / model.rho0;
  std::vector<Candidate>& cand = scratch->candidates;
  cand.clear();
  for_each_cell_in<Dim>(model.grid, s.cells, probe.cell_lo, probe.cell_hi,
                        [&](uint32_t b, uint32_t e, const Vec<Dim>& shift) {
                          for (uint32_t j = b; j < e; ++j) {
                            const Vec<Dim> r = s.x[j] + shift - probe.point;
                            const Real along = r.dot(u);
                            const Real perp2 = std::max<Real>(0, r.squaredNorm() - along * along);
                            if (!(perp2 < h2)) continue;
                            cand.push_back({s_point + along, perp2, s.m[j] * inv_rho0});
                          }
                        });
  if (cand.empty()) return probe.s_floor;
  // Sorted by s (ties by the other fields, so the order never depends on the visiting order).
  std::sort(cand.begin(), cand.end(), [](const Candidate& a, const Candidate& b) {
    return std::tie(a.s, a.r_perp2, a.volume) < std::tie(b.s, b.r_perp2, b.volume);
  });
  const auto fraction = [&](Real y) {
    const auto first = std::lower_bound(cand.begin(), cand.end(), y - h,
                                        [](const Candidate& c, Real v) { return c.s < v; });
    Real f = 0;
    for (auto it = first; it != cand.end() && it->s < y + h; ++it) {
      const Real d = y - it->s;
      const Real r2 = it->r_perp2 + d * d;
      if (r2 < h2) f += it->volume * kernel.W(std::sqrt(r2));
    }
    return f;
  };
  // Up from the floor: the column is wet when the fraction reaches 0.5 within h of it.
  const Real pitch = 0.25 * model.spacing;
  const Real reach = std::min(probe.s_hi, probe.s_floor + h);
  Real y = probe.s_floor;
  for (int64_t k = 1; fraction(y) < kWetFraction; ++k) {
    y = probe.s_floor + static_cast<Real>(k) * pitch;
    if (y > reach) return probe.s_floor;
  }
  // Then up through the water to where the fraction falls below 0.5.
  while (true) {
    const Real above = std::min(probe.s_hi, y + pitch);
    if (fraction(above) < kWetFraction) {
      // The surface is in [y, above]: bisect it.
      Real in = y, out = above;
      for (int i = 0; i < kBisections; ++i) {
        const Real mid = 0.5 * (in + out);
        (fraction(mid) >= kWetFraction ? in : out) = mid;
      }
      return 0.5 * (in + out);
    }
    if (above >= probe.s_hi) return probe.s_hi;
    y = above;
  }
}

// The neighbours of fluid particle i within the support radius (i itself not counted), found
// through the grid of the last step, searching two cells past the support.
template <int Dim>
int fluid_neighbors(const Model<Dim>& model, const State<Dim>& s, uint32_t i) {
  const GridGeometry<Dim>& g = model.grid;
  const Real h2 = model.h * model.h;
  const IVec<Dim> cell = g.cell_of(s.x[i]);
  IVec<Dim> lo, hi;
  for (int d = 0; d < Dim; ++d) {
    lo[d] = cell[d] - 2;
    hi[d] = cell[d] + 2;
    if (!g.periodic[d]) {
      lo[d] = std::max(lo[d], 0);
      hi[d] = std::min(hi[d], g.counts[d] - 1);
    }
  }
  int count = 0;
  for_each_cell_in<Dim>(g, s.cells, lo, hi, [&](uint32_t b, uint32_t e, const Vec<Dim>& shift) {
    for (uint32_t j = b; j < e; ++j) {
      if (j != i && (s.x[i] - (s.x[j] + shift)).squaredNorm() < h2) ++count;
    }
  });
  return count;
}

// max_i x_i . direction over the particles with at least min_neighbors fluid neighbours; NaN
// when none has that many. Candidates are tried from the front backwards, in batches.
template <int Dim>
Real front_along(const Model<Dim>& model, const CompiledProbe<Dim>& probe, const State<Dim>& s,
                 const Parallel& par, ProbeScratch<Dim>* scratch) {
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  const Vec<Dim>& direction = probe.axis;
  if (probe.min_neighbors == 0) {
    Real best = -std::numeric_limits<Real>::infinity();
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(max : best)
    for (int64_t i = 0; i < n; ++i) best = std::max(best, s.x[i].dot(direction));
    return best;
  }
  auto& ranked = scratch->ranked;
  ranked.resize(n);
  for (int64_t i = 0; i < n; ++i) ranked[i] = {-s.x[i].dot(direction), static_cast<uint32_t>(i)};
  // By key, then index: the same order whatever the thread count.
  size_t done = 0;
  for (size_t batch = 64; done < ranked.size(); batch *= 4) {
    const size_t end = std::min(ranked.size(), done + batch);
    std::partial_sort(ranked.begin() + done, ranked.begin() + end, ranked.end());
    for (size_t k = done; k < end; ++k) {
      if (fluid_neighbors(model, s, ranked[k].second) >= probe.min_neighbors) {
        return -ranked[k].first;
      }
    }
    done = end;
  }
  return std::numeric_limits<Real>::quiet_NaN();
}

// The wall-pressure sensor: at each sensing point y on the face, the fluid's pressure
// extrapolated to y with the hydrostatic term, sum_j V_j (p_j + rho_j g . (y - x_j)) W /
// sum_j V_j W (Adami et al. 2012's wall pressure, Shepard-weighted), where the rest-volume
// fraction sum_j (m_j / rho0) W is at least kSensorWetFraction; the mean over the wet points,
// NaN when none is wet.
template <int Dim, class K>
Real wall_pressure_at(const Model<Dim>& model, const K& kernel, const State<Dim>& s,
                      const CompiledProbe<Dim>& probe) {
  const Real h2 = model.h * model.h;
  const Real inv_rho0 = 1 / model.rho0;
  const Vec<Dim> g = body_force_at(model, s.time);
  Real sum = 0;
  int wet = 0;
  for (const Vec<Dim>& y : probe.samples) {
    Real num = 0, den = 0, fraction = 0;
    for_each_cell_in<Dim>(model.grid, s.cells, probe.cell_lo, probe.cell_hi,
                          [&](uint32_t b, uint32_t e, const Vec<Dim>& shift) {
                            for (uint32_t j = b; j < e; ++j) {
                              const Vec<Dim> r = y - (s.x[j] + shift);
                              const Real r2 = r.squaredNorm();
                              if (!(r2 < h2)) continue;
                              const Real w = kernel.W(std::sqrt(r2));
                              const Real vw = s.m[j] / s.rho[j] * w;
                              num += vw * (s.p[j] + s.rho[j] * g.dot(r));
                              den += vw;
                              fraction += s.m[j] * inv_rho0 * w;
                            }
                          });
    if (fraction >= kSensorWetFraction && den > 0) {
      sum += num / den;
      ++wet;
    }
  }
  return wet > 0 ? sum / wet : std::numeric_limits<Real>::quiet_NaN();
}

// The formulas of step.cc's fill_diagnostics, so that the probes equal the diagnostics.
template <int Dim>
Real kinetic_energy(const State<Dim>& s, const Parallel& par) {
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  return deterministic_sum(n, par, [&](int64_t i) { return 0.5 * s.m[i] * s.v[i].squaredNorm(); });
}

template <int Dim>
Real max_density_error(const Model<Dim>& model, const State<Dim>& s, const Parallel& par) {
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  Real emax = 0;
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(max : emax)
  for (int64_t i = 0; i < n; ++i) emax = std::max(emax, s.rho[i] / model.rho0 - 1);
  return emax;
}

template <int Dim>
Real mean_density_error(const Model<Dim>& model, const State<Dim>& s, const Parallel& par) {
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  const Real inv_rho0 = 1 / model.rho0;
  if (n == 0) return 0;
  return deterministic_sum(n, par,
                           [&](int64_t i) { return std::max<Real>(0, s.rho[i] * inv_rho0 - 1); }) /
         n;
}

// True when the state carries a grid, densities and pressures from a step.
template <int Dim>
bool has_derived_fields(const Model<Dim>& model, const State<Dim>& s) {
  const size_t n = s.num_fluid();
  return s.rho.size() == n && s.p.size() == n && s.cells.built_for(model.grid);
}

}  // namespace

template <int Dim>
void evaluate_probes(const Model<Dim>& model, const State<Dim>& state, const Parallel& par,
                     ProbeScratch<Dim>* scratch, std::span<Real> values) {
  SPH_CHECK(values.size() == model.probes.size(), "evaluate_probes: ", values.size(),
            " values for ", model.probes.size(), " probes");
  const State<Dim>* s = &state;
  if (!has_derived_fields(model, state)) {
    // An unstepped state: sort a copy and give it the density and pressure of its positions.
    State<Dim>& f = scratch->fresh;
    f = state;
    sort_particles_by_cell(model, par, &f);
    build_neighbor_lists(model, par, &f);
    compute_density(model, par, &f);
    compute_pressure(model, par, &f);
    s = &f;
  }
  std::visit(
      [&](const auto& kernel) {
        for (size_t k = 0; k < model.probes.size(); ++k) {
          const CompiledProbe<Dim>& probe = model.probes.probes[k];
          Real v = 0;
          switch (probe.kind) {
            case ProbeKind::kPressure:
              v = pressure_at(model, kernel, *s, probe);
              break;
            case ProbeKind::kWaterHeight:
              v = water_height_at(model, kernel, *s, probe, scratch);
              break;
            case ProbeKind::kFront:
              v = front_along(model, probe, *s, par, scratch);
              break;
            case ProbeKind::kWallPressure:
              v = wall_pressure_at(model, kernel, *s, probe);
              break;
            case ProbeKind::kKineticEnergy:
              v = kinetic_energy(*s, par);
              break;
            case ProbeKind::kMaxDensityError:
              v = max_density_error(model, *s, par);
              break;
            case ProbeKind::kMeanDensityError:
              v = mean_density_error(model, *s, par);
              break;
          }
          values[k] = v;
        }
      },
      model.kernel);
}

template void evaluate_probes<2>(const Model<2>&, const State<2>&, const Parallel&,
                                 ProbeScratch<2>*, std::span<Real>);
template void evaluate_probes<3>(const Model<3>&, const State<3>&, const Parallel&,
                                 ProbeScratch<3>*, std::span<Real>);

}  // namespace sph
