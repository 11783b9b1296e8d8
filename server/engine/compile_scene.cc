#include "server/engine/compile_scene.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <string>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "server/engine/bodies.h"
#include "server/engine/candidate_test.h"
#include "server/engine/check.h"
#include "server/engine/sampling.h"
#include "server/engine/validate.h"

namespace sph {
namespace {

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

// The faces of the domain that are walls: not periodic, not open. [axis][0 lower, 1 upper].
template <int Dim>
std::array<std::array<bool, 2>, Dim> wall_faces(const Scene& s) {
  std::array<std::array<bool, 2>, Dim> w{};
  for (int d = 0; d < Dim; ++d) {
    w[d] = {!s.periodic[d] && !s.open_faces[2 * d], !s.periodic[d] && !s.open_faces[2 * d + 1]};
  }
  return w;
}

// A solid face a wall-pressure sensor may sit on: a wall (a non-periodic face of the domain) or
// a face of an obstacle box.
struct SolidFace {
  int axis = 0;      // the face is normal to this axis
  Real normal = 1;   // +1 or -1: the direction of the fluid side along `axis`
  Real at = 0;       // the face's coordinate along `axis`, m
  Vec3 lo, hi;       // the face's extent along the other axes, m
  std::string what;  // "the wall y = 0", "obstacles[2]'s face x = 0.82"
};

// The solid faces within `tol` of `p` (p inside their extent along the other axes) that are
// nearest to it: one, or several equally near (an edge or a corner).
std::vector<SolidFace> faces_at(const Scene& s, const Vec3& p, Real tol) {
  const int dim = s.dimension;
  std::vector<SolidFace> out;
  const auto add = [&](const SolidFace& f) {
    if (std::abs(p[f.axis] - f.at) > tol) return;
    for (int d = 0; d < dim; ++d) {
      if (d != f.axis && (p[d] < f.lo[d] || p[d] > f.hi[d])) return;
    }
    out.push_back(f);
  };
  for (int d = 0; d < dim; ++d) {
    if (s.periodic[d]) continue;
    for (int side = 0; side < 2; ++side) {
      if (s.open_faces[2 * d + side]) continue;
      const Real at = side == 0 ? s.domain.lo[d] : s.domain.hi[d];
      add({.axis = d,
           .normal = side == 0 ? Real(1) : Real(-1),
           .at = at,
           .lo = s.domain.lo,
           .hi = s.domain.hi,
           .what = absl::StrFormat("the wall %c = %g", "xyz"[d], at)});
    }
  }
  for (size_t k = 0; k < s.obstacles.size(); ++k) {
    const Box& b = s.obstacles[k].box;
    for (int d = 0; d < dim; ++d) {
      for (int side = 0; side < 2; ++side) {
        const Real at = side == 0 ? b.lo[d] : b.hi[d];
        add({.axis = d,
             .normal = side == 0 ? Real(-1) : Real(1),
             .at = at,
             .lo = b.lo,
             .hi = b.hi,
             .what = absl::StrFormat("obstacles[%d]'s face %c = %g", k, "xyz"[d], at)});
      }
    }
  }
  Real nearest = std::numeric_limits<Real>::infinity();
  for (const SolidFace& f : out) nearest = std::min(nearest, std::abs(p[f.axis] - f.at));
  std::erase_if(out, [&](const SolidFace& f) {
    return std::abs(p[f.axis] - f.at) > nearest + 1e-9 * std::max<Real>(1, std::abs(f.at));
  });
  return out;
}

// Most sensing points along a disc's radius: a disc wider than 128 pitches is sampled at
// r / 64 (at most 129 points across, 13 000 in 3D), so no diameter or spacing makes it huge.
constexpr int kMaxSensorPointsPerRadius = 64;

// The sensing points of a wall-pressure disc of diameter `diameter` centred at `centre` on `f`
// (a segment along the face's tangent in 2D), at a pitch of at most `pitch` (or r / 64 for a
// wide disc); the centre alone for diameter 0.
std::vector<Vec3> sensor_points(int dim, const SolidFace& f, const Vec3& centre, Real diameter,
                                Real pitch) {
  const Real r = 0.5 * diameter;
  const Real per_radius = r > 0 ? std::ceil(r / pitch) : 0;
  const int n = std::isfinite(per_radius)
                    ? static_cast<int>(std::min<Real>(per_radius, kMaxSensorPointsPerRadius))
                    : kMaxSensorPointsPerRadius;
  const Real step = n > 0 ? r / n : 0;
  int tangents[2] = {-1, -1}, nt = 0;
  for (int d = 0; d < dim; ++d) {
    if (d != f.axis) tangents[nt++] = d;
  }
  std::vector<Vec3> pts;
  for (int a = -n; a <= n; ++a) {
    for (int b = (nt == 2 ? -n : 0); b <= (nt == 2 ? n : 0); ++b) {
      const Real u = a * step, v = b * step;
      if (u * u + v * v > r * r * (1 + 1e-12)) continue;
      Vec3 q = centre;
      q[tangents[0]] += u;
      if (nt == 2) q[tangents[1]] += v;
      pts.push_back(q);
    }
  }
  return pts;
}

// Probe rules beyond each probe's own fields: valid, unique names, points inside the domain, and
// a water-height line that does not run along a periodic axis.
void validate_probes(const Scene& s, Checker* c) {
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
    if (const auto* k = std::get_if<WallPressureProbe>(&pr.kind)) {
      const std::string field = p + ".kind.wall_pressure.point";
      const Real tol = 0.5 * s.particle_spacing;
      const std::vector<SolidFace> faces = faces_at(s, k->point, tol);
      const auto pt = [&](const Vec3& q) {
        return dim == 2 ? absl::StrFormat("(%g, %g)", q.x, q.y)
                        : absl::StrFormat("(%g, %g, %g)", q.x, q.y, q.z);
      };
      if (faces.empty()) {
        c->fail(field, absl::StrFormat("%s must lie on a wall or an obstacle face (within half a "
                                       "particle spacing, %g m)",
                                       pt(k->point), tol));
        break;
      }
      if (faces.size() > 1) {
        c->fail(field, absl::StrFormat("%s is as near to %d faces (%s and %s): a sensor needs "
                                       "one face, nearer than the others",
                                       pt(k->point), faces.size(), faces[0].what, faces[1].what));
        break;
      }
      Vec3 centre = k->point;
      centre[faces[0].axis] = faces[0].at;
      for (const Vec3& q : sensor_points(dim, faces[0], centre, k->diameter, s.particle_spacing)) {
        for (int d = 0; d < dim; ++d) {
          if (d != faces[0].axis && (q[d] < faces[0].lo[d] || q[d] > faces[0].hi[d])) {
            c->fail(p + ".kind.wall_pressure.diameter",
                    absl::StrFormat("the disc of diameter %g m about %s runs off %s along %c",
                                    k->diameter, pt(centre), faces[0].what, "xyz"[d]));
            break;
          }
        }
        if (!c->ok()) break;
      }
      continue;
    }
    const Vec3* point = nullptr;
    if (const auto* k = std::get_if<PressureProbe>(&pr.kind)) point = &k->point;
    if (const auto* k = std::get_if<WaterHeightProbe>(&pr.kind)) point = &k->point;
    if (point == nullptr) continue;
    const std::string field = schema::cat(p, ".kind.", schema::choice_name(pr.kind), ".point");
    for (int d = 0; d < dim && c->ok(); ++d) {
      if ((*point)[d] < s.domain.lo[d] || (*point)[d] > s.domain.hi[d]) {
        c->fail(field, absl::StrFormat("must lie inside the domain: %c = %g is outside [%g, %g]",
                                       "xyz"[d], (*point)[d], s.domain.lo[d], s.domain.hi[d]));
      }
    }
    if (std::holds_alternative<WaterHeightProbe>(pr.kind)) {
      const Vec3 up = up_direction(s);
      for (int d = 0; d < dim && c->ok(); ++d) {
        if (s.periodic[d] && std::abs(up[d]) > 1e-12) {
          c->fail(p + ".kind",
                  absl::StrFormat("water_height measures along \"up\" (against gravity), which "
                                  "must not run along the periodic axis %c",
                                  "xyz"[d]));
        }
      }
    }
  }
}

// Whether `b` lies inside `domain` along the scene's axes; fails at `field` if not.
void check_inside(Checker* c, const std::string& field, const Box& b, const Box& domain) {
  for (int d = 0; d < c->dimension() && c->ok(); ++d) {
    if (b.lo[d] < domain.lo[d] || b.hi[d] > domain.hi[d]) {
      c->fail(field, absl::StrFormat("must lie inside the domain along %c: [%g, %g] is not inside "
                                     "[%g, %g]",
                                     "xyz"[d], b.lo[d], b.hi[d], domain.lo[d], domain.hi[d]));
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

// The neighbours a particle inside a full lattice of pitch dx has within the support radius h
// (itself not counted).
template <int Dim>
int lattice_neighbors(Real dx, Real h) {
  const int K = static_cast<int>(std::ceil(h / dx)) + 1;
  int count = 0;
  IVec<Dim> k = IVec<Dim>::Constant(-K);
  while (true) {
    Real r2 = 0;
    for (int d = 0; d < Dim; ++d) r2 += (k[d] * dx) * (k[d] * dx);
    if (r2 > 0 && r2 < h * h) ++count;
    int d = 0;
    for (; d < Dim; ++d) {
      if (++k[d] <= K) break;
      k[d] = -K;
    }
    if (d == Dim) return count;
  }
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
    c.kind = probe_kind(pr);
    if (const auto* k = std::get_if<PressureProbe>(&pr.kind)) c.point = to_vec<Dim>(k->point);
    if (const auto* k = std::get_if<WaterHeightProbe>(&pr.kind)) c.point = to_vec<Dim>(k->point);
    switch (c.kind) {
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
        // The floor: the highest top of an obstacle the line meets at or below the point.
        c.s_floor = c.s_lo;
        for (const auto& [blo, bhi] : m.obstacle_boxes) {
          Real e_lo = -std::numeric_limits<Real>::infinity();
          Real e_hi = std::numeric_limits<Real>::infinity();
          bool misses = false;  // the line runs beside the box
          for (int d = 0; d < Dim; ++d) {
            if (std::abs(c.axis[d]) < 1e-12) {
              misses = misses || c.point[d] < blo[d] || c.point[d] > bhi[d];
              continue;
            }
            const Real a = (blo[d] - c.point[d]) / c.axis[d];
            const Real b = (bhi[d] - c.point[d]) / c.axis[d];
            e_lo = std::max(e_lo, std::min(a, b));
            e_hi = std::min(e_hi, std::max(a, b));
          }
          if (!misses && e_lo <= e_hi && e_hi <= 1e-12) c.s_floor = std::max(c.s_floor, s0 + e_hi);
        }
        const Vec<Dim> lo = c.point + t_lo * c.axis, hi = c.point + t_hi * c.axis;
        for (int d = 0; d < Dim; ++d) {
          c.cell_lo[d] = raw_cell(g, std::min(lo[d], hi[d]), d) - kSlack;
          c.cell_hi[d] = raw_cell(g, std::max(lo[d], hi[d]), d) + kSlack;
        }
        clamp_cells(&c);
        break;
      }
      case ProbeKind::kFront: {
        const FrontProbe& f = std::get<FrontProbe>(pr.kind);
        c.axis = to_vec<Dim>(f.direction).normalized();
        c.min_neighbors = static_cast<int>(
            std::ceil(f.min_neighbor_fraction * lattice_neighbors<Dim>(m.spacing, m.h) - 1e-9));
        break;
      }
      case ProbeKind::kWallPressure: {
        const WallPressureProbe& w = std::get<WallPressureProbe>(pr.kind);
        const std::vector<SolidFace> faces = faces_at(s, w.point, 0.5 * s.particle_spacing);
        SPH_CHECK(faces.size() == 1, "compile_probes: a validated sensor is on one face");
        const SolidFace& f = faces[0];
        Vec3 centre = w.point;
        centre[f.axis] = f.at;
        c.point = to_vec<Dim>(centre);
        c.axis = Vec<Dim>::Zero();
        c.axis[f.axis] = f.normal;
        for (const Vec3& q : sensor_points(Dim, f, centre, w.diameter, 0.25 * s.particle_spacing)) {
          c.samples.push_back(to_vec<Dim>(q));
        }
        for (int d = 0; d < Dim; ++d) {
          Real lo = c.point[d], hi = c.point[d];
          for (const Vec<Dim>& q : c.samples) lo = std::min(lo, q[d]), hi = std::max(hi, q[d]);
          c.cell_lo[d] = raw_cell(g, lo, d) - kSlack;
          c.cell_hi[d] = raw_cell(g, hi, d) + kSlack;
        }
        clamp_cells(&c);
        break;
      }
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
  if (std::holds_alternative<AkinciSolids>(s.boundary.model)) return 1;
  return static_cast<int>(std::ceil(h / s.particle_spacing - 1e-9));
}

}  // namespace

// The rules of FluidParams::check() (scene.h): the sound speed the equation of state implies
// (c0 = sqrt(gamma B / rho0), or sqrt(k)), and the stiffness the sound speed implies, must stay
// finite and physical.
void FluidParams::check(Checker* c) const {
  std::string field;
  double c0 = 0, stiffness = 0;
  if (const auto* linear = std::get_if<LinearEosParams>(&equation_of_state)) {
    field = "equation_of_state.linear.stiffness";
    stiffness = linear->stiffness;
    c0 = std::sqrt(linear->stiffness);
  } else {
    const auto& tait = std::get<TaitParams>(equation_of_state);
    if (tait.stiffness > 0) {
      field = "equation_of_state.tait.stiffness";
      stiffness = tait.stiffness;
      c0 = std::sqrt(tait.gamma * tait.stiffness / rest_density);
    } else {
      field = "equation_of_state.tait.sound_speed";
      c0 = tait.sound_speed;
      stiffness = rest_density * tait.sound_speed * tait.sound_speed / tait.gamma;
    }
  }
  if (!(c0 <= kMaxSoundSpeed) || !std::isfinite(stiffness)) {
    c->fail(field, absl::StrFormat("gives a speed of sound of %g m/s (stiffness %g Pa); at most "
                                   "%g m/s",
                                   c0, stiffness, kMaxSoundSpeed));
  }
}

absl::Status validate_scene(const Scene& s, const CompileOptions& options, SceneSize* size) {
  // The dimension first: the other checks depend on it.
  if (s.dimension != 2 && s.dimension != 3) {
    return absl::InvalidArgumentError(
        absl::StrFormat("dimension: must be in [2, 3], got %d", s.dimension));
  }
  const int dim = s.dimension;
  Checker c(dim);
  // Every field against its range, and each struct's own rules (scene.h, terms/). The visitor
  // only reads.
  validate_fields(const_cast<Scene&>(s), &c);
  if (!c.ok()) return c.status();

  // Rules that join parts of the scene.
  for (int d = 0; d < 3 && c.ok(); ++d) {
    if (std::abs(s.gravity[d]) > kMaxGravity) {
      c.fail(absl::StrCat("gravity.", std::string(1, "xyz"[d])),
             absl::StrFormat("must be within +-%g m/s^2, got %g", kMaxGravity, s.gravity[d]));
    }
  }
  if (dim == 2 && s.periodic[2]) c.fail("periodic[2]", "must be false in a 2D scene");
  for (int f = 0; f < 6 && c.ok(); ++f) {
    if (!s.open_faces[f]) continue;
    const int d = f / 2;
    if (d >= dim) {
      c.fail(absl::StrCat("open_faces[", f, "]"), "must be false in a 2D scene (the z faces)");
    } else if (s.periodic[d]) {
      c.fail(absl::StrCat("open_faces[", f, "]"),
             absl::StrFormat("the %c axis is periodic: its faces are not walls to open", "xyz"[d]));
    }
  }
  if (c.ok() && s.boundary.no_slip &&
      std::holds_alternative<NoViscosityParams>(s.fluid.viscosity)) {
    c.fail("boundary.no_slip", "needs a viscosity term (fluid.viscosity is none)");
  }
  if (c.ok() && s.fluid_blocks.empty()) {
    c.fail("fluid_blocks", "a scene needs at least one fluid block");
  }
  for (size_t i = 0; i < s.fluid_blocks.size() && c.ok(); ++i) {
    const FluidBlock& fb = s.fluid_blocks[i];
    const std::string p = absl::StrCat("fluid_blocks[", i, "]");
    if (fb.hydrostatic && s.gravity_ramp_time > 0) {
      c.fail(p + ".hydrostatic",
             "a hydrostatic start assumes full gravity from t = 0; it cannot go with "
             "gravity_ramp_time > 0");
    }
    if (const auto* box = std::get_if<BoxShape>(&fb.shape)) {
      check_inside(&c, p + ".shape.box", box->box(), s.domain);
    } else {
      const auto& sphere = std::get<SphereShape>(fb.shape);
      Box bb;
      for (int d = 0; d < 3; ++d) {
        bb.lo[d] = d < dim ? sphere.center[d] - sphere.radius : 0;
        bb.hi[d] = d < dim ? sphere.center[d] + sphere.radius : 0;
      }
      check_inside(&c, p + ".shape.sphere.radius", bb, s.domain);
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
    check_inside(&c, absl::StrCat("obstacles[", i, "].box"), s.obstacles[i].box, s.domain);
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
  double cells = 1, fluid = 0, outer = 1, inner = 1, axis_cells = 0;
  for (int d = 0; d < dim; ++d) {
    const Real L = s.domain.hi[d] - s.domain.lo[d];
    const Real margin = s.periodic[d] ? 0 : layers * s.particle_spacing + h;
    cells *= std::ceil((L + 2 * margin) / h);
    axis_cells = std::max<double>(axis_cells, std::ceil((L + 2 * margin) / h));
    const bool solid_wall =
        !s.periodic[d] && std::holds_alternative<SolidParticleWallsParams>(s.walls);
    const Real pad = solid_wall ? layers * s.particle_spacing : 0;
    outer *= (L + 2 * pad) / s.particle_spacing;
    inner *= L / s.particle_spacing;
  }
  for (const auto& fb : s.fluid_blocks) {
    double vol = 1;
    const Real dx = block_spacing(s, fb);
    const auto* box = std::get_if<BoxShape>(&fb.shape);
    const auto* sphere = std::get_if<SphereShape>(&fb.shape);
    for (int d = 0; d < dim; ++d) {
      vol *= box ? (box->hi[d] - box->lo[d]) / dx : 2 * sphere->radius / dx + 1;
    }
    // A ball fills pi/4 (2D) or pi/6 (3D) of its bounding cube.
    if (sphere) vol *= dim == 2 ? std::numbers::pi / 4 : std::numbers::pi / 6;
    fluid += vol;
  }
  double solids = outer - inner;
  for (const auto& ob : s.obstacles) {
    double vol = 1;
    for (int d = 0; d < dim; ++d) vol *= (ob.box.hi[d] - ob.box.lo[d]) / s.particle_spacing + 1;
    solids += vol;
  }
  // The grid's layout (neighbor_grid.h): dense while its cells stay near the particle count,
  // else sparse, whose memory follows the particles; its keys bound the domain.
  const bool sparse =
      !dense_cells_fit(cells, fluid + solids, static_cast<double>(options.max_grid_cells));
  if (size) *size = SceneSize{fluid, solids, cells, sparse};
  if (sparse && (!(cells <= kMaxSparseCells) || !(axis_cells <= kMaxCellsPerAxis))) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "domain: needs %.3g grid cells (%.3g along one axis) at support radius %g m, over the "
        "sparse grid's limit (%.3g cells, %.3g along an axis)",
        cells, axis_cells, h, kMaxSparseCells, kMaxCellsPerAxis));
  }
  if (fluid + solids > static_cast<double>(options.max_particles)) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "fluid_blocks: the scene needs about %.3g particles (%.3g fluid, %.3g solid), over the "
        "limit max_particles (%d)",
        fluid + solids, fluid, solids, options.max_particles));
  }
  return absl::OkStatus();
}

