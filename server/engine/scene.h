// The scene: what a user asks the engine to simulate.
//
// A Scene is plain data, independent of the spatial dimension (vectors have three components; in
// 2D the z components must be zero). It is never used for stepping directly: compile_scene()
// validates every field and turns it into an immutable Model (model.h).
//
// Each struct lists its fields once, in visit() (schema.h): the name the API's proto gives it
// (sph.v1.Scene, proto/sph/v1/scene.proto, mirrors this file field by field), its unit, its
// range and what it means. The defaults are the members' initialisers. Conversion to and from the
// proto, field validation and the field reference (docs/scene_reference.md) all read visit().
//
// A choice between methods is a std::variant whose first alternative is the default; each
// alternative carries its own parameters (the physics terms' in terms/).
#pragma once

#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "server/engine/schema.h"
#include "server/engine/terms/term_sets.h"
#include "server/engine/types.h"
#include "server/engine/validate.h"

namespace sph {

// The choices a scene makes between methods (the physics terms' in terms/term_sets.h), each
// alternative named by its kName.
using KernelChoice = KernelTerms::Choice;
using EosChoice = EosTerms::Choice;
using ViscosityChoice = ViscosityTerms::Choice;
using DensityChoice = DensityTerms::Choice;
using WallsChoice = WallTerms::Choice;

// Axis-aligned box [lo, hi], metres.
struct Box {
  Vec3 lo, hi;

  template <class V>
  void visit(V& v) {
    v("lo", &lo, {.unit = "m"});
    v("hi", &hi, {.unit = "m"});
  }
  void check(Checker* c) const {
    for (int d = 0; d < c->dimension() && c->ok(); ++d) {
      if (!(hi[d] > lo[d])) {
        const char a = "xyz"[d];
        c->fail("", absl::StrFormat("hi.%c must be > lo.%c, got lo.%c = %g, hi.%c = %g", a, a, a,
                                    lo[d], a, hi[d]));
      }
    }
  }
};

struct FluidParams {
  Real rest_density = 1000;  // rho0, kg/m^3 (kg/m^2 in 2D)
  EosChoice equation_of_state;
  bool clamp_negative_pressure = true;  // p = max(0, p), the lecture's free-surface fix
  ViscosityChoice viscosity;
  DensityChoice density;
  std::optional<ParticleShiftingParams> shifting;  // off when empty

  template <class V>
  void visit(V& v) {
    // SI fluids lie well inside the range (gases about 1, water 1000, mercury 13 534); beyond it
    // products such as rho^2 in the pressure term leave double precision.
    v("rest_density", &rest_density,
      {.unit = "kg/m^3",
       .range = schema::Range::closed(1e-3, 1e6),
       .doc = "rho0 (kg/m^2 in 2D)"});
    v("equation_of_state", &equation_of_state, {.doc = "the pressure p(rho)"});
    v("clamp_negative_pressure", &clamp_negative_pressure,
      {.doc = "p = max(0, p), the lecture's free-surface fix"});
    v("viscosity", &viscosity, {.doc = "the viscosity term of the momentum equation"});
    v("density", &density, {.doc = "how the fluid density is obtained"});
    v("shifting", &shifting,
      {.doc = "particle shifting (Lind et al. 2012; Sun et al. 2017) after each step; not set = "
              "off"});
  }
  // The speed of sound and the stiffness the equation of state implies must stay finite and
  // physical (defined in compile_scene.cc, beside the bound).
  void check(Checker* c) const;
};

struct AdaptiveTimeStep {
  static constexpr std::string_view kName = "adaptive";
  static constexpr std::string_view kDoc =
      "the acoustic CFL, force and viscous criteria each step (refdata criteria table)";
  Real cfl = 0.4;               // dt <= cfl * l / (c_max + |v|max)
  Real force_factor = 0.25;     // dt <= force_factor * sqrt(l / |a|max)
  Real viscous_factor = 0.125;  // dt <= viscous_factor * l^2 / nu
  Real dt_max = 0;              // upper bound on the step, s; 0 = none
  Real dt_min = 0;  // floor below which the run diverges, s; 0 = 1e-3 x the resting step

