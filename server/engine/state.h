// The state of one run: everything that changes while a Model is stepped.
//
// Structure of arrays: every per-particle array has num_fluid() entries in the same order, and
// all are permuted together when the particles are re-sorted by cell. `id` maps the current
// order back to the particles' original indices, so output can be given in a stable order.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "server/engine/diagnostics.h"
#include "server/engine/model.h"
#include "server/engine/neighbor_grid.h"
#include "server/engine/neighbor_list.h"
#include "server/engine/types.h"

namespace sph {

enum class RunStatus { kRunning, kDiverged };

template <int Dim>
struct State {
  // --- The state proper: what a checkpoint keeps (but m, which the model gives by id). ---
  int64_t step = 0;          // steps done
  Real time = 0;             // simulated time, s
  VecArray<Dim> x;           // positions, m
  VecArray<Dim> v;           // velocities, m/s
  RealArray m;               // masses, kg (constant per particle; carried along by the re-sort)
  std::vector<uint32_t> id;  // original particle index
  // Density, kg/m^d. Continuity density: state, advanced by the density stage. Summation
  // density: derived, recomputed from x by the density stage.
  RealArray rho;
  // Continuity density: the time step by which the density stage still has to advance rho, s:
  // the dt of the last committed step (0 at t = 0). The update waits for the next step so that
  // it uses the velocities that moved the particles (density.h).
  Real pending_rho_dt = 0;
  // Fluid particles removed at open faces since t = 0 (the model's count minus x.size()).
  int64_t num_removed = 0;
  // Fluid particles the walls' contact rule put back on a face since t = 0, counted once per
  // particle and step (Model::put_back_on_face).
  int64_t wall_contacts = 0;
  // Moving bodies (Model::bodies): each one's pose and velocities (and the fluid's force and
  // torque on it in the last step), and how many times a dynamic body was put back out of a wall
  // since t = 0 (bodies.h).
  std::vector<BodyState<Dim>> bodies;
  int64_t body_wall_contacts = 0;
  RunStatus status = RunStatus::kRunning;
  Diagnosis diagnosis;  // set when status == kDiverged
  Diagnostics last;     // diagnostics of the last successful step (set by its commit)

  // --- Derived each step from the above, by the stage named (step.h gives their order). ---
  CellRanges cells;         // sort: the fluid particles of each grid cell
  AxisArraysF<Dim> x_axes;  // neighbours: x - grid origin in single precision by axis, m (for
                            // the candidate test)
  NeighborLists neighbors;  // neighbours: per fluid particle, the fluid and solid ones within h
  // Density, continuity density only: rho as it was before this step's update, kg/m^d, which
  // undo_density_update() puts back for a step that fails. Until the update is applied the
  // stage keeps d rho/dt in it, kg/(m^d s) (the rates are spent by the update, so one array
  // serves both).
  RealArray rho_before_update;
  RealArray p;            // pressure: pressure, Pa
  RealArray p_over_rho2;  // pressure: p / rho^2, Pa m^(2d)/kg^2 (the momentum equation's terms)
  // Pressure, extrapolated solid pressure only (Model::terms.solid_pressure): p_b / rho_b^2 of
  // each solid particle, in the model's solid order, Pa m^(2d)/kg^2.
  RealArray solid_p_over_rho2;
  VecArray<Dim> a;        // forces: acceleration, m/s^2
  // Forces, particle shifting only: sum_j V_j (1 + 0.2 (W_ij/W(dx))^4) grad W_ij, 1/m; zero at
  // free surfaces.
  VecArray<Dim> shift;
  // Integrate: the proposed positions (m) and velocities (m/s), which the monitor checks and the
  // commit swaps into x and v. (The sort uses them as its scratch for x and v.)
  VecArray<Dim> x_next, v_next;
  // Integrate: how many of them the walls' contact rule put back on a face (the commit counts
  // them into wall_contacts).
  int64_t step_wall_contacts = 0;
  // Bodies (bodies.h). Neighbours: each body particle's offset from its body's centre and its
  // velocity, world frame, at the step's start; each body's rotation; the fastest body particle's
  // speed; per fluid particle its body neighbours (body_nb[body_nb_start[i] ..
  // body_nb_start[i + 1]]). Forces: the force on the body of each such pair, N. Integrate: the
  // bodies' proposed states (the commit swaps them in) and the step's body-wall contacts.
  VecArray<Dim> body_offset, body_velocity;
  std::vector<Eigen::Matrix<Real, Dim, Dim>> body_rotation;
  Real body_max_speed = 0;
  std::vector<uint32_t> body_nb_start, body_nb;
  VecArray<Dim> body_pair_force;
  std::vector<BodyState<Dim>> bodies_next;
  int64_t step_body_wall_contacts = 0;

  // --- Scratch of the sort, reused between steps. ---
  std::vector<uint32_t> order, cell_scratch;  // the permutation into cell order; cell of each
  RealArray scratch_real;                     // the permutation's buffer for m and rho
  std::vector<uint32_t> scratch_id;           // and for id

  size_t num_fluid() const { return x.size(); }
  bool diverged() const { return status == RunStatus::kDiverged; }
};

// A state at t = 0 with the model's initial particles.
template <int Dim>
State<Dim> make_initial_state(const Model<Dim>& model);

// The state proper and the last step's pressures (what a frame reads), without the derived and
// scratch arrays the next step rebuilds: a run that continues from the copy (a fork) gives the
// same bits as the original.
template <int Dim>
State<Dim> copy_state_proper(const State<Dim>& state);

// Completes a state whose state proper was read back from a checkpoint: step, time, x, v, id,
// rho (empty if the run had no densities yet), pending_rho_dt, status, diagnosis and last are set.
// Fills the masses from the model by id (they never change), and, when `has_pressure`, the
// pressures from rho as the pressure stage makes them, so the state reads as it did when the
// checkpoint was taken; everything else is rebuilt by the next step, which then gives the same
// bits as the uninterrupted run. Returns INVALID_ARGUMENT naming the array for a state that does
// not fit the model: a size other than the model's fluid count (with open faces: more than it;
// the missing particles were removed, and num_removed counts them), ids that are not distinct
// ids of the model's particles, a non-finite value, a position outside the domain (as the stability
// monitor bounds it), a non-positive density or one whose pressure is not finite.
template <int Dim>
absl::Status complete_restored_state(const Model<Dim>& model, bool has_pressure, State<Dim>* state);

}  // namespace sph
