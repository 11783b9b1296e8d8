// Turns a FrameData snapshot into the chunks of one frame (sph.v1 FrameHeader / FrameChunk).
//
// Payload layout: the blocks of the effective fields, in that order, back to back. Each block is
// num_particles * components elements of its dtype, little-endian:
//   FIELD_POSITION, FIELD_VELOCITY  dimension components, "f32" / "f16"; positions are "u16"
//                                   under ENCODING_QUANTIZED16 (velocity then stays "f32")
//   FIELD_DENSITY, FIELD_PRESSURE   1 component, "f32" / "f16" ("f32" under QUANTIZED16)
//   FIELD_KIND                      1 component, "u8"
//   FIELD_ID                        1 component, "u32"
// Chunk 0 carries the header; each chunk carries at most chunk_bytes bytes of the payload.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "server/service/frame_data.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

// Checks a client's frame options: every field a known Field value other than FIELD_UNSPECIFIED
// and the surface's, none given twice, encoding and particle set known, a surface request's
// parameters in range (validate_surface_request) and no fields with surface.omit_particles. Returns
// INVALID_ARGUMENT whose message starts with `prefix` followed by the field path, e.g. with prefix
// "frame.":
//   "frame.fields[1]: unknown field 9", "frame.fields[2]: FIELD_DENSITY given twice",
//   "frame.encoding: unknown value 7".
// A non-empty prefix without a trailing '.' gets one ("frame" behaves as "frame.").
absl::Status validate_frame_options(const v1::FrameRequestOptions& options,
                                    const std::string& prefix);

// The fields a frame carries: the requested ones in request order, or {FIELD_POSITION} when none
// are requested, or none with surface.omit_particles. Expects validated options.
std::vector<v1::Field> effective_fields(const v1::FrameRequestOptions& options);

// Encodes `data` as one frame and hands its chunks to `sink` in order (chunk_index 0, 1, ...).
// Every chunk's data is at most `chunk_bytes` (>= 1024) bytes, so a payload of P bytes takes
// max(1, ceil(P / chunk_bytes)) chunks. Chunks are encoded one at a time as they are sent: when
// `sink` returns false (the client went away) encoding stops and encode_frame returns false;
// otherwise it returns true after the last chunk.
// Preconditions (checked; a violation aborts): options validated, data.dimension 2 or 3, every
// effective field present in `data` with num_particles rows, chunk_bytes >= 1024.
// With options.surface, `surface` is the frame's surface (reconstruct_frame_surface), encoded
// after the particle blocks as FIELD_SURFACE_VERTEX and FIELD_SURFACE_FACE; without, nullptr.
struct FrameSurface;
bool encode_frame(const FrameData& data, const v1::FrameRequestOptions& options,
                  int64_t frame_index, int64_t frames_missed, int64_t chunk_bytes,
                  const std::function<bool(v1::FrameChunk&&)>& sink,
                  const FrameSurface* surface = nullptr);

// IEEE 754 binary32 -> binary16, round to nearest even; overflow gives +-inf, small values become
// subnormals or +-0, NaN stays NaN (quiet, sign kept).
uint16_t float_to_half(float f);
// As float_to_half, from a double rounded once (no double rounding through float).
uint16_t double_to_half(double d);
// binary16 -> binary32 (exact).
float half_to_float(uint16_t h);

}  // namespace sph::service
