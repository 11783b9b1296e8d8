// The state of one run: everything that changes while a Model is stepped.
//
// Structure of arrays: every per-particle array has num_fluid() entries in the same order, and
// all are permuted together when the particles are re-sorted by cell. `id` maps the current
// order back to the particles' original indices, so output can be given in a stable order.
#pragma once

#include <cstdint>
#include <vector>

#include "server/engine/diagnostics.h"
#include "server/engine/model.h"
#include "server/engine/neighbor_grid.h"
#include "server/engine/neighbor_list.h"
#include "server/engine/types.h"

namespace sph {

enum class RunStatus { kRunning, kDiverged };

template <int Dim>
struct State {
  // --- The state proper (what a checkpoint must keep). ---
  int64_t step = 0;          // steps done
  Real time = 0;             // simulated time, s
  VecArray<Dim> x;           // positions, m
  VecArray<Dim> v;           // velocities, m/s
  RealArray m;               // masses, kg (constant per particle; carried along by the re-sort)
  std::vector<uint32_t> id;  // original particle index
  RealArray rho;             // density, kg/m^d (state with continuity density, else derived)
  // Continuity density: the last step's dt, by which compute_density() still has to advance rho
  // (so the update uses the velocities that moved the particles); 0 at t = 0. s
  Real rho_dt = 0;
  RunStatus status = RunStatus::kRunning;
  Diagnosis diagnosis;  // set when status == kDiverged
  Diagnostics last;     // diagnostics of the last successful step

  // --- Derived each step from the above. ---
  RealArray p;       // pressure, Pa
  RealArray drho;    // continuity density: d rho/dt, kg/(m^d s)
  // Particle shifting: sum_j V_j (1 + 0.2 (W_ij/W(dx))^4) grad W_ij, 1/m; zero at free surfaces.
  VecArray<Dim> shift;
  VecArray<Dim> a;   // acceleration, m/s^2
  CellRanges cells;  // fluid particles per grid cell
  NeighborLists neighbors;  // built by compute_density(), walked by the later pair stages
  AxisArraysF<Dim> x_axes;  // x in single precision relative to the grid origin, by axis (for
                            // the neighbour lists' candidate test)

  // --- Scratch, reused between steps. ---
  RealArray p_over_rho2;  // p / rho^2
  VecArray<Dim> x_next, v_next;
  std::vector<uint32_t> order, cell_scratch;
  RealArray scratch_real;
  std::vector<uint32_t> scratch_id;

  size_t num_fluid() const { return x.size(); }
  bool diverged() const { return status == RunStatus::kDiverged; }
};

// A state at t = 0 with the model's initial particles.
template <int Dim>
State<Dim> make_initial_state(const Model<Dim>& model);

}  // namespace sph