  template <class V>
  void visit(V& v) {
    v("cfl", &cfl,
      {.range = schema::Range::closed(1e-6, 1), .doc = "dt <= cfl l / (c_max + |v|max)"});
    v("force_factor", &force_factor,
      {.range = schema::Range::closed(1e-6, 1), .doc = "dt <= force_factor sqrt(l / |a|max)"});
    v("viscous_factor", &viscous_factor,
      {.range = schema::Range::closed(1e-6, 1), .doc = "dt <= viscous_factor l^2 / nu"});
    v("dt_max", &dt_max,
      {.unit = "s", .range = schema::Range::non_negative(), .doc = "upper bound; 0 = none"});
    v("dt_min", &dt_min,
      {.unit = "s",
       .range = schema::Range::non_negative(),
       .doc = "the step below which the run diverges; 0 = 1e-3 x the step of the fluid at rest"});
  }
  void check(Checker* c) const {
    if (dt_max > 0 && dt_min > 0 && dt_max < dt_min) {
      c->fail("dt_min", absl::StrFormat("must not exceed dt_max (%g), got %g", dt_max, dt_min));
    }
  }
};

struct FixedTimeStep {
  static constexpr std::string_view kName = "fixed";
  static constexpr std::string_view kDoc = "the same step every step";
  Real dt = 0;

  template <class V>
  void visit(V& v) {
    v("dt", &dt, {.unit = "s", .range = schema::Range::positive(), .required = true});
  }
};

using TimeStepRule = std::variant<AdaptiveTimeStep, FixedTimeStep>;

struct MonitorParams {
  // A step that compresses any fluid particle beyond (rho - rho0)/rho0 > max_compression
  // diverges the run. Expansion is not checked: free surfaces lower summation density.
  Real max_compression = 0.5;

  template <class V>
  void visit(V& v) {
    v("max_compression", &max_compression,
      {.range = schema::Range::closed(1e-6, 100),
       .doc = "a step compressing a fluid particle beyond (rho - rho0)/rho0 > this diverges"});
  }
};

// Fluid block shapes.
struct BoxShape {
  static constexpr std::string_view kName = "box";
  static constexpr std::string_view kDoc = "fills the box";
  Vec3 lo, hi;

  template <class V>
  void visit(V& v) {
    v("lo", &lo, {.unit = "m"});
    v("hi", &hi, {.unit = "m"});
  }
  Box box() const { return {lo, hi}; }
  void check(Checker* c) const { box().check(c); }
};

struct SphereShape {
  static constexpr std::string_view kName = "sphere";
  static constexpr std::string_view kDoc = "fills the ball (disc in 2D)";
  Vec3 center;
  Real radius = 0;

  template <class V>
  void visit(V& v) {
    v("center", &center, {.unit = "m"});
    v("radius", &radius, {.unit = "m", .range = schema::Range::positive(), .required = true});
  }
};

using ShapeChoice = std::variant<BoxShape, SphereShape>;

// Taylor-Green vortex added to a block's initial velocity, in the x-y plane, with x, y measured
// from the block's lower corner (Taylor & Green 1937):
//   u += -U cos(2 pi x / L) sin(2 pi y / L),  v += U sin(2 pi x / L) cos(2 pi y / L)
struct TaylorGreenVortex {
  Real speed = 0;       // U, m/s
  Real wavelength = 0;  // L, m; 0 = the block's extent along x

