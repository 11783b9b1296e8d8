#include "server/engine/bodies.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "absl/strings/str_format.h"
#include "server/engine/forces.h"
#include "server/engine/neighbor_list.h"
#include "server/engine/sampling.h"
#include "server/engine/terms/term_set.h"

namespace sph {
namespace {

using Vec3r = Eigen::Matrix<Real, 3, 1>;

BodyOrientation orientation_from(int dim, const Vec3& rotation) {
  BodyOrientation o;
  if (dim == 2) {
    o.angle = rotation.z;
  } else {
    const Vec3r r(rotation.x, rotation.y, rotation.z);
    const Real a = r.norm();
    if (a > 0) o.q = Eigen::Quaternion<Real>(Eigen::AngleAxis<Real>(a, r / a));
  }
  return o;
}

// The orientation `o` turned by the world-frame rotation vector `w`.
template <int Dim>
BodyOrientation rotated(const BodyOrientation& o, const Vec3r& w) {
  BodyOrientation r = o;
  if constexpr (Dim == 2) {
    r.angle = o.angle + w.z();
  } else {
    const Real a = w.norm();
    if (a > 0) r.q = (Eigen::Quaternion<Real>(Eigen::AngleAxis<Real>(a, w / a)) * o.q).normalized();
  }
  return r;
}

// The kinematic body's pose and velocities at time t.
template <int Dim>
BodyState<Dim> kinematic_state(const CompiledBody<Dim>& b, Real t) {
  BodyState<Dim> s;
  const Real arg = b.angular_frequency * t + b.phase;
  s.center = b.center0 + t * b.velocity + std::sin(arg) * b.amplitude;
  s.velocity = b.velocity + b.angular_frequency * std::cos(arg) * b.amplitude;
  s.omega = b.omega;
  s.orientation = rotated<Dim>(b.orientation0, t * b.omega);
  return s;
}

// The surface particles of a box [-half, half] (a shell of `layers` lattice layers) or a ball
// (concentric rings, spherical shells in 3D, at pitch about dx), in the body frame.
template <int Dim>
void sample_body(const CompiledBody<Dim>& b, Real dx, int layers, VecArray<Dim>* out) {
  if (b.shape == BodyShapeKind::kBox) {
    sample_box_shell<Dim>(-b.half, b.half, dx, layers, out);
    return;
  }
  for (int k = 0; k < layers; ++k) {
    const Real r = b.radius - (k + 0.5) * dx;
    if (r < 0.5 * dx) {
      out->push_back(Vec<Dim>::Zero());
      return;
    }
    if constexpr (Dim == 2) {
      const int n = std::max(3, static_cast<int>(std::lround(2 * std::numbers::pi * r / dx)));
      for (int j = 0; j < n; ++j) {
        const Real a = (j + 0.5) * 2 * std::numbers::pi / n;
        out->push_back(Vec<2>(r * std::cos(a), r * std::sin(a)));
      }
    } else {
      // A Fibonacci lattice on the sphere of radius r: n points of about dx^2 each.
      const int n =
          std::max(4, static_cast<int>(std::lround(4 * std::numbers::pi * r * r / (dx * dx))));
      const Real golden = std::numbers::pi * (3 - std::sqrt(5.0));
      for (int j = 0; j < n; ++j) {
        const Real z = 1 - (j + 0.5) * 2 / n;
        const Real rho = std::sqrt(std::max<Real>(0, 1 - z * z));
        const Real a = golden * j;
        out->push_back(Vec<3>(r * rho * std::cos(a), r * rho * std::sin(a), r * z));
      }
    }
  }
}

// Whether the body-frame point `local` is inside the body's shape, how deep (to the nearest
// surface point), and that point with the outward normal there.
template <int Dim>
struct ShapeHit {
  bool inside = false;
  Real depth = 0;
  Vec<Dim> surface = Vec<Dim>::Zero(), normal = Vec<Dim>::Zero();
};
template <int Dim>
ShapeHit<Dim> shape_hit(const CompiledBody<Dim>& b, const Vec<Dim>& local) {
  ShapeHit<Dim> h;
  if (b.shape == BodyShapeKind::kBox) {
    int axis = 0;
    Real depth = std::numeric_limits<Real>::infinity();
    for (int d = 0; d < Dim; ++d) {
      const Real to_face = b.half[d] - std::abs(local[d]);
      if (!(to_face > 0)) return h;
      if (to_face < depth) depth = to_face, axis = d;
    }
    h.inside = true;
    h.depth = depth;
    h.surface = local;
    const Real side = local[axis] < 0 ? -1 : 1;
    h.surface[axis] = side * b.half[axis];
    h.normal[axis] = side;
    return h;
  }
  const Real r = local.norm();
  if (!(r < b.radius)) return h;
  h.inside = true;
  h.depth = b.radius - r;
  h.normal = r > 0 ? Vec<Dim>(local / r) : Vec<Dim>::Unit(0);
  h.surface = b.radius * h.normal;
  return h;
}

template <int Dim>
Eigen::Matrix<Real, Dim, Dim> rotation_of(const BodyState<Dim>& s) {
  return rotation_matrix<Dim>(s.orientation);
}

// The half extent of the body's surface along world axis d at rotation R.
template <int Dim>
Real extent_along(const CompiledBody<Dim>& b, const Eigen::Matrix<Real, Dim, Dim>& R, int d) {
  if (b.shape == BodyShapeKind::kSphere) return b.radius;
  Real e = 0;
  for (int k = 0; k < Dim; ++k) e += std::abs(R(d, k)) * b.half[k];
  return e;
}

// The body's grid in its own frame: cell size h over its particles' box, the particles sorted
// by cell (a stable counting sort).
template <int Dim>
void build_body_grid(Real h, CompiledBody<Dim>* b, BodyParticles<Dim>* p) {
  Vec<Dim> lo = p->local[b->first], hi = lo;
  for (uint32_t k = 0; k < b->count; ++k) {
    lo = lo.cwiseMin(p->local[b->first + k]);
    hi = hi.cwiseMax(p->local[b->first + k]);
  }
  b->cells_lo = lo;
  int64_t cells = 1;
  for (int d = 0; d < Dim; ++d) {
    b->cell_counts[d] = static_cast<int>(std::floor((hi[d] - lo[d]) / h)) + 1;
    cells *= b->cell_counts[d];
  }
  const auto cell_of = [&](const Vec<Dim>& x) {
    int64_t c = 0;
    for (int d = Dim - 1; d >= 0; --d) {
      const int k =
          std::clamp(static_cast<int>(std::floor((x[d] - lo[d]) / h)), 0, b->cell_counts[d] - 1);
      c = c * b->cell_counts[d] + k;
    }
    return c;
  };
  b->cell_start.assign(cells + 1, 0);
  for (uint32_t k = 0; k < b->count; ++k) ++b->cell_start[cell_of(p->local[b->first + k]) + 1];
  for (int64_t c = 0; c < cells; ++c) b->cell_start[c + 1] += b->cell_start[c];
  std::vector<uint32_t> next(b->cell_start.begin(), b->cell_start.end() - 1);
  VecArray<Dim> sorted(b->count);
  for (uint32_t k = 0; k < b->count; ++k) {
    const Vec<Dim>& x = p->local[b->first + k];
    sorted[next[cell_of(x)]++] = x;
  }
  for (uint32_t k = 0; k < b->count; ++k) p->local[b->first + k] = sorted[k];
}

// Calls f(g, r) for each body particle g within h of the fluid particle at x (r = x - x_g,
// nearest periodic image), body by body, in each body's cell order.
template <int Dim, class F>
inline void for_each_body_neighbor(const Model<Dim>& model, const State<Dim>& s, const Vec<Dim>& x,
                                   F&& f) {
  const Real h = model.h, h2 = h * h;
  for (size_t k = 0; k < model.bodies.size(); ++k) {
    const CompiledBody<Dim>& b = model.bodies[k];
    const Vec<Dim> d = min_image(model.grid, Vec<Dim>(x - s.bodies[k].center));
    const Real reach = b.bound + h;
    if (d.squaredNorm() >= reach * reach) continue;
    const Vec<Dim> local = s.body_rotation[k].transpose() * d;
    IVec<Dim> lo, hi;
    bool empty = false;
    for (int a = 0; a < Dim; ++a) {
      // A little slack past h: the rotation rounds.
      lo[a] = std::max(0, static_cast<int>(std::floor((local[a] - 1.001 * h - b.cells_lo[a]) / h)));
      hi[a] = std::min(b.cell_counts[a] - 1,
                       static_cast<int>(std::floor((local[a] + 1.001 * h - b.cells_lo[a]) / h)));
      empty |= lo[a] > hi[a];
    }
    if (empty) continue;
    const auto visit_cell = [&](int64_t c) {
      for (uint32_t j = b.cell_start[c]; j < b.cell_start[c + 1]; ++j) {
        const uint32_t g = b.first + j;
        const Vec<Dim> r = d - s.body_offset[g];
        if (r.squaredNorm() < h2) f(g, r);
      }
    };
    if constexpr (Dim == 2) {
      for (int cy = lo[1]; cy <= hi[1]; ++cy) {
        for (int cx = lo[0]; cx <= hi[0]; ++cx) visit_cell(int64_t{cy} * b.cell_counts[0] + cx);
      }
    } else {
      for (int cz = lo[2]; cz <= hi[2]; ++cz) {
        for (int cy = lo[1]; cy <= hi[1]; ++cy) {
          for (int cx = lo[0]; cx <= hi[0]; ++cx) {
            visit_cell((int64_t{cz} * b.cell_counts[1] + cy) * b.cell_counts[0] + cx);
          }
        }
      }
    }
  }
}

}  // namespace

template <int Dim>
absl::Status compile_bodies(const Scene& s, int layers, Model<Dim>* m) {
  if (s.bodies.empty()) return absl::OkStatus();
  if (!std::holds_alternative<SummationDensity>(m->density)) {
    return absl::InvalidArgumentError(
        "bodies: need summation density for now (fluid.density: continuity is not supported "
        "with bodies)");
  }
  if (m->shifting) {
    return absl::InvalidArgumentError(
        "bodies: particle shifting (fluid.shifting) is not supported with bodies yet");
  }
  const Real dx = s.particle_spacing;
  for (size_t i = 0; i < s.bodies.size(); ++i) {
    const BodySpec& spec = s.bodies[i];
    CompiledBody<Dim> b;
    b.label = spec.name.empty() ? absl::StrFormat("bodies[%d]", i)
                                : absl::StrFormat("bodies[%d] (%s)", i, spec.name);
    const std::string field = absl::StrFormat("bodies[%d]", i);
    Real volume = 0;
    if (const auto* box = std::get_if<BodyBoxShape>(&spec.shape)) {
      b.shape = BodyShapeKind::kBox;
      volume = 1;
      for (int d = 0; d < Dim; ++d) {
        b.half[d] = 0.5 * box->size[d];
        volume *= box->size[d];
      }
      b.bound = b.half.norm();
    } else {
      const auto& sphere = std::get<BodySphereShape>(spec.shape);
      b.shape = BodyShapeKind::kSphere;
      b.radius = sphere.radius;
      b.bound = b.radius;
      volume = Dim == 2 ? std::numbers::pi * b.radius * b.radius
                        : 4.0 / 3.0 * std::numbers::pi * b.radius * b.radius * b.radius;
    }
    Real smallest = b.shape == BodyShapeKind::kBox ? 2 * b.half.minCoeff() : 2 * b.radius;
    if (smallest < dx) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s.shape: must be at least one particle spacing (%g) across, got %g",
                          field, dx, smallest));
    }
    b.center0 = to_vec<Dim>(spec.center);
    for (int d = 0; d < Dim; ++d) {
      if (!(b.center0[d] > m->domain_lo[d] && b.center0[d] < m->domain_hi[d])) {
        return absl::InvalidArgumentError(
            absl::StrFormat("%s.center: %c = %g must lie inside the domain [%g, %g]", field,
                            "xyz"[d], b.center0[d], m->domain_lo[d], m->domain_hi[d]));
      }
      if (m->periodic[d] && 2 * (b.bound + m->h) > m->domain_hi[d] - m->domain_lo[d]) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "%s.shape: the body with its support (%g across) must be smaller than the periodic "
            "domain along %c (%g)",
            field, 2 * (b.bound + m->h), "xyz"[d], m -> domain_hi[d] - m -> domain_lo[d]));
      }
    }
    b.orientation0 = orientation_from(Dim, spec.rotation);
    if (const auto* k = std::get_if<KinematicBody>(&spec.motion)) {
      b.velocity = to_vec<Dim>(k->velocity);
      b.omega = Vec3r(k->angular_velocity.x, k->angular_velocity.y, k->angular_velocity.z);
      b.amplitude = to_vec<Dim>(k->amplitude);
      b.angular_frequency = 2 * std::numbers::pi * k->frequency;
      b.phase = k->phase;
    } else {
      const auto& dyn = std::get<DynamicBody>(spec.motion);
      b.dynamic = true;
      b.velocity = to_vec<Dim>(dyn.velocity);
      b.omega = Vec3r(dyn.angular_velocity.x, dyn.angular_velocity.y, dyn.angular_velocity.z);
      b.mass = dyn.mass > 0 ? dyn.mass : dyn.density * volume;
      const Real M = b.mass;
      if (b.shape == BodyShapeKind::kBox) {
        const Vec<Dim> e = 2 * b.half;
        if constexpr (Dim == 2) {
          b.inertia = Vec3r(0, 0, M * (e[0] * e[0] + e[1] * e[1]) / 12);
        } else {
          b.inertia =
              Vec3r(M * (e[1] * e[1] + e[2] * e[2]) / 12, M * (e[0] * e[0] + e[2] * e[2]) / 12,
                    M * (e[0] * e[0] + e[1] * e[1]) / 12);
        }
      } else {
        const Real r2 = b.radius * b.radius;
        b.inertia = Dim == 2 ? Vec3r(0, 0, 0.5 * M * r2) : Vec3r::Constant(0.4 * M * r2);
      }
    }
    // Its particles.
    b.first = static_cast<uint32_t>(m->body_particles.size());
    VecArray<Dim> local;
    sample_body<Dim>(b, dx, layers, &local);
    b.count = static_cast<uint32_t>(local.size());
    for (const Vec<Dim>& p : local) {
      m->body_particles.local.push_back(p);
      m->body_particles.body.push_back(static_cast<uint32_t>(i));
    }
    build_body_grid<Dim>(m->h, &b, &m->body_particles);
    m->bodies.push_back(std::move(b));
  }
  // Weights: the static solids' (the rest-density lattice's mass), or Akinci's among each
  // body's own particles.
  BodyParticles<Dim>& p = m->body_particles;
  p.psi.assign(p.size(), lattice_mass(m->kernel, dx, m->rho0));
  if (std::holds_alternative<AkinciSolids>(s.boundary.model)) {
    std::visit(
        [&](const auto& kernel) {
          for (const CompiledBody<Dim>& b : m->bodies) {
            for (uint32_t j = b.first; j < b.first + b.count; ++j) {
              Real sum = 0;
              for (uint32_t k = b.first; k < b.first + b.count; ++k) {
                sum += kernel.W((p.local[j] - p.local[k]).norm());
              }
              p.psi[j] = m->rho0 / sum;
            }
          }
        },
        m->kernel);
  }
  m->terms.bodies = true;
  m->terms.body_no_slip = s.boundary.no_slip && !std::holds_alternative<NoViscosity>(m->viscosity);
  return absl::OkStatus();
}

