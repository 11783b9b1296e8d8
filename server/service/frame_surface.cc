#include "server/service/frame_surface.h"

#include <chrono>
#include <span>

#include "absl/strings/str_cat.h"
#include "server/engine/check.h"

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

absl::StatusOr<FrameSurface> reconstruct_frame_surface(const FrameData& frame,
                                                       const v1::SurfaceRequest& request,
                                                       int threads) {
  const size_t values = static_cast<size_t>(frame.num_fluid) * frame.dimension;
  SPH_CHECK(frame.position.size() >= values, "reconstruct_frame_surface: the snapshot has ",
            frame.position.size(), " position values for ", frame.num_fluid, " fluid particles");
  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<surface::SurfaceMesh> mesh = surface::reconstruct_surface(
      std::span<const double>(frame.position.data(), values), frame.dimension, frame.spacing,
      surface_params(request), threads);
  if (!mesh.ok()) {
    return absl::FailedPreconditionError(absl::StrCat("frame.surface: ", mesh.status().message()));
  }
  FrameSurface out;
  out.mesh = *std::move(mesh);
  out.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace sph::service
