#include "server/surface/surface.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/ChangeBackground.h>
#include <openvdb/tools/FastSweeping.h>
#include <openvdb/tools/LevelSetFilter.h>
#include <openvdb/tools/ParticlesToLevelSet.h>
#include <openvdb/tools/Prune.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "absl/strings/str_format.h"

namespace sph::surface {
namespace {

// The particle list ParticlesToLevelSet reads (its ParticleList concept): positions in metres;
// 2D particles are repeated on `layers` planes z = (k - layers / 2) dz.
class ParticleList {
 public:
  using PosType = openvdb::Vec3R;
  ParticleList(std::span<const double> x, int dim, int layers, double dz)
      : x_(x), dim_(dim), layers_(layers), dz_(dz), n_(x.size() / static_cast<size_t>(dim)) {}
  size_t size() const { return n_ * static_cast<size_t>(layers_); }
  void getPos(size_t k, openvdb::Vec3R& p) const {
    const size_t i = k % n_;
    const double* xi = x_.data() + i * static_cast<size_t>(dim_);
    if (dim_ == 3) {
      p = openvdb::Vec3R(xi[0], xi[1], xi[2]);
    } else {
      const int layer = static_cast<int>(k / n_) - layers_ / 2;
      p = openvdb::Vec3R(xi[0], xi[1], layer * dz_);
    }
  }
  void getPosRad(size_t k, openvdb::Vec3R& p, openvdb::Real& r) const {
    getPos(k, p);
    r = radius;
  }
  double radius = 0;