template <int Dim>
std::vector<BodyState<Dim>> initial_body_states(const Model<Dim>& model) {
  std::vector<BodyState<Dim>> out;
  for (const CompiledBody<Dim>& b : model.bodies) {
    BodyState<Dim> s = kinematic_state(b, 0);
    if (b.dynamic) s.velocity = b.velocity;  // (no sinusoid)
    out.push_back(s);
  }
  return out;
}

template <int Dim>
bool inside_initial_body(const Model<Dim>& model, const Vec<Dim>& x, Real grow) {
  for (const CompiledBody<Dim>& b : model.bodies) {
    const Vec<Dim> d = min_image(model.grid, Vec<Dim>(x - b.center0));
    if (d.norm() >= b.bound + grow) continue;
    const Vec<Dim> local = rotation_matrix<Dim>(b.orientation0).transpose() * d;
    if (b.shape == BodyShapeKind::kSphere) {
      if (local.norm() < b.radius + grow) return true;
    } else if ((local.cwiseAbs() - b.half).maxCoeff() < grow) {
      return true;
    }
  }
  return false;
}

template <int Dim>
void prepare_bodies(const Model<Dim>& model, const Parallel& par, State<Dim>* s) {
  const BodyParticles<Dim>& p = model.body_particles;
  const size_t nb = p.size();
  s->body_rotation.resize(model.bodies.size());
  for (size_t k = 0; k < model.bodies.size(); ++k) s->body_rotation[k] = rotation_of(s->bodies[k]);
  s->body_offset.resize(nb);
  s->body_velocity.resize(nb);
  Real v2max = 0;
  for (size_t g = 0; g < nb; ++g) {
    const uint32_t k = p.body[g];
    const Vec<Dim> off = s->body_rotation[k] * p.local[g];
    s->body_offset[g] = off;
    s->body_velocity[g] = s->bodies[k].velocity + cross_omega<Dim>(s->bodies[k].omega, off);
    v2max = std::max(v2max, s->body_velocity[g].squaredNorm());
  }
  s->body_max_speed = std::sqrt(v2max);
  // Each fluid particle's body neighbours: counted, then written (the same walk twice).
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  std::vector<uint32_t>& start = s->body_nb_start;
  start.assign(n + 1, 0);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    uint32_t c = 0;
    for_each_body_neighbor(model, *s, s->x[i], [&](uint32_t, const Vec<Dim>&) { ++c; });
    start[i + 1] = c;
  }
  for (int64_t i = 0; i < n; ++i) start[i + 1] += start[i];
  s->body_nb.resize(start[n]);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    uint32_t at = start[i];
    for_each_body_neighbor(model, *s, s->x[i],
                           [&](uint32_t g, const Vec<Dim>&) { s->body_nb[at++] = g; });
  }
}

