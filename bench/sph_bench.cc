// One benchmark command for the engine's throughput, with a stable output format.
//
//   build/bin/sph_bench [--quick] [--threads N] [--reps K] [--steps S] [--bandwidth]
//                       [--only NAME_PART [--exact]] [--no-stream]
//
// Sections (fixed-width tables, a header line naming the columns):
//   1. reference scenes: SPlisHSPlasH 2.16's WCSPH comparison (example_scenes.h
//      benchmark_dam_break_2d/3d, nu = 0.01, at r = 0.0025, 0.005 (2D), 0.0125, 0.01 (3D)):
//      particles, steps timed, ns per fluid particle-step (median, min, max of K repetitions),
//      the ratio to SPlisHSPlasH's ns per fluid particle-step, peak RSS per particle, and the
//      time per stage (State::last.stages: sort, neighbors, density, pressure, forces,
//      time_step, integrate, monitor) in ms per step and %.
//   1b. cycles per pair of each pair loop (density, forces; the list build per pair and per
//      candidate; the time step per particle) from the stage times, the pair counts and the clock.
//   2. scaling series: ns per fluid particle-step against the ~10k scene of the same dimension.
//   3. thread series: 1 vs N threads on the two ~100k reference scenes.
//   3b. sparse domains: the reference columns (2D r = 0.005, 3D r = 0.0125) with reflecting
//      walls in their own tank (dense grid) and in a domain 1000x the tank (sparse grid,
//      neighbor_grid.h), and the reference scenes forced onto the sparse layout: grid cells,
//      layout, ns per fluid particle-step, the memory estimate (state_memory.h) and RSS.
//   4. (--bandwidth, and always in the full run) a STREAM-like triad a[i] = b[i] + s c[i].
//   5. streaming through the real sphd: sph_stream_bench's table (unless --only or --no-stream).
//   6. a machine-readable block: one "key=value,key=value" line per measurement, prefixed
//      "RESULT " so runs can be grepped and diffed.
//
// Every scene runs in a fresh forked child (the parent never starts OpenMP), so its peak RSS is
// its own: rss_peak is the child's VmHWM at the end, rss_delta = VmHWM - VmRSS at the child's
// start (before the scene is built), and bytes per particle = rss_delta / (fluid + solid).
// Each scene is first stepped 20 times (warm-up, so timing starts from a moving fluid), then
// K repetitions of S steps are timed; a repetition's ns per fluid particle-step is its wall time
// / (S * fluid). Stage times are summed over all timed steps.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <x86intrin.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "server/engine/compile_scene.h"
#include "server/engine/cpu_features.h"
#include "server/engine/neighbor_grid.h"
#include "server/engine/state_memory.h"
#include "server/engine/step.h"
#include "server/scenes/example_scenes.h"

