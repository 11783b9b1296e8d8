// write_sample_frames OUT_DIR: writes two known frames in every output format, for
// vtk_readback_test.py to read back with VTK's own readers.
//
// Frame 0, 2D, step 0, time 0: a 5 x 4 lattice, particle p = j * 5 + i (i = 0..4 along x,
//   j = 0..3 along y) at (0.0625 + 0.125 i, 0.0625 + 0.125 j) m, velocity (i, -j) m/s,
//   density 1000 + p, pressure 10 p, kind 0, id p. Domain [0, 0.625] x [0, 0.5].
// Frame 1, 3D, step 100, time 0.25: a 3 x 3 x 2 lattice, p = (k * 3 + j) * 3 + i, at
//   (0.25 + 0.5 i, 0.25 + 0.5 j, 0.25 + 0.5 k) m, velocity (i, j, -k) m/s, density 990 + p,
//   id 100 + p; no pressure and no kind. Domain [0, 1.5] x [0, 1.5] x [0, 1].
//
// Files: frame_00000N.{vtp,ply,csv,png} for N = 0, 1, run.pvd listing both .vtp files, and
// frames.sphf with both frames as a raw stream.
#include <array>
#include <cstdio>
#include <fstream>
#include <string>

#include "absl/status/status.h"
#include "client/output/frame_writers.h"
#include "client/output/png_render.h"

namespace {

using sph::client::DecodedFrame;

DecodedFrame frame_2d() {
  DecodedFrame f;
  f.dimension = 2;
  f.num_particles = 20;
  f.header.set_frame_index(0);
  f.header.set_step(0);
  f.header.set_time(0.0);
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 5; ++i) {
      const int p = j * 5 + i;
      f.position.insert(f.position.end(), {0.0625f + 0.125f * i, 0.0625f + 0.125f * j});
      f.velocity.insert(f.velocity.end(), {static_cast<float>(i), static_cast<float>(-j)});
      f.density.push_back(1000.0f + p);
      f.pressure.push_back(10.0f * p);
      f.kind.push_back(0);
      f.id.push_back(static_cast<uint32_t>(p));
    }
  }
  return f;
}

DecodedFrame frame_3d() {
  DecodedFrame f;
  f.dimension = 3;
  f.num_particles = 18;
  f.header.set_frame_index(1);
  f.header.set_step(100);
  f.header.set_time(0.25);
  for (int k = 0; k < 2; ++k) {
    for (int j = 0; j < 3; ++j) {
      for (int i = 0; i < 3; ++i) {
        const int p = (k * 3 + j) * 3 + i;
        f.position.insert(f.position.end(), {0.25f + 0.5f * i, 0.25f + 0.5f * j, 0.25f + 0.5f * k});
        f.velocity.insert(f.velocity.end(),
                          {static_cast<float>(i), static_cast<float>(j), static_cast<float>(-k)});
        f.density.push_back(990.0f + p);
        f.id.push_back(static_cast<uint32_t>(100 + p));
      }
    }
  }
  return f;
}

int fail(const absl::Status& st) {
  std::fprintf(stderr, "write_sample_frames: %s\n", st.ToString().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: write_sample_frames OUT_DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  const DecodedFrame frames[2] = {frame_2d(), frame_3d()};
  const std::array<double, 3> lo[2] = {{0, 0, 0}, {0, 0, 0}};
  const std::array<double, 3> hi[2] = {{0.625, 0.5, 0}, {1.5, 1.5, 1}};
  sph::client::PvdCollection pvd(dir, "run");
  std::ofstream raw(dir + "/frames.sphf", std::ios::binary);
  for (int k = 0; k < 2; ++k) {
    const DecodedFrame& f = frames[k];
    const auto name = [&](const char* ext) {
      return dir + "/" + sph::client::frame_file_name(k, ext);
    };
    for (const absl::Status& st :
         {sph::client::write_vtp(f, name("vtp")), sph::client::write_ply(f, name("ply")),
          sph::client::write_csv(f, name("csv")),
          sph::client::render_png(f, lo[k], hi[k], sph::client::RenderOptions{}, name("png")),
          sph::client::write_raw(f, raw)}) {
      if (!st.ok()) return fail(st);
    }
    pvd.add(f.header.time(), sph::client::frame_file_name(k, "vtp"));
    if (absl::Status st = pvd.write(); !st.ok()) return fail(st);
  }
  raw.close();
  if (!raw) return fail(absl::DataLossError("writing " + dir + "/frames.sphf"));
  return 0;
}