template <int Dim>
void add_body_density(const Model<Dim>& model, const Parallel& par, State<Dim>* s) {
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  const BodyParticles<Dim>& p = model.body_particles;
  std::visit(
      [&](const auto& kernel) {
#pragma omp parallel for num_threads(par.threads) schedule(static)
        for (int64_t i = 0; i < n; ++i) {
          Real sum = 0;
          for (uint32_t q = s->body_nb_start[i]; q < s->body_nb_start[i + 1]; ++q) {
            const uint32_t g = s->body_nb[q];
            const uint32_t k = p.body[g];
            const Vec<Dim> r =
                min_image(model.grid, Vec<Dim>(s->x[i] - s->bodies[k].center)) - s->body_offset[g];
            sum += p.psi[g] * kernel.W(r.norm());
          }
          s->rho[i] += sum;
        }
      },
      model.kernel);
}

template <int Dim>
void add_body_forces(const Model<Dim>& model, const Parallel& par, State<Dim>* s) {
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  const BodyParticles<Dim>& p = model.body_particles;
  s->body_pair_force.resize(s->body_nb.size());
  dispatch(
      [&](const auto& kernel, const auto& visc, auto no_slip) {
        using V = std::decay_t<decltype(visc)>;
        constexpr bool kViscous = decltype(no_slip)::value && V::kPairTerm;
#pragma omp parallel for num_threads(par.threads) schedule(static)
        for (int64_t i = 0; i < n; ++i) {
          const Real pri = s->p_over_rho2[i], rhoi = s->rho[i], mi = s->m[i];
          Vec<Dim> acc = Vec<Dim>::Zero();
          for (uint32_t q = s->body_nb_start[i]; q < s->body_nb_start[i + 1]; ++q) {
            const uint32_t g = s->body_nb[q];
            const uint32_t k = p.body[g];
            const Vec<Dim> r =
                min_image(model.grid, Vec<Dim>(s->x[i] - s->bodies[k].center)) - s->body_offset[g];
            const Real r2 = r.squaredNorm();
            const Real F = kernel.grad_factor(std::sqrt(r2));
            const Real psi = p.psi[g];
            // The static solids' pair (pair_neighbors.h's SolidNeighbors), moving.
            Real coef = -psi * std::max<Real>(0, pri + pri);
            if constexpr (kViscous) {
              const Real vr = (s->v[i] - s->body_velocity[g]).dot(r);
              visc.add_pair(psi, vr, r2, rhoi + model.rho0, &coef);
            }
            const Vec<Dim> a = (coef * F) * r;
            acc += a;
            s->body_pair_force[q] = -mi * a;
          }
          s->a[i] += acc;
        }
      },
      model.kernel, model.viscosity, model.terms.body_no_slip);
  // The reactions, summed pair by pair in the fluid's order: the same bits on any thread count.
  for (BodyState<Dim>& b : s->bodies) {
    b.force.setZero();
    b.torque.setZero();
  }
  for (size_t q = 0; q < s->body_nb.size(); ++q) {
    const uint32_t g = s->body_nb[q];
    BodyState<Dim>& b = s->bodies[p.body[g]];
    const Vec<Dim>& f = s->body_pair_force[q];
    b.force += f;
    const Vec<Dim>& o = s->body_offset[g];
    if constexpr (Dim == 2) {
      b.torque.z() += o[0] * f[1] - o[1] * f[0];
    } else {
      b.torque += o.cross(f);
    }
  }
}

