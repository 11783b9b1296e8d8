// The real sphd on a loopback port, driven over gRPC: the session lifecycle, every kind of bad
// request, limits, authentication, deadlines, cancellation and SIGTERM.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <thread>

#include "client/frame_decoder.h"
#include "server/scenes/example_scenes.h"
#include "server/convert/convert.h"
#include "tests/integration/sphd_process.h"

namespace sph {
namespace {

using testing::SphdProcess;

v1::Scene small_dam_break(double spacing = 0.05) {
  scenes::DamBreakOptions o;
  o.spacing = spacing;
  return convert::scene_to_proto(scenes::dam_break_2d(o));
}

grpc::Status create(v1::SimulationService::Stub* stub, const v1::Scene& scene, v1::Session* out) {
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  *req.mutable_scene() = scene;
  v1::CreateSessionResponse resp;
  grpc::Status st = stub->CreateSession(&ctx, req, &resp);
  if (out) *out = resp.session();
  return st;
}

// Reads a GetFrame reply into one decoded frame.
absl::StatusOr<client::DecodedFrame> get_frame(v1::SimulationService::Stub* stub,
                                               const std::string& name,
                                               const v1::FrameRequestOptions& opt) {
  grpc::ClientContext ctx;
  v1::GetFrameRequest req;
  req.set_name(name);
  *req.mutable_frame() = opt;
  auto reader = stub->GetFrame(&ctx, req);
  v1::GetFrameResponse msg;
  client::FrameAssembler asm_;
  std::optional<client::DecodedFrame> frame;
  while (reader->Read(&msg)) {
    auto r = asm_.add(msg.chunk());
    if (!r.ok()) return r.status();
    if (*r) frame = std::move(**r);
  }
  grpc::Status st = reader->Finish();
  if (!st.ok())
    return absl::Status(static_cast<absl::StatusCode>(st.error_code()), st.error_message());
  if (!frame) return absl::DataLossError("no frame");
  return *frame;
}

TEST(Service, WholeLifecycle) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();

  v1::Session s;
  ASSERT_TRUE(create(stub.get(), small_dam_break(), &s).ok());
  EXPECT_EQ(s.name().rfind("sessions/", 0), 0u);
  EXPECT_EQ(s.state(), v1::SESSION_STATE_READY);
  EXPECT_EQ(s.facts().dimension(), 2);
  EXPECT_EQ(s.facts().num_fluid(), 20 * 40);  // 1 x 2 m at 0.05 m
  EXPECT_GT(s.facts().num_solid(), 0);
  EXPECT_NEAR(s.facts().support_radius(), 0.1, 1e-12);
  EXPECT_GT(s.facts().initial_dt(), 0);
  EXPECT_EQ(s.facts().initial_dt_reason(), v1::DT_REASON_ACOUSTIC);

