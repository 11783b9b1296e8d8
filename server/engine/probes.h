// Probes: quantities measured on a state between steps (the scene's `probes`, compiled into
// Model::probes). step() never evaluates them, so a scene without probes pays nothing.
//
// What each kind gives, for the fluid particles j (x_j, v_j, m_j, rho_j, p_j, V_j = m_j / rho_j):
//   kPressure          sum_j V_j p_j W(|y - x_j|) / sum_j V_j W(|y - x_j|) at the point y
//                      (Shepard-normalised SPH interpolation), Pa; 0 with no particle within h.
//   kWaterHeight       the highest s along "up" (unit u, against gravity) on the line
//                      y(s) = point + (s - point . u) u, inside the domain, where the fluid
//                      fraction sum_j V_j W(|y(s) - x_j|) reaches 0.5; reported as s (a
//                      coordinate, not a depth), m. The line's lowest s in the domain (the
//                      domain's lower bound along up) when the fraction never reaches 0.5.
//   kFront             max_j x_j . direction, m.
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
  State<Dim> fresh;  // an unstepped state, sorted, with its density and pressure
};

// Writes the value of each of model.probes into values[k] (values.size() == model.probes.size(),
// checked). Units as listed above.
template <int Dim>
void evaluate_probes(const Model<Dim>& model, const State<Dim>& state, const Parallel& par,
                     ProbeScratch<Dim>* scratch, std::span<Real> values);

}  // namespace sph
