// The surface reconstruction against shapes whose surface is known: a box of fluid and an
// ellipsoid (3D), a rectangle and an ellipse (2D), sampled on a lattice at spacing dx as a scene
// samples its blocks. The particles' volume is N dx^d and the exact surface is the shape's.
#include "server/surface/surface.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <vector>

namespace sph::surface {
namespace {

constexpr double kDx = 0.01;

// Lattice points (i + 1/2) dx inside the box [lo, hi) per axis.
std::vector<double> box_particles(int dim, std::array<int, 3> cells, std::array<double, 3> lo) {
  std::vector<double> x;
  const int nz = dim == 3 ? cells[2] : 1;
  for (int k = 0; k < nz; ++k) {
    for (int j = 0; j < cells[1]; ++j) {
      for (int i = 0; i < cells[0]; ++i) {
        x.push_back(lo[0] + (i + 0.5) * kDx);
        x.push_back(lo[1] + (j + 0.5) * kDx);
        if (dim == 3) x.push_back(lo[2] + (k + 0.5) * kDx);
      }
    }
  }
  return x;
}

// Lattice points inside the ellipse / ellipsoid with semi-axes `a` centred at `c`.
std::vector<double> ellipsoid_particles(int dim, std::array<double, 3> a, std::array<double, 3> c) {
  std::vector<double> x;
  const int n = static_cast<int>(std::ceil(std::max({a[0], a[1], a[2]}) / kDx)) + 1;
  const int nz = dim == 3 ? n : 0;
  for (int k = -nz; k <= nz; ++k) {
    for (int j = -n; j <= n; ++j) {
      for (int i = -n; i <= n; ++i) {
        const double p[3] = {(i + 0.5) * kDx, (j + 0.5) * kDx, (k + 0.5) * kDx};
        double g = 0;
        for (int d = 0; d < dim; ++d) g += (p[d] / a[d]) * (p[d] / a[d]);
        if (g >= 1) continue;
        for (int d = 0; d < dim; ++d) x.push_back(c[d] + p[d]);
      }
    }
  }
  return x;
}

// Distance from p to the ellipsoid g(p) = sum (p_d / a_d)^2 - 1 = 0, to first order:
// |g| / |grad g| (its error is O(d^2 / radius of curvature), under 0.01 dx here).
double ellipsoid_distance(int dim, const double* p, std::array<double, 3> a,
                          std::array<double, 3> c) {
  double g = -1, grad2 = 0;
  for (int d = 0; d < dim; ++d) {
    const double q = p[d] - c[d];
    g += (q / a[d]) * (q / a[d]);
    const double dg = 2 * q / (a[d] * a[d]);
    grad2 += dg * dg;
  }
  return std::abs(g) / std::sqrt(grad2);
}

SurfaceMesh reconstruct(const std::vector<double>& x, int dim, const SurfaceParams& params = {},
                        int threads = 2) {
  absl::StatusOr<SurfaceMesh> mesh = reconstruct_surface(x, dim, kDx, params, threads);
  EXPECT_TRUE(mesh.ok()) << mesh.status();
  return mesh.ok() ? *std::move(mesh) : SurfaceMesh{};
}

double particle_volume(const std::vector<double>& x, int dim) {
  return static_cast<double>(x.size() / dim) * std::pow(kDx, dim);
}

TEST(Surface3D, RestingBoxEnclosesTheParticlesVolumeAndIsClosed) {
  const std::vector<double> x = box_particles(3, {30, 20, 16}, {0.1, 0.2, 0.3});
  const SurfaceMesh mesh = reconstruct(x, 3);
  ASSERT_GT(mesh.num_faces(), 1000);
  const double v = enclosed_volume(mesh), v0 = particle_volume(x, 3);
  EXPECT_NEAR(v / v0, 1.0, 0.03) << "mesh " << v << " m^3, particles " << v0 << " m^3";
  EXPECT_EQ(count_open_edges(mesh), 0);
  // Flat faces at half a spacing past the outer particles: x in [0.1, 0.4] etc.
  double lo[3] = {1e9, 1e9, 1e9}, hi[3] = {-1e9, -1e9, -1e9};
  for (int64_t i = 0; i < mesh.num_vertices(); ++i) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], mesh.vertices[3 * i + a]);
      hi[a] = std::max(hi[a], mesh.vertices[3 * i + a]);
    }
  }
  const double want_lo[3] = {0.1, 0.2, 0.3}, want_hi[3] = {0.4, 0.4, 0.46};
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(lo[a], want_lo[a], 0.25 * kDx) << "axis " << a;
    EXPECT_NEAR(hi[a], want_hi[a], 0.25 * kDx) << "axis " << a;
  }
}

