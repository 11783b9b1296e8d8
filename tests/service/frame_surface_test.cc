// A frame's surface through the frame format: requests checked, the surface reconstructed from
// a snapshot's fluid rows, encoded after the particle blocks in each encoding, and read back by
// sphctl's decoder (client/frame_decoder.h) into the same mesh.
#include "server/service/frame_surface.h"

#include <gtest/gtest.h>

#include <cmath>
#include <span>
#include <string>
#include <vector>

#include "client/frame_decoder.h"
#include "server/service/frame_encoder.h"

namespace sph::service {
namespace {

// A lattice block of fluid (nx x ny x nz at spacing 0.01) and `solids` solid rows after it.
FrameData block_frame(int dim, int nx, int ny, int nz, int solids = 0) {
  FrameData f;
  f.dimension = dim;
  f.step = 7;
  f.time = 0.5;
  f.spacing = 0.01;
  f.domain_lo = {0, 0, 0};
  f.domain_hi = {1, 1, 1};
  for (int k = 0; k < (dim == 3 ? nz : 1); ++k) {
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        f.position.push_back(0.2 + (i + 0.5) * 0.01);
        f.position.push_back(0.1 + (j + 0.5) * 0.01);
        if (dim == 3) f.position.push_back(0.3 + (k + 0.5) * 0.01);
      }
    }
  }
  f.num_fluid = static_cast<int64_t>(f.position.size()) / dim;
  // Solid rows far away: a surface made of them would show.
  for (int s = 0; s < solids * dim; ++s) f.position.push_back(0.9);
  f.num_particles = f.num_fluid + solids;
  return f;
}

absl::StatusOr<client::DecodedFrame> round_trip(const FrameData& data,
                                                const v1::FrameRequestOptions& options,
                                                const FrameSurface* surface) {
  client::FrameAssembler assembler;
  std::optional<client::DecodedFrame> out;
  absl::Status status;
  encode_frame(
      data, options, 0, 0, 1024,
      [&](v1::FrameChunk&& chunk) {
        absl::StatusOr<std::optional<client::DecodedFrame>> got = assembler.add(chunk);
        if (!got.ok()) {
          status = got.status();
          return false;
        }
        if (*got) out = std::move(**got);
        return true;
      },
      surface);
  if (!status.ok()) return status;
  if (!out) return absl::InternalError("no frame");
  return *std::move(out);
}

TEST(FrameSurface, EncodedAfterTheParticlesAndDecodedToTheSameMesh) {
  const FrameData data = block_frame(3, 24, 20, 16, /*solids=*/5);
  for (v1::Encoding enc : {v1::ENCODING_FLOAT32, v1::ENCODING_FLOAT16, v1::ENCODING_QUANTIZED16}) {
    v1::FrameRequestOptions options;
    options.add_fields(v1::FIELD_POSITION);
    options.set_encoding(enc);
    options.set_particles(v1::PARTICLE_SET_ALL);
    options.mutable_surface();
    ASSERT_TRUE(validate_frame_options(options, "frame.").ok());
    absl::StatusOr<FrameSurface> surface = reconstruct_frame_surface(data, options.surface(), 2);
    ASSERT_TRUE(surface.ok()) << surface.status();
    const surface::SurfaceMesh& mesh = surface->mesh;
    // Made of the fluid rows only: the solid rows at 0.9 are not in it.
    for (double x : mesh.vertices) EXPECT_LT(x, 0.5);
    EXPECT_NEAR(surface::enclosed_volume(mesh) / (7680 * 1e-6), 1.0, 0.03);

    absl::StatusOr<client::DecodedFrame> frame = round_trip(data, options, &*surface);
    ASSERT_TRUE(frame.ok()) << frame.status();
    EXPECT_EQ(frame->num_particles, 7685);
    EXPECT_EQ(frame->position.size(), 7685u * 3);
    ASSERT_TRUE(frame->has_surface);
    EXPECT_EQ(frame->header.surface().num_vertices(), mesh.num_vertices());
    EXPECT_EQ(frame->header.surface().num_faces(), mesh.num_faces());
    EXPECT_DOUBLE_EQ(frame->header.surface().voxel_size(), 0.005);
    EXPECT_EQ(frame->surface_faces, mesh.faces);
    ASSERT_EQ(frame->surface_vertices.size(), mesh.vertices.size());
    // f32: float rounding; f16: 2^-11 relative at ~0.4 m; u16: half a step of the box.
    const double tol = enc == v1::ENCODING_FLOAT32   ? 1e-7
                       : enc == v1::ENCODING_FLOAT16 ? 3e-4
                                                     : 0.2 / 65535;
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      ASSERT_NEAR(frame->surface_vertices[i], mesh.vertices[i], tol) << i << " enc " << enc;
    }
    const v1::FieldBlock& vb = frame->header.blocks(1);
    EXPECT_EQ(vb.field(), v1::FIELD_SURFACE_VERTEX);
    EXPECT_EQ(vb.rows(), mesh.num_vertices());
    EXPECT_EQ(frame->header.blocks(2).field(), v1::FIELD_SURFACE_FACE);
    EXPECT_EQ(frame->header.blocks(2).dtype(), "u32");
  }
}

