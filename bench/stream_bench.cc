// Streaming through the real sphd over loopback: frames per second and MB/s for 10k and 200k
// particles, the cost of streaming a frame every N steps as a fraction of stepping alone, and
// the round trip of a StepSession call on a tiny scene.
//
//   build/bin/sph_stream_bench [--quick]
//
// Prints one table; the server runs with --threads_per_session 1, so client and server each
// have a core of this 2-core machine.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "client/frame_decoder.h"
#include "server/scenes/example_scenes.h"
#include "server/convert/convert.h"
#include "tests/integration/sphd_process.h"

namespace {

using Clock = std::chrono::steady_clock;
using sph::v1::SimulationService;

double secs_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string create(SimulationService::Stub* stub, const sph::Scene& scene, int64_t* particles) {
  grpc::ClientContext ctx;
  sph::v1::CreateSessionRequest req;
  *req.mutable_scene() = sph::convert::scene_to_proto(scene);
  sph::v1::CreateSessionResponse resp;
  grpc::Status st = stub->CreateSession(&ctx, req, &resp);
  if (!st.ok()) {
    std::fprintf(stderr, "create failed: %s\n", st.error_message().c_str());
    std::exit(1);
  }
  if (particles) *particles = resp.session().facts().num_fluid();
  return resp.session().name();
}

// A 2D block of about n fluid particles in a reflecting box (no solids: frames are fluid only).
sph::Scene block(int64_t n) {
  sph::scenes::DamBreakOptions o;
  o.spacing = std::sqrt(2.0 / static_cast<double>(n));  // 1 x 2 m column
  o.walls = sph::ReflectWallsParams{};
  return sph::scenes::dam_break_2d(o);
}

// Frames per second and MB/s of GetFrame (snapshot, encode, send, decode), no stepping.
void frame_throughput(SimulationService::Stub* stub, int64_t n, sph::v1::Encoding enc,
                      const char* label, int reps) {
  int64_t np = 0;
  const std::string name = create(stub, block(n), &np);
  sph::v1::GetFrameRequest req;
  req.set_name(name);
  req.mutable_frame()->add_fields(sph::v1::FIELD_POSITION);
  req.mutable_frame()->add_fields(sph::v1::FIELD_VELOCITY);
  req.mutable_frame()->set_encoding(enc);
  int64_t bytes = 0;
  const auto t0 = Clock::now();
  for (int r = 0; r < reps; ++r) {
    grpc::ClientContext ctx;
    auto reader = stub->GetFrame(&ctx, req);
    sph::client::FrameAssembler asm_;
    sph::v1::GetFrameResponse msg;
    while (reader->Read(&msg)) {
      bytes += static_cast<int64_t>(msg.chunk().data().size());
      auto f = asm_.add(msg.chunk());
      if (!f.ok()) std::exit(2);
    }
    reader->Finish();
  }
  const double s = secs_since(t0);
  std::printf("frames      %-28s particles %7ld  %8.1f frames/s  %8.1f MB/s\n", label,
              static_cast<long>(np), reps / s, bytes / s / 1e6);
}

// Stepping alone against streaming a positions frame every `every` steps, same steps.
void streaming_overhead(SimulationService::Stub* stub, int64_t n, int64_t steps, int every) {
  int64_t np = 0;
  const std::string a = create(stub, block(n), &np);
  const std::string b = create(stub, block(n), nullptr);
  // Warm both up identically.
  for (const std::string& name : {a, b}) {
    grpc::ClientContext ctx;
    sph::v1::StepSessionRequest req;
    req.set_name(name);
    req.set_steps(20);
    sph::v1::StepSessionResponse resp;
    stub->StepSession(&ctx, req, &resp);
  }
  auto t0 = Clock::now();
  {
    grpc::ClientContext ctx;
    sph::v1::StepSessionRequest req;
    req.set_name(a);
    req.set_steps(steps);
    sph::v1::StepSessionResponse resp;
    stub->StepSession(&ctx, req, &resp);
  }
  const double step_only = secs_since(t0);
  t0 = Clock::now();
  int frames = 0;
  {
    grpc::ClientContext ctx;
    sph::v1::StreamFramesRequest req;
    req.set_name(b);
    req.set_every_steps(every);
    req.set_max_frames(steps / every + 1);
    req.mutable_frame()->add_fields(sph::v1::FIELD_POSITION);
    auto reader = stub->StreamFrames(&ctx, req);
    sph::client::FrameAssembler asm_;
    sph::v1::StreamFramesResponse msg;
    while (reader->Read(&msg)) {
      auto f = asm_.add(msg.chunk());
      if (f.ok() && *f) ++frames;
    }
    reader->Finish();
  }
  const double streamed = secs_since(t0);
  std::printf(
      "overhead    every %2d steps, lossless      particles %7ld  steps %5ld  step-only "
      "%7.3f s  streamed %7.3f s  (%d frames)  overhead %+6.1f %%\n",
      every, static_cast<long>(np), static_cast<long>(steps), step_only, streamed, frames,
      100 * (streamed - step_only) / step_only);
}

void round_trip(SimulationService::Stub* stub, int reps) {
  sph::scenes::DamBreakOptions o;
  o.spacing = 0.2;  // 50 particles
  o.walls = sph::ReflectWallsParams{};
  const std::string name = create(stub, sph::scenes::dam_break_2d(o), nullptr);
  std::vector<double> us;
  for (int r = 0; r < reps; ++r) {
    grpc::ClientContext ctx;
    sph::v1::StepSessionRequest req;
    req.set_name(name);
    req.set_steps(1);
    sph::v1::StepSessionResponse resp;
    const auto t0 = Clock::now();
    stub->StepSession(&ctx, req, &resp);
    us.push_back(1e6 * secs_since(t0));
  }
  std::sort(us.begin(), us.end());
  std::printf(
      "round trip  StepSession(1 step), 50 particles: median %.0f us, p99 %.0f us over %d "
      "calls\n",
      us[us.size() / 2], us[us.size() * 99 / 100], reps);
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  sph::testing::SphdProcess sphd({"--threads_per_session", "1", "--log_level", "warn"});
  if (!sphd.started()) {
    std::fprintf(stderr, "sphd did not start:\n%s\n", sphd.log().c_str());
    return 1;
  }
  auto stub = sphd.stub();
  const int reps = quick ? 5 : 40;
  frame_throughput(stub.get(), 10'000, sph::v1::ENCODING_FLOAT32, "pos+vel float32", reps * 5);
  frame_throughput(stub.get(), 10'000, sph::v1::ENCODING_QUANTIZED16, "pos u16 + vel f32",
                   reps * 5);
  frame_throughput(stub.get(), 200'000, sph::v1::ENCODING_FLOAT32, "pos+vel float32", reps);
  frame_throughput(stub.get(), 200'000, sph::v1::ENCODING_FLOAT16, "pos+vel float16", reps);
  frame_throughput(stub.get(), 200'000, sph::v1::ENCODING_QUANTIZED16, "pos u16 + vel f32", reps);
  streaming_overhead(stub.get(), 10'000, quick ? 100 : 1000, 10);
  streaming_overhead(stub.get(), 200'000, quick ? 20 : 100, 10);
  round_trip(stub.get(), quick ? 100 : 2000);
  return 0;
}