TEST(Surface3D, EllipsoidWithinHalfASpacingOfTheExactShape) {
  const std::array<double, 3> a = {0.15, 0.1, 0.08}, c = {0.5, 0.4, 0.3};
  const std::vector<double> x = ellipsoid_particles(3, a, c);
  const SurfaceMesh mesh = reconstruct(x, 3);
  ASSERT_GT(mesh.num_faces(), 1000);
  EXPECT_NEAR(enclosed_volume(mesh) / particle_volume(x, 3), 1.0, 0.03);
  const double exact = 4.0 / 3.0 * M_PI * a[0] * a[1] * a[2];
  EXPECT_NEAR(enclosed_volume(mesh) / exact, 1.0, 0.03);
  EXPECT_EQ(count_open_edges(mesh), 0);
  double worst = 0;
  for (int64_t i = 0; i < mesh.num_vertices(); ++i) {
    worst = std::max(worst, ellipsoid_distance(3, &mesh.vertices[3 * i], a, c));
  }
  EXPECT_LT(worst, 0.5 * kDx);
  // Outward normals: the triangles' winding gives a positive volume.
  EXPECT_GT(enclosed_volume(mesh), 0);
}

TEST(Surface3D, AdaptiveMeshHasFewerTrianglesAndTheSameVolume) {
  const std::vector<double> x = box_particles(3, {30, 20, 16}, {0, 0, 0});
  const SurfaceMesh uniform = reconstruct(x, 3);
  SurfaceParams p;
  p.adaptivity = 0.2;
  const SurfaceMesh adaptive = reconstruct(x, 3, p);
  std::printf("adaptivity 0.2: %lld triangles (uniform %lld), volume ratio %.4f, open edges %lld\n",
              static_cast<long long>(adaptive.num_faces()),
              static_cast<long long>(uniform.num_faces()),
              enclosed_volume(adaptive) / particle_volume(x, 3),
              static_cast<long long>(count_open_edges(adaptive)));
  EXPECT_LT(adaptive.num_faces(), uniform.num_faces() / 2);
  EXPECT_NEAR(enclosed_volume(adaptive) / particle_volume(x, 3), 1.0, 0.03);
}

TEST(Surface3D, SameMeshOnAnyThreadCount) {
  const std::vector<double> x = ellipsoid_particles(3, {0.12, 0.09, 0.07}, {0, 0, 0});
  const SurfaceMesh one = reconstruct(x, 3, {}, 1);
  for (int threads : {2, 3, 8}) {
    const SurfaceMesh many = reconstruct(x, 3, {}, threads);
    EXPECT_EQ(one.vertices, many.vertices) << threads << " threads";
    EXPECT_EQ(one.faces, many.faces) << threads << " threads";
  }
}

TEST(Surface3D, TwoDropsGiveTwoClosedSurfaces) {
  std::vector<double> x = ellipsoid_particles(3, {0.05, 0.05, 0.05}, {0, 0, 0});
  const std::vector<double> y = ellipsoid_particles(3, {0.05, 0.05, 0.05}, {0.2, 0, 0});
  const double v0 = particle_volume(x, 3) + particle_volume(y, 3);
  x.insert(x.end(), y.begin(), y.end());
  const SurfaceMesh mesh = reconstruct(x, 3);
  EXPECT_EQ(count_open_edges(mesh), 0);
  EXPECT_NEAR(enclosed_volume(mesh) / v0, 1.0, 0.03);
  // Each drop's vertices lie on its own sphere.
  for (int64_t i = 0; i < mesh.num_vertices(); ++i) {
    const double* p = &mesh.vertices[3 * i];
    const double cx = p[0] < 0.1 ? 0.0 : 0.2;
    EXPECT_NEAR(std::hypot(p[0] - cx, p[1], p[2]), 0.05, 0.5 * kDx);
  }
}