TEST(FrameSurface, OmitParticlesSendsTheSurfaceAlone) {
  const FrameData data = block_frame(2, 30, 20, 1);
  v1::FrameRequestOptions options;
  options.mutable_surface()->set_omit_particles(true);
  ASSERT_TRUE(validate_frame_options(options, "frame.").ok());
  EXPECT_TRUE(effective_fields(options).empty());
  absl::StatusOr<FrameSurface> surface = reconstruct_frame_surface(data, options.surface(), 1);
  ASSERT_TRUE(surface.ok());
  absl::StatusOr<client::DecodedFrame> frame = round_trip(data, options, &*surface);
  ASSERT_TRUE(frame.ok()) << frame.status();
  EXPECT_EQ(frame->num_particles, 600);
  EXPECT_TRUE(frame->position.empty());
  EXPECT_EQ(frame->header.blocks_size(), 2);
  // A closed polyline around the 0.3 x 0.2 m rectangle.
  EXPECT_GT(frame->num_surface_faces(), 100);
  EXPECT_EQ(surface::count_open_edges(surface->mesh), 0);
  EXPECT_NEAR(surface::enclosed_volume(surface->mesh) / 0.06, 1.0, 0.03);
}

TEST(FrameSurface, NoFluidGivesAnEmptySurface) {
  FrameData data = block_frame(3, 0, 0, 0);
  v1::FrameRequestOptions options;
  options.mutable_surface();
  absl::StatusOr<FrameSurface> surface = reconstruct_frame_surface(data, options.surface(), 1);
  ASSERT_TRUE(surface.ok());
  absl::StatusOr<client::DecodedFrame> frame = round_trip(data, options, &*surface);
  ASSERT_TRUE(frame.ok()) << frame.status();
  EXPECT_TRUE(frame->has_surface);
  EXPECT_EQ(frame->num_surface_vertices(), 0);
}

