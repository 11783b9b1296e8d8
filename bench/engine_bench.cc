// Engine throughput: particle-steps per second for 2D and 3D dam breaks at about 10k and 100k
// fluid particles, with and without viscosity, and the share of each stage; the cost of the
// optional density terms (continuity, delta-SPH, shifting) on the 2D 100k scene; and the cost of
// one probe sample (front, water height, pressure, kinetic energy) against one step.
//
//   build/bin/sph_engine_bench [--threads=N] [--benchmark_min_time=S] [--benchmark_filter=RE]
//
// Scenes are SPlisHSPlasH's WCSPH comparison set-up (example_scenes.h: spacing 2r, support 4r,
// Tait 5e4 / 7, solid particles on the tank walls). One benchmark iteration is one step; the
// scene is first stepped 20 times so the timing starts from a moving fluid.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "server/engine/compile_scene.h"
#include "server/engine/probes.h"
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
  bs.counters["sort%"] = 100 * stages.sort / total;
  bs.counters["neighbors%"] = 100 * stages.neighbors / total;
  bs.counters["density%"] = 100 * stages.density / total;
  bs.counters["pressure%"] = 100 * stages.pressure / total;
  bs.counters["forces%"] = 100 * stages.forces / total;
  bs.counters["other%"] = 100 * (stages.time_step + stages.integrate + stages.monitor) / total;
}

// One iteration is one sample of four probes: the dam break's front along +x, the water height
// and the pressure near the back wall, the kinetic energy. Counters: ns per sample, ns per step
// (timed over 20 steps first), and the sample's cost as a share of a step.
template <int Dim>
void run_probes(benchmark::State& bs, sph::Scene scene) {
  using sph::ProbeKind;
  sph::Vec3 near_wall{0.05, 0.1, 0}, height_at{0.1, 0.5, 0};
  if (Dim == 3) near_wall.z = height_at.z = 0.5;
  scene.probes = {{"front", sph::FrontProbe{{1, 0, 0}}},
                  {"height", sph::WaterHeightProbe{height_at}},
                  {"p_wall", sph::PressureProbe{near_wall}},
                  {"ke", sph::KineticEnergyProbe{}}};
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
  const auto t0 = std::chrono::steady_clock::now();
  sph::step_n(m, &s, 20, o);
  const double step_ns =
      1e9 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 20;
  sph::ProbeScratch<Dim> scratch;
  std::vector<sph::Real> values(m.probes.size());
  int64_t samples = 0;
  const auto t1 = std::chrono::steady_clock::now();
  for (auto _ : bs) {
    sph::evaluate_probes(m, s, o.parallel, &scratch, std::span<sph::Real>(values));
    benchmark::DoNotOptimize(values.data());
    ++samples;
  }
  const double sample_ns =
      1e9 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count() /
      std::max<int64_t>(1, samples);
  bs.counters["fluid"] = static_cast<double>(m.num_fluid());
  bs.counters["threads"] = g_threads;
  bs.counters["ns_per_sample"] = sample_ns;
  bs.counters["ns_per_step"] = step_ns;
  bs.counters["sample_%_of_step"] = 100 * sample_ns / step_ns;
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
  // The cost of each optional density/shifting term, side by side with the plain 2D 100k scene.
  struct Variant {
    const char* name;
    bool continuity;
    double delta, shifting;
  };
  const Variant variants[] = {{"summation", false, 0, 0},
                              {"continuity", true, 0, 0},
                              {"continuity_delta", true, 0.1, 0},
                              {"continuity_delta_shifting", true, 0.1, 4}};
  for (const Variant& v : variants) {
    const std::string name = std::string("terms/dam_break_2d_100k/") + v.name;
    benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& bs) {
      sph::Scene scene = benchmark_dam_break_2d(0.0025, 0.0);
      if (v.continuity) scene.fluid.density = sph::ContinuityDensityParams{.diffusion = v.delta};
      if (v.shifting > 0) scene.fluid.shifting = sph::ParticleShiftingParams{.coefficient = v.shifting};
      run_scene<2>(bs, scene);
    })->Unit(benchmark::kMillisecond);
  }
  benchmark::RegisterBenchmark("probes/dam_break_2d_10k", [](benchmark::State& bs) {
    run_probes<2>(bs, benchmark_dam_break_2d(0.0075, 0.0));
  })->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("probes/dam_break_3d_10k", [](benchmark::State& bs) {
    run_probes<3>(bs, benchmark_dam_break_3d(0.0227, 0.0));
  })->Unit(benchmark::kMicrosecond);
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
