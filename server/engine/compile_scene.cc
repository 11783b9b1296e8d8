#include "server/engine/compile_scene.h"

#include "server/engine/candidate_test.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <string>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "server/engine/sampling.h"

namespace sph {
namespace {

bool finite(Real x) { return std::isfinite(x); }

// Collects the first error; later checks are skipped once one failed.
class Checker {
 public:
  explicit Checker(int dim) : dim_(dim) {}

  bool ok() const { return status_.ok(); }
  absl::Status status() const { return status_; }

  void fail(const std::string& field, const std::string& what) {
    if (status_.ok()) status_ = absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
  }
  void finite_value(const std::string& field, Real x) {
    if (!finite(x)) fail(field, absl::StrFormat("must be finite, got %g", x));
  }
  void positive(const std::string& field, Real x) {
    if (!(x > 0) || !finite(x)) fail(field, absl::StrFormat("must be > 0 and finite, got %g", x));
  }
  void non_negative(const std::string& field, Real x) {
    if (!(x >= 0) || !finite(x)) {
      fail(field, absl::StrFormat("must be >= 0 and finite, got %g", x));
    }
  }
  void in_range(const std::string& field, Real x, Real lo, Real hi) {
    if (!(x >= lo && x <= hi)) {
      fail(field, absl::StrFormat("must be in [%g, %g], got %g", lo, hi, x));
    }
  }
  void vec(const std::string& field, const Vec3& v) {
    for (int d = 0; d < 3; ++d)
      finite_value(absl::StrCat(field, ".", std::string(1, "xyz"[d])), v[d]);
    if (dim_ == 2 && v.z != 0) {
      fail(absl::StrCat(field, ".z"), absl::StrFormat("must be 0 in a 2D scene, got %g", v.z));
    }
  }
  void box(const std::string& field, const Box& b) {
    vec(field + ".lo", b.lo);
    vec(field + ".hi", b.hi);
    for (int d = 0; d < dim_ && ok(); ++d) {
      if (!(b.hi[d] > b.lo[d])) {
        fail(field, absl::StrFormat("hi.%c must be > lo.%c, got lo.%c = %g, hi.%c = %g", "xyz"[d],
                                    "xyz"[d], "xyz"[d], b.lo[d], "xyz"[d], b.hi[d]));
      }
    }
  }
  void inside(const std::string& field, const Box& b, const Box& domain) {
    for (int d = 0; d < dim_ && ok(); ++d) {
      if (b.lo[d] < domain.lo[d] || b.hi[d] > domain.hi[d]) {
        fail(field, absl::StrFormat("must lie inside the domain along %c: [%g, %g] is not inside "
                                    "[%g, %g]",
                                    "xyz"[d], b.lo[d], b.hi[d], domain.lo[d], domain.hi[d]));
      }
    }
  }