  template <class V>
  void visit(V& v) {
    v("speed", &speed, {.unit = "m/s", .doc = "U"});
    v("wavelength", &wavelength,
      {.unit = "m", .range = schema::Range::non_negative(), .doc = "L; 0 = the block's x extent"});
  }
};

// One block of fluid, sampled on a square/cubic lattice of pitch `spacing`.
struct FluidBlock {
  ShapeChoice shape;
  Vec3 velocity;  // initial velocity, m/s
  // Optional linear initial velocity field: v = velocity + G (x - c), c the block centre (the
  // middle of the box, or the sphere's centre), G row-major
  // (velocity_gradient[3*r + c] = d v_r / d x_c), 1/s. All zero (the default) means uniform.
  std::array<Real, 9> velocity_gradient{};
  Real spacing = 0;  // rest particle spacing, metres; 0 = the scene's particle_spacing
  // Start at hydrostatic equilibrium instead of uniform density: the block is taken as a
  // column resting under gravity with its free surface at its top (along -gravity), and each
  // particle's mass is scaled by rho_eos(rho0 |g| depth) / rho0, so the summed density starts
  // at the hydrostatic state instead of ringing towards it.
  bool hydrostatic = false;
  std::optional<TaylorGreenVortex> taylor_green;

  template <class V>
  void visit(V& v) {
    v("shape", &shape, {.doc = "the region the block fills"});
    v("velocity", &velocity, {.unit = "m/s", .doc = "initial velocity"});
    v("velocity_gradient", &velocity_gradient,
      {.unit = "1/s",
       .doc = "G of an initial v = velocity + G (x - block centre), row-major: none or 9 values"});
    v("spacing", &spacing,
      {.unit = "m",
       .range = schema::Range::non_negative(),
       .doc = "rest particle spacing; 0 = the scene's particle_spacing"});
    v("hydrostatic", &hydrostatic,
      {.doc = "start at hydrostatic equilibrium (masses follow rho_eos(rho0 |g| depth))"});
    v("taylor_green", &taylor_green,
      {.doc = "a Taylor-Green vortex added to the initial velocity; not set = none"});
  }
  void check(Checker* c) const {
    if (c->dimension() != 2) return;
    for (int k = 0; k < 9 && c->ok(); ++k) {
      if ((k % 3 == 2 || k / 3 == 2) && velocity_gradient[k] != 0) {
        c->fail(absl::StrCat("velocity_gradient[", k, "]"), "must be 0 in a 2D scene");
      }
    }
  }
};

// A static solid obstacle: its surface is sampled with solid particles.
struct SolidBox {
  Box box;  // metres; must lie inside the domain

