// All conversion between the engine's types and the API's protos (proto/sph/v1/), in one place:
// the scene and its file format (the proto's JSON mapping), the engine's reports (diagnostics,
// a divergence diagnosis), a compiled model's facts, and the choices a scene can make.
//
// The engine's structs and the protos mirror each other field by field with the same names
// (server/engine/schema.h), and proto_fields.h converts them by those names; this header only
// names the entry points. A path in an error message ("fluid_blocks[1].spacing: ...") means the
// same field in the scene file, the proto and the engine.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/engine/diagnostics.h"
#include "server/engine/model.h"
#include "server/engine/scene.h"
#include "sph/v1/scene.pb.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::convert {

// Proto -> engine. A field the proto does not set keeps its sph::Scene{} default. Checks only
// what the engine cannot see, INVALID_ARGUMENT with the field path: a required field not set
// ("domain: required"), an enum value outside its enum, a choice that names no method, more than
// 3 periodic entries, a velocity_gradient of other than 0 or 9 values. Every value that is set
// is passed through as it is, for sph::validate_scene() to judge.
absl::StatusOr<Scene> scene_from_proto(const v1::Scene& proto);

// Engine -> proto: every field written explicitly (optional scalars set, choices named), a
// velocity_gradient that is all zero written empty. scene_from_proto(scene_to_proto(s)) equals s
// for any s.
v1::Scene scene_to_proto(const Scene& scene);

// Parses a scene in the protobuf JSON mapping (snake_case or lowerCamelCase names, enum values
// by name) and converts it with scene_from_proto(). INVALID_ARGUMENT with the parser's message
// for a JSON syntax error or an unknown field.
absl::StatusOr<Scene> scene_from_json(const std::string& json);

// The scene as proto JSON: snake_case names, 2-space indentation, every field printed.
std::string scene_to_json(const Scene& scene);

// The engine's reports as the API spells them, and back (a checkpoint's header carries them).
v1::Diagnostics to_proto(const Diagnostics& d);
v1::Diagnosis to_proto(const Diagnosis& d);
absl::Status from_proto(const v1::Diagnostics& p, Diagnostics* d);
absl::Status from_proto(const v1::Diagnosis& p, Diagnosis* d);
v1::DivergenceCheck to_proto(DivergenceCheck c);

// What a compiled model is: counts, h, masses, sound speed, first step and floor, the terms it
// switched on ("kernel:cubic_spline", "viscosity:laminar", "solids", ...); `estimated_bytes` is
// the caller's estimate of the session's memory.
template <int Dim>
v1::CompiledFacts compiled_facts(const Model<Dim>& model, int64_t estimated_bytes);

// Every choice a scene can make and its options, read from the proto's descriptors: the path
// of the field ("fluid.viscosity", "kernel") and the names of its methods, as a scene names
// them ("laminar", or KERNEL_WENDLAND_C2 for an enum), recursively through the Scene message.
std::vector<v1::SceneChoice> scene_choices();

}  // namespace sph::convert
