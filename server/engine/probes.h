// Probes: quantities measured on a state between steps (the scene's `probes`, compiled into
// Model::probes). step() never evaluates them, so a scene without probes pays nothing.
//
// What each kind gives, for the fluid particles j (x_j, v_j, m_j, rho_j, p_j, V_j = m_j / rho_j):
//   kPressure          sum_j V_j p_j W(|y - x_j|) / sum_j V_j W(|y - x_j|) at the point y
//                      (Shepard-normalised SPH interpolation), Pa; 0 with no particle within h.
//   kWaterHeight       the top of the water column on the line y(s) = point + (s - point . u) u
//                      (u "up", against gravity), as s, m. With the rest-volume fraction
//                      phi(y) = sum_j (m_j / rho0) W(|y - x_j|): going up from the floor s_floor
//                      (the domain's lower bound along up, or the top of an obstacle the line
//                      meets below the point), the column is wet when phi reaches 0.5 within h
//                      of the floor, and its top is the first s above that where phi falls below
//                      0.5 (found on a scan at a quarter spacing, then bisected); s_floor when
//                      the column is dry. A particle's rest volume, unlike m_j / rho_j, does not
//                      grow when it is alone, so spray (phi of a lone particle is at most
//                      V0 W(0), 0.27 for the cubic spline at h = 2 dx) and water not connected
//                      to the floor are not counted; nor is a film thinner than about a spacing.
//   kFront             max_j x_j . direction over the particles j with at least min_neighbors
//                      fluid neighbours within h (a fraction of an interior particle's count,
//                      so that spray ahead of the front is not counted); NaN when none has.
//   kWallPressure      a sensor disc on a solid face (a segment in 2D; its points at a quarter
//                      spacing, or r / 64 for a disc wider than 128 of them): at each point y, the pressure extrapolated to the face,
//                      sum_j V_j (p_j + rho_j g . (y - x_j)) W / sum_j V_j W (the hydrostatic term
//                      of Adami et al. 2012's wall pressure), where y is wet (phi(y) >= 0.1, a
//                      fifth of a fully wetted face's 0.5); the mean over the wet points, Pa.
//                      NaN when every point is dry, so "dry" is told apart from 0 Pa.
//   kKineticEnergy     sum_j 1/2 m_j |v_j|^2, J (J/m in 2D), as Diagnostics::kinetic_energy.
//   kMaxDensityError   max_j max(0, (rho_j - rho0)/rho0), as Diagnostics::max_density_error.
//   kMeanDensityError  the mean of the same, as Diagnostics::mean_density_error.
//
// Which configuration: positions and velocities are the state's current ones (after the last
// step); densities and pressures are those the last step computed, at its start positions (the
// same ones Diagnostics reports). The point probes find their particles through the grid the
// last step built, searching two cells past the support so that particles which moved since
// (far less than a cell per step under the CFL limit) are not missed. A state that has not been
// stepped (t = 0, after a reset) has no densities yet: they are computed first on a sorted copy,
// so a step-0 sample sees the initial particles' summation density, like the first step will.
//
// Deterministic: the same state gives the same bits whatever the thread count, and evaluating
// never changes the state.
#pragma once

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

// Memory the evaluation reuses between samples; one per state that is probed.
template <int Dim>
struct ProbeScratch {
  // A water-height candidate: a fluid particle near the probe's vertical line.
  struct Candidate {
    Real s = 0;        // coordinate along up, m
    Real r_perp2 = 0;  // squared distance from the line, m^2
    Real volume = 0;   // V_j = m_j / rho_j, m^d
  };
  std::vector<Candidate> candidates;
  std::vector<std::pair<Real, uint32_t>> ranked;  // the front's candidates: (-x . direction, i)
  State<Dim> fresh;  // an unstepped state, sorted, with its density and pressure
};

// Writes the value of each of model.probes into values[k] (values.size() == model.probes.size(),
// checked). Units as listed above.
template <int Dim>
void evaluate_probes(const Model<Dim>& model, const State<Dim>& state, const Parallel& par,
                     ProbeScratch<Dim>* scratch, std::span<Real> values);

}  // namespace sph
