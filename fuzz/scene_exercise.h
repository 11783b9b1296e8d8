// What the scene fuzzers do with a parsed sph.v1.Scene: what the server does with
// CreateSession, StepSession and GetFrame, on limits small enough for thousands of inputs a
// second.
#pragma once

#include "sph/v1/scene.pb.h"

namespace sph::fuzz {

// Converts and validates the scene; when it compiles (at most kMaxParticles particles and
// kMaxGridCells cells), builds a session, takes a few steps, resets, takes a frame in every
// encoding and decodes it as sphctl does. Aborts (FUZZ_CHECK) when a documented property
// fails: errors are INVALID_ARGUMENT or RESOURCE_EXHAUSTED with a message, a valid scene
// survives the JSON round trip, the compiled sizes stay within the limits judged from the
// estimate, a committed state is finite, and every frame decodes.
void exercise_scene(const v1::Scene& proto);

inline constexpr int64_t kMaxParticles = 3000;
inline constexpr int64_t kMaxGridCells = 1 << 15;

}  // namespace sph::fuzz
