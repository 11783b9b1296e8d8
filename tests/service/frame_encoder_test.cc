// Frame encoder: option checks, block layout, chunking, float16 conversion, quantisation.
#include "server/service/frame_encoder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace sph::service {
namespace {

using v1::FrameChunk;
using v1::FrameRequestOptions;

FrameRequestOptions options_for(std::vector<v1::Field> fields,
                                v1::Encoding encoding = v1::ENCODING_FLOAT32) {
  FrameRequestOptions o;
  for (v1::Field f : fields) o.add_fields(f);
  o.set_encoding(encoding);
  return o;
}

// n particles with every field filled; positions inside [lo, hi] per axis.
FrameData make_data(int dim, int64_t n, uint32_t seed = 1) {
  FrameData d;
  d.dimension = dim;
  d.step = 42;
  d.time = 1.25;
  d.num_particles = n;
  d.num_fluid = n;
  d.domain_lo = {-1.0, 0.0, 2.0};
  d.domain_hi = {3.0, 0.5, 10.0};
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  d.position.resize(n * dim);
  d.velocity.resize(n * dim);
  d.density.resize(n);
  d.pressure.resize(n);
  d.kind.resize(n);
  d.id.resize(n);
  for (int64_t i = 0; i < n; ++i) {
    for (int a = 0; a < dim; ++a) {
      d.position[i * dim + a] = d.domain_lo[a] + u(rng) * (d.domain_hi[a] - d.domain_lo[a]);
      d.velocity[i * dim + a] = 4.0 * u(rng) - 2.0;
    }
    d.density[i] = 990.0 + 20.0 * u(rng);
    d.pressure[i] = 1000.0 * u(rng);
    d.kind[i] = static_cast<uint8_t>(i % 7 == 0);
    d.id[i] = static_cast<uint32_t>(i * 2654435761u);
  }
  d.diagnostics.set_step(42);
  d.diagnostics.set_time(1.25);
  d.diagnostics.set_max_speed(3.5);
  return d;
}

std::vector<FrameChunk> encode_all(const FrameData& d, const FrameRequestOptions& o,
                                   int64_t chunk_bytes, int64_t frame_index = 0,
                                   int64_t frames_missed = 0) {
  std::vector<FrameChunk> chunks;
  const bool done =
      encode_frame(d, o, frame_index, frames_missed, chunk_bytes, [&](FrameChunk&& c) {
        chunks.push_back(std::move(c));
        return true;
      });
  EXPECT_TRUE(done);
  return chunks;
}

std::string concat(const std::vector<FrameChunk>& chunks) {
  std::string s;
  for (const FrameChunk& c : chunks) s += c.data();
  return s;
}

uint32_t le32(const std::string& s, int64_t at) {
  const auto* u = reinterpret_cast<const unsigned char*>(s.data() + at);
  return uint32_t{u[0]} | uint32_t{u[1]} << 8 | uint32_t{u[2]} << 16 | uint32_t{u[3]} << 24;
}
uint16_t le16(const std::string& s, int64_t at) {
  const auto* u = reinterpret_cast<const unsigned char*>(s.data() + at);
  return static_cast<uint16_t>(u[0] | u[1] << 8);
}

// ---------------------------------------------------------------------------------------------
// Options

TEST(ValidateFrameOptions, AcceptsGoodOptions) {
  EXPECT_TRUE(validate_frame_options(FrameRequestOptions(), "frame.").ok());
  FrameRequestOptions all = options_for({v1::FIELD_ID, v1::FIELD_POSITION, v1::FIELD_KIND,
                                         v1::FIELD_VELOCITY, v1::FIELD_DENSITY, v1::FIELD_PRESSURE},
                                        v1::ENCODING_QUANTIZED16);
  all.set_particles(v1::PARTICLE_SET_ALL);
  EXPECT_TRUE(validate_frame_options(all, "frame.").ok());
}

TEST(ValidateFrameOptions, NamesTheBadField) {
  struct Case {
    FrameRequestOptions options;
    std::string prefix;
    std::string message;
  };
  std::vector<Case> cases;
  {
    FrameRequestOptions o = options_for({v1::FIELD_POSITION});
    o.add_fields(static_cast<v1::Field>(9));
    cases.push_back({o, "frame.", "frame.fields[1]: unknown field 9"});
  }
  cases.push_back({options_for({v1::FIELD_POSITION, v1::FIELD_DENSITY, v1::FIELD_DENSITY}),
                   "frame.", "frame.fields[2]: FIELD_DENSITY given twice"});
  cases.push_back({options_for({v1::FIELD_UNSPECIFIED}), "frame.",
                   "frame.fields[0]: FIELD_UNSPECIFIED is not a field"});
  {
    FrameRequestOptions o = options_for({v1::FIELD_VELOCITY});
    o.add_fields(static_cast<v1::Field>(-3));
    cases.push_back({o, "request.frame.", "request.frame.fields[1]: unknown field -3"});
  }
  {
    FrameRequestOptions o;
    o.set_encoding(static_cast<v1::Encoding>(7));
    cases.push_back({o, "frame.", "frame.encoding: unknown value 7"});
    cases.push_back({o, "frame", "frame.encoding: unknown value 7"});  // '.' added
    cases.push_back({o, "", "encoding: unknown value 7"});
  }
  {
    FrameRequestOptions o;
    o.set_particles(static_cast<v1::ParticleSet>(5));
    cases.push_back({o, "frame.", "frame.particles: unknown value 5"});
  }
  for (const Case& c : cases) {
    const absl::Status s = validate_frame_options(c.options, c.prefix);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << c.message;
    EXPECT_EQ(s.message(), c.message);
  }
}

TEST(EffectiveFields, DefaultsToPositionAndKeepsRequestOrder) {
  EXPECT_EQ(effective_fields(FrameRequestOptions()), std::vector<v1::Field>{v1::FIELD_POSITION});
  const std::vector<v1::Field> order = {v1::FIELD_ID, v1::FIELD_PRESSURE, v1::FIELD_POSITION};
  EXPECT_EQ(effective_fields(options_for(order)), order);
}

// ---------------------------------------------------------------------------------------------
// Header and layout

TEST(EncodeFrame, HeaderAndBlockLayoutFloat32) {
  const FrameData d = make_data(3, 10);
  const auto o = options_for({v1::FIELD_ID, v1::FIELD_POSITION, v1::FIELD_KIND, v1::FIELD_VELOCITY,
                              v1::FIELD_DENSITY, v1::FIELD_PRESSURE});
  const auto chunks = encode_all(d, o, 1 << 20, /*frame_index=*/7, /*frames_missed=*/3);
  ASSERT_EQ(chunks.size(), 1u);
  const FrameChunk& c = chunks[0];
  EXPECT_EQ(c.frame_index(), 7);
  EXPECT_EQ(c.chunk_index(), 0);
  ASSERT_TRUE(c.has_header());
  const v1::FrameHeader& h = c.header();
  EXPECT_EQ(h.frame_index(), 7);
  EXPECT_EQ(h.step(), 42);
  EXPECT_EQ(h.time(), 1.25);
  EXPECT_EQ(h.num_particles(), 10);
  EXPECT_EQ(h.dimension(), 3);
  EXPECT_EQ(h.num_chunks(), 1);
  EXPECT_EQ(h.frames_missed(), 3);
  EXPECT_EQ(h.diagnostics().SerializeAsString(), d.diagnostics.SerializeAsString());
  struct Want {
    v1::Field field;
    const char* dtype;
    int components;
    int64_t offset, length;
  };
  const Want want[] = {
      {v1::FIELD_ID, "u32", 1, 0, 40},        {v1::FIELD_POSITION, "f32", 3, 40, 120},
      {v1::FIELD_KIND, "u8", 1, 160, 10},     {v1::FIELD_VELOCITY, "f32", 3, 170, 120},
      {v1::FIELD_DENSITY, "f32", 1, 290, 40}, {v1::FIELD_PRESSURE, "f32", 1, 330, 40}};
  ASSERT_EQ(h.blocks_size(), 6);
  for (int i = 0; i < 6; ++i) {
    SCOPED_TRACE(i);
    const v1::FieldBlock& b = h.blocks(i);
    EXPECT_EQ(b.field(), want[i].field);
    EXPECT_EQ(b.dtype(), want[i].dtype);
    EXPECT_EQ(b.components(), want[i].components);
    EXPECT_EQ(b.offset(), want[i].offset);
    EXPECT_EQ(b.length(), want[i].length);
    EXPECT_EQ(b.quantization_lo_size(), 0);
  }
  EXPECT_EQ(h.payload_bytes(), 370);
  EXPECT_EQ(static_cast<int64_t>(c.data().size()), 370);
}

TEST(EncodeFrame, LayoutFloat16AndQuantized) {
  const FrameData d = make_data(2, 100);
  const auto fields = {v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_DENSITY,
                       v1::FIELD_PRESSURE, v1::FIELD_KIND,     v1::FIELD_ID};
  {
    const auto h = encode_all(d, options_for(fields, v1::ENCODING_FLOAT16), 4096)[0].header();
    const char* dtypes[] = {"f16", "f16", "f16", "f16", "u8", "u32"};
    const int64_t lengths[] = {400, 400, 200, 200, 100, 400};
    int64_t offset = 0;
    for (int i = 0; i < 6; ++i) {
      EXPECT_EQ(h.blocks(i).dtype(), dtypes[i]);
      EXPECT_EQ(h.blocks(i).offset(), offset);
      EXPECT_EQ(h.blocks(i).length(), lengths[i]);
      offset += lengths[i];
    }
    EXPECT_EQ(h.payload_bytes(), offset);
  }
  {
    const auto h = encode_all(d, options_for(fields, v1::ENCODING_QUANTIZED16), 4096)[0].header();
    const char* dtypes[] = {"u16", "f32", "f32", "f32", "u8", "u32"};
    const int64_t lengths[] = {400, 800, 400, 400, 100, 400};
    int64_t offset = 0;
    for (int i = 0; i < 6; ++i) {
      EXPECT_EQ(h.blocks(i).dtype(), dtypes[i]);
      EXPECT_EQ(h.blocks(i).offset(), offset);
      EXPECT_EQ(h.blocks(i).length(), lengths[i]);
      offset += lengths[i];
    }
    EXPECT_EQ(h.payload_bytes(), offset);
    ASSERT_EQ(h.blocks(0).quantization_lo_size(), 2);
    ASSERT_EQ(h.blocks(0).quantization_hi_size(), 2);
    EXPECT_EQ(h.blocks(0).quantization_lo(0), -1.0);
    EXPECT_EQ(h.blocks(0).quantization_lo(1), 0.0);
    EXPECT_EQ(h.blocks(0).quantization_hi(0), 3.0);
    EXPECT_EQ(h.blocks(0).quantization_hi(1), 0.5);
    EXPECT_EQ(h.blocks(1).quantization_lo_size(), 0);
  }
  // UNSPECIFIED is float32; no fields is position only.
  const auto h = encode_all(d, FrameRequestOptions(), 4096)[0].header();
  ASSERT_EQ(h.blocks_size(), 1);
  EXPECT_EQ(h.blocks(0).field(), v1::FIELD_POSITION);
  EXPECT_EQ(h.blocks(0).dtype(), "f32");
  EXPECT_EQ(h.payload_bytes(), 800);
}

TEST(EncodeFrame, BytesAreLittleEndian) {
  FrameData d;
  d.dimension = 2;
  d.num_particles = 2;
  d.domain_lo = {0, -1, 0};
  d.domain_hi = {1, 1, 0};
  d.position = {1.0, -2.0, 0.5, 3.0};
  d.velocity = {0.5, 1.0, -0.0, 65504.0};
  d.id = {0x01020304u, 0xfffffffeu};
  d.kind = {0, 1};
  {
    const auto o = options_for({v1::FIELD_POSITION, v1::FIELD_ID, v1::FIELD_KIND});
    const std::string p = concat(encode_all(d, o, 1024));
    ASSERT_EQ(p.size(), 16u + 8u + 2u);
    EXPECT_EQ(p.substr(0, 4), std::string("\x00\x00\x80\x3f", 4));  // 1.0f
    EXPECT_EQ(le32(p, 4), 0xc0000000u);                             // -2.0f
    EXPECT_EQ(p.substr(16, 4), std::string("\x04\x03\x02\x01", 4));
    EXPECT_EQ(le32(p, 20), 0xfffffffeu);
    EXPECT_EQ(p.substr(24, 2), std::string("\x00\x01", 2));
  }
  {
    const auto o = options_for({v1::FIELD_VELOCITY}, v1::ENCODING_FLOAT16);
    const std::string p = concat(encode_all(d, o, 1024));
    ASSERT_EQ(p.size(), 8u);
    EXPECT_EQ(p.substr(0, 2), std::string("\x00\x38", 2));  // 0.5 = 0x3800
    EXPECT_EQ(le16(p, 2), 0x3c00);
    EXPECT_EQ(le16(p, 4), 0x8000);  // -0
    EXPECT_EQ(le16(p, 6), 0x7bff);
  }
  {
    // x in [0, 1], y in [-1, 1]: 1.0 -> 65535; -2 clamps to 0; 0.5 -> round(32767.5) = 32768;
    // 3 clamps to 65535.
    const auto o = options_for({v1::FIELD_POSITION}, v1::ENCODING_QUANTIZED16);
    const std::string p = concat(encode_all(d, o, 1024));
    ASSERT_EQ(p.size(), 8u);
    EXPECT_EQ(p.substr(0, 2), std::string("\xff\xff", 2));
    EXPECT_EQ(le16(p, 2), 0);
    EXPECT_EQ(p.substr(4, 2), std::string("\x00\x80", 2));
    EXPECT_EQ(le16(p, 6), 65535);
  }
}

// ---------------------------------------------------------------------------------------------
// Chunking

TEST(EncodeFrame, ChunkCountsAtBoundaries) {
  struct Case {
    int64_t n;  // kind only: payload = n bytes
    int64_t chunk_bytes;
    int64_t chunks;
  };
  const Case cases[] = {{0, 1024, 1},      {1, 1024, 1},        {1023, 1024, 1},
                        {1024, 1024, 1},   {1025, 1024, 2},     {2048, 1024, 2},
                        {2049, 1024, 3},   {3 * 4096, 4096, 3}, {3 * 4096 + 1, 4096, 4},
                        {5000, 1 << 20, 1}};
  for (const Case& c : cases) {
    SCOPED_TRACE(testing::Message() << "n=" << c.n << " chunk_bytes=" << c.chunk_bytes);
    FrameData d = make_data(2, c.n);
    const auto chunks = encode_all(d, options_for({v1::FIELD_KIND}), c.chunk_bytes, 5);
    ASSERT_EQ(static_cast<int64_t>(chunks.size()), c.chunks);
    EXPECT_EQ(chunks[0].header().num_chunks(), c.chunks);
    EXPECT_EQ(chunks[0].header().payload_bytes(), c.n);
    int64_t total = 0;
    for (size_t k = 0; k < chunks.size(); ++k) {
      EXPECT_EQ(chunks[k].frame_index(), 5);
      EXPECT_EQ(chunks[k].chunk_index(), static_cast<int>(k));
      EXPECT_EQ(chunks[k].has_header(), k == 0);
      const int64_t size = static_cast<int64_t>(chunks[k].data().size());
      EXPECT_LE(size, c.chunk_bytes);
      if (k + 1 < chunks.size()) {
        EXPECT_EQ(size, c.chunk_bytes);
      }
      if (c.n > 0) {
        EXPECT_GT(size, 0);
      }
      total += size;
    }
    EXPECT_EQ(total, c.n);
    EXPECT_EQ(concat(chunks), std::string(d.kind.begin(), d.kind.end()));
  }
}

TEST(EncodeFrame, EmptyFrame) {
  const FrameData d = make_data(3, 0);
  const auto o =
      options_for({v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_ID}, v1::ENCODING_QUANTIZED16);
  const auto chunks = encode_all(d, o, 1024);
  ASSERT_EQ(chunks.size(), 1u);
  const auto& h = chunks[0].header();
  EXPECT_EQ(h.num_particles(), 0);
  EXPECT_EQ(h.payload_bytes(), 0);
  EXPECT_EQ(h.num_chunks(), 1);
  ASSERT_EQ(h.blocks_size(), 3);
  for (const auto& b : h.blocks()) {
    EXPECT_EQ(b.offset(), 0);
    EXPECT_EQ(b.length(), 0);
  }
  EXPECT_TRUE(chunks[0].data().empty());
}

// Chunk boundaries that cut through elements (and blocks) give the same bytes as one chunk.
TEST(EncodeFrame, ChunksSplitElementsAnywhere) {
  const FrameData d = make_data(3, 1000);
  const auto fields = {v1::FIELD_POSITION, v1::FIELD_KIND,    v1::FIELD_VELOCITY,
                       v1::FIELD_ID,       v1::FIELD_DENSITY, v1::FIELD_PRESSURE};
  for (v1::Encoding e : {v1::ENCODING_FLOAT32, v1::ENCODING_FLOAT16, v1::ENCODING_QUANTIZED16}) {
    const auto o = options_for(fields, e);
    const std::string whole = concat(encode_all(d, o, int64_t{1} << 30));
    for (int64_t cb : {1024, 1025, 1027, 1030, 1031, 4093}) {
      SCOPED_TRACE(testing::Message() << "encoding=" << e << " chunk_bytes=" << cb);
      const auto chunks = encode_all(d, o, cb);
      const int64_t expected = (static_cast<int64_t>(whole.size()) + cb - 1) / cb;
      EXPECT_EQ(static_cast<int64_t>(chunks.size()), expected);
      EXPECT_EQ(concat(chunks), whole);
    }
  }
}

TEST(EncodeFrame, SinkReturningFalseStops) {
  const FrameData d = make_data(3, 1000);  // 12000 bytes of positions: 12 chunks of 1024
  const auto o = options_for({v1::FIELD_POSITION});
  for (int stop_at : {1, 2, 5, 12}) {
    int calls = 0;
    const bool done = encode_frame(d, o, 0, 0, 1024, [&](FrameChunk&& c) {
      EXPECT_EQ(c.chunk_index(), calls);
      return ++calls < stop_at;
    });
    EXPECT_FALSE(done);
    EXPECT_EQ(calls, stop_at);
  }
  int calls = 0;
  EXPECT_TRUE(encode_frame(d, o, 0, 0, 1024, [&](FrameChunk&&) { return ++calls > 0; }));
  EXPECT_EQ(calls, 12);
}

TEST(EncodeFrameDeathTest, MissingFieldAborts) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  FrameData d = make_data(2, 10);
  d.velocity.clear();
  EXPECT_DEATH(encode_frame(d, options_for({v1::FIELD_POSITION, v1::FIELD_VELOCITY}), 0, 0, 1024,
                            [](FrameChunk&&) { return true; }),
               "FIELD_VELOCITY requested but FrameData.velocity has 0 values, expected 20");
  FrameData e = make_data(2, 10);
  e.id.resize(9);
  EXPECT_DEATH(
      encode_frame(e, options_for({v1::FIELD_ID}), 0, 0, 1024, [](FrameChunk&&) { return true; }),
      "FIELD_ID requested but FrameData.id has 9 values");
  EXPECT_DEATH(encode_frame(make_data(2, 1), FrameRequestOptions(), 0, 0, 512,
                            [](FrameChunk&&) { return true; }),
               "chunk_bytes 512 < 1024");
}

