// The server's frame encoder against the client's decoder: arbitrary frame options (as a
// client sends them in StreamFrames / GetFrame) and arbitrary particle data (any doubles,
// NaN and infinities included) and chunk sizes. Options the server accepts must encode into
// chunks the client reassembles into exactly the values the encoding promises: float32 and
// float16 rounding bit for bit, positions quantised to 16 bits within half a step of the
// domain-clamped value, kinds and ids exact; a surface's vertices as the positions (quantised
// ones counted) and its faces exact.
#include <fuzzer/FuzzedDataProvider.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>

#include "absl/strings/match.h"
#include "client/frame_decoder.h"
#include "fuzz/fuzz_check.h"
#include "server/service/frame_encoder.h"
#include "server/service/frame_surface.h"

namespace {

using sph::service::FrameData;

double any_double(FuzzedDataProvider& in) {
  // Mostly ordinary values, sometimes any bit pattern (NaN, infinities, subnormals, huge).
  if (in.ConsumeBool()) return std::bit_cast<double>(in.ConsumeIntegral<uint64_t>());
  return in.ConsumeFloatingPointInRange<double>(-100.0, 100.0);
}

void fill(FuzzedDataProvider& in, size_t count, std::vector<double>* v) {
  v->resize(count);
  for (double& x : *v) x = any_double(in);
}

uint32_t float_bits(float f) { return std::bit_cast<uint32_t>(f); }

void check_floats(const std::vector<double>& src, const std::vector<float>& got, bool half,
                  const char* what) {
  FUZZ_CHECK(got.size() == src.size(), what, ": ", got.size(), " values, sent ", src.size());
  for (size_t i = 0; i < src.size(); ++i) {
    const float want = half ? sph::service::half_to_float(sph::service::double_to_half(src[i]))
                            : static_cast<float>(src[i]);
    FUZZ_CHECK(float_bits(got[i]) == float_bits(want) || (std::isnan(got[i]) && std::isnan(want)),
               what, "[", i, "]: sent ", src[i], ", got ", got[i], ", expected ", want);
  }
}

void check_quantized(const FrameData& d, const std::vector<float>& got) {
  const int dim = d.dimension;
  FUZZ_CHECK(got.size() == d.position.size(), "quantised positions: ", got.size());
  for (size_t i = 0; i < got.size(); ++i) {
    const int a = static_cast<int>(i % dim);
    const double lo = d.domain_lo[a], hi = d.domain_hi[a], x = d.position[i];
    if (!(hi > lo) || !std::isfinite(hi - lo) || !std::isfinite(x)) continue;
    const double step = (hi - lo) / 65535.0;
    const double want = std::clamp(x, lo, hi);
    const double tol = 0.5 * step * (1 + 1e-9) + 1.2e-7 * std::max(std::abs(lo), std::abs(hi));
    if (std::abs(want) + tol > std::numeric_limits<float>::max()) continue;  // past float
    FUZZ_CHECK(std::abs(got[i] - want) <= tol, "position[", i, "]: sent ", x, " in [", lo, ", ", hi,
               "], got ", got[i]);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzedDataProvider in(data, size);
  sph::v1::FrameRequestOptions options;
  const int num_fields = in.ConsumeIntegralInRange(0, 8);
  for (int i = 0; i < num_fields; ++i)
    options.mutable_fields()->Add(in.ConsumeIntegralInRange(-1, 9));
  options.set_encoding(static_cast<sph::v1::Encoding>(in.ConsumeIntegralInRange(-1, 4)));
  options.set_particles(static_cast<sph::v1::ParticleSet>(in.ConsumeIntegralInRange(-1, 3)));
  if (in.ConsumeIntegralInRange(0, 3) == 0) {
    sph::v1::SurfaceRequest* s = options.mutable_surface();
    if (in.ConsumeBool()) s->set_voxel_factor(any_double(in));
    if (in.ConsumeBool()) s->set_adaptivity(any_double(in));
    if (in.ConsumeBool()) s->set_smoothing_iterations(in.ConsumeIntegralInRange(-2, 60));
    s->set_omit_particles(in.ConsumeBool());
  }
  const absl::Status valid = sph::service::validate_frame_options(options, "frame");
  if (!valid.ok()) {
    FUZZ_CHECK(valid.code() == absl::StatusCode::kInvalidArgument &&
                   absl::StartsWith(valid.message(), "frame."),
               valid.ToString());
    return 0;
  }

  FrameData d;
  d.dimension = in.ConsumeBool() ? 3 : 2;
  d.num_particles = in.ConsumeIntegralInRange<int64_t>(0, 300);
  d.num_fluid = in.ConsumeIntegralInRange<int64_t>(0, d.num_particles);
  d.step = in.ConsumeIntegral<int64_t>();
  d.time = any_double(in);
  // The domain of a valid scene (compile_scene): finite, hi > lo, hi - lo finite.
  for (int a = 0; a < d.dimension; ++a) {
    const double lo = in.ConsumeFloatingPoint<double>();
    const double hi = lo + std::abs(in.ConsumeFloatingPoint<double>());
    const bool ok = std::isfinite(lo) && std::isfinite(hi) && hi > lo && std::isfinite(hi - lo);
    d.domain_lo[a] = ok ? lo : 0.0;
    d.domain_hi[a] = ok ? hi : 1.0;
  }
  const size_t n = static_cast<size_t>(d.num_particles), dim = static_cast<size_t>(d.dimension);
  const std::vector<sph::v1::Field> fields = sph::service::effective_fields(options);
  const auto wanted = [&](sph::v1::Field f) {
    return std::find(fields.begin(), fields.end(), f) != fields.end();
  };
  if (wanted(sph::v1::FIELD_POSITION)) fill(in, n * dim, &d.position);
  if (wanted(sph::v1::FIELD_VELOCITY)) fill(in, n * dim, &d.velocity);
  if (wanted(sph::v1::FIELD_DENSITY)) fill(in, n, &d.density);
  if (wanted(sph::v1::FIELD_PRESSURE)) fill(in, n, &d.pressure);
  if (wanted(sph::v1::FIELD_KIND)) {
    d.kind.resize(n);
    for (auto& k : d.kind) k = in.ConsumeIntegral<uint8_t>();
  }
  if (wanted(sph::v1::FIELD_ID)) {
    d.id.resize(n);
    for (auto& k : d.id) k = in.ConsumeIntegral<uint32_t>();
  }
  const int64_t chunk_bytes = in.ConsumeIntegralInRange<int64_t>(1024, 4096);
  // A surface of any vertices (NaN and infinities included) and faces indexing them.
  std::optional<sph::service::FrameSurface> surface;
  if (options.has_surface()) {
    surface.emplace();
    sph::surface::SurfaceMesh& m = surface->mesh;
    m.dimension = d.dimension;
    const size_t nv = in.ConsumeIntegralInRange<size_t>(0, 200);
    fill(in, nv * dim, &m.vertices);
    if (nv > 0) {
      m.faces.resize(dim * in.ConsumeIntegralInRange<size_t>(0, 200));
      for (uint32_t& f : m.faces) f = in.ConsumeIntegralInRange<uint32_t>(0, nv - 1);
    }
  }

  // Two frames through one assembler, as a stream delivers them.
  sph::client::FrameAssembler assembler;
  for (int64_t frame_index = 0; frame_index < 2; ++frame_index) {
    std::optional<sph::client::DecodedFrame> got;
    sph::service::encode_frame(
        d, options, frame_index, 3, chunk_bytes,
        [&](sph::v1::FrameChunk&& chunk) {
          auto r = assembler.add(chunk);
          FUZZ_CHECK(r.ok(), "the client refused the server's frame: ", r.status().ToString());
          FUZZ_CHECK(!got.has_value(), "a frame completed early");
          if (*r) got = std::move(**r);
          return true;
        },
        surface ? &*surface : nullptr);
    FUZZ_CHECK(got.has_value(), "no frame completed");
    FUZZ_CHECK(got->num_particles == d.num_particles && got->dimension == d.dimension &&
                   got->header.step() == d.step && got->header.frames_missed() == 3 &&
                   got->header.frame_index() == frame_index,
               "header");
    const sph::v1::Encoding e = options.encoding();
    const bool half = e == sph::v1::ENCODING_FLOAT16;
    if (e == sph::v1::ENCODING_QUANTIZED16) {
      if (wanted(sph::v1::FIELD_POSITION)) check_quantized(d, got->position);
    } else {
      check_floats(d.position, got->position, half, "position");
    }
    check_floats(d.velocity, got->velocity, half, "velocity");
    check_floats(d.density, got->density, half, "density");
    check_floats(d.pressure, got->pressure, half, "pressure");
    FUZZ_CHECK(got->kind == d.kind && got->id == d.id, "kind or id changed");
    FUZZ_CHECK(got->has_surface == surface.has_value(), "surface presence");
    if (surface) {
      const sph::surface::SurfaceMesh& m = surface->mesh;
      FUZZ_CHECK(got->surface_faces == m.faces, "surface faces changed");
      if (e == sph::v1::ENCODING_QUANTIZED16) {
        FUZZ_CHECK(got->surface_vertices.size() == m.vertices.size(), "surface vertex count");
      } else {
        check_floats(m.vertices, got->surface_vertices, half, "surface vertex");
      }
    }
  }
  return 0;
}