namespace {

// The model of a scene validate_scene() accepted.
// The volume a block's shape encloses, less what obstacles take from it, m^d.
Real shape_volume(const Scene& s, const FluidBlock& fb) {
  const int dim = s.dimension;
  Real v = 1;
  if (const auto* b = std::get_if<BoxShape>(&fb.shape)) {
    for (int d = 0; d < dim; ++d) v *= b->hi[d] - b->lo[d];
    for (const SolidBox& ob : s.obstacles) {
      Real overlap = 1;
      for (int d = 0; d < dim; ++d) {
        overlap *=
            std::max<Real>(0, std::min(b->hi[d], ob.box.hi[d]) - std::max(b->lo[d], ob.box.lo[d]));
      }
      v -= overlap;
    }
    return v;
  }
  const Real r = std::get<SphereShape>(fb.shape).radius;
  return dim == 2 ? std::numbers::pi * r * r : 4.0 / 3.0 * std::numbers::pi * r * r * r;
}

// A warning when a block's particles (count x dx^d) hold more than 1 % less (or more) water
// than its shape: a box whose extents are not whole multiples of the spacing loses the rest.
template <int Dim>
std::string lattice_volume_warning(const Scene& s, size_t i, Real dx, size_t count) {
  const FluidBlock& fb = s.fluid_blocks[i];
  if (!std::holds_alternative<BoxShape>(fb.shape)) return {};  // a sphere's lattice is a sphere's
  const Real want = shape_volume(s, fb);
  const Real got = static_cast<Real>(count) * std::pow(dx, Dim);
  if (!(want > 0) || std::abs(got / want - 1) <= 0.01) return {};
  const BoxShape& b = std::get<BoxShape>(fb.shape);
  std::string extents;
  for (int d = 0; d < Dim; ++d) {
    const Real n = (b.hi[d] - b.lo[d]) / dx;
    if (std::abs(n - std::round(n)) > 1e-6) {
      absl::StrAppendFormat(&extents, "%s%c: %g m = %.4g spacings", extents.empty() ? "" : ", ",
                            "xyz"[d], b.hi[d] - b.lo[d], n);
    }
  }
  return absl::StrFormat(
      "fluid_blocks[%d]: its %d particles hold %.1f%% %s water than its box (%.4g vs %.4g m^%d)%s; "
      "make the box's extents whole multiples of the spacing %g m",
      i, count, 100 * std::abs(got / want - 1), got < want ? "less" : "more", got, want, Dim,
      extents.empty() ? "" : " (" + extents + ")", dx);
}

// Warnings (the session's facts; not errors) where the scene leaves the recipe of
// docs/recipe.md: a sound speed below ten times the flow's speed scale, an artificial viscosity
// outside its usual range, continuity density without diffusion.
template <int Dim>
void add_recipe_warnings(const Scene& s, const Model<Dim>& m, std::vector<std::string>* out) {
  // The speed scale U: the fastest a block's water can get by its initial velocity and by
  // falling from its top to the domain's floor, sqrt(v0^2 + 2 |g| H) (no fall along a periodic
  // axis). v0 is the largest initial speed over the block (a linear field's is at a corner of a
  // box; on a ball, at most |v| + sigma_max(G) r; Taylor-Green adds its U).
  const Vec3 up = up_direction(s);
  const auto along_up = [&](const Vec3& x) { return x.x * up.x + x.y * up.y + x.z * up.z; };
  const auto corners = [&](const Vec3& lo, const Vec3& hi, auto&& fn) {
    for (int corner = 0; corner < (1 << Dim); ++corner) {
      Vec3 x = lo;
      for (int d = 0; d < Dim; ++d) {
        if (corner & (1 << d)) x[d] = hi[d];
      }
      fn(x);
    }
  };
  bool falls = m.gravity.squaredNorm() > 0;
  for (int d = 0; d < Dim; ++d) falls = falls && !(s.periodic[d] && std::abs(up[d]) > 1e-12);
  Real floor = std::numeric_limits<Real>::infinity();
  corners(s.domain.lo, s.domain.hi, [&](const Vec3& x) { floor = std::min(floor, along_up(x)); });
  const Real g = m.gravity.norm();
  Real u = 0, u_fall_part = 0;
  for (const FluidBlock& fb : s.fluid_blocks) {
    Eigen::Matrix3d G;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) G(r, c) = fb.velocity_gradient[3 * r + c];
    }
    const Eigen::Vector3d v0(fb.velocity.x, fb.velocity.y, fb.velocity.z);
    Real top = -std::numeric_limits<Real>::infinity(), speed = 0;
    if (const auto* b = std::get_if<BoxShape>(&fb.shape)) {
      const Eigen::Vector3d c(0.5 * (b->lo.x + b->hi.x), 0.5 * (b->lo.y + b->hi.y),
                              0.5 * (b->lo.z + b->hi.z));
      corners(b->lo, b->hi, [&](const Vec3& x) {
        top = std::max(top, along_up(x));
        speed = std::max(speed, (v0 + G * (Eigen::Vector3d(x.x, x.y, x.z) - c)).norm());
      });
    } else {
      const auto& sp = std::get<SphereShape>(fb.shape);
      top = along_up(sp.center) + sp.radius;
      const Real sigma = Eigen::JacobiSVD<Eigen::Matrix3d>(G).singularValues()(0);
      speed = v0.norm() + sigma * sp.radius;
    }
    if (fb.taylor_green) speed += fb.taylor_green->speed;
    const Real fall2 = falls ? 2 * g * std::max<Real>(0, top - floor) : 0;
    const Real ub = std::sqrt(speed * speed + fall2);
    if (ub > u) u = ub, u_fall_part = std::sqrt(fall2);
  }
  if (u > 0 && m.c0 < 10 * u * (1 - 1e-3)) {
    out->push_back(absl::StrFormat(
        "fluid.equation_of_state: the sound speed %.4g m/s is below 10 x the flow's speed scale "
        "U = %.3g m/s (%s), so density errors may pass 1%%; the recipe takes c0 >= 10 U = %.4g "
        "m/s",
        m.c0, u,
        u_fall_part >= 0.5 * u ? "sqrt(v0^2 + 2 |g| H), the fall from the water's top to the floor"
                               : "the fastest initial velocity",
        10 * u));
  }
  if (const auto* av = std::get_if<ArtificialViscosityParams>(&s.fluid.viscosity)) {
    if (av->alpha < 0.01 || av->alpha > 0.1) {
      out->push_back(absl::StrFormat(
          "fluid.viscosity.artificial.alpha: %g is outside the usual 0.01-0.1 (below it the "
          "pressure field is noisy, above it the flow is damped beyond the physics)",
          av->alpha));
    }
  }
  if (const auto* lv = std::get_if<LaminarViscosity>(&m.viscosity); lv && lv->lattice < 0.5) {
    out->push_back(absl::StrFormat(
        "fluid.viscosity.laminar: at support_factor %g the viscous sum samples the kernel too "
        "coarsely (it gives %.2f of the Laplacian on the lattice, divided out; the recipe takes "
        "support_factor >= 2)",
        s.support_factor, lv->lattice));
  }
  if (const auto* cd = std::get_if<ContinuityDensityParams>(&s.fluid.density)) {
    if (!(cd->diffusion > 0)) {
      out->push_back(
          "fluid.density.continuity: without diffusion the density field gathers noise; the "
          "recipe sets diffusion = 0.1 (delta-SPH)");
    }
  }
}

