// Particle sampling of fluid blocks, domain walls and obstacles (done once, at compile time).
#pragma once

#include <vector>

#include "server/engine/model.h"
#include "server/engine/scene.h"

namespace sph {

// Appends the particles of `block` on a lattice of pitch dx: boxes as lo + (k + 1/2) dx, spheres
// as centre + k dx clipped to the ball. Particles inside an obstacle (grown by dx/2) are left out.
// Mass `mass` (see lattice_mass); velocity = block velocity + G (x - block centre).
template <int Dim>
void sample_fluid_block(const FluidBlock& block, Real dx, Real mass,
                        const std::vector<SolidBox>& obstacles, VecArray<Dim>* x, VecArray<Dim>* v,
                        RealArray* m, RealArray* p_init = nullptr);

// For a block with `hydrostatic` set: scales the masses of its particles [begin, end) by
// rho(p)/rho0 with p = rho0 |g| depth below the block's top along -g, rho(p) the inverse of the
// equation of state.
template <int Dim>
void apply_hydrostatic_masses(const FluidBlock& block, const Vec<Dim>& gravity, const Eos& eos,
                              Real rho0, size_t begin, const VecArray<Dim>& x, RealArray* m);

// Appends `layers` layers of solid particles behind every face of the domain that is a wall
// (walls[axis][0 lower, 1 upper]; not a periodic or an open face), corners included, on a
// lattice of pitch about dx that is continuous across periodic axes. The walls next to an open
// face end at its plane.
template <int Dim>
void sample_wall_layers(const Vec<Dim>& lo, const Vec<Dim>& hi,
                        const std::array<std::array<bool, 2>, Dim>& walls, Real dx, int layers,
                        VecArray<Dim>* x);

// Appends the outer `layers` lattice layers of the box [lo, hi] (the whole box if it is thinner).
template <int Dim>
void sample_box_shell(const Vec<Dim>& lo, const Vec<Dim>& hi, Real dx, int layers,
                      VecArray<Dim>* x);

// The mass that gives a particle inside a full lattice of pitch dx exactly the rest density:
//   m = rho0 / sum_k W(|k| dx)  over the integer lattice k (self included).
// Plain rho0 dx^d is off by the kernel's discrete partition-of-unity error (+0.09 % for the
// cubic spline at h = 2 dx in 2D), which with a soft equation of state is a spurious pressure
// (77 Pa at c0 = 9.5 m/s, 9 % of a 0.9 m hydrostatic head) that throws the free surface up.
template <int Dim>
Real lattice_mass(const Kernel<Dim>& kernel, Real dx, Real rho0);

// What the pairwise Laplacian of Monaghan (2005) (terms/laminar_viscosity.h),
//   L v_i = 2 (d + 2) sum_j V_j (v_ij . r_ij) / (|r_ij|^2 + eps_h2) grad W_ij,
// gives for the field v = (y^2 / 2, 0, 0), whose Laplacian is (1, 0, 0), at a particle inside a
// full lattice of pitch dx with V_j = 1 / sum_k W(|k| dx) (lattice_mass's volume). 1 in the
// continuum; the lattice samples the kernel's short support coarsely: 0.66 for the cubic spline
// at support 2 dx in 2D, 0.95 at 3 dx, 0.99 at 6 dx.
template <int Dim>
Real lattice_laplacian_factor(const Kernel<Dim>& kernel, Real dx, Real eps_h2);

// What the SPH gradient sum_j V_j (f_j - f_i) grad W_ij gives for the field f = x at a particle
// inside a full lattice of pitch dx with V_j = 1 / sum_k W(|k| dx) (lattice_mass's volume): 1 in
// the continuum; on the lattice 1.012 for the cubic spline at support 2 dx in 2D (1.020 in 3D),
// 0.941 for Wendland C2 (0.950). The symmetric pressure force of a linear pressure field, and the
// continuity equation's divergence of a linear velocity field, carry the same factor, so without
// it the water at rest balances gravity at a pressure off by 1 / factor: a hydrostatic bias that
// does not fall as dx falls. For kernels whose lattice is a stable rest state (Wendland C2, C4;
// kStableLattice) compile_scene() divides every kernel gradient by it (scale_gradient), which
// makes the lattice's hydrostatic balance exact; the cubic spline's particles leave the square
// lattice at rest (pairing), so its factor is not the one of the state it rests in.
template <int Dim>
Real lattice_gradient_factor(const Kernel<Dim>& kernel, Real dx);

// Akinci et al. (2012), eq. (4)-(5): psi_b = rho0 V_b with V_b = 1 / sum_k W_bk over the solid
// particles k near b (b itself included). `solids` must be sorted by cell of `grid`.
template <int Dim>
void compute_akinci_weights(const Kernel<Dim>& kernel, const GridGeometry<Dim>& grid, Real rho0,
                            SolidParticles<Dim>* solids);

}  // namespace sph