template <int Dim>
void advance_bodies(const Model<Dim>& model, Real dt, State<Dim>* s) {
  const Vec<Dim> g = body_force_at(model, s->time);
  s->bodies_next = s->bodies;
  int64_t contacts = 0;
  for (size_t k = 0; k < model.bodies.size(); ++k) {
    const CompiledBody<Dim>& b = model.bodies[k];
    const BodyState<Dim>& now = s->bodies[k];
    BodyState<Dim>& next = s->bodies_next[k];
    if (!b.dynamic) {
      next = kinematic_state(b, s->time + dt);
      next.force = now.force;
      next.torque = now.torque;
      continue;
    }
    next.velocity = now.velocity + dt * (now.force / b.mass + g);
    next.center = now.center + dt * next.velocity;
    if constexpr (Dim == 2) {
      next.omega = now.omega;
      next.omega.z() += dt * now.torque.z() / b.inertia.z();
      next.orientation.angle = now.orientation.angle + dt * next.omega.z();
    } else {
      const Eigen::Matrix<Real, 3, 3> R = now.orientation.q.toRotationMatrix();
      const Eigen::Matrix<Real, 3, 3> I = R * b.inertia.asDiagonal() * R.transpose();
      const Vec3r L = I * now.omega;
      next.omega = now.omega + dt * I.inverse() * (now.torque - now.omega.cross(L));
      const Vec3r w = next.omega;
      const Eigen::Quaternion<Real> dq(0, w.x(), w.y(), w.z());
      Eigen::Quaternion<Real> q = now.orientation.q;
      q.coeffs() += (0.5 * dt) * (dq * now.orientation.q).coeffs();
      next.orientation.q = q.normalized();
    }
    // The walls: the body's surface never passes a wall face; a body put back loses its
    // velocity into the wall.
    const Eigen::Matrix<Real, Dim, Dim> R = rotation_of(next);
    bool touched = false;
    for (int d = 0; d < Dim; ++d) {
      if (model.periodic[d]) continue;
      const Real e = extent_along(b, R, d);
      if (!model.open_face[d][0] && next.center[d] - e < model.domain_lo[d]) {
        next.center[d] = model.domain_lo[d] + e;
        next.velocity[d] = std::max<Real>(next.velocity[d], 0);
        touched = true;
      }
      if (!model.open_face[d][1] && next.center[d] + e > model.domain_hi[d]) {
        next.center[d] = model.domain_hi[d] - e;
        next.velocity[d] = std::min<Real>(next.velocity[d], 0);
        touched = true;
      }
    }
    if (touched) ++contacts;
  }
  s->step_body_wall_contacts = contacts;
}

