// Sessions that survive a restart (sphd --state_dir), against the real sphd binary: kill -9 in
// the middle of a run and a restart bring every session back under its name at its last
// checkpoint, and stepping on gives the bits of a run that was never killed; a wall-clock
// interval writes inside a long call; SIGTERM under load writes every session; files that cannot
// be restored (truncated, bit-flipped, another version, not a checkpoint) are moved aside while
// the rest load; a failed write (a temporary path that cannot be a file, a full device) keeps the
// old file and shows in GetSession, GetServerInfo and health; a second server on the directory
// is refused by its lock; delete removes the file; --max_state_bytes refuses what cannot be kept;
// SaveSession writes a session now (also inside another call's long stepping) and says what is on
// disk, or why not.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/frame_decoder.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server/convert/convert.h"
#include "server/scenes/example_scenes.h"
#include "server/service/checkpoint.h"
#include "tests/integration/sphd_process.h"

namespace sph {
namespace {

namespace fs = std::filesystem;
using testing::SphdProcess;
using Stub = v1::SimulationService::Stub;

// A folder of its own for each test, removed at the end.
struct TempDir {
  explicit TempDir(const std::string& name)
      : path(fs::temp_directory_path() /
             ("sphd-durable-" + std::to_string(::getpid()) + "-" + name)) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string str() const { return path.string(); }
  fs::path path;
};

v1::Scene dam_break_2d(double spacing, bool probes = true) {
  scenes::DamBreakOptions o;
  o.spacing = spacing;
  Scene s = scenes::dam_break_2d(o);
  s.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  if (probes) {
    s.probes.push_back({"front", FrontProbe{}});
    s.probes.push_back({"p_wall", PressureProbe{{0.05, 0.1, 0}}});
    s.probe_every_steps = 3;
  }
  return convert::scene_to_proto(s);
}

v1::Scene dam_break_3d() {
  scenes::DamBreakOptions o;
  o.spacing = 0.125;
  Scene s = scenes::dam_break_3d(o, /*with_obstacle=*/false);
  s.probes.push_back({"front", FrontProbe{}});
  s.probes.push_back({"p_wall", PressureProbe{{0.1, 0.2, 0.5}}});
  s.probe_every_steps = 2;
  return convert::scene_to_proto(s);
}

v1::Session create(Stub* stub, const v1::Scene& scene, const std::string& id,
                   grpc::Status* status = nullptr) {
  grpc::ClientContext c;
  v1::CreateSessionRequest req;
  *req.mutable_scene() = scene;
  req.set_session_id(id);
  v1::CreateSessionResponse resp;
  const grpc::Status st = stub->CreateSession(&c, req, &resp);
  if (status) {
    *status = st;
  } else {
    EXPECT_TRUE(st.ok()) << st.error_message();
  }
  return resp.session();
}

void step(Stub* stub, const std::string& name, int64_t steps) {
  grpc::ClientContext c;
  v1::StepSessionRequest req;
  req.set_name(name);
  req.set_steps(steps);
  v1::StepSessionResponse resp;
  const grpc::Status st = stub->StepSession(&c, req, &resp);
  ASSERT_TRUE(st.ok()) << st.error_message();
  ASSERT_EQ(resp.steps_taken(), steps);
}

v1::Session get(Stub* stub, const std::string& name) {
  grpc::ClientContext c;
  v1::GetSessionRequest req;
  req.set_name(name);
  v1::GetSessionResponse resp;
  const grpc::Status st = stub->GetSession(&c, req, &resp);
  EXPECT_TRUE(st.ok()) << name << ": " << st.error_message();
  return resp.session();
}

v1::GetServerInfoResponse info(Stub* stub) {
  grpc::ClientContext c;
  v1::GetServerInfoResponse resp;
  EXPECT_TRUE(stub->GetServerInfo(&c, v1::GetServerInfoRequest(), &resp).ok());
  return resp;
}

std::vector<std::string> names(Stub* stub) {
  grpc::ClientContext c;
  v1::ListSessionsResponse resp;
  EXPECT_TRUE(stub->ListSessions(&c, v1::ListSessionsRequest(), &resp).ok());
  std::vector<std::string> out;
  for (const auto& s : resp.sessions()) out.push_back(s.name());
  return out;
}

// The health service's status of `service` ("" = the server).
int health(const SphdProcess& sphd, const std::string& service) {
  auto stub = grpc::health::v1::Health::NewStub(sphd.channel());
  grpc::ClientContext c;
  grpc::health::v1::HealthCheckRequest req;
  req.set_service(service);
  grpc::health::v1::HealthCheckResponse resp;
  if (!stub->Check(&c, req, &resp).ok()) return -1;
  return resp.status();
}

// Waits (at most 5 s) until `pred` holds.
template <class Pred>
bool eventually(Pred pred) {
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < give_up) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return pred();
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}
void spit(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
}

// Everything a client sees of a session: a frame of every field (fluid and solids), the
// diagnostics (less the wall time) and every probe sample.
struct Seen {
  client::DecodedFrame frame;
  std::string diagnostics, probes;
};

Seen see(Stub* stub, const std::string& name) {
  Seen out;
  {
    grpc::ClientContext c;
    v1::GetFrameRequest req;
    req.set_name(name);
    for (v1::Field f : {v1::FIELD_POSITION, v1::FIELD_VELOCITY, v1::FIELD_DENSITY,
                        v1::FIELD_PRESSURE, v1::FIELD_KIND, v1::FIELD_ID}) {
      req.mutable_frame()->add_fields(f);
    }
    req.mutable_frame()->set_particles(v1::PARTICLE_SET_ALL);
    auto reader = stub->GetFrame(&c, req);
    v1::GetFrameResponse msg;
    client::FrameAssembler assembler;
    while (reader->Read(&msg)) {
      auto f = assembler.add(msg.chunk());
      EXPECT_TRUE(f.ok()) << f.status();
      if (f.ok() && *f) out.frame = std::move(**f);
    }
    EXPECT_TRUE(reader->Finish().ok());
  }
  v1::Diagnostics d = get(stub, name).diagnostics();
  d.clear_step_wall_seconds();
  out.diagnostics = d.SerializeAsString();
  grpc::ClientContext c;
  v1::GetProbesRequest req;
  req.set_name(name);
  v1::GetProbesResponse resp;
  EXPECT_TRUE(stub->GetProbes(&c, req, &resp).ok());
  out.probes = resp.samples().SerializeAsString();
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
  EXPECT_TRUE(same_bits(a.frame.id, b.frame.id));
  EXPECT_EQ(a.diagnostics, b.diagnostics);
  EXPECT_EQ(a.probes, b.probes);
}

TEST(DurableService, KillNineThenRestartBringsTheSessionsBackAndTheyStepOnBitwise) {
  TempDir state("kill9");
  const std::vector<std::pair<std::string, v1::Scene>> scenes = {{"two", dam_break_2d(0.04)},
                                                                 {"three", dam_break_3d()}};
  constexpr int64_t kEvery = 10, kRan = 25, kSaved = 20, kMore = 15;
  std::map<std::string, v1::Session> before;
  {
    SphdProcess a({"--state_dir", state.str(), "--checkpoint_every", "0",
                   "--checkpoint_every_steps", std::to_string(kEvery)});
    ASSERT_TRUE(a.started()) << a.log();
    auto stub = a.stub();
    for (const auto& [id, scene] : scenes) {
      const v1::Session s = create(stub.get(), scene, id);
      step(stub.get(), s.name(), kRan);
      before[s.name()] = get(stub.get(), s.name());
      EXPECT_EQ(before[s.name()].durability().saved_step(), kSaved) << a.log();
      EXPECT_EQ(before[s.name()].durability().unsaved_steps(), kRan - kSaved);
    }
    EXPECT_EQ(a.stop(SIGKILL), 128 + SIGKILL);
  }
  SphdProcess b({"--state_dir", state.str()});
  ASSERT_TRUE(b.started()) << b.log();
  auto stub = b.stub();
  EXPECT_EQ(names(stub.get()), (std::vector<std::string>{"sessions/three", "sessions/two"}));
  for (const auto& [id, scene] : scenes) {
    const std::string name = "sessions/" + id;
    const v1::Session s = get(stub.get(), name);
    // Back at its last checkpoint, no older than the interval, as the session it was.
    EXPECT_EQ(s.diagnostics().step(), kSaved);
    EXPECT_GE(s.diagnostics().step(), kRan - kEvery);
    EXPECT_EQ(s.parent(), "");
    EXPECT_EQ(s.create_time().SerializeAsString(), before[name].create_time().SerializeAsString());
    EXPECT_EQ(s.scene().SerializeAsString(), scene.SerializeAsString());
    EXPECT_EQ(s.durability().saved_step(), kSaved);
    EXPECT_EQ(s.durability().path(), fs::canonical(state.path).string() + "/" + id + ".ckpt");
    step(stub.get(), name, kMore);
  }
  EXPECT_EQ(info(stub.get()).state_dir().restored_at_start(), 2);
  // The run that was never killed.
  SphdProcess c;
  ASSERT_TRUE(c.started()) << c.log();
  auto straight = c.stub();
  for (const auto& [id, scene] : scenes) {
    create(straight.get(), scene, id);
    step(straight.get(), "sessions/" + id, kSaved + kMore);
    SCOPED_TRACE(id);
    expect_same(see(straight.get(), "sessions/" + id), see(stub.get(), "sessions/" + id));
  }
}

TEST(DurableService, TheWallClockIntervalWritesInsideALongCall) {
  TempDir state("interval");
  SphdProcess a({"--state_dir", state.str(), "--checkpoint_every", "0.2"});
  ASSERT_TRUE(a.started()) << a.log();
  auto stub = a.stub();
  const v1::Session s = create(stub.get(), dam_break_2d(0.02, false), "long");
  constexpr int64_t kSteps = 600;
  std::atomic<bool> done{false};
  std::thread call([&] {
    auto own = a.stub();
    step(own.get(), s.name(), kSteps);
    done = true;
  });
  // While the call runs, the file moves on (GetSession's step is the call's start until it ends).
  int64_t seen_inside = -1;
  fs::path file = state.path / "long.ckpt";
  while (!done) {
    if (fs::exists(file)) {
      const std::string bytes = slurp(file);
      auto f = service::read_checkpoint_file(bytes);
      ASSERT_TRUE(f.ok()) << f.status();  // whole at every moment
      if (!done && f->header.step() > 0) seen_inside = std::max(seen_inside, f->header.step());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  call.join();
  EXPECT_GT(seen_inside, 0) << a.log();
  EXPECT_LT(seen_inside, kSteps);
  EXPECT_TRUE(
      eventually([&] { return get(stub.get(), s.name()).durability().saved_step() == kSteps; }));
}

TEST(DurableService, SigtermUnderLoadWritesEverySessionAndTheyComeBack) {
  TempDir state("sigterm");
  constexpr int kStreams = 2, kSteppers = 2;
  std::vector<std::atomic<int64_t>> last_frame_step(kStreams);
  std::vector<grpc::Status> stream_status(kStreams), step_status(kSteppers);
  {
    SphdProcess a({"--state_dir", state.str(), "--checkpoint_every", "300", "--core_budget", "4"});
    ASSERT_TRUE(a.started()) << a.log();
    auto stub = a.stub();
    for (int i = 0; i < kStreams + kSteppers; ++i) {
      create(stub.get(), dam_break_2d(0.03, i % 2 == 0), "load" + std::to_string(i));
    }
    std::vector<std::thread> threads;
    for (int i = 0; i < kStreams; ++i) {
      last_frame_step[i] = -1;
      threads.emplace_back([&, i] {
        auto own = a.stub();
        grpc::ClientContext c;
        v1::StreamFramesRequest req;
        req.set_name("sessions/load" + std::to_string(i));
        req.set_every_steps(5);
        req.set_until_time(100);
        auto reader = own->StreamFrames(&c, req);
        v1::StreamFramesResponse msg;
        while (reader->Read(&msg)) {
          if (msg.has_chunk() && msg.chunk().has_header()) {
            last_frame_step[i] = msg.chunk().header().step();
          }
        }
        stream_status[i] = reader->Finish();
      });
    }
    for (int i = 0; i < kSteppers; ++i) {
      threads.emplace_back([&, i] {
        auto own = a.stub();
        grpc::ClientContext c;
        v1::StepSessionRequest req;
        req.set_name("sessions/load" + std::to_string(kStreams + i));
        req.set_steps(1'000'000);
        v1::StepSessionResponse resp;
        step_status[i] = own->StepSession(&c, req, &resp);
      });
    }
    ASSERT_TRUE(eventually([&] {
      for (const auto& s : last_frame_step) {
        if (s < 20) return false;
      }
      return true;
    }));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_EQ(a.stop(SIGTERM), 0) << a.log();
    for (auto& t : threads) t.join();
    EXPECT_NE(a.log().find("all 4 sessions on disk at their last step"), std::string::npos)
        << a.log();
  }
  for (const grpc::Status& st : stream_status) {
    EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << st.error_message();
  }
  SphdProcess b({"--state_dir", state.str()});
  ASSERT_TRUE(b.started()) << b.log();
  auto stub = b.stub();
  ASSERT_EQ(names(stub.get()).size(), 4u);
  for (int i = 0; i < kStreams + kSteppers; ++i) {
    const v1::Session s = get(stub.get(), "sessions/load" + std::to_string(i));
    // No write but the first and the one at shutdown: a step this far on was written at SIGTERM.
    if (i < kStreams) {
      EXPECT_GE(s.diagnostics().step(), last_frame_step[i].load()) << s.name();
    }
    EXPECT_GE(s.diagnostics().step(), 20) << s.name();
    EXPECT_EQ(s.durability().saved_step(), s.diagnostics().step());
    EXPECT_EQ(s.durability().unsaved_steps(), 0);
  }
}

TEST(DurableService, FilesThatCannotBeRestoredAreMovedAsideAndTheOthersLoad) {
  TempDir state("quarantine");
  {
    SphdProcess a({"--state_dir", state.str(), "--checkpoint_every_steps", "5"});
    ASSERT_TRUE(a.started()) << a.log();
    auto stub = a.stub();
    for (const char* id : {"good", "truncated", "flipped", "version"}) {
      const v1::Session s = create(stub.get(), dam_break_2d(0.05), id);
      step(stub.get(), s.name(), 5);
    }
    EXPECT_EQ(a.stop(), 0);
  }
  const fs::path dir = state.path;
  std::string b = slurp(dir / "truncated.ckpt");
  spit(dir / "truncated.ckpt", b.substr(0, b.size() - 100));
  b = slurp(dir / "flipped.ckpt");
  b[b.size() - 3] ^= 0x20;
  spit(dir / "flipped.ckpt", b);
  b = slurp(dir / "version.ckpt");
  b[8] = 9;
  spit(dir / "version.ckpt", b);
  spit(dir / "junk.ckpt", "{\"dimension\": 2}");
  SphdProcess sphd({"--state_dir", state.str()});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  EXPECT_EQ(names(stub.get()), std::vector<std::string>{"sessions/good"});
  EXPECT_EQ(get(stub.get(), "sessions/good").diagnostics().step(), 5);
  const v1::StateDirStatus st = info(stub.get()).state_dir();
  EXPECT_EQ(st.restored_at_start(), 1);
  EXPECT_EQ(st.quarantined_at_start(), 4);
  // Each one moved aside, with a log line naming the file and its fault.
  const std::string log = sphd.log();
  const std::string real = fs::canonical(dir).string();
  for (const auto& [file, fault] : std::vector<std::pair<std::string, std::string>>{
           {"truncated.ckpt", "truncated: "},
           {"flipped.ckpt", "is corrupt: its CRC-32"},
           {"version.ckpt", "format version 9; this server reads version 2"},
           {"junk.ckpt", "not a sphd checkpoint"}}) {
    EXPECT_FALSE(fs::exists(dir / file)) << file;
    const std::string line = real + "/" + file + ": not restored (INVALID_ARGUMENT: checkpoint: ";
    const size_t at = log.find(line);
    ASSERT_NE(at, std::string::npos) << file << "\n" << log;
    const std::string rest = log.substr(at, log.find('\n', at) - at);
    EXPECT_NE(rest.find(fault), std::string::npos) << rest;
    EXPECT_NE(rest.find("moved to " + real + "/quarantine/" + file + ".bad-"), std::string::npos)
        << rest;
  }
  int moved = 0;
  for (const auto& e : fs::directory_iterator(dir / "quarantine")) moved += e.is_regular_file();
  EXPECT_EQ(moved, 4);
  step(stub.get(), "sessions/good", 5);  // and it serves
}

TEST(DurableService, AFailedWriteKeepsTheOldFileAndShowsInGetSessionInfoAndHealth) {
  TempDir state("faults");
  SphdProcess a(
      {"--state_dir", state.str(), "--checkpoint_every", "0", "--checkpoint_every_steps", "5"});
  ASSERT_TRUE(a.started()) << a.log();
  auto stub = a.stub();
  const v1::Session s = create(stub.get(), dam_break_2d(0.05), "s");
  step(stub.get(), s.name(), 5);
  EXPECT_EQ(get(stub.get(), s.name()).durability().saved_step(), 5);
  EXPECT_EQ(health(a, "sph.v1.StateDir"), grpc::health::v1::HealthCheckResponse::SERVING);
  const fs::path file = state.path / "s.ckpt", tmp = state.path / "s.ckpt.tmp";
  const auto file_step = [&] {
    auto f = service::read_checkpoint_file(slurp(file));
    EXPECT_TRUE(f.ok()) << f.status();
    return f.ok() ? f->header.step() : -1;
  };
  // The temporary path cannot be a file: as a read-only directory is for a non-root server.
  fs::create_directory(tmp);
  step(stub.get(), s.name(), 5);
  v1::Durability d = get(stub.get(), s.name()).durability();
  EXPECT_EQ(d.saved_step(), 5);
  EXPECT_EQ(d.unsaved_steps(), 5);
  EXPECT_EQ(d.failed_writes(), 1);
  EXPECT_NE(d.last_error().find("s.ckpt.tmp: Is a directory (EISDIR)"), std::string::npos)
      << d.last_error();
  EXPECT_TRUE(d.has_last_error_time());
  EXPECT_EQ(file_step(), 5);
  v1::StateDirStatus st = info(stub.get()).state_dir();
  EXPECT_EQ(st.sessions_failing(), 1);
  EXPECT_EQ(st.last_error(), d.last_error());
  EXPECT_TRUE(eventually([&] {
    return health(a, "sph.v1.StateDir") == grpc::health::v1::HealthCheckResponse::NOT_SERVING;
  }));
  EXPECT_EQ(health(a, ""), grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_NE(a.log().find("sessions/s: checkpoint at step 10 not written; the file keeps step 5: "
                         "creating "),
            std::string::npos)
      << a.log();
  // A full device.
  fs::remove(tmp);
  fs::create_symlink("/dev/full", tmp);
  step(stub.get(), s.name(), 5);
  d = get(stub.get(), s.name()).durability();
  EXPECT_EQ(d.failed_writes(), 2);
  EXPECT_NE(d.last_error().find("No space left on device (ENOSPC)"), std::string::npos)
      << d.last_error();
  EXPECT_EQ(file_step(), 5);
  // The obstacle gone, the next write goes through and clears the error.
  step(stub.get(), s.name(), 5);
  d = get(stub.get(), s.name()).durability();
  EXPECT_EQ(d.saved_step(), 20);
  EXPECT_EQ(d.failed_writes(), 0);
  EXPECT_EQ(d.last_error(), "");
  EXPECT_EQ(file_step(), 20);
  EXPECT_TRUE(eventually([&] {
    return health(a, "sph.v1.StateDir") == grpc::health::v1::HealthCheckResponse::SERVING;
  }));
  EXPECT_EQ(info(stub.get()).state_dir().sessions_failing(), 0);
}

TEST(DurableService, AFailingDiskUnderWritesAfterEveryStepLogsOneLineNotOneAStep) {
  TempDir state("full-log");
  SphdProcess a(
      {"--state_dir", state.str(), "--checkpoint_every", "0", "--checkpoint_every_steps", "1"});
  ASSERT_TRUE(a.started()) << a.log();
  auto stub = a.stub();
  const v1::Session s = create(stub.get(), dam_break_2d(0.05, false), "s");
  step(stub.get(), s.name(), 1);
  // A directory at the temporary path: every write fails until it goes, as on a full disk.
  const fs::path tmp = state.path / "s.ckpt.tmp";
  fs::create_directory(tmp);
  constexpr int64_t kFailing = 40;
  step(stub.get(), s.name(), kFailing);
  EXPECT_EQ(get(stub.get(), s.name()).durability().failed_writes(), kFailing);
  fs::remove(tmp);
  step(stub.get(), s.name(), 1);
  const std::string log = a.log();
  size_t lines = 0;
  for (size_t at = log.find("sessions/s: checkpoint at step "); at != std::string::npos;
       at = log.find("sessions/s: checkpoint at step ", at + 1)) {
    ++lines;
  }
  // 40 failures in well under the 60 s of the rate limit: the first one is the only line, and
  // the write that succeeds counts them all.
  EXPECT_EQ(lines, 1u) << log;
  EXPECT_NE(log.find("sessions/s: checkpoint at step 2 not written; the file keeps step 1: "),
            std::string::npos)
      << log;
  EXPECT_NE(log.find(absl::StrCat("sessions/s written again at step ", kFailing + 2, " after ",
                                  kFailing, " failed writes")),
            std::string::npos)
      << log;
}

TEST(DurableService, ASecondServerOnTheDirectoryIsRefusedByTheLock) {
  TempDir state("lock");
  SphdProcess a({"--state_dir", state.str()});
  ASSERT_TRUE(a.started()) << a.log();
  SphdProcess b({"--state_dir", state.str()});
  EXPECT_FALSE(b.started());
  EXPECT_EQ(b.stop(), 1);
  EXPECT_NE(b.log().find("is in use by another sphd (pid " + std::to_string(a.pid()) + " holds "),
            std::string::npos)
      << b.log();
  // The first one is unaffected.
  auto stub = a.stub();
  create(stub.get(), dam_break_2d(0.05, false), "still");
}

TEST(DurableService, DeleteRemovesTheFileAndMaxStateBytesRefusesWhatCannotBeKept) {
  TempDir state("limits");
  SphdProcess a({"--state_dir", state.str(), "--max_state_bytes", "2000000"});
  ASSERT_TRUE(a.started()) << a.log();
  auto stub = a.stub();
  EXPECT_EQ(info(stub.get()).limits().max_state_bytes(), 2000000);
  const v1::Session s = create(stub.get(), dam_break_2d(0.05, false), "small");
  EXPECT_GT(s.durability().estimated_bytes(), 0);
  const fs::path file = state.path / "small.ckpt";
  EXPECT_TRUE(eventually([&] { return fs::exists(file); }));  // written at creation
  grpc::Status st;
  create(stub.get(), dam_break_2d(0.005, false), "big", &st);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(st.error_message().rfind("max_state_bytes: the session cannot be made durable", 0), 0u)
      << st.error_message();
  {
    grpc::ClientContext c;
    v1::DeleteSessionRequest req;
    req.set_name(s.name());
    v1::DeleteSessionResponse resp;
    ASSERT_TRUE(stub->DeleteSession(&c, req, &resp).ok());
  }
  EXPECT_FALSE(fs::exists(file));
  std::this_thread::sleep_for(std::chrono::milliseconds(400));  // no timer brings it back
  EXPECT_FALSE(fs::exists(file));
}

v1::SaveSessionResponse save(Stub* stub, const std::string& name, grpc::Status* status) {
  grpc::ClientContext c;
  v1::SaveSessionRequest req;
  req.set_name(name);
  v1::SaveSessionResponse resp;
  *status = stub->SaveSession(&c, req, &resp);
  return resp;
}

int64_t file_step(const fs::path& file) {
  auto f = service::read_checkpoint_file(slurp(file));
  EXPECT_TRUE(f.ok()) << f.status();
  return f.ok() ? f->header.step() : -1;
}

TEST(DurableService, SaveSessionWritesNowAndAKillNineKeepsWhatItWrote) {
  TempDir state("save");
  const fs::path file = state.path / "s.ckpt";
  v1::SaveSessionResponse saved;
  {
    // No interval would write it again before the kill.
    SphdProcess a({"--state_dir", state.str(), "--checkpoint_every", "300"});
    ASSERT_TRUE(a.started()) << a.log();
    auto stub = a.stub();
    const v1::Session s = create(stub.get(), dam_break_2d(0.05), "s");
    ASSERT_TRUE(eventually([&] { return fs::exists(file); }));  // written at creation, step 0
    step(stub.get(), s.name(), 17);
    EXPECT_EQ(file_step(file), 0);
    grpc::Status st;
    saved = save(stub.get(), s.name(), &st);
    ASSERT_TRUE(st.ok()) << st.error_message();
    // On disk when the call returns: the file holds the step it says, with the bytes it says.
    EXPECT_TRUE(saved.written());
    EXPECT_EQ(saved.name(), s.name());
    EXPECT_EQ(saved.step(), 17);
    EXPECT_EQ(file_step(file), 17);
    EXPECT_EQ(saved.bytes(), static_cast<int64_t>(fs::file_size(file)));
    EXPECT_EQ(saved.path(), fs::canonical(file).string());
    EXPECT_GT(saved.time(), 0);
    EXPECT_GT(saved.write_seconds(), 0);
    const v1::Durability d = get(stub.get(), s.name()).durability();
    EXPECT_EQ(d.saved_step(), 17);
    EXPECT_EQ(d.unsaved_steps(), 0);
    // Nothing changed: not written again, and says so.
    const auto mtime = fs::last_write_time(file);
    const v1::SaveSessionResponse again = save(stub.get(), s.name(), &st);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_FALSE(again.written());
    EXPECT_EQ(again.step(), 17);
    EXPECT_EQ(again.bytes(), saved.bytes());
    EXPECT_EQ(again.write_seconds(), 0);
    EXPECT_EQ(fs::last_write_time(file), mtime);
    // An unknown session.
    save(stub.get(), "sessions/nope", &st);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND) << st.error_message();
    step(stub.get(), s.name(), 4);
    EXPECT_EQ(a.stop(SIGKILL), 128 + SIGKILL);
  }
  SphdProcess b({"--state_dir", state.str()});
  ASSERT_TRUE(b.started()) << b.log();
  auto stub = b.stub();
  const v1::Session back = get(stub.get(), "sessions/s");
  EXPECT_EQ(back.diagnostics().step(), 17);
  EXPECT_EQ(back.diagnostics().time(), saved.time());
}

TEST(DurableService, SaveSessionDuringALongCallWritesBetweenItsStepsWithoutStoppingIt) {
  TempDir state("save-long");
  SphdProcess a({"--state_dir", state.str(), "--checkpoint_every", "300"});
  ASSERT_TRUE(a.started()) << a.log();
  auto stub = a.stub();
  const v1::Session s = create(stub.get(), dam_break_2d(0.02, false), "long");
  constexpr int64_t kSteps = 2000;  // about 3 s here
  std::atomic<bool> done{false};
  std::thread call([&] {
    auto own = a.stub();
    step(own.get(), s.name(), kSteps);  // asserts every step was taken
    done = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  ASSERT_FALSE(done) << "the call ended before the save; make it longer";
  grpc::Status st;
  const v1::SaveSessionResponse saved = save(stub.get(), s.name(), &st);
  const bool call_still_running = !done;
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_TRUE(saved.written());
  EXPECT_GT(saved.step(), 0);
  EXPECT_LT(saved.step(), kSteps);
  EXPECT_TRUE(call_still_running);  // the save did not wait for the call's end
  // The timer writes nothing more in 300 s: the file is this save's.
  EXPECT_EQ(file_step(state.path / "long.ckpt"), saved.step());
  call.join();
  EXPECT_EQ(get(stub.get(), s.name()).diagnostics().step(), kSteps);
}

TEST(DurableService, SaveSessionFailuresSayWhyAndKeepTheOldFile) {
  // Without a state directory.
  {
    SphdProcess plain;
    ASSERT_TRUE(plain.started()) << plain.log();
    auto stub = plain.stub();
    const v1::Session s = create(stub.get(), dam_break_2d(0.05, false), "mem");
    grpc::Status st;
    save(stub.get(), s.name(), &st);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(st.error_message().find("no state directory (start sphd with --state_dir DIR)"),
              std::string::npos)
        << st.error_message();
  }
  // A full device under the temporary file: RESOURCE_EXHAUSTED, the file keeps its step.
  TempDir state("save-full");
  SphdProcess a({"--state_dir", state.str(), "--checkpoint_every", "300"});
  ASSERT_TRUE(a.started()) << a.log();
  auto stub = a.stub();
  const v1::Session s = create(stub.get(), dam_break_2d(0.05, false), "s");
  step(stub.get(), s.name(), 5);
  grpc::Status st;
  save(stub.get(), s.name(), &st);
  ASSERT_TRUE(st.ok()) << st.error_message();
  const fs::path file = state.path / "s.ckpt", tmp = state.path / "s.ckpt.tmp";
  fs::create_symlink("/dev/full", tmp);
  step(stub.get(), s.name(), 5);
  save(stub.get(), s.name(), &st);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(st.error_message().find("No space left on device (ENOSPC)"), std::string::npos)
      << st.error_message();
  EXPECT_EQ(file_step(file), 5);
  EXPECT_EQ(get(stub.get(), s.name()).durability().failed_writes(), 1);
  fs::remove(tmp);
  const v1::SaveSessionResponse ok = save(stub.get(), s.name(), &st);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_TRUE(ok.written());
  EXPECT_EQ(ok.step(), 10);
  EXPECT_EQ(file_step(file), 10);
  EXPECT_EQ(get(stub.get(), s.name()).durability().failed_writes(), 0);
}

}  // namespace
}  // namespace sph
