// The compiled model: everything about a scene that never changes while it runs.
//
// Made only by compile_scene() (compile_scene.h), which validates the scene first. A Model is
// immutable once made and is shared (by const reference or shared_ptr<const Model>) between any
// number of States, on any number of threads.
#pragma once

#include <algorithm>
#include <array>
#include <limits>
#include <optional>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "server/engine/body_types.h"
#include "server/engine/neighbor_grid.h"
#include "server/engine/scene.h"
#include "server/engine/terms/term_sets.h"
#include "server/engine/types.h"

namespace sph {

// The time-step rule as the step applies it (compiled from the scene's time_step).
enum class TimeStepMode {
  kFixed,     // dt = dt every step
  kAdaptive,  // dt from the acoustic CFL, force and viscous criteria (time_step.h)
};
struct TimeStepParams {
  TimeStepMode mode = TimeStepMode::kAdaptive;
  // kFixed: the step, s. kAdaptive: an upper bound on the step (0 = none), s.
  Real dt = 0;
  Real cfl = 0.4, force_factor = 0.25, viscous_factor = 0.125;  // kAdaptive's criteria
  Real dt_min = 0;  // kAdaptive: the scene's floor, s (0 = automatic; Model::dt_floor is used)
};

// The physics terms a scene switches on; fixed at compile time of the scene.
struct ActiveTerms {
  bool solids = false;         // solid boundary particles present
  bool solid_no_slip = false;  // viscous coupling to solid particles
  bool solid_pressure = false;  // solid particles' own pressure, extrapolated from the fluid
  bool periodic = false;       // any periodic axis
  bool reflect_walls = false;  // the lecture's reflect-and-damp rule on the wall faces
  bool gravity = false;        // a non-zero body force
  bool continuity = false;        // density integrated from the continuity equation
  bool density_diffusion = false;  // delta-SPH diffusion in the continuity equation
  bool shifting = false;           // particle shifting after each step
  bool probes = false;         // the scene has probes (evaluated by the caller, not in step())
  bool open_faces = false;     // some face is open: the commit removes particles past it
  bool wall_contact = false;   // solid-particle walls or obstacles: a particle reaching a face
                               // is put back on it (Model::put_back_on_face)
  bool bodies = false;         // moving bodies (bodies.h): their own passes run after each stage's
  bool body_no_slip = false;   // viscous coupling to the bodies' particles (boundary.no_slip)
};

// One probe, compiled (see probes.h for what each kind measures).
template <int Dim>
struct CompiledProbe {
  ProbeKind kind = ProbeKind::kPressure;
  Vec<Dim> point = Vec<Dim>::Zero();  // kPressure, kWaterHeight: m
  // Unit vector: kFront the scene's direction, kWaterHeight "up" (against gravity),
  // kWallPressure the face's normal into the fluid. Else 0.
  Vec<Dim> axis = Vec<Dim>::Zero();
  // kWaterHeight: the vertical through `point` clipped to the domain, as coordinates along
  // `axis` (s = x . axis), m; s_floor >= s_lo is where the water column stands (the top of an
  // obstacle the vertical meets below `point`, else s_lo), and what a dry column reports.
  Real s_lo = 0, s_hi = 0, s_floor = 0;
  // kFront: the fewest fluid neighbours (within the support radius) a particle must have to
  // count; 0 = every particle.
  int min_neighbors = 0;
  // kWallPressure: the sensing points on the face (the disc, or the segment in 2D, at a pitch
  // of a quarter spacing), equally weighted; `point` is the centre, on the face.
  std::vector<Vec<Dim>> samples;
  // kPressure, kWaterHeight, kWallPressure: the grid cells whose particles are candidates,
  // inclusive bounds of cell coordinates. Two cells of slack on each side of the support, so
  // particles that moved since the grid was built (less than one cell per step) are still
  // found. Along periodic axes the bounds may pass the grid's edges and wrap; along wall axes
  // they are clamped to it.
  IVec<Dim> cell_lo = IVec<Dim>::Zero(), cell_hi = IVec<Dim>::Zero();
};

// The scene's probes, in scene order.
template <int Dim>
struct ProbeSet {
  std::vector<std::string> names;  // unique, one per probe
  std::vector<CompiledProbe<Dim>> probes;
  int64_t every_steps = 1;  // a sample at step 0 and at every multiple of this step count
  size_t size() const { return probes.size(); }
  bool empty() const { return probes.empty(); }
};

// Static solid particles, sorted by cell of the same grid geometry as the fluid.
template <int Dim>
struct SolidParticles {
  VecArray<Dim> x;  // positions, m
  AxisArraysF<Dim>
      x_axes;     // the same positions in single precision, relative to grid.float_origin()
  RealArray psi;  // weight in the density sum, kg (rho0 * V_b for Akinci; particle mass otherwise)
  CellRanges cells;  // offsets per cell
  // Sparse grids: the largest |x - grid.float_origin()| along an axis, m (candidate_radius2()).
  Real reach = 0;
  size_t size() const { return x.size(); }
};

template <int Dim>
struct Model {
  Scene scene;  // the validated source scene