template <int Dim>
BodyAt body_at(const Model<Dim>& model, const std::vector<BodyState<Dim>>& bodies,
               const Vec<Dim>& x) {
  for (size_t k = 0; k < model.bodies.size(); ++k) {
    const CompiledBody<Dim>& b = model.bodies[k];
    const Vec<Dim> d = min_image(model.grid, Vec<Dim>(x - bodies[k].center));
    if (d.squaredNorm() >= b.bound * b.bound) continue;
    const ShapeHit<Dim> hit = shape_hit(b, Vec<Dim>(rotation_of(bodies[k]).transpose() * d));
    if (hit.inside && hit.depth > model.solid_margin) {
      return {.body = static_cast<int>(k), .depth = hit.depth};
    }
  }
  return {};
}

template <int Dim>
void apply_body_contacts(const Model<Dim>& model, const Parallel& par, State<Dim>* s) {
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  // Which particles are inside a body (in parallel), then the rule and the impulses in order.
  std::vector<uint8_t> inside(n, 0);
#pragma omp parallel for num_threads(par.threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    for (size_t k = 0; k < model.bodies.size(); ++k) {
      const Vec<Dim> d = min_image(model.grid, Vec<Dim>(s->x_next[i] - s->bodies_next[k].center));
      if (d.squaredNorm() < model.bodies[k].bound * model.bodies[k].bound) inside[i] = 1;
    }
  }
  int64_t contacts = 0;
  for (int64_t i = 0; i < n; ++i) {
    if (!inside[i]) continue;
    bool moved = false;
    for (size_t k = 0; k < model.bodies.size(); ++k) {
      // One body at a time, so that the impulse goes to the body that gave it.
      const Vec<Dim> v0 = s->v_next[i];
      BodyState<Dim>& b = s->bodies_next[k];
      const CompiledBody<Dim>& cb = model.bodies[k];
      const Vec<Dim> d = min_image(model.grid, Vec<Dim>(s->x_next[i] - b.center));
      if (d.squaredNorm() >= cb.bound * cb.bound) continue;
      const Eigen::Matrix<Real, Dim, Dim> R = rotation_of(b);
      const ShapeHit<Dim> hit = shape_hit(cb, Vec<Dim>(R.transpose() * d));
      if (!hit.inside || hit.depth > model.solid_margin) continue;
      const Vec<Dim> surface = R * hit.surface, normal = R * hit.normal;
      s->x_next[i] += surface - d;
      moved = true;
      const Vec<Dim> vs = b.velocity + cross_omega<Dim>(b.omega, surface);
      const Real vn = (s->v_next[i] - vs).dot(normal);
      if (vn < 0) s->v_next[i] -= vn * normal;
      if (cb.dynamic) {
        const Vec<Dim> J = -s->m[i] * (s->v_next[i] - v0);  // the impulse on the body
        b.velocity += J / cb.mass;
        if constexpr (Dim == 2) {
          b.omega.z() += (surface[0] * J[1] - surface[1] * J[0]) / cb.inertia.z();
        } else {
          const Eigen::Matrix<Real, 3, 3> I = R * cb.inertia.asDiagonal() * R.transpose();
          b.omega += I.inverse() * surface.cross(J);
        }
      }
    }
    if (moved) ++contacts;
  }
  s->step_wall_contacts += contacts;
}

