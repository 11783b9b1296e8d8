// Checkpoints: a session's complete state as one file, and back. The format (a preamble, a
// sph.v1.CheckpointHeader, then little-endian arrays each with its CRC-32) is defined in
// proto/sph/v1/checkpoint.proto; docs/service.md describes checkpoints as behaviour.
//
// What makes a restored run continue bit for bit: the scene is compiled again (compilation is
// deterministic; model_crc32 proves the result is the model the checkpoint was taken with), the
// state proper is restored exactly (positions, velocities, ids and densities in the state's
// current, cell-sorted order; step, time, the continuity update's pending dt, the last
// diagnostics), the masses and pressures are derived exactly as the engine derives them
// (complete_restored_state), and everything else a step needs it rebuilds at its start. The
// engine's results do not depend on the thread count, so the restoring server's
// threads_per_session does not matter either.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "server/engine/model.h"
#include "server/engine/state.h"
#include "server/service/probe_log.h"
#include "sph/v1/checkpoint.pb.h"
#include "sph/v1/scene.pb.h"

namespace sph::service {

inline constexpr uint32_t kCheckpointFormatVersion = 2;
inline constexpr char kCheckpointMagic[8] = {'S', 'P', 'H', 'C', 'K', 'P', 'T', '\0'};
inline constexpr size_t kCheckpointPreambleBytes = 24;
inline constexpr uint64_t kMaxCheckpointHeaderBytes = 16 << 20;

// What a checkpoint is taken from; the caller holds the session's locks while it is written.
template <int Dim>
struct CheckpointSource {
  const v1::Scene* scene = nullptr;
  const Model<Dim>* model = nullptr;
  const State<Dim>* state = nullptr;
  const ProbeLog* probes = nullptr;  // null when the scene has none
  int64_t probe_frame_cursor = 0;
  double total_wall_seconds = 0;
  std::string server_version;
  std::string session;  // "sessions/{id}"
  // The session's own provenance (CheckpointHeader.session_parent, ...): what it continues, and
  // when it was created (nanoseconds since the epoch; 0: not given).
  std::string session_parent;
  int64_t session_parent_step = 0;
  int64_t session_create_unix_nanos = 0;
};

// The checkpoint file of `source`.
template <int Dim>
std::string write_checkpoint(const CheckpointSource<Dim>& source);

// A checkpoint whose container is intact: the header parsed, every section in place, of the
// size its dtype and rows give, and matching its CRC-32.
struct CheckpointFile {
  v1::CheckpointHeader header;
  std::map<std::string, std::string_view> sections;  // views into the bytes given to read
  size_t file_bytes = 0;
};

// Checks the container of `bytes` (which must outlive the result). INVALID_ARGUMENT whose
// message starts "checkpoint: " and names what is wrong: too short, not a checkpoint (magic),
// another format version, the header's length or CRC, truncated or with bytes past its end, a
// section misplaced, overlapping, of the wrong size, or corrupt (its CRC), non-zero padding.
absl::StatusOr<CheckpointFile> read_checkpoint_file(std::string_view bytes);

// The header of a checkpoint whose first bytes are `prefix` (one being received): nullopt until
// the preamble and the whole header are there; INVALID_ARGUMENT as read_checkpoint_file for a
// bad preamble or header.
struct CheckpointHeaderInfo {
  v1::CheckpointHeader header;
  uint64_t file_bytes = 0;  // the length of the file the header describes
};
absl::StatusOr<std::optional<CheckpointHeaderInfo>> read_checkpoint_header(std::string_view prefix);

// What a session continues from when it does not start at t = 0 (a restore or a fork).
template <int Dim>
struct RestoredRun {
  State<Dim> state;
  ProbeLog::Samples probes;  // empty without probes
  int64_t probe_frame_cursor = 0;
  double total_wall_seconds = 0;
  std::string parent;  // the session it continues
  int64_t parent_step = 0;
  // When the session was created, nanoseconds since the epoch; 0: now (a new session). Set for
  // a session restored as itself (from a server's state directory).
  int64_t create_unix_nanos = 0;
};

// The run stored in `file`, for `model`, compiled from file.header.scene(). INVALID_ARGUMENT
// "checkpoint: ..." when the model is not the one the checkpoint was taken with (particle
// counts, model_crc32) or a section or header field does not fit it (sizes, ids, probe
// samples, values).
template <int Dim>
absl::StatusOr<RestoredRun<Dim>> restore_run(const Model<Dim>& model, const CheckpointFile& file);

// The CRC-32 of what compile_scene() made of a scene: initial particles, solid samples, h, c0,
// the first dt and the dt floor (CheckpointHeader.model_crc32).
template <int Dim>
uint32_t model_crc32(const Model<Dim>& model);

// Bytes per value of a section's dtype ("f64", "i64": 8, "u32": 4), 0 for any other.
size_t section_dtype_bytes(const std::string& dtype);

// One array for assemble_checkpoint().
struct SectionBytes {
  std::string name;
  std::string dtype;  // "f64", "i64", "u32"
  int components = 1;
  int64_t rows = 0;
  std::string_view bytes;  // rows * components * sizeof(dtype)
};

// The file of `header` and `sections` (in that order): fills in header.sections and
// data_bytes, the offsets and CRCs. write_checkpoint() uses it; tests use it to forge files
// whose container is intact but whose content is not.
std::string assemble_checkpoint(v1::CheckpointHeader header,
                                const std::vector<SectionBytes>& sections);

}  // namespace sph::service