 private:
  std::span<const double> x_;
  int dim_;
  int layers_;
  double dz_;
  size_t n_;
};

absl::Status range_error(const char* prefix, const char* name, double lo, double hi, double got) {
  return absl::InvalidArgumentError(
      absl::StrFormat("%s%s: must be in [%g, %g], got %g", prefix, name, lo, hi, got));
}

// Marching squares on the z = 0 voxel slice of `grid` at level `iso` (inside: value < iso).
// Segments run with the inside on their left; a vertex on a voxel edge is shared by the two cells
// beside it.
void contour_slice(const openvdb::FloatGrid& grid, float iso, SurfaceMesh* mesh) {
  const openvdb::CoordBBox box = grid.evalActiveVoxelBoundingBox();
  if (box.empty()) return;
  const double v = grid.voxelSize()[0];
  auto acc = grid.getConstAccessor();
  const int i0 = box.min().x() - 1, i1 = box.max().x() + 1;
  const int j0 = box.min().y() - 1, j1 = box.max().y() + 1;
  const int64_t nx = i1 - i0 + 1;
  // The values of rows j and j + 1.
  std::vector<float> row0(nx), row1(nx);
  auto read_row = [&](int j, std::vector<float>* row) {
    for (int i = i0; i <= i1; ++i) (*row)[i - i0] = acc.getValue(openvdb::Coord(i, j, 0)) - iso;
  };
  // Vertex index per voxel edge: key = ((j - j0) * nx + (i - i0)) * 2 + (0 along x, 1 along y).
  std::unordered_map<int64_t, uint32_t> edge_vertex;
  auto vertex_on = [&](int i, int j, int along_y, float fa, float fb) -> uint32_t {
    const int64_t key = ((int64_t{j - j0} * nx) + (i - i0)) * 2 + along_y;
    auto [it, inserted] = edge_vertex.try_emplace(key, 0);
    if (inserted) {
      it->second = static_cast<uint32_t>(mesh->vertices.size() / 2);
      const double t = static_cast<double>(fa) / (static_cast<double>(fa) - fb);
      mesh->vertices.push_back((i + (along_y ? 0.0 : t)) * v);
      mesh->vertices.push_back((j + (along_y ? t : 0.0)) * v);
    }
    return it->second;
  };
  read_row(j0, &row1);
  for (int j = j0; j < j1; ++j) {
    std::swap(row0, row1);
    read_row(j + 1, &row1);
    for (int i = i0; i < i1; ++i) {
      // Corners counter-clockwise from (i, j); edge e runs from corner e to corner e + 1.
      const float f[4] = {row0[i - i0], row0[i + 1 - i0], row1[i + 1 - i0], row1[i - i0]};
      const bool in[4] = {f[0] < 0, f[1] < 0, f[2] < 0, f[3] < 0};
      if (in[0] == in[1] && in[1] == in[2] && in[2] == in[3]) continue;
      auto edge_vertex_of = [&](int e) -> uint32_t {
        switch (e) {
          case 0:
            return vertex_on(i, j, 0, f[0], f[1]);
          case 1:
            return vertex_on(i + 1, j, 1, f[1], f[2]);
          case 2:
            return vertex_on(i, j + 1, 0, f[3], f[2]);
          default:
            return vertex_on(i, j, 1, f[0], f[3]);
        }
      };
      // Edges leaving the inside (in -> out) and entering it (out -> in), in walk order.
      int exits[2], entries[2], ne = 0, nn = 0;
      for (int e = 0; e < 4; ++e) {
        if (in[e] && !in[(e + 1) % 4]) exits[ne++] = e;
        if (!in[e] && in[(e + 1) % 4]) entries[nn++] = e;
      }
      auto add = [&](int a, int b) {
        mesh->faces.push_back(edge_vertex_of(a));
        mesh->faces.push_back(edge_vertex_of(b));
      };
      if (ne == 1) {
        add(exits[0], entries[0]);
        continue;
      }
      // A saddle: the centre (mean of the corners) decides whether the inside corners connect.
      const bool centre_in = (f[0] + f[1] + f[2] + f[3]) < 0;
      for (int s = 0; s < 2; ++s) {
        const int a = exits[s];
        const int next_entry = (a + 1) % 4;  // entries follow exits around a saddle
        const int prev_entry = (a + 3) % 4;
        add(a, centre_in ? next_entry : prev_entry);
      }
    }
  }
}

// Layers of a 2D run's slab on each side of z = 0: deep enough that neither its ends' rounding
// nor the smoothing reaches z = 0.
int slab_half_layers(const SurfaceParams& p, double spacing) {
  const double v = p.voxel_factor * spacing, r = p.radius_factor * spacing;
  const double closing = p.closing_factor * spacing;
  return static_cast<int>(std::ceil((r + closing + (p.smoothing_iterations + 4) * v) / spacing)) +
         1;
}

// Peak resident bytes per band cell and per particle (estimate_surface_cost), fitted to sphd's
// peak RSS with 2 threads per session at the default radius and closing (docs/surfaces.md,
// "Memory").
constexpr double kBytesPerBandCell3D = 16e3;
constexpr double kBytesPerParticle3D = 100;
constexpr double kBytesPerBandCell2D = 20e3;

}  // namespace

SurfaceCost estimate_surface_cost(std::span<const double> positions, int dim, double spacing,
                                  const SurfaceParams& params) {
  SurfaceCost cost;
  const size_t n = positions.size() / static_cast<size_t>(dim);
  if (n == 0 || (dim != 2 && dim != 3) || !(spacing > 0)) return cost;
  const double cell = 8 * params.voxel_factor * spacing;  // an OpenVDB leaf node's edge
  // Cells relative to the lowest one; positions span at most 2^20 voxels (reconstruct_surface),
  // so 2^17 cells plus a margin: 20 bits per axis.
  std::array<double, 3> lo = {0, 0, 0};
  for (int a = 0; a < dim; ++a) {
    lo[a] = INFINITY;
    for (size_t i = 0; i < n; ++i) lo[a] = std::min(lo[a], positions[i * dim + a]);
  }
  auto key = [](int64_t i, int64_t j, int64_t k) { return (i << 40) | (j << 20) | k; };
  std::vector<int64_t> cells(n);
  for (size_t i = 0; i < n; ++i) {
    int64_t c[3] = {0, 0, 0};
    for (int a = 0; a < dim; ++a) {
      c[a] = 1 + static_cast<int64_t>(std::floor((positions[i * dim + a] - lo[a]) / cell));
      c[a] = std::clamp<int64_t>(c[a], 1, (1 << 20) - 2);
    }
    cells[i] = key(c[0], c[1], c[2]);
  }
  std::sort(cells.begin(), cells.end());
  cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
  auto has = [&](int64_t k) { return std::binary_search(cells.begin(), cells.end(), k); };
  // The band's cells: the occupied ones with an empty face neighbour, and those neighbours.
  std::vector<int64_t> empty_neighbours;
  int64_t boundary = 0;
  for (int64_t c : cells) {
    const int64_t i = c >> 40, j = (c >> 20) & 0xfffff, k = c & 0xfffff;
    int64_t around[6] = {key(i - 1, j, k), key(i + 1, j, k), key(i, j - 1, k),
                         key(i, j + 1, k), key(i, j, k - 1), key(i, j, k + 1)};
    bool edge = false;
    for (int e = 0; e < 2 * dim; ++e) {
      if (!has(around[e])) {
        edge = true;
        empty_neighbours.push_back(around[e]);
      }
    }
    boundary += edge;
  }
  std::sort(empty_neighbours.begin(), empty_neighbours.end());
  const int64_t outside = static_cast<int64_t>(
      std::unique(empty_neighbours.begin(), empty_neighbours.end()) - empty_neighbours.begin());
  const int64_t shell = boundary + outside;
  if (dim == 3) {
    cost.boundary_cells = shell;
    cost.bytes = static_cast<double>(shell) * kBytesPerBandCell3D +
                 static_cast<double>(n) * kBytesPerParticle3D;
  } else {
    // The slab: its two faces over the outline's cells and their neighbours, and its sides.
    const double depth = (2 * slab_half_layers(params, spacing) + 1) * spacing;
    const int64_t depth_cells = static_cast<int64_t>(std::ceil(depth / cell));
    cost.boundary_cells = 2 * (static_cast<int64_t>(cells.size()) + outside) + shell * depth_cells;
    cost.bytes = static_cast<double>(cost.boundary_cells) * kBytesPerBandCell2D;
  }
  return cost;
}

absl::Status validate_surface_params(const SurfaceParams& p, const char* prefix) {
  if (!(p.voxel_factor >= 0.2 && p.voxel_factor <= 2)) {
    return range_error(prefix, "voxel_factor", 0.2, 2, p.voxel_factor);
  }
  if (!(p.radius_factor >= 0.5 && p.radius_factor <= 4)) {
    return range_error(prefix, "radius_factor", 0.5, 4, p.radius_factor);
  }
  if (p.radius_factor < p.voxel_factor) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%sradius_factor: must be at least voxel_factor (%g, a sphere of one voxel), got %g",
        prefix, p.voxel_factor, p.radius_factor));
  }
  if (!(p.closing_factor >= 0 && p.closing_factor <= 4)) {
    return range_error(prefix, "closing_factor", 0, 4, p.closing_factor);
  }
  if (p.smoothing_iterations < 0 || p.smoothing_iterations > 50) {
    return range_error(prefix, "smoothing_iterations", 0, 50, p.smoothing_iterations);
  }
  if (!(p.adaptivity >= 0 && p.adaptivity <= 1)) {
    return range_error(prefix, "adaptivity", 0, 1, p.adaptivity);
  }
  return absl::OkStatus();
}