template <int Dim>
std::vector<Real> pack_body_states(const std::vector<BodyState<Dim>>& bodies) {
  std::vector<Real> out;
  for (const BodyState<Dim>& b : bodies) {
    for (int d = 0; d < Dim; ++d) out.push_back(b.center[d]);
    if constexpr (Dim == 2) {
      out.push_back(b.orientation.angle);
    } else {
      for (int k = 0; k < 4; ++k) out.push_back(b.orientation.q.coeffs()[k]);  // x, y, z, w
    }
    for (int d = 0; d < Dim; ++d) out.push_back(b.velocity[d]);
    for (int k = 3 - (Dim == 2 ? 1 : 3); k < 3; ++k) out.push_back(b.omega[k]);
    for (int d = 0; d < Dim; ++d) out.push_back(b.force[d]);
    for (int k = 3 - (Dim == 2 ? 1 : 3); k < 3; ++k) out.push_back(b.torque[k]);
  }
  return out;
}

template <int Dim>
absl::Status unpack_body_states(const Model<Dim>& model, const std::vector<Real>& values,
                                std::vector<BodyState<Dim>>* bodies) {
  const size_t c = body_state_components<Dim>();
  if (values.size() != c * model.bodies.size()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("body_state: %d values, the scene's %d bodies need %d", values.size(),
                        model.bodies.size(), c * model.bodies.size()));
  }
  for (Real v : values) {
    if (!std::isfinite(v)) return absl::InvalidArgumentError("body_state: a value is not finite");
  }
  bodies->assign(model.bodies.size(), BodyState<Dim>{});
  size_t at = 0;
  for (size_t k = 0; k < model.bodies.size(); ++k) {
    BodyState<Dim>& b = (*bodies)[k];
    for (int d = 0; d < Dim; ++d) b.center[d] = values[at++];
    if constexpr (Dim == 2) {
      b.orientation.angle = values[at++];
    } else {
      for (int i = 0; i < 4; ++i) b.orientation.q.coeffs()[i] = values[at++];
      if (std::abs(b.orientation.q.norm() - 1) > 1e-9) {
        return absl::InvalidArgumentError(
            absl::StrFormat("body_state: %s's orientation is not a unit quaternion (norm %g)",
                            model.bodies[k].label, b.orientation.q.norm()));
      }
    }
    for (int d = 0; d < Dim; ++d) b.velocity[d] = values[at++];
    for (int i = 3 - (Dim == 2 ? 1 : 3); i < 3; ++i) b.omega[i] = values[at++];
    for (int d = 0; d < Dim; ++d) b.force[d] = values[at++];
    for (int i = 3 - (Dim == 2 ? 1 : 3); i < 3; ++i) b.torque[i] = values[at++];
  }
  return absl::OkStatus();
}

