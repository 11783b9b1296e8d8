// The fluid's surface, reconstructed from its particles (docs/surfaces.md).
//
// 3D: each particle is a sphere of radius R = r + c (r the particle radius, c the closing
// distance: the union of radius-r spheres grown by c, which fills the dents between neighbours
// and gaps narrower than 2c). OpenVDB rasterises their union into a narrow-band level set
// (tools::ParticlesToLevelSet, then tools::dilateSdf to widen the band), smooths it by
// mean-curvature flow (tools::LevelSetFilter, which keeps it a signed distance), extends the
// distance inwards (tools::dilateSdf, fast sweeping), and meshes the level R - dx/2 - dx^2/(12 R)
// inside it (tools::volumeToMesh, quads split into triangles): the grown surface moved back in
// so that a lattice block of N particles encloses N dx^3, its faces half a spacing past the
// outermost centres (dx^2 / 12R is the mean dip of the spheres' surface between lattice
// neighbours, which the smoothing levels out). 2D: OpenVDB has no 2D grids, so the particles are
// extruded along z into a slab of layers one spacing apart, the same level set is built, and
// its z = 0 voxel slice is contoured by marching squares into closed polylines (segments).
//
// Only this library includes OpenVDB headers (they compile slowly); the interface is plain data.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/statusor.h"

namespace sph::surface {

// Reconstruction parameters, all relative to the particle spacing dx (the scene's
// particle_spacing) so that one set of defaults fits every scene.
struct SurfaceParams {
  // Voxel edge / dx. Smaller resolves more detail; time and memory grow as its inverse cube.
  // [0.2, 2]
  double voxel_factor = 0.5;
  // Sphere radius r / dx of each particle. [0.5, 4]
  double radius_factor = 1.0;
  // Closing distance c / dx: how far the union of spheres is grown before smoothing (and taken
  // back after), which fills the dents between neighbouring spheres and gaps narrower than 2c.
  // Time grows about as (r + c)^3. [0, 4]
  double closing_factor = 1.0;
  // Mean-curvature-flow iterations on the grown level set (0 = none). Each shrinks a sphere of
  // radius s voxels by about 1/s voxel, so it also erodes spray: a lone particle's droplet
  // vanishes under the defaults. [0, 50]
  int smoothing_iterations = 3;
  // volumeToMesh's adaptivity: 0 = uniform triangles of about a voxel, up to 1 = fewest
  // triangles where the surface is flat. [0, 1]
  double adaptivity = 0.0;
};

// INVALID_ARGUMENT naming the first parameter outside its range, e.g.
// "voxel_factor: must be in [0.2, 2], got 0.1" (each name prefixed by `prefix`).
absl::Status validate_surface_params(const SurfaceParams& params, const char* prefix = "");

// A surface: an indexed mesh. 3D: triangles, wound counter-clockwise seen from outside (normals
// point out of the fluid). 2D: line segments, each from a to b with the fluid on its left
// (outer boundaries run counter-clockwise).
struct SurfaceMesh {
  int dimension = 3;
  std::vector<double> vertices;  // num_vertices * dimension, m
  std::vector<uint32_t> faces;   // num_faces * dimension (3D: 3 vertex indices, 2D: 2)
  // What was used, in metres.
  double voxel_size = 0;
  double radius = 0;
  int64_t num_active_voxels = 0;  // of the final level set (a measure of the work)
  // Wall time of each stage, s: the spheres' level set, closing and smoothing, the offset back,
  // meshing (or contouring).
  double rasterize_seconds = 0, smooth_seconds = 0, offset_seconds = 0, mesh_seconds = 0;

  int64_t num_vertices() const { return static_cast<int64_t>(vertices.size()) / dimension; }
  int64_t num_faces() const { return static_cast<int64_t>(faces.size()) / dimension; }
};

// Reconstructs the surface of the particles at `positions` (num * dimension values, m;
// particle-major) sampled at spacing `spacing` (m, > 0), on `threads` threads (>= 1; OpenVDB's
// TBB work runs in an arena of that many). The mesh depends only on the inputs, never on the
// thread count or on other calls (tested). No particles give an empty mesh.
// INVALID_ARGUMENT for bad parameters (validate_surface_params), a dimension other than 2 or 3,
// a spacing that is not a positive finite number, a non-finite position (naming the particle),
// or positions spanning more than 2^20 voxels along an axis (naming the axis).
absl::StatusOr<SurfaceMesh> reconstruct_surface(std::span<const double> positions, int dimension,
                                                double spacing, const SurfaceParams& params,
                                                int threads);

// What a reconstruction of these particles may take at its peak, from a cheap pass over the
// positions (no OpenVDB): OpenVDB's grids hold only the narrow band around the surface, so the
// memory follows the boundary of the space the particles fill, not their number. The fluid is
// binned into cells of one OpenVDB leaf node (8 voxels on a side). `boundary_cells` counts the
// band's cells: the occupied cells with an empty face neighbour and those neighbours (2D: over
// the slab's two faces the outline's cells and their empty neighbours, and on its sides the
// band's cells times the slab's depth in cells); `bytes` is a fit of sphd's measured peak
// resident bytes on 2 threads to them and the particle count (docs/surfaces.md, "Memory").
// Positions as for reconstruct_surface (unchecked: call it with positions that function accepts).
struct SurfaceCost {
  int64_t boundary_cells = 0;
  double bytes = 0;
};
SurfaceCost estimate_surface_cost(std::span<const double> positions, int dimension, double spacing,
                                  const SurfaceParams& params);

// Measures used by the tests and the benchmark.
// 3D: the volume the triangles enclose (divergence theorem; exact for a closed mesh), m^3.
// 2D: the area the segments enclose (shoelace), m^2.
double enclosed_volume(const SurfaceMesh& mesh);
// The number of edges (3D: triangle edges, 2D: vertices) not shared by exactly two faces, 0 for
// a closed manifold surface.
int64_t count_open_edges(const SurfaceMesh& mesh);

}  // namespace sph::surface