namespace {

struct Options {
  bool quick = false;
  bool bandwidth_only = false;
  int threads = 0;
  int reps = 0;   // 0 = default (5 full, 3 quick)
  int steps = 0;  // 0 = auto from the fluid count
  std::string only;  // run only the cases whose name contains this (empty = all)
  bool exact = false;  // --exact: only the case named `only`
  bool stream = true;  // run sph_stream_bench (streaming overhead, round trip) at the end
  double to_time = 0;  // --to-time T: time to solution, step each chosen scene from t = 0 to T
  int trace = 20;      // --trace N: dt trace lines per --to-time run (0 = none)
};

// What a child sends back through its pipe (plain struct, same binary).
struct Result {
  int ok = 0;
  int skipped = 0;  // not run: its name does not match --only
  char error[200] = {};
  int64_t fluid = 0, solid = 0;
  int steps = 0, reps = 0, threads = 0;
  double ns_median = 0, ns_min = 0, ns_max = 0;
  double ms_per_step = 0;
  sph::StageTimes stages;  // ms per step, averaged over the timed steps
  double rss_peak_bytes = 0, rss_delta_bytes = 0;
  double compile_s = 0;
  double pairs_per_particle = 0;  // neighbour-list entries (fluid + solid, self included) per fluid
  double candidates_per_particle = 0;  // particles in the cells the list build tests, per fluid
  double cpu_share = 0;                // CPU seconds / (wall seconds x threads) of the timed steps
  double grid_cells = 0;
  int sparse = 0;             // the grid's layout
  double estimate_bytes = 0;  // estimate_state_bytes() of the model
  // --to-time: the simulated time reached, the wall seconds of stepping to it (the scene's
  // compilation not counted), the smallest and the last dt, and the steps by DtReason.
  double sim_time = 0, wall_s = 0, dt_min = 0, dt_last = 0, dt_first = 0;
  int64_t reason_steps[6] = {};
};

double proc_status_kb(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  const size_t n = std::strlen(key);
  while (std::getline(f, line)) {
    if (line.compare(0, n, key) == 0) return std::atof(line.c_str() + n + 1);
  }
  return 0;
}

int auto_steps(int64_t fluid, bool quick) {
  // About 3 M (quick: 0.5 M) fluid particle-steps per repetition, 5..100 steps.
  const double target = quick ? 0.5e6 : 3e6;
  return static_cast<int>(std::clamp<double>(std::round(target / std::max<int64_t>(1, fluid)), 5, 100));
}

template <int Dim>
Result run_scene(const sph::Scene& scene, const Options& opt, int threads,
                 const sph::CompileOptions& copt = {}) {
  Result r;
  const double rss0 = proc_status_kb("VmRSS:") * 1024;
  const auto tc = std::chrono::steady_clock::now();
  auto model = sph::compile_scene_as<Dim>(scene, copt);
  if (!model.ok()) {
    std::snprintf(r.error, sizeof r.error, "%s", std::string(model.status().message()).c_str());
    return r;
  }
  const sph::Model<Dim>& m = **model;
  sph::State<Dim> s = sph::make_initial_state(m);
  r.compile_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - tc).count();
  r.fluid = static_cast<int64_t>(m.num_fluid());
  r.solid = static_cast<int64_t>(m.num_solid());
  r.grid_cells = static_cast<double>(m.grid.num_cells());
  r.sparse = m.grid.sparse ? 1 : 0;
  r.estimate_bytes = sph::estimate_state_bytes(sph::state_counts(m)).total();
  r.threads = threads;
  r.reps = opt.reps > 0 ? opt.reps : (opt.quick ? 3 : 5);
  r.steps = opt.steps > 0 ? opt.steps : auto_steps(r.fluid, opt.quick);
  sph::StepOptions o;
  o.parallel.threads = threads;
  if (sph::step_n(m, &s, 20, o) != 20) {
    std::snprintf(r.error, sizeof r.error, "warm-up: %s", s.diagnosis.message.c_str());
    return r;
  }
  std::vector<double> ns;
  sph::StageTimes stages;
  double total_s = 0;
  auto cpu_now = [] {
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    return static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
           1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  };
  const double cpu0 = cpu_now();
  for (int k = 0; k < r.reps; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < r.steps; ++i) {
      if (!sph::step(m, &s, o)) {
        std::snprintf(r.error, sizeof r.error, "step: %s", s.diagnosis.message.c_str());
        return r;
      }
      stages += s.last.stages;
    }
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    total_s += secs;
    ns.push_back(1e9 * secs / (static_cast<double>(r.steps) * static_cast<double>(r.fluid)));
  }
  r.cpu_share = std::min(1.0, (cpu_now() - cpu0) / (total_s * threads));
  std::vector<double> sorted = ns;
  std::sort(sorted.begin(), sorted.end());
  const size_t n = sorted.size();
  r.ns_median = n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
  r.ns_min = sorted.front();
  r.ns_max = sorted.back();
  const double total_steps = static_cast<double>(r.steps) * r.reps;
  r.ms_per_step = 1e3 * total_s / total_steps;
  const double f = 1e3 / total_steps;
  r.stages = stages;
  r.stages *= f;
  r.pairs_per_particle = r.fluid > 0 ? static_cast<double>(s.neighbors.entries()) / r.fluid : 0;
  {  // The candidates the last list build tested: the particles in the cells around each one.
    double cand = 0;
    for (size_t i = 0; i < s.num_fluid(); ++i) {
      auto count = [&](uint32_t b, uint32_t e, const sph::Vec<Dim>&) { cand += e - b; };
      sph::for_each_neighbor_cell<Dim>(m.grid, s.cells, s.x[i], count);
      if (m.terms.solids) sph::for_each_neighbor_cell<Dim>(m.grid, m.solids.cells, s.x[i], count);
    }
    r.candidates_per_particle = r.fluid > 0 ? cand / r.fluid : 0;
  }
  r.rss_peak_bytes = proc_status_kb("VmHWM:") * 1024;
  if (r.rss_peak_bytes == 0) {
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    r.rss_peak_bytes = static_cast<double>(ru.ru_maxrss) * 1024;
  }
  r.rss_delta_bytes = r.rss_peak_bytes - rss0;
  r.ok = 1;
  return r;
}

