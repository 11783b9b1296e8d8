// Frame streaming through the real sphd: large frames in chunks under gRPC's default limits,
// lossless and latest-only delivery with a stalled viewer, watchers, vanishing clients, and
// many sessions with several viewers at once.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <thread>

#include "client/frame_decoder.h"
#include "server/scenes/example_scenes.h"
#include "server/convert/convert.h"
#include "tests/integration/sphd_process.h"

namespace sph {
namespace {

using testing::SphdProcess;
using Clock = std::chrono::steady_clock;

v1::Scene dam_break(double spacing) {
  scenes::DamBreakOptions o;
  o.spacing = spacing;
  return convert::scene_to_proto(scenes::dam_break_2d(o));
}

std::string create(v1::SimulationService::Stub* stub, const v1::Scene& scene) {
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  *req.mutable_scene() = scene;
  v1::CreateSessionResponse resp;
  grpc::Status st = stub->CreateSession(&ctx, req, &resp);
  EXPECT_TRUE(st.ok()) << st.error_message();
  return resp.session().name();
}

int64_t session_step(v1::SimulationService::Stub* stub, const std::string& name) {
  grpc::ClientContext ctx;
  v1::GetSessionRequest req;
  req.set_name(name);
  v1::GetSessionResponse resp;
  EXPECT_TRUE(stub->GetSession(&ctx, req, &resp).ok());
  return resp.session().diagnostics().step();
}

// Under AddressSanitizer (.ci/hardening.sh) freed memory sits in a quarantine (256 MiB by
// default) before it is reused, so a server that frees every dropped frame grows by whatever the
// quarantine holds. The RSS test gives its server a small quarantine and allows for it.
#if defined(__SANITIZE_ADDRESS__)
#define SPH_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SPH_TEST_ASAN 1
#endif
#endif
#ifdef SPH_TEST_ASAN
constexpr long kQuarantineKiB = 4 * 1024;
void bound_asan_quarantine() {
  const char* old = std::getenv("ASAN_OPTIONS");
  std::string opts = old ? old : "";
  if (!opts.empty()) opts += ':';
  opts += "quarantine_size_mb=" + std::to_string(kQuarantineKiB / 1024);
  ::setenv("ASAN_OPTIONS", opts.c_str(), 1);  // the sphd started next inherits it
}
#else
constexpr long kQuarantineKiB = 0;
void bound_asan_quarantine() {}
#endif

long rss_kib(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return -1;
}

struct StreamResult {
  std::vector<client::DecodedFrame> frames;
  int64_t missed = 0;
  grpc::Status status;
  v1::Diagnosis diagnosis;
};

// Reads a whole stream, decoding every frame; `per_frame` may sleep to play a slow viewer.
StreamResult read_stream(v1::SimulationService::Stub* stub, const v1::StreamFramesRequest& req,
                         const std::function<void(int)>& per_frame = nullptr,
                         grpc::ClientContext* external_ctx = nullptr, bool keep_frames = true) {
  grpc::ClientContext local;
  grpc::ClientContext* ctx = external_ctx ? external_ctx : &local;
  auto reader = stub->StreamFrames(ctx, req);
  StreamResult out;
  client::FrameAssembler asm_;
  v1::StreamFramesResponse msg;
  int n = 0;
  while (reader->Read(&msg)) {
    if (msg.has_diagnosis()) out.diagnosis = msg.diagnosis();
    if (!msg.has_chunk()) continue;
    auto r = asm_.add(msg.chunk());
    EXPECT_TRUE(r.ok()) << r.status();
    if (r.ok() && *r) {
      out.missed += (*r)->header.frames_missed();
      if (keep_frames) {
        out.frames.push_back(std::move(**r));
      } else {
        client::DecodedFrame light;
        light.header = (*r)->header;
        out.frames.push_back(std::move(light));
      }
      if (per_frame) per_frame(n);
      ++n;
    }
  }
  out.status = reader->Finish();
  return out;
}

TEST(Streaming, FrameOf200kParticlesUnderDefaultMessageLimits) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();  // default channel: 4 MiB receive limit
  v1::Scene sc = dam_break(0.02);
  // A 3D block of 60 x 60 x 60 = 216k fluid particles in a reflecting box.
  sc.set_dimension(3);
  sc.mutable_domain()->mutable_hi()->set_z(1.2);
  sc.mutable_fluid_blocks(0)->mutable_shape()->mutable_box()->mutable_hi()->set_x(1.2);
  sc.mutable_fluid_blocks(0)->mutable_shape()->mutable_box()->mutable_hi()->set_y(1.2);
  sc.mutable_fluid_blocks(0)->mutable_shape()->mutable_box()->mutable_hi()->set_z(1.2);
  sc.mutable_walls()->mutable_reflect();
  const std::string name = create(stub.get(), sc);
  v1::StreamFramesRequest req;
  req.set_name(name);
  req.mutable_frame()->add_fields(v1::FIELD_POSITION);
  req.mutable_frame()->add_fields(v1::FIELD_VELOCITY);
  req.set_every_steps(1);
  req.set_max_frames(2);
  StreamResult r = read_stream(stub.get(), req);
  ASSERT_TRUE(r.status.ok()) << r.status.error_message();
  ASSERT_EQ(r.frames.size(), 2u);
  const auto& f = r.frames[0];
  EXPECT_EQ(f.num_particles, 216000);
  EXPECT_EQ(f.position.size(), 3u * 216000);
  EXPECT_GT(f.header.num_chunks(), 4) << "5.2 MB of payload must come in chunks";
  EXPECT_EQ(f.header.payload_bytes(), 216000LL * 3 * 4 * 2);
  // Lattice positions at (k + 1/2) 0.02 survive float32 exactly enough.
  EXPECT_NEAR(f.position[0], 0.01, 1e-6);
}

TEST(Streaming, LosslessGetsEveryFrameLatestOnlyDropsForAStalledViewer) {
  bound_asan_quarantine();
  SphdProcess sphd({"--core_budget", "2", "--threads_per_session", "1"});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  {  // Lossless and slow: every frame arrives, in order.
    const std::string name = create(stub.get(), dam_break(0.05));
    v1::StreamFramesRequest req;
    req.set_name(name);
    req.set_every_steps(2);
    req.set_max_frames(20);
    req.set_delivery(v1::DELIVERY_LOSSLESS);
    StreamResult r = read_stream(
        stub.get(), req, [](int) { std::this_thread::sleep_for(std::chrono::milliseconds(20)); });
    ASSERT_TRUE(r.status.ok()) << r.status.error_message();
    ASSERT_EQ(r.frames.size(), 20u);
    for (int k = 0; k < 20; ++k) EXPECT_EQ(r.frames[k].header.step(), 2 * k);
    EXPECT_EQ(r.missed, 0);
  }
  {  // Latest-only with a viewer stalled for 1.5 s: the simulation keeps its pace and the
     // server's memory stays flat.
    const std::string name = create(stub.get(), dam_break(0.02));
    v1::StreamFramesRequest req;
    req.set_name(name);
    req.set_every_steps(1);
    req.set_max_frames(1000000);
    req.set_delivery(v1::DELIVERY_LATEST_ONLY);
    req.mutable_frame()->add_fields(v1::FIELD_POSITION);
    req.mutable_frame()->add_fields(v1::FIELD_VELOCITY);
    grpc::ClientContext ctx;
    std::atomic<bool> stalled{false};
    long rss_start = 0, rss_end = 0;
    int64_t steps_during_stall = 0;
    std::thread viewer([&] {
      read_stream(
          stub.get(), req,
          [&](int n) {
            if (n == 3) {
              rss_start = rss_kib(sphd.pid());
              const int64_t s0 = session_step(stub.get(), name);
              stalled = true;
              std::this_thread::sleep_for(std::chrono::milliseconds(1500));
              steps_during_stall = session_step(stub.get(), name) - s0;
              rss_end = rss_kib(sphd.pid());
              ctx.TryCancel();
            }
          },
          &ctx, false);
    });
    viewer.join();
    ASSERT_TRUE(stalled);
    // The same scene stepped on its own for comparison: how many steps 1.5 s gives.
    const std::string solo = create(stub.get(), dam_break(0.02));
    grpc::ClientContext sctx;
    sctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(1500));
    v1::StepSessionRequest sreq;
    sreq.set_name(solo);
    sreq.set_steps(1000000);
    v1::StepSessionResponse sresp;
    stub->StepSession(&sctx, sreq, &sresp);
    const int64_t solo_steps = session_step(stub.get(), solo);
    std::printf(
        "latest-only stall: %ld steps in 1.5 s while stalled vs %ld solo; RSS %ld -> %ld KiB\n",
        static_cast<long>(steps_during_stall), static_cast<long>(solo_steps), rss_start, rss_end);
    EXPECT_GT(steps_during_stall, solo_steps / 2) << "a stalled latest-only viewer slowed the run";
    EXPECT_LT(rss_end - rss_start, 20 * 1024 + kQuarantineKiB) << "server memory grew while the viewer stalled";
  }
}

