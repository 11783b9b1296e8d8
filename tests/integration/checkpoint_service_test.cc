// CheckpointSession, RestoreSession, CreateSession from a checkpoint and ForkSession against the
// real sphd on a loopback port: a run checkpointed, the server restarted, restored on a new
// server and stepped on is bit for bit the run that never stopped; checkpoints larger than
// gRPC's default 4 MiB message travel in pieces both ways; the limits and the bearer token hold
// for the new calls; bad files are refused with INVALID_ARGUMENT naming what is wrong.
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <string>

#include "client/frame_decoder.h"
#include "server/scenes/example_scenes.h"
#include "server/service/checkpoint.h"
#include "server/convert/convert.h"
#include "tests/integration/sphd_process.h"

namespace sph {
namespace {

using testing::SphdProcess;
using Stub = v1::SimulationService::Stub;

v1::Scene dam_break(double spacing, bool probes = true) {
  scenes::DamBreakOptions o;
  o.spacing = spacing;
  Scene s = scenes::dam_break_2d(o);
  s.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  if (probes) {
    s.probes.push_back({"front", FrontProbe{}});
    s.probes.push_back({"p_wall", PressureProbe{{0.05, 0.1, 0}}});
    s.probe_every_steps = 4;
  }
  return convert::scene_to_proto(s);
}

struct Context {
  explicit Context(const std::string& token = "") {
    if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
  }
  grpc::ClientContext ctx;
};

v1::Session create(Stub* stub, const v1::Scene& scene) {
  Context c;
  v1::CreateSessionRequest req;
  *req.mutable_scene() = scene;
  v1::CreateSessionResponse resp;
  const grpc::Status st = stub->CreateSession(&c.ctx, req, &resp);
  EXPECT_TRUE(st.ok()) << st.error_message();
  return resp.session();
}

void step(Stub* stub, const std::string& name, int64_t steps) {
  Context c;
  v1::StepSessionRequest req;
  req.set_name(name);
  req.set_steps(steps);
  v1::StepSessionResponse resp;
  const grpc::Status st = stub->StepSession(&c.ctx, req, &resp);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(resp.steps_taken(), steps);
}

// The checkpoint file; `pieces` counts the messages and `largest` the largest piece.
grpc::Status checkpoint(Stub* stub, const std::string& name, std::string* file,
                        int* pieces = nullptr, size_t* largest = nullptr,
                        const std::string& token = "") {
  Context c(token);
  v1::CheckpointSessionRequest req;
  req.set_name(name);
  auto reader = stub->CheckpointSession(&c.ctx, req);
  v1::CheckpointSessionResponse msg;
  file->clear();
  int n = 0;
  size_t big = 0;
  while (reader->Read(&msg)) {
    EXPECT_EQ(msg.offset(), static_cast<int64_t>(file->size()));
    *file += msg.data();
    big = std::max(big, msg.data().size());
    if (n == 0) {
      EXPECT_EQ(msg.format_version(), 2);
    }
    ++n;
    EXPECT_LE(static_cast<int64_t>(file->size()), msg.total_bytes());
  }
  if (pieces) *pieces = n;
  if (largest) *largest = big;
  return reader->Finish();
}

// RestoreSession in pieces of `piece` bytes.
grpc::Status restore(Stub* stub, const std::string& file, v1::Session* out,
                     const std::string& session_id = "", size_t piece = 64 << 10,
                     const std::string& token = "") {
  Context c(token);
  v1::RestoreSessionResponse resp;
  auto writer = stub->RestoreSession(&c.ctx, &resp);
  for (size_t at = 0; at < file.size() || at == 0; at += piece) {
    v1::RestoreSessionRequest msg;
    if (at == 0) msg.set_session_id(session_id);
    msg.set_data(file.substr(at, piece));
    if (!writer->Write(msg)) break;
    if (file.empty()) break;
  }
  writer->WritesDone();
  const grpc::Status st = writer->Finish();
  if (out) *out = resp.session();
  return st;
}

// Everything a client sees: a frame of every field (fluid and solids), the diagnostics (less the
// wall time) and every probe sample.
struct Seen {
  client::DecodedFrame frame;
  std::string diagnostics, probes;
};

Seen see(Stub* stub, const std::string& name) {
  Seen out;
  {
    Context c;
    v1::GetFrameRequest req;
    req.set_name(name);
    for (v1::Field f : {v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_DENSITY,
                        v1::FIELD_PRESSURE, v1::FIELD_KIND, v1::FIELD_ID}) {
      req.mutable_frame()->add_fields(f);
    }
    req.mutable_frame()->set_particles(v1::PARTICLE_SET_ALL);
    auto reader = stub->GetFrame(&c.ctx, req);
    v1::GetFrameResponse msg;
    client::FrameAssembler assembler;
    while (reader->Read(&msg)) {
      auto f = assembler.add(msg.chunk());
      EXPECT_TRUE(f.ok()) << f.status();
      if (f.ok() && *f) out.frame = std::move(**f);
    }
    EXPECT_TRUE(reader->Finish().ok());
  }
  {
    Context c;
    v1::GetSessionRequest req;
    req.set_name(name);
    v1::GetSessionResponse resp;
    EXPECT_TRUE(stub->GetSession(&c.ctx, req, &resp).ok());
    v1::Diagnostics d = resp.session().diagnostics();
    d.clear_step_wall_seconds();
    out.diagnostics = d.SerializeAsString();
  }
  {
    Context c;
    v1::GetProbesRequest req;
    req.set_name(name);
    v1::GetProbesResponse resp;
    EXPECT_TRUE(stub->GetProbes(&c.ctx, req, &resp).ok());
    out.probes = resp.samples().SerializeAsString();
  }
  return out;
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

void expect_same(const Seen& a, const Seen& b) {
  ASSERT_GT(a.frame.num_particles, 0);
  ASSERT_EQ(a.frame.num_particles, b.frame.num_particles);
  EXPECT_EQ(a.frame.header.step(), b.frame.header.step());
  EXPECT_EQ(a.frame.header.time(), b.frame.header.time());
  EXPECT_TRUE(same_bits(a.frame.position, b.frame.position));
  EXPECT_TRUE(same_bits(a.frame.velocity, b.frame.velocity));
  EXPECT_TRUE(same_bits(a.frame.density, b.frame.density));
  EXPECT_TRUE(same_bits(a.frame.pressure, b.frame.pressure));
  EXPECT_TRUE(same_bits(a.frame.kind, b.frame.kind));
  EXPECT_TRUE(same_bits(a.frame.id, b.frame.id));
  EXPECT_EQ(a.diagnostics, b.diagnostics);
  EXPECT_EQ(a.probes, b.probes);
}

// The sections of two checkpoints (the state in double precision), byte for byte.
void expect_same_state(const std::string& a, const std::string& b) {
  auto fa = service::read_checkpoint_file(a);
  auto fb = service::read_checkpoint_file(b);
  ASSERT_TRUE(fa.ok()) << fa.status();
  ASSERT_TRUE(fb.ok()) << fb.status();
  ASSERT_EQ(fa->sections.size(), fb->sections.size());
  for (const auto& [name, bytes] : fa->sections) {
    EXPECT_TRUE(bytes == fb->sections.at(name)) << name;
  }
  EXPECT_EQ(fa->header.step(), fb->header.step());
  EXPECT_EQ(fa->header.time(), fb->header.time());
  EXPECT_EQ(fa->header.rho_dt(), fb->header.rho_dt());
}

TEST(CheckpointService, AServerRestartInTheMiddleChangesNoBit) {
  std::string file, straight_file;
  Seen straight;
  std::string first_name;
  {
    SphdProcess a({"--threads_per_session", "1"});
    ASSERT_TRUE(a.started()) << a.log();
    auto stub = a.stub();
    const v1::Session s = create(stub.get(), dam_break(0.04));
    first_name = s.name();
    step(stub.get(), s.name(), 30);
    ASSERT_TRUE(checkpoint(stub.get(), s.name(), &file).ok());
    step(stub.get(), s.name(), 50);  // the run that never stops
    straight = see(stub.get(), s.name());
    ASSERT_TRUE(checkpoint(stub.get(), s.name(), &straight_file).ok());
    EXPECT_EQ(a.stop(), 0);
  }
  SphdProcess b({"--threads_per_session", "2", "--core_budget", "2"});
  ASSERT_TRUE(b.started()) << b.log();
  auto stub = b.stub();
  v1::Session r;
  const grpc::Status st = restore(stub.get(), file, &r, "", 1000);  // many small pieces
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(r.parent(), first_name);
  EXPECT_EQ(r.parent_step(), 30);
  EXPECT_EQ(r.diagnostics().step(), 30);
  EXPECT_EQ(r.scene().SerializeAsString(), dam_break(0.04).SerializeAsString());
  step(stub.get(), r.name(), 50);
  expect_same(straight, see(stub.get(), r.name()));
  std::string restored_file;
  ASSERT_TRUE(checkpoint(stub.get(), r.name(), &restored_file).ok());
  expect_same_state(straight_file, restored_file);
}

TEST(CheckpointService, LargeCheckpointsTravelInPiecesBothWays) {
  // About 100k fluid particles: a checkpoint over gRPC's default 4 MiB message limit.
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  const v1::Session s = create(stub.get(), dam_break(0.0045, false));
  ASSERT_GT(s.facts().num_fluid(), 95000);
  step(stub.get(), s.name(), 2);
  std::string file;
  int pieces = 0;
  size_t largest = 0;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(checkpoint(stub.get(), s.name(), &file, &pieces, &largest).ok());
  const auto t1 = std::chrono::steady_clock::now();
  EXPECT_GT(file.size(), size_t{4} << 20);
  EXPECT_LE(largest, size_t{1} << 20);
  EXPECT_EQ(pieces, static_cast<int>((file.size() + (1 << 20) - 1) >> 20));
  // Whole in one CreateSession it passes the server's receive limit; RestoreSession takes it.
  {
    Context c;
    v1::CreateSessionRequest req;
    req.set_checkpoint(file);
    v1::CreateSessionResponse resp;
    EXPECT_EQ(stub->CreateSession(&c.ctx, req, &resp).error_code(),
              grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  v1::Session r;
  const auto t2 = std::chrono::steady_clock::now();
  const grpc::Status st = restore(stub.get(), file, &r, "", 1 << 20);
  const auto t3 = std::chrono::steady_clock::now();
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(r.facts().num_fluid(), s.facts().num_fluid());
  EXPECT_EQ(r.diagnostics().step(), 2);
  std::printf(
      "checkpoint of %ld fluid + %ld solid particles: %zu bytes (%.1f per fluid particle) "
      "in %.3f s; restore %.3f s\n",
      static_cast<long>(s.facts().num_fluid()), static_cast<long>(s.facts().num_solid()),
      file.size(), static_cast<double>(file.size()) / s.facts().num_fluid(),
      std::chrono::duration<double>(t1 - t0).count(),
      std::chrono::duration<double>(t3 - t2).count());
}

TEST(CheckpointService, CreateSessionTakesASmallCheckpointWhole) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  const v1::Session s = create(stub.get(), dam_break(0.05));
  step(stub.get(), s.name(), 12);
  std::string file;
  ASSERT_TRUE(checkpoint(stub.get(), s.name(), &file).ok());
  Context c;
  v1::CreateSessionRequest req;
  req.set_checkpoint(file);
  req.set_session_id("from-file");
  v1::CreateSessionResponse resp;
  const grpc::Status st = stub->CreateSession(&c.ctx, req, &resp);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(resp.session().name(), "sessions/from-file");
  EXPECT_EQ(resp.session().diagnostics().step(), 12);
  step(stub.get(), s.name(), 10);
  step(stub.get(), resp.session().name(), 10);
  expect_same(see(stub.get(), s.name()), see(stub.get(), resp.session().name()));
  // The same id again: ALREADY_EXISTS, by either call.
  Context again;
  EXPECT_EQ(stub->CreateSession(&again.ctx, req, &resp).error_code(),
            grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_EQ(restore(stub.get(), file, nullptr, "from-file").error_code(),
            grpc::StatusCode::ALREADY_EXISTS);
}

TEST(CheckpointService, ForkBranchesARunBitwise) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  const v1::Session s = create(stub.get(), dam_break(0.05));
  step(stub.get(), s.name(), 20);
  Context c;
  v1::ForkSessionRequest req;
  req.set_name(s.name());
  req.set_session_id("branch");
  v1::ForkSessionResponse resp;
  ASSERT_TRUE(stub->ForkSession(&c.ctx, req, &resp).ok());
  EXPECT_EQ(resp.session().name(), "sessions/branch");
  EXPECT_EQ(resp.session().parent(), s.name());
  EXPECT_EQ(resp.session().parent_step(), 20);
  step(stub.get(), s.name(), 15);
  step(stub.get(), "sessions/branch", 15);
  expect_same(see(stub.get(), s.name()), see(stub.get(), "sessions/branch"));
  Context missing;
  req.set_name("sessions/nothing");
  req.clear_session_id();
  EXPECT_EQ(stub->ForkSession(&missing.ctx, req, &resp).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST(CheckpointService, BadFilesAreRefusedNamingWhatIsWrong) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  const v1::Session s = create(stub.get(), dam_break(0.05));
  std::string file;
  ASSERT_TRUE(checkpoint(stub.get(), s.name(), &file).ok());
  struct Case {
    std::string what, bytes, must_contain;
  };
  std::string flipped = file;
  flipped[file.size() - 3] ^= 0x20;
  std::string version = file;
  version[8] = 9;
  const std::vector<Case> cases = {
      {"empty", "", "truncated: 0 bytes"},
      {"not a checkpoint", "{\"dimension\": 2}", "not a sphd checkpoint"},
      {"truncated", file.substr(0, file.size() - 100), "truncated"},
      {"trailing bytes", file + std::string(5, 'x'), "bytes past the end its header announces"},
      {"corrupt section", flipped, "is corrupt: its CRC-32"},
      {"another version", version, "format version 9; this server reads version 2"},
  };
  for (const Case& c : cases) {
    for (bool whole : {false, true}) {
      grpc::Status st;
      if (whole) {
        Context ctx;
        v1::CreateSessionRequest req;
        req.set_checkpoint(c.bytes);
        v1::CreateSessionResponse resp;
        st = stub->CreateSession(&ctx.ctx, req, &resp);
      } else {
        st = restore(stub.get(), c.bytes, nullptr, "", 7);
      }
      EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
          << c.what << ": " << st.error_message();
      EXPECT_EQ(st.error_message().rfind("checkpoint: ", 0), 0u) << st.error_message();
      EXPECT_NE(st.error_message().find(c.must_contain), std::string::npos)
          << c.what << ": " << st.error_message();
    }
  }
  Context ctx;
  v1::CheckpointSessionRequest req;
  req.set_name("sessions/nothing");
  auto reader = stub->CheckpointSession(&ctx.ctx, req);
  v1::CheckpointSessionResponse msg;
  EXPECT_FALSE(reader->Read(&msg));
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
  // And the server kept serving.
  EXPECT_TRUE(restore(stub.get(), file, nullptr).ok());
}

TEST(CheckpointService, LimitsHoldForRestoreAndFork) {
  std::string file;
  int64_t bytes = 0;
  {
    SphdProcess sphd;
    ASSERT_TRUE(sphd.started()) << sphd.log();
    auto stub = sphd.stub();
    const v1::Session s = create(stub.get(), dam_break(0.05));
    bytes = s.facts().estimated_bytes();
    ASSERT_TRUE(checkpoint(stub.get(), s.name(), &file).ok());
    Context c;
    v1::GetServerInfoResponse info;
    ASSERT_TRUE(stub->GetServerInfo(&c.ctx, v1::GetServerInfoRequest(), &info).ok());
    EXPECT_EQ(info.limits().max_session_bytes(), int64_t{2} << 30);
    EXPECT_GT(info.limits().max_total_bytes(), 0);
    EXPECT_EQ(info.total_bytes(), bytes);
    EXPECT_EQ(info.checkpoint_format_version(), 2);
  }
  {  // One session at most: restore and fork are refused once it exists.
    SphdProcess sphd({"--max_sessions", "1"});
    ASSERT_TRUE(sphd.started()) << sphd.log();
    auto stub = sphd.stub();
    v1::Session r;
    ASSERT_TRUE(restore(stub.get(), file, &r).ok());
    grpc::Status st = restore(stub.get(), file, nullptr);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(st.error_message().find("max_sessions"), std::string::npos) << st.error_message();
    Context c;
    v1::ForkSessionRequest req;
    req.set_name(r.name());
    v1::ForkSessionResponse resp;
    st = stub->ForkSession(&c.ctx, req, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(st.error_message().find("max_sessions"), std::string::npos) << st.error_message();
  }
  {  // Bytes per session below the scene's estimate: refused from the header, naming both.
    SphdProcess sphd({"--max_session_bytes", std::to_string(bytes / 2)});
    ASSERT_TRUE(sphd.started()) << sphd.log();
    auto stub = sphd.stub();
    const grpc::Status st = restore(stub.get(), file, nullptr);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(st.error_message().find("max_session_bytes: the scene needs an estimated"),
              std::string::npos)
        << st.error_message();
    EXPECT_NE(st.error_message().find(std::to_string(bytes / 2)), std::string::npos)
        << st.error_message();
    Context c;
    v1::CreateSessionRequest req;
    *req.mutable_scene() = dam_break(0.05);
    v1::CreateSessionResponse resp;
    EXPECT_EQ(stub->CreateSession(&c.ctx, req, &resp).error_code(),
              grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  {  // Server-wide bytes: one fits, a fork of it does not.
    SphdProcess sphd({"--max_total_bytes", std::to_string(bytes * 3 / 2)});
    ASSERT_TRUE(sphd.started()) << sphd.log();
    auto stub = sphd.stub();
    v1::Session r;
    ASSERT_TRUE(restore(stub.get(), file, &r).ok());
    Context c;
    v1::ForkSessionRequest req;
    req.set_name(r.name());
    v1::ForkSessionResponse resp;
    const grpc::Status st = stub->ForkSession(&c.ctx, req, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(st.error_message().find("max_total_bytes"), std::string::npos) << st.error_message();
  }
}

TEST(CheckpointService, TheNewCallsNeedTheBearerToken) {
  SphdProcess sphd({}, {"SPHD_AUTH_TOKEN=s3cret"});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  v1::Session s;
  {
    Context c("s3cret");
    v1::CreateSessionRequest req;
    *req.mutable_scene() = dam_break(0.1);
    v1::CreateSessionResponse resp;
    ASSERT_TRUE(stub->CreateSession(&c.ctx, req, &resp).ok());
    s = resp.session();
  }
  std::string file;
  ASSERT_TRUE(checkpoint(stub.get(), s.name(), &file, nullptr, nullptr, "s3cret").ok());
  for (const std::string token : {"", "wrong"}) {
    std::string got;
    EXPECT_EQ(checkpoint(stub.get(), s.name(), &got, nullptr, nullptr, token).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
    EXPECT_TRUE(got.empty());
    EXPECT_EQ(restore(stub.get(), file, nullptr, "", 1 << 20, token).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
    Context c(token);
    v1::ForkSessionRequest req;
    req.set_name(s.name());
    v1::ForkSessionResponse resp;
    EXPECT_EQ(stub->ForkSession(&c.ctx, req, &resp).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
    Context w(token);
    v1::CreateSessionRequest create_req;
    create_req.set_checkpoint(file);
    v1::CreateSessionResponse create_resp;
    EXPECT_EQ(stub->CreateSession(&w.ctx, create_req, &create_resp).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  EXPECT_TRUE(restore(stub.get(), file, nullptr, "", 1 << 20, "s3cret").ok());
  Context c("s3cret");
  v1::ForkSessionRequest req;
  req.set_name(s.name());
  v1::ForkSessionResponse resp;
  EXPECT_TRUE(stub->ForkSession(&c.ctx, req, &resp).ok());
  Context l("s3cret");
  v1::ListSessionsResponse list;
  ASSERT_TRUE(stub->ListSessions(&l.ctx, v1::ListSessionsRequest(), &list).ok());
  EXPECT_EQ(list.sessions_size(), 3);  // nothing was made by the refused calls
}

}  // namespace
}  // namespace sph
