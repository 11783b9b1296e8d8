// A checkpoint file as RestoreSession (and CreateSession with a checkpoint) receives it, read
// twice: as given, which exercises the container's checks (preamble, header length and CRC, the
// section table, each section's CRC), and re-sealed: the input's header and section bytes put
// back together with correct offsets and CRCs (assemble_checkpoint), so that mutated content
// reaches the checks behind the CRCs (the scene, the model it compiles to, the state's arrays,
// ids, probe samples, header fields). Seeds: checkpoints of two small sessions (fuzz_seeds).
//
// Properties: a refused file is INVALID_ARGUMENT or RESOURCE_EXHAUSTED with a message; a
// restored session writes back the same state bit for bit, restores again from what it wrote,
// forks, and the session and its fork step to the same bits; nothing non-finite is committed.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz/fuzz_check.h"
#include "fuzz/scene_exercise.h"
#include "server/service/checkpoint.h"
#include "server/service/session_manager.h"

FUZZ_QUIET_PROTOBUF_LOGS()

namespace {

using namespace sph;

constexpr int64_t kSteps = 3;

// The input's header and sections re-assembled into an intact container, or nullopt when the
// input has no header to parse. A section whose dtype is unknown is dropped; one the input does
// not hold whole keeps the rows it holds.
std::optional<std::string> reseal(std::string_view bytes) {
  if (bytes.size() < service::kCheckpointPreambleBytes) return std::nullopt;
  uint64_t header_bytes = 0;
  std::memcpy(&header_bytes, bytes.data() + 16, sizeof header_bytes);
  if (header_bytes > bytes.size() - service::kCheckpointPreambleBytes) return std::nullopt;
  v1::CheckpointHeader header;
  if (!header.ParseFromArray(bytes.data() + service::kCheckpointPreambleBytes,
                             static_cast<int>(header_bytes))) {
    return std::nullopt;
  }
  const uint64_t data_start = (service::kCheckpointPreambleBytes + header_bytes + 7) / 8 * 8;
  const std::string_view data =
      data_start <= bytes.size() ? bytes.substr(data_start) : std::string_view();
  std::vector<service::SectionBytes> sections;
  for (const v1::CheckpointSection& s : header.sections()) {
    const size_t size = service::section_dtype_bytes(s.dtype());
    if (size == 0 || s.components() < 1 || s.components() > 16 || s.rows() < 0) continue;
    const uint64_t row_bytes = static_cast<uint64_t>(s.components()) * size;
    const uint64_t offset = static_cast<uint64_t>(s.offset());
    const std::string_view from = offset <= data.size() ? data.substr(offset) : std::string_view();
    const int64_t rows = static_cast<int64_t>(
        std::min<uint64_t>(static_cast<uint64_t>(s.rows()), from.size() / row_bytes));
    sections.push_back(
        {s.name(), s.dtype(), s.components(), rows, from.substr(0, rows * row_bytes)});
  }
  return service::assemble_checkpoint(header, sections);
}

bool allowed_error(const absl::Status& s) {
  return (s.code() == absl::StatusCode::kInvalidArgument ||
          s.code() == absl::StatusCode::kResourceExhausted) &&
         !s.message().empty();
}

// The state's sections of a checkpoint file, by name (the probe log is left out: a restoring
// server keeps at most its own max_probe_samples).
std::vector<std::pair<std::string, std::string>> state_sections(std::string_view file) {
  absl::StatusOr<service::CheckpointFile> f = service::read_checkpoint_file(file);
  FUZZ_CHECK(f.ok(), "a checkpoint sphd wrote does not read back: ", f.status().ToString());
  std::vector<std::pair<std::string, std::string>> out;
  for (const char* name : {"position", "velocity", "id", "density"}) {
    auto it = f->sections.find(name);
    if (it != f->sections.end()) out.emplace_back(name, std::string(it->second));
  }
  return out;
}

void check_finite(service::Session& session) {
  service::FieldMask all;
  all.position = all.velocity = all.density = all.pressure = true;
  const auto frame = session.snapshot(all);
  for (double x : frame->position) FUZZ_CHECK(std::isfinite(x), "position ", x);
  for (double v : frame->velocity) FUZZ_CHECK(std::isfinite(v), "velocity ", v);
  for (double rho : frame->density) FUZZ_CHECK(std::isfinite(rho), "density ", rho);
  for (double p : frame->pressure) FUZZ_CHECK(std::isfinite(p), "pressure ", p);
}

void exercise(std::string_view bytes) {
  service::Limits limits;
  limits.max_sessions = 4;
  limits.max_particles_per_session = fuzz::kMaxParticles;
  limits.max_total_particles = 4 * fuzz::kMaxParticles;
  limits.max_session_bytes = 16 << 20;  // also bounds the grid (8 bytes a cell)
  limits.max_total_bytes = 64 << 20;
  limits.max_probe_samples = 1000;
  service::SessionManager manager(limits, 1);
  absl::StatusOr<std::shared_ptr<service::Session>> restored = manager.restore(bytes);
  if (!restored.ok()) {
    FUZZ_CHECK(allowed_error(restored.status()), restored.status().ToString());
    return;
  }
  service::Session& session = **restored;
  // What it restored is what the file holds, and what it writes restores again.
  const std::string written = session.checkpoint("fuzz");
  const auto sections = state_sections(written);
  FUZZ_CHECK(sections == state_sections(bytes), "a restored session wrote another state");
  absl::StatusOr<std::shared_ptr<service::Session>> again = manager.restore(written);
  FUZZ_CHECK(again.ok(), "a checkpoint sphd wrote is refused: ", again.status().ToString());
  check_finite(session);

  absl::StatusOr<std::shared_ptr<service::Session>> fork = manager.fork(session.name());
  FUZZ_CHECK(fork.ok(), "fork of a restored session: ", fork.status().ToString());
  const service::AdvanceResult a = session.advance(kSteps, INFINITY, nullptr);
  const service::AdvanceResult b = (*fork)->advance(kSteps, INFINITY, nullptr);
  FUZZ_CHECK(a.steps == b.steps && a.reason == b.reason, "a fork stepped otherwise: ", a.steps,
             " vs ", b.steps, " steps");
  FUZZ_CHECK(
      a.reason == service::StopReason::kReached || a.reason == service::StopReason::kDiverged,
      static_cast<int>(a.reason));
  if (session.diverged()) {
    FUZZ_CHECK(!session.diagnosis().message().empty(), "a divergence without a diagnosis");
  }
  FUZZ_CHECK(state_sections(session.checkpoint("fuzz")) ==
                 state_sections((*fork)->checkpoint("fuzz")),
             "a fork and its original differ after ", a.steps, " steps");
  check_finite(session);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  exercise(bytes);
  if (std::optional<std::string> sealed = reseal(bytes)) exercise(*sealed);
  return 0;
}