absl::StatusOr<SurfaceMesh> reconstruct_surface(std::span<const double> positions, int dim,
                                                double spacing, const SurfaceParams& params,
                                                int threads) {
  if (dim != 2 && dim != 3) {
    return absl::InvalidArgumentError(absl::StrFormat("dimension: must be 2 or 3, got %d", dim));
  }
  if (!(spacing > 0) || !std::isfinite(spacing)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("spacing: must be a positive finite length, got %g", spacing));
  }
  if (absl::Status st = validate_surface_params(params); !st.ok()) return st;
  if (positions.size() % static_cast<size_t>(dim) != 0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "positions: %d values is not a multiple of the dimension %d", positions.size(), dim));
  }
  SurfaceMesh mesh;
  mesh.dimension = dim;
  const double v = params.voxel_factor * spacing;
  const double r = params.radius_factor * spacing;
  mesh.voxel_size = v;
  mesh.radius = r;
  const size_t n = positions.size() / static_cast<size_t>(dim);
  if (n == 0) return mesh;
  // Index coordinates must stay far inside int32 (OpenVDB's Coord).
  for (int a = 0; a < dim; ++a) {
    double lo = INFINITY, hi = -INFINITY;
    for (size_t i = 0; i < n; ++i) {
      const double x = positions[i * dim + a];
      if (!std::isfinite(x)) {
        return absl::InvalidArgumentError(
            absl::StrFormat("positions: particle %d has a non-finite coordinate", i));
      }
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
    constexpr double kMaxVoxels = 1 << 20;
    if ((hi - lo) / v > kMaxVoxels || std::max(std::abs(lo), std::abs(hi)) / v > 1 << 28) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "positions: along axis %d they span [%g, %g] m, more than %g voxels of %g m", a, lo, hi,
          kMaxVoxels, v));
    }
  }
  const double closing = params.closing_factor * spacing;
  // The slab of a 2D run.
  const int half_layers = dim == 3 ? 0 : slab_half_layers(params, spacing);
  // The level meshed: half a spacing past the outermost centres. The grown spheres' surface
  // over a lattice face of particles dips between them, on average by dx^2 / (12 R) for spheres
  // of radius R (R - sqrt(R^2 - rho^2) ~ rho^2 / 2R averaged over a square cell of side dx), and
  // the smoothing levels it there: so the face stands that much below the spheres' tops.
  const double grown = r + closing;
  const double erosion = grown - 0.5 * spacing - spacing * spacing / (12 * grown);
  ParticleList list(positions, dim, 2 * half_layers + 1, spacing);
  list.radius = r;

  using Clock = std::chrono::steady_clock;
  auto seconds_since = [](Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
  };
  // A 2D run's slab is meshed on one thread: on several, OpenVDB 10 gave the elliptical drop at
  // dx = 0.05 vertices differing by up to 5e-4 dx from run to run (surface_test); not with
  // smoothing 0, and not when only the smoothing, only the band's widening or only the inward
  // sweep ran on one thread, which leaves the rasterisation's merge of per-thread grids (its
  // inactive inside values, which sdfToSdf discards and the smoothing reads).
  tbb::task_arena arena(dim == 2 ? 1 : std::max(1, threads));
  arena.execute([&] {
    Clock::time_point t0 = Clock::now();
    // The band, in voxels: OpenVDB's default for level sets. The spheres are drawn with a band
    // of one voxel (each particle then touches (2 (R + 1) + 1)^3 voxels, R its radius in voxels,
    // rather than (2 (R + 3) + 1)^3, and a voxel deeper than one voxel inside a sphere is marked
    // inside and left inactive), then widened.
    const int band = 3;
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(static_cast<float>(v));
    grid->setTransform(openvdb::math::Transform::createLinearTransform(v));
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    {
      // Spheres of radius r + c: the union of radius-r spheres grown by the closing distance.
      openvdb::tools::ParticlesToLevelSet<openvdb::FloatGrid> raster(*grid);
      raster.setRmin(0.5);  // voxels; the parameters keep r >= 1 voxel
      raster.rasterizeSpheres(list, r + closing);
      raster.finalize(/*prune=*/true);
    }
    // Widen the band to `band` voxels on both sides (fast sweeping from the thin band).
    grid = openvdb::tools::dilateSdf(*grid, band - 1, openvdb::tools::NN_FACE, 1,
                                     openvdb::tools::FastSweepingDomain::SWEEP_ALL);
    openvdb::tools::changeLevelSetBackground(grid->tree(), static_cast<float>(band * v));
    mesh.rasterize_seconds = seconds_since(t0);
    t0 = Clock::now();
    {
      // Mean-curvature flow on the grown surface (its dents between spheres); each iteration
      // renormalises the band to a signed distance.
      openvdb::tools::LevelSetFilter<openvdb::FloatGrid> filter(*grid);
      filter.setSpatialScheme(openvdb::math::FIRST_BIAS);
      for (int k = 0; k < params.smoothing_iterations; ++k) filter.meanCurvature();
    }
    // Without smoothing, the band is made a signed distance here (inside the spheres it is not
    // one: there it is their radius less the distance to the nearest centre).
    if (params.smoothing_iterations == 0) grid = openvdb::tools::sdfToSdf(*grid, 0.0f, 1);
    mesh.smooth_seconds = seconds_since(t0);
    t0 = Clock::now();
    // The distance inwards to below the level we mesh (fast sweeping): the level at -erosion is
    // the smoothed grown surface moved in by r + c - dx/2.
    const int inward = static_cast<int>(std::ceil(erosion / v)) + 2;
    grid = openvdb::tools::dilateSdf(*grid, inward, openvdb::tools::NN_FACE, 1,
                                     openvdb::tools::FastSweepingDomain::SWEEP_LESS_THAN_ISOVALUE);
    // Inactive values are +-background: inside must read below the level we mesh.
    openvdb::tools::changeLevelSetBackground(grid->tree(), static_cast<float>((band + inward) * v));
    mesh.offset_seconds = seconds_since(t0);
    t0 = Clock::now();
    mesh.num_active_voxels = static_cast<int64_t>(grid->activeVoxelCount());
    if (dim == 2) {
      contour_slice(*grid, static_cast<float>(-erosion), &mesh);
      mesh.mesh_seconds = seconds_since(t0);
      return;
    }
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> triangles;
    std::vector<openvdb::Vec4I> quads;
    openvdb::tools::volumeToMesh(*grid, points, triangles, quads, -erosion, params.adaptivity);
    mesh.vertices.resize(points.size() * 3);
    for (size_t i = 0; i < points.size(); ++i) {
      for (int a = 0; a < 3; ++a) mesh.vertices[3 * i + a] = points[i][a];
    }
    mesh.faces.reserve(3 * (triangles.size() + 2 * quads.size()));
    for (const openvdb::Vec3I& t : triangles) {
      for (int a = 0; a < 3; ++a) mesh.faces.push_back(t[a]);
    }
    for (const openvdb::Vec4I& q : quads) {
      for (int a : {0, 1, 2, 0, 2, 3}) mesh.faces.push_back(q[a]);
    }
    mesh.mesh_seconds = seconds_since(t0);
  });
  // OpenVDB winds its polygons one way; make normals point out of the fluid.
  if (dim == 3 && enclosed_volume(mesh) < 0) {
    for (size_t f = 0; f + 2 < mesh.faces.size(); f += 3)
      std::swap(mesh.faces[f + 1], mesh.faces[f + 2]);
  }
  return mesh;
}