  // Geometry.
  Vec<Dim> domain_lo, domain_hi;  // m
  std::array<bool, Dim> periodic{};
  // Scene.open_faces: [axis][0 lower, 1 upper]; a fluid particle past one is removed.
  std::array<std::array<bool, 2>, Dim> open_face{};
  GridGeometry<Dim> grid;
  Real spacing = 0;           // base (largest) fluid spacing, m
  Real h = 0;                 // kernel support radius, m
  Real smoothing_length = 0;  // l = h / 2, the length in the time-step criteria, m
  Real wall_padding = 0;      // kReflect: particles are kept this far inside the faces, m
  // How far past a wall face a fluid particle is before it counts as having left the domain
  // (LEFT_DOMAIN) rather than being inside the wall (WALL_PENETRATION): to the centre of the
  // outermost solid layer, (layers - 1/2) solid spacings, with kSolidParticles, else 0. m
  Real domain_tolerance = 0;

  // Physics: the compiled terms (terms/term_sets.h) and the flags the stages dispatch on.
  Kernel<Dim> kernel;  // its gradient divided by gradient_factor
  // Kernels with a stable lattice (Wendland; kStableLattice): lattice_gradient_factor
  // (sampling.h) at the base spacing, 0.941 for Wendland C2 at support 2 dx in 2D, by which every
  // kernel gradient the stages use is divided; 1 for the cubic spline.
  Real gradient_factor = 1;
  Eos eos;
  Viscosity viscosity;
  DensityMethod density;
  Walls walls;
  std::optional<ParticleShifting> shifting;  // terms.shifting
  ActiveTerms terms;
  Real rho0 = 0;  // kg/m^d
  Real c0 = 0;    // speed of sound at rest, m/s
  // The acoustic signal speed of the fluid at rest: c0, times (1 + 0.6 alpha) with artificial
  // viscosity (Monaghan 1992); gives dt_initial and the automatic floor. choose_time_step()
  // adds what the flow brings (compression, |v|max, the beta term) each step. m/s
  Real signal_speed = 0;
  Vec<Dim> gravity;            // m/s^2
  Real gravity_ramp_time = 0;  // s

  // Time stepping.
  TimeStepParams time_step;
  Real dt_floor = 0;    // s; a step below it diverges the run
  Real dt_initial = 0;  // the step the adaptive rule gives the fluid at rest, s

  // Stability monitor.
  Real max_compression = 0;

  // Boundary samples.
  SolidParticles<Dim> solids;
  // The solids no fluid particle may enter (the monitor's WALL_PENETRATION): the half-spaces past
  // the domain's faces along the axes with solid-particle walls, and the obstacle boxes. m
  std::array<std::array<bool, 2>, Dim> solid_wall_face{};  // [axis][0 lower, 1 upper]
  std::vector<std::array<Vec<Dim>, 2>> obstacle_boxes;  // lo, hi
  Real solid_margin = 0;  // half the solid spacing: a face to its first layer's centres, m

  // Moving bodies (bodies.h), in scene order, and their surface particles in their own frames.
  std::vector<CompiledBody<Dim>> bodies;
  BodyParticles<Dim> body_particles;

  // Initial fluid particles (what a reset returns to).
  VecArray<Dim> x0, v0;
  RealArray m0;  // particle masses, kg
  RealArray rho_init;  // terms.continuity: initial densities, kg/m^d (else empty)
  Real mass_min = 0, mass_max = 0;

  // Measurements the caller takes between steps (probes.h); step() never reads them.
  ProbeSet<Dim> probes;

  // Where the scene leaves the recipe (docs/recipe.md), one line each: the session's facts
  // carry them; they are not errors.
  std::vector<std::string> warnings;

  size_t num_fluid() const { return x0.size(); }
  size_t num_solid() const { return solids.size(); }
  // The first axis along which `x` is outside where a fluid particle may be (the domain box,
  // past a non-periodic face by at most domain_tolerance), or -1 when it is inside. The
  // stability monitor and a checkpoint's restore both judge positions by it.
  // Past an open face is not outside: the commit removes such a particle (past_open_face).
  int axis_outside_domain(const Vec<Dim>& x) const {
    for (int d = 0; d < Dim; ++d) {
      const Real t = periodic[d] ? 0 : domain_tolerance;
      if ((x[d] < domain_lo[d] - t && !open_face[d][0]) ||
          (x[d] > domain_hi[d] + t && !open_face[d][1])) {
        return d;
      }
    }
    return -1;
  }
  // Whether `x` has crossed an open face (or is NaN along an axis that has one).
  bool past_open_face(const Vec<Dim>& x) const {
    for (int d = 0; d < Dim; ++d) {
      if (open_face[d][0] && !(x[d] >= domain_lo[d])) return true;
      if (open_face[d][1] && !(x[d] <= domain_hi[d])) return true;
    }
    return false;
  }