 private:
  int dim_;
  absl::Status status_;
};

Real block_spacing(const Scene& s, const FluidBlock& b) {
  return b.spacing > 0 ? b.spacing : s.particle_spacing;
}

Real max_fluid_spacing(const Scene& s) {
  Real m = 0;
  for (const auto& b : s.fluid_blocks) m = std::max(m, block_spacing(s, b));
  return m;
}

// Whole grid cells of size >= h along a periodic extent L (rounded so that L = 3h gives 3),
// saturated at INT_MAX (validation compares it before the grid-cell limit is checked; a
// scene fuzzer's L / h = 4.6e304 made the conversion undefined).
int periodic_cells(Real L, Real h) {
  const Real cells = std::floor(L / h + 1e-9);
  return cells < static_cast<Real>(std::numeric_limits<int>::max())
             ? static_cast<int>(cells)
             : std::numeric_limits<int>::max();
}

// "Up" for water-height probes: against gravity, or +y (2D) / +z (3D) without gravity.
Vec3 up_direction(const Scene& s) {
  const Real g =
      std::sqrt(s.gravity.x * s.gravity.x + s.gravity.y * s.gravity.y + s.gravity.z * s.gravity.z);
  if (!(g > 0)) return s.dimension == 2 ? Vec3{0, 1, 0} : Vec3{0, 0, 1};
  return {-s.gravity.x / g, -s.gravity.y / g, -s.gravity.z / g};
}

bool valid_probe_name(const std::string& name) {
  if (name.empty() || name.size() > kMaxProbeNameLength) return false;
  for (char ch : name) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '_' || ch == '.' || ch == '-';
    if (!ok) return false;
  }
  return true;
}

void validate_probes(const Scene& s, Checker* c) {
  if (s.probes.size() > kMaxProbes) {
    c->fail("probes", absl::StrFormat("at most %d probes, got %d", kMaxProbes, s.probes.size()));
  }
  if (s.probe_every_steps < 0) {
    c->fail("probe_every_steps",
            absl::StrFormat("must be >= 1 (0 means 1), got %d", s.probe_every_steps));
  }
  const int dim = s.dimension;
  std::map<std::string, size_t> seen;
  for (size_t i = 0; i < s.probes.size() && c->ok(); ++i) {
    const ProbeSpec& pr = s.probes[i];
    const std::string p = absl::StrCat("probes[", i, "]");
    if (!valid_probe_name(pr.name)) {
      c->fail(p + ".name",
              absl::StrFormat("must be 1-%d characters of [A-Za-z0-9_.-], got \"%s\"",
                              kMaxProbeNameLength, absl::CEscape(pr.name.substr(0, 80))));
      break;
    }
    if (auto [it, inserted] = seen.emplace(pr.name, i); !inserted) {
      c->fail(p + ".name",
              absl::StrFormat("\"%s\" is already the name of probes[%d]", pr.name, it->second));
      break;
    }
    switch (pr.kind) {
      case ProbeKind::kPressure:
      case ProbeKind::kWaterHeight:
        c->vec(p + ".point", pr.point);
        for (int d = 0; d < dim && c->ok(); ++d) {
          if (pr.point[d] < s.domain.lo[d] || pr.point[d] > s.domain.hi[d]) {
            c->fail(p + ".point",
                    absl::StrFormat("must lie inside the domain: %c = %g is outside [%g, %g]",
                                    "xyz"[d], pr.point[d], s.domain.lo[d], s.domain.hi[d]));
          }
        }
        if (pr.kind == ProbeKind::kWaterHeight) {
          const Vec3 up = up_direction(s);
          for (int d = 0; d < dim && c->ok(); ++d) {
            if (s.periodic[d] && std::abs(up[d]) > 1e-12) {
              c->fail(p + ".kind",
                      absl::StrFormat("WATER_HEIGHT measures along \"up\" (against gravity), "
                                      "which must not run along the periodic axis %c",
                                      "xyz"[d]));
            }
          }
        }
        break;
      case ProbeKind::kFront:
        c->vec(p + ".direction", pr.direction);
        if (c->ok() && pr.direction.x == 0 && pr.direction.y == 0 && pr.direction.z == 0) {
          c->fail(p + ".direction", "must be non-zero");
        }
        break;
      case ProbeKind::kKineticEnergy:
      case ProbeKind::kMaxDensityError:
      case ProbeKind::kMeanDensityError:
        break;
      default:
        c->fail(p + ".kind",
                "must be set: PRESSURE, WATER_HEIGHT, FRONT, KINETIC_ENERGY, MAX_DENSITY_ERROR "
                "or MEAN_DENSITY_ERROR");
    }
  }
}

// Cell coordinate of x along axis d, without clamping to the grid.
// Saturates far outside the grid (the callers clamp to it) and gives 0 for NaN, so that no
// conversion is undefined.
template <int Dim>
int raw_cell(const GridGeometry<Dim>& g, Real x, int d) {
  const Real c = std::floor((x - g.origin[d]) * g.inv_cell_size[d]);
  if (std::isnan(c)) return 0;
  constexpr Real kFar = 1 << 30;
  return static_cast<int>(std::clamp(c, -kFar, kFar));
}

// The compiled probes of a validated scene; needs the model's grid, domain and gravity.
template <int Dim>
ProbeSet<Dim> compile_probes(const Scene& s, const Model<Dim>& m) {
  constexpr int kSlack = 2;  // cells past the support (see CompiledProbe::cell_lo)
  ProbeSet<Dim> set;
  set.every_steps = s.probe_every_steps > 0 ? s.probe_every_steps : 1;
  const GridGeometry<Dim>& g = m.grid;
  const auto clamp_cells = [&](CompiledProbe<Dim>* c) {
    for (int d = 0; d < Dim; ++d) {
      if (g.periodic[d]) continue;
      c->cell_lo[d] = std::max(c->cell_lo[d], 0);
      c->cell_hi[d] = std::min(c->cell_hi[d], g.counts[d] - 1);
    }
  };
  for (const ProbeSpec& pr : s.probes) {
    CompiledProbe<Dim> c;
    c.kind = pr.kind;
    c.point = to_vec<Dim>(pr.point);
    switch (pr.kind) {
      case ProbeKind::kPressure:
        for (int d = 0; d < Dim; ++d) {
          const int cell = raw_cell(g, c.point[d], d);
          c.cell_lo[d] = cell - kSlack;
          c.cell_hi[d] = cell + kSlack;
        }
        clamp_cells(&c);
        break;
      case ProbeKind::kWaterHeight: {
        c.axis = to_vec<Dim>(up_direction(s));
        // Clip the line point + t axis to the domain box (slab method).
        Real t_lo = -std::numeric_limits<Real>::infinity();
        Real t_hi = std::numeric_limits<Real>::infinity();
        for (int d = 0; d < Dim; ++d) {
          if (std::abs(c.axis[d]) < 1e-12) continue;
          const Real a = (m.domain_lo[d] - c.point[d]) / c.axis[d];
          const Real b = (m.domain_hi[d] - c.point[d]) / c.axis[d];
          t_lo = std::max(t_lo, std::min(a, b));
          t_hi = std::min(t_hi, std::max(a, b));
        }
        const Real s0 = c.point.dot(c.axis);
        c.s_lo = s0 + t_lo;
        c.s_hi = s0 + t_hi;
        const Vec<Dim> lo = c.point + t_lo * c.axis, hi = c.point + t_hi * c.axis;
        for (int d = 0; d < Dim; ++d) {
          c.cell_lo[d] = raw_cell(g, std::min(lo[d], hi[d]), d) - kSlack;
          c.cell_hi[d] = raw_cell(g, std::max(lo[d], hi[d]), d) + kSlack;
        }
        clamp_cells(&c);
        break;
      }
      case ProbeKind::kFront:
        c.axis = to_vec<Dim>(pr.direction).normalized();
        break;
      default:
        break;
    }
    set.names.push_back(pr.name);
    set.probes.push_back(c);
  }
  return set;
}

int solid_layers(const Scene& s, Real h) {
  if (s.boundary.layers > 0) return s.boundary.layers;
  // Akinci's weights stand in for the missing layers themselves: one layer is the method.
  if (s.boundary.solid_model == SolidModel::kAkinci) return 1;
  return static_cast<int>(std::ceil(h / s.particle_spacing - 1e-9));
}

}  // namespace

