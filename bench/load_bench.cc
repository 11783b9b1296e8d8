// Load and faults against the real sphd over loopback, for a fixed time, with figures.
//
//   build/bin/sph_load_bench [--quick] [--sessions N] [--viewers V] [--seconds S]
//
// Load: N sessions at the server's --max_sessions limit (two more creates must get
// RESOURCE_EXHAUSTED, the only errors allowed), each with one driver thread (a lossless stream
// of frames, then a burst of StepSession, GetSession and GetFrame calls, round and round) and V
// watchers (alternately latest-only and lossless, re-opened until the time is up). Meanwhile
// faults: a client process SIGKILLed in the middle of a stream (every second), a viewer that
// stops reading, calls with a deadline shorter than their step, cancelled streams, calls
// without the bearer token and with a wrong one, and an oversized request. At the end, SIGTERM
// while everything is still running: the server must exit 0 within its shutdown bound and
// every client thread must return.
//
// Prints: RPC latency p50 / p99 per call, frames delivered and dropped (latest-only watchers'
// frames_missed), errors by status code, and the server's RSS over time; exits 1 when an error
// other than the intended ones appears, a client thread hangs, the RSS keeps growing (the last
// quarter's peak more than 10 % + 8 MiB over the third quarter's), or sphd exits non-zero.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "client/frame_decoder.h"
#include "server/scenes/example_scenes.h"
#include "server/convert/convert.h"
#include "tests/integration/sphd_process.h"