// --to-time: steps the scene from t = 0 to `t_end` and times it (time to solution). Prints a dt
// trace (`trace` lines, evenly spaced in simulated time) from the child: what set the step, the
// particle behind it (its neighbour count, density and acceleration), and how far the largest
// acceleration stands out of the rest (the 99.9th and 99.99th percentile of |a| over the fluid).
template <int Dim>
Result run_to_time(const sph::Scene& scene, const Options& opt, int threads, const char* name) {
  Result r;
  auto model = sph::compile_scene_as<Dim>(scene);
  if (!model.ok()) {
    std::snprintf(r.error, sizeof r.error, "%s", std::string(model.status().message()).c_str());
    return r;
  }
  const sph::Model<Dim>& m = **model;
  sph::State<Dim> s = sph::make_initial_state(m);
  r.fluid = static_cast<int64_t>(m.num_fluid());
  r.solid = static_cast<int64_t>(m.num_solid());
  r.threads = threads;
  sph::StepOptions o;
  o.parallel.threads = threads;
  const double t_end = opt.to_time;
  double next_trace = 0;
  const double trace_every = opt.trace > 0 ? t_end / opt.trace : 2 * t_end;
  if (opt.trace > 0) {
    std::printf("DT %-16s %8s %7s %10s %-8s %10s %10s %9s %6s %7s %9s %9s %9s %9s  %s\n", "scene",
                "t", "step", "dt", "reason", "dt_acou", "dt_force", "particle", "nbrs", "rho/r0",
                "|a|", "a_p99.9", "a_p99.99", "|v|max", "position");
  }
  double wall = 0;
  r.dt_min = 1e30;
  std::vector<double> amag;
  while (s.time < t_end) {
    const auto t0 = std::chrono::steady_clock::now();
    if (!sph::step(m, &s, o)) {
      std::snprintf(r.error, sizeof r.error, "step %lld (t = %.4g): %s",
                    static_cast<long long>(s.step), static_cast<double>(s.time),
                    s.diagnosis.message.c_str());
      return r;
    }
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const sph::Diagnostics& d = s.last;
    if (r.steps == 0) r.dt_first = d.dt;
    ++r.steps;
    r.dt_min = std::min<double>(r.dt_min, d.dt);
    r.dt_last = d.dt;
    r.reason_steps[static_cast<int>(d.dt_reason)]++;
    if (opt.trace > 0 && s.time >= next_trace) {  // (not timed)
      next_trace += trace_every;
      int64_t i = -1;
      for (size_t k = 0; k < s.id.size() && d.dt_particle >= 0; ++k) {
        if (s.id[k] == d.dt_particle) i = static_cast<int64_t>(k);
      }
      amag.resize(s.num_fluid());
      for (size_t k = 0; k < s.num_fluid(); ++k) amag[k] = s.a[k].norm();
      std::sort(amag.begin(), amag.end());
      auto pct = [&](double q) {
        return amag.empty() ? 0.0
                            : amag[static_cast<size_t>(q * static_cast<double>(amag.size() - 1))];
      };
      std::printf(
          "DT %-16s %8.4f %7lld %10.3e %-8s %10.3e %10.3e %9lld %6d %7.3f %9.3g %9.3g %9.3g %9.3g  "
          "(%.3f, %.3f, %.3f)\n",
          name, static_cast<double>(s.time), static_cast<long long>(s.step),
          static_cast<double>(d.dt), sph::to_string(d.dt_reason),
          static_cast<double>(d.dt_acoustic), static_cast<double>(d.dt_force),
          static_cast<long long>(d.dt_particle),
          i >= 0 ? static_cast<int>(s.neighbors.fluid(i).size() + s.neighbors.solid(i).size()) : -1,
          i >= 0 ? static_cast<double>(s.rho[i] / m.rho0) : 0.0,
          i >= 0 ? static_cast<double>(s.a[i].norm()) : 0.0, pct(0.999), pct(0.9999),
          static_cast<double>(d.max_speed), static_cast<double>(d.dt_particle_position[0]),
          static_cast<double>(d.dt_particle_position[1]),
          static_cast<double>(d.dt_particle_position[2]));
      std::fflush(stdout);
    }
  }
  r.sim_time = s.time;
  r.wall_s = wall;
  r.ns_median = r.ns_min = r.ns_max = 1e9 * wall / (static_cast<double>(r.steps) * r.fluid);
  r.ok = 1;
  return r;
}

// What a case runs: the reference scene, its column with reflecting walls in its own tank or in a
// domain 1000x the tank, or the reference scene on the sparse layout (max_grid_cells = 0).
enum class Variant { kReference, kOwnBox, kHugeDomain, kForcedSparse };

struct Case {
  std::string name;
  int dim;
  double r;
  double ref_ns = 0;  // SPlisHSPlasH's ns per fluid particle-step, 0 = none
  int64_t ref_fluid = 0, ref_solid = 0;
  Variant variant = Variant::kReference;
};

template <int Dim>
Result run_variant(const Case& c, const Options& opt, int threads) {
  sph::Scene s = Dim == 2 ? sph::scenes::benchmark_dam_break_2d(c.r, 0.01)
                          : sph::scenes::benchmark_dam_break_3d(c.r, 0.01);
  sph::CompileOptions copt;
  switch (c.variant) {
    case Variant::kReference:
      break;
    case Variant::kOwnBox:
      s = sph::scenes::in_large_domain(s, 1);
      break;
    case Variant::kHugeDomain:
      s = sph::scenes::in_large_domain(s, 1000);
      break;
    case Variant::kForcedSparse:
      copt.max_grid_cells = 0;
      break;
  }
  if (opt.to_time > 0) return run_to_time<Dim>(s, opt, threads, c.name.c_str());
  return run_scene<Dim>(s, opt, threads, copt);
}

// Runs one case in a forked child and returns its result.
Result run_case(const Case& c, const Options& opt, int threads) {
  int fd[2];
  Result r;
  if (!opt.only.empty() &&
      (opt.exact ? c.name != opt.only : c.name.find(opt.only) == std::string::npos)) {
    r.skipped = 1;
    return r;
  }
  if (pipe(fd) != 0) {
    std::snprintf(r.error, sizeof r.error, "pipe failed");
    return r;
  }
  std::fflush(stdout);
  const pid_t pid = fork();
  if (pid == 0) {
    close(fd[0]);
    Result cr = c.dim == 2 ? run_variant<2>(c, opt, threads) : run_variant<3>(c, opt, threads);
    const char* p = reinterpret_cast<const char*>(&cr);
    size_t left = sizeof cr;
    while (left > 0) {
      const ssize_t w = write(fd[1], p, left);
      if (w <= 0) break;
      p += w;
      left -= static_cast<size_t>(w);
    }
    close(fd[1]);
    _exit(0);
  }
  close(fd[1]);
  char* p = reinterpret_cast<char*>(&r);
  size_t got = 0;
  while (got < sizeof r) {
    const ssize_t n = read(fd[0], p + got, sizeof r - got);
    if (n <= 0) break;
    got += static_cast<size_t>(n);
  }
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (got != sizeof r) {
    r = Result{};
    std::snprintf(r.error, sizeof r.error, "child died (status %d)", status);
  }
  return r;
}

