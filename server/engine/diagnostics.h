// What a step reports: diagnostics, the reason for its time step, and a divergence diagnosis.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "server/engine/schema.h"
#include "server/engine/types.h"

namespace sph {

// Which criterion chose the time step.
enum class DtReason {
  kFixed,     // the scene's fixed step
  kAcoustic,  // cfl * l / (c0 + |v|max)
  kForce,     // force_factor * sqrt(l / |a|max)
  kViscous,   // viscous_factor * l^2 / nu
  kCap,       // the scene's upper bound time_step.dt
  kLimit,     // the caller's limit (for example to land on an end time)
};
inline constexpr std::string_view kDtReasonNames[] = {"fixed",   "acoustic", "force",
                                                      "viscous", "cap",      "limit"};
constexpr std::span<const std::string_view> enum_names(DtReason) { return kDtReasonNames; }
const char* to_string(DtReason r);

// The stability check that failed.
enum class DivergenceCheck {
  kNone,
  kNonFinite,      // NaN or Inf in a density, acceleration, velocity or position
  kLeftDomain,     // a fluid particle outside the domain box, past a wall's outermost layer
  kCompression,    // (rho - rho0)/rho0 above the scene's max_compression
  kTimeStepFloor,  // the adaptive step fell below the floor
  kWallPenetration,  // a fluid particle inside a solid: past a wall's face or in an obstacle
};
inline constexpr std::string_view kDivergenceCheckNames[] = {
    "none", "non_finite", "left_domain", "compression", "time_step_floor", "wall_penetration"};
constexpr std::span<const std::string_view> enum_names(DivergenceCheck) {
  return kDivergenceCheckNames;
}
const char* to_string(DivergenceCheck c);

struct Diagnosis {
  DivergenceCheck check = DivergenceCheck::kNone;
  int64_t step = 0;       // the step that failed (the state is left as it was before it)
  Real time = 0;          // s, at the start of that step
  int64_t particle = -1;  // id of the offending fluid particle, -1 if none
  std::string message;    // one line for a human

  // Its fields as sph.v1.Diagnosis names them (schema.h).
  template <class V>
  void visit(V& v) {
    v("check", &check);
    v("step", &step);
    v("time", &time, {.unit = "s"});
    v("particle", &particle);
    v("message", &message);
  }
};

// Wall-clock seconds per stage of one step (step.h names the stages).
struct StageTimes {
  double sort = 0;       // sort_particles_by_cell()
  double neighbors = 0;  // build_neighbor_lists()
  double density = 0, pressure = 0, forces = 0, time_step = 0, integrate = 0;
  double monitor = 0;  // the stability checks, the commit and the step's diagnostics
  double total() const {
    return sort + neighbors + density + pressure + forces + time_step + integrate + monitor;
  }
  StageTimes& operator+=(const StageTimes& o) {
    sort += o.sort;
    neighbors += o.neighbors;
    density += o.density;
    pressure += o.pressure;
    forces += o.forces;
    time_step += o.time_step;
    integrate += o.integrate;
    monitor += o.monitor;
    return *this;
  }
  StageTimes& operator*=(double f) {
    for (double* t :
         {&sort, &neighbors, &density, &pressure, &forces, &time_step, &integrate, &monitor}) {
      *t *= f;
    }
    return *this;
  }
};

// After a successful step, describing the state it produced.
struct Diagnostics {
  int64_t step = 0;  // steps done
  Real time = 0;     // simulated time, s
  Real dt = 0;       // the step just taken, s
  DtReason dt_reason = DtReason::kFixed;
  Real max_speed = 0;  // max |v|, m/s
  // Density errors count compression only ((rho - rho0)/rho0 > 0), since a free surface
  // lowers summation density without meaning an error. Evaluated at the step's start positions.
  Real max_density_error = 0;
  Real mean_density_error = 0;
  Real kinetic_energy = 0;  // sum 1/2 m |v|^2, J (J/m in 2D)
  int64_t num_fluid = 0;
  int64_t num_solid = 0;
  int64_t num_removed = 0;  // fluid particles removed at open faces since t = 0
  // Fluid particles put back on a wall or obstacle face since t = 0 (Model::put_back_on_face),
  // once per particle and step.
  int64_t wall_contacts = 0;
  double wall_seconds = 0;  // of this step
  StageTimes stages;
  // What set dt (choose_time_step(), time_step.h): the adaptive rule's acoustic and force bounds
  // (s, 0 where not a bound), and the fluid particle behind dt_reason, by id (-1 if none: a fixed
  // step, the viscous bound, the cap, the caller's limit), with its position at the step's start.
  Real dt_acoustic = 0;
  Real dt_force = 0;
  int64_t dt_particle = -1;
  Vec3 dt_particle_position;

  // Its fields as sph.v1.Diagnostics names them (schema.h); the stage times are the engine's.
  template <class V>
  void visit(V& v) {
    v("step", &step);
    v("time", &time, {.unit = "s"});
    v("dt", &dt, {.unit = "s"});
    v("dt_reason", &dt_reason);
    v("max_speed", &max_speed, {.unit = "m/s"});
    v("max_density_error", &max_density_error);
    v("mean_density_error", &mean_density_error);
    v("kinetic_energy", &kinetic_energy, {.unit = "J"});
    v("num_fluid", &num_fluid);
    v("num_solid", &num_solid);
    v("step_wall_seconds", &wall_seconds, {.unit = "s"});
    v("num_removed", &num_removed);
    v("wall_contacts", &wall_contacts);
    v("dt_acoustic", &dt_acoustic, {.unit = "s"});
    v("dt_force", &dt_force, {.unit = "s"});
    v("dt_particle", &dt_particle);
    v("dt_particle_position", &dt_particle_position, {.unit = "m"});
  }
};

}  // namespace sph
