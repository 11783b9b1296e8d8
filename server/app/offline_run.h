// Offline mode of sphd: run a scene through the engine in-process and write frames to a folder.
// (Until the gRPC service exists this is sphd's main job; afterwards it stays as a way to run
// a scene with no server.)
#pragma once

#include <string>

#include "absl/status/status.h"
#include "server/engine/scene.h"

namespace sph {

struct OfflineRunOptions {
  double until = 1.0;   // simulated end time, s
  double every = 0.05;  // simulated time between frames, s
  std::string out_dir;  // frames go to out_dir/frame_NNNNN.csv, diagnostics.csv beside
  int threads = 1;      // OpenMP threads
};

// Compiles and runs `scene`, writing one CSV frame per interval (columns id, x, y[, z], vx, vy[,
// vz], rho, p; rows in particle id order) and one diagnostics row per frame. Returns
// INVALID_ARGUMENT for a bad scene, ABORTED with the diagnosis if the run diverges (frames up to
// then are kept), or an I/O error.
absl::Status run_offline(const Scene& scene, const OfflineRunOptions& options);

}  // namespace sph
