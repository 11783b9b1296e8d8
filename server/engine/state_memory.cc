#include "server/engine/state_memory.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "server/engine/candidate_test.h"

namespace sph {
namespace {

// The neighbour-list buffers' bytes per entry over 4: a block's buffer grows by a quarter
// whenever a particle's candidates (and a vector store) do not fit, so it ends above its need,
// and more when the lists lengthen from step to step. Measured on the scenes of
// state_memory_test after 20 steps: 1.17 to 1.24.
constexpr double kListSlack = 1.2;

}  // namespace

SceneTerms terms_of(const Scene& scene) {
  SceneTerms t;
  t.dimension = scene.dimension;
  t.continuity = std::holds_alternative<ContinuityDensityParams>(scene.fluid.density);
  t.shifting = scene.fluid.shifting.has_value();
  t.solid_pressure = std::holds_alternative<ExtrapolatedPressure>(scene.boundary.pressure);
  // h = support_factor * the largest fluid spacing (compile_scene()).
  double coarsest = 0, finest = 0;
  for (const FluidBlock& b : scene.fluid_blocks) {
    const double dx = b.spacing > 0 ? b.spacing : scene.particle_spacing;
    coarsest = std::max(coarsest, dx);
    finest = finest > 0 ? std::min(finest, dx) : dx;
  }
  t.support_over_spacing = finest > 0 ? scene.support_factor * coarsest / finest : 0;
  t.probes = scene.probes.size();
  return t;
}

double full_support_pairs(int dimension, double support_over_spacing) {
  const double ball = dimension == 2 ? std::numbers::pi : 4 * std::numbers::pi / 3;
  return ball * std::pow(support_over_spacing, dimension);
}

StateCounts state_counts(const SceneTerms& terms, const SceneSize& size) {
  StateCounts c;
  c.dimension = terms.dimension;
  c.fluid = size.fluid;
  c.solid = size.solid;
  c.grid_cells = size.grid_cells;
  c.sparse_cells = size.sparse_cells;
  c.continuity = terms.continuity;
  c.shifting = terms.shifting;
  c.solid_pressure = terms.solid_pressure;
  c.pairs_per_particle = full_support_pairs(terms.dimension, terms.support_over_spacing);
  return c;
}

template <int Dim>
StateCounts state_counts(const Model<Dim>& m) {
  // The model's scene is the validated source of its terms (terms_of() gives what m.terms has);
  // reading it keeps the estimates before and after building one formula.
  SceneSize size;
  size.fluid = static_cast<double>(m.num_fluid());
  size.solid = static_cast<double>(m.num_solid());
  size.grid_cells = static_cast<double>(m.grid.num_cells());
  size.sparse_cells = m.grid.sparse;
  return state_counts(terms_of(m.scene), size);
}

template StateCounts state_counts<2>(const Model<2>&);
template StateCounts state_counts<3>(const Model<3>&);

StateBytes estimate_state_bytes(const StateCounts& c) {
  const double d = c.dimension, vec = 8 * d, real = 8, index = 4, f = 4;
  const double lists = c.pairs_per_particle * index * kListSlack + 2 * index;
  const double per_fluid =
      (c.shifting ? 6 : 5) * vec + (c.continuity ? 6 : 5) * real + 4 * index + d * f + lists;
  const double padding = d * kAxisPadding * f;
  // The cell ranges of n particles: dense, an offset per cell; sparse, an occupied cell per
  // particle (and, for the fluid, the sort's key per particle).
  const auto fluid_cells = [&](double n) {
    return c.sparse_cells ? (kSparseCellBytes + 8) * n + 2 * index : index * (c.grid_cells + 1);
  };
  const auto solid_cells = [&](double n) {
    return c.sparse_cells ? kSparseCellBytes * n + 2 * index : index * (c.grid_cells + 1);
  };
  StateBytes b;
  b.state = per_fluid * c.fluid + fluid_cells(c.fluid) + padding;
  b.model = (2 * vec + (c.continuity ? 2 : 1) * real) * c.fluid;
  if (c.solid > 0) {
    b.model += (vec + real + d * f) * c.solid + solid_cells(c.solid) + padding;
    if (c.solid_pressure) b.state += real * c.solid;
  }
  return b;
}

}  // namespace sph