TEST(Streaming, WatchersSeeTheDriversFrames) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  const std::string name = create(stub.get(), dam_break(0.05));
  v1::StreamFramesRequest watch;
  watch.set_name(name);
  watch.set_watch(true);
  watch.set_max_frames(10);
  watch.mutable_frame()->add_fields(v1::FIELD_DENSITY);  // different fields from the driver
  StreamResult watched[2];
  std::thread w0([&] { watched[0] = read_stream(stub.get(), watch); });
  std::thread w1([&] { watched[1] = read_stream(stub.get(), watch); });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // let them subscribe
  v1::StreamFramesRequest drive;
  drive.set_name(name);
  drive.set_every_steps(3);
  drive.set_max_frames(10);
  StreamResult driven = read_stream(stub.get(), drive);
  w0.join();
  w1.join();
  ASSERT_TRUE(driven.status.ok());
  ASSERT_EQ(driven.frames.size(), 10u);
  for (const auto& w : watched) {
    ASSERT_TRUE(w.status.ok()) << w.status.error_message();
    ASSERT_EQ(w.frames.size(), 10u);
    for (int k = 0; k < 10; ++k) {
      EXPECT_EQ(w.frames[k].header.step(), driven.frames[k].header.step());
      EXPECT_EQ(w.frames[k].density.size(), 800u);
      EXPECT_TRUE(w.frames[k].position.empty());
    }
  }
}