namespace {

using Clock = std::chrono::steady_clock;
using sph::v1::SimulationService;
constexpr const char* kToken = "load-bench-token";

struct Options {
  bool quick = false;
  int sessions = 0, viewers = 0;
  double seconds = 0;
};

// Shared tallies.
struct Tally {
  std::mutex mu;
  std::map<std::string, std::vector<double>> latency_ms;  // per call
  std::map<std::string, int64_t> codes;                  // "call:CODE" -> count
  std::atomic<int64_t> frames{0}, missed{0}, driver_frames{0};
  std::atomic<bool> terminating{false};  // SIGTERM sent: calls from now on are the shutdown's
  void latency(const std::string& call, double ms) {
    std::lock_guard<std::mutex> l(mu);
    latency_ms[call].push_back(ms);
  }
  void code(const std::string& call, grpc::StatusCode c) {
    std::lock_guard<std::mutex> l(mu);
    ++codes[(terminating ? "after SIGTERM " : "") + call + ":" + std::to_string(static_cast<int>(c))];
  }
};

const char* code_name(int c) {
  static const char* names[] = {"OK",
                                "CANCELLED",
                                "UNKNOWN",
                                "INVALID_ARGUMENT",
                                "DEADLINE_EXCEEDED",
                                "NOT_FOUND",
                                "ALREADY_EXISTS",
                                "PERMISSION_DENIED",
                                "RESOURCE_EXHAUSTED",
                                "FAILED_PRECONDITION",
                                "ABORTED",
                                "OUT_OF_RANGE",
                                "UNIMPLEMENTED",
                                "INTERNAL",
                                "UNAVAILABLE",
                                "DATA_LOSS",
                                "UNAUTHENTICATED"};
  return c >= 0 && c <= 16 ? names[c] : "?";
}

void authorize(grpc::ClientContext* ctx) { ctx->AddMetadata("authorization", std::string("Bearer ") + kToken); }

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

sph::v1::Scene small_scene(double spacing) {
  sph::scenes::DamBreakOptions o;
  o.spacing = spacing;
  o.walls = sph::ReflectWallsParams{};
  return sph::convert::scene_to_proto(sph::scenes::dam_break_2d(o));
}

grpc::Status create(SimulationService::Stub* stub, const sph::v1::Scene& scene, std::string* name) {
  grpc::ClientContext ctx;
  authorize(&ctx);
  sph::v1::CreateSessionRequest req;
  *req.mutable_scene() = scene;
  sph::v1::CreateSessionResponse resp;
  grpc::Status st = stub->CreateSession(&ctx, req, &resp);
  if (st.ok() && name) *name = resp.session().name();
  return st;
}

// Reads a stream to its end; returns its status and counts frames and frames_missed.
grpc::Status read_stream(SimulationService::Stub* stub, grpc::ClientContext* ctx,
                         const sph::v1::StreamFramesRequest& req, int64_t* frames, int64_t* missed,
                         int stall_ms = 0) {
  auto reader = stub->StreamFrames(ctx, req);
  sph::client::FrameAssembler asm_;
  sph::v1::StreamFramesResponse msg;
  while (reader->Read(&msg)) {
    if (!msg.has_chunk()) continue;
    auto r = asm_.add(msg.chunk());
    if (r.ok() && *r) {
      ++*frames;
      *missed += (*r)->header.frames_missed();
      if (stall_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(stall_ms));
    }
  }
  return reader->Finish();
}

// One session's driver: a lossless stream of 10 frames, then unary calls, until `stop`.
void driver(SimulationService::Stub* stub, const std::string& name, const std::atomic<bool>& stop,
            Tally* t) {
  while (!stop) {
    {
      grpc::ClientContext ctx;
      authorize(&ctx);
      ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
      sph::v1::StreamFramesRequest req;
      req.set_name(name);
      req.set_every_steps(5);
      req.set_max_frames(10);
      req.mutable_frame()->add_fields(sph::v1::FIELD_POSITION);
      int64_t frames = 0, missed = 0;
      const auto t0 = Clock::now();
      grpc::Status st = read_stream(stub, &ctx, req, &frames, &missed);
      t->code("StreamFrames", st.error_code());
      if (st.ok()) t->latency("StreamFrames(10 frames)", ms_since(t0));
      t->driver_frames += frames;
    }
    for (int k = 0; k < 5 && !stop; ++k) {
      {
        grpc::ClientContext ctx;
        authorize(&ctx);
        sph::v1::StepSessionRequest req;
        req.set_name(name);
        req.set_steps(2);
        sph::v1::StepSessionResponse resp;
        const auto t0 = Clock::now();
        grpc::Status st = stub->StepSession(&ctx, req, &resp);
        t->code("StepSession", st.error_code());
        if (st.ok()) t->latency("StepSession(2 steps)", ms_since(t0));
      }
      {
        grpc::ClientContext ctx;
        authorize(&ctx);
        sph::v1::GetSessionRequest req;
        req.set_name(name);
        sph::v1::GetSessionResponse resp;
        const auto t0 = Clock::now();
        grpc::Status st = stub->GetSession(&ctx, req, &resp);
        t->code("GetSession", st.error_code());
        if (st.ok()) t->latency("GetSession", ms_since(t0));
      }
    }
    {
      grpc::ClientContext ctx;
      authorize(&ctx);
      sph::v1::GetFrameRequest req;
      req.set_name(name);
      req.mutable_frame()->add_fields(sph::v1::FIELD_POSITION);
      const auto t0 = Clock::now();
      auto reader = stub->GetFrame(&ctx, req);
      sph::v1::GetFrameResponse msg;
      while (reader->Read(&msg)) {
      }
      grpc::Status st = reader->Finish();
      t->code("GetFrame", st.error_code());
      if (st.ok()) t->latency("GetFrame", ms_since(t0));
    }
  }
}

// A watcher, re-opened until `stop`: latest-only ones take 3 frames, lossless ones 5.
void watcher(SimulationService::Stub* stub, const std::string& name, bool latest,
             const std::atomic<bool>& stop, Tally* t) {
  while (!stop) {
    grpc::ClientContext ctx;
    authorize(&ctx);
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    sph::v1::StreamFramesRequest req;
    req.set_name(name);
    req.set_watch(true);
    req.set_delivery(latest ? sph::v1::DELIVERY_LATEST_ONLY : sph::v1::DELIVERY_LOSSLESS);
    req.set_max_frames(latest ? 3 : 5);
    int64_t frames = 0, missed = 0;
    grpc::Status st = read_stream(stub, &ctx, req, &frames, &missed);
    t->code(latest ? "Watch(latest-only)" : "Watch(lossless)", st.error_code());
    t->frames += frames;
    t->missed += missed;
  }
}

int64_t rss_kb(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atoll(line.c_str() + 6);
  }
  return 0;
}

// The child mode: opens a driving stream and reads it slowly until it is killed.
int child_stream(const std::string& address, const std::string& name) {
  auto stub = SimulationService::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx;
  authorize(&ctx);
  sph::v1::StreamFramesRequest req;
  req.set_name(name);
  req.set_every_steps(1);
  req.set_max_frames(1000000);
  int64_t frames = 0, missed = 0;
  read_stream(stub.get(), &ctx, req, &frames, &missed, 5);
  return 0;
}