template <int Dim>
Vec<Dim> total_momentum_with_bodies(const Model<Dim>& model, const State<Dim>& s) {
  Vec<Dim> P = Vec<Dim>::Zero();
  for (size_t i = 0; i < s.num_fluid(); ++i) P += s.m[i] * s.v[i];
  for (size_t k = 0; k < model.bodies.size(); ++k) {
    if (model.bodies[k].dynamic) P += model.bodies[k].mass * s.bodies[k].velocity;
  }
  return P;
}

#define SPH_INSTANTIATE(D)                                                                      \
  template absl::Status compile_bodies<D>(const Scene&, int, Model<D>*);                        \
  template std::vector<BodyState<D>> initial_body_states<D>(const Model<D>&);                   \
  template bool inside_initial_body<D>(const Model<D>&, const Vec<D>&, Real);                   \
  template void prepare_bodies<D>(const Model<D>&, const Parallel&, State<D>*);                 \
  template void add_body_density<D>(const Model<D>&, const Parallel&, State<D>*);               \
  template void add_body_forces<D>(const Model<D>&, const Parallel&, State<D>*);                \
  template void advance_bodies<D>(const Model<D>&, Real, State<D>*);                            \
  template void apply_body_contacts<D>(const Model<D>&, const Parallel&, State<D>*);            \
  template BodyAt body_at<D>(const Model<D>&, const std::vector<BodyState<D>>&, const Vec<D>&); \
  template std::vector<Real> pack_body_states<D>(const std::vector<BodyState<D>>&);             \
  template absl::Status unpack_body_states<D>(const Model<D>&, const std::vector<Real>&,        \
                                              std::vector<BodyState<D>>*);                      \
  template Vec<D> total_momentum_with_bodies<D>(const Model<D>&, const State<D>&);
SPH_INSTANTIATE(2)
SPH_INSTANTIATE(3)
#undef SPH_INSTANTIATE

}  // namespace sph
