// The memory a State and its Model's per-particle arrays hold, estimated from counts and the
// active terms, before anything is allocated: what the service's memory limits judge a session
// by (server/service/memory_estimate.h adds what the service itself holds).
//
// Counted per fluid particle (d = dimension, a vector is 8d bytes, an index 4):
//   State: x, v, x_next, v_next, a (5 vectors; shift makes 6 with particle shifting); m, rho,
//     p, p / rho^2 and the sort's scratch (5 doubles; rho_before_update makes 6 with continuity
//     density); id, the sort's order, cell and id scratch (4 indices); x_axes (d floats); the
//     neighbour lists: 2 offsets, and 4 bytes per entry times the buffers' slack (1.2, see
//     state_memory.cc).
//   Model: the initial x0, v0 (2 vectors) and m0 (a double; rho_init makes 2 with continuity).
// Per solid particle: its position, weight and single-precision copy (a vector, a double and d
// floats), and with extrapolated solid pressure its p / rho^2 (a double, in the State). A dense
// grid (neighbor_grid.h): per grid cell, the fluid's cell offsets, and the solids' with solids (4
// bytes each). A sparse grid: per fluid particle, its key in the sort (8 bytes) and an occupied
// cell (kSparseCellBytes: its key, offset and at most 4 hash slots, 28 bytes; a cell per particle
// is the bound, reached by spray), and an occupied cell per solid particle.
//
// Neighbour-list entries per fluid particle, fluid and solid together (self included), are those
// of a full support, V_d (h / dx)^d with V_d the unit ball's volume (pi in 2D, 4 pi / 3 in 3D):
// walls of solid particles fill a particle's support where the fluid ends, free surfaces leave
// it part empty (the scenes of state_memory_test list 0.99 to 1.02 of it in 2D, 0.87 to 0.96 in
// 3D, after 20 steps), and the candidate radius's widening (1e-6 of h^2) adds nothing to count.
// Counted rather than measured, so that a scene can be judged before it is built. dx is the
// finest fluid spacing: a scene whose blocks have several spacings is charged as if all were
// the finest.
#pragma once

#include <cstddef>

#include "server/engine/compile_scene.h"
#include "server/engine/model.h"
#include "server/engine/scene.h"

namespace sph {

// What the estimate reads from a scene: the only function that reads Scene fields for it.
struct SceneTerms {
  int dimension = 2;
  bool continuity = false;          // continuity density (rho_before_update, rho_init)
  bool shifting = false;            // particle shifting (shift)
  bool solid_pressure = false;      // extrapolated solid pressure (solid_p_over_rho2)
  double support_over_spacing = 2;  // h over the finest fluid spacing
  size_t probes = 0;  // probes in the scene (for the service's probe log; no State array)
};
SceneTerms terms_of(const Scene& scene);

struct StateCounts {
  int dimension = 2;
  // Doubles: the estimate of a hostile scene may pass any integer type.
  double fluid = 0;       // fluid particles
  double solid = 0;       // solid particles
  double grid_cells = 0;  // cells of the background grid
  bool sparse_cells = false;  // the grid's layout: dense (an offset per cell) or sparse
  bool continuity = false;
  bool shifting = false;
  bool solid_pressure = false;
  double pairs_per_particle = 0;  // neighbour-list entries per fluid particle
};

// Neighbour-list entries per particle in a full support: V_d (h / dx)^d.
double full_support_pairs(int dimension, double support_over_spacing);

// The counts of a scene before it is built, from validate_scene()'s estimate.
StateCounts state_counts(const SceneTerms& terms, const SceneSize& size);
// The counts of a compiled model.
template <int Dim>
StateCounts state_counts(const Model<Dim>& model);

// Bytes of an occupied cell of a sparse grid: key, offset, and at most 4 hash-table slots (the
// table is a power of two, at most half full).
inline constexpr double kSparseCellBytes = 8 + 4 + 4 * 4;

struct StateBytes {
  double state = 0;  // the State's arrays
  double model = 0;  // the Model's per-particle and per-cell arrays
  double total() const { return state + model; }
};
StateBytes estimate_state_bytes(const StateCounts& counts);

}  // namespace sph
