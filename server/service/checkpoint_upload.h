// RestoreSession's upload without the transport: a checkpoint file received in pieces and judged
// from its header as soon as that has arrived, so an oversized or unusable checkpoint is refused
// before the rest of it is sent.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "server/service/call_signals.h"
#include "server/service/session_manager.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

// Reads the next message of the upload into *msg; false at the end of the stream.
using UploadReader = std::function<bool(v1::RestoreSessionRequest* msg)>;

// A checkpoint file received whole, for SessionManager::restore.
struct CheckpointUpload {
  std::string file;
  std::string session_id;  // as the first message gave it
  // Counts the session (and so the upload) against the limits from the header on, until
  // restore() takes it over; null when the stream ended before the header was complete.
  std::unique_ptr<SessionManager::Reservation> reservation;
};

// Reads the pieces of a checkpoint file from `read` until the stream ends. Once the header is
// in, reserves the session in `sessions` (SessionManager::reserve_restore) and expects the
// length the header gives. Returns INVALID_ARGUMENT "session_id: give it in the first message
// only" for a later message naming another session_id, the errors of read_checkpoint_header and
// of reserve_restore (logged at debug level), INVALID_ARGUMENT "checkpoint: bytes past the end
// its header announces (N bytes)", CANCELLED "call cancelled" or UNAVAILABLE "server shutting
// down" (checked after every piece).
absl::StatusOr<CheckpointUpload> receive_checkpoint(SessionManager* sessions,
                                                    const UploadReader& read,
                                                    const CallSignals& call);

}  // namespace sph::service
