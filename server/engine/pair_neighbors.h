// The two kinds of neighbour a fluid particle's pair sums run over, as policies of one pair loop
// (density.cc, forces.cc, time_step.cc): the pair terms are written once, for a neighbour j that
// has a position, a weight (its mass, or a solid particle's psi_b), a velocity, a density and
// p / rho^2; a solid particle is a neighbour at rest whose density is rho0 for the viscous terms
// and which mirrors the fluid particle's pressure (p_b = p_i, rho_b = rho_i) for the pressure
// term, or has its own; a solid pair's pressure term is never negative. Every accessor is inline
// and branch-free, so the loop compiles as if written for the kind.
#pragma once

#include <algorithm>
#include <cstdint>

#include "server/engine/types.h"

namespace sph {

// Fluid neighbours, from the state's arrays (positions and velocities Dim-packed by particle).
template <int Dim>
struct FluidNeighbors {
  static constexpr bool kMoving = true;      // v_j varies (else 0)
  static constexpr bool kFluid = true;       // density diffusion and shifting see its density
  static constexpr bool kViscous = true;     // the viscosity term acts on the pair
  const Real* x = nullptr;                   // positions, m
  const Real* v = nullptr;                   // velocities, m/s
  const Real* mass = nullptr;                // kg
  const Real* rho = nullptr;                 // kg/m^d
  const Real* p_over_rho2 = nullptr;         // Pa m^(2d)/kg^2

  Real position(int64_t j, int d) const { return x[Dim * j + d]; }
  Real velocity(int64_t j, int d) const { return v[Dim * j + d]; }
  Real weight(int64_t j) const { return mass[j]; }
  Real density(int64_t j) const { return rho[j]; }
  // The pair's pressure term p_i / rho_i^2 + p_j / rho_j^2, given the first.
  Real pair_pressure(int64_t j, Real own) const { return own + p_over_rho2[j]; }
  Real volume(int64_t j) const { return mass[j] / rho[j]; }
};

// Solid boundary particles (the model's, at rest): psi_b weighs them in every sum; the viscous
// terms see them only with no-slip walls (kNoSlip); their pressure is their own, extrapolated
// from the fluid (kOwnPressure, terms/solid_boundary.h), or else the fluid particle's mirrored.
template <int Dim, bool kNoSlip, bool kOwnPressure = false>
struct SolidNeighbors {
  static constexpr bool kMoving = false;
  static constexpr bool kFluid = false;
  static constexpr bool kViscous = kNoSlip;
  const Real* x = nullptr;    // positions, m
  const Real* psi = nullptr;  // weights in the density sum, kg
  const Real* p_over_rho2 = nullptr;  // kOwnPressure: p_b / rho_b^2, Pa m^(2d)/kg^2
  Real rho0 = 0;              // the density the viscous terms give a solid particle, kg/m^d
  Real inv_rho0 = 0;

  Real position(int64_t b, int d) const { return x[Dim * b + d]; }
  Real velocity(int64_t, int) const { return 0; }
  Real weight(int64_t b) const { return psi[b]; }
  Real density(int64_t) const { return rho0; }
  // The pair's pressure term p_i / rho_i^2 + p_b / rho_b^2, with the solid particle's own p_b /
  // rho_b^2 or the mirror of the fluid particle's, and never below 0: a wall pushes and never
  // pulls, so a fluid under tension (negative pressure, where a scene allows it) comes off the
  // wall instead of being held to it. With clamped pressures the bound never acts.
  Real pair_pressure(int64_t b, Real own) const {
    if constexpr (kOwnPressure) return std::max<Real>(0, own + p_over_rho2[b]);
    return std::max<Real>(0, own + own);
  }
  Real volume(int64_t b) const { return psi[b] * inv_rho0; }
};

}  // namespace sph
