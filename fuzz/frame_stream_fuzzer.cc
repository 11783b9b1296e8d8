// The frames sphctl receives: a sequence of sph.v1.FrameChunk messages (records.h) fed to the
// client's FrameAssembler, as StreamFrames and GetFrame replies arrive. Every frame it completes
// must be self-consistent, and must survive the raw frame stream (write_raw, read_raw) bit for
// bit. Seeds: frames the server's encoder made of the example scenes (fuzz_seeds).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <sstream>

#include "client/frame_decoder.h"
#include "client/output/frame_writers.h"
#include "client/output/surface_writers.h"
#include "fuzz/fuzz_check.h"
#include "fuzz/records.h"

namespace {

template <typename T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

void check_frame(const sph::client::DecodedFrame& f) {
  const absl::Status st = sph::client::check_decoded_frame(f);
  FUZZ_CHECK(st.ok(), "the assembler completed an inconsistent frame: ", st.ToString());
  std::stringstream raw;
  const absl::Status w = sph::client::write_raw(f, raw);
  FUZZ_CHECK(w.ok(), w.ToString());
  absl::StatusOr<sph::client::DecodedFrame> back = sph::client::read_raw(raw);
  FUZZ_CHECK(back.ok(), back.status().ToString());
  FUZZ_CHECK(back->num_particles == f.num_particles && back->dimension == f.dimension, "");
  FUZZ_CHECK(same_bits(back->position, f.position) && same_bits(back->velocity, f.velocity) &&
                 same_bits(back->density, f.density) && same_bits(back->pressure, f.pressure) &&
                 back->kind == f.kind && back->id == f.id,
             "raw stream round trip changed the frame");
  if (f.has_surface) {
    const absl::Status s = sph::client::check_decoded_surface(f);
    FUZZ_CHECK(s.ok(), "the assembler completed an inconsistent surface: ", s.ToString());
  }
}

}  // namespace

FUZZ_QUIET_PROTOBUF_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  sph::client::FrameAssembler assembler;
  for (std::string_view record : sph::fuzz::split_records(data, size)) {
    sph::v1::FrameChunk chunk;
    if (!chunk.ParseFromArray(record.data(), static_cast<int>(record.size()))) continue;
    absl::StatusOr<std::optional<sph::client::DecodedFrame>> r = assembler.add(chunk);
    if (!r.ok()) {
      FUZZ_CHECK(r.status().code() == absl::StatusCode::kInvalidArgument ||
                     r.status().code() == absl::StatusCode::kDataLoss,
                 r.status().ToString());
      FUZZ_CHECK(!assembler.in_progress(), "a partial frame kept after an error");
      continue;
    }
    if (*r) check_frame(**r);
  }
  return 0;
}
