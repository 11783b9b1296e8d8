// How much memory a session may hold, from its particle counts: what the per-session and
// server-wide byte limits judge (SessionManager), and CompiledFacts.estimated_bytes.
//
// Counted per fluid particle (d = dimension, a vector is 8d bytes): the state's positions,
// velocities, their next-step copies and accelerations (5 vectors; 6 with particle shifting),
// masses, densities, pressures, p/rho^2 and the re-sort's scratch (5 doubles; 6 with continuity
// density's d rho/dt), ids, sort order and two index scratch arrays (4 x 4 bytes), and the
// model's initial positions, velocities and masses (2 vectors and a double, and the initial
// densities with continuity density). Per solid particle: its position and weight. Per grid
// cell: the fluid's and the solids' cell offsets (2 x 4 bytes). The probe log at its capacity.
// Frames: three snapshots holding every field of every particle (position and velocity, d
// doubles each, density and pressure, kind 1 byte, id 4 bytes): one being sent while the next is
// taken, and one for the freed frame memory malloc keeps in the arena of another gRPC thread
// (measured: each full frame served by a new thread raised the peak RSS by about one snapshot).
// Transients (compiling the scene, a checkpoint in transfer) are not counted.
#pragma once

#include <cstdint>
#include <string>

#include "server/engine/compile_scene.h"

namespace sph::service {

struct SessionSize {
  int dimension = 2;
  double fluid = 0;  // particles (doubles: a pre-build estimate may be huge)
  double solid = 0;
  double grid_cells = 0;
  size_t probes = 0;        // probes in the scene
  bool continuity = false;  // continuity density (d rho/dt and the initial densities)
  bool shifting = false;    // particle shifting (one more vector)
};

// The size of a scene before it is built, from validate_scene()'s estimate.
SessionSize session_size(const Scene& scene, const SceneSize& estimate);
// The size of a compiled model (its real counts).
template <int Dim>
SessionSize session_size(const Model<Dim>& model);

// Bytes a session of this size may hold with its probe log at `max_probe_samples` samples
// (a double: the estimate of a hostile scene may pass any integer type).
double estimate_session_bytes(const SessionSize& size, int64_t max_probe_samples);

// "1.5 GiB", "800 MiB", "12 KiB", "512 B": for messages.
std::string human_bytes(double bytes);

}  // namespace sph::service
