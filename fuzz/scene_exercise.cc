#include "fuzz/scene_exercise.h"

#include <cmath>
#include <optional>
#include <string>

#include "client/frame_decoder.h"
#include "fuzz/fuzz_check.h"
#include "server/engine/compile_scene.h"
#include "server/service/frame_encoder.h"
#include "server/convert/convert.h"
#include "server/service/session.h"

namespace sph::fuzz {
namespace {

constexpr int kSteps = 3;

bool allowed_error(const absl::Status& s) {
  return (s.code() == absl::StatusCode::kInvalidArgument ||
          s.code() == absl::StatusCode::kResourceExhausted) &&
         !s.message().empty();
}

// Encodes the frame as the server sends it and reassembles it as sphctl does.
void round_trip_frame(const service::FrameData& frame, v1::Encoding encoding) {
  v1::FrameRequestOptions options;
  for (v1::Field f : {v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_DENSITY, v1::FIELD_PRESSURE,
                      v1::FIELD_KIND, v1::FIELD_ID}) {
    options.add_fields(f);
  }
  options.set_encoding(encoding);
  options.set_particles(v1::PARTICLE_SET_ALL);
  FUZZ_CHECK(service::validate_frame_options(options, "frame").ok(), "");
  client::FrameAssembler assembler;
  std::optional<client::DecodedFrame> decoded;
  int chunks = 0;
  service::encode_frame(frame, options, 7, 0, 1024, [&](v1::FrameChunk&& chunk) {
    ++chunks;
    auto r = assembler.add(chunk);
    FUZZ_CHECK(r.ok(), "a frame the server encodes must decode: ", r.status().ToString());
    if (*r) decoded = std::move(**r);
    return true;
  });
  FUZZ_CHECK(decoded.has_value(), "no frame after ", chunks, " chunks");
  FUZZ_CHECK(decoded->num_particles == frame.num_particles, decoded->num_particles, " vs ",
             frame.num_particles);
  FUZZ_CHECK(decoded->id == frame.id, "ids differ");
  FUZZ_CHECK(decoded->kind == frame.kind, "kinds differ");
}

}  // namespace

void exercise_scene(const v1::Scene& proto) {
  absl::StatusOr<Scene> scene = convert::scene_from_proto(proto);
  if (!scene.ok()) {
    FUZZ_CHECK(scene.status().code() == absl::StatusCode::kInvalidArgument &&
                   !scene.status().message().empty(),
               scene.status().ToString());
    return;
  }
  CompileOptions options;
  options.max_particles = kMaxParticles;
  options.max_grid_cells = kMaxGridCells;
  const absl::Status valid = validate_scene(*scene, options);
  FUZZ_CHECK(valid.ok() || allowed_error(valid), valid.ToString());
  if (valid.ok()) {
    // scene_to_json is what GetSession's scene turns into in a file; it must read back as the
    // same scene.
    const std::string json = convert::scene_to_json(*scene);
    absl::StatusOr<Scene> again = convert::scene_from_json(json);
    FUZZ_CHECK(again.ok(), again.status().ToString(), "\n", json);
    FUZZ_CHECK(convert::scene_to_json(*again) == json, "JSON round trip changed\n", json);
  }
  absl::StatusOr<AnyModel> model = compile_scene(*scene, options);
  FUZZ_CHECK(model.ok() || allowed_error(model.status()), model.status().ToString());
  FUZZ_CHECK(!model.ok() || valid.ok(),
             "compiled a scene validate_scene refused: ", valid.ToString());
  if (!model.ok()) return;

  // The estimate never undercounts: what was built stays within the limits it was judged by.
  int64_t particles = 0, cells = 0;
  bool sparse = false;  // (a sparse grid holds its occupied cells only, at most one a particle)
  std::visit(
      [&](const auto& m) {
        particles = static_cast<int64_t>(m->num_fluid() + m->num_solid());
        cells = m->grid.num_cells();
        sparse = m->grid.sparse;
      },
      *model);
  FUZZ_CHECK(particles <= kMaxParticles + kMaxParticles / 1000 + 1, particles,
             " particles passed the limit ", kMaxParticles);
  FUZZ_CHECK(sparse || cells <= kMaxGridCells, cells, " dense grid cells passed the limit ",
             kMaxGridCells);

  service::Session session("sessions/fuzz", proto, *std::move(model), 1, 16);
  const service::AdvanceResult r = session.advance(kSteps, INFINITY, nullptr);
  FUZZ_CHECK(r.steps <= kSteps, r.steps);
  FUZZ_CHECK(
      r.reason == service::StopReason::kReached || r.reason == service::StopReason::kDiverged,
      static_cast<int>(r.reason));
  FUZZ_CHECK(session.diverged() == (r.reason == service::StopReason::kDiverged), "");
  if (session.diverged()) {
    FUZZ_CHECK(!session.diagnosis().message().empty(), "a divergence without a diagnosis");
  }
  (void)session.describe(true);
  v1::ProbeSamples samples;
  (void)session.probe_samples(0, 100, &samples);
  FUZZ_CHECK(samples.values_size() == samples.steps_size() * samples.names_size(), "");

  service::FieldMask all;
  all.position = all.velocity = all.density = all.pressure = all.kind = all.id = true;
  all.solids = true;
  const std::shared_ptr<const service::FrameData> frame = session.snapshot(all);
  // Nothing non-finite is ever committed (a failing step keeps the last good state).
  for (double x : frame->position) FUZZ_CHECK(std::isfinite(x), "position ", x);
  for (double v : frame->velocity) FUZZ_CHECK(std::isfinite(v), "velocity ", v);
  for (double rho : frame->density) FUZZ_CHECK(std::isfinite(rho), "density ", rho);
  for (v1::Encoding e : {v1::ENCODING_FLOAT32, v1::ENCODING_FLOAT16, v1::ENCODING_QUANTIZED16}) {
    round_trip_frame(*frame, e);
  }

  session.reset();
  FUZZ_CHECK(!session.diverged() && session.time() == 0, "reset did not go back to t = 0");
  session.advance(1, INFINITY, nullptr);
}

}  // namespace sph::fuzz
