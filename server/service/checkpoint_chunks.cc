#include "server/service/checkpoint_chunks.h"

#include <algorithm>
#include <chrono>

#include "server/service/checkpoint.h"
#include "spdlog/spdlog.h"

namespace sph::service {

absl::Status send_checkpoint(Session* session, const std::string& server_version,
                             int64_t chunk_bytes, const CheckpointSink& sink) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string file = session->checkpoint(server_version);
  const double written_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  auto header = read_checkpoint_header(file);
  if (!header.ok() || !*header) {
    return absl::InternalError("checkpoint: the server wrote a file it cannot read");
  }
  const int64_t total = static_cast<int64_t>(file.size());
  spdlog::info("{} checkpointed: step {}, {} bytes written in {:.1f} ms", session->name(),
               (*header)->header.step(), total, written_ms);
  v1::CheckpointSessionResponse msg;
  for (int64_t offset = 0; offset < total; offset += chunk_bytes) {
    msg.Clear();
    if (offset == 0) {
      msg.set_step((*header)->header.step());
      msg.set_time((*header)->header.time());
      msg.set_format_version(static_cast<int32_t>(kCheckpointFormatVersion));
    }
    msg.set_offset(offset);
    msg.set_total_bytes(total);
    msg.set_data(file.data() + offset, static_cast<size_t>(std::min(chunk_bytes, total - offset)));
    if (!sink(msg)) return absl::CancelledError("client went away");
  }
  return absl::OkStatus();
}

}  // namespace sph::service
