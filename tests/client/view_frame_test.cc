// The live view's frame message (client/view/view_frame.h): the layout byte by byte, colour
// fields computed from the frame's fields, the automatic and fixed colour ranges.
#include "client/view/view_frame.h"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

namespace sph::view {
namespace {

uint32_t u32_at(const std::string& m, size_t at) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i)
    v |= static_cast<uint32_t>(static_cast<unsigned char>(m[at + i])) << (8 * i);
  return v;
}
float f32_at(const std::string& m, size_t at) { return std::bit_cast<float>(u32_at(m, at)); }
double f64_at(const std::string& m, size_t at) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i)
    v |= static_cast<uint64_t>(static_cast<unsigned char>(m[at + i])) << (8 * i);
  return std::bit_cast<double>(v);
}

// Three particles in 2D: two fluid, one solid.
client::DecodedFrame small_frame() {
  client::DecodedFrame f;
  f.dimension = 2;
  f.num_particles = 3;
  f.header.set_step(1234);
  f.header.set_time(0.125);
  f.position = {0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f};
  f.velocity = {3, 4, 0, -2, 0, 0};
  f.density = {1000, 1010, 1000};
  f.pressure = {5, 7, 0};
  f.kind = {0, 0, 1};
  f.id = {0, 1, 2};
  return f;
}

TEST(ViewFrameTest, MessageLayoutIsTheDocumentedOne) {
  const client::DecodedFrame f = small_frame();
  auto field = find_color_field("speed");
  ASSERT_TRUE(field.ok());
  const std::vector<float> values = color_values(f, *field);
  MessageInfo info;
  info.steps_per_second = 250.5;
  info.range = {0.5f, 4.5f};
  info.stepping = true;
  info.frames_missed = 17;
  info.sequence = 9;
  auto m = encode_message(f, values, info);
  ASSERT_TRUE(m.ok()) << m.status();
  // 64 header + 3 x 3 x 4 positions + 3 x 4 values + 4 kind bytes (3 padded to 4).
  ASSERT_EQ(m->size(), 64u + 36 + 12 + 4);
  EXPECT_EQ(m->substr(0, 4), "SPHV");
  EXPECT_EQ(u32_at(*m, 4), 1u);
  EXPECT_EQ(u32_at(*m, 8), 2u);
  EXPECT_EQ(u32_at(*m, 12), 3u);
  EXPECT_EQ(f64_at(*m, 16), 0.125);
  EXPECT_EQ(f64_at(*m, 24), 1234.0);
  EXPECT_EQ(f64_at(*m, 32), 250.5);
  EXPECT_EQ(f32_at(*m, 40), 0.5f);
  EXPECT_EQ(f32_at(*m, 44), 4.5f);
  EXPECT_EQ(u32_at(*m, 48), 1u | 2u | 4u);
  EXPECT_EQ(u32_at(*m, 52), 2u);  // fluid
  EXPECT_EQ(u32_at(*m, 56), 17u);
  EXPECT_EQ(u32_at(*m, 60), 9u);
  // Positions padded to three components (z = 0 in 2D).
  const float expect_pos[] = {0.1f, 0.2f, 0, 0.3f, 0.4f, 0, 0.5f, 0.6f, 0};
  for (int i = 0; i < 9; ++i) EXPECT_EQ(f32_at(*m, 64 + 4 * i), expect_pos[i]) << i;
  EXPECT_FLOAT_EQ(f32_at(*m, 100), 5.0f);  // |(3, 4)|
  EXPECT_FLOAT_EQ(f32_at(*m, 104), 2.0f);
  EXPECT_FLOAT_EQ(f32_at(*m, 108), 0.0f);
  EXPECT_EQ((*m)[112], 0);
  EXPECT_EQ((*m)[113], 0);
  EXPECT_EQ((*m)[114], 1);
  EXPECT_EQ((*m)[115], 0);  // padding
}

TEST(ViewFrameTest, NoColourAndNoKindLeaveTheirArraysOut) {
  client::DecodedFrame f = small_frame();
  f.kind.clear();
  auto m = encode_message(f, {}, MessageInfo{});
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->size(), 64u + 36);
  EXPECT_EQ(u32_at(*m, 48), 0u);
  EXPECT_EQ(u32_at(*m, 52), 3u);  // all fluid without a kind field
}

