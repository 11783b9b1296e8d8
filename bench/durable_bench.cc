// What keeping sessions on disk (sphd --state_dir) costs a session's stepping, against the real
// sphd over loopback.
//
//   build/bin/sph_durable_bench [--quick] [--particles N] [--rounds R] [--round-seconds S]
//                               [--threads T] [--short-interval S]
//
// Three servers, each with one 2D dam-break session of about N fluid particles (100 000) and a
// core budget of T threads per session (1: no OpenMP waits, whose spinning would blur the CPU
// times on a loaded machine):
//   memory   no --state_dir;
//   default  --state_dir with the default interval (--checkpoint_every 300);
//   short    --state_dir with --checkpoint_every S (2 s), a write every S seconds of stepping.
// Each round steps each session by the same number of steps (about --round-seconds of wall time)
// in turn, the order rotating from round to round, so the machine's drift falls on all three
// alike; the servers not being stepped are idle. Each round's overhead is a paired ratio,
// default / memory - 1 and short / memory - 1, of the call's wall time and of the server
// process's CPU time during it (/proc/PID/stat).
//
// A round is much shorter than 300 s, so the default-interval server writes nothing while it is
// timed (its file stays at step 0, which the RESULT line shows): its overhead is the per-step
// bookkeeping (a flag and a step count read per step). One write every 300 s adds its stall, the
// short server's write time (Durability.saved_write_seconds: checkpoint, write, fsyncs, rename),
// over 300 s. The estimate for the default interval is the sum of the two.
//
// Prints the per-round overheads (median, quartiles, min and max) by wall and CPU time, the
// short server's writes, the estimate, and one line "RESULT durable ..." with the figures.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "server/convert/convert.h"
#include "server/scenes/example_scenes.h"
#include "tests/integration/sphd_process.h"

namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;
constexpr double kDefaultInterval = 300;  // sphd's --checkpoint_every default, s

struct Options {
  bool quick = false;
  int64_t particles = 100'000;
  int rounds = 12;
  double round_seconds = 3;
  int threads = 1;
  double short_interval = 2;
};

// Thrown on any failure: main() prints it and exits 1 after the servers are stopped.
struct Failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};
[[noreturn]] void die(const std::string& what) { throw Failure(what); }

struct Arm {
  std::string label;
  std::unique_ptr<sph::testing::SphdProcess> sphd;
  std::unique_ptr<sph::v1::SimulationService::Stub> stub;
  std::string session;
  std::vector<double> seconds;      // per round: wall time of the StepSession call
  std::vector<double> cpu_seconds;  // and the server's CPU time meanwhile
};

std::string create(Arm* arm, const sph::v1::Scene& scene) {
  grpc::ClientContext c;
  sph::v1::CreateSessionRequest req;
  *req.mutable_scene() = scene;
  sph::v1::CreateSessionResponse resp;
  const grpc::Status st = arm->stub->CreateSession(&c, req, &resp);
  if (!st.ok()) die(arm->label + ": create: " + st.error_message());
  return resp.session().name();
}

// Steps the arm's session by `steps`; the call's wall time, s.
double step(Arm* arm, int64_t steps) {
  grpc::ClientContext c;
  sph::v1::StepSessionRequest req;
  req.set_name(arm->session);
  req.set_steps(steps);
  sph::v1::StepSessionResponse resp;
  const auto t0 = Clock::now();
  const grpc::Status st = arm->stub->StepSession(&c, req, &resp);
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!st.ok()) die(arm->label + ": step: " + st.error_message());
  if (resp.steps_taken() != steps) die(arm->label + ": fewer steps than asked (diverged?)");
  return s;
}

sph::v1::Session get(Arm* arm) {
  grpc::ClientContext c;
  sph::v1::GetSessionRequest req;
  req.set_name(arm->session);
  sph::v1::GetSessionResponse resp;
  if (!arm->stub->GetSession(&c, req, &resp).ok()) die(arm->label + ": get failed");
  return resp.session();
}

// CPU time (user + system, all threads, those ended included) of process `pid` so far, s.
double cpu_seconds(int pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(f)), {});
  const size_t close = text.rfind(')');  // the command name may hold spaces
  if (close == std::string::npos) die("cannot read /proc/" + std::to_string(pid) + "/stat");
  std::istringstream rest(text.substr(close + 2));
  std::string field;
  double ticks = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14 || i == 15) ticks += std::stod(field);  // utime, stime
  }
  return ticks / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

