// Client side of the sph.v1 frame format: reassembles FrameChunks into frames and decodes their
// payload (see FrameHeader / FieldBlock in simulation_service.proto). Depends only on the protos.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::client {

// One decoded frame. Arrays are per particle, row-major (particle, then component); a field the
// frame does not carry is empty.
struct DecodedFrame {
  v1::FrameHeader header;
  int dimension = 0;
  int64_t num_particles = 0;
  std::vector<float> position;  // num_particles * dimension, m (dequantised when "u16")
  std::vector<float> velocity;  // num_particles * dimension, m/s
  std::vector<float> density;   // num_particles, kg/m^3
  std::vector<float> pressure;  // num_particles, Pa
  std::vector<uint8_t> kind;    // num_particles: 0 fluid, 1 solid
  std::vector<uint32_t> id;     // num_particles
  // The surface (header.has_surface()): vertices row-major, m; faces of `dimension` vertex
  // indices each (3D triangles, 2D segments), every index below the vertex count.
  bool has_surface = false;
  std::vector<float> surface_vertices;  // num_vertices * dimension
  std::vector<uint32_t> surface_faces;  // num_faces * dimension
  int64_t num_surface_vertices() const {
    return dimension > 0 ? static_cast<int64_t>(surface_vertices.size()) / dimension : 0;
  }
  int64_t num_surface_faces() const {
    return dimension > 0 ? static_cast<int64_t>(surface_faces.size()) / dimension : 0;
  }
};

// Reassembles a stream of chunks into frames. Feed the chunks in the order received:
//   add() -> std::nullopt   the chunk was taken; the frame needs more chunks
//         -> a frame        the chunk completed a frame
//         -> an error       INVALID_ARGUMENT for a header that contradicts itself (bad block
//                           layout, unknown dtype, ...), DATA_LOSS for a broken chunk sequence
//                           (a missing, repeated or out-of-order chunk, another frame's chunk,
//                           more or less data than payload_bytes, num_chunks exceeded).
// After an error the partial frame is dropped and the next frame must start with its chunk 0.
// Malformed input never crashes or over-reads; memory grows only with the data received.
// Blocks of Field values this client does not know are checked and skipped.
class FrameAssembler {
 public:
  absl::StatusOr<std::optional<DecodedFrame>> add(const v1::FrameChunk& chunk);

  // True while a frame is partly received.
  bool in_progress() const { return in_progress_; }

 private:
  absl::Status start(const v1::FrameChunk& chunk);
  void reset();

  bool in_progress_ = false;
  v1::FrameHeader header_;
  int64_t frame_index_ = 0;
  int32_t next_chunk_ = 0;
  std::string payload_;
  // The last frame completed, to name "num_chunks exceeded" for a chunk arriving after it.
  bool have_last_ = false;
  int64_t last_frame_index_ = 0;
  int32_t last_num_chunks_ = 0;
};

// Decodes a complete payload against its header (as FrameAssembler does on a frame's last
// chunk). INVALID_ARGUMENT when the header is inconsistent or the payload size differs.
absl::StatusOr<DecodedFrame> decode_frame(const v1::FrameHeader& header,
                                          const std::string& payload);

// Checks a header's layout (dimension, counts, blocks within the payload and matching
// num_particles (a surface block: its rows) * components * element size, known dtypes, no
// overlaps, lengths summing to payload_bytes, a surface's two blocks present and matching
// header.surface's counts). OK or INVALID_ARGUMENT naming the problem. (Face indices are checked
// against the vertex count by decode_frame, which has the payload.)
absl::Status validate_frame_header(const v1::FrameHeader& header);

}  // namespace sph::client
