// Engine throughput: particle-steps per second for 2D and 3D dam breaks at about 10k and 100k
// fluid particles, with and without viscosity, and the share of each stage.
//
//   build/bin/sph_engine_bench [--threads=N] [--benchmark_min_time=S] [--benchmark_filter=RE]
//
// Scenes are SPlisHSPlasH's WCSPH comparison set-up (example_scenes.h: spacing 2r, support 4r,
// Tait 5e4 / 7, solid particles on the tank walls). One benchmark iteration is one step; the
// scene is first stepped 20 times so the timing starts from a moving fluid.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "server/engine/compile_scene.h"
#include "server/engine/step.h"
#include "server/scenes/example_scenes.h"

namespace {

int g_threads = 0;

template <int Dim>
void run_scene(benchmark::State& bs, const sph::Scene& scene) {
  auto model = sph::compile_scene_as<Dim>(scene);
  if (!model.ok()) {
    bs.SkipWithError(std::string(model.status().message()).c_str());
    return;
  }
  const sph::Model<Dim>& m = **model;
  sph::State<Dim> s = sph::make_initial_state(m);
  sph::StepOptions o;
  o.parallel.threads = g_threads;
  sph::step_n(m, &s, 20, o);
  sph::StageTimes stages;
  int64_t steps = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : bs) {
    if (!sph::step(m, &s, o)) {
      bs.SkipWithError(s.diagnosis.message.c_str());
      break;
    }
    stages += s.last.stages;
    ++steps;
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double n = static_cast<double>(m.num_fluid());
  bs.counters["fluid"] = n;
  bs.counters["solid"] = static_cast<double>(m.num_solid());
  bs.counters["threads"] = g_threads;
  bs.counters["ns_per_pstep"] = steps > 0 ? 1e9 * secs / (steps * n) : 0;
  bs.counters["psteps_per_s"] =
      benchmark::Counter(n, benchmark::Counter::kIsIterationInvariantRate);
  const double total = stages.total() > 0 ? stages.total() : 1;
  bs.counters["grid%"] = 100 * stages.grid / total;
  bs.counters["density%"] = 100 * stages.density / total;
  bs.counters["pressure%"] = 100 * stages.pressure / total;
  bs.counters["forces%"] = 100 * stages.forces / total;
  bs.counters["other%"] = 100 * (stages.time_step + stages.integrate + stages.monitor) / total;
}

void register_all() {
  using sph::scenes::benchmark_dam_break_2d;
  using sph::scenes::benchmark_dam_break_3d;
  struct Case {
    const char* name;
    int dim;
    double r;
  };
  // r chosen for about 10k and 100k fluid particles (100^2, 300^2; 22^3, 46^3).
  const Case cases[] = {
      {"2d_10k", 2, 0.0075}, {"2d_100k", 2, 0.0025}, {"3d_10k", 3, 0.0227}, {"3d_100k", 3, 0.0108}};
  for (const Case& c : cases) {
    for (double nu : {0.0, 0.01}) {
      const std::string name =
          std::string("dam_break_") + c.name + (nu > 0 ? "/viscous" : "/inviscid");
      if (c.dim == 2) {
        benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& bs) {
          run_scene<2>(bs, benchmark_dam_break_2d(c.r, nu));
        })->Unit(benchmark::kMillisecond);
      } else {
        benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& bs) {
          run_scene<3>(bs, benchmark_dam_break_3d(c.r, nu));
        })->Unit(benchmark::kMillisecond);
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  g_threads = static_cast<int>(std::thread::hardware_concurrency());
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--threads=", 10) == 0) g_threads = std::atoi(argv[i] + 10);
  }
  if (g_threads < 1) g_threads = 1;
  register_all();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
