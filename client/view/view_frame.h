// The live view's frame message: what sphctl sends a browser over the WebSocket for one frame.
// Transport-free (no sockets, no gRPC): a decoded frame in, bytes out.
//
// Layout, little-endian, 64-byte header then arrays (every array starts 4-byte aligned):
//   0  char[4]  magic "SPHV"
//   4  u32      version (1)
//   8  u32      dimension (2 or 3)
//  12  u32      N, particles in the message (fluid first, then solids)
//  16  f64      simulated time, s
//  24  f64      step (an integer; exact below 2^53)
//  32  f64      steps per second of wall time, as sphctl measured it (0 = unknown)
//  40  f32      colour range low end, in the colour field's unit
//  44  f32      colour range high end (> low end)
//  48  u32      flags: 1 = colour values follow, 2 = kind bytes follow, 4 = the view is stepping,
//               8 = a surface follows
//  52  u32      fluid particles (the first ones)
//  56  u32      frames the server dropped before this one (latest-only delivery), capped
//  60  u32      sequence number of this message, 1, 2, ... within sphctl's run
//  64  f32[3N]  positions x, y, z, m (z = 0 in 2D)
//      f32[N]   colour values (flag 1), in the colour field's unit
//      u8[N]    kind (flag 2): 0 fluid, 1 solid; padded with zeros to a multiple of 4 bytes
//   the surface (flag 8), the fluid's as sphd made it (docs/surfaces.md):
//      u32      V, its vertices
//      u32      F, its faces: triangles in 3D, line segments in 2D
//      f32[3V]  vertices x, y, z, m (z = 0 in 2D)
//      u32[dF]  vertex indices, d = dimension per face (3D triangles, 2D segments), each < V
// docs/live_view.md describes it for other readers.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "client/frame_decoder.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::view {

inline constexpr int kHeaderBytes = 64;
inline constexpr uint32_t kVersion = 1;

// A quantity the view can colour particles by.
struct ColorField {
  std::string name;  // "speed", "vx", "vy", "vz", "density", "pressure", "id", "none"
  std::string unit;  // "m/s", "kg/m^3", "Pa"; "" for none and id
  v1::Field needs;   // the frame field it is computed from (FIELD_UNSPECIFIED for none)
};

// Every colour field, in the order the page lists them.
const std::vector<ColorField>& color_fields();

// The colour field called `name`; INVALID_ARGUMENT naming it and listing the valid names.
absl::StatusOr<ColorField> find_color_field(const std::string& name);

// Per-particle values of `field` for frame `f`; empty when the frame lacks the field it needs
// or the field is "none".
std::vector<float> color_values(const client::DecodedFrame& f, const ColorField& field);

struct Range {
  float lo = 0, hi = 1;  // lo < hi
};

// "LO:HI" (numbers, LO < HI); INVALID_ARGUMENT naming --range otherwise.
absl::StatusOr<Range> parse_range(const std::string& text);

// The automatic colour range: the 1st to 99th percentile of the finite values of the fluid
// particles (kind 0, or the first `num_fluid`), so a few outliers do not wash the picture out.
// A constant field c gives [c - d, c + d], d = max(|c| / 100, 1e-6) (zero: [-1e-6, 1e-6]).
Range auto_range(const std::vector<float>& values, int64_t num_fluid);

// What the header says besides the frame's own fields.
struct MessageInfo {
  double steps_per_second = 0;
  Range range;
  bool stepping = false;
  uint64_t frames_missed = 0;
  uint32_t sequence = 0;
};

// The message for frame `f` (positions required) with `values` (empty: no colour), and the
// frame's surface when it has one (f.has_surface). The number of fluid particles is taken from
// the kind field when the frame has it, else all are fluid.
// INVALID_ARGUMENT when the frame has no positions or values has the wrong size.
absl::StatusOr<std::string> encode_message(const client::DecodedFrame& f,
                                           const std::vector<float>& values,
                                           const MessageInfo& info);

}  // namespace sph::view