TEST(Streaming, ClientVanishingMidStreamLeavesTheServerServing) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  const std::string name = create(sphd.stub().get(), dam_break(0.05));
  for (int round = 0; round < 3; ++round) {
    // A fresh channel per round, dropped with the stream half read.
    auto stub = sphd.stub();
    auto ctx = std::make_unique<grpc::ClientContext>();
    v1::StreamFramesRequest req;
    req.set_name(name);
    req.set_every_steps(1);
    req.set_max_frames(100000);
    auto reader = stub->StreamFrames(ctx.get(), req);
    v1::StreamFramesResponse msg;
    for (int k = 0; k < 5; ++k) ASSERT_TRUE(reader->Read(&msg));
    ctx->TryCancel();
    reader->Finish();
  }
  // The session is free again and steps normally.
  auto stub = sphd.stub();
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  v1::StepSessionRequest req;
  req.set_name(name);
  req.set_steps(10);
  v1::StepSessionResponse resp;
  grpc::Status st = stub->StepSession(&ctx, req, &resp);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(resp.steps_taken(), 10);
}

TEST(Streaming, ManySessionsAndViewersAtOnce) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  constexpr int kSessions = 6, kViewers = 3;
  std::vector<std::string> names;
  for (int i = 0; i < kSessions; ++i) names.push_back(create(stub.get(), dam_break(0.1)));
  std::vector<std::thread> threads;
  std::atomic<int> frames{0}, failures{0};
  // Viewers first (watching needs a driver to come), then one driver per session.
  for (int i = 0; i < kSessions; ++i) {
    for (int v = 0; v < kViewers; ++v) {
      threads.emplace_back([&, i, v] {
        v1::StreamFramesRequest req;
        req.set_name(names[i]);
        req.set_watch(true);
        // Lossless watchers get every frame and stop after 5; a latest-only one may miss any
        // but the newest, so it asks for one.
        const bool latest = v == 0;
        req.set_delivery(latest ? v1::DELIVERY_LATEST_ONLY : v1::DELIVERY_LOSSLESS);
        req.set_max_frames(latest ? 1 : 5);
        grpc::ClientContext ctx;
        ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
        StreamResult r = read_stream(stub.get(), req, nullptr, &ctx);
        if (!r.status.ok() || r.frames.size() != (latest ? 1u : 5u)) ++failures;
        frames += static_cast<int>(r.frames.size());
      });
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  for (int i = 0; i < kSessions; ++i) {
    threads.emplace_back([&, i] {
      v1::StreamFramesRequest req;
      req.set_name(names[i]);
      req.set_every_steps(2);
      req.set_max_frames(25);
      StreamResult r = read_stream(stub.get(), req);
      if (!r.status.ok() || r.frames.size() != 25) ++failures;
      frames += static_cast<int>(r.frames.size());
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(frames.load(), kSessions * 25 + kSessions * (1 + (kViewers - 1) * 5));
}

}  // namespace
}  // namespace sph