TEST(Surface3D, SmoothingOffStillGivesTheVolume) {
  const std::vector<double> x = box_particles(3, {30, 20, 16}, {0, 0, 0});
  SurfaceParams p;
  p.smoothing_iterations = 0;
  const SurfaceMesh mesh = reconstruct(x, 3, p);
  EXPECT_NEAR(enclosed_volume(mesh) / particle_volume(x, 3), 1.0, 0.03);
  EXPECT_EQ(count_open_edges(mesh), 0);
}

TEST(Surface2D, RestingRectangleEnclosesTheParticlesAreaAndIsClosed) {
  const std::vector<double> x = box_particles(2, {40, 25, 1}, {0.1, 0.05, 0});
  const SurfaceMesh mesh = reconstruct(x, 2);
  EXPECT_EQ(mesh.dimension, 2);
  ASSERT_GT(mesh.num_faces(), 100);
  EXPECT_NEAR(enclosed_volume(mesh) / particle_volume(x, 2), 1.0, 0.03);
  EXPECT_EQ(count_open_edges(mesh), 0);
}

TEST(Surface2D, EllipseWithinHalfASpacingOfTheExactShape) {
  const std::array<double, 3> a = {0.2, 0.12, 0}, c = {0.5, 0.5, 0};
  const std::vector<double> x = ellipsoid_particles(2, a, c);
  const SurfaceMesh mesh = reconstruct(x, 2);
  ASSERT_GT(mesh.num_faces(), 100);
  EXPECT_NEAR(enclosed_volume(mesh) / particle_volume(x, 2), 1.0, 0.03);
  EXPECT_NEAR(enclosed_volume(mesh) / (M_PI * a[0] * a[1]), 1.0, 0.03);
  EXPECT_EQ(count_open_edges(mesh), 0);
  double worst = 0;
  for (int64_t i = 0; i < mesh.num_vertices(); ++i) {
    worst = std::max(worst, ellipsoid_distance(2, &mesh.vertices[2 * i], a, c));
  }
  EXPECT_LT(worst, 0.5 * kDx);
}

TEST(Surface2D, SamePolylineOnAnyThreadCount) {
  const std::vector<double> x = ellipsoid_particles(2, {0.2, 0.1, 0}, {0, 0, 0});
  const SurfaceMesh one = reconstruct(x, 2, {}, 1);
  const SurfaceMesh two = reconstruct(x, 2, {}, 2);
  EXPECT_EQ(one.vertices, two.vertices);
  EXPECT_EQ(one.faces, two.faces);
  // sphd's elliptical drop at dx = 0.05 (a unit circle, 1 256 particles; the smoothing's
  // threads once gave its vertices differing by up to 5e-4 dx from run to run): the same on
  // every run.
  std::vector<double> y;
  const double dx = 0.05;
  for (int i = -20; i < 20; ++i) {
    for (int j = -20; j < 20; ++j) {
      const double px = (i + 0.5) * dx, py = (j + 0.5) * dx;
      if (px * px + py * py < 1) y.insert(y.end(), {px, py});
    }
  }
  auto drop = [&](int threads) {
    absl::StatusOr<SurfaceMesh> m = reconstruct_surface(y, 2, dx, {}, threads);
    EXPECT_TRUE(m.ok()) << m.status();
    return m.ok() ? *std::move(m) : SurfaceMesh{};
  };
  const SurfaceMesh ref = drop(1);
  for (int run = 0; run < 6; ++run) {
    const SurfaceMesh again = drop(run % 2 == 0 ? 2 : 8);
    EXPECT_EQ(ref.vertices, again.vertices) << "run " << run;
    EXPECT_EQ(ref.faces, again.faces) << "run " << run;
  }
}

