// A frame's surface (FrameRequestOptions.surface): the request's parameters checked and turned
// into the surface module's, and the surface reconstructed from a snapshot's fluid rows. The
// frame's writer calls it (the stream's thread, or GetFrame's), so a session keeps stepping
// while its surface is meshed; docs/surfaces.md.
#pragma once

#include <limits>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "server/service/frame_data.h"
#include "server/surface/surface.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

// The request's parameters with each unset or 0 one at its default.
surface::SurfaceParams surface_params(const v1::SurfaceRequest& request);

// INVALID_ARGUMENT naming the parameter, prefixed by `prefix` (e.g. "frame.surface.").
absl::Status validate_surface_request(const v1::SurfaceRequest& request, const std::string& prefix);

// The surface of `frame`'s fluid rows (its first num_fluid rows of position, which the snapshot
// must hold) at the frame's particle spacing, on `threads` threads, with its wall time.
// FAILED_PRECONDITION "frame.surface: ..." when the positions cannot be meshed (they span more
// voxels than the reconstruction takes).
inline constexpr double kNoSurfaceBudget = std::numeric_limits<double>::infinity();
// RESOURCE_EXHAUSTED naming max_session_bytes when the reconstruction's estimated peak
// (surface::estimate_surface_cost) is more than `budget_bytes`: the session's limit less its own
// estimate (docs/surfaces.md, "Memory").
struct FrameSurface {
  surface::SurfaceMesh mesh;
  double wall_seconds = 0;
};
absl::StatusOr<FrameSurface> reconstruct_frame_surface(const FrameData& frame,
                                                       const v1::SurfaceRequest& request,
                                                       int threads,
                                                       double budget_bytes = kNoSurfaceBudget);

// The budget of a session with estimated bytes `session_bytes` under `max_session_bytes`.
double surface_budget(int64_t max_session_bytes, int64_t session_bytes);

}  // namespace sph::service