  template <class V>
  void visit(V& v) {
    v("box", &box, {.unit = "m", .doc = "inside the domain"});
  }
};

// What a probe measures (one number per sample; see probes.h for the definitions).
struct PressureProbe {
  static constexpr std::string_view kName = "pressure";
  static constexpr std::string_view kDoc = "Shepard-normalised SPH pressure at `point`, Pa";
  Vec3 point;
  template <class V>
  void visit(V& v) {
    v("point", &point, {.unit = "m", .doc = "inside the domain"});
  }
};
struct WaterHeightProbe {
  static constexpr std::string_view kName = "water_height";
  static constexpr std::string_view kDoc =
      "top of the water connected to the floor on the vertical through `point` (spray is not "
      "water), as a coordinate along \"up\", m";
  Vec3 point;
  template <class V>
  void visit(V& v) {
    v("point", &point, {.unit = "m", .doc = "inside the domain"});
  }
};
struct FrontProbe {
  static constexpr std::string_view kName = "front";
  static constexpr std::string_view kDoc =
      "max of x . direction over the fluid particles that are in the water, not spray, m";
  Vec3 direction{1, 0, 0};
  // A particle counts when it has at least this fraction of the fluid neighbours (within the
  // support radius) that a particle inside the rest lattice has.
  Real min_neighbor_fraction = 0.2;
  template <class V>
  void visit(V& v) {
    v("direction", &direction, {.doc = "the axis (normalised when compiled), non-zero"});
    v("min_neighbor_fraction", &min_neighbor_fraction,
      {.range = schema::Range::closed(0, 1),
       .doc = "a particle counts when it has at least this fraction of the fluid neighbours a "
              "particle inside the rest lattice has (0 = every particle)"});
  }
  void check(Checker* c) const {
    if (direction.x == 0 && direction.y == 0 && direction.z == 0) {
      c->fail("direction", "must be non-zero");
    }
  }
};
struct KineticEnergyProbe {
  static constexpr std::string_view kName = "kinetic_energy";
  static constexpr std::string_view kDoc = "sum 1/2 m |v|^2 over fluid, J (J/m in 2D)";
  template <class V>
  void visit(V&) {}
};
struct MaxDensityErrorProbe {
  static constexpr std::string_view kName = "max_density_error";
  static constexpr std::string_view kDoc = "max of max(0, (rho - rho0)/rho0) over fluid";
  template <class V>
  void visit(V&) {}
};
struct MeanDensityErrorProbe {
  static constexpr std::string_view kName = "mean_density_error";
  static constexpr std::string_view kDoc = "mean of max(0, (rho - rho0)/rho0) over fluid";
  template <class V>
  void visit(V&) {}
};

// A pressure transducer on a solid surface (a wall face or an obstacle face): the mean over a
// disc (a segment in 2D) of the pressure extrapolated to the surface from the fluid, over the
// part of the disc that is wet; NaN when all of it is dry.
struct WallPressureProbe {
  static constexpr std::string_view kName = "wall_pressure";
  static constexpr std::string_view kDoc =
      "mean pressure over the wet part of a sensor disc on a solid face, Pa; NaN when dry";
  Vec3 point;
  Real diameter = 0;
  template <class V>
  void visit(V& v) {
    v("point", &point,
      {.unit = "m",
       .doc = "the disc's centre: on a wall or obstacle face (within half a spacing; on the "
              "nearest, moved onto it)"});
    v("diameter", &diameter,
      {.unit = "m",
       .range = schema::Range::closed(0, 1e3),
       .doc = "the sensing disc (a segment in 2D) on the face; 0 = a point"});
  }
};

using ProbeKindChoice =
    std::variant<PressureProbe, WaterHeightProbe, FrontProbe, KineticEnergyProbe,
                 MaxDensityErrorProbe, MeanDensityErrorProbe, WallPressureProbe>;

// A quantity measured during the run.
struct ProbeSpec {
  std::string name;  // unique within the scene, 1-64 characters of [A-Za-z0-9_.-]
  ProbeKindChoice kind;

  template <class V>
  void visit(V& v) {
    v("name", &name, {.doc = "unique within the scene, 1-64 of [A-Za-z0-9_.-]", .required = true});
    v("kind", &kind, {.doc = "what the probe measures", .required = true});
  }
};

// Most fluid blocks, obstacles and probes a scene may have. Blocks and obstacles are bounded
// because sampling checks every fluid particle against every obstacle.
inline constexpr size_t kMaxFluidBlocks = 256;
inline constexpr size_t kMaxObstacles = 256;
inline constexpr size_t kMaxProbes = 256;

struct Scene {
  int dimension = 2;               // 2 or 3
  Box domain;                      // the simulation box, metres; fluid must stay inside it
  std::array<bool, 3> periodic{};  // periodic axes (x, y, z); others are walls
  // Open faces, in order x_min, x_max, y_min, y_max, z_min, z_max: no wall; a fluid particle
  // that crosses one is removed (and counted). Only on non-periodic axes.
  std::array<bool, 6> open_faces{};
  Real particle_spacing = 0.02;    // default rest spacing of fluid and solid particles, m
  // Support radius h = support_factor * max fluid spacing. The lecture and SPlisHSPlasH use
  // spacing 2r and support 4r, i.e. 2.
  Real support_factor = 2.0;
  KernelChoice kernel;
  Vec3 gravity{0, -9.81, 0};  // body force per unit mass, m/s^2
  // Body force ramp: g(t) = g * 0.5 (sin(pi (t/T - 1/2)) + 1) for t < T (Adami et al. 2012).
  Real gravity_ramp_time = 0;
  FluidParams fluid;
  TimeStepRule time_step;
  WallsChoice walls;
  BoundaryParams boundary;
  MonitorParams monitor;
  std::vector<FluidBlock> fluid_blocks;  // at least one
  std::vector<SolidBox> obstacles;
  std::vector<ProbeSpec> probes;
  // A probe sample is taken at step 0 and after every probe_every_steps steps.
  int64_t probe_every_steps = 1;

