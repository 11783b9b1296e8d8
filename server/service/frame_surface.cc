#include "server/service/frame_surface.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <span>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "server/engine/check.h"
#include "server/service/memory_estimate.h"

namespace sph::service {

surface::SurfaceParams surface_params(const v1::SurfaceRequest& r) {
  surface::SurfaceParams p;
  if (r.voxel_factor() != 0) p.voxel_factor = r.voxel_factor();
  if (r.radius_factor() != 0) p.radius_factor = r.radius_factor();
  if (r.has_closing_factor()) p.closing_factor = r.closing_factor();
  if (r.has_smoothing_iterations()) p.smoothing_iterations = r.smoothing_iterations();
  p.adaptivity = r.adaptivity();
  return p;
}

absl::Status validate_surface_request(const v1::SurfaceRequest& r, const std::string& prefix) {
  return surface::validate_surface_params(surface_params(r), prefix.c_str());
}

double surface_budget(int64_t max_session_bytes, int64_t session_bytes) {
  return static_cast<double>(max_session_bytes) - static_cast<double>(session_bytes);
}

absl::StatusOr<FrameSurface> reconstruct_frame_surface(const FrameData& frame,
                                                       const v1::SurfaceRequest& request,
                                                       int threads, double budget_bytes) {
  const size_t values = static_cast<size_t>(frame.num_fluid) * frame.dimension;
  SPH_CHECK(frame.position.size() >= values, "reconstruct_frame_surface: the snapshot has ",
            frame.position.size(), " position values for ", frame.num_fluid, " fluid particles");
  const auto t0 = std::chrono::steady_clock::now();
  const std::span<const double> positions(frame.position.data(), values);
  const surface::SurfaceParams params = surface_params(request);
  bool finite = true;
  for (double x : positions) finite = finite && std::isfinite(x);
  if (finite) {  // (else reconstruct_surface names the particle)
    const surface::SurfaceCost cost =
        surface::estimate_surface_cost(positions, frame.dimension, frame.spacing, params);
    if (cost.bytes > budget_bytes) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "max_session_bytes: the surface of %d fluid particles at frame.surface.voxel_factor "
          "%g needs an estimated %s (%d band cells of %g m), more than the %s the session's "
          "limit leaves beside its own estimate; a larger voxel_factor needs less (about as its "
          "inverse square)",
          frame.num_fluid, params.voxel_factor, human_bytes(cost.bytes), cost.boundary_cells,
          8 * params.voxel_factor * frame.spacing, human_bytes(std::max(budget_bytes, 0.0))));
    }
  }
  absl::StatusOr<surface::SurfaceMesh> mesh =
      surface::reconstruct_surface(positions, frame.dimension, frame.spacing, params, threads);
  if (!mesh.ok()) {
    return absl::FailedPreconditionError(absl::StrCat("frame.surface: ", mesh.status().message()));
  }
  FrameSurface out;
  out.mesh = *std::move(mesh);
  out.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace sph::service
