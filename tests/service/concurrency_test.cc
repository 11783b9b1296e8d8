// The service's concurrent parts, driven in-process from many threads (no socket, so the
// ThreadSanitizer build checks them: Debian's gRPC is not instrumented): the session manager,
// sessions stepped, snapshotted and described at once, the frame fan-out with viewers joining
// and leaving a running stream, the step pool, shutdown and deletion while sessions step, and
// the unary RPC handlers of SimulationServiceImpl called directly with a plain ServerContext.
// Every test also checks its result, so it proves something without a sanitizer too.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "server/engine/compile_scene.h"
#include "server/convert/convert.h"
#include "server/service/session.h"
#include "server/service/session_manager.h"
#include "server/service/simulation_service.h"
#include "server/service/step_pool.h"

namespace sph::service {
namespace {

using std::chrono::milliseconds;

// 100 particles in a 2D box with reflecting walls, and four probes.
Scene tiny_scene() {
  Scene s;
  s.dimension = 2;
  s.domain = {{0, 0, 0}, {0.4, 0.3, 0}};
  s.particle_spacing = 0.02;
  std::get<TaitParams>(s.fluid.equation_of_state).sound_speed = 20;
  s.walls = ReflectWallsParams{};
  FluidBlock b;
  b.shape = BoxShape{{0, 0, 0}, {0.2, 0.2, 0}};
  s.fluid_blocks.push_back(b);
  s.probes.push_back({"p", PressureProbe{{0.1, 0.05, 0}}});
  s.probes.push_back({"h", WaterHeightProbe{{0.1, 0.05, 0}}});
  s.probes.push_back({"front", FrontProbe{{1, 0, 0}}});
  s.probes.push_back({"ke", KineticEnergyProbe{}});
  return s;
}

v1::Scene tiny_proto() { return convert::scene_to_proto(tiny_scene()); }

std::shared_ptr<Session> tiny_session(int threads) {
  auto model = compile_scene(tiny_scene());
  EXPECT_TRUE(model.ok()) << model.status();
  return std::make_shared<Session>("sessions/test", tiny_proto(), *std::move(model), threads, 1000);
}

FieldMask positions_and_ids() {
  FieldMask m;
  m.position = m.id = true;
  return m;
}

// Runs fn(i) on n threads at once and joins them.
void on_threads(int n, const std::function<void(int)>& fn) {
  std::vector<std::thread> threads;
  for (int i = 0; i < n; ++i) threads.emplace_back(fn, i);
  for (auto& t : threads) t.join();
}

// The part of StreamFrames that runs on a step worker: publish a snapshot, advance, repeat.
void drive(Session* s, int64_t frames, int64_t every_steps, const std::function<bool()>& stop) {
  for (int64_t k = 0; k < frames && !stop(); ++k) {
    if (!s->hub().publish(s->snapshot(s->hub().wanted(), SnapshotProbes::kSinceLastFrame), stop)) {
      return;
    }
    if (k + 1 == frames) return;
    if (s->advance(every_steps, INFINITY, stop).reason == StopReason::kStopped) return;
  }
}

TEST(SessionManagerConcurrency, CreateGetListRemoveFromManyThreadsKeepsTheTotals) {
  Limits limits;
  limits.max_sessions = 1000;
  SessionManager manager(limits, 1);
  std::atomic<int64_t> created{0};
  on_threads(4, [&](int) {
    for (int k = 0; k < 8; ++k) {
      auto s = manager.create(tiny_proto());
      ASSERT_TRUE(s.ok()) << s.status();
      ++created;
      const std::string name = (*s)->name();
      EXPECT_TRUE(manager.get(name).ok());
      EXPECT_GE(manager.list().size(), 1u);
      (void)manager.total_particles();
      (void)(*s)->describe(k % 2 == 0);
      manager.expire_idle();  // nothing is idle for an hour
      if (k % 2 == 0) {
        EXPECT_TRUE(manager.remove(name).ok());
      }
    }
  });
  EXPECT_EQ(created.load(), 32);
  EXPECT_EQ(manager.size(), 16);
  EXPECT_EQ(manager.total_particles(), 16 * 100);
  for (const auto& s : manager.list()) EXPECT_TRUE(manager.remove(s->name()).ok());
  EXPECT_EQ(manager.size(), 0);
  EXPECT_EQ(manager.total_particles(), 0);
}

TEST(SessionManagerConcurrency, MaxSessionsHoldsUnderConcurrentCreates) {
  Limits limits;
  limits.max_sessions = 3;
  SessionManager manager(limits, 1);
  std::atomic<int> ok{0}, refused{0};
  on_threads(6, [&](int) {
    for (int k = 0; k < 3; ++k) {
      auto s = manager.create(tiny_proto());
      if (s.ok()) {
        ++ok;
      } else {
        EXPECT_EQ(s.status().code(), absl::StatusCode::kResourceExhausted) << s.status();
        ++refused;
      }
      EXPECT_LE(manager.size(), 3);
    }
  });
  EXPECT_EQ(ok.load(), 3);
  EXPECT_EQ(refused.load(), 15);
  EXPECT_EQ(manager.total_particles(), 300);
}

// Idle expiry racing calls that use the sessions: a session in use is never expired, and every
// session ends up either expired or still listed, never both or neither.
TEST(SessionManagerConcurrency, IdleExpiryRacingUse) {
  Limits limits;
  limits.max_sessions = 100;
  limits.idle_timeout_seconds = 0.002;
  SessionManager manager(limits, 1);
  std::vector<std::string> names;
  for (int k = 0; k < 8; ++k) names.push_back((*manager.create(tiny_proto()))->name());
  std::atomic<bool> done{false};
  std::vector<std::string> expired;
  std::thread reaper([&] {
    while (!done) {
      for (auto& n : manager.expire_idle()) expired.push_back(n);
      std::this_thread::sleep_for(milliseconds(1));
    }
  });
  on_threads(4, [&](int t) {
    for (int k = 0; k < 20; ++k) {
      auto s = manager.get(names[(t + k) % names.size()]);
      if (!s.ok()) continue;  // expired already
      Session::Use use(s->get());
      (*s)->advance(1, INFINITY, nullptr);
    }
  });
  done = true;
  reaper.join();
  EXPECT_EQ(expired.size() + static_cast<size_t>(manager.size()), names.size());
}

TEST(SessionConcurrency, StepSnapshotDescribeAndProbesAtOnce) {
  auto s = tiny_session(2);  // two OpenMP threads per step
  std::atomic<bool> stepping{true};
  std::thread readers[2] = {std::thread([&] {
                              while (stepping) {
                                auto f = s->snapshot(positions_and_ids());
                                EXPECT_EQ(f->num_particles, 100);
                                EXPECT_EQ(f->id.size(), 100u);
                              }
                            }),
                            std::thread([&] {
                              while (stepping) {
                                const v1::Session d = s->describe(true);
                                EXPECT_EQ(d.facts().num_fluid(), 100);
                                v1::ProbeSamples p;
                                s->probe_samples(0, 0, &p);
                                EXPECT_EQ(p.values_size(), p.steps_size() * 4);
                                (void)s->newest_probe_sample();
                                (void)s->time();
                                (void)s->diverged();
                              }
                            })};
  on_threads(3, [&](int) {
    for (int k = 0; k < 4; ++k) {
      const AdvanceResult r = s->advance(5, INFINITY, nullptr);
      EXPECT_EQ(r.steps, 5);
    }
  });
  stepping = false;
  for (auto& t : readers) t.join();
  EXPECT_FALSE(s->diverged());
  EXPECT_EQ(s->describe(false).diagnostics().step(), 60);
  v1::ProbeSamples p;
  s->probe_samples(0, 1000, &p);
  EXPECT_EQ(p.steps_size(), 61);  // step 0 and after each of the 60 steps
}

// A lossless reader gets every frame of a stream in order while latest-only viewers join and
// leave it; none of them holds the stream up once gone.
TEST(FrameHubConcurrency, StreamWithViewersJoiningAndLeaving) {
  auto s = tiny_session(1);
  StepPool pool(2);
  constexpr int64_t kFrames = 40;
  std::atomic<bool> stop{false};
  auto reader = s->hub().subscribe(positions_and_ids(), /*lossless=*/true);
  std::future<void> driver =
      pool.submit([&] { drive(s.get(), kFrames, 2, [&] { return stop.load(); }); });
  std::atomic<int> viewer_frames{0};
  std::atomic<bool> streaming{true};
  std::vector<std::thread> viewers;
  for (int v = 0; v < 3; ++v) {
    viewers.emplace_back([&] {
      while (streaming) {
        auto sub = s->hub().subscribe(positions_and_ids(), /*lossless=*/false);
        for (int k = 0; k < 3; ++k) {
          if (auto item = sub->pop(milliseconds(5))) {
            EXPECT_EQ(item->frame->num_particles, 100);
            ++viewer_frames;
          }
        }
        s->hub().unsubscribe(sub);
      }
    });
  }
  int64_t last_step = -1, got = 0;
  while (got < kFrames) {
    auto item = reader->pop(milliseconds(2000));
    ASSERT_TRUE(item.has_value()) << "lossless reader starved after " << got << " frames";
    EXPECT_EQ(item->missed, 0);
    EXPECT_GT(item->frame->step, last_step);
    last_step = item->frame->step;
    ++got;
  }
  driver.get();
  streaming = false;
  for (auto& t : viewers) t.join();
  s->hub().unsubscribe(reader);
  EXPECT_EQ(last_step, 2 * (kFrames - 1));
  EXPECT_FALSE(s->hub().has_subscribers());
}

// Shutdown as sphd does it, while streams and steps run: the manager closes every session's
// streams, sessions are deleted under their drivers, the pool is destroyed; every driver and
// writer ends and nothing waits forever.
TEST(ShutdownConcurrency, CloseAndDeleteWhileSessionsStepAndStream) {
  Limits limits;
  limits.max_sessions = 100;
  SessionManager manager(limits, 1);
  std::vector<std::future<void>> drivers;
  std::vector<std::thread> writers;
  std::atomic<int> writers_done{0};
  {
    StepPool pool(2);
    for (int k = 0; k < 4; ++k) {
      std::shared_ptr<Session> s = *manager.create(tiny_proto());
      auto stop = std::make_shared<std::atomic<bool>>(false);
      auto sub = s->hub().subscribe(positions_and_ids(), k % 2 == 0);
      drivers.push_back(pool.submit(
          [s, stop] { drive(s.get(), 1'000'000, 1, [stop] { return stop->load(); }); }));
      // The writer's side of StreamFrames: read until the session's streams are closed.
      writers.emplace_back([s, stop, sub, &writers_done] {
        while (true) {
          auto item = sub->pop(milliseconds(10));
          if (!item && sub->closed()) break;
        }
        stop->store(true);
        s->hub().unsubscribe(sub);
        ++writers_done;
      });
      // And a plain StepSession-like job on the same session.
      pool.submit([s, stop] { s->advance(1'000'000, INFINITY, [stop] { return stop->load(); }); });
    }
    std::this_thread::sleep_for(milliseconds(50));
    const auto sessions = manager.list();
    EXPECT_TRUE(manager.remove(sessions[0]->name()).ok());  // deleted under its driver
    manager.close_all();                                    // SIGTERM
    for (auto& w : writers) w.join();
    for (auto& d : drivers)
      EXPECT_EQ(d.wait_for(std::chrono::seconds(30)), std::future_status::ready);
  }  // the pool finishes what is queued and joins
  EXPECT_EQ(writers_done.load(), 4);
  EXPECT_EQ(manager.size(), 3);
}

TEST(StepPoolConcurrency, SubmitFromManyThreadsRunsEveryJobOnceAndDestructionDrains) {
  std::atomic<int> ran{0};
  std::vector<std::future<void>> futures;
  std::mutex futures_mutex;
  {
    StepPool pool(3);
    on_threads(4, [&](int) {
      for (int k = 0; k < 50; ++k) {
        auto f = pool.submit([&] { ++ran; });
        std::lock_guard lock(futures_mutex);
        futures.push_back(std::move(f));
      }
    });
    for (int k = 0; k < 20; ++k) pool.submit([&] { ++ran; });  // left queued at destruction
  }
  EXPECT_EQ(ran.load(), 220);
  for (auto& f : futures) EXPECT_EQ(f.wait_for(milliseconds(0)), std::future_status::ready);
}

// The unary handlers as gRPC calls them, from many threads, with a ServerContext of no call
// (no deadline, never cancelled); then a shutdown while a long StepSession runs.
TEST(ServiceConcurrency, UnaryCallsFromManyThreadsThenShutdownDuringAStep) {
  Limits limits;
  limits.max_sessions = 100;
  SessionManager manager(limits, 1);
  StepPool pool(2);
  SimulationServiceImpl service(&manager, &pool, ServiceOptions{});
  // The first call logs, and so sets up spdlog's default logger, on this thread, as sphd's main()
  // does before serving (its lazy set-up inside the uninstrumented libspdlog is invisible to
  // ThreadSanitizer).
  {
    grpc::ServerContext ctx;
    v1::DeleteSessionRequest del;
    del.set_name("sessions/none");
    v1::DeleteSessionResponse deleted;
    EXPECT_EQ(service.DeleteSession(&ctx, &del, &deleted).error_code(),
              grpc::StatusCode::NOT_FOUND);
    v1::CreateSessionRequest create;
    *create.mutable_scene() = tiny_proto();
    v1::CreateSessionResponse created;
    ASSERT_TRUE(service.CreateSession(&ctx, &create, &created).ok());
    del.set_name(created.session().name());
    ASSERT_TRUE(service.DeleteSession(&ctx, &del, &deleted).ok());
  }
  on_threads(4, [&](int t) {
    for (int k = 0; k < 4; ++k) {
      grpc::ServerContext ctx;
      v1::CreateSessionRequest create;
      *create.mutable_scene() = tiny_proto();
      v1::CreateSessionResponse created;
      ASSERT_TRUE(service.CreateSession(&ctx, &create, &created).ok());
      const std::string name = created.session().name();
      v1::StepSessionRequest step;
      step.set_name(name);
      step.set_steps(3);
      v1::StepSessionResponse stepped;
      ASSERT_TRUE(service.StepSession(&ctx, &step, &stepped).ok());
      EXPECT_EQ(stepped.steps_taken(), 3);
      EXPECT_EQ(stepped.probes().steps_size(), 1);
      v1::GetSessionRequest get;
      get.set_name(name);
      v1::GetSessionResponse got;
      EXPECT_TRUE(service.GetSession(&ctx, &get, &got).ok());
      v1::ListSessionsResponse list;
      EXPECT_TRUE(service.ListSessions(&ctx, nullptr, &list).ok());
      v1::GetProbesRequest probes;
      probes.set_name(name);
      v1::GetProbesResponse samples;
      EXPECT_TRUE(service.GetProbes(&ctx, &probes, &samples).ok());
      EXPECT_EQ(samples.samples().steps_size(), 4);
      v1::GetServerInfoResponse info;
      EXPECT_TRUE(service.GetServerInfo(&ctx, nullptr, &info).ok());
      if ((t + k) % 2 == 0) {
        v1::ResetSessionRequest reset;
        reset.set_name(name);
        v1::ResetSessionResponse was_reset;
        EXPECT_TRUE(service.ResetSession(&ctx, &reset, &was_reset).ok());
        v1::DeleteSessionRequest del;
        del.set_name(name);
        v1::DeleteSessionResponse deleted;
        EXPECT_TRUE(service.DeleteSession(&ctx, &del, &deleted).ok());
      }
    }
  });
  EXPECT_EQ(manager.size(), 8);

  // A step as long as the limits allow, stopped by a shutdown from another thread.
  const std::string name = manager.list()[0]->name();
  std::thread stepper([&] {
    grpc::ServerContext ctx;
    v1::StepSessionRequest step;
    step.set_name(name);
    step.set_steps(limits.max_steps_per_call);
    v1::StepSessionResponse stepped;
    const grpc::Status st = service.StepSession(&ctx, &step, &stepped);
    EXPECT_TRUE(st.ok()) << st.error_message();
    EXPECT_TRUE(stepped.truncated());
    EXPECT_LT(stepped.steps_taken(), limits.max_steps_per_call);
  });
  std::this_thread::sleep_for(milliseconds(100));
  service.begin_shutdown();
  manager.close_all();
  stepper.join();
  EXPECT_EQ(service.calls_in_flight(), 0);
  grpc::ServerContext ctx;
  v1::GetSessionRequest get;
  get.set_name(name);
  v1::GetSessionResponse got;
  EXPECT_EQ(service.GetSession(&ctx, &get, &got).error_code(), grpc::StatusCode::UNAVAILABLE);
}

}  // namespace
}  // namespace sph::service
