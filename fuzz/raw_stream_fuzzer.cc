// `sphctl ... --format raw` output read back by read_raw (client/output/frame_writers.h): any
// bytes. Every frame read must be self-consistent and read back the same after write_raw.
// Seeds: raw streams of frames of the example scenes (fuzz_seeds).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <string>

#include "client/output/frame_writers.h"
#include "fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  for (int frames = 0;; ++frames) {
    absl::StatusOr<sph::client::DecodedFrame> f = sph::client::read_raw(in);
    if (!f.ok()) {
      const absl::StatusCode c = f.status().code();
      FUZZ_CHECK(c == absl::StatusCode::kNotFound || c == absl::StatusCode::kInvalidArgument ||
                     c == absl::StatusCode::kDataLoss,
                 f.status().ToString());
      break;
    }
    const absl::Status st = sph::client::check_decoded_frame(*f);
    FUZZ_CHECK(st.ok(), "read_raw returned an inconsistent frame: ", st.ToString());
    std::stringstream again;
    FUZZ_CHECK(sph::client::write_raw(*f, again).ok(), "");
    absl::StatusOr<sph::client::DecodedFrame> g = sph::client::read_raw(again);
    FUZZ_CHECK(g.ok(), g.status().ToString());
    const auto bits_equal = [](const std::vector<float>& a, const std::vector<float>& b) {
      return a.size() == b.size() &&
             (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);
    };
    FUZZ_CHECK(g->num_particles == f->num_particles && g->dimension == f->dimension &&
                   g->header.step() == f->header.step() && bits_equal(g->position, f->position) &&
                   bits_equal(g->velocity, f->velocity) && bits_equal(g->density, f->density) &&
                   bits_equal(g->pressure, f->pressure) && g->kind == f->kind && g->id == f->id,
               "write_raw then read_raw changed frame ", frames);
  }
  return 0;
}
