// CheckpointSession without the transport: a session's checkpoint file (checkpoint.h) handed to
// the client in pieces, so a large one stays under the message size limits.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "absl/status/status.h"
#include "server/service/session.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

// Sends one piece; false once the client is gone.
using CheckpointSink = std::function<bool(const v1::CheckpointSessionResponse&)>;

// Writes the checkpoint of `session` (which the caller holds in use) as sphd `server_version`
// writes it, logs it, and hands it to `sink` in pieces of at most `chunk_bytes` (> 0) bytes, in
// order: each with its offset and the file's total_bytes, the first also with the step, time
// and format version. Returns CANCELLED "client went away" when the sink refuses a piece,
// INTERNAL when the file written cannot be read back.
absl::Status send_checkpoint(Session* session, const std::string& server_version,
                             int64_t chunk_bytes, const CheckpointSink& sink);

}  // namespace sph::service
