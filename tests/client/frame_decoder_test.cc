// Frame decoder: round trips through the server's encoder, reassembly of large frames, and
// malformed chunk sequences (each an error, never a crash).
#include "client/frame_decoder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "google/protobuf/stubs/logging.h"
#include "server/service/frame_encoder.h"

namespace sph::client {
namespace {

using service::FrameData;
using v1::FrameChunk;
using v1::FrameRequestOptions;

constexpr v1::Field kAllFields[] = {v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_DENSITY,
                                    v1::FIELD_PRESSURE, v1::FIELD_KIND,     v1::FIELD_ID};

FrameRequestOptions options_for(const std::vector<v1::Field>& fields, v1::Encoding encoding) {
  FrameRequestOptions o;
  for (v1::Field f : fields) o.add_fields(f);
  o.set_encoding(encoding);
  return o;
}

// n random particles: fluid inside the box, the last tenth solid and partly just outside it.
FrameData random_frame(int dim, int64_t n, uint32_t seed) {
  FrameData d;
  d.dimension = dim;
  d.step = 1000 + seed;
  d.time = 0.5 * seed;
  d.num_particles = n;
  d.num_fluid = n - n / 10;
  d.domain_lo = {-0.5, 0.0, 1.0};
  d.domain_hi = {1.5, 2.0, 1.25};
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  d.position.resize(n * dim);
  d.velocity.resize(n * dim);
  d.density.resize(n);
  d.pressure.resize(n);
  d.kind.resize(n);
  d.id.resize(n);
  for (int64_t i = 0; i < n; ++i) {
    const bool solid = i >= d.num_fluid;
    for (int a = 0; a < dim; ++a) {
      const double w = d.domain_hi[a] - d.domain_lo[a];
      d.position[i * dim + a] = d.domain_lo[a] + (solid ? -0.02 + 1.04 * u(rng) : u(rng)) * w;
      d.velocity[i * dim + a] = solid ? 0.0 : 2.0 * g(rng);
    }
    d.density[i] = 1000.0 + 15.0 * g(rng);
    d.pressure[i] = 20000.0 * u(rng);  // stays inside float16's range
    d.kind[i] = solid ? 1 : 0;
    d.id[i] = static_cast<uint32_t>(i);
  }
  d.diagnostics.set_step(d.step);
  d.diagnostics.set_time(d.time);
  d.diagnostics.set_num_fluid(d.num_fluid);
  d.diagnostics.set_num_solid(n - d.num_fluid);
  return d;
}

std::vector<FrameChunk> encode(const FrameData& d, const FrameRequestOptions& o,
                               int64_t chunk_bytes, int64_t frame_index = 0,
                               int64_t frames_missed = 0) {
  std::vector<FrameChunk> chunks;
  service::encode_frame(d, o, frame_index, frames_missed, chunk_bytes, [&](FrameChunk&& c) {
    chunks.push_back(std::move(c));
    return true;
  });
  return chunks;
}

// Feeds a frame's chunks; the last must complete it, the others must ask for more.
DecodedFrame assemble(FrameAssembler& a, const std::vector<FrameChunk>& chunks) {
  for (size_t k = 0; k < chunks.size(); ++k) {
    auto r = a.add(chunks[k]);
    EXPECT_TRUE(r.ok()) << "chunk " << k << ": " << r.status();
    if (!r.ok()) return {};
    if (k + 1 < chunks.size()) {
      EXPECT_FALSE(r->has_value()) << "frame complete after chunk " << k;
    } else {
      EXPECT_TRUE(r->has_value()) << "frame incomplete after its last chunk";
      if (r->has_value()) return std::move(**r);
    }
  }
  return {};
}

enum class Precision { kExact, kHalf, kQuantised };

void expect_floats(const std::vector<float>& got, const std::vector<double>& want,
                   Precision precision, int dim, const FrameData& d, const char* what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < want.size(); ++i) {
    const double x = want[i];
    switch (precision) {
      case Precision::kExact:
        ASSERT_EQ(got[i], static_cast<float>(x)) << what << "[" << i << "]";
        break;
      case Precision::kHalf:
        ASSERT_EQ(got[i], service::half_to_float(service::double_to_half(x)))
            << what << "[" << i << "]";
        ASSERT_LE(std::fabs(got[i] - x), std::max(std::fabs(x) * 0x1p-11, 0x1p-25))
            << what << "[" << i << "] = " << x;
        break;
      case Precision::kQuantised: {
        const int a = static_cast<int>(i % dim);
        const double lo = d.domain_lo[a], hi = d.domain_hi[a];
        const double clamped = std::clamp(x, lo, hi);
        const double half_step = (hi - lo) / 65535.0 / 2.0;
        ASSERT_LE(std::fabs(got[i] - clamped), half_step * (1 + 1e-9) + std::fabs(x) * 0x1p-24)
            << what << "[" << i << "] = " << x;
        break;
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Round trips

struct RoundTripParam {
  int dim;
  v1::Encoding encoding;
};

class RoundTrip : public testing::TestWithParam<RoundTripParam> {};

TEST_P(RoundTrip, EveryFieldCombination) {
  const auto [dim, encoding] = GetParam();
  const FrameData d = random_frame(dim, 10007, 17 + dim);
  // Every non-empty subset in canonical order, all six reversed, and none (= position).
  std::vector<std::vector<v1::Field>> combos;
  for (int mask = 1; mask < 64; ++mask) {
    std::vector<v1::Field> c;
    for (int b = 0; b < 6; ++b) {
      if (mask & (1 << b)) c.push_back(kAllFields[b]);
    }
    combos.push_back(c);
  }
  combos.emplace_back(std::rbegin(kAllFields), std::rend(kAllFields));
  combos.emplace_back();
  const bool half = encoding == v1::ENCODING_FLOAT16;
  const bool quantised = encoding == v1::ENCODING_QUANTIZED16;
  FrameAssembler assembler;  // one assembler for the whole sequence of frames
  int64_t frame_index = 0;
  for (const auto& fields : combos) {
    const auto o = options_for(fields, encoding);
    const std::vector<v1::Field> eff = service::effective_fields(o);
    auto has = [&](v1::Field f) { return std::find(eff.begin(), eff.end(), f) != eff.end(); };
    SCOPED_TRACE(testing::Message() << "fields " << o.ShortDebugString());
    // An odd chunk size, so chunk boundaries cut through elements.
    const auto chunks = encode(d, o, 4099, frame_index, frame_index % 3);
    const DecodedFrame f = assemble(assembler, chunks);
    ASSERT_FALSE(assembler.in_progress());
    EXPECT_EQ(f.dimension, dim);
    EXPECT_EQ(f.num_particles, d.num_particles);
    EXPECT_EQ(f.header.frame_index(), frame_index);
    EXPECT_EQ(f.header.frames_missed(), frame_index % 3);
    EXPECT_EQ(f.header.step(), d.step);
    EXPECT_EQ(f.header.time(), d.time);
    EXPECT_EQ(f.header.diagnostics().SerializeAsString(), d.diagnostics.SerializeAsString());
    const Precision fp = half ? Precision::kHalf : Precision::kExact;
    if (has(v1::FIELD_POSITION)) {
      expect_floats(f.position, d.position, quantised ? Precision::kQuantised : fp, dim, d,
                    "position");
    } else {
      EXPECT_TRUE(f.position.empty());
    }
    if (has(v1::FIELD_VELOCITY)) {
      expect_floats(f.velocity, d.velocity, fp, dim, d, "velocity");
    } else {
      EXPECT_TRUE(f.velocity.empty());
    }
    if (has(v1::FIELD_DENSITY)) {
      expect_floats(f.density, d.density, fp, dim, d, "density");
    } else {
      EXPECT_TRUE(f.density.empty());
    }
    if (has(v1::FIELD_PRESSURE)) {
      expect_floats(f.pressure, d.pressure, fp, dim, d, "pressure");
    } else {
      EXPECT_TRUE(f.pressure.empty());
    }
    EXPECT_EQ(f.kind, has(v1::FIELD_KIND) ? d.kind : std::vector<uint8_t>());
    EXPECT_EQ(f.id, has(v1::FIELD_ID) ? d.id : std::vector<uint32_t>());
    ++frame_index;
    if (testing::Test::HasFailure()) return;
  }
}

INSTANTIATE_TEST_SUITE_P(DimsAndEncodings, RoundTrip,
                         testing::Values(RoundTripParam{2, v1::ENCODING_UNSPECIFIED},
                                         RoundTripParam{2, v1::ENCODING_FLOAT32},
                                         RoundTripParam{2, v1::ENCODING_FLOAT16},
                                         RoundTripParam{2, v1::ENCODING_QUANTIZED16},
                                         RoundTripParam{3, v1::ENCODING_UNSPECIFIED},
                                         RoundTripParam{3, v1::ENCODING_FLOAT32},
                                         RoundTripParam{3, v1::ENCODING_FLOAT16},
                                         RoundTripParam{3, v1::ENCODING_QUANTIZED16}),
                         [](const testing::TestParamInfo<RoundTripParam>& info) {
                           return absl::StrCat(info.param.dim, "D_",
                                               v1::Encoding_Name(info.param.encoding));
                         });

TEST(FrameAssembler, EmptyFrame) {
  const FrameData d = random_frame(3, 0, 1);
  FrameAssembler a;
  const auto chunks =
      encode(d, options_for({v1::FIELD_POSITION, v1::FIELD_KIND}, v1::ENCODING_QUANTIZED16), 1024);
  ASSERT_EQ(chunks.size(), 1u);
  const DecodedFrame f = assemble(a, chunks);
  EXPECT_EQ(f.num_particles, 0);
  EXPECT_EQ(f.dimension, 3);
  EXPECT_TRUE(f.position.empty());
  EXPECT_TRUE(f.kind.empty());
}

// Regression (frame_encode_fuzzer): a quantisation box as wide as double's range decoded
// positions as lo + q * (hi - lo) / 65535, which overflowed to inf near hi.
TEST(FrameAssembler, QuantisedPositionsStayFiniteForAHugeBox) {
  FrameData d = random_frame(2, 4, 1);
  d.domain_lo = {-std::numeric_limits<double>::max(), -1.0, 0.0};
  d.domain_hi = {0.0, 1.0, 0.0};
  d.position = {-100.0, 0.5, 0.0, -1.0, -1e30, 0.25, 7.0, 1.0};
  FrameAssembler a;
  const DecodedFrame f =
      assemble(a, encode(d, options_for({v1::FIELD_POSITION}, v1::ENCODING_QUANTIZED16), 1024));
  ASSERT_EQ(f.position.size(), d.position.size());
  expect_floats(f.position, d.position, Precision::kQuantised, 2, d, "position");
  // Along x every one is within half a step (2.7e303) of hi = 0, and decodes to it exactly.
  for (int i = 0; i < 4; ++i) EXPECT_EQ(f.position[2 * i], 0.0f) << i;
}

TEST(FrameAssembler, LargeFrameInMebibyteChunks) {
  const int64_t n = 200000;
  const FrameData d = random_frame(3, n, 5);
  const auto o = options_for({v1::FIELD_POSITION, v1::FIELD_VELOCITY}, v1::ENCODING_FLOAT32);
  const int64_t mib = int64_t{1} << 20;
  const auto chunks = encode(d, o, mib, 12);
  const int64_t payload = n * 3 * 4 * 2;  // 4.8 MB
  ASSERT_EQ(static_cast<int64_t>(chunks.size()), (payload + mib - 1) / mib);
  EXPECT_EQ(chunks[0].header().payload_bytes(), payload);
  for (const FrameChunk& c : chunks) {
    EXPECT_LE(static_cast<int64_t>(c.data().size()), mib);
    EXPECT_LT(static_cast<int64_t>(c.ByteSizeLong()), 4 * mib);  // gRPC's default receive limit
  }
  FrameAssembler a;
  DecodedFrame f;
  double first = 0, best = 1e30;
  for (int rep = 0; rep < 3; ++rep) {  // the first run pays for fresh pages
    const auto t0 = std::chrono::steady_clock::now();
    f = assemble(a, chunks);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (rep == 0) first = s;
    best = std::min(best, s);
  }
  std::printf(
      "[ speed    ] reassemble + decode 200k particles (pos+vel f32, %zu chunks): first "
      "%.2f ms, best of 3 %.2f ms\n",
      chunks.size(), first * 1e3, best * 1e3);
  EXPECT_EQ(f.header.frame_index(), 12);
  expect_floats(f.position, d.position, Precision::kExact, 3, d, "position");
  expect_floats(f.velocity, d.velocity, Precision::kExact, 3, d, "velocity");
}

TEST(FrameAssembler, DecodesKnownBytes) {
  // A hand-written frame: 2 particles in 2D, u16 positions over [0, 2] x [-1, 1], f16 density.
  FrameChunk c;
  c.set_frame_index(3);
  v1::FrameHeader* h = c.mutable_header();
  h->set_frame_index(3);
  h->set_num_particles(2);
  h->set_dimension(2);
  h->set_num_chunks(1);
  h->set_payload_bytes(12);
  v1::FieldBlock* p = h->add_blocks();
  p->set_field(v1::FIELD_POSITION);
  p->set_dtype("u16");
  p->set_components(2);
  p->set_offset(0);
  p->set_length(8);
  p->add_quantization_lo(0);
  p->add_quantization_lo(-1);
  p->add_quantization_hi(2);
  p->add_quantization_hi(1);
  v1::FieldBlock* rho = h->add_blocks();
  rho->set_field(v1::FIELD_DENSITY);
  rho->set_dtype("f16");
  rho->set_components(1);
  rho->set_offset(8);
  rho->set_length(4);
  c.set_data(std::string("\x00\x00\xff\xff\xff\xff\x00\x00\x00\x3c\x00\xc0", 12));
  FrameAssembler a;
  auto r = a.add(c);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->has_value());
  const DecodedFrame& f = **r;
  EXPECT_EQ(f.position, (std::vector<float>{0.0f, 1.0f, 2.0f, -1.0f}));
  EXPECT_EQ(f.density, (std::vector<float>{1.0f, -2.0f}));
}

// ---------------------------------------------------------------------------------------------
// Malformed input

// A valid 3D frame of 1000 particles (position, velocity, id; 28000 bytes) in 7 chunks.
std::vector<FrameChunk> base_frame(v1::Encoding encoding = v1::ENCODING_FLOAT32) {
  static const FrameData d = random_frame(3, 1000, 99);
  return encode(d, options_for({v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_ID}, encoding),
                4096);
}

struct BadCase {
  const char* name;
  std::function<void(std::vector<FrameChunk>&)> mutate;
  absl::StatusCode code;
  const char* message;  // a substring of the first error
  v1::Encoding encoding = v1::ENCODING_FLOAT32;
};

v1::FieldBlock& block(std::vector<FrameChunk>& c, int i) {
  return *c[0].mutable_header()->mutable_blocks(i);
}

const std::vector<BadCase>& bad_cases() {
  using C = std::vector<FrameChunk>;
  constexpr auto kData = absl::StatusCode::kDataLoss;
  constexpr auto kArg = absl::StatusCode::kInvalidArgument;
  constexpr int64_t kMax = std::numeric_limits<int64_t>::max();
  static const std::vector<BadCase> cases = {
      // Sequence.
      {"starts without chunk 0", [](C& c) { c.erase(c.begin()); }, kData, "without its chunk 0"},
      {"negative chunk index", [](C& c) { c[0].set_chunk_index(-1); }, kData,
       "chunk -1 of frame 0 without its chunk 0"},
      {"chunk 0 without header", [](C& c) { c[0].clear_header(); }, kArg, "has no header"},
      {"chunks swapped", [](C& c) { std::swap(c[1], c[2]); }, kData,
       "chunk 2 of frame 0 out of order: expected chunk 1"},
      {"chunk repeated", [](C& c) { c.insert(c.begin() + 2, c[1]); }, kData,
       "chunk 1 of frame 0 out of order: expected chunk 2"},
      {"chunk missing", [](C& c) { c.erase(c.begin() + 3); }, kData, "out of order"},
      {"chunk 0 repeated", [](C& c) { c.insert(c.begin() + 1, c[0]); }, kData,
       "chunk 0 of frame 0 out of order"},
      {"chunk of another frame", [](C& c) { c[2].set_frame_index(9); }, kData,
       "chunk 2 of frame 9 while frame 0 is incomplete (2 of 7 chunks)"},
      {"next frame starts early",
       [](C& c) {
         c.resize(3);
         C next = base_frame();
         for (auto& k : next) k.set_frame_index(1);
         next[0].mutable_header()->set_frame_index(1);
         c.insert(c.end(), next.begin(), next.end());
       },
       kData, "chunk 0 of frame 1 while frame 0 is incomplete"},
      {"chunk beyond num_chunks",
       [](C& c) {
         FrameChunk extra = c.back();
         extra.set_chunk_index(7);
         c.push_back(extra);
       },
       kData, "chunk 7 of frame 0: num_chunks exceeded"},
      {"num_chunks too small", [](C& c) { c[0].mutable_header()->set_num_chunks(3); }, kData,
       "frame 0 ended after 12288 of its 28000 payload bytes"},
      {"num_chunks zero", [](C& c) { c[0].mutable_header()->set_num_chunks(0); }, kArg,
       "header.num_chunks: 0 < 1"},
      {"num_chunks negative", [](C& c) { c[0].mutable_header()->set_num_chunks(-5); }, kArg,
       "header.num_chunks"},
      {"header on a later chunk", [](C& c) { *c[1].mutable_header() = c[0].header(); }, kArg,
       "chunk 1 of frame 0 has a header"},
      {"header frame_index differs", [](C& c) { c[0].mutable_header()->set_frame_index(4); }, kArg,
       "header.frame_index is 4"},
      {"more data than payload_bytes", [](C& c) { c.back().mutable_data()->push_back('x'); }, kData,
       "more than payload_bytes 28000"},
      {"oversized first chunk", [](C& c) { c[0].mutable_data()->append(30000, 'x'); }, kData,
       "more than payload_bytes"},
      {"payload short", [](C& c) { c.back().mutable_data()->pop_back(); }, kData,
       "ended after 27999 of its 28000"},
      {"last chunk empty", [](C& c) { c.back().clear_data(); }, kData, "ended after"},
      // Header layout.
      {"dimension 4", [](C& c) { c[0].mutable_header()->set_dimension(4); }, kArg,
       "header.dimension: 4 is not 2 or 3"},
      {"dimension 0", [](C& c) { c[0].mutable_header()->set_dimension(0); }, kArg,
       "header.dimension"},
      {"num_particles negative", [](C& c) { c[0].mutable_header()->set_num_particles(-1); }, kArg,
       "header.num_particles: -1 < 0"},
      {"num_particles disagrees", [](C& c) { c[0].mutable_header()->set_num_particles(999); }, kArg,
       "header.blocks[0].length: 12000 bytes, but 999 particles x 3 components"},
      {"num_particles huge", [](C& c) { c[0].mutable_header()->set_num_particles(kMax / 2); }, kArg,
       "disagree"},
      {"num_particles max", [](C& c) { c[0].mutable_header()->set_num_particles(kMax); }, kArg,
       "disagree"},
      {"payload_bytes negative", [](C& c) { c[0].mutable_header()->set_payload_bytes(-1); }, kArg,
       "header.payload_bytes: -1 < 0"},
      {"payload_bytes above the blocks",
       [](C& c) { c[0].mutable_header()->set_payload_bytes(28001); }, kArg,
       "blocks' lengths sum to 28000"},
      {"payload_bytes below the blocks",
       [](C& c) { c[0].mutable_header()->set_payload_bytes(27000); }, kArg, "header.blocks[2]"},
      {"block offset at the end", [](C& c) { block(c, 2).set_offset(28000); }, kArg,
       "header.blocks[2].offset 28000, length 4000: outside the payload of 28000 bytes"},
      {"block offset negative", [](C& c) { block(c, 1).set_offset(-4); }, kArg,
       "outside the payload"},
      {"block length negative", [](C& c) { block(c, 1).set_length(-12000); }, kArg,
       "outside the payload"},
      {"block offset + length overflows",
       [](C& c) {
         block(c, 0).set_offset(kMax);
         block(c, 0).set_length(kMax);
       },
       kArg, "outside the payload"},
      {"block length disagrees", [](C& c) { block(c, 2).set_length(3996); }, kArg,
       "header.blocks[2].length: 3996 bytes, but 1000 particles x 1 components x 4 bytes"},
      {"blocks overlap",
       [](C& c) {
         block(c, 1).set_offset(0);
         block(c, 0).set_offset(16000);
       },
       kArg, "overlaps"},
      {"unknown dtype", [](C& c) { block(c, 1).set_dtype("f64"); }, kArg,
       "header.blocks[1].dtype: unknown dtype \"f64\""},
      {"empty dtype", [](C& c) { block(c, 0).clear_dtype(); }, kArg, "unknown dtype \"\""},
      {"dtype of another field", [](C& c) { block(c, 2).set_dtype("f32"); }, kArg,
       "header.blocks[2].dtype: \"f32\" is not a dtype of FIELD_ID"},
      {"u16 velocity", [](C& c) { block(c, 1).set_dtype("u16"); }, kArg,
       "is not a dtype of FIELD_VELOCITY"},
      {"wrong components", [](C& c) { block(c, 1).set_components(2); }, kArg,
       "header.blocks[1].components: 2 for FIELD_VELOCITY, expected 3"},
      {"FIELD_UNSPECIFIED block", [](C& c) { block(c, 1).set_field(v1::FIELD_UNSPECIFIED); }, kArg,
       "header.blocks[1].field: FIELD_UNSPECIFIED"},
      {"field given twice", [](C& c) { block(c, 1).set_field(v1::FIELD_POSITION); }, kArg,
       "header.blocks[1].field: FIELD_POSITION given twice"},
      {"unknown field with zero components",
       [](C& c) {
         block(c, 1).set_field(static_cast<v1::Field>(42));
         block(c, 1).set_components(0);
       },
       kArg, "header.blocks[1].components: 0 < 1"},
      {"u16 without its box", [](C& c) { block(c, 0).clear_quantization_hi(); }, kArg,
       "quantization_lo/hi: 3/0 values, expected 3", v1::ENCODING_QUANTIZED16},
      {"u16 with a NaN box",
       [](C& c) { block(c, 0).set_quantization_lo(1, std::numeric_limits<double>::quiet_NaN()); },
       kArg, "quantization_lo/hi[1]: not finite", v1::ENCODING_QUANTIZED16},
  };
  return cases;
}

TEST(FrameAssembler, BaseFrameIsValid) {
  const auto chunks = base_frame();
  ASSERT_EQ(chunks.size(), 7u);
  FrameAssembler a;
  const DecodedFrame f = assemble(a, chunks);
  EXPECT_EQ(f.num_particles, 1000);
  EXPECT_EQ(f.id.size(), 1000u);
}

TEST(FrameAssembler, MalformedSequencesGiveErrors) {
  for (const BadCase& bc : bad_cases()) {
    SCOPED_TRACE(bc.name);
    std::vector<FrameChunk> chunks = base_frame(bc.encoding);
    bc.mutate(chunks);
    FrameAssembler a;
    std::optional<absl::Status> error;
    int frames = 0;
    for (const FrameChunk& c : chunks) {
      auto r = a.add(c);
      if (!r.ok()) {
        error = r.status();
        break;
      }
      if (r->has_value()) ++frames;
    }
    ASSERT_TRUE(error.has_value()) << "no error; " << frames << " frame(s) decoded";
    EXPECT_EQ(error->code(), bc.code) << *error;
    EXPECT_NE(error->message().find(bc.message), std::string::npos)
        << "message: " << error->message() << "\nwanted: " << bc.message;
    // The assembler starts over: a good frame right after decodes.
    EXPECT_FALSE(a.in_progress());
    auto good = base_frame();
    for (auto& c : good) c.set_frame_index(50);
    good[0].mutable_header()->set_frame_index(50);
    const DecodedFrame f = assemble(a, good);
    EXPECT_EQ(f.num_particles, 1000);
  }
}

TEST(FrameAssembler, UnknownFieldBlocksAreSkipped) {
  auto chunks = base_frame();
  // Relabel the id block as a future field with a future-but-known dtype layout.
  block(chunks, 2).set_field(static_cast<v1::Field>(42));
  FrameAssembler a;
  const DecodedFrame f = assemble(a, chunks);
  EXPECT_EQ(f.num_particles, 1000);
  EXPECT_EQ(f.position.size(), 3000u);
  EXPECT_TRUE(f.id.empty());
}

// Random damage to valid frames and random bytes as chunks: errors or frames, never a crash or an
// over-read (run under AddressSanitizer to be sure).
TEST(FrameAssembler, SurvivesRandomDamage) {
  std::mt19937_64 rng(2024);
  const FrameData small = random_frame(3, 60, 3);
  const std::vector<FrameChunk> bases[] = {
      encode(small,
             options_for({v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_DENSITY},
                         v1::ENCODING_FLOAT32),
             1024),
      encode(
          small,
          options_for({v1::FIELD_POSITION, v1::FIELD_KIND, v1::FIELD_ID}, v1::ENCODING_QUANTIZED16),
          1024),
      encode(small, options_for({}, v1::ENCODING_FLOAT16), 1024)};
  const int64_t interesting[] = {0,
                                 1,
                                 -1,
                                 2,
                                 3,
                                 4,
                                 59,
                                 60,
                                 61,
                                 720,
                                 1024,
                                 1440,
                                 std::numeric_limits<int32_t>::max(),
                                 std::numeric_limits<int32_t>::min(),
                                 std::numeric_limits<int64_t>::max(),
                                 std::numeric_limits<int64_t>::min(),
                                 int64_t{1} << 40};
  auto pick = [&] { return interesting[rng() % std::size(interesting)]; };
  int errors = 0, frames = 0;
  FrameAssembler a;  // shared: state carries across damaged sequences
  for (int iter = 0; iter < 20000; ++iter) {
    std::vector<FrameChunk> c = bases[rng() % std::size(bases)];
    const int mutations = 1 + static_cast<int>(rng() % 3);
    for (int m = 0; m < mutations; ++m) {
      v1::FrameHeader* h = c[0].mutable_header();
      const int nb = h->blocks_size();
      v1::FieldBlock* b = nb > 0 ? h->mutable_blocks(static_cast<int>(rng() % nb)) : nullptr;
      switch (rng() % 14) {
        case 0:
          h->set_num_particles(pick());
          break;
        case 1:
          h->set_payload_bytes(pick());
          break;
        case 2:
          h->set_num_chunks(static_cast<int32_t>(pick()));
          break;
        case 3:
          h->set_dimension(static_cast<int32_t>(pick()));
          break;
        case 4:
          if (b) b->set_offset(pick());
          break;
        case 5:
          if (b) b->set_length(pick());
          break;
        case 6:
          if (b) b->set_components(static_cast<int32_t>(pick()));
          break;
        case 7:
          if (b) b->set_field(static_cast<v1::Field>(pick() % 10));
          break;
        case 8: {
          const size_t len = 1 + rng() % 3;  // sequenced: the same draws on every compiler
          const char ch = static_cast<char>('0' + rng() % 80);
          if (b) b->set_dtype(std::string(len, ch));
          break;
        }
        case 9:
          if (b) b->clear_quantization_lo();
          break;
        case 10:
          c[rng() % c.size()].set_chunk_index(static_cast<int32_t>(pick()));
          break;
        case 11:
          c[rng() % c.size()].mutable_data()->resize(rng() % 1500);
          break;
        case 12: {
          const size_t i = rng() % c.size();
          const size_t j = rng() % c.size();
          std::swap(c[i], c[j]);
          break;
        }
        case 13: {
          google::protobuf::LogSilencer quiet;
          // Flip bytes in the serialised chunk and parse it back (if it still parses).
          const size_t k = rng() % c.size();
          std::string wire = c[k].SerializeAsString();
          for (int f = 0; f < 4 && !wire.empty(); ++f)
            wire[rng() % wire.size()] ^= 1 << (rng() % 8);
          FrameChunk parsed;
          if (parsed.ParseFromString(wire)) c[k] = parsed;
          break;
        }
      }
    }
    for (const FrameChunk& k : c) {
      auto r = a.add(k);
      if (!r.ok()) {
        ++errors;
      } else if (r->has_value()) {
        ++frames;
        // Whatever decoded must be self-consistent.
        const DecodedFrame& f = **r;
        const size_t n = static_cast<size_t>(f.num_particles);
        if (!f.position.empty()) {
          ASSERT_EQ(f.position.size(), n * f.dimension);
        }
        if (!f.velocity.empty()) {
          ASSERT_EQ(f.velocity.size(), n * f.dimension);
        }
        if (!f.density.empty()) {
          ASSERT_EQ(f.density.size(), n);
        }
        if (!f.kind.empty()) {
          ASSERT_EQ(f.kind.size(), n);
        }
        if (!f.id.empty()) {
          ASSERT_EQ(f.id.size(), n);
        }
      }
    }
  }
  // Random bytes that happen to parse as chunks (protobuf's complaints about bad UTF-8 hushed).
  google::protobuf::LogSilencer quiet;
  for (int iter = 0; iter < 20000; ++iter) {
    std::string wire(rng() % 64, '\0');
    for (char& ch : wire) ch = static_cast<char>(rng());
    FrameChunk k;
    if (!k.ParseFromString(wire)) continue;
    (void)a.add(k);
  }
  EXPECT_GT(errors, 1000);
  std::printf("[ fuzz     ] %d errors, %d frames decoded from damaged input\n", errors, frames);
}

}  // namespace
}  // namespace sph::client