// The cases docs/surfaces.md's memory table measured in sphd: the band's cells counted.
TEST(Surface, CostCountsTheBandsCells) {
  auto cost = [](int dim, std::array<int, 3> n, double voxel) {
    std::vector<double> x = box_particles(dim, n, {0.1, 0.1, 0.1});
    SurfaceParams p;
    p.voxel_factor = voxel;
    const SurfaceCost c = estimate_surface_cost(x, dim, kDx, p);
    std::printf("%dD %d x %d x %d, voxel %g: %lld cells, %.1f MB\n", dim, n[0], n[1], n[2], voxel,
                static_cast<long long>(c.boundary_cells), c.bytes / 1e6);
    return c;
  };
  // A 46^3 block at the default voxel: 12^3 cells of 4 dx, 10^3 inside, 6 x 12^2 outside.
  EXPECT_EQ(cost(3, {46, 46, 46}, 0.5).boundary_cells, 12 * 12 * 12 - 10 * 10 * 10 + 6 * 144);
  cost(3, {46, 46, 46}, 0.25);
  cost(3, {100, 100, 100}, 0.5);
  cost(3, {60, 40, 30}, 1.0);
  // 2D, 316^2: 79^2 cells and 4 x 79 outside on both faces; the band's 312 + 316 cells on the
  // sides of a slab of 15 dx, 4 cells deep.
  EXPECT_EQ(cost(2, {316, 316, 1}, 0.5).boundary_cells, 2 * (79 * 79 + 316) + (312 + 316) * 4);
  cost(2, {200, 200, 1}, 0.5);
  EXPECT_EQ(estimate_surface_cost({}, 3, kDx, {}).bytes, 0);
}

TEST(Surface, NoParticlesGiveAnEmptySurface) {
  for (int dim : {2, 3}) {
    const SurfaceMesh mesh = reconstruct({}, dim);
    EXPECT_EQ(mesh.num_vertices(), 0);
    EXPECT_EQ(mesh.num_faces(), 0);
  }
}

TEST(Surface, BadInputIsAnErrorNamingIt) {
  const std::vector<double> x = {0, 0, 0, 0.01, 0, 0};
  auto message = [&](std::vector<double> pos, int dim, double dx, SurfaceParams p) {
    absl::StatusOr<SurfaceMesh> m = reconstruct_surface(pos, dim, dx, p, 1);
    EXPECT_FALSE(m.ok());
    return m.ok() ? std::string() : std::string(m.status().message());
  };
  SurfaceParams p;
  EXPECT_EQ(message(x, 4, kDx, p), "dimension: must be 2 or 3, got 4");
  EXPECT_EQ(message(x, 3, 0, p), "spacing: must be a positive finite length, got 0");
  p.voxel_factor = 0.1;
  EXPECT_EQ(message(x, 3, kDx, p), "voxel_factor: must be in [0.2, 2], got 0.1");
  p = {};
  p.smoothing_iterations = -1;
  EXPECT_EQ(message(x, 3, kDx, p), "smoothing_iterations: must be in [0, 50], got -1");
  p = {};
  p.adaptivity = NAN;
  EXPECT_EQ(message(x, 3, kDx, p), "adaptivity: must be in [0, 1], got nan");
  p = {};
  std::vector<double> bad = x;
  bad[4] = INFINITY;
  EXPECT_EQ(message(bad, 3, kDx, p), "positions: particle 1 has a non-finite coordinate");
  bad[4] = 1e9;
  EXPECT_NE(message(bad, 3, kDx, p).find("along axis 1"), std::string::npos);
  EXPECT_EQ(validate_surface_params(p, "surface.").ok(), true);
  p.radius_factor = 0.3;
  EXPECT_EQ(validate_surface_params(p, "surface.").message(),
            "surface.radius_factor: must be in [0.5, 4], got 0.3");
}

}  // namespace
}  // namespace sph::surface