template <int Dim>
absl::StatusOr<ModelPtr<Dim>> build_model(const Scene& s, const SceneSize& size) {
  auto model = std::make_shared<Model<Dim>>();
  Model<Dim>& m = *model;
  m.scene = s;
  m.domain_lo = to_vec<Dim>(s.domain.lo);
  m.domain_hi = to_vec<Dim>(s.domain.hi);
  for (int d = 0; d < Dim; ++d) m.periodic[d] = s.periodic[d];
  for (int d = 0; d < Dim; ++d) m.open_face[d] = {s.open_faces[2 * d], s.open_faces[2 * d + 1]};
  m.spacing = max_fluid_spacing(s);
  m.h = s.support_factor * m.spacing;
  m.smoothing_length = 0.5 * m.h;
  m.rho0 = s.fluid.rest_density;
  m.gravity = to_vec<Dim>(s.gravity);
  m.gravity_ramp_time = s.gravity_ramp_time;
  // The rule the step applies (the adaptive criteria keep their defaults with a fixed step: the
  // initial step they give sets the automatic divergence floor).
  const auto* fixed = std::get_if<FixedTimeStep>(&s.time_step);
  const AdaptiveTimeStep adaptive =
      fixed ? AdaptiveTimeStep{} : std::get<AdaptiveTimeStep>(s.time_step);
  m.time_step.mode = fixed ? TimeStepMode::kFixed : TimeStepMode::kAdaptive;
  m.time_step.dt = fixed ? fixed->dt : adaptive.dt_max;
  m.time_step.cfl = adaptive.cfl;
  m.time_step.force_factor = adaptive.force_factor;
  m.time_step.viscous_factor = adaptive.viscous_factor;
  m.time_step.dt_min = adaptive.dt_min;
  m.max_compression = s.monitor.max_compression;

  // The terms (terms/term_sets.h), each compiled from its scene part; the equation of state
  // first, since the others read its sound speed.
  const FluidParams& f = s.fluid;
  TermContext context{.dimension = Dim,
                      .h = m.h,
                      .l = m.smoothing_length,
                      .eps_h2 = 0.01 * m.smoothing_length * m.smoothing_length,
                      .spacing = m.spacing,
                      .rho0 = m.rho0,
                      .gravity = s.gravity,
                      .clamp_negative_pressure = f.clamp_negative_pressure};
  m.kernel = KernelTerms::compile<Dim>(s.kernel, context);
  // A kernel whose lattice is a stable rest state has its gradient divided by the lattice's
  // factor (sampling.h), so water at rest balances gravity at rho0 g depth.
  std::visit(
      [&](auto& W) {
        if constexpr (std::decay_t<decltype(W)>::kStableLattice) {
          m.gradient_factor = lattice_gradient_factor(m.kernel, m.spacing);
          W.scale_gradient(1 / m.gradient_factor);
        }
      },
      m.kernel);
  m.eos = EosTerms::compile(f.equation_of_state, context);
  m.c0 = sound_speed(m.eos);
  context.c0 = m.c0;
  m.viscosity = ViscosityTerms::compile(f.viscosity, context);
  if (auto* laminar = std::get_if<LaminarViscosity>(&m.viscosity)) {
    laminar->normalise(lattice_laplacian_factor(m.kernel, m.spacing, context.eps_h2));
  }
  m.density = DensityTerms::compile(f.density, context);
  m.walls = WallTerms::compile(s.walls, context);
  if (f.shifting) {
    const Real w_dx = std::visit([&](const auto& W) { return W.W(m.spacing); }, m.kernel);
    m.shifting = ParticleShifting::make(*f.shifting, context, w_dx);
  }
  const auto* continuity = std::get_if<ContinuityDensity>(&m.density);
  const bool solid_walls = std::holds_alternative<SolidParticleWalls>(m.walls);

  // Grid: cell size h along wall axes (with room for the solid layers), the domain length
  // split into whole cells along periodic axes.
  const int layers = solid_layers(s, m.h);
  GridGeometry<Dim>& g = m.grid;
  g.sparse = size.sparse_cells;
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

  // Bodies (before the fluid, which is not sampled inside them).
  if (absl::Status st = compile_bodies<Dim>(s, layers, &m); !st.ok()) return st;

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
    if (m.terms.bodies) {
      // Particles inside a body (grown by dx / 2) are left out, as for obstacles.
      size_t out = before;
      for (size_t k = before; k < m.x0.size(); ++k) {
        if (inside_initial_body<Dim>(m, m.x0[k], 0.5 * dx)) continue;
        m.x0[out] = m.x0[k], m.v0[out] = m.v0[k], m.m0[out] = m.m0[k], p_init[out] = p_init[k];
        ++out;
      }
      m.x0.resize(out), m.v0.resize(out), m.m0.resize(out), p_init.resize(out);
    }
    if (fb.hydrostatic) {
      apply_hydrostatic_masses<Dim>(fb, m.gravity, m.eos, m.rho0, before, m.x0, &m.m0);
    }
    if (continuity) {
      m.rho_init.reserve(m.x0.size());  // exactly its particles, as the memory estimate counts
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
    if (std::string w = lattice_volume_warning<Dim>(s, i, dx, m.x0.size() - before); !w.empty()) {
      m.warnings.push_back(std::move(w));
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
  m.domain_tolerance = solid_walls ? (layers - 0.5) * s.particle_spacing : 0;

  // Solid particles: wall layers and obstacle shells.
  VecArray<Dim> solid_x;
  const std::array<std::array<bool, 2>, Dim> walls = wall_faces<Dim>(s);
  if (solid_walls) {
    sample_wall_layers<Dim>(m.domain_lo, m.domain_hi, walls, s.particle_spacing, layers, &solid_x);
    m.solid_wall_face = walls;
  }
  m.solid_margin = 0.5 * s.particle_spacing;
  for (const auto& ob : s.obstacles) {
    m.obstacle_boxes.push_back({to_vec<Dim>(ob.box.lo), to_vec<Dim>(ob.box.hi)});
    sample_box_shell<Dim>(to_vec<Dim>(ob.box.lo), to_vec<Dim>(ob.box.hi), s.particle_spacing,
                          layers, &solid_x);
  }
  if (g.sparse) {
    // The candidate test's float origin: the centre of the particles' initial box.
    Vec<Dim> lo = m.x0[0], hi = m.x0[0];
    for (const VecArray<Dim>* xs : {&m.x0, &solid_x}) {
      for (const Vec<Dim>& p : *xs) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
    }
    g.sparse_float_origin = 0.5 * (lo + hi);
  }
  if (!solid_x.empty()) {
    std::vector<uint32_t> order, scratch;
    sort_by_cell(g, solid_x, &order, &scratch, &m.solids.cells);
    m.solids.cells.release_scratch();
    m.solids.x.resize(solid_x.size());
    for (size_t k = 0; k < order.size(); ++k) m.solids.x[k] = solid_x[order[k]];
    split_axes_f(m.solids.x, g.float_origin(), kAxisPadding, &m.solids.x_axes);
    if (g.sparse) {
      for (const Vec<Dim>& p : m.solids.x) {
        m.solids.reach = std::max(m.solids.reach, (p - g.float_origin()).cwiseAbs().maxCoeff());
      }
    }
    m.solids.psi.assign(m.solids.size(), lattice_mass(m.kernel, s.particle_spacing, m.rho0));
    if (std::holds_alternative<AkinciSolids>(s.boundary.model)) {
      compute_akinci_weights<Dim>(m.kernel, g, m.rho0, &m.solids);
    }
  }

  // Terms.
  m.terms.solids = m.solids.size() > 0;
  m.terms.solid_no_slip = m.terms.solids && s.boundary.no_slip;
  m.terms.solid_pressure =
      m.terms.solids && std::holds_alternative<ExtrapolatedPressure>(s.boundary.pressure);
  m.terms.reflect_walls = std::holds_alternative<ReflectWalls>(m.walls);
  for (int d = 0; d < Dim; ++d) m.terms.periodic |= m.periodic[d];
  m.terms.gravity = m.gravity.squaredNorm() > 0;
  m.terms.continuity = continuity != nullptr;
  m.terms.density_diffusion = continuity && continuity->diffusion;
  m.terms.shifting = m.shifting.has_value();
  if (m.terms.reflect_walls) {
    bool any_wall = false;
    for (const auto& faces : walls) any_wall |= faces[0] || faces[1];
    m.terms.reflect_walls = any_wall;
  }
  for (int d = 0; d < Dim; ++d) m.terms.open_faces |= m.open_face[d][0] || m.open_face[d][1];
  m.terms.wall_contact = !m.obstacle_boxes.empty();
  for (int d = 0; d < Dim; ++d) {
    m.terms.wall_contact |= m.solid_wall_face[d][0] || m.solid_wall_face[d][1];
  }

  m.probes = compile_probes(s, m);
  m.terms.probes = !m.probes.empty();

  // Time-step facts.
  m.signal_speed = m.c0;
  if (const auto* av = std::get_if<ArtificialViscosity>(&m.viscosity)) {
    m.signal_speed *= 1 + 0.6 * av->alpha;
  }
  Real dt0 = adaptive.cfl * m.smoothing_length / m.signal_speed;
  if (const auto* laminar = std::get_if<LaminarViscosity>(&m.viscosity)) {
    dt0 = std::min(dt0, laminar->time_step_limit(adaptive.viscous_factor, m.smoothing_length));
  }
  if (fixed) {
    m.dt_initial = fixed->dt;
  } else {
    m.dt_initial = adaptive.dt_max > 0 ? std::min(dt0, adaptive.dt_max) : dt0;
  }
  m.dt_floor = adaptive.dt_min > 0 ? adaptive.dt_min : 1e-3 * dt0;
  add_recipe_warnings(s, m, &m.warnings);
  return ModelPtr<Dim>(std::move(model));
}

}  // namespace

absl::StatusOr<ValidScene> validate(Scene scene, const CompileOptions& options) {
  SceneSize size;
  if (absl::Status st = validate_scene(scene, options, &size); !st.ok()) return st;
  return ValidScene(std::move(scene), size, options);
}

absl::StatusOr<AnyModel> compile_scene(const ValidScene& valid) {
  const Scene& scene = valid.scene();
  if (scene.dimension == 3) {
    auto m = build_model<3>(scene, valid.size());
    if (!m.ok()) return m.status();
    return AnyModel(*std::move(m));
  }
  auto m = build_model<2>(scene, valid.size());
  if (!m.ok()) return m.status();
  return AnyModel(*std::move(m));
}

absl::StatusOr<AnyModel> compile_scene(const Scene& scene, const CompileOptions& options) {
  absl::StatusOr<ValidScene> valid = validate(scene, options);
  if (!valid.ok()) return valid.status();
  return compile_scene(*valid);
}

template <int Dim>
absl::StatusOr<ModelPtr<Dim>> compile_scene_as(const Scene& s, const CompileOptions& options) {
  if (s.dimension != Dim) {
    return absl::InvalidArgumentError(
        absl::StrFormat("dimension: expected %d, got %d", Dim, s.dimension));
  }
  SceneSize size;
  if (absl::Status st = validate_scene(s, options, &size); !st.ok()) return st;
  return build_model<Dim>(s, size);
}

template absl::StatusOr<ModelPtr<2>> compile_scene_as<2>(const Scene&, const CompileOptions&);
template absl::StatusOr<ModelPtr<3>> compile_scene_as<3>(const Scene&, const CompileOptions&);

}  // namespace sph