TEST(FrameSurface, BadRequestsAreErrorsNamingTheField) {
  auto message = [](const v1::FrameRequestOptions& o) {
    return std::string(validate_frame_options(o, "frame.").message());
  };
  v1::FrameRequestOptions o;
  o.add_fields(v1::FIELD_SURFACE_VERTEX);
  EXPECT_EQ(message(o),
            "frame.fields[0]: FIELD_SURFACE_VERTEX is not a particle field; ask for a surface "
            "with frame.surface");
  o.Clear();
  o.mutable_surface()->set_voxel_factor(0.1);
  EXPECT_EQ(message(o), "frame.surface.voxel_factor: must be in [0.2, 2], got 0.1");
  o.Clear();
  o.mutable_surface()->set_smoothing_iterations(99);
  EXPECT_EQ(message(o), "frame.surface.smoothing_iterations: must be in [0, 50], got 99");
  o.Clear();
  o.mutable_surface()->set_adaptivity(-1);
  EXPECT_EQ(message(o), "frame.surface.adaptivity: must be in [0, 1], got -1");
  o.Clear();
  o.add_fields(v1::FIELD_VELOCITY);
  o.mutable_surface()->set_omit_particles(true);
  EXPECT_EQ(message(o),
            "frame.surface.omit_particles: a frame without particles takes no fields, got 1");
  // Defaults: 0 and unset mean the module's defaults; closing 0 and smoothing 0 are kept.
  v1::SurfaceRequest r;
  EXPECT_EQ(surface_params(r).voxel_factor, 0.5);
  EXPECT_EQ(surface_params(r).smoothing_iterations, 3);
  r.set_smoothing_iterations(0);
  r.set_closing_factor(0);
  EXPECT_EQ(surface_params(r).smoothing_iterations, 0);
  EXPECT_EQ(surface_params(r).closing_factor, 0);
}

TEST(FrameSurface, PositionsTooSpreadAreAFailedPrecondition) {
  FrameData data = block_frame(3, 4, 4, 4);
  data.position[0] = 1e6;  // a particle 1000 km away: 2e8 voxels
  absl::StatusOr<FrameSurface> surface = reconstruct_frame_surface(data, {}, 1);
  ASSERT_FALSE(surface.ok());
  EXPECT_EQ(surface.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(surface.status().message().find("frame.surface: positions: along axis 0"),
            std::string::npos)
      << surface.status();
}

TEST(FrameSurface, OverItsBudgetIsResourceExhaustedNamingTheLimit) {
  const FrameData data = block_frame(3, 12, 12, 12);
  const surface::SurfaceCost cost = surface::estimate_surface_cost(
      std::span<const double>(data.position.data(), data.position.size()), 3, data.spacing,
      surface_params({}));
  ASSERT_GT(cost.bytes, 0);
  absl::StatusOr<FrameSurface> refused = reconstruct_frame_surface(data, {}, 1, cost.bytes / 2);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(refused.status().message().find("max_session_bytes: the surface of 1728 fluid "
                                            "particles at frame.surface.voxel_factor 0.5"),
            std::string::npos)
      << refused.status();
  EXPECT_TRUE(reconstruct_frame_surface(data, {}, 1, cost.bytes).ok());
  EXPECT_EQ(surface_budget(100, 30), 70);
}

// The decoder refuses a surface that contradicts itself.
TEST(FrameSurface, DecoderChecksTheSurfaceBlocks) {
  const FrameData data = block_frame(3, 6, 6, 6);
  v1::FrameRequestOptions options;
  options.mutable_surface()->set_omit_particles(true);
  absl::StatusOr<FrameSurface> surface = reconstruct_frame_surface(data, options.surface(), 1);
  ASSERT_TRUE(surface.ok());
  v1::FrameHeader header;
  std::string payload;
  encode_frame(
      data, options, 0, 0, 1 << 20,
      [&](v1::FrameChunk&& c) {
        if (c.has_header()) header = c.header();
        payload += c.data();
        return true;
      },
      &*surface);
  ASSERT_TRUE(client::decode_frame(header, payload).ok());
  v1::FrameHeader bad = header;
  bad.mutable_surface()->set_num_faces(header.surface().num_faces() + 1);
  EXPECT_NE(client::decode_frame(bad, payload).status().message().find("header.surface says"),
            std::string::npos);
  bad = header;
  bad.clear_surface();
  EXPECT_EQ(client::decode_frame(bad, payload).status().message(),
            "header.blocks: surface blocks without header.surface");
  // A face index past the vertices.
  std::string broken = payload;
  const int64_t faces_at = header.blocks(1).offset();
  broken[faces_at + 3] = '\x7f';
  EXPECT_NE(client::decode_frame(header, broken).status().message().find("has vertex index"),
            std::string::npos);
}

}  // namespace
}  // namespace sph::service
