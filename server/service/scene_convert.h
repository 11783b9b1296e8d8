// Conversion between the API's sph.v1.Scene (proto/sph/v1/scene.proto) and the engine's
// sph::Scene (server/engine/scene.h), and the scene file format (the proto's JSON mapping).
//
// The two messages mirror each other field by field with the same names, so a path in an error
// message ("fluid_blocks[1].spacing: ...") means the same field in both. This layer applies the
// proto's defaults and checks only what the engine cannot see (enum values outside the enum,
// repeated fields of the wrong length, missing required messages); every other value is passed
// through unchanged and left to sph::validate_scene() to judge.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "server/engine/scene.h"
#include "sph/v1/scene.pb.h"

namespace sph::service {

// Proto -> engine. A field left at its proto default (0, false, UNSPECIFIED, unset message)
// takes the default named in its scene.proto comment: rest_density 1000, gamma 7,
// support_factor 2, cfl 0.4, force_factor 0.25, viscous_factor 0.125, max_compression 0.5,
// unset gravity (0, -9.81, 0) (a set all-zero gravity means none), unset reflect_damping 0.3,
// clamp_negative_pressure = !allow_negative_pressure, UNSPECIFIED enums the engine default.
// Fields whose 0 already means something to the engine (block spacing, dt, dt_min, layers, ...)
// stay 0. probe_every_steps 0 becomes 1; an unset probe direction is +x (a probe's UNSPECIFIED
// kind stays unset, for the engine to refuse). Present but wrong values (negative, NaN, out of
// range) pass through unchanged. INVALID_ARGUMENT, the message starting with the proto field path,
// for: an enum value not in its enum ("fluid.viscosity: unknown value 17"), more than 3 periodic
// entries, a velocity_gradient with other than 0 or 9 values, a missing domain ("domain:
// required").
absl::StatusOr<sph::Scene> scene_from_proto(const v1::Scene& proto);

// Engine -> proto, the inverse: writes every field explicitly (enums never UNSPECIFIED, gravity
// and reflect_damping always set, periodic always 3 entries); a velocity_gradient that is all
// zero is written empty. scene_from_proto(scene_to_proto(s)) equals s field by field for any
// valid s.
v1::Scene scene_to_proto(const sph::Scene& scene);

// Parses a scene in the protobuf JSON mapping (lowerCamelCase or snake_case field names, enum
// values by name) and converts it with scene_from_proto(). A JSON syntax error or an unknown
// field gives INVALID_ARGUMENT with the parser's message.
absl::StatusOr<sph::Scene> scene_from_json(const std::string& json);

// The scene as proto JSON: snake_case field names, 2-space indentation, every field printed.
std::string scene_to_json(const sph::Scene& scene);

}  // namespace sph::service