absl::Status validate_scene(const Scene& s, const CompileOptions& options, SceneSize* size) {
  if (s.dimension != 2 && s.dimension != 3) {
    return absl::InvalidArgumentError(
        absl::StrFormat("dimension: must be 2 or 3, got %d", s.dimension));
  }
  const int dim = s.dimension;
  Checker c(dim);
  c.box("domain", s.domain);
  c.positive("particle_spacing", s.particle_spacing);
  c.in_range("support_factor", s.support_factor, 1.2, 4.0);
  c.vec("gravity", s.gravity);
  // Bounded so that |g| (the water-height probes' "up", the force time-step criterion) is finite.
  for (int d = 0; d < 3; ++d) {
    if (c.ok() && std::abs(s.gravity[d]) > kMaxGravity) {
      c.fail(absl::StrCat("gravity.", std::string(1, "xyz"[d])),
             absl::StrFormat("must be within +-%g m/s^2, got %g", kMaxGravity, s.gravity[d]));
    }
  }
  c.non_negative("gravity_ramp_time", s.gravity_ramp_time);
  if (dim == 2 && s.periodic[2]) c.fail("periodic[2]", "must be false in a 2D scene");

  // Fluid parameters.
  const FluidParams& f = s.fluid;
  // SI units (kg/m^3, in 2D kg/m^2): gases about 1, water 1000, mercury 13 534. The bound keeps
  // rho^2, m rho and the pressures finite (a rest density of 1e245 made rho0^2 overflow).
  c.in_range("fluid.rest_density", f.rest_density, kMinRestDensity, kMaxRestDensity);
  if (f.eos == EosKind::kTait) {
    c.in_range("fluid.gamma", f.gamma, 1, 10);
    c.non_negative("fluid.tait_stiffness", f.tait_stiffness);
    c.non_negative("fluid.sound_speed", f.sound_speed);
    if (c.ok() && f.tait_stiffness > 0 && f.sound_speed > 0) {
      c.fail("fluid.sound_speed", "give either sound_speed or tait_stiffness, not both");
    }
    if (c.ok() && !(f.tait_stiffness > 0) && !(f.sound_speed > 0)) {
      c.fail("fluid.sound_speed",
             "the Tait equation of state needs sound_speed > 0 or "
             "tait_stiffness > 0");
    }
    if (c.ok() && f.linear_stiffness != 0) {
      c.fail("fluid.linear_stiffness", "is only used with the linear equation of state");
    }
  } else if (f.eos == EosKind::kLinear) {
    c.positive("fluid.linear_stiffness", f.linear_stiffness);
    if (c.ok() && (f.tait_stiffness != 0 || f.sound_speed != 0)) {
      c.fail(f.tait_stiffness != 0 ? "fluid.tait_stiffness" : "fluid.sound_speed",
             "is only used with the Tait equation of state (the linear one has c0 = sqrt(k))");
    }
  } else {
    c.fail("fluid.eos", "unknown equation of state");
  }
  // The sound speed the EOS implies (c0 = sqrt(gamma B / rho0), or sqrt(k)), and the stiffness
  // the sound speed implies, must stay finite and physical.
  if (c.ok()) {
    std::string field;
    double c0 = 0, stiffness = 0;
    if (f.eos == EosKind::kLinear) {
      field = "fluid.linear_stiffness";
      stiffness = f.linear_stiffness;
      c0 = std::sqrt(f.linear_stiffness);
    } else if (f.tait_stiffness > 0) {
      field = "fluid.tait_stiffness";
      stiffness = f.tait_stiffness;
      c0 = std::sqrt(f.gamma * f.tait_stiffness / f.rest_density);
    } else {
      field = "fluid.sound_speed";
      c0 = f.sound_speed;
      stiffness = f.rest_density * f.sound_speed * f.sound_speed / f.gamma;
    }
    if (!(c0 <= kMaxSoundSpeed) || !finite(stiffness)) {
      c.fail(field, absl::StrFormat("gives a speed of sound of %g m/s (stiffness %g Pa); at most "
                                    "%g m/s",
                                    c0, stiffness, kMaxSoundSpeed));
    }
  }
  switch (f.viscosity) {
    case ViscosityKind::kNone:
      if (c.ok() && (f.kinematic_viscosity != 0 || f.alpha != 0 || f.beta != 0)) {
        c.fail(f.kinematic_viscosity != 0 ? "fluid.kinematic_viscosity"
                                          : (f.alpha != 0 ? "fluid.alpha" : "fluid.beta"),
               "is set but fluid.viscosity is NONE");
      }
      break;
    case ViscosityKind::kLaminar:
      c.positive("fluid.kinematic_viscosity", f.kinematic_viscosity);
      if (c.ok() && (f.alpha != 0 || f.beta != 0)) {
        c.fail(f.alpha != 0 ? "fluid.alpha" : "fluid.beta",
               "is only used with ARTIFICIAL viscosity");
      }
      break;
    case ViscosityKind::kArtificial:
      c.in_range("fluid.alpha", f.alpha, 0, 10);
      c.in_range("fluid.beta", f.beta, 0, 10);
      if (c.ok() && f.alpha == 0 && f.beta == 0) {
        c.fail("fluid.alpha", "ARTIFICIAL viscosity needs alpha > 0 or beta > 0");
      }
      if (c.ok() && f.kinematic_viscosity != 0) {
        c.fail("fluid.kinematic_viscosity", "is only used with LAMINAR viscosity");
      }
      break;
    default:
      c.fail("fluid.viscosity", "unknown viscosity kind");
  }

  if (f.density != DensityMethod::kSummation && f.density != DensityMethod::kContinuity) {
    c.fail("fluid.density", "unknown density method");
  }
  c.in_range("fluid.density_diffusion", f.density_diffusion, 0, 1);
  c.in_range("fluid.particle_shifting", f.particle_shifting, 0, 10);
  if (c.ok() && f.density_diffusion > 0 && f.density != DensityMethod::kContinuity) {
    c.fail("fluid.density_diffusion",
           "diffuses the continuity equation's density; it needs fluid.density = CONTINUITY");
  }

  // Time stepping.
  const TimeStepParams& t = s.time_step;
  if (t.mode == TimeStepMode::kFixed) {
    c.positive("time_step.dt", t.dt);
  } else if (t.mode == TimeStepMode::kAdaptive) {
    c.non_negative("time_step.dt", t.dt);
  } else {
    c.fail("time_step.mode", "unknown time-step mode");
  }
  c.in_range("time_step.cfl", t.cfl, 1e-6, 1);
  c.in_range("time_step.force_factor", t.force_factor, 1e-6, 1);
  c.in_range("time_step.viscous_factor", t.viscous_factor, 1e-6, 1);
  c.non_negative("time_step.dt_min", t.dt_min);
  if (c.ok() && t.dt > 0 && t.dt_min > 0 && t.dt < t.dt_min) {
    c.fail("time_step.dt_min",
           absl::StrFormat("must not exceed time_step.dt (%g), got %g", t.dt, t.dt_min));
  }

  // Boundaries and monitor.
  const BoundaryParams& b = s.boundary;
  if (b.walls != WallKind::kReflect && b.walls != WallKind::kSolidParticles) {
    c.fail("boundary.walls", "unknown wall kind");
  }
  if (b.solid_model != SolidModel::kRestDensity && b.solid_model != SolidModel::kAkinci) {
    c.fail("boundary.solid_model", "unknown solid model");
  }
  c.in_range("boundary.layers", b.layers, 0, 16);
  c.in_range("boundary.reflect_damping", b.reflect_damping, 0, 1);
  if (c.ok() && b.no_slip && f.viscosity == ViscosityKind::kNone) {
    c.fail("boundary.no_slip", "needs a viscosity term (fluid.viscosity is NONE)");
  }
  c.in_range("monitor.max_compression", s.monitor.max_compression, 1e-6, 100);
  if (!c.ok()) return c.status();

  // Geometry of blocks and obstacles. Their counts are bounded because sampling checks every
  // fluid particle against every obstacle.
  if (s.fluid_blocks.empty()) c.fail("fluid_blocks", "a scene needs at least one fluid block");
  if (s.fluid_blocks.size() > kMaxFluidBlocks) {
    c.fail("fluid_blocks",
           absl::StrFormat("at most %d blocks, got %d", kMaxFluidBlocks, s.fluid_blocks.size()));
  }
  if (s.obstacles.size() > kMaxObstacles) {
    c.fail("obstacles",
           absl::StrFormat("at most %d obstacles, got %d", kMaxObstacles, s.obstacles.size()));
  }
  for (size_t i = 0; i < s.fluid_blocks.size() && c.ok(); ++i) {
    const FluidBlock& fb = s.fluid_blocks[i];
    const std::string p = absl::StrCat("fluid_blocks[", i, "]");
    c.non_negative(p + ".spacing", fb.spacing);
    c.vec(p + ".velocity", fb.velocity);
    for (int k = 0; k < 9 && c.ok(); ++k) {
      c.finite_value(absl::StrCat(p, ".velocity_gradient[", k, "]"), fb.velocity_gradient[k]);
      if (dim == 2 && (k % 3 == 2 || k / 3 == 2) && fb.velocity_gradient[k] != 0) {
        c.fail(absl::StrCat(p, ".velocity_gradient[", k, "]"), "must be 0 in a 2D scene");
      }
    }
    if (c.ok() && fb.hydrostatic && s.gravity_ramp_time > 0) {
      c.fail(p + ".hydrostatic",
             "a hydrostatic start assumes full gravity from t = 0; it "
             "cannot go with gravity_ramp_time > 0");
    }
    c.finite_value(p + ".taylor_green_speed", fb.taylor_green_speed);
    c.non_negative(p + ".taylor_green_wavelength", fb.taylor_green_wavelength);
    if (fb.shape == FluidShape::kBox) {
      c.box(p + ".box", fb.box);
      c.inside(p + ".box", fb.box, s.domain);
    } else if (fb.shape == FluidShape::kSphere) {
      c.vec(p + ".center", fb.center);
      c.positive(p + ".radius", fb.radius);
      Box bb;
      for (int d = 0; d < 3; ++d) {
        bb.lo[d] = d < dim ? fb.center[d] - fb.radius : 0;
        bb.hi[d] = d < dim ? fb.center[d] + fb.radius : 0;
      }
      if (c.ok()) c.inside(p + ".radius", bb, s.domain);
    } else {
      c.fail(p + ".shape", "unknown shape");
    }
    const Real dx = block_spacing(s, fb);
    if (c.ok() && dx > s.particle_spacing * 4.0 + 1e-12) {
      c.fail(p + ".spacing", absl::StrFormat("must be at most 4 x particle_spacing (%g), got %g",
                                             s.particle_spacing, dx));
    }
    if (c.ok() && dx < s.particle_spacing / 4.0 - 1e-12) {
      c.fail(p + ".spacing", absl::StrFormat("must be at least particle_spacing / 4 (%g), got %g",
                                             s.particle_spacing / 4.0, dx));
    }
  }
  for (size_t i = 0; i < s.obstacles.size() && c.ok(); ++i) {
    const std::string p = absl::StrCat("obstacles[", i, "].box");
    c.box(p, s.obstacles[i].box);
    c.inside(p, s.obstacles[i].box, s.domain);
  }
  if (c.ok()) validate_probes(s, &c);
  if (!c.ok()) return c.status();

  // Periodic axes: the wrapped grid needs 3 cells, and the solid lattice must close up.
  const Real h = s.support_factor * max_fluid_spacing(s);
  for (int d = 0; d < dim && c.ok(); ++d) {
    const Real L = s.domain.hi[d] - s.domain.lo[d];
    if (!s.periodic[d]) {
      if (L < s.particle_spacing) {
        c.fail("domain", absl::StrFormat("extent along %c (%g) is smaller than particle_spacing",
                                         "xyz"[d], L));
      }
      continue;
    }
    if (periodic_cells(L, h) < 3) {
      c.fail("domain", absl::StrFormat("a periodic axis needs an extent of at least 3 support "
                                       "radii (%g) along %c, got %g",
                                       3 * h, "xyz"[d], L));
    }
    const Real n = L / s.particle_spacing;
    if (c.ok() && std::abs(n - std::round(n)) > 1e-6 * n) {
      c.fail("particle_spacing", absl::StrFormat("must divide the periodic extent along %c "
                                                 "(%g) into whole particles, got %g",
                                                 "xyz"[d], L, s.particle_spacing));
    }
  }
  if (!c.ok()) return c.status();

  // Sizes, estimated before sampling so a huge scene is refused cheaply.
  const int layers = solid_layers(s, h);
  double cells = 1, fluid = 0, outer = 1, inner = 1;
  for (int d = 0; d < dim; ++d) {
    const Real L = s.domain.hi[d] - s.domain.lo[d];
    const Real margin = s.periodic[d] ? 0 : layers * s.particle_spacing + h;
    cells *= std::ceil((L + 2 * margin) / h);
    const Real pad =
        (s.periodic[d] || s.boundary.walls == WallKind::kReflect) ? 0 : layers * s.particle_spacing;
    outer *= (L + 2 * pad) / s.particle_spacing;
    inner *= L / s.particle_spacing;
  }
  for (const auto& fb : s.fluid_blocks) {
    double vol = 1;
    const Real dx = block_spacing(s, fb);
    for (int d = 0; d < dim; ++d) {
      vol *= fb.shape == FluidShape::kBox ? (fb.box.hi[d] - fb.box.lo[d]) / dx
                                          : 2 * fb.radius / dx + 1;
    }
    fluid += vol;
  }
  double solids = outer - inner;
  for (const auto& ob : s.obstacles) {
    double vol = 1;
    for (int d = 0; d < dim; ++d) vol *= (ob.box.hi[d] - ob.box.lo[d]) / s.particle_spacing + 1;
    solids += vol;
  }
  if (size) *size = SceneSize{fluid, solids, cells};
  if (cells > static_cast<double>(options.max_grid_cells)) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "domain: needs %.3g grid cells at support radius %g m, over the limit max_grid_cells "
        "(%d)",
        cells, h, options.max_grid_cells));
  }
  if (fluid + solids > static_cast<double>(options.max_particles)) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "fluid_blocks: the scene needs about %.3g particles (%.3g fluid, %.3g solid), over the "
        "limit max_particles (%d)",
        fluid + solids, fluid, solids, options.max_particles));
  }
  return absl::OkStatus();
}

