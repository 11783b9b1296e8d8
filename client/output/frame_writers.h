// Writers for one decoded frame (sph::client::DecodedFrame): VTK XML PolyData (.vtp) and a
// ParaView collection (.pvd) over a run's frames, binary PLY, CSV, and a raw binary stream
// meant for piping (with its reader). Every writer writes only the fields the frame carries (an
// empty array = absent). Files are written to "<path>.<pid>.tmp" and renamed over <path> when
// complete, so a reader never sees half a file.
//
// Errors, for every writer: INVALID_ARGUMENT for a frame whose arrays contradict its dimension
// and particle count (see check_decoded_frame) or that lacks a field the format needs;
// PERMISSION_DENIED naming the path when the file cannot be created (no permission, no such
// directory); DATA_LOSS naming the path when writing, closing or renaming fails (disk full).
//
// Raw frame stream (write_raw / read_raw), version 1. A stream is a sequence of frames; each
// frame is a 64-byte header followed by its arrays. All integers and floats are little-endian.
//
//   offset  size  type      field
//        0     4  char[4]   magic "SPHF"
//        4     4  uint32    version = 1
//        8     8  int64     step
//       16     8  float64   time, s
//       24     8  int64     num_particles (n)
//       32     4  uint32    dimension (2 or 3)
//       36     4  uint32    field_mask: bit k set when the field with sph.v1.Field value k is
//                           present (bit 1 position, 2 velocity, 3 density, 4 pressure, 5 kind,
//                           6 id; other bits are 0)
//       40    24  -         reserved, zero
//
// Then the present fields' arrays in Field order, each zero-padded to a multiple of 8 bytes:
//   position  float32[n * dimension]  m,     row-major (particle, then component)
//   velocity  float32[n * dimension]  m/s,   row-major
//   density   float32[n]              kg/m^3
//   pressure  float32[n]              Pa
//   kind      uint8[n]                0 fluid, 1 solid
//   id        uint32[n]               stable particle index
// A frame's size is therefore 64 + sum over present fields of pad8(n * components * size).
#pragma once

#include <cstdint>
#include <istream>
#include <ostream>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/frame_decoder.h"

namespace sph::client {

// OK when the frame is self-consistent: dimension 2 or 3, num_particles >= 0, and each present
// array holding num_particles * components values (dimension for position and velocity, 1
// otherwise). INVALID_ARGUMENT naming the first array that does not fit.
absl::Status check_decoded_frame(const DecodedFrame& frame);

// VTK XML PolyData (version 1.0, LittleEndian, header_type UInt64) with one Piece: the
// particles as Points (Float32 x 3; z = 0 in 2D) and as Verts (Int64 connectivity 0..n-1 and
// offsets 1..n, so ParaView draws them), PointData "velocity" (Float32 x 3, m/s; z = 0 in 2D),
// "density" (kg/m^3), "pressure" (Pa), "kind" (UInt8), "id" (UInt32) as present, FieldData
// "TimeValue" (Float64, s) = header.time and "step" (Int64). The bulk arrays are in one raw
// <AppendedData> section. INVALID_ARGUMENT when the frame has no positions.
absl::Status write_vtp(const DecodedFrame& frame, const std::string& path);

// A ParaView collection file (<dir>/<basename>.pvd, VTKFile type="Collection") listing a run's
// .vtp frames with their times, so ParaView plays them as a time series.
class PvdCollection {
 public:
  // `dir` is where the .pvd goes (and where the frames' relative names are resolved); empty =
  // the current directory.
  PvdCollection(std::string dir, std::string basename);

  // Records one frame: its time (s) and its file name relative to dir (e.g. "frame_000042.vtp").
  // Entries are written in the order added.
  void add(double time, const std::string& vtp_file_name);

  // (Re)writes the whole collection atomically (temporary file + rename), so it may be called
  // after every frame and an interrupted run still leaves a valid collection of the frames
  // written so far. PERMISSION_DENIED / DATA_LOSS naming the path on failure.
  absl::Status write() const;

  // <dir>/<basename>.pvd
  std::string path() const;
  // Frames added so far.
  size_t size() const { return size_; }
  // Forgets the frames after the first n (a resumed stream writes them again).
  void keep_first(size_t n);

 private:
  std::string dir_;
  std::string basename_;
  size_t size_ = 0;
  std::string datasets_xml_;  // the <DataSet .../> lines, built as frames are added
};

// Binary little-endian PLY (Blender, MeshLab and VTK read it): a header
//   ply / format binary_little_endian 1.0 / comment sphd frame step S time T /
//   element vertex n / property float x, y, z / [property float vx, vy, vz] /
//   [property float density] / [property float pressure] / [property uchar kind] /
//   [property uint id] / end_header
// (bracketed properties only when the field is present; z and vz = 0 in 2D), then one packed
// row per particle in that order. INVALID_ARGUMENT when the frame has no positions.
absl::Status write_ply(const DecodedFrame& frame, const std::string& path);

// CSV with a header row: x,y[,z] (m), vx,vy[,vz] (m/s), density (kg/m^3), pressure (Pa), kind,
// id, each only when present (the z columns only in 3D), then one row per particle; floats as
// printf's %.9g (float32 round-trips exactly), "\n" line ends.
absl::Status write_csv(const DecodedFrame& frame, const std::string& path);

// Appends one frame to a raw frame stream (format above). DATA_LOSS when the stream fails
// (e.g. a closed pipe); INVALID_ARGUMENT for an inconsistent frame (nothing is written then).
absl::Status write_raw(const DecodedFrame& frame, std::ostream& out);

// Reads the next frame of a raw frame stream. The frame's header gets step, time,
// num_particles and dimension (frame_index and the rest stay unset). Errors:
//   NOT_FOUND         clean end of stream (no byte of a further frame)
//   INVALID_ARGUMENT  bad magic, unsupported version, unknown field bits, bad dimension or a
//                     negative or absurd (> 2^40) particle count
//   DATA_LOSS         the stream ends inside a frame
// Arrays are read in pieces of at most 1 MiB, so memory grows only with the data actually
// present in the stream, whatever the header claims.
absl::StatusOr<DecodedFrame> read_raw(std::istream& in);

// "frame_000042.vtp" for (42, "vtp") (or ".vtp"): the index zero-padded to six digits.
std::string frame_file_name(int64_t frame_index, const std::string& ext);

}  // namespace sph::client
