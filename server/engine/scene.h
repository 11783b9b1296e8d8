// The scene: what a user asks the engine to simulate.
//
// A Scene is plain data, independent of the spatial dimension (vectors have three components; in
// 2D the z components must be zero). It is never used for stepping directly: compile_scene()
// validates every field and turns it into an immutable Model (model.h). Field comments give the
// meaning, the unit and the default; the proto message sph.v1.Scene mirrors this struct.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "server/engine/types.h"

namespace sph {

// Axis-aligned box [lo, hi], metres.
struct Box {
  Vec3 lo, hi;
};

// Smoothing kernel. Both have compact support of radius h (the "support radius").
enum class KernelKind {
  kCubicSpline,  // Monaghan's cubic spline as normalised in the lecture (sigma_d for 1/2/3D)
  kWendlandC2,   // Wendland (1995) C2, Dehnen & Aly (2012) normalisation
};

// Equation of state p(rho).
enum class EosKind {
  kTait,    // p = B ((rho/rho0)^gamma - 1)  (Monaghan 1994; Becker & Teschner 2007)
  kLinear,  // p = k (rho - rho0)  (the lecture's)
};

// Viscosity term added to the momentum equation.
enum class ViscosityKind {
  kNone,
  kLaminar,     // the lecture's nu * laplacian(v), in the Monaghan (2005) pairwise form
  kArtificial,  // Monaghan (1992) artificial viscosity Pi_ij with alpha, beta
};

// How the fluid density is obtained.
enum class DensityMethod {
  kSummation,   // the lecture's rho_i = sum_j m_j W_ij, recomputed from positions each step
  kContinuity,  // integrated from the continuity equation d rho_i/dt = sum_j m_j v_ij . grad W_ij
};

// What the domain's non-periodic faces are.
enum class WallKind {
  kReflect,         // the lecture's rule: clamp to the wall, reflect the normal velocity, damp it
  kSolidParticles,  // layers of static solid particles sampled behind each face
};

// How a solid particle's weight is computed.
enum class SolidModel {
  kRestDensity,  // the lecture's padding: rest mass (lattice_mass), density rho0, velocity 0
  kAkinci,       // Akinci et al. (2012): psi_b = rho0 / sum_k W_bk over the solid neighbours,
                 // meant for a single layer sampled on the surface
};

enum class TimeStepMode {
  kFixed,     // dt = time_step.dt every step
  kAdaptive,  // dt from the acoustic CFL, force and viscous criteria (refdata criteria table)
};

enum class FluidShape {
  kBox,     // fills `box`
  kSphere,  // fills the ball (disc in 2D) of `radius` around `center`
};

// One block of fluid, sampled on a square/cubic lattice of pitch `spacing`.
struct FluidBlock {
  FluidShape shape = FluidShape::kBox;
  Box box;          // kBox: the region to fill, metres
  Vec3 center;      // kSphere: centre, metres
  Real radius = 0;  // kSphere: radius, metres, > 0
  Vec3 velocity;    // initial velocity, m/s (default 0)
  // Optional linear initial velocity field: v = velocity + G (x - c), c the block centre (the
  // middle of the box, or the sphere's centre), G row-major
  // (velocity_gradient[3*r + c] = d v_r / d x_c), 1/s. All zero (the default) means uniform.
  std::array<Real, 9> velocity_gradient{};
  Real spacing = 0;  // rest particle spacing, metres; 0 = the scene's particle_spacing
  // Start at hydrostatic equilibrium instead of uniform density: the block is taken as a
  // column resting under gravity with its free surface at its top (along -gravity), and each
  // particle's mass is scaled by rho_eos(rho0 |g| depth) / rho0, so the summed density starts
  // at the hydrostatic state instead of ringing towards it. Default off.
  bool hydrostatic = false;
  // Optional Taylor-Green vortex added to the initial velocity, in the x-y plane, with x, y
  // measured from the block's lower corner (Taylor & Green 1937):
  //   u += -U cos(2 pi x / L) sin(2 pi y / L),  v += U sin(2 pi x / L) cos(2 pi y / L)
  Real taylor_green_speed = 0;       // U, m/s; 0 = off
  Real taylor_green_wavelength = 0;  // L, m, >= 0; 0 = the block's extent along x
};

// A static solid obstacle: its surface is sampled with solid particles.
struct SolidBox {
  Box box;  // metres; must lie inside the domain
};

struct FluidParams {
  Real rest_density = 1000;  // rho0, kg/m^3 (kg/m^2 in 2D), > 0
  EosKind eos = EosKind::kTait;
  Real gamma = 7;             // Tait exponent, in [1, 10]
  Real tait_stiffness = 0;    // B, Pa; 0 = derive from sound_speed as B = rho0 c0^2 / gamma
  Real sound_speed = 0;       // c0, m/s; Tait needs B or c0 (exactly one of them > 0)
  Real linear_stiffness = 0;  // k for the linear EOS, Pa m^3/kg (so c0 = sqrt(k)), > 0
  bool clamp_negative_pressure = true;  // p = max(0, p), the lecture's free-surface fix
  ViscosityKind viscosity = ViscosityKind::kNone;
  Real kinematic_viscosity = 0;  // nu, m^2/s, for kLaminar, > 0
  Real alpha = 0;                // artificial viscosity linear coefficient, for kArtificial
  Real beta = 0;                 // artificial viscosity quadratic coefficient, for kArtificial
  DensityMethod density = DensityMethod::kSummation;
  // delta of the density diffusion term (delta-SPH; Molteni & Colagrossi 2009, with the
  // hydrostatic correction of Fourtakas et al. 2019) added to the continuity equation, in [0, 1];
  // 0 = off, 0.1 is the usual value. Needs density = kContinuity.
  Real density_diffusion = 0;
  // Particle shifting (Lind et al. 2012, with the anti-clustering weight of Sun et al. 2017):
  // after each step every particle away from a free surface moves by
  //   dr_i = -A l |v|max dt sum_j V_j (1 + 0.2 (W_ij / W(dx))^4) grad W_ij,
  // which keeps the particles evenly spread where the flow stretches them (the Taylor-Green
  // vortex). A in [0, 10]; 0 = off; 4 is Sun et al.'s CFL Ma (2h)^2 scaling.
  Real particle_shifting = 0;
};

struct TimeStepParams {
  TimeStepMode mode = TimeStepMode::kAdaptive;
  // kFixed: the step, seconds (> 0). kAdaptive: an upper bound on the step (0 = none).
  Real dt = 0;
  Real cfl = 0.4;               // acoustic criterion dt <= cfl * l / (c0 + |v|max), (0, 1]
  Real force_factor = 0.25;     // force criterion dt <= force_factor * sqrt(l / |a|max), (0, 1]
  Real viscous_factor = 0.125;  // viscous criterion dt <= viscous_factor * l^2 / nu, (0, 1]
  // kAdaptive: floor below which the run is declared diverged, seconds. 0 = automatic: 1e-3
  // times the acoustic step of the fluid at rest.
  Real dt_min = 0;
};

struct BoundaryParams {
  WallKind walls = WallKind::kSolidParticles;
  SolidModel solid_model = SolidModel::kRestDensity;
  // Solid layers behind each face and in obstacle shells; 0 = automatic: enough to cover the
  // support (ceil(h / spacing)) for kRestDensity, one for kAkinci.
  int layers = 0;
  Real reflect_damping = 0.3;  // kReflect: fraction of the normal speed kept after a bounce, [0,1]
  // Viscous (no-slip) coupling of fluid to solid particles; only with a viscosity term.
  bool no_slip = false;
};

struct MonitorParams {
  // A step that compresses any fluid particle beyond (rho - rho0)/rho0 > max_compression
  // diverges the run. Expansion is not checked: free surfaces lower summation density.
  Real max_compression = 0.5;
};

// What a probe measures (one number per sample; see probes.h for the definitions).
enum class ProbeKind {
  kUnspecified,       // not a valid probe: the kind must be set
  kPressure,          // Shepard-normalised SPH pressure at `point`, Pa
  kWaterHeight,       // free-surface coordinate along "up" on the vertical through `point`, m
  kFront,             // max over fluid particles of x . direction, m
  kKineticEnergy,     // sum 1/2 m |v|^2 over fluid, J (J/m in 2D)
  kMaxDensityError,   // max of max(0, (rho - rho0)/rho0) over fluid
  kMeanDensityError,  // mean of max(0, (rho - rho0)/rho0) over fluid
};

// A quantity measured during the run.
struct ProbeSpec {
  std::string name;  // unique within the scene, 1-64 characters of [A-Za-z0-9_.-]
  ProbeKind kind = ProbeKind::kUnspecified;
  Vec3 point;               // kPressure, kWaterHeight: where, m; inside the domain
  Vec3 direction{1, 0, 0};  // kFront: the axis (normalised when compiled), non-zero
};

struct Scene {
  int dimension = 2;               // 2 or 3
  Box domain;                      // the simulation box, metres; fluid must stay inside it
  std::array<bool, 3> periodic{};  // periodic axes (x, y, z); others are walls
  Real particle_spacing = 0.02;    // default rest spacing of fluid and solid particles, m, > 0
  // Support radius h = support_factor * max fluid spacing, in [1.2, 4]. The lecture and
  // SPlisHSPlasH use spacing 2r and support 4r, i.e. 2.
  Real support_factor = 2.0;
  KernelKind kernel = KernelKind::kCubicSpline;
  Vec3 gravity{0, -9.81, 0};  // body force per unit mass, m/s^2
  // Body force ramp: g(t) = g * 0.5 (sin(pi (t/T - 1/2)) + 1) for t < T (Adami et al. 2012). 0 =
  // off.
  Real gravity_ramp_time = 0;
  FluidParams fluid;
  TimeStepParams time_step;
  BoundaryParams boundary;
  MonitorParams monitor;
  std::vector<FluidBlock> fluid_blocks;  // at least one
  std::vector<SolidBox> obstacles;
  std::vector<ProbeSpec> probes;  // at most kMaxProbes (compile_scene.h)
  // A probe sample is taken at step 0 and after every probe_every_steps steps, >= 1 (0 = 1).
  int64_t probe_every_steps = 1;
};

const char* to_string(KernelKind k);
const char* to_string(EosKind k);
const char* to_string(ViscosityKind k);
const char* to_string(DensityMethod k);
const char* to_string(WallKind k);
const char* to_string(SolidModel k);
const char* to_string(ProbeKind k);

}  // namespace sph