  // The solid that `x` is inside, if any: among a wall's solid particles (past the face of a
  // solid-particle wall by more than solid_margin, the centre line of its first layer), or
  // among an obstacle's (deeper than solid_margin inside its box). `depth` is how far past the
  // nearest face, m. Between a face and its first layer a particle is pressed against the wall
  // (closer to it than at rest, half a spacing) but not yet inside it.
  struct SolidAt {
    int face = -1;      // a wall: 2 axis + (0 the lower face, 1 the upper), else -1
    int obstacle = -1;  // an obstacle: its index in the scene, else -1
    Real depth = 0;
    bool any() const { return face >= 0 || obstacle >= 0; }
  };
  SolidAt solid_at(const Vec<Dim>& x) const {
    SolidAt at{.depth = solid_margin};
    for (int d = 0; d < Dim; ++d) {
      const Real below = domain_lo[d] - x[d], above = x[d] - domain_hi[d];
      if (solid_wall_face[d][0] && below > at.depth) at = {.face = 2 * d, .depth = below};
      if (solid_wall_face[d][1] && above > at.depth) at = {.face = 2 * d + 1, .depth = above};
    }
    if (at.any()) return at;
    for (size_t k = 0; k < obstacle_boxes.size(); ++k) {
      const auto& [lo, hi] = obstacle_boxes[k];
      Real depth = std::numeric_limits<Real>::infinity();
      for (int d = 0; d < Dim && depth > solid_margin; ++d) {
        depth = std::min({depth, x[d] - lo[d], hi[d] - x[d]});
      }
      if (depth > solid_margin) return {.obstacle = static_cast<int>(k), .depth = depth};
    }
    return {};
  }

  // The walls' contact rule (terms.wall_contact), the last line behind their pressure: a fluid
  // particle that has crossed the face of a solid-particle wall, or entered an obstacle box, by
  // at most solid_margin (up to the centres of the first solid layer; for an obstacle, past its
  // nearest face) is put back on the face (an obstacle's nearest face that is not against a
  // wall) and loses the part of its velocity that points into the solid. Returns whether it moved
  // `x`. A particle the pressure holds never reaches a face (at rest the first layer sits half a
  // spacing off it), so the rule changes nothing there; one that went deeper in a single step is a
  // step gone wrong, which the monitor diagnoses (WALL_PENETRATION, LEFT_DOMAIN) rather than the
  // rule hide.
  bool put_back_on_face(Vec<Dim>* x, Vec<Dim>* v) const {
    bool moved = false;
    for (int d = 0; d < Dim; ++d) {
      if (solid_wall_face[d][0] && (*x)[d] < domain_lo[d] &&
          (*x)[d] >= domain_lo[d] - solid_margin) {
        (*x)[d] = domain_lo[d];
        (*v)[d] = std::max<Real>((*v)[d], 0);
        moved = true;
      }
      if (solid_wall_face[d][1] && (*x)[d] > domain_hi[d] &&
          (*x)[d] <= domain_hi[d] + solid_margin) {
        (*x)[d] = domain_hi[d];
        (*v)[d] = std::min<Real>((*v)[d], 0);
        moved = true;
      }
    }
    for (const auto& [lo, hi] : obstacle_boxes) {
      int axis = -1, side = 0;
      Real best = std::numeric_limits<Real>::infinity();
      Real depth = best;  // past the nearest face of any kind, as solid_at() measures it
      bool inside = true;
      for (int d = 0; d < Dim && inside; ++d) {
        const Real below = (*x)[d] - lo[d], above = hi[d] - (*x)[d];
        inside = below > 0 && above > 0;
        depth = std::min({depth, below, above});
        // A face on (or behind) a wall's face is no way out.
        const bool lo_open = !(solid_wall_face[d][0] && lo[d] <= domain_lo[d]);
        const bool hi_open = !(solid_wall_face[d][1] && hi[d] >= domain_hi[d]);
        if (lo_open && below < best) best = below, axis = d, side = 0;
        if (hi_open && above < best) best = above, axis = d, side = 1;
      }
      // Deeper than solid_margin is the monitor's (WALL_PENETRATION); anything shallower is put
      // out, through the nearest open face even when the nearest face is against a wall, so no
      // particle stays inside unreported.
      if (!inside || axis < 0 || depth > solid_margin) continue;
      if (side == 0) {
        (*x)[axis] = lo[axis];
        (*v)[axis] = std::min<Real>((*v)[axis], 0);
      } else {
        (*x)[axis] = hi[axis];
        (*v)[axis] = std::max<Real>((*v)[axis], 0);
      }
      moved = true;
    }
    return moved;
  }
};

}  // namespace sph