pid_t spawn_child(const char* self, const std::string& address, const std::string& name) {
  const pid_t pid = fork();
  if (pid == 0) {
    execl(self, self, "--child-stream", address.c_str(), name.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 4 && std::strcmp(argv[1], "--child-stream") == 0) return child_stream(argv[2], argv[3]);
  Options opt;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> double {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return std::atof(argv[++i]);
    };
    if (a == "--quick") opt.quick = true;
    else if (a == "--sessions") opt.sessions = static_cast<int>(next());
    else if (a == "--viewers") opt.viewers = static_cast<int>(next());
    else if (a == "--seconds") opt.seconds = next();
    else {
      std::fprintf(stderr, "usage: sph_load_bench [--quick] [--sessions N] [--viewers V] [--seconds S]\n");
      return 2;
    }
  }
  if (opt.sessions <= 0) opt.sessions = opt.quick ? 6 : 16;
  if (opt.viewers <= 0) opt.viewers = opt.quick ? 3 : 4;
  if (opt.seconds <= 0) opt.seconds = opt.quick ? 8 : 60;

  char tokfile[] = "/tmp/sph-load-token-XXXXXX";
  const int tfd = mkstemp(tokfile);
  if (tfd < 0 || write(tfd, kToken, std::strlen(kToken)) < 0) return 1;
  close(tfd);
  const std::string max_sessions = std::to_string(opt.sessions + 1);  // + the kill target
  sph::testing::SphdProcess sphd({"--threads_per_session", "1", "--log_level", "warn",
                                  "--max_sessions", max_sessions, "--auth_token_file", tokfile,
                                  "--shutdown_grace", "3"});
  if (!sphd.started()) {
    std::fprintf(stderr, "sphd did not start:\n%s\n", sphd.log().c_str());
    return 1;
  }
  std::printf("sph_load_bench: %d sessions x (1 driver + %d watchers) for %.0f s, sphd pid %d\n",
              opt.sessions, opt.viewers, opt.seconds, sphd.pid());
  auto stub = sphd.stub();
  Tally t;
  int failures = 0;
  auto fail = [&](const std::string& what) {
    ++failures;
    std::printf("FAIL: %s\n", what.c_str());
  };

  // Sessions up to the limit; the kill target is one more; two past it must be refused.
  std::vector<std::string> names(opt.sessions);
  for (auto& n : names) {
    grpc::Status st = create(stub.get(), small_scene(0.03), &n);
    if (!st.ok()) fail("create: " + st.error_message());
  }
  std::string target;
  if (!create(stub.get(), small_scene(0.05), &target).ok()) fail("create the kill target");
  int refused = 0;
  for (int k = 0; k < 2; ++k) {
    std::string ignored;
    grpc::Status st = create(stub.get(), small_scene(0.05), &ignored);
    if (st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) ++refused;
    else fail("create past --max_sessions gave " + std::string(code_name(st.error_code())));
  }

  std::atomic<bool> stop{false};
  std::atomic<int> returned{0};
  std::vector<std::thread> threads;
  for (int s = 0; s < opt.sessions; ++s) {
    for (int v = 0; v < opt.viewers; ++v) {
      threads.emplace_back([&, s, v] {
        watcher(stub.get(), names[s], v % 2 == 0, stop, &t);
        ++returned;
      });
    }
    threads.emplace_back([&, s] {
      driver(stub.get(), names[s], stop, &t);
      ++returned;
    });
  }

  // Faults, from the main thread, while the load runs.
  std::vector<std::pair<double, int64_t>> rss;  // (s, kB)
  const auto t0 = Clock::now();
  int killed = 0, deadline_cut = 0, cancelled = 0, unauth = 0, oversized = 0, stalled_ok = 0;
  double next_fault = 0.5;
  int round = 0;
  while (std::chrono::duration<double>(Clock::now() - t0).count() < opt.seconds) {
    const double now = std::chrono::duration<double>(Clock::now() - t0).count();
    rss.emplace_back(now, rss_kb(sphd.pid()));
    if (now >= next_fault) {
      next_fault += 1.0;
      switch (round++ % 5) {
        case 0: {  // a client process killed mid-stream
          const pid_t c = spawn_child(argv[0], sphd.address(), target);
          std::this_thread::sleep_for(std::chrono::milliseconds(300));
          kill(c, SIGKILL);
          waitpid(c, nullptr, 0);
          ++killed;
          break;
        }
        case 1: {  // a step longer than its deadline
          grpc::ClientContext ctx;
          authorize(&ctx);
          ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(20));
          sph::v1::StepSessionRequest req;
          req.set_name(target);
          req.set_steps(100000);
          sph::v1::StepSessionResponse resp;
          grpc::Status st = stub->StepSession(&ctx, req, &resp);
          // sphd answers before the deadline with the steps it took (truncated), or the
          // deadline passes first; the kill target's stream may still be ending (busy).
          if (st.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ||
              (st.ok() && resp.truncated() && resp.steps_taken() < 100000)) {
            ++deadline_cut;
          } else if (st.ok()) {
            fail("a 100000-step call with a 20 ms deadline was not truncated");
          }
          break;
        }
        case 2: {  // a cancelled stream, and a stalled lossless watcher
          grpc::ClientContext ctx;
          authorize(&ctx);
          sph::v1::StreamFramesRequest req;
          req.set_name(names[round % opt.sessions]);
          req.set_watch(true);
          req.set_max_frames(1000);
          std::thread canceller([&] {
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
            ctx.TryCancel();
          });
          int64_t f = 0, m = 0;
          grpc::Status st = read_stream(stub.get(), &ctx, req, &f, &m);
          canceller.join();
          if (st.error_code() == grpc::StatusCode::CANCELLED) ++cancelled;
          else fail(std::string("cancelled stream ended with ") + code_name(st.error_code()));
          grpc::ClientContext sctx;
          authorize(&sctx);
          sctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
          sph::v1::StreamFramesRequest sreq = req;
          sreq.set_max_frames(2);
          sreq.set_delivery(sph::v1::DELIVERY_LOSSLESS);
          int64_t sf = 0, sm = 0;
          grpc::Status sst = read_stream(stub.get(), &sctx, sreq, &sf, &sm, 400);
          if (sst.ok() && sf == 2) ++stalled_ok;
          else fail(std::string("stalled watcher: ") + code_name(sst.error_code()));
          break;
        }
        case 3: {  // no token, a wrong token
          for (int w = 0; w < 2; ++w) {
            grpc::ClientContext ctx;
            if (w == 1) ctx.AddMetadata("authorization", "Bearer wrong");
            sph::v1::ListSessionsRequest req;
            sph::v1::ListSessionsResponse resp;
            grpc::Status st = stub->ListSessions(&ctx, req, &resp);
            if (st.error_code() == grpc::StatusCode::UNAUTHENTICATED) ++unauth;
            else fail(std::string("bad token gave ") + code_name(st.error_code()));
          }
          break;
        }
        case 4: {  // a request past --max_receive_message_bytes (4 MiB): an 8 MiB probe name
          grpc::ClientContext ctx;
          authorize(&ctx);
          sph::v1::CreateSessionRequest req;
          *req.mutable_scene() = small_scene(0.05);
          req.mutable_scene()->add_probes()->set_name(std::string(8 << 20, 'x'));
          sph::v1::CreateSessionResponse resp;
          grpc::Status st = stub->CreateSession(&ctx, req, &resp);
          if (st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED ||
              st.error_code() == grpc::StatusCode::INVALID_ARGUMENT) {
            ++oversized;
          } else {
            fail(std::string("oversized request gave ") + code_name(st.error_code()));
          }
          break;
        }
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  rss.emplace_back(opt.seconds, rss_kb(sphd.pid()));

  // SIGTERM under load: everything is still running (the loops start no new call from now on,
  // the ones in flight meet the shutdown).
  t.terminating = true;
  stop = true;
  const auto tk = Clock::now();
  const int exit_status = sphd.stop(SIGTERM, std::chrono::seconds(15));
  const double term_s = std::chrono::duration<double>(Clock::now() - tk).count();
  const auto join_until = Clock::now() + std::chrono::seconds(20);
  while (returned.load() < static_cast<int>(threads.size()) && Clock::now() < join_until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const bool all_returned = returned.load() == static_cast<int>(threads.size());
  if (all_returned) {
    for (auto& th : threads) th.join();
  }

  // Report.
  std::printf("\n== RPC latency (ms, OK calls during the load) ==\n%-26s %8s %9s %9s %9s\n", "call",
              "calls", "p50", "p99", "max");
  for (auto& [call, v] : t.latency_ms) {
    std::sort(v.begin(), v.end());
    std::printf("%-26s %8zu %9.2f %9.2f %9.2f\n", call.c_str(), v.size(), v[v.size() / 2],
                v[std::min(v.size() - 1, v.size() * 99 / 100)], v.back());
  }
  std::printf("\n== frames ==\ndriver frames %lld, watcher frames %lld, dropped for latest-only watchers %lld\n",
              static_cast<long long>(t.driver_frames.load()), static_cast<long long>(t.frames.load()),
              static_cast<long long>(t.missed.load()));
  std::printf("\n== status codes (during the load, then of the calls the final SIGTERM met) ==\n");
  for (const auto& [k, n] : t.codes) {
    const size_t c = k.rfind(':');
    std::printf("%-34s %-20s %8lld\n", k.substr(0, c).c_str(), code_name(std::atoi(k.c_str() + c + 1)),
                static_cast<long long>(n));
  }
  std::printf("\n== faults survived ==\nclients SIGKILLed mid-stream %d, deadline-cut steps %d, "
              "cancelled streams %d, stalled watchers served %d, bad-token calls refused %d, "
              "oversized requests refused %d, creates past the session limit refused %d\n",
              killed, deadline_cut, cancelled, stalled_ok, unauth, oversized, refused);
  // RSS: quarters of the run.
  auto peak_in = [&](double a, double b) {
    int64_t m = 0;
    for (auto [s, kb] : rss) {
      if (s >= a * opt.seconds && s <= b * opt.seconds) m = std::max(m, kb);
    }
    return m;
  };
  const int64_t q[4] = {peak_in(0, 0.25), peak_in(0.25, 0.5), peak_in(0.5, 0.75), peak_in(0.75, 1.0)};
  std::printf("\n== server RSS (MiB, peak per tenth of the run) ==\n");
  for (int k = 0; k < 10; ++k) std::printf("%.1f ", peak_in(k / 10.0, (k + 1) / 10.0) / 1024.0);
  std::printf("\n");
  std::printf("\nSIGTERM under load: exit status %d after %.2f s; client threads returned: %s\n",
              exit_status, term_s, all_returned ? "all" : "NOT ALL");
  if (refused != 2) fail("the session limit");
  if (exit_status != 0) fail("sphd's exit status after SIGTERM under load");
  if (!all_returned) fail("client threads hung after SIGTERM");
  // Levelled off: the last quarter's peak within 10 % + 8 MiB of the third quarter's (glibc
  // keeps freed memory, as sphd asks it to for frames, so RSS is a high-water mark that rises
  // while the run meets new peaks of concurrent calls and then stays).
  if (q[3] > q[2] + q[2] / 10 + 8 * 1024) fail("server RSS kept growing");
  // During the load every call of the drivers and watchers must succeed (the intended errors
  // are the faults' own, checked above). The final SIGTERM may end calls in flight with
  // UNAVAILABLE or CANCELLED (or OK: a stream the shutdown ends cleanly).
  for (const auto& [k, n] : t.codes) {
    const int c = std::atoi(k.c_str() + k.rfind(':') + 1);
    if (c == 0) continue;
    if (k.rfind("after SIGTERM", 0) == 0 &&
        (c == grpc::StatusCode::UNAVAILABLE || c == grpc::StatusCode::CANCELLED)) {
      continue;
    }
    fail(k.substr(0, k.rfind(':')) + " got " + code_name(c) + " " + std::to_string(n) + " times");
  }
  if (t.driver_frames.load() == 0 || t.frames.load() == 0) fail("no frames delivered");
  std::printf("RESULT section=load,sessions=%d,viewers=%d,seconds=%.0f,driver_frames=%lld,watch_frames=%lld,"
              "dropped=%lld,rss_q1_mib=%.1f,rss_q4_mib=%.1f,failures=%d\n",
              opt.sessions, opt.viewers, opt.seconds, static_cast<long long>(t.driver_frames.load()),
              static_cast<long long>(t.frames.load()), static_cast<long long>(t.missed.load()),
              q[0] / 1024.0, q[3] / 1024.0, failures);
  unlink(tokfile);
  std::printf("%s\n", failures == 0 ? "load: PASS" : "load: FAIL");
  if (!all_returned) std::_Exit(1);  // hung threads cannot be joined
  return failures == 0 ? 0 : 1;
}
