// sphctl's file writers (client/output/): a decoded frame of any shape and any float values
// (NaN, infinities, huge), any domain box and any render options, written as .vtp, .ply, .csv
// and .png into a temporary folder, and its surface (any vertices, any face indices) as .vtp,
// .ply and .obj. Each writer must succeed or refuse with INVALID_ARGUMENT;
// nothing may crash or hit undefined behaviour.
#include <fuzzer/FuzzedDataProvider.h>
#include <unistd.h>

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "client/output/frame_writers.h"
#include "client/output/png_render.h"
#include "client/output/surface_writers.h"
#include "fuzz/fuzz_check.h"

namespace {

// A folder of this process's own in memory (/dev/shm), removed at exit (the string is never freed,
// so the exit handler can still read it).
const std::string& out_dir() {
  static const std::string* dir = [] {
    char tmpl[] = "/dev/shm/sph_frame_writers_fuzzer.XXXXXX";
    FUZZ_CHECK(::mkdtemp(tmpl) != nullptr, "mkdtemp");
    auto* d = new std::string(tmpl);
    std::atexit([] { std::filesystem::remove_all(out_dir()); });
    return d;
  }();
  return *dir;
}

float any_float(FuzzedDataProvider& in) {
  if (in.ConsumeBool()) return std::bit_cast<float>(in.ConsumeIntegral<uint32_t>());
  return in.ConsumeFloatingPointInRange<float>(-10.0f, 10.0f);
}

double any_double(FuzzedDataProvider& in) {
  if (in.ConsumeBool()) return std::bit_cast<double>(in.ConsumeIntegral<uint64_t>());
  return in.ConsumeFloatingPointInRange<double>(-10.0, 10.0);
}

// n * components values, or now and then a wrong count.
void fill(FuzzedDataProvider& in, bool present, size_t count, std::vector<float>* v) {
  if (!present) return;
  if (in.ConsumeIntegralInRange(0, 15) == 0) count = in.ConsumeIntegralInRange<size_t>(0, 8);
  v->resize(count);
  for (float& x : *v) x = any_float(in);
}

void check(const absl::Status& st, const char* what) {
  FUZZ_CHECK(st.ok() || st.code() == absl::StatusCode::kInvalidArgument, what, ": ", st.ToString());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzedDataProvider in(data, size);
  sph::client::DecodedFrame f;
  f.dimension = in.ConsumeIntegralInRange(1, 4);
  f.num_particles = in.ConsumeIntegralInRange<int64_t>(in.ConsumeBool() ? -2 : 0, 64);
  f.header.set_step(in.ConsumeIntegral<int64_t>());
  f.header.set_time(any_double(in));
  const uint8_t present = in.ConsumeIntegral<uint8_t>();
  const size_t n = f.num_particles > 0 ? static_cast<size_t>(f.num_particles) : 0;
  const size_t dim = static_cast<size_t>(f.dimension);
  fill(in, present & 1, n * dim, &f.position);
  fill(in, present & 2, n * dim, &f.velocity);
  fill(in, present & 4, n, &f.density);
  fill(in, present & 8, n, &f.pressure);
  if (present & 16) {
    f.kind.resize(n);
    for (auto& k : f.kind) k = in.ConsumeIntegral<uint8_t>();
  }
  if (present & 32) {
    f.id.resize(n);
    for (auto& k : f.id) k = in.ConsumeIntegral<uint32_t>();
  }
  if (present & 64) {
    // A surface: vertices of any values, faces of any indices (some past the vertices).
    f.has_surface = true;
    const size_t nv = in.ConsumeIntegralInRange<size_t>(0, 40);
    fill(in, true, nv * dim, &f.surface_vertices);
    f.surface_faces.resize(in.ConsumeIntegralInRange<size_t>(0, 40) *
                           (in.ConsumeIntegralInRange(0, 7) == 0 ? 1 : dim));
    for (uint32_t& v : f.surface_faces) {
      v = in.ConsumeIntegralInRange<uint32_t>(0, static_cast<uint32_t>(nv + 1));
    }
  }
  std::array<double, 3> lo, hi;
  for (int a = 0; a < 3; ++a) lo[a] = any_double(in), hi[a] = any_double(in);

  sph::client::RenderOptions r;
  r.width = in.ConsumeIntegralInRange(8, 96);
  r.height = in.ConsumeIntegralInRange(8, 96);
  static const char* kColours[] = {"speed", "density", "pressure", "vx",   "vy",
                                   "vz",    "kind",    "id",       "none", "bogus"};
  r.color_field = kColours[in.ConsumeIntegralInRange<size_t>(0, std::size(kColours) - 1)];
  if (in.ConsumeBool()) r.lo = any_double(in);
  if (in.ConsumeBool()) r.hi = any_double(in);
  r.view_axis = in.ConsumeIntegralInRange(-1, 3);
  if (in.ConsumeBool()) r.point_size_px = any_double(in);

  const std::string base = out_dir() + "/frame";
  check(sph::client::write_vtp(f, base + ".vtp"), "write_vtp");
  check(sph::client::write_ply(f, base + ".ply"), "write_ply");
  check(sph::client::write_csv(f, base + ".csv"), "write_csv");
  check(sph::client::render_png(f, lo, hi, r, base + ".png"), "render_png");
  check(sph::client::write_surface_vtp(f, base + "_surface.vtp"), "write_surface_vtp");
  check(sph::client::write_surface_ply(f, base + "_surface.ply"), "write_surface_ply");
  check(sph::client::write_surface_obj(f, base + "_surface.obj"), "write_surface_obj");
  return 0;
}
