// Time per surface mesh (server/surface) for a 3D dam break's fluid of about 100k and 1M
// particles, on 2 threads by default, against the time of a step of the same scene, and per core
// against splashsurf's published rate (13.4 M particles in under 3 s on 16 cores, about
// 0.28 M particles per core-second). Figures for docs/surfaces.md; no pass/fail.
//
//   sph_surface_bench [--threads 2] [--reps 3] [--sizes 100000,1000000] [--steps 3]
//                     [--voxel_factor F] [--radius_factor F] [--closing_factor F]
//                     [--smoothing_iterations N] [--adaptivity F]   (SurfaceParams; defaults)
//
// The fluid is meshed after 20 steps (the block has started to slump; its surface is the
// block's). "share every N" is the mesh's time over N steps' time: what streaming a surface
// every N steps adds, when the mesh is made on the stream's thread while the session steps.
// particles_per_core_s is particles / (wall s x threads); particles_per_cpu_s divides by the
// process's CPU seconds instead, the fairer figure on a loaded machine.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

#include "server/engine/compile_scene.h"
#include "server/engine/step.h"
#include "server/scenes/example_scenes.h"
#include "server/surface/surface.h"

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// CPU time of the whole process (all threads), s: on a shared machine the wall time of a
// 2-thread run grows with other jobs' load, its CPU time much less.
double cpu_seconds() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

std::string loadavg() {
  std::ifstream f("/proc/loadavg");
  std::string s;
  std::getline(f, s);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  int threads = 2, reps = 3, steps = 3;
  std::vector<long> sizes = {100000, 1000000};
  sph::surface::SurfaceParams params;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--voxel_factor")) {
      params.voxel_factor = std::atof(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--radius_factor")) {
      params.radius_factor = std::atof(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--closing_factor")) {
      params.closing_factor = std::atof(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--smoothing_iterations")) {
      params.smoothing_iterations = std::atoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--adaptivity")) {
      params.adaptivity = std::atof(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--threads")) {
      threads = std::atoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--reps")) {
      reps = std::atoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--steps")) {
      steps = std::atoi(argv[i + 1]);
    } else if (!std::strcmp(argv[i], "--sizes")) {
      sizes.clear();
      for (char* p = argv[i + 1]; *p;) {
        sizes.push_back(std::strtol(p, &p, 10));
        if (*p == ',') ++p;
      }
    } else {
      std::fprintf(stderr, "unknown flag %s\n", argv[i]);
      return 2;
    }
  }
  std::printf("load average at start: %s\n", loadavg().c_str());
  constexpr double kSplashsurfPerCoreSecond = 13.4e6 / (3.0 * 16);
  for (const long n : sizes) {
    // The benchmark block is a 1 m cube at spacing 2r: r for about n particles.
    const double r = 0.5 / std::cbrt(static_cast<double>(n));
    const sph::Scene scene = sph::scenes::benchmark_dam_break_3d(r);
    auto model = sph::compile_scene_as<3>(scene);
    if (!model.ok()) {
      std::fprintf(stderr, "compile: %s\n", std::string(model.status().message()).c_str());
      return 1;
    }
    const sph::Model<3>& m = **model;
    sph::State<3> s = sph::make_initial_state(m);
    sph::StepOptions o;
    o.parallel.threads = threads;
    if (sph::step_n(m, &s, 20, o) != 20) {
      std::fprintf(stderr, "warm-up: %s\n", s.diagnosis.message.c_str());
      return 1;
    }
    Clock::time_point t0 = Clock::now();
    if (sph::step_n(m, &s, steps, o) != steps) return 1;
    const double step_s = since(t0) / steps;

    std::vector<double> x(3 * s.x.size());
    for (size_t i = 0; i < s.x.size(); ++i) {
      for (int a = 0; a < 3; ++a) x[3 * i + a] = s.x[i][a];
    }
    std::vector<double> times, cpu;
    sph::surface::SurfaceMesh mesh;
    for (int k = 0; k < reps; ++k) {
      t0 = Clock::now();
      const double c0 = cpu_seconds();
      auto got = sph::surface::reconstruct_surface(x, 3, m.spacing, params, threads);
      times.push_back(since(t0));
      cpu.push_back(cpu_seconds() - c0);
      if (!got.ok()) {
        std::fprintf(stderr, "surface: %s\n", std::string(got.status().message()).c_str());
        return 1;
      }
      mesh = *std::move(got);
    }
    std::sort(times.begin(), times.end());
    std::sort(cpu.begin(), cpu.end());
    const double med = times[times.size() / 2];
    const double cpu_med = cpu[cpu.size() / 2];
    const double per_core = static_cast<double>(s.x.size()) / (med * threads);
    std::printf(
        "voxel_factor=%g radius_factor=%g closing_factor=%g smoothing_iterations=%d "
        "adaptivity=%g\n",
        params.voxel_factor, params.radius_factor, params.closing_factor,
        params.smoothing_iterations, params.adaptivity);
    std::printf(
        "particles=%zu threads=%d mesh_s median=%.3f min=%.3f max=%.3f (rasterize %.3f, close + "
        "smooth %.3f, offset %.3f, mesh %.3f) vertices=%lld triangles=%lld active_voxels=%lld "
        "step_s=%.3f share_every_10=%.0f%% share_every_100=%.1f%% particles_per_core_s=%.3gM "
        "vs_splashsurf=%.2fx cpu_s=%.3f particles_per_cpu_s=%.3gM cpu_vs_splashsurf=%.2fx\n",
        s.x.size(), threads, med, times.front(), times.back(), mesh.rasterize_seconds,
        mesh.smooth_seconds, mesh.offset_seconds, mesh.mesh_seconds,
        static_cast<long long>(mesh.num_vertices()), static_cast<long long>(mesh.num_faces()),
        static_cast<long long>(mesh.num_active_voxels), step_s, 100 * med / (10 * step_s),
        100 * med / (100 * step_s), per_core / 1e6, per_core / kSplashsurfPerCoreSecond, cpu_med,
        static_cast<double>(s.x.size()) / cpu_med / 1e6,
        static_cast<double>(s.x.size()) / cpu_med / kSplashsurfPerCoreSecond);
    std::fflush(stdout);
  }
  std::printf("load average at end: %s\n", loadavg().c_str());
  return 0;
}