TEST(ViewFrameTest, SurfaceFollowsTheKindBytes) {
  client::DecodedFrame f = small_frame();
  // A 2D surface: a triangle's outline, three vertices and three segments.
  f.has_surface = true;
  f.surface_vertices = {0, 0, 1, 0, 0, 2};
  f.surface_faces = {0, 1, 1, 2, 2, 0};
  auto m = encode_message(f, {}, MessageInfo{});
  ASSERT_TRUE(m.ok()) << m.status();
  // 64 header + 36 positions + 4 kind + 8 counts + 3 x 12 vertices + 6 x 4 indices.
  ASSERT_EQ(m->size(), 64u + 36 + 4 + 8 + 36 + 24);
  EXPECT_EQ(u32_at(*m, 48), 2u | 8u);
  EXPECT_EQ(u32_at(*m, 104), 3u);  // vertices
  EXPECT_EQ(u32_at(*m, 108), 3u);  // faces (segments)
  const float expect_v[] = {0, 0, 0, 1, 0, 0, 0, 2, 0};
  for (int i = 0; i < 9; ++i) EXPECT_EQ(f32_at(*m, 112 + 4 * i), expect_v[i]) << i;
  for (int i = 0; i < 6; ++i) EXPECT_EQ(u32_at(*m, 148 + 4 * i), f.surface_faces[i]) << i;
  // An empty surface (no fluid) still says so: flag 8 and two zero counts.
  f.surface_vertices.clear();
  f.surface_faces.clear();
  auto e = encode_message(f, {}, MessageInfo{});
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->size(), 64u + 36 + 4 + 8);
  EXPECT_EQ(u32_at(*e, 48), 2u | 8u);
}

TEST(ViewFrameTest, RefusesFramesWithoutPositionsOrWithWrongValueCounts) {
  client::DecodedFrame f = small_frame();
  EXPECT_FALSE(encode_message(f, {1.0f}, MessageInfo{}).ok());
  f.position.clear();
  EXPECT_FALSE(encode_message(f, {}, MessageInfo{}).ok());
}

TEST(ViewFrameTest, ColourFieldsComeFromTheirFrameFields) {
  const client::DecodedFrame f = small_frame();
  const auto of = [&](const std::string& name) { return color_values(f, *find_color_field(name)); };
  EXPECT_EQ(of("vx"), (std::vector<float>{3, 0, 0}));
  EXPECT_EQ(of("vy"), (std::vector<float>{4, -2, 0}));
  EXPECT_EQ(of("vz"), (std::vector<float>{0, 0, 0}));  // 2D: no z component
  EXPECT_EQ(of("density"), f.density);
  EXPECT_EQ(of("pressure"), f.pressure);
  EXPECT_EQ(of("id"), (std::vector<float>{0, 1, 2}));
  EXPECT_TRUE(of("none").empty());
  client::DecodedFrame no_velocity = f;
  no_velocity.velocity.clear();
  EXPECT_TRUE(color_values(no_velocity, *find_color_field("speed")).empty());
  EXPECT_EQ(find_color_field("pressure")->unit, "Pa");
  EXPECT_EQ(find_color_field("density")->unit, "kg/m^3");
  EXPECT_EQ(find_color_field("speed")->unit, "m/s");
}

TEST(ViewFrameTest, UnknownColourFieldIsNamedWithTheValidOnes) {
  auto f = find_color_field("temperature");
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(f.status().message().find("'temperature'"), std::string::npos);
  EXPECT_NE(f.status().message().find("speed, vx, vy, vz, density, pressure"), std::string::npos);
}

TEST(ViewFrameTest, AutoRangeIgnoresSolidsOutliersAndNonFiniteValues) {
  std::vector<float> v;
  for (int i = 0; i < 1000; ++i) v.push_back(static_cast<float>(i));
  v[500] = 1e9f;  // one outlier
  v[501] = std::numeric_limits<float>::quiet_NaN();
  v.push_back(-1e9f);  // a solid (after the 1000 fluid particles)
  const Range r = auto_range(v, 1000);
  EXPECT_NEAR(r.lo, 10, 1.5);
  EXPECT_NEAR(r.hi, 989, 1.5);
}

TEST(ViewFrameTest, AutoRangeOfAConstantFieldIsNarrowAndAroundIt) {
  const Range zero = auto_range(std::vector<float>(10, 0.0f), 10);
  EXPECT_LT(zero.lo, 0);
  EXPECT_GT(zero.hi, 0);
  EXPECT_LT(zero.hi - zero.lo, 1e-5);  // not -0.5..0.5
  const Range rho = auto_range(std::vector<float>(10, 1000.0f), 10);
  EXPECT_FLOAT_EQ(rho.lo, 990);
  EXPECT_FLOAT_EQ(rho.hi, 1010);
  const Range none = auto_range({}, 0);
  EXPECT_LT(none.lo, none.hi);
}

TEST(ViewFrameTest, ParsesFixedRanges) {
  auto r = parse_range("-100:2.5e4");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->lo, -100);
  EXPECT_EQ(r->hi, 25000);
  for (const char* bad : {"", "1", "1:", ":2", "2:1", "1:1", "a:b", "1:2:3", "nan:1", "0:inf"}) {
    auto b = parse_range(bad);
    EXPECT_FALSE(b.ok()) << bad;
    if (!b.ok()) {
      EXPECT_NE(b.status().message().find("--range"), std::string::npos);
    }
  }
}

}  // namespace
}  // namespace sph::view
