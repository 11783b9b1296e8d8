#include "server/service/checkpoint_upload.h"

#include <optional>

#include "absl/strings/str_format.h"
#include "server/service/checkpoint.h"
#include "spdlog/spdlog.h"

namespace sph::service {

absl::StatusOr<CheckpointUpload> receive_checkpoint(SessionManager* sessions,
                                                    const UploadReader& read,
                                                    const CallSignals& call) {
  CheckpointUpload up;
  std::optional<uint64_t> expected;  // the file's length, once its header is in
  v1::RestoreSessionRequest msg;
  for (bool first = true; read(&msg); first = false) {
    if (first) {
      up.session_id = msg.session_id();
    } else if (!msg.session_id().empty() && msg.session_id() != up.session_id) {
      return absl::InvalidArgumentError("session_id: give it in the first message only");
    }
    up.file += msg.data();
    if (!expected) {
      auto header = read_checkpoint_header(up.file);
      if (!header.ok()) return header.status();
      if (*header) {
        expected = (*header)->file_bytes;
        auto reservation = sessions->reserve_restore((*header)->header, *expected, up.session_id);
        if (!reservation.ok()) {
          spdlog::debug("restore refused: {}", reservation.status().ToString());
          return reservation.status();
        }
        up.reservation = *std::move(reservation);
        up.file.reserve(*expected);
      }
    }
    if (expected && up.file.size() > *expected) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "checkpoint: bytes past the end its header announces (%d bytes)", *expected));
    }
    if (call.cancelled()) return absl::CancelledError("call cancelled");
    if (call.shutting_down()) return absl::UnavailableError("server shutting down");
  }
  return up;
}

}  // namespace sph::service
