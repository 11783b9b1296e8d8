// Writers for a decoded frame's surface (DecodedFrame::surface_vertices / surface_faces; the
// frame format's "Surfaces"): VTK XML PolyData (.vtp), binary PLY and Wavefront OBJ. 3D
// surfaces are triangles, 2D ones line segments (closed polylines, z = 0). Files are written to
// a temporary name and renamed over the path when complete, as the particle writers do.
//
// Errors: INVALID_ARGUMENT for a frame without a surface or whose surface arrays contradict its
// dimension or hold a face index past the vertices; PERMISSION_DENIED / DATA_LOSS naming the
// path as for the particle writers (frame_writers.h).
#pragma once

#include <string>

#include "absl/status/status.h"
#include "client/frame_decoder.h"

namespace sph::client {

// OK when the frame has a surface whose arrays fit its dimension and whose faces index its
// vertices; INVALID_ARGUMENT naming what does not.
absl::Status check_decoded_surface(const DecodedFrame& frame);

// PolyData with one Piece: the vertices as Points (Float32 x 3, z = 0 in 2D), the faces as Polys
// (3D triangles) or Lines (2D segments), Int64 connectivity and offsets; FieldData "TimeValue"
// (Float64, s) and "step" (Int64), so a .pvd of them plays as a time series.
absl::Status write_surface_vtp(const DecodedFrame& frame, const std::string& path);

// Binary little-endian PLY: "element vertex" (float x, y, z), then "element face" (list uchar
// uint vertex_indices; 3D) or "element edge" (uint vertex1, vertex2; 2D).
absl::Status write_surface_ply(const DecodedFrame& frame, const std::string& path);

// Wavefront OBJ text: "v x y z" lines (%.9g), then "f a b c" (3D) or "l a b" (2D) lines with
// 1-based indices.
absl::Status write_surface_obj(const DecodedFrame& frame, const std::string& path);

// "surface_000042.vtp" for (42, "vtp"): the index zero-padded to six digits, as frame files.
std::string surface_file_name(int64_t frame_index, const std::string& ext);

}  // namespace sph::client