// STREAM-like triad a = b + s c over 3 arrays of 2^24 doubles (128 MiB each), best of 10, in a
// forked child. Bytes counted: 3 x 8 per element (no write-allocate traffic counted).
double triad_gbs(int threads) {
  int fd[2];
  if (pipe(fd) != 0) return 0;
  std::fflush(stdout);
  const pid_t pid = fork();
  if (pid == 0) {
    close(fd[0]);
    const int64_t n = int64_t{1} << 24;
    std::vector<double> a(n), b(n), c(n);
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int64_t i = 0; i < n; ++i) {
      a[i] = 0;
      b[i] = 1;
      c[i] = 2;
    }
    double best = 1e30;
    for (int k = 0; k < 10; ++k) {
      const double s = 0.5 + k;
      const auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel for num_threads(threads) schedule(static)
      for (int64_t i = 0; i < n; ++i) a[i] = b[i] + s * c[i];
      best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    volatile double sink = a[n / 2];
    (void)sink;
    const double gbs = 3.0 * 8.0 * static_cast<double>(n) / best / 1e9;
    (void)!write(fd[1], &gbs, sizeof gbs);
    close(fd[1]);
    _exit(0);
  }
  close(fd[1]);
  double gbs = 0;
  if (read(fd[0], &gbs, sizeof gbs) != sizeof gbs) gbs = 0;
  close(fd[0]);
  waitpid(pid, nullptr, 0);
  return gbs;
}

// r for about n fluid particles: the 2D block is 1.5 m square, the 3D block 1 m cube, spacing 2r.
double r_for(int dim, double n) {
  return dim == 2 ? 1.5 / (2 * std::round(std::sqrt(n))) : 1.0 / (2 * std::round(std::cbrt(n)));
}

std::vector<std::string> g_results;

void print_stage_table_header() {
  std::printf("%-18s %8s %8s %6s %4s %8s %8s %8s %7s %7s %9s %9s %8s\n", "scene", "fluid", "solid",
              "steps", "thr", "ns_med", "ns_min", "ns_max", "ref_ns", "ratio", "ms/step",
              "B/part", "peakMiB");
}

std::string stage_line(const Result& r, char sep) {
  const double t = std::max(1e-12, r.stages.total());
  char buf[400];
  const double v[] = {r.stages.sort,   r.stages.neighbors, r.stages.density,   r.stages.pressure,
                      r.stages.forces, r.stages.time_step, r.stages.integrate, r.stages.monitor};
  std::string s;
  for (double x : v) {
    std::snprintf(buf, sizeof buf, "%8.3f %5.1f%%%c", x, 100 * x / t, sep);
    s += buf;
  }
  return s;
}

// The 1-minute load average and running/total tasks (other jobs on a shared machine inflate the
// multi-threaded timings most: an OpenMP barrier waits for a preempted thread).
std::string load_now() {
  std::ifstream f("/proc/loadavg");
  std::string l1, l5, l15, tasks;
  f >> l1 >> l5 >> l15 >> tasks;
  return l1 + "," + "tasks=" + tasks;
}

void record(const char* section, const Case& c, const Result& r, double base_ns = 0) {
  char buf[1200];
  const double parts = static_cast<double>(r.fluid + r.solid);
  std::snprintf(
      buf, sizeof buf,
      "RESULT "
      "section=%s,scene=%s,dim=%d,r=%.6g,fluid=%lld,solid=%lld,ref_fluid=%lld,ref_solid=%lld,"
      "threads=%d,steps=%d,reps=%d,ns_median=%.2f,ns_min=%.2f,ns_max=%.2f,ref_ns=%.0f,ratio=%.4f,"
      "ratio_to_10k=%.4f,ms_per_step=%.3f,sort_ms=%.4f,neighbors_ms=%.4f,density_ms=%.4f,"
      "pressure_ms=%.4f,forces_ms=%.4f,time_step_ms=%.4f,integrate_ms=%.4f,monitor_ms=%.4f,rss_"
      "peak_mib=%.1f,rss_delta_mib=%.1f,"
      "bytes_per_particle=%.1f,compile_s=%.2f,pairs_per_particle=%.1f,grid_cells=%.4g,sparse=%d,"
      "estimate_mib=%.2f,load1=%s",
      section, c.name.c_str(), c.dim, c.r, static_cast<long long>(r.fluid),
      static_cast<long long>(r.solid), static_cast<long long>(c.ref_fluid),
      static_cast<long long>(c.ref_solid), r.threads, r.steps, r.reps, r.ns_median, r.ns_min,
      r.ns_max, c.ref_ns, c.ref_ns > 0 ? r.ns_median / c.ref_ns : 0.0,
      base_ns > 0 ? r.ns_median / base_ns : 0.0, r.ms_per_step, r.stages.sort, r.stages.neighbors,
      r.stages.density, r.stages.pressure, r.stages.forces, r.stages.time_step, r.stages.integrate,
      r.stages.monitor, r.rss_peak_bytes / 1048576.0, r.rss_delta_bytes / 1048576.0,
      parts > 0 ? r.rss_delta_bytes / parts : 0.0, r.compile_s, r.pairs_per_particle, r.grid_cells,
      r.sparse, r.estimate_bytes / 1048576.0, load_now().c_str());
  g_results.push_back(buf);
}

}  // namespace

