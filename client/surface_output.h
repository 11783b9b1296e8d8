// sphctl's surface flags (--surface, --surface-only, --surface-params) and the surface files
// beside the frames (surface_NNNNNN.vtp|ply|obj, docs/surfaces.md). Kept apart from
// sphctl_main.cc, which calls these two functions.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "client/cli.h"
#include "client/frame_decoder.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::cli {

struct SurfaceOutput {
  bool on = false;    // --surface (or --surface-only, or --format obj)
  bool only = false;  // no particle files (--surface-only, --format obj)
};

// Reads the surface flags for a frame request written as `format` (vtp, ply, obj, ...): sets
// request->surface (its parameters from --surface-params "voxel=F,radius=F,closing=F,
// smoothing=N,adaptivity=F", each optional) and omit_particles (then clearing the fields).
// INVALID_ARGUMENT naming the flag: a surface with a format other than vtp, ply or obj, obj
// without a surface being implied, a bad --surface-params entry.
absl::Status parse_surface_output(const Args& a, const std::string& format,
                                  v1::FrameRequestOptions* request, SurfaceOutput* out);

// Writes `frame`'s surface to `path` as `format` (vtp, ply or obj).
absl::Status write_surface_file(const std::string& format, const client::DecodedFrame& frame,
                                const std::string& path);

}  // namespace sph::cli