double enclosed_volume(const SurfaceMesh& mesh) {
  const std::vector<double>& x = mesh.vertices;
  double sum = 0;
  if (mesh.dimension == 2) {
    for (size_t f = 0; f + 1 < mesh.faces.size(); f += 2) {
      const double* a = &x[2 * size_t{mesh.faces[f]}];
      const double* b = &x[2 * size_t{mesh.faces[f + 1]}];
      sum += a[0] * b[1] - a[1] * b[0];
    }
    return 0.5 * sum;
  }
  for (size_t f = 0; f + 2 < mesh.faces.size(); f += 3) {
    const double* a = &x[3 * size_t{mesh.faces[f]}];
    const double* b = &x[3 * size_t{mesh.faces[f + 1]}];
    const double* c = &x[3 * size_t{mesh.faces[f + 2]}];
    sum += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
           a[2] * (b[0] * c[1] - b[1] * c[0]);
  }
  return sum / 6.0;
}

int64_t count_open_edges(const SurfaceMesh& mesh) {
  std::unordered_map<uint64_t, int> uses;
  if (mesh.dimension == 2) {
    for (uint32_t f : mesh.faces) ++uses[f];
  } else {
    for (size_t f = 0; f + 2 < mesh.faces.size(); f += 3) {
      for (int e = 0; e < 3; ++e) {
        uint64_t a = mesh.faces[f + e], b = mesh.faces[f + (e + 1) % 3];
        if (a > b) std::swap(a, b);
        ++uses[(a << 32) | b];
      }
    }
  }
  int64_t open = 0;
  for (const auto& [key, count] : uses) open += count != 2;
  return open;
}

}  // namespace sph::surface