  template <class V>
  void visit(V& v) {
    v("dimension", &dimension, {.range = schema::Range::closed(2, 3), .required = true});
    v("domain", &domain,
      {.unit = "m", .doc = "the simulation box; fluid must stay inside it", .required = true});
    v("periodic", &periodic,
      {.doc = "periodic axes in order x, y, z (missing: false); the others are walls"});
    v("open_faces", &open_faces,
      {.doc = "open faces in order x_min, x_max, y_min, y_max, z_min, z_max (missing: false): no "
              "wall there, and a fluid particle that crosses one is removed and counted "
              "(Diagnostics.num_removed); only on non-periodic axes"});
    v("particle_spacing", &particle_spacing,
      {.unit = "m",
       .range = schema::Range::positive(),
       .doc = "default rest spacing of fluid and solid particles",
       .required = true});
    v("support_factor", &support_factor,
      {.range = schema::Range::closed(1.2, 4),
       .doc = "support radius h = support_factor x the largest fluid spacing (the lecture: 2)"});
    v("kernel", &kernel, {.doc = "the smoothing kernel, of compact support h"});
    // Bounded so that |g| (the water-height probes' "up", the force time-step criterion) is
    // finite.
    v("gravity", &gravity,
      {.unit = "m/s^2", .doc = "body force per unit mass, each component within +-1e6"});
    v("gravity_ramp_time", &gravity_ramp_time,
      {.unit = "s",
       .range = schema::Range::non_negative(),
       .doc = "g ramps up as 0.5 (sin(pi (t/T - 1/2)) + 1) over T (Adami et al. 2012); 0 = none"});
    v("fluid", &fluid);
    v("time_step", &time_step, {.doc = "how the step is chosen"});
    v("walls", &walls, {.doc = "what the domain's non-periodic faces are"});
    v("boundary", &boundary,
      {.doc = "how solid particles (wall layers, obstacle shells) act on the fluid"});
    v("monitor", &monitor, {.doc = "the stability monitor's bounds"});
    v("fluid_blocks", &fluid_blocks,
      {.doc = "the fluid at t = 0; at least one", .max_items = kMaxFluidBlocks});
    v("obstacles", &obstacles,
      {.doc = "static solid boxes, their surfaces sampled with solid particles",
       .max_items = kMaxObstacles});
    v("probes", &probes,
      {.doc = "quantities measured during the run (a scene without probes pays nothing)",
       .max_items = kMaxProbes});
    v("probe_every_steps", &probe_every_steps,
      {.range = schema::Range::at_least(1),
       .doc = "a probe sample is taken at step 0 and after every this many steps"});
  }
};

// The probe kinds as the compiled probes (probes.h) tell them apart: in ProbeKindChoice's order.
enum class ProbeKind {
  kPressure,
  kWaterHeight,
  kFront,
  kKineticEnergy,
  kMaxDensityError,
  kMeanDensityError,
  kWallPressure,
};
inline constexpr std::string_view kProbeKindNames[] = {
    "pressure",          "water_height",       "front",        "kinetic_energy",
    "max_density_error", "mean_density_error", "wall_pressure"};
constexpr std::span<const std::string_view> enum_names(ProbeKind) { return kProbeKindNames; }
inline ProbeKind probe_kind(const ProbeSpec& p) { return static_cast<ProbeKind>(p.kind.index()); }

}  // namespace sph
