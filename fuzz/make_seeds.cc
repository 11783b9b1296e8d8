// fuzz_seeds OUT_DIR SCENES_DIR: writes the fuzzers' seed corpora into OUT_DIR/<fuzzer>/.
//   scene_json, scene_proto  every example scene, coarsened until it compiles within the
//                            fuzzers' limits (scene_exercise.h), as JSON and as binary protos
//   frame_stream             the chunk sequences (records.h) of frames of two small sessions
//                            (2D with probes, 3D with solid walls and an obstacle) in every
//                            encoding, chunks of 1 KiB, and with the fluid's surface
//   raw_stream               the same frames as raw frame streams
//   probe_samples            the 2D session's probe samples
//   checkpoint               checkpoints of both sessions at step 0 and after 5 steps
// Deterministic: the same sources give the same files.
#include <google/protobuf/util/json_util.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "client/frame_decoder.h"
#include "client/output/frame_writers.h"
#include "fuzz/records.h"
#include "fuzz/scene_exercise.h"
#include "server/convert/convert.h"
#include "server/engine/compile_scene.h"
#include "server/service/frame_encoder.h"
#include "server/service/frame_surface.h"
#include "server/service/session.h"

namespace fs = std::filesystem;
using namespace sph;

namespace {

void write_file(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string read_file(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The scene with every spacing times k.
Scene coarsened(Scene s, int k) {
  s.particle_spacing *= k;
  for (FluidBlock& b : s.fluid_blocks) b.spacing *= k;
  return s;
}

// A copy of `s` small enough for the fuzzers, or nothing when no coarsening up to 64x fits.
std::optional<Scene> fit(const Scene& s) {
  CompileOptions limits;
  limits.max_particles = fuzz::kMaxParticles;
  limits.max_grid_cells = fuzz::kMaxGridCells;
  for (int k = 1; k <= 64; ++k) {
    Scene c = coarsened(s, k);
    if (compile_scene(c, limits).ok()) return c;
  }
  return std::nullopt;
}

// A small 2D tank with probes, or a 3D one with solid walls and an obstacle.
Scene small_scene(int dim) {
  Scene s;
  s.dimension = dim;
  s.domain = {{0, 0, 0}, {0.4, 0.3, dim == 3 ? 0.2 : 0.0}};
  s.particle_spacing = 0.04;
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 20;
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {0.2, 0.2, dim == 3 ? 0.12 : 0.0}};
  s.fluid_blocks.push_back(b);
  if (dim == 2) {
    s.walls = ReflectWallsParams{};
    s.probes.push_back({"p", PressureProbe{{0.1, 0.05, 0}}});
    s.probes.push_back({"h", WaterHeightProbe{{0.1, 0.05, 0}}});
    s.probes.push_back({"front", FrontProbe{{1, 0, 0}}});
    s.probes.push_back({"ke", KineticEnergyProbe{}});
  } else {
    s.obstacles.push_back({{{0.28, 0, 0.04}, {0.32, 0.08, 0.16}}});
  }
  return s;
}

std::vector<v1::FrameChunk> encode(const service::FrameData& d, const v1::FrameRequestOptions& o,
                                   int64_t index) {
  std::vector<v1::FrameChunk> chunks;
  std::optional<service::FrameSurface> surface;
  if (o.has_surface()) {
    auto got = service::reconstruct_frame_surface(d, o.surface(), 1);
    if (got.ok()) surface = *std::move(got);
  }
  service::encode_frame(
      d, o, index, 0, 1024,
      [&](v1::FrameChunk&& c) {
        chunks.push_back(std::move(c));
        return true;
      },
      surface ? &*surface : nullptr);
  return chunks;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: fuzz_seeds OUT_DIR SCENES_DIR\n");
    return 2;
  }
  const fs::path out = argv[1], scenes = argv[2];
  int written = 0;

  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(scenes)) {
    if (e.path().extension() == ".json") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  for (const fs::path& path : files) {
    absl::StatusOr<Scene> scene = convert::scene_from_json(read_file(path));
    if (!scene.ok()) {
      std::fprintf(stderr, "fuzz_seeds: %s: %s\n", path.c_str(), scene.status().ToString().c_str());
      return 1;
    }
    std::optional<Scene> small = fit(*scene);
    if (!small) {
      std::fprintf(stderr, "fuzz_seeds: %s does not fit the fuzzers' limits\n", path.c_str());
      continue;
    }
    const std::string stem = path.stem().string();
    write_file(out / "scene_json" / (stem + ".json"), convert::scene_to_json(*small));
    write_file(out / "scene_proto" / (stem + ".bin"),
               convert::scene_to_proto(*small).SerializeAsString());
    written += 2;
  }

  for (int dim : {2, 3}) {
    const Scene scene = small_scene(dim);
    absl::StatusOr<AnyModel> model = compile_scene(scene);
    if (!model.ok()) {
      std::fprintf(stderr, "fuzz_seeds: %s\n", model.status().ToString().c_str());
      return 1;
    }
    const v1::Scene proto = convert::scene_to_proto(scene);
    write_file(out / "scene_json" / absl::StrCat("small_", dim, "d.json"),
               convert::scene_to_json(scene));
    write_file(out / "scene_proto" / absl::StrCat("small_", dim, "d.bin"),
               proto.SerializeAsString());
    service::Session session("sessions/seed", proto, *std::move(model), 1, 100);
    write_file(out / "checkpoint" / absl::StrCat("small_", dim, "d_step0.ckpt"),
               session.checkpoint("fuzz_seeds"));
    session.advance(5, INFINITY, nullptr);
    write_file(out / "checkpoint" / absl::StrCat("small_", dim, "d_step5.ckpt"),
               session.checkpoint("fuzz_seeds"));
    written += 2;
    service::FieldMask all;
    all.position = all.velocity = all.density = all.pressure = all.kind = all.id = true;
    const auto frame = session.snapshot(all, service::SnapshotProbes::kSinceLastFrame);
    if (dim == 2) {
      v1::ProbeSamples samples;
      session.probe_samples(0, 100, &samples);
      write_file(out / "probe_samples" / "small_2d.bin", samples.SerializeAsString());
      ++written;
    }
    const std::vector<std::pair<const char*, std::vector<v1::Field>>> field_sets = {
        {"pos", {v1::FIELD_POSITION}},
        {"all",
         {v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_DENSITY, v1::FIELD_PRESSURE,
          v1::FIELD_KIND, v1::FIELD_ID}},
        {"mixed", {v1::FIELD_ID, v1::FIELD_PRESSURE, v1::FIELD_VELOCITY}},
        {"surface", {v1::FIELD_POSITION}},
        {"surface_only", {}}};
    for (const auto& [set_name, fields] : field_sets) {
      for (v1::Encoding e :
           {v1::ENCODING_FLOAT32, v1::ENCODING_FLOAT16, v1::ENCODING_QUANTIZED16}) {
        v1::FrameRequestOptions o;
        for (v1::Field f : fields) o.add_fields(f);
        o.set_encoding(e);
        // Frames with the fluid's surface (the frame format's "Surfaces").
        if (std::string_view(set_name).starts_with("surface")) {
          o.mutable_surface()->set_omit_particles(fields.empty());
        }
        // Two frames in a row, as a stream sends them.
        std::string records;
        client::FrameAssembler assembler;
        std::string raw;
        for (int64_t index = 0; index < 2; ++index) {
          for (const v1::FrameChunk& c : encode(*frame, o, index)) {
            fuzz::append_record(c.SerializeAsString(), &records);
            auto r = assembler.add(c);
            if (r.ok() && *r) {
              std::ostringstream s;
              if (client::write_raw(**r, s).ok()) raw += s.str();
            }
          }
        }
        const std::string name =
            absl::StrCat(dim, "d_", set_name, "_", v1::Encoding_Name(e), ".bin");
        write_file(out / "frame_stream" / name, records);
        write_file(out / "raw_stream" / name, raw);
        written += 2;
      }
    }
  }
  std::printf("fuzz_seeds: %d seed files in %s\n", written, out.c_str());
  return 0;
}