// ---------------------------------------------------------------------------------------------
// float16

TEST(Float16, KnownValues) {
  EXPECT_EQ(float_to_half(1.0f), 0x3c00);
  EXPECT_EQ(float_to_half(-2.0f), 0xc000);
  EXPECT_EQ(float_to_half(0.5f), 0x3800);
  EXPECT_EQ(float_to_half(0.0f), 0x0000);
  EXPECT_EQ(float_to_half(-0.0f), 0x8000);
  EXPECT_EQ(float_to_half(0.1f), 0x2e66);
  EXPECT_EQ(float_to_half(1.0f / 3.0f), 0x3555);
  EXPECT_EQ(float_to_half(65504.0f), 0x7bff);    // max finite
  EXPECT_EQ(float_to_half(65519.996f), 0x7bff);  // just below the tie
  EXPECT_EQ(float_to_half(65520.0f), 0x7c00);    // tie with 65536 rounds to even: inf
  EXPECT_EQ(float_to_half(1e6f), 0x7c00);        // overflow
  EXPECT_EQ(float_to_half(-1e30f), 0xfc00);
  EXPECT_EQ(float_to_half(6.1035156e-05f), 0x0400);  // 2^-14, min normal
  EXPECT_EQ(float_to_half(6.0975552e-05f), 0x03ff);  // max subnormal
  EXPECT_EQ(float_to_half(5.9604645e-08f), 0x0001);  // 2^-24, min subnormal
  EXPECT_EQ(float_to_half(-5.9604645e-08f), 0x8001);
  EXPECT_EQ(float_to_half(0x1p-25f), 0x0000);         // tie between 0 and 2^-24: even
  EXPECT_EQ(float_to_half(0x1.000002p-25f), 0x0001);  // just above the tie
  EXPECT_EQ(float_to_half(0x3p-25f), 0x0002);         // tie between 1 and 2 ulps: even
  EXPECT_EQ(float_to_half(0x5p-25f), 0x0002);         // tie between 2 and 3 ulps: even
  EXPECT_EQ(float_to_half(1e-10f), 0x0000);
  EXPECT_EQ(float_to_half(-1e-10f), 0x8000);
  EXPECT_EQ(float_to_half(0x1.ffcp-15f), 0x0400);  // rounds up across into the normals
  // Ties to even among normals: 1 + 2^-11 lies between 0x3c00 and 0x3c01.
  EXPECT_EQ(float_to_half(1.0f + 0x1p-11f), 0x3c00);
  EXPECT_EQ(float_to_half(1.0f + 0x3p-11f), 0x3c02);
  EXPECT_EQ(float_to_half(2049.0f), 0x6800);  // 2048
  EXPECT_EQ(float_to_half(2051.0f), 0x6802);  // 2052
  EXPECT_EQ(float_to_half(2050.0f), 0x6801);
  EXPECT_EQ(float_to_half(std::numeric_limits<float>::infinity()), 0x7c00);
  EXPECT_EQ(float_to_half(-std::numeric_limits<float>::infinity()), 0xfc00);
  const uint16_t qnan = float_to_half(std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(qnan & 0x7c00, 0x7c00);
  EXPECT_NE(qnan & 0x03ff, 0);
  // A signalling NaN whose payload sits only in the low bits still stays NaN.
  const uint16_t snan = float_to_half(std::bit_cast<float>(0xff800001u));
  EXPECT_EQ(snan & 0x7c00, 0x7c00);
  EXPECT_NE(snan & 0x03ff, 0);
  EXPECT_TRUE(snan & 0x8000);

  EXPECT_EQ(half_to_float(0x3c00), 1.0f);
  EXPECT_EQ(half_to_float(0x7bff), 65504.0f);
  EXPECT_EQ(half_to_float(0x0400), 0x1p-14f);
  EXPECT_EQ(half_to_float(0x0001), 0x1p-24f);
  EXPECT_EQ(half_to_float(0x03ff), 1023 * 0x1p-24f);
  EXPECT_EQ(half_to_float(0x8001), -0x1p-24f);
  EXPECT_EQ(half_to_float(0xc000), -2.0f);
  EXPECT_EQ(half_to_float(0x7c00), std::numeric_limits<float>::infinity());
  EXPECT_EQ(half_to_float(0xfc00), -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isnan(half_to_float(0x7e00)));
  EXPECT_TRUE(std::isnan(half_to_float(0x7c01)));
  EXPECT_TRUE(std::signbit(half_to_float(0x8000)));
  EXPECT_EQ(half_to_float(0x8000), 0.0f);
}

TEST(Float16, DoublesRoundOnce) {
  // Through float this would round to 1 + 2^-11 exactly, then to even (0x3c00).
  EXPECT_EQ(double_to_half(1.0 + 0x1p-11 + 0x1p-40), 0x3c01);
  EXPECT_EQ(double_to_half(1.0 + 0x1p-11), 0x3c00);
  EXPECT_EQ(double_to_half(65519.999999), 0x7bff);
  EXPECT_EQ(double_to_half(1e300), 0x7c00);
  EXPECT_EQ(double_to_half(1e-300), 0x0000);
  EXPECT_EQ(double_to_half(std::numeric_limits<double>::denorm_min()), 0x0000);
  EXPECT_EQ(double_to_half(-0x1p-24), 0x8001);
}

TEST(Float16, EveryHalfSurvivesARoundTrip) {
  for (uint32_t h = 0; h <= 0xffff; ++h) {
    const float f = half_to_float(static_cast<uint16_t>(h));
    const bool nan = (h & 0x7c00) == 0x7c00 && (h & 0x03ff) != 0;
    if (nan) {
      ASSERT_TRUE(std::isnan(f)) << h;
      const uint16_t back = float_to_half(f);
      ASSERT_TRUE((back & 0x7c00) == 0x7c00 && (back & 0x3ff) != 0) << h;
    } else {
      ASSERT_EQ(float_to_half(f), h) << std::hex << h;
    }
  }
}

TEST(Float16, SweepIsNearestWithinHalfAnUlp) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> log2x(-14.0, std::log2(65504.0));
  for (int i = 0; i < 1000000; ++i) {
    float x = static_cast<float>(std::exp2(log2x(rng)));
    if (i & 1) x = -x;
    const uint16_t h = float_to_half(x);
    const float y = half_to_float(h);
    ASSERT_LE(std::fabs(y - x), std::fabs(x) * 0x1p-11f) << x;
    // Nearest: neither neighbour is closer.
    const float below = half_to_float(static_cast<uint16_t>(h - 1));
    const float above = half_to_float(static_cast<uint16_t>(h + 1));
    ASSERT_LE(std::fabs(y - x), std::fabs(below - x)) << x;
    if ((h & 0x7fff) < 0x7bff) {
      ASSERT_LE(std::fabs(y - x), std::fabs(above - x)) << x;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Quantisation

TEST(EncodeFrame, QuantisationErrorIsAtMostHalfAStep) {
  for (int dim : {2, 3}) {
    FrameData d = make_data(dim, 20000, 11);
    // Some particles on and beyond the box (solids lie just outside).
    for (int a = 0; a < dim; ++a) {
      d.position[a] = d.domain_lo[a];
      d.position[dim + a] = d.domain_hi[a];
      d.position[2 * dim + a] = d.domain_lo[a] - 0.1;
      d.position[3 * dim + a] = d.domain_hi[a] + 0.1;
    }
    const auto chunks =
        encode_all(d, options_for({v1::FIELD_POSITION}, v1::ENCODING_QUANTIZED16), 4099);
    const auto& b = chunks[0].header().blocks(0);
    const std::string p = concat(chunks);
    ASSERT_EQ(static_cast<int64_t>(p.size()), d.num_particles * dim * 2);
    for (int a = 0; a < dim; ++a) {
      EXPECT_EQ(le16(p, 2 * a), 0);
      EXPECT_EQ(le16(p, 2 * (dim + a)), 65535);
      EXPECT_EQ(le16(p, 2 * (2 * dim + a)), 0);
      EXPECT_EQ(le16(p, 2 * (3 * dim + a)), 65535);
    }
    double worst[3] = {0, 0, 0};
    for (int64_t i = 0; i < d.num_particles; ++i) {
      for (int a = 0; a < dim; ++a) {
        const double lo = b.quantization_lo(a), hi = b.quantization_hi(a);
        const double x = std::clamp(d.position[i * dim + a], lo, hi);
        const double back = lo + le16(p, 2 * (i * dim + a)) * (hi - lo) / 65535.0;
        worst[a] = std::max(worst[a], std::fabs(back - x) / ((hi - lo) / 65535.0));
      }
    }
    for (int a = 0; a < dim; ++a) {
      EXPECT_LE(worst[a], 0.5 + 1e-9) << "axis " << a;
      EXPECT_GT(worst[a], 0.49) << "axis " << a;  // the sample does reach half a step
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Speed (printed, not asserted)

TEST(EncodeFrameSpeed, OneMillionParticles) {
  const int64_t n = 1000000;
  const FrameData d = make_data(3, n, 3);
  struct Run {
    const char* name;
    FrameRequestOptions options;
  };
  const Run runs[] = {
      {"positions f32", options_for({v1::FIELD_POSITION}, v1::ENCODING_FLOAT32)},
      {"positions u16 (quantised)", options_for({v1::FIELD_POSITION}, v1::ENCODING_QUANTIZED16)},
      {"positions f16", options_for({v1::FIELD_POSITION}, v1::ENCODING_FLOAT16)},
      {"all six fields f32", options_for({v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_DENSITY,
                                          v1::FIELD_PRESSURE, v1::FIELD_KIND, v1::FIELD_ID})},
  };
  for (const Run& r : runs) {
    double first = 0, best = 1e30;
    int64_t bytes = 0;
    for (int rep = 0; rep < 5; ++rep) {
      bytes = 0;
      const auto t0 = std::chrono::steady_clock::now();
      encode_frame(d, r.options, 0, 0, 1 << 20, [&](FrameChunk&& c) {
        bytes += static_cast<int64_t>(c.data().size());
        return true;
      });
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (rep == 0) first = s;
      best = std::min(best, s);
    }
    std::printf(
        "[ speed    ] encode 1M particles (3D), %-26s first %7.2f ms, best of 5 %7.2f ms "
        "(%5.2f ns/particle, %6.0f MB/s out)\n",
        r.name, first * 1e3, best * 1e3, best * 1e9 / n, bytes / best / 1e6);
  }
}

}  // namespace
}  // namespace sph::service