// The q-quantile (0..1) of `v`, linear between ranks.
double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(at));
  const size_t hi = std::min(v.size() - 1, lo + 1);
  return v[lo] + (at - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

void print_overhead(const char* what, const std::vector<double>& pct) {
  std::printf(
      "%-34s median %+6.2f %%   quartiles %+6.2f .. %+6.2f %%   min %+6.2f  max %+6.2f %%\n", what,
      quantile(pct, 0.5), quantile(pct, 0.25), quantile(pct, 0.75), quantile(pct, 0),
      quantile(pct, 1));
}

}  // namespace

int run(int argc, char** argv);

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const Failure& f) {
    std::fprintf(stderr, "sph_durable_bench: %s\n", f.what());
    return 1;
  }
}

int run(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) die(a + ": needs a value");
      return argv[++i];
    };
    if (a == "--quick") {
      o.quick = true;
      o.particles = 5000;
      o.rounds = 3;
      o.round_seconds = 0.5;
      o.short_interval = 0.3;
    } else if (a == "--particles") {
      o.particles = std::atoll(value().c_str());
    } else if (a == "--rounds") {
      o.rounds = std::atoi(value().c_str());
    } else if (a == "--round-seconds") {
      o.round_seconds = std::atof(value().c_str());
    } else if (a == "--threads") {
      o.threads = std::atoi(value().c_str());
    } else if (a == "--short-interval") {
      o.short_interval = std::atof(value().c_str());
    } else {
      die("unknown flag " + a +
          " (flags: --quick --particles N --rounds R --round-seconds S --threads T "
          "--short-interval S)");
    }
  }
  if (o.particles < 100 || o.rounds < 1 || o.round_seconds <= 0 || o.threads < 1 ||
      o.short_interval <= 0) {
    die("--particles >= 100, --rounds >= 1, --round-seconds > 0, --threads >= 1, "
        "--short-interval > 0");
  }

  sph::scenes::DamBreakOptions d;
  d.spacing = std::sqrt(2.0 / static_cast<double>(o.particles));  // a 1 x 2 m column
  const sph::v1::Scene scene = sph::convert::scene_to_proto(sph::scenes::dam_break_2d(d));

  const fs::path state =
      fs::temp_directory_path() / ("sph-durable-bench-" + std::to_string(getpid()));
  fs::remove_all(state);
  fs::create_directories(state);
  // Removed last, after the servers (declared below) have stopped.
  struct Cleanup {
    fs::path dir;
    ~Cleanup() {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  } cleanup{state};
  const std::vector<std::string> common = {"--threads_per_session", std::to_string(o.threads),
                                           "--core_budget", std::to_string(o.threads)};
  std::vector<Arm> arms(3);
  arms[0].label = "memory";
  arms[1].label = "default";
  arms[2].label = "short";
  const std::vector<std::vector<std::string>> extra = {
      {},
      {"--state_dir", (state / "default").string()},
      {"--state_dir", (state / "short").string(), "--checkpoint_every",
       std::to_string(o.short_interval)}};
  for (size_t k = 0; k < arms.size(); ++k) {
    std::vector<std::string> args = common;
    args.insert(args.end(), extra[k].begin(), extra[k].end());
    arms[k].sphd = std::make_unique<sph::testing::SphdProcess>(args);
    if (!arms[k].sphd->started())
      die(arms[k].label + ": sphd did not start: " + arms[k].sphd->log());
    arms[k].stub = arms[k].sphd->stub();
    arms[k].session = create(&arms[k], scene);
  }
  // The state-directory servers' first write (at creation, within 0.2 s) before any step.
  for (size_t k = 1; k < arms.size(); ++k) {
    const auto give_up = Clock::now() + std::chrono::seconds(30);
    while (get(&arms[k]).durability().saved_step() < 0) {
      if (Clock::now() > give_up) die(arms[k].label + ": the session was never written");
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  const sph::v1::Session described = get(&arms[1]);
  const int64_t fluid = described.facts().num_fluid();

  // One untimed round of a few steps each (the first write of the state-directory sessions,
  // caches, the OpenMP pools), then the steps per round from a calibration on the memory server.
  const int64_t probe_steps = o.quick ? 5 : 20;
  for (Arm& a : arms) step(&a, probe_steps);
  const double per_step = step(&arms[0], probe_steps) / static_cast<double>(probe_steps);
  const int64_t steps = std::max<int64_t>(5, std::llround(o.round_seconds / per_step));
  std::printf(
      "durable bench: 2D dam break, %ld fluid particles, %d threads (core budget %d), %d rounds "
      "of %ld steps (%.2f s), short interval %.2f s\n",
      static_cast<long>(fluid), o.threads, o.threads, o.rounds, static_cast<long>(steps),
      per_step * static_cast<double>(steps), o.short_interval);
  std::fflush(stdout);

  for (int r = 0; r < o.rounds; ++r) {
    for (size_t k = 0; k < arms.size(); ++k) {
      Arm& a = arms[(k + static_cast<size_t>(r)) % arms.size()];
      const double cpu0 = cpu_seconds(a.sphd->pid());
      a.seconds.push_back(step(&a, steps));
      a.cpu_seconds.push_back(cpu_seconds(a.sphd->pid()) - cpu0);
    }
  }

  std::vector<double> default_pct, short_pct, default_cpu_pct, short_cpu_pct;
  for (int r = 0; r < o.rounds; ++r) {
    default_pct.push_back(100 * (arms[1].seconds[r] / arms[0].seconds[r] - 1));
    short_pct.push_back(100 * (arms[2].seconds[r] / arms[0].seconds[r] - 1));
    default_cpu_pct.push_back(100 * (arms[1].cpu_seconds[r] / arms[0].cpu_seconds[r] - 1));
    short_cpu_pct.push_back(100 * (arms[2].cpu_seconds[r] / arms[0].cpu_seconds[r] - 1));
  }
  double short_stepping = 0;
  for (double s : arms[2].seconds) short_stepping += s;
  const sph::v1::Durability dur = get(&arms[2]).durability();
  const sph::v1::Durability dflt = get(&arms[1]).durability();
  for (const Arm& a : arms) {
    std::printf(
        "%-8s round wall time: median %.3f s, min %.3f, max %.3f; server CPU time: median %.3f "
        "s, min %.3f, max %.3f\n",
        a.label.c_str(), quantile(a.seconds, 0.5), quantile(a.seconds, 0), quantile(a.seconds, 1),
        quantile(a.cpu_seconds, 0.5), quantile(a.cpu_seconds, 0), quantile(a.cpu_seconds, 1));
  }
  print_overhead("default interval (300 s), wall", default_pct);
  print_overhead("default interval (300 s), CPU", default_cpu_pct);
  char label[64];
  std::snprintf(label, sizeof label, "short interval (%.2g s), wall", o.short_interval);
  print_overhead(label, short_pct);
  std::snprintf(label, sizeof label, "short interval (%.2g s), CPU", o.short_interval);
  print_overhead(label, short_cpu_pct);
  const double writes = short_stepping / o.short_interval;
  std::printf(
      "short interval: about %.0f writes in %.1f s of stepping; the last took %.1f ms for %ld "
      "bytes\n",
      writes, short_stepping, 1e3 * dur.saved_write_seconds(),
      static_cast<long>(dur.saved_bytes()));
  // The default interval's overhead: the per-step bookkeeping, measured as the default server's
  // CPU time over the memory server's (wall time on a shared machine is too noisy for it), plus
  // one write's stall every 300 s: the short server's median wall time per write (the write
  // time the server reports) over 300 s.
  const double bookkeeping = quantile(default_cpu_pct, 0.5);
  const double write_share = 100 * dur.saved_write_seconds() / kDefaultInterval;
  const double short_cpu_per_write = quantile(short_cpu_pct, 0.5) / 100 *
                                     quantile(arms[0].cpu_seconds, 0.5) /
                                     std::max(1.0, writes / static_cast<double>(o.rounds));
  std::printf(
      "default interval, estimated: bookkeeping %+.2f %% (CPU, measured) + one write every %.0f "
      "s %.3f %% (%.1f ms each) = %+.2f %%; the short server's extra CPU time per write: %.1f ms\n",
      bookkeeping, kDefaultInterval, write_share, 1e3 * dur.saved_write_seconds(),
      bookkeeping + write_share, 1e3 * short_cpu_per_write);
  std::printf(
      "RESULT durable particles=%ld threads=%d rounds=%d steps=%ld default_pct_median=%.3f "
      "default_pct_q1=%.3f default_pct_q3=%.3f default_cpu_pct_median=%.3f "
      "default_cpu_pct_q1=%.3f default_cpu_pct_q3=%.3f short_pct_median=%.3f "
      "short_cpu_pct_median=%.3f write_ms=%.2f file_bytes=%ld default_estimate_pct=%.3f "
      "default_saved_step=%ld\n",
      static_cast<long>(fluid), o.threads, o.rounds, static_cast<long>(steps),
      quantile(default_pct, 0.5), quantile(default_pct, 0.25), quantile(default_pct, 0.75),
      quantile(default_cpu_pct, 0.5), quantile(default_cpu_pct, 0.25),
      quantile(default_cpu_pct, 0.75), quantile(short_pct, 0.5), quantile(short_cpu_pct, 0.5),
      1e3 * dur.saved_write_seconds(), static_cast<long>(dur.saved_bytes()),
      bookkeeping + write_share, static_cast<long>(dflt.saved_step()));
  for (Arm& a : arms) a.sphd->stop();
  return 0;
}