  {  // Get returns the same session with its scene.
    grpc::ClientContext ctx;
    v1::GetSessionRequest req;
    req.set_name(s.name());
    v1::GetSessionResponse resp;
    ASSERT_TRUE(stub->GetSession(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.session().name(), s.name());
    EXPECT_EQ(resp.session().scene().particle_spacing(), 0.05);
  }
  {  // Step by count.
    grpc::ClientContext ctx;
    v1::StepSessionRequest req;
    req.set_name(s.name());
    req.set_steps(50);
    v1::StepSessionResponse resp;
    ASSERT_TRUE(stub->StepSession(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.steps_taken(), 50);
    EXPECT_EQ(resp.diagnostics().step(), 50);
    EXPECT_GT(resp.diagnostics().time(), 0);
    EXPECT_GT(resp.diagnostics().max_speed(), 0);
    EXPECT_FALSE(resp.truncated());
    // What set the step: an adaptive bound, and a particle of the scene inside its tank.
    const v1::Diagnostics& d = resp.diagnostics();
    EXPECT_TRUE(d.dt_reason() == v1::DT_REASON_ACOUSTIC || d.dt_reason() == v1::DT_REASON_FORCE)
        << d.DebugString();
    EXPECT_GE(d.dt_acoustic(), d.dt());
    EXPECT_GE(d.dt_particle(), 0);
    EXPECT_LT(d.dt_particle(), d.num_fluid());
    EXPECT_GT(d.dt_particle_position().x(), 0);
    EXPECT_LT(d.dt_particle_position().x(), 5);
    EXPECT_GT(d.dt_particle_position().y(), 0);
    EXPECT_LT(d.dt_particle_position().y(), 3);
  }
  {  // Step to a time: lands on it exactly.
    grpc::ClientContext ctx;
    v1::StepSessionRequest req;
    req.set_name(s.name());
    req.set_until_time(0.05);
    v1::StepSessionResponse resp;
    ASSERT_TRUE(stub->StepSession(&ctx, req, &resp).ok());
    EXPECT_NEAR(resp.diagnostics().time(), 0.05, 1e-12);
    EXPECT_EQ(resp.state(), v1::SESSION_STATE_READY);
  }
  {  // Snapshot: positions of every fluid particle, inside the tank, in id order.
    v1::FrameRequestOptions opt;
    opt.add_fields(v1::FIELD_POSITION);
    opt.add_fields(v1::FIELD_ID);
    opt.add_fields(v1::FIELD_DENSITY);
    auto f = get_frame(stub.get(), s.name(), opt);
    ASSERT_TRUE(f.ok()) << f.status();
    ASSERT_EQ(f->num_particles, 800);
    EXPECT_NEAR(f->header.time(), 0.05, 1e-12);
    for (int64_t i = 0; i < f->num_particles; ++i) {
      EXPECT_EQ(f->id[i], static_cast<uint32_t>(i));
      EXPECT_GE(f->position[2 * i], -0.03);
      EXPECT_LE(f->position[2 * i + 1], 3.03);
      EXPECT_GT(f->density[i], 500);
    }
    EXPECT_TRUE(f->velocity.empty()) << "only the requested fields are sent";
  }
  {  // Stream: 4 frames every 0.01 s of simulated time.
    grpc::ClientContext ctx;
    v1::StreamFramesRequest req;
    req.set_name(s.name());
    req.set_every_time(0.01);
    req.set_max_frames(4);
    auto reader = stub->StreamFrames(&ctx, req);
    v1::StreamFramesResponse msg;
    client::FrameAssembler asm_;
    std::vector<double> times;
    while (reader->Read(&msg)) {
      auto r = asm_.add(msg.chunk());
      ASSERT_TRUE(r.ok()) << r.status();
      if (*r) times.push_back((*r)->header.time());
    }
    ASSERT_TRUE(reader->Finish().ok());
    ASSERT_EQ(times.size(), 4u);
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(times[k], 0.05 + 0.01 * k, 1e-9);
  }
  {  // List has it.
    grpc::ClientContext ctx;
    v1::ListSessionsResponse resp;
    ASSERT_TRUE(stub->ListSessions(&ctx, v1::ListSessionsRequest(), &resp).ok());
    ASSERT_EQ(resp.sessions_size(), 1);
    EXPECT_EQ(resp.sessions(0).name(), s.name());
    EXPECT_NEAR(resp.sessions(0).diagnostics().time(), 0.08, 1e-9);
  }
  {  // Reset: back to t = 0.
    grpc::ClientContext ctx;
    v1::ResetSessionRequest req;
    req.set_name(s.name());
    v1::ResetSessionResponse resp;
    ASSERT_TRUE(stub->ResetSession(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.session().diagnostics().step(), 0);
    EXPECT_EQ(resp.session().diagnostics().time(), 0);
  }
  {  // Delete, then it is gone.
    grpc::ClientContext ctx;
    v1::DeleteSessionRequest req;
    req.set_name(s.name());
    v1::DeleteSessionResponse resp;
    ASSERT_TRUE(stub->DeleteSession(&ctx, req, &resp).ok());
    grpc::ClientContext ctx2;
    v1::GetSessionRequest get;
    get.set_name(s.name());
    v1::GetSessionResponse got;
    EXPECT_EQ(stub->GetSession(&ctx2, get, &got).error_code(), grpc::StatusCode::NOT_FOUND);
  }
  {  // Server info.
    grpc::ClientContext ctx;
    v1::GetServerInfoResponse info;
    ASSERT_TRUE(stub->GetServerInfo(&ctx, v1::GetServerInfoRequest(), &info).ok());
    EXPECT_FALSE(info.version().empty());
    EXPECT_EQ(info.dimensions_size(), 2);
    EXPECT_EQ(info.encodings_size(), 3);
    EXPECT_EQ(info.sessions(), 0);
    EXPECT_EQ(info.limits().max_sessions(), 64);
  }
  EXPECT_EQ(sphd.stop(), 0) << sphd.log();
}

struct BadCase {
  const char* name;
  std::function<grpc::Status(v1::SimulationService::Stub*, const std::string& session)> call;
  grpc::StatusCode code;
  const char* must_contain;
};

TEST(Service, InvalidRequestsGetTheRightCodeAndNameTheField) {
  SphdProcess sphd({"--max_steps_per_call", "1000"});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  v1::Session s;
  ASSERT_TRUE(create(stub.get(), small_dam_break(0.1), &s).ok());

  auto step = [](v1::SimulationService::Stub* st, v1::StepSessionRequest req) {
    grpc::ClientContext ctx;
    v1::StepSessionResponse resp;
    return st->StepSession(&ctx, req, &resp);
  };
  auto stream = [](v1::SimulationService::Stub* st, v1::StreamFramesRequest req) {
    grpc::ClientContext ctx;
    auto r = st->StreamFrames(&ctx, req);
    v1::StreamFramesResponse msg;
    while (r->Read(&msg)) {
    }
    return r->Finish();
  };
  const std::vector<BadCase> cases = {
      {"unknown session",
       [&](auto* st, auto&) {
         v1::StepSessionRequest r;
         r.set_name("sessions/000000000000");
         r.set_steps(1);
         return step(st, r);
       },
       grpc::StatusCode::NOT_FOUND, "sessions/000000000000"},
      {"malformed name",
       [&](auto* st, auto&) {
         v1::StepSessionRequest r;
         r.set_name("foo");
         r.set_steps(1);
         return step(st, r);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "name:"},
      {"no step target",
       [&](auto* st, auto& n) {
         v1::StepSessionRequest r;
         r.set_name(n);
         return step(st, r);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "until:"},
      {"too many steps",
       [&](auto* st, auto& n) {
         v1::StepSessionRequest r;
         r.set_name(n);
         r.set_steps(1001);
         return step(st, r);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "max_steps_per_call"},
      {"until_time in the past",
       [&](auto* st, auto& n) {
         v1::StepSessionRequest r;
         r.set_name(n);
         r.set_until_time(-1);
         return step(st, r);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "until_time:"},
      {"bad scene field",
       [&](auto* st, auto&) {
         v1::Scene sc = small_dam_break(0.1);
         sc.mutable_fluid()->mutable_equation_of_state()->mutable_tait()->set_sound_speed(-3);
         return create(st, sc, nullptr);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "fluid.equation_of_state.tait.sound_speed"},
      {"bad block",
       [&](auto* st, auto&) {
         v1::Scene sc = small_dam_break(0.1);
         sc.mutable_fluid_blocks(0)->mutable_shape()->mutable_box()->mutable_hi()->set_x(99);
         return create(st, sc, nullptr);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "fluid_blocks[0].shape.box"},
      {"missing scene",
       [&](auto* st, auto&) {
         grpc::ClientContext ctx;
         v1::CreateSessionResponse resp;
         return st->CreateSession(&ctx, v1::CreateSessionRequest(), &resp);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "scene"},
      {"unknown frame field",
       [&](auto* st, auto& n) {
         v1::StreamFramesRequest r;
         r.set_name(n);
         r.set_every_steps(1);
         r.set_max_frames(1);
         r.mutable_frame()->add_fields(static_cast<v1::Field>(42));
         return stream(st, r);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "frame.fields[0]"},
      {"no cadence",
       [&](auto* st, auto& n) {
         v1::StreamFramesRequest r;
         r.set_name(n);
         r.set_max_frames(1);
         return stream(st, r);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "every_time"},
      {"no end",
       [&](auto* st, auto& n) {
         v1::StreamFramesRequest r;
         r.set_name(n);
         r.set_every_steps(5);
         return stream(st, r);
       },
       grpc::StatusCode::INVALID_ARGUMENT, "max_frames"},
  };
  for (const BadCase& c : cases) {
    const grpc::Status st = c.call(stub.get(), s.name());
    EXPECT_EQ(st.error_code(), c.code) << c.name << ": " << st.error_message();
    EXPECT_NE(st.error_message().find(c.must_contain), std::string::npos)
        << c.name << ": " << st.error_message();
  }
  // The server kept serving throughout.
  grpc::ClientContext ctx;
  v1::GetServerInfoResponse info;
  EXPECT_TRUE(stub->GetServerInfo(&ctx, v1::GetServerInfoRequest(), &info).ok());
}

TEST(Service, LimitsGiveResourceExhaustedNamingTheLimit) {
  SphdProcess sphd({"--max_sessions", "2", "--max_particles_per_session", "5000",
                    "--max_total_particles", "6000"});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  grpc::Status st = create(stub.get(), small_dam_break(0.01), nullptr);  // ~20k fluid
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(st.error_message().find("max_particles_per_session"), std::string::npos)
      << st.error_message();
  v1::Session a;
  ASSERT_TRUE(create(stub.get(), small_dam_break(0.04), &a).ok());  // 1250 fluid + solids
  const int64_t n = a.facts().num_fluid() + a.facts().num_solid();
  ASSERT_LT(2 * n, 6000 + n);
  ASSERT_TRUE(create(stub.get(), small_dam_break(0.04), nullptr).ok());
  st = create(stub.get(), small_dam_break(0.04), nullptr);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(st.error_message().find("max_sessions"), std::string::npos) << st.error_message();
}

TEST(Service, DivergedSessionIsFailedPreconditionUntilReset) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  v1::Scene sc = small_dam_break(0.05);
  sc.mutable_time_step()->mutable_fixed()->set_dt(0.01);  // ~40x the acoustic limit
  v1::Session s;
  ASSERT_TRUE(create(stub.get(), sc, &s).ok());
  grpc::ClientContext ctx;
  v1::StepSessionRequest req;
  req.set_name(s.name());
  req.set_steps(1000);
  v1::StepSessionResponse resp;
  ASSERT_TRUE(stub->StepSession(&ctx, req, &resp).ok());
  EXPECT_LT(resp.steps_taken(), 1000);
  EXPECT_EQ(resp.state(), v1::SESSION_STATE_DIVERGED);
  EXPECT_NE(resp.diagnosis().check(), v1::DIVERGENCE_CHECK_UNSPECIFIED);
  EXPECT_FALSE(resp.diagnosis().message().empty());
  grpc::ClientContext ctx2;
  grpc::Status st = stub->StepSession(&ctx2, req, &resp);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(st.error_message().find("diverged"), std::string::npos);
  // No NaN handed out.
  v1::FrameRequestOptions opt;
  opt.add_fields(v1::FIELD_POSITION);
  opt.add_fields(v1::FIELD_VELOCITY);
  auto f = get_frame(stub.get(), s.name(), opt);
  ASSERT_TRUE(f.ok()) << f.status();
  for (float x : f->position) ASSERT_TRUE(std::isfinite(x));
  for (float x : f->velocity) ASSERT_TRUE(std::isfinite(x));
}

// With continuity density the state has densities from t = 0 but no pressures until the first
// step: a frame at t = 0 (and after a reset) gives the pressures of those densities, not a read
// past the end of an empty array.
TEST(Service, ContinuityDensityFrameAtTimeZeroHasItsPressures) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  scenes::DamBreakOptions o;
  o.spacing = 0.05;
  Scene scene = scenes::dam_break_2d(o);
  scene.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  scene.fluid_blocks[0].hydrostatic = true;  // densities above rho0 at depth, pressures > 0
  v1::Session s;
  ASSERT_TRUE(create(stub.get(), convert::scene_to_proto(scene), &s).ok());
  v1::FrameRequestOptions opt;
  opt.add_fields(v1::FIELD_POSITION);
  opt.add_fields(v1::FIELD_DENSITY);
  opt.add_fields(v1::FIELD_PRESSURE);
  auto f = get_frame(stub.get(), s.name(), opt);
  ASSERT_TRUE(f.ok()) << f.status();
  const size_t n = static_cast<size_t>(s.facts().num_fluid());
  ASSERT_GE(f->pressure.size(), n);
  float p_max = 0;
  for (size_t i = 0; i < n; ++i) {
    ASSERT_TRUE(std::isfinite(f->pressure[i]) && std::isfinite(f->density[i]));
    // The bottom of the 2 m column: rho0 g H = 19.6 kPa at most.
    ASSERT_LE(f->pressure[i], 1000 * 9.81 * 2.0 * 1.01);
    p_max = std::max(p_max, f->pressure[i]);
  }
  EXPECT_GT(p_max, 0.9 * 1000 * 9.81 * 2.0);
}

TEST(Service, DeadlineAndCancellationStopStepping) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  v1::Session s;
  ASSERT_TRUE(create(stub.get(), small_dam_break(0.02), &s).ok());
  {  // A deadline of 300 ms on a call that would take minutes: truncated, state consistent.
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(300));
    v1::StepSessionRequest req;
    req.set_name(s.name());
    req.set_steps(1000000);
    v1::StepSessionResponse resp;
    const auto t0 = std::chrono::steady_clock::now();
    grpc::Status st = stub->StepSession(&ctx, req, &resp);
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_LT(secs, 1.0);
    EXPECT_TRUE(st.ok() || st.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED)
        << st.error_message();
    if (st.ok()) {
      EXPECT_TRUE(resp.truncated());
      EXPECT_GT(resp.steps_taken(), 0);
    }
  }
  {  // Cancel from another thread.
    grpc::ClientContext ctx;
    v1::StepSessionRequest req;
    req.set_name(s.name());
    req.set_steps(1000000);
    v1::StepSessionResponse resp;
    std::thread canceller([&] {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      ctx.TryCancel();
    });
    grpc::Status st = stub->StepSession(&ctx, req, &resp);
    canceller.join();
    EXPECT_EQ(st.error_code(), grpc::StatusCode::CANCELLED);
  }
  // The session is consistent and usable at once.
  const auto t0 = std::chrono::steady_clock::now();
  grpc::ClientContext ctx;
  v1::StepSessionRequest req;
  req.set_name(s.name());
  req.set_steps(5);
  v1::StepSessionResponse resp;
  ASSERT_TRUE(stub->StepSession(&ctx, req, &resp).ok());
  EXPECT_EQ(resp.steps_taken(), 5);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0)
      << "the cancelled job released the session";
}

TEST(Service, BearerTokenRequiredAndTheRightOneAccepted) {
  SphdProcess sphd({}, {"SPHD_AUTH_TOKEN=s3cret"});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  for (const char* token : {"", "Bearer wrong", "s3cret"}) {
    grpc::ClientContext ctx;
    if (*token) ctx.AddMetadata("authorization", token);
    v1::ListSessionsResponse resp;
    grpc::Status st = stub->ListSessions(&ctx, v1::ListSessionsRequest(), &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAUTHENTICATED) << token;
  }
  {
    grpc::ClientContext ctx;
    v1::CreateSessionResponse resp;
    v1::CreateSessionRequest req;
    *req.mutable_scene() = small_dam_break(0.1);
    EXPECT_EQ(stub->CreateSession(&ctx, req, &resp).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  grpc::ClientContext ok;
  ok.AddMetadata("authorization", "Bearer s3cret");
  v1::ListSessionsResponse resp;
  EXPECT_TRUE(stub->ListSessions(&ok, v1::ListSessionsRequest(), &resp).ok());
}

// Every RPC of sph.v1.SimulationService, with no token, a wrong one, the right one without
// "Bearer " and a longer one: UNAUTHENTICATED, and the session they name is left as it was.
TEST(Service, EveryRpcRefusesMissingAndWrongTokensAndTouchesNothing) {
  SphdProcess sphd({}, {"SPHD_AUTH_TOKEN=s3cret"});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  auto authed = [](grpc::ClientContext* ctx) { ctx->AddMetadata("authorization", "Bearer s3cret"); };
  std::string name;
  {
    grpc::ClientContext ctx;
    authed(&ctx);
    v1::CreateSessionRequest req;
    *req.mutable_scene() = small_dam_break(0.1);
    v1::CreateSessionResponse resp;
    ASSERT_TRUE(stub->CreateSession(&ctx, req, &resp).ok());
    name = resp.session().name();
  }
  using Call = std::function<grpc::Status(grpc::ClientContext*)>;
  const std::vector<std::pair<const char*, Call>> calls = {
      {"CreateSession",
       [&](grpc::ClientContext* ctx) {
         v1::CreateSessionRequest req;
         *req.mutable_scene() = small_dam_break(0.1);
         v1::CreateSessionResponse resp;
         return stub->CreateSession(ctx, req, &resp);
       }},
      {"GetSession",
       [&](grpc::ClientContext* ctx) {
         v1::GetSessionRequest req;
         req.set_name(name);
         v1::GetSessionResponse resp;
         return stub->GetSession(ctx, req, &resp);
       }},
      {"ListSessions",
       [&](grpc::ClientContext* ctx) {
         v1::ListSessionsResponse resp;
         return stub->ListSessions(ctx, v1::ListSessionsRequest(), &resp);
       }},
      {"DeleteSession",
       [&](grpc::ClientContext* ctx) {
         v1::DeleteSessionRequest req;
         req.set_name(name);
         v1::DeleteSessionResponse resp;
         return stub->DeleteSession(ctx, req, &resp);
       }},
      {"ResetSession",
       [&](grpc::ClientContext* ctx) {
         v1::ResetSessionRequest req;
         req.set_name(name);
         v1::ResetSessionResponse resp;
         return stub->ResetSession(ctx, req, &resp);
       }},
      {"StepSession",
       [&](grpc::ClientContext* ctx) {
         v1::StepSessionRequest req;
         req.set_name(name);
         req.set_steps(3);
         v1::StepSessionResponse resp;
         return stub->StepSession(ctx, req, &resp);
       }},
      {"StreamFrames",
       [&](grpc::ClientContext* ctx) {
         v1::StreamFramesRequest req;
         req.set_name(name);
         req.set_every_steps(1);
         req.set_max_frames(2);
         req.mutable_frame()->add_fields(v1::FIELD_POSITION);
         auto reader = stub->StreamFrames(ctx, req);
         v1::StreamFramesResponse resp;
         int got = 0;
         while (reader->Read(&resp)) ++got;
         EXPECT_EQ(got, 0) << "StreamFrames sent data without a valid token";
         return reader->Finish();
       }},
      {"GetFrame",
       [&](grpc::ClientContext* ctx) {
         v1::GetFrameRequest req;
         req.set_name(name);
         req.mutable_frame()->add_fields(v1::FIELD_POSITION);
         auto reader = stub->GetFrame(ctx, req);
         v1::GetFrameResponse resp;
         int got = 0;
         while (reader->Read(&resp)) ++got;
         EXPECT_EQ(got, 0) << "GetFrame sent data without a valid token";
         return reader->Finish();
       }},
      {"GetProbes",
       [&](grpc::ClientContext* ctx) {
         v1::GetProbesRequest req;
         req.set_name(name);
         v1::GetProbesResponse resp;
         return stub->GetProbes(ctx, req, &resp);
       }},
      {"GetServerInfo",
       [&](grpc::ClientContext* ctx) {
         v1::GetServerInfoResponse resp;
         return stub->GetServerInfo(ctx, v1::GetServerInfoRequest(), &resp);
       }},
      {"CheckpointSession",
       [&](grpc::ClientContext* ctx) {
         v1::CheckpointSessionRequest req;
         req.set_name(name);
         auto reader = stub->CheckpointSession(ctx, req);
         v1::CheckpointSessionResponse resp;
         int got = 0;
         while (reader->Read(&resp)) ++got;
         EXPECT_EQ(got, 0) << "CheckpointSession sent data without a valid token";
         return reader->Finish();
       }},
      {"RestoreSession",
       [&](grpc::ClientContext* ctx) {
         v1::RestoreSessionResponse resp;
         auto writer = stub->RestoreSession(ctx, &resp);
         v1::RestoreSessionRequest req;
         req.set_data(std::string(64, 'x'));
         writer->Write(req);
         writer->WritesDone();
         return writer->Finish();
       }},
      {"ForkSession",
       [&](grpc::ClientContext* ctx) {
         v1::ForkSessionRequest req;
         req.set_name(name);
         v1::ForkSessionResponse resp;
         return stub->ForkSession(ctx, req, &resp);
       }},
      {"SaveSession",
       [&](grpc::ClientContext* ctx) {
         v1::SaveSessionRequest req;
         req.set_name(name);
         v1::SaveSessionResponse resp;
         return stub->SaveSession(ctx, req, &resp);
       }},
  };
  // Every method of the service is in the list above.
  const google::protobuf::ServiceDescriptor* service =
      google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(
          v1::SimulationService::service_full_name());
  ASSERT_NE(service, nullptr);
  EXPECT_EQ(static_cast<size_t>(service->method_count()), calls.size());
  for (const char* token : {"", "Bearer wrong", "s3cret", "Bearer s3cretX", "bearer s3cret"}) {
    for (const auto& [method, call] : calls) {
      grpc::ClientContext ctx;
      if (*token) ctx.AddMetadata("authorization", token);
      ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
      const grpc::Status st = call(&ctx);
      EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAUTHENTICATED)
          << method << " with token '" << token << "': " << st.error_message();
    }
  }
  // Nothing happened: one session, still at step 0, and the right token works on it.
  grpc::ClientContext lctx;
  authed(&lctx);
  v1::ListSessionsResponse list;
  ASSERT_TRUE(stub->ListSessions(&lctx, v1::ListSessionsRequest(), &list).ok());
  ASSERT_EQ(list.sessions_size(), 1);
  EXPECT_EQ(list.sessions(0).name(), name);
  EXPECT_EQ(list.sessions(0).diagnostics().step(), 0);
  grpc::ClientContext sctx;
  authed(&sctx);
  v1::StepSessionRequest sreq;
  sreq.set_name(name);
  sreq.set_steps(3);
  v1::StepSessionResponse sresp;
  ASSERT_TRUE(stub->StepSession(&sctx, sreq, &sresp).ok());
  EXPECT_EQ(sresp.steps_taken(), 3);
}

TEST(Service, SigtermDuringAStreamEndsItCleanlyAndExitsZero) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  v1::Session s;
  ASSERT_TRUE(create(stub.get(), small_dam_break(0.02), &s).ok());
  grpc::ClientContext ctx;
  v1::StreamFramesRequest req;
  req.set_name(s.name());
  req.set_every_steps(5);
  req.set_max_frames(1000000);
  auto reader = stub->StreamFrames(&ctx, req);
  v1::StreamFramesResponse msg;
  ASSERT_TRUE(reader->Read(&msg));
  const auto t0 = std::chrono::steady_clock::now();
  std::thread term([&] { EXPECT_EQ(sphd.stop(SIGTERM), 0); });
  while (reader->Read(&msg)) {
  }
  grpc::Status st = reader->Finish();
  term.join();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << st.error_message();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 6.0);
}

TEST(Service, OversizedAndHugeScenesAreRefusedAndTheServerKeepsServing) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  {  // A 6 MB request: past the 4 MiB receive limit.
    v1::Scene sc = small_dam_break(0.1);
    for (int i = 0; i < 120000; ++i) {
      v1::SolidBox* b = sc.add_obstacles();
      b->mutable_box()->mutable_lo()->set_x(1 + i * 1e-6);
      b->mutable_box()->mutable_hi()->set_x(2);
      b->mutable_box()->mutable_hi()->set_y(0.1);
    }
    grpc::Status st = create(stub.get(), sc, nullptr);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  }
  {  // Within the size limit but too many obstacles.
    v1::Scene sc = small_dam_break(0.1);
    for (int i = 0; i < 300; ++i) {
      v1::SolidBox* b = sc.add_obstacles();
      b->mutable_box()->mutable_lo()->set_x(2);
      b->mutable_box()->mutable_hi()->set_x(2.1);
      b->mutable_box()->mutable_hi()->set_y(0.1);
    }
    grpc::Status st = create(stub.get(), sc, nullptr);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(st.error_message().find("obstacles: at most"), std::string::npos)
        << st.error_message();
  }
  {  // A billion particles: refused from the estimate, before anything is allocated.
    v1::Scene sc = small_dam_break(0.0001);
    grpc::Status st = create(stub.get(), sc, nullptr);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  }
  v1::Session s;
  EXPECT_TRUE(create(stub.get(), small_dam_break(0.1), &s).ok());
  {  // The column in a domain 1000x its tank (5 km x 3 km, 1.5e9 cells of h): a sparse grid,
     // estimated and stepped like the tank.
    v1::Scene sc = convert::scene_to_proto(scenes::in_large_domain(
        [] {
          scenes::DamBreakOptions o;
          o.spacing = 0.1;
          return scenes::dam_break_2d(o);
        }(),
        1000));
    v1::Session big;
    grpc::Status st = create(stub.get(), sc, &big);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_LT(big.facts().estimated_bytes(), 1 << 20);
    grpc::ClientContext ctx;
    v1::StepSessionRequest req;
    req.set_name(big.name());
    req.set_steps(20);
    v1::StepSessionResponse resp;
    ASSERT_TRUE(stub->StepSession(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.steps_taken(), 20);
    EXPECT_EQ(resp.state(), v1::SESSION_STATE_READY);
  }
}

TEST(Service, IdleSessionsExpire) {
  SphdProcess sphd({"--idle_timeout", "1"});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  v1::Session s;
  ASSERT_TRUE(create(stub.get(), small_dam_break(0.1), &s).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(2600));
  grpc::ClientContext ctx;
  v1::GetSessionRequest req;
  req.set_name(s.name());
  v1::GetSessionResponse resp;
  EXPECT_EQ(stub->GetSession(&ctx, req, &resp).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(sphd.log().find(s.name() + " expired"), std::string::npos) << sphd.log();
}

TEST(Service, ServesOverTls) {
  const std::string dir = ::testing::TempDir() + "/sphd-tls";
  std::filesystem::create_directories(dir);
  const std::string cert = dir + "/cert.pem", key = dir + "/key.pem";
  const std::string cmd =
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
      "-addext subjectAltName=IP:127.0.0.1,DNS:localhost -keyout " +
      key + " -out " + cert + " 2>/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << "openssl could not make a test certificate";
  SphdProcess sphd({"--tls_cert_file", cert, "--tls_key_file", key});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  std::ifstream f(cert);
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = std::string(std::istreambuf_iterator<char>(f), {});
  auto secure = v1::SimulationService::NewStub(
      grpc::CreateChannel(sphd.address(), grpc::SslCredentials(ssl)));
  grpc::ClientContext ctx;
  v1::GetServerInfoResponse info;
  grpc::Status st = secure->GetServerInfo(&ctx, v1::GetServerInfoRequest(), &info);
  EXPECT_TRUE(st.ok()) << st.error_message();
  // A plaintext client cannot talk to it.
  grpc::ClientContext ctx2;
  ctx2.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(2));
  EXPECT_FALSE(sphd.stub()->GetServerInfo(&ctx2, v1::GetServerInfoRequest(), &info).ok());
}

}  // namespace
}  // namespace sph