template <int Dim>
absl::StatusOr<ModelPtr<Dim>> compile_scene_as(const Scene& s, const CompileOptions& options) {
  if (s.dimension != Dim) {
    return absl::InvalidArgumentError(
        absl::StrFormat("dimension: expected %d, got %d", Dim, s.dimension));
  }
  if (absl::Status st = validate_scene(s, options); !st.ok()) return st;

  auto model = std::make_shared<Model<Dim>>();
  Model<Dim>& m = *model;
  m.scene = s;
  m.domain_lo = to_vec<Dim>(s.domain.lo);
  m.domain_hi = to_vec<Dim>(s.domain.hi);
  for (int d = 0; d < Dim; ++d) m.periodic[d] = s.periodic[d];
  m.spacing = max_fluid_spacing(s);
  m.h = s.support_factor * m.spacing;
  m.smoothing_length = 0.5 * m.h;
  m.rho0 = s.fluid.rest_density;
  m.gravity = to_vec<Dim>(s.gravity);
  m.gravity_ramp_time = s.gravity_ramp_time;
  m.reflect_damping = s.boundary.reflect_damping;
  m.time_step = s.time_step;
  m.max_compression = s.monitor.max_compression;

  if (s.kernel == KernelKind::kWendlandC2) {
    m.kernel = WendlandC2<Dim>(m.h);
  } else {
    m.kernel = CubicSpline<Dim>(m.h);
  }

  const FluidParams& f = s.fluid;
  if (f.eos == EosKind::kTait) {
    TaitEos e{m.rho0, f.tait_stiffness, f.gamma, f.clamp_negative_pressure};
    if (e.B == 0) e.B = m.rho0 * f.sound_speed * f.sound_speed / f.gamma;
    m.eos = e;
  } else {
    m.eos = LinearEos{m.rho0, f.linear_stiffness, f.clamp_negative_pressure};
  }
  m.c0 = sound_speed(m.eos);

  const Real eps_h2 = 0.01 * m.smoothing_length * m.smoothing_length;
  switch (f.viscosity) {
    case ViscosityKind::kNone:
      m.viscosity = NoViscosity{};
      break;
    case ViscosityKind::kLaminar:
      m.viscosity = LaminarViscosity{f.kinematic_viscosity, eps_h2};
      break;
    case ViscosityKind::kArtificial:
      m.viscosity = ArtificialViscosity{f.alpha, f.beta, m.c0, m.smoothing_length, eps_h2};
      break;
  }

  // Grid: cell size h along wall axes (with room for the solid layers), the domain length
  // split into whole cells along periodic axes.
  const int layers = solid_layers(s, m.h);
  GridGeometry<Dim>& g = m.grid;
  for (int d = 0; d < Dim; ++d) {
    const Real L = m.domain_hi[d] - m.domain_lo[d];
    g.periodic[d] = m.periodic[d];
    if (m.periodic[d]) {
      g.counts[d] = periodic_cells(L, m.h);
      g.cell_size[d] = L / g.counts[d];
      g.origin[d] = m.domain_lo[d];
      g.period[d] = L;
    } else {
      const Real margin = layers * s.particle_spacing + m.h;
      g.origin[d] = m.domain_lo[d] - margin;
      g.cell_size[d] = m.h;
      g.counts[d] = static_cast<int>(std::ceil((L + 2 * margin) / m.h));
    }
    g.inv_cell_size[d] = 1 / g.cell_size[d];
  }

  // Fluid particles.
  Real min_spacing = m.spacing;
  RealArray p_init;  // per rest density, m^2/s^2
  for (size_t i = 0; i < s.fluid_blocks.size(); ++i) {
    const FluidBlock& fb = s.fluid_blocks[i];
    const Real dx = block_spacing(s, fb);
    min_spacing = std::min(min_spacing, dx);
    const size_t before = m.x0.size();
    const Real mass = lattice_mass(m.kernel, dx, m.rho0);
    sample_fluid_block<Dim>(fb, dx, mass, s.obstacles, &m.x0, &m.v0, &m.m0, &p_init);
    if (fb.hydrostatic) {
      apply_hydrostatic_masses<Dim>(fb, m.gravity, m.eos, m.rho0, before, m.x0, &m.m0);
    }
    if (f.density == DensityMethod::kContinuity) {
      // The integrated density starts where the summation would settle: rho0 scaled like the
      // mass (the hydrostatic start), at the block's own initial pressure (Taylor-Green).
      for (size_t k = before; k < m.x0.size(); ++k) {
        const Real scaled = m.rho0 * m.m0[k] / mass;
        m.rho_init.push_back(scaled * density_at_pressure(m.eos, m.rho0 * p_init[k]) / m.rho0);
      }
    }
    if (m.x0.size() == before) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "fluid_blocks[%d]: holds no particle at spacing %g (too small, or inside obstacles)", i,
          dx));
    }
  }
  // What the checks above cannot bound on their own (spacing, density and the block's initial
  // pressure together): every mass and initial density must be finite and > 0.
  for (size_t k = 0; k < m.x0.size(); ++k) {
    const Real rho = m.rho_init.empty() ? m.rho0 : m.rho_init[k];
    if (!(m.m0[k] > 0 && std::isfinite(m.m0[k]) && rho > 0 && std::isfinite(rho))) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "fluid.rest_density: %g with particle_spacing %g gives particle %d a mass of %g kg and "
          "an initial density of %g; both must be finite and > 0",
          m.rho0, s.particle_spacing, k, m.m0[k], rho));
    }
  }
  m.mass_min = *std::min_element(m.m0.begin(), m.m0.end());
  m.mass_max = *std::max_element(m.m0.begin(), m.m0.end());
  m.wall_padding = 0.5 * min_spacing;
  m.domain_tolerance =
      s.boundary.walls == WallKind::kSolidParticles ? (layers - 0.5) * s.particle_spacing : 0;

  // Solid particles: wall layers and obstacle shells.
  VecArray<Dim> solid_x;
  if (s.boundary.walls == WallKind::kSolidParticles) {
    sample_wall_layers<Dim>(m.domain_lo, m.domain_hi, m.periodic, s.particle_spacing, layers,
                            &solid_x);
  }
  for (const auto& ob : s.obstacles) {
    sample_box_shell<Dim>(to_vec<Dim>(ob.box.lo), to_vec<Dim>(ob.box.hi), s.particle_spacing,
                          layers, &solid_x);
  }
  if (!solid_x.empty()) {
    std::vector<uint32_t> order, scratch;
    sort_by_cell(g, solid_x, &order, &scratch, &m.solids.cells);
    m.solids.x.resize(solid_x.size());
    for (size_t k = 0; k < order.size(); ++k) m.solids.x[k] = solid_x[order[k]];
    split_axes_f(m.solids.x, g.origin, kAxisPadding, &m.solids.x_axes);
    m.solids.psi.assign(m.solids.size(), lattice_mass(m.kernel, s.particle_spacing, m.rho0));
    if (s.boundary.solid_model == SolidModel::kAkinci) {
      compute_akinci_weights<Dim>(m.kernel, g, m.rho0, &m.solids);
    }
  }

  // Terms.
  m.terms.viscosity = f.viscosity;
  m.terms.solids = m.solids.size() > 0;
  m.terms.solid_no_slip = m.terms.solids && s.boundary.no_slip;
  m.terms.reflect_walls = s.boundary.walls == WallKind::kReflect;
  for (int d = 0; d < Dim; ++d) m.terms.periodic |= m.periodic[d];
  m.terms.gravity = m.gravity.squaredNorm() > 0;
  m.terms.continuity = f.density == DensityMethod::kContinuity;
  m.terms.density_diffusion = m.terms.continuity && f.density_diffusion > 0;
  // delta-SPH: D_i = 2 delta l c0 sum_j V_j (rho_ji - rho_ji^H) (x_ij . grad W_ij) / |x_ij|^2,
  // rho_ji^H = rho0 g . x_ji / c0^2 the hydrostatic part of the density difference.
  m.diffusion_coef = 2 * f.density_diffusion * m.smoothing_length * m.c0;
  m.hydrostatic_density_gradient = m.gravity * (m.rho0 / (m.c0 * m.c0));
  m.terms.shifting = f.particle_shifting > 0;
  m.shifting_coef = f.particle_shifting * m.smoothing_length;
  m.shifting_inv_w_dx = std::visit([&](const auto& W) { return 1 / W.W(m.spacing); }, m.kernel);
  if (m.terms.reflect_walls) {
    bool any_wall = false;
    for (int d = 0; d < Dim; ++d) any_wall |= !m.periodic[d];
    m.terms.reflect_walls = any_wall;
  }

  m.probes = compile_probes(s, m);
  m.terms.probes = !m.probes.empty();

  // Time-step facts.
  m.signal_speed = m.c0;
  if (const auto* av = std::get_if<ArtificialViscosity>(&m.viscosity)) {
    m.signal_speed *= 1 + 0.6 * av->alpha;
  }
  Real dt0 = s.time_step.cfl * m.smoothing_length / m.signal_speed;
  if (f.viscosity == ViscosityKind::kLaminar) {
    dt0 = std::min(dt0, s.time_step.viscous_factor * m.smoothing_length * m.smoothing_length /
                            f.kinematic_viscosity);
  }
  if (s.time_step.mode == TimeStepMode::kFixed) {
    m.dt_initial = s.time_step.dt;
  } else {
    m.dt_initial = s.time_step.dt > 0 ? std::min(dt0, s.time_step.dt) : dt0;
  }
  m.dt_floor = s.time_step.dt_min > 0 ? s.time_step.dt_min : 1e-3 * dt0;
  return ModelPtr<Dim>(std::move(model));
}

absl::StatusOr<AnyModel> compile_scene(const Scene& scene, const CompileOptions& options) {
  if (scene.dimension != 2 && scene.dimension != 3) return validate_scene(scene, options);
  if (scene.dimension == 3) {
    auto m = compile_scene_as<3>(scene, options);
    if (!m.ok()) return m.status();
    return AnyModel(*std::move(m));
  }
  auto m = compile_scene_as<2>(scene, options);
  if (!m.ok()) return m.status();
  return AnyModel(*std::move(m));
}

template absl::StatusOr<ModelPtr<2>> compile_scene_as<2>(const Scene&, const CompileOptions&);
template absl::StatusOr<ModelPtr<3>> compile_scene_as<3>(const Scene&, const CompileOptions&);

}  // namespace sph
