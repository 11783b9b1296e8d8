#include "server/engine/sampling.h"

#include <cmath>
#include <numbers>
#include <type_traits>

namespace sph {
namespace {

int64_t lattice_count(Real extent, Real dx) {
  return std::max<int64_t>(1, static_cast<int64_t>(std::floor(extent / dx + 1e-6)));
}

// Visits every point of the Dim-dimensional lattice given by per-axis coordinate lists.
template <int Dim, class Fn>
void for_each_lattice_point(const std::array<std::vector<Real>, Dim>& coords, Fn&& fn) {
  std::array<size_t, Dim> k{};
  Vec<Dim> p;
  for (int d = 0; d < Dim; ++d) {
    if (coords[d].empty()) return;
  }
  while (true) {
    for (int d = 0; d < Dim; ++d) p[d] = coords[d][k[d]];
    fn(p, k);
    int d = 0;
    while (d < Dim && ++k[d] == coords[d].size()) k[d++] = 0;
    if (d == Dim) return;
  }
}

template <int Dim>
bool inside_obstacle(const Vec<Dim>& p, const std::vector<SolidBox>& obstacles, Real grow) {
  for (const auto& ob : obstacles) {
    bool in = true;
    for (int d = 0; d < Dim && in; ++d) {
      in = p[d] > ob.box.lo[d] - grow && p[d] < ob.box.hi[d] + grow;
    }
    if (in) return true;
  }
  return false;
}

}  // namespace

template <int Dim>
void sample_fluid_block(const FluidBlock& block, Real dx, Real mass,
                        const std::vector<SolidBox>& obstacles, VecArray<Dim>* x, VecArray<Dim>* v,
                        RealArray* m, RealArray* p_init) {
  std::array<std::vector<Real>, Dim> coords;
  Vec<Dim> centre;
  const BoxShape* box = std::get_if<BoxShape>(&block.shape);
  const SphereShape* sphere = std::get_if<SphereShape>(&block.shape);
  const Real radius = sphere ? sphere->radius : 0;
  if (box) {
    for (int d = 0; d < Dim; ++d) {
      const Real lo = box->lo[d], hi = box->hi[d];
      const int64_t n = static_cast<int64_t>(std::floor((hi - lo) / dx + 1e-6));
      for (int64_t k = 0; k < n; ++k) coords[d].push_back(lo + (k + 0.5) * dx);
      centre[d] = 0.5 * (lo + hi);
    }
  } else {
    const int64_t n = static_cast<int64_t>(std::floor(radius / dx + 1e-6));
    for (int d = 0; d < Dim; ++d) {
      centre[d] = sphere->center[d];
      for (int64_t k = -n; k <= n; ++k) coords[d].push_back(sphere->center[d] + k * dx);
    }
  }
  Eigen::Matrix<Real, Dim, Dim> G;
  for (int r = 0; r < Dim; ++r) {
    for (int c = 0; c < Dim; ++c) G(r, c) = block.velocity_gradient[3 * r + c];
  }
  const Vec<Dim> v0 = to_vec<Dim>(block.velocity);
  // Taylor-Green vortex, relative to the block's lower corner.
  const Real tg_u = block.taylor_green ? block.taylor_green->speed : 0;
  Vec<Dim> corner = centre;
  Real tg_l = block.taylor_green ? block.taylor_green->wavelength : 0;
  if (box) {
    corner = to_vec<Dim>(box->lo);
    if (tg_l == 0) tg_l = box->hi.x - box->lo.x;
  } else {
    for (int d = 0; d < Dim; ++d) corner[d] = sphere->center[d] - radius;
    if (tg_l == 0) tg_l = 2 * radius;
  }
  const Real k = 2 * std::numbers::pi / tg_l;
  const Real r2 = radius * radius * (1 + 1e-12);
  const auto inside = [&](const Vec<Dim>& p) {
    if (sphere && (p - centre).squaredNorm() > r2) return false;
    return !inside_obstacle<Dim>(p, obstacles, 0.5 * dx);
  };
  // Counted first, so the model's arrays hold exactly its particles (growing by doubling, they
  // held up to twice that; the memory estimate counts them at their size). The extra pass costs
  // what the obstacle test does.
  size_t count = 0;
  for_each_lattice_point<Dim>(coords, [&](const Vec<Dim>& p, const auto&) { count += inside(p); });
  x->reserve(x->size() + count);
  v->reserve(v->size() + count);
  m->reserve(m->size() + count);
  if (p_init) p_init->reserve(p_init->size() + count);
  for_each_lattice_point<Dim>(coords, [&](const Vec<Dim>& p, const auto&) {
    if (!inside(p)) return;
    x->push_back(p);
    Vec<Dim> vel = v0 + G * (p - centre);
    Real pressure = 0;
    if (tg_u != 0) {
      const Real a = k * (p[0] - corner[0]), b = k * (p[1] - corner[1]);
      vel[0] += -tg_u * std::cos(a) * std::sin(b);
      vel[1] += tg_u * std::sin(a) * std::cos(b);
      // The vortex's own pressure field, per unit rest density (times rho0 by the caller).
      pressure = -0.25 * tg_u * tg_u * (std::cos(2 * a) + std::cos(2 * b));
    }
    if (p_init) p_init->push_back(pressure);
    v->push_back(vel);
    m->push_back(mass);
  });
}

template <int Dim>
void sample_wall_layers(const Vec<Dim>& lo, const Vec<Dim>& hi,
                        const std::array<std::array<bool, 2>, Dim>& walls, Real dx, int layers,
                        VecArray<Dim>* x) {
  std::array<std::vector<Real>, Dim> coords;
  // Per axis: the interior lattice, plus the wall layers on both sides of a wall axis. A point
  // is a wall particle when any of its coordinates lies in a wall layer.
  std::array<std::vector<bool>, Dim> in_wall;
  bool any_wall = false;
  for (int d = 0; d < Dim; ++d) {
    const int64_t n = lattice_count(hi[d] - lo[d], dx);
    const Real pitch = (hi[d] - lo[d]) / n;
    if (walls[d][0]) {
      any_wall = true;
      for (int k = layers - 1; k >= 0; --k) {
        coords[d].push_back(lo[d] - (k + 0.5) * dx);
        in_wall[d].push_back(true);
      }
    }
    for (int64_t k = 0; k < n; ++k) {
      coords[d].push_back(lo[d] + (k + 0.5) * pitch);
      in_wall[d].push_back(false);
    }
    if (walls[d][1]) {
      any_wall = true;
      for (int k = 0; k < layers; ++k) {
        coords[d].push_back(hi[d] + (k + 0.5) * dx);
        in_wall[d].push_back(true);
      }
    }
  }
  if (!any_wall) return;
  for_each_lattice_point<Dim>(coords, [&](const Vec<Dim>& p, const std::array<size_t, Dim>& k) {
    bool wall = false;
    for (int d = 0; d < Dim; ++d) wall |= in_wall[d][k[d]];
    if (wall) x->push_back(p);
  });
}

template <int Dim>
void sample_box_shell(const Vec<Dim>& lo, const Vec<Dim>& hi, Real dx, int layers,
                      VecArray<Dim>* x) {
  std::array<std::vector<Real>, Dim> coords;
  std::array<int64_t, Dim> n;
  for (int d = 0; d < Dim; ++d) {
    n[d] = lattice_count(hi[d] - lo[d], dx);
    const Real pitch = (hi[d] - lo[d]) / n[d];
    for (int64_t k = 0; k < n[d]; ++k) coords[d].push_back(lo[d] + (k + 0.5) * pitch);
  }
  for_each_lattice_point<Dim>(coords, [&](const Vec<Dim>& p, const std::array<size_t, Dim>& k) {
    int64_t depth = INT64_MAX;  // lattice layers to the nearest face
    for (int d = 0; d < Dim; ++d) {
      depth = std::min<int64_t>(depth, std::min<int64_t>(k[d], n[d] - 1 - k[d]));
    }
    if (depth < layers) x->push_back(p);
  });
}

template <int Dim>
void apply_hydrostatic_masses(const FluidBlock& block, const Vec<Dim>& gravity, const Eos& eos,
                              Real rho0, size_t begin, const VecArray<Dim>& x, RealArray* m) {
  const Real g = gravity.norm();
  if (g == 0) return;
  const Vec<Dim> up = -gravity / g;
  // Height of the block's top along `up`: the highest corner of the box or the top of the ball.
  Real top;
  if (const auto* box = std::get_if<BoxShape>(&block.shape)) {
    top = 0;
    for (int d = 0; d < Dim; ++d) top += up[d] * (up[d] > 0 ? box->hi[d] : box->lo[d]);
  } else {
    const auto& sphere = std::get<SphereShape>(block.shape);
    top = up.dot(to_vec<Dim>(sphere.center)) + sphere.radius;
  }
  for (size_t i = begin; i < x.size(); ++i) {
    const Real p = rho0 * g * std::max<Real>(0, top - up.dot(x[i]));
    (*m)[i] *= density_at_pressure(eos, p) / rho0;
  }
}

// The coordinates of a lattice of pitch dx around the origin that covers a kernel's support.
template <int Dim>
std::array<std::vector<Real>, Dim> lattice_around_origin(Real support, Real dx) {
  const int K = static_cast<int>(std::ceil(support / dx)) + 1;
  std::array<std::vector<Real>, Dim> coords;
  for (int d = 0; d < Dim; ++d) {
    for (int k = -K; k <= K; ++k) coords[d].push_back(k * dx);
  }
  return coords;
}

template <int Dim>
Real lattice_mass(const Kernel<Dim>& kernel, Real dx, Real rho0) {
  return std::visit(
      [&](const auto& W) {
        const auto coords = lattice_around_origin<Dim>(W.support(), dx);
        Real sum = 0;
        for_each_lattice_point<Dim>(coords,
                                    [&](const Vec<Dim>& p, const auto&) { sum += W.W(p.norm()); });
        return rho0 / sum;
      },
      kernel);
}

template <int Dim>
Real lattice_laplacian_factor(const Kernel<Dim>& kernel, Real dx, Real eps_h2) {
  static_assert(Dim >= 2, "the test field varies across the flow");
  const Real volume = lattice_mass(kernel, dx, 1);  // V_j = 1 / sum_k W(|k| dx)
  return std::visit(
      [&](const auto& W) {
        const auto coords = lattice_around_origin<Dim>(W.support(), dx);
        // At the origin i: v_i = 0, r_ij = -x_j, v_ij . r_ij = x_j y_j^2 / 2, grad W_ij = -F x_j.
        Real sum = 0;
        for_each_lattice_point<Dim>(coords, [&](const Vec<Dim>& p, const auto&) {
          const Real r2 = p.squaredNorm();
          if (r2 == 0) return;
          const Real F = W.grad_factor(std::sqrt(r2));
          sum += -(p[0] * p[1] * p[1] / 2) / (r2 + eps_h2) * F * p[0];
        });
        return 2 * (Dim + 2) * sum * volume;
      },
      kernel);
}

template <int Dim>
Real lattice_gradient_factor(const Kernel<Dim>& kernel, Real dx) {
  const Real volume = lattice_mass(kernel, dx, 1);
  return std::visit(
      [&](const auto& W) {
        const auto coords = lattice_around_origin<Dim>(W.support(), dx);
        // At the origin i: f_i = 0, f_j = x_j, r_ij = -x_j, grad W_ij = -F x_j; the x component.
        Real sum = 0;
        for_each_lattice_point<Dim>(coords, [&](const Vec<Dim>& p, const auto&) {
          const Real r2 = p.squaredNorm();
          if (r2 == 0) return;
          sum += p[0] * (-W.grad_factor(std::sqrt(r2)) * p[0]);
        });
        return sum * volume;
      },
      kernel);
}

template <int Dim>
void compute_akinci_weights(const Kernel<Dim>& kernel, const GridGeometry<Dim>& grid, Real rho0,
                            SolidParticles<Dim>* solids) {
  std::visit(
      [&](const auto& W) {
        const Real h2 = W.support() * W.support();
        const size_t n = solids->size();
        RealArray psi(n);
#pragma omp parallel for schedule(static)
        for (size_t b = 0; b < n; ++b) {
          Real sum = 0;
          for_each_neighbor_cell<Dim>(grid, solids->cells, solids->x[b],
                                      [&](uint32_t begin, uint32_t end, const Vec<Dim>& xq) {
                                        for (uint32_t k = begin; k < end; ++k) {
                                          const Real r2 = (xq - solids->x[k]).squaredNorm();
                                          if (r2 < h2) sum += W.W(std::sqrt(r2));
                                        }
                                      });
          psi[b] = rho0 / sum;
        }
        solids->psi = std::move(psi);
      },
      kernel);
}

#define SPH_INSTANTIATE(D)                                                                         \
  template void sample_fluid_block<D>(const FluidBlock&, Real, Real, const std::vector<SolidBox>&, \
                                      VecArray<D>*, VecArray<D>*, RealArray*, RealArray*);         \
  template void sample_wall_layers<D>(const Vec<D>&, const Vec<D>&,                                \
                                      const std::array<std::array<bool, 2>, D>&, Real, int,        \
                                      VecArray<D>*);                                               \
  template void sample_box_shell<D>(const Vec<D>&, const Vec<D>&, Real, int, VecArray<D>*);        \
  template void apply_hydrostatic_masses<D>(const FluidBlock&, const Vec<D>&, const Eos&, Real,    \
                                            size_t, const VecArray<D>&, RealArray*);               \
  template Real lattice_mass<D>(const Kernel<D>&, Real, Real);                                     \
  template Real lattice_laplacian_factor<D>(const Kernel<D>&, Real, Real);                         \
  template Real lattice_gradient_factor<D>(const Kernel<D>&, Real);                                \
  template void compute_akinci_weights<D>(const Kernel<D>&, const GridGeometry<D>&, Real,          \
                                          SolidParticles<D>*);
SPH_INSTANTIATE(2)
SPH_INSTANTIATE(3)
#undef SPH_INSTANTIATE

}  // namespace sph
