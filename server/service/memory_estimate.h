// How much memory a session may hold, from its particle counts: what the per-session and
// server-wide byte limits judge (SessionManager), and CompiledFacts.estimated_bytes.
//
// The engine's estimate of its State and Model (server/engine/state_memory.h: the particle
// arrays, the neighbour lists, the grid), plus what the service holds: the probe log at its
// capacity, and three frames of every field of every particle, each a snapshot (position and
// velocity, d doubles each, density and pressure, kind 1 byte, id 4 bytes) and its chunks
// encoded in single precision: one being sent while the next is taken, and one for the freed
// frame memory malloc keeps in the arena of another gRPC thread (measured: each of the first two
// full frames raised the peak RSS by 88-89 bytes per particle in 2D and 3D, a snapshot and its
// encoding; later frames raised it no further). Transients (compiling the scene, a checkpoint in
// transfer) are not counted.
#pragma once

#include <cstdint>
#include <string>

#include "server/engine/compile_scene.h"
#include "server/engine/state_memory.h"

namespace sph::service {

struct SessionSize {
  StateCounts state;  // particles, grid cells and the terms that add arrays
  size_t probes = 0;  // probes in the scene
};

// The size of a scene before it is built, from validate_scene()'s estimate.
SessionSize session_size(const Scene& scene, const SceneSize& estimate);
// The size of a compiled model (its real counts).
template <int Dim>
SessionSize session_size(const Model<Dim>& model);

// Bytes a session of this size may hold with its probe log at `max_probe_samples` samples
// (a double: the estimate of a hostile scene may pass any integer type).
double estimate_session_bytes(const SessionSize& size, int64_t max_probe_samples);

// Bytes the checkpoint file of a session of this size may take (proto/sph/v1/checkpoint.proto):
// its preamble and header (the scene's `scene_bytes` serialized, and a bound for the rest), the
// position, velocity, id and density sections of every fluid particle, and the probe sections
// with `max_probe_samples` samples kept (an upper bound: a run keeps fewer until it has taken
// that many). What --max_state_bytes counts.
double estimate_checkpoint_bytes(const SessionSize& size, int64_t max_probe_samples,
                                 size_t scene_bytes);

// "1.5 GiB", "800 MiB", "12 KiB", "512 B": for messages.
std::string human_bytes(double bytes);

}  // namespace sph::service