int main(int argc, char** argv) {
  if (const std::string cpu = sph::missing_cpu_features(); !cpu.empty()) {
    std::fprintf(stderr, "sph_bench: %s\n", cpu.c_str());
    return 1;
  }
  Options opt;
  opt.threads = static_cast<int>(std::thread::hardware_concurrency());
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> int {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return std::atoi(argv[++i]);
    };
    if (a == "--quick") opt.quick = true;
    else if (a == "--threads") opt.threads = next();
    else if (a == "--reps") opt.reps = next();
    else if (a == "--steps") opt.steps = next();
    else if (a == "--bandwidth") opt.bandwidth_only = true;
    else if (a == "--only" && i + 1 < argc) opt.only = argv[++i];
    else if (a == "--no-stream") opt.stream = false;
    else if (a == "--to-time" && i + 1 < argc)
      opt.to_time = std::atof(argv[++i]);
    else if (a == "--trace")
      opt.trace = next();
    else if (a == "--exact")
      opt.exact = true;
    else {
      std::fprintf(stderr,
                   "usage: sph_bench [--quick] [--threads N] [--reps K] [--steps S] [--bandwidth] "
                   "[--only NAME_PART [--exact]] [--no-stream] [--to-time T [--trace N]]\n");
      return 2;
    }
  }
  if (opt.threads < 1) opt.threads = 1;
  const auto t_start = std::chrono::steady_clock::now();
  std::printf("sph_bench: %s mode, %d threads, reps %s, steps %s, Real = %s, CPU features %s\n",
              opt.quick ? "quick" : "full", opt.threads,
              opt.reps > 0 ? std::to_string(opt.reps).c_str() : "auto",
              opt.steps > 0 ? std::to_string(opt.steps).c_str() : "auto",
              sizeof(sph::Real) == 8 ? "double" : "float", sph::build_cpu_features().c_str());
  auto loadavg = [] {
    std::ifstream f("/proc/loadavg");
    std::string l;
    std::getline(f, l);
    return l;
  };
  std::printf("load average at start: %s\n", loadavg().c_str());
  std::printf("scenes: SPlisHSPlasH WCSPH comparison set-up, nu = 0.01; warm-up 20 steps; each "
              "scene in a fresh child process\n");

  if (opt.bandwidth_only) {
    const double g1 = triad_gbs(1), gn = triad_gbs(opt.threads);
    std::printf("\n== bandwidth (triad a = b + s*c, 3 x 128 MiB, best of 10, 24 B/element) ==\n");
    std::printf("%-8s %10s\n", "threads", "GB/s");
    std::printf("%-8d %10.2f\n%-8d %10.2f\n", 1, g1, opt.threads, gn);
    std::printf("RESULT section=bandwidth,threads=1,triad_gbs=%.2f\n", g1);
    std::printf("RESULT section=bandwidth,threads=%d,triad_gbs=%.2f\n", opt.threads, gn);
    return 0;
  }

  // 1. Reference scenes (the table: SPlisHSPlasH 2.16, 2 threads, single precision).
  const std::vector<Case> refs = {
      {"ref_2d_r0.0025", 2, 0.0025, 580, 89401, 3664},
      {"ref_2d_r0.005", 2, 0.005, 425, 22201, 1832},
      {"ref_3d_r0.0125", 3, 0.0125, 1410, 59319, 177095},
      {"ref_3d_r0.01", 3, 0.01, 1280, 117649, 276678},
  };
  if (opt.to_time > 0) {  // time to solution only
    std::printf(
        "\n== time to solution: wall seconds of stepping from t = 0 to %g s (compilation "
        "not counted) ==\n",
        opt.to_time);
    std::vector<std::pair<Case, Result>> done;
    for (const Case& c : refs) {
      const Result r = run_case(c, opt, opt.threads);
      if (r.skipped) continue;
      if (!r.ok) {
        std::printf("%-18s FAILED: %s\n", c.name.c_str(), r.error);
        continue;
      }
      done.emplace_back(c, r);
    }
    std::printf("%-18s %8s %8s %4s %9s %8s %10s %10s %10s %10s %9s   %s\n", "scene", "fluid",
                "solid", "thr", "sim_s", "steps", "wall_s", "ns/pstep", "dt_first", "dt_last",
                "dt_min", "steps by reason");
    for (const auto& [c, r] : done) {
      std::string reasons;
      for (int k = 0; k < 6; ++k) {
        if (r.reason_steps[k] == 0) continue;
        reasons +=
            std::string(sph::kDtReasonNames[k]) + "=" + std::to_string(r.reason_steps[k]) + " ";
      }
      std::printf("%-18s %8lld %8lld %4d %9.4f %8d %10.2f %10.1f %10.3e %10.3e %9.3e   %s\n",
                  c.name.c_str(), static_cast<long long>(r.fluid), static_cast<long long>(r.solid),
                  r.threads, r.sim_time, r.steps, r.wall_s, r.ns_median, r.dt_first, r.dt_last,
                  r.dt_min, reasons.c_str());
      std::printf(
          "RESULT section=to_time,scene=%s,threads=%d,fluid=%lld,sim_s=%.5f,steps=%d,"
          "wall_s=%.3f,ns_per_particle_step=%.2f,dt_first=%.4e,dt_last=%.4e,dt_min=%.4e,"
          "load1=%s\n",
          c.name.c_str(), r.threads, static_cast<long long>(r.fluid), r.sim_time, r.steps, r.wall_s,
          r.ns_median, r.dt_first, r.dt_last, r.dt_min, load_now().c_str());
    }
    return done.empty() ? 1 : 0;
  }
  std::vector<Result> ref_results;
  for (const Case& c : refs) {
    ref_results.push_back(run_case(c, opt, opt.threads));
    if (ref_results.back().skipped) continue;
    if (!ref_results.back().ok) std::fprintf(stderr, "%s: %s\n", c.name.c_str(), ref_results.back().error);
    else record("reference", c, ref_results.back());
  }
  std::printf("\n== reference scenes (ns = ns per fluid particle-step; ratio = ours / SPlisHSPlasH; "
              "B/part = RSS delta / (fluid+solid)) ==\n");
  print_stage_table_header();
  for (size_t i = 0; i < refs.size(); ++i) {
    const Result& r = ref_results[i];
    if (r.skipped) continue;
    if (!r.ok) {
      std::printf("%-18s FAILED: %s\n", refs[i].name.c_str(), r.error);
      continue;
    }
    std::printf("%-18s %8lld %8lld %6d %4d %8.1f %8.1f %8.1f %7.0f %7.3f %9.3f %9.0f %8.1f\n",
                refs[i].name.c_str(), static_cast<long long>(r.fluid), static_cast<long long>(r.solid),
                r.steps * r.reps, r.threads, r.ns_median, r.ns_min, r.ns_max, refs[i].ref_ns,
                r.ns_median / refs[i].ref_ns, r.ms_per_step,
                r.rss_delta_bytes / static_cast<double>(r.fluid + r.solid),
                r.rss_peak_bytes / 1048576.0);
  }
  std::printf("\n%-18s %8s %8s %9s %9s %10s\n", "scene", "fluid", "solid", "SPH_fluid", "SPH_solid",
              "pairs/part");
  for (size_t i = 0; i < refs.size(); ++i) {
    if (ref_results[i].skipped) continue;
    std::printf("%-18s %8lld %8lld %9lld %9lld %10.1f\n", refs[i].name.c_str(),
                static_cast<long long>(ref_results[i].fluid), static_cast<long long>(ref_results[i].solid),
                static_cast<long long>(refs[i].ref_fluid), static_cast<long long>(refs[i].ref_solid),
                ref_results[i].pairs_per_particle);
  }
  std::printf("\n== stages (ms per step and share of the staged time) ==\n");
  std::printf("%-18s %15s %15s %15s %15s %15s %15s %15s %15s\n", "scene", "sort", "neighbors",
              "density", "pressure", "forces", "time_step", "integrate", "monitor");
  for (size_t i = 0; i < refs.size(); ++i) {
    if (!ref_results[i].ok) continue;
    std::printf("%-18s %s\n", refs[i].name.c_str(), stage_line(ref_results[i], ' ').c_str());
  }
  std::fflush(stdout);

  // 1b. Cycles per pair: a stage's wall time x the clock x the threads, over the pairs it
  // evaluates (the neighbour-list entries, fluid and solid, self included) or, for the list
  // build, the candidates it tests. The clock: /proc/cpuinfo's "cpu MHz" of the first core (the
  // nominal rate; a boosting core runs faster, so these are cycles at that rate), with the TSC
  // rate measured over 200 ms beside it.
  {
    double mhz = 0;
    {
      std::ifstream f("/proc/cpuinfo");
      std::string line;
      while (std::getline(f, line)) {
        if (line.rfind("cpu MHz", 0) == 0) {
          mhz = std::atof(line.substr(line.find(':') + 1).c_str());
          break;
        }
      }
    }
    const auto t0 = std::chrono::steady_clock::now();
    const uint64_t c0 = __rdtsc();
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const uint64_t c1 = __rdtsc();
    const double tsc_ghz =
        static_cast<double>(c1 - c0) /
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 1e9;
    const double ghz = mhz > 0 ? mhz / 1e3 : tsc_ghz;
    std::printf(
        "\n== cycles per pair (%.3f GHz from /proc/cpuinfo, TSC %.3f GHz; x %d threads; "
        "pairs = list entries incl. self; cand = particles in the cells tested) ==\n",
        ghz, tsc_ghz, opt.threads);
    std::printf("%-18s %6s %10s %10s %12s %12s %12s %14s %14s\n", "scene", "cpu%", "pairs/part",
                "cand/part", "density", "forces", "neighbors", "neighb/cand", "time_step/part");
    for (size_t i = 0; i < refs.size(); ++i) {
      const Result& r = ref_results[i];
      if (!r.ok) continue;
      const double pairs = r.pairs_per_particle * static_cast<double>(r.fluid);
      const double cand = r.candidates_per_particle * static_cast<double>(r.fluid);
      // Cycles per ms of stage wall time, all threads, scaled by the share of that time the
      // threads were on a CPU (a loaded machine preempts them; spinning at a barrier counts as
      // on a CPU, so with several threads the figures include the waits).
      const double cyc = ghz * 1e6 * r.threads * (r.cpu_share > 0 ? r.cpu_share : 1.0);
      auto per = [&](double ms, double n) { return n > 0 ? ms * cyc / n : 0.0; };
      std::printf(
          "%-18s %6.1f %10.1f %10.1f %12.1f %12.1f %12.1f %14.2f %14.1f\n", refs[i].name.c_str(),
          100 * r.cpu_share, r.pairs_per_particle, r.candidates_per_particle,
          per(r.stages.density, pairs), per(r.stages.forces, pairs), per(r.stages.neighbors, pairs),
          per(r.stages.neighbors, cand), per(r.stages.time_step, static_cast<double>(r.fluid)));
      char buf[400];
      std::snprintf(
          buf, sizeof buf,
          "RESULT section=cycles,scene=%s,ghz=%.3f,tsc_ghz=%.3f,threads=%d,cpu_share=%.3f,"
          "pairs_per_particle=%.2f,candidates_per_particle=%.2f,density_cpp=%.2f,"
          "forces_cpp=%.2f,neighbors_cpp=%.2f,neighbors_cpc=%.3f,time_step_cpp=%.2f",
          refs[i].name.c_str(), ghz, tsc_ghz, r.threads, r.cpu_share, r.pairs_per_particle,
          r.candidates_per_particle, per(r.stages.density, pairs), per(r.stages.forces, pairs),
          per(r.stages.neighbors, pairs), per(r.stages.neighbors, cand),
          per(r.stages.time_step, static_cast<double>(r.fluid)));
      g_results.push_back(buf);
    }
    std::fflush(stdout);
  }

  // 2. Scaling series.
  std::vector<double> sizes2 = {1e4, 3e4, 1e5, 3e5, 1e6};
  std::vector<double> sizes3 = {1e4, 5e4, 1e5, 2.5e5, 5e5};
  if (opt.quick) {
    sizes2.resize(3);
    sizes3 = {1e4, 5e4, 1e5};
  }
  std::printf("\n== scaling series (%d threads; ratio = ns / ns at ~10k of the same dimension) ==\n",
              opt.threads);
  std::printf("%-18s %8s %8s %6s %8s %8s %8s %7s %9s %9s\n", "scene", "fluid", "solid", "steps",
              "ns_med", "ns_min", "ns_max", "ratio", "ms/step", "B/part");
  for (int dim : {2, 3}) {
    double base = 0;
    for (double n : dim == 2 ? sizes2 : sizes3) {
      char name[64];
      std::snprintf(name, sizeof name, "scale_%dd_%gk", dim, n / 1000);
      const Case c{name, dim, r_for(dim, n)};
      const Result r = run_case(c, opt, opt.threads);
      if (r.skipped) continue;
      if (!r.ok) {
        std::printf("%-18s FAILED: %s\n", name, r.error);
        continue;
      }
      if (base == 0) base = r.ns_median;
      record("scaling", c, r, base);
      std::printf("%-18s %8lld %8lld %6d %8.1f %8.1f %8.1f %7.3f %9.3f %9.0f\n", name,
                  static_cast<long long>(r.fluid), static_cast<long long>(r.solid), r.steps * r.reps,
                  r.ns_median, r.ns_min, r.ns_max, r.ns_median / base, r.ms_per_step,
                  r.rss_delta_bytes / static_cast<double>(r.fluid + r.solid));
      std::fflush(stdout);
    }
  }

  // 3. Thread series: 1 vs N on the two ~100k reference scenes (N from section 1).
  std::printf("\n== thread series (1 vs %d threads; the %d-thread numbers are section 1's) ==\n",
              opt.threads, opt.threads);
  std::printf("%-18s %8s %10s %10s %8s %10s\n", "scene", "fluid", "ns_1thr", "ns_Nthr", "speedup",
              "efficiency");
  for (size_t i : {size_t{0}, size_t{3}}) {
    if (!ref_results[i].ok) continue;
    Case c = refs[i];
    const Result r1 = run_case(c, opt, 1);
    if (r1.skipped) continue;
    if (!r1.ok) {
      std::printf("%-18s FAILED: %s\n", c.name.c_str(), r1.error);
      continue;
    }
    record("threads", c, r1);
    const double sp = r1.ns_median / ref_results[i].ns_median;
    std::printf("%-18s %8lld %10.1f %10.1f %8.2f %9.0f%%\n", c.name.c_str(),
                static_cast<long long>(r1.fluid), r1.ns_median, ref_results[i].ns_median, sp,
                100 * sp / opt.threads);
    char buf[200];
    std::snprintf(buf, sizeof buf, "RESULT section=speedup,scene=%s,threads=%d,speedup=%.3f",
                  c.name.c_str(), opt.threads, sp);
    g_results.push_back(buf);
    std::fflush(stdout);
  }

  // 3b. Sparse domains.
  const std::vector<Case> sparse_cases = {
      {"drop_2d_box", 2, 0.005, 0, 0, 0, Variant::kOwnBox},
      {"drop_2d_1000x", 2, 0.005, 0, 0, 0, Variant::kHugeDomain},
      {"ref_2d_r0.005_sparse", 2, 0.005, 0, 0, 0, Variant::kForcedSparse},
      {"drop_3d_box", 3, 0.0125, 0, 0, 0, Variant::kOwnBox},
      {"drop_3d_1000x", 3, 0.0125, 0, 0, 0, Variant::kHugeDomain},
      {"ref_3d_r0.0125_sparse", 3, 0.0125, 0, 0, 0, Variant::kForcedSparse},
  };
  bool sparse_header = false;
  for (const Case& c : sparse_cases) {
    const Result r = run_case(c, opt, opt.threads);
    if (r.skipped) continue;
    if (!sparse_header) {
      std::printf(
          "\n== sparse domains (%d threads; box = the column with reflecting walls in its "
          "own tank, 1000x = in a domain 1000x the tank, _sparse = the reference scene on "
          "the sparse layout; est = the memory estimate) ==\n",
          opt.threads);
      std::printf("%-22s %8s %8s %9s %6s %6s %8s %8s %8s %9s %8s %8s %8s\n", "scene", "fluid",
                  "solid", "cells", "layout", "steps", "ns_med", "ns_min", "ns_max", "ms/step",
                  "estMiB", "B/part", "peakMiB");
      sparse_header = true;
    }
    if (!r.ok) {
      std::printf("%-22s FAILED: %s\n", c.name.c_str(), r.error);
      continue;
    }
    record("sparse", c, r);
    std::printf("%-22s %8lld %8lld %9.3g %6s %6d %8.1f %8.1f %8.1f %9.3f %8.2f %8.0f %8.1f\n",
                c.name.c_str(), static_cast<long long>(r.fluid), static_cast<long long>(r.solid),
                r.grid_cells, r.sparse ? "sparse" : "dense", r.steps * r.reps, r.ns_median,
                r.ns_min, r.ns_max, r.ms_per_step, r.estimate_bytes / 1048576.0,
                r.rss_delta_bytes / static_cast<double>(r.fluid + r.solid),
                r.rss_peak_bytes / 1048576.0);
    std::fflush(stdout);
  }

  // 4. Bandwidth (full run only; --bandwidth alone runs just this).
  if (!opt.quick) {
    const double g1 = triad_gbs(1), gn = triad_gbs(opt.threads);
    std::printf("\n== bandwidth (triad a = b + s*c, 3 x 128 MiB, best of 10, 24 B/element) ==\n");
    std::printf("%-8s %10s\n", "threads", "GB/s");
    std::printf("%-8d %10.2f\n%-8d %10.2f\n", 1, g1, opt.threads, gn);
    char buf[200];
    std::snprintf(buf, sizeof buf, "RESULT section=bandwidth,threads=1,triad_gbs=%.2f", g1);
    g_results.push_back(buf);
    std::snprintf(buf, sizeof buf, "RESULT section=bandwidth,threads=%d,triad_gbs=%.2f", opt.threads, gn);
    g_results.push_back(buf);
  }

  // 5. Streaming through the real sphd (sph_stream_bench next to this program): frames per
  // second, the overhead of streaming a frame every 10 steps against stepping alone, and the
  // StepSession round trip. Skipped with --only or --no-stream.
  if (opt.stream && opt.only.empty()) {
    std::string dir = "/proc/self/exe";
    char buf[4096];
    const ssize_t len = readlink("/proc/self/exe", buf, sizeof buf - 1);
    dir = len > 0 ? std::string(buf, static_cast<size_t>(len)) : std::string(argv[0]);
    dir = dir.substr(0, dir.find_last_of('/') + 1);
    const std::string cmd = dir + "sph_stream_bench" + (opt.quick ? " --quick" : "") + " 2>&1";
    std::printf("\n== streaming (%s) ==\n", cmd.c_str());
    std::fflush(stdout);
    if (FILE* f = popen(cmd.c_str(), "r")) {
      char line[1024];
      while (std::fgets(line, sizeof line, f) != nullptr) {
        std::fputs(line, stdout);
        std::string l(line);
        const size_t k = l.rfind("overhead");
        if (l.rfind("overhead", 0) == 0 && k != std::string::npos && k > 0) {
          const size_t parts = l.find("particles");
          long long n = parts != std::string::npos ? std::atoll(l.c_str() + parts + 9) : 0;
          char rb[200];
          std::snprintf(rb, sizeof rb, "RESULT section=streaming,particles=%lld,overhead_pct=%.2f", n,
                        std::atof(l.c_str() + k + 8));
          g_results.push_back(rb);
        }
        if (l.rfind("round trip", 0) == 0) {
          const size_t med = l.find("median");
          char rb[200];
          std::snprintf(rb, sizeof rb, "RESULT section=round_trip,median_us=%.0f",
                        med != std::string::npos ? std::atof(l.c_str() + med + 6) : 0.0);
          g_results.push_back(rb);
        }
      }
      const int rc = pclose(f);
      if (rc != 0) std::printf("sph_stream_bench exited with status %d\n", rc);
    } else {
      std::printf("could not run %s\n", cmd.c_str());
    }
  }

  std::printf("\n== machine-readable ==\n");
  for (const std::string& s : g_results) std::printf("%s\n", s.c_str());
  std::printf("load average at end: %s\n", loadavg().c_str());
  std::printf("RESULT section=total,wall_s=%.1f\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
  return 0;
}
