// Sessions kept in a state directory, through the SessionManager (no socket): a restarted
// manager restores every session as itself (name, step, provenance, creation time) and counts
// its file as written; a change is written once and an unchanged session not again; deleting
// and stepping and writing from many threads at once leave exactly the files of the sessions
// that exist; save_now() from several threads while another steps writes between its steps (the
// ThreadSanitizer build runs this: .ci/hardening.sh).
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "server/convert/convert.h"
#include "server/scenes/example_scenes.h"
#include "server/service/session_manager.h"
#include "server/service/state_store.h"
#include "spdlog/sinks/ostream_sink.h"
#include "spdlog/spdlog.h"

namespace sph::service {
namespace {

namespace fs = std::filesystem;
constexpr double kForever = std::numeric_limits<double>::infinity();

v1::Scene small_dam_break() {
  scenes::DamBreakOptions o;
  o.spacing = 0.1;
  return convert::scene_to_proto(scenes::dam_break_2d(o));
}

class DurableSessionsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("durable-sessions-test-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  // A store on dir_ and a manager writing into it (every `every_seconds`).
  struct Server {
    std::unique_ptr<StateStore> store;
    std::unique_ptr<SessionManager> manager;
  };
  Server start(double every_seconds = 300) {
    Server s;
    auto store = StateStore::open(dir_.string());
    EXPECT_TRUE(store.ok()) << store.status();
    s.store = *std::move(store);
    Limits limits;
    limits.max_state_bytes = int64_t{1} << 30;
    DurableOptions d;
    d.store = s.store.get();
    d.every_seconds = every_seconds;
    d.server_version = "test";
    s.manager = std::make_unique<SessionManager>(limits, 1, d);
    return s;
  }
  std::set<std::string> files() const {
    std::set<std::string> out;
    for (const auto& e : fs::directory_iterator(dir_)) {
      if (e.path().extension() == ".ckpt") out.insert(e.path().stem().string());
    }
    return out;
  }
  fs::path dir_;
};

TEST_F(DurableSessionsTest, ARestartedManagerRestoresEverySessionAsItself) {
  v1::Session a_before, b_before;
  {
    Server s = start();
    auto a = s.manager->create(small_dam_break(), "a");
    ASSERT_TRUE(a.ok()) << a.status();
    (*a)->advance(5, kForever, nullptr);
    auto b = s.manager->fork("sessions/a", "b");
    ASSERT_TRUE(b.ok()) << b.status();
    (*b)->advance(3, kForever, nullptr);
    EXPECT_EQ(s.manager->save_all().written, 2);
    a_before = (*a)->describe(false);
    b_before = (*b)->describe(false);
    EXPECT_EQ(b_before.durability().saved_step(), 8);
    // Nothing changed: nothing written again.
    const auto mtime = fs::last_write_time(dir_ / "a.ckpt");
    EXPECT_TRUE((*a)->save().ok());
    EXPECT_EQ(fs::last_write_time(dir_ / "a.ckpt"), mtime);
  }
  Server s = start();
  const SessionManager::StartupRestore r = s.manager->restore_from_store();
  EXPECT_EQ(r.restored, 2);
  EXPECT_EQ(r.quarantined, 0);
  auto b = s.manager->get("sessions/b");
  ASSERT_TRUE(b.ok()) << b.status();
  const v1::Session d = (*b)->describe(false);
  EXPECT_EQ(d.parent(), "sessions/a");
  EXPECT_EQ(d.parent_step(), 5);
  EXPECT_EQ(d.diagnostics().step(), 8);
  EXPECT_EQ(d.create_time().SerializeAsString(), b_before.create_time().SerializeAsString());
  EXPECT_EQ(d.durability().saved_step(), 8);
  EXPECT_EQ(d.durability().unsaved_steps(), 0);
  auto a = s.manager->get("sessions/a");
  ASSERT_TRUE(a.ok());
  EXPECT_EQ((*a)->describe(false).parent(), "");
  EXPECT_EQ(s.manager->state_dir_status().restored_at_start(), 2);
  EXPECT_EQ(s.manager->state_dir_status().estimated_bytes(),
            (*a)->estimated_checkpoint_bytes() + (*b)->estimated_checkpoint_bytes());
}

TEST_F(DurableSessionsTest, ADivergedSessionIsWrittenDivergedAndComesBackSo) {
  {
    Server s = start();
    v1::Scene exploding = small_dam_break();
    exploding.mutable_time_step()->mutable_fixed()->set_dt(0.01);  // ~40x the acoustic limit
    auto a = s.manager->create(exploding, "boom");
    ASSERT_TRUE(a.ok()) << a.status();
    // Written after every good step; the diverging step is not committed, so the step count of
    // the last write stays, and only the divergence is new.
    for (int i = 0; i < 100 && !(*a)->diverged(); ++i) {
      EXPECT_TRUE((*a)->save().ok());
      (*a)->advance(1, kForever, nullptr);
    }
    ASSERT_TRUE((*a)->diverged());
    const int64_t step = (*a)->current_step();
    EXPECT_EQ((*a)->durability().saved_step(), step);
    EXPECT_TRUE((*a)->save().ok());
  }
  Server s = start();
  EXPECT_EQ(s.manager->restore_from_store().restored, 1);
  auto a = s.manager->get("sessions/boom");
  ASSERT_TRUE(a.ok());
  EXPECT_EQ((*a)->describe(false).state(), v1::SESSION_STATE_DIVERGED);
}

TEST_F(DurableSessionsTest, StepDeleteAndWriteFromManyThreadsLeaveTheFilesOfTheSessionsThatExist) {
  Server s = start(/*every_seconds=*/1e-6);
  std::atomic<bool> done{false};
  std::thread writer([&] {
    while (!done) s.manager->save_due();
  });
  std::vector<std::thread> users;
  for (int t = 0; t < 3; ++t) {
    users.emplace_back([&, t] {
      for (int i = 0; i < 6; ++i) {
        const std::string id = absl::StrCat("t", t, "-", i % 3);
        auto made = s.manager->create(small_dam_break(), id);
        if (!made.ok()) {  // still there from the round before: delete it
          EXPECT_EQ(made.status().code(), absl::StatusCode::kAlreadyExists) << made.status();
          EXPECT_TRUE(s.manager->remove("sessions/" + id).ok());
          continue;
        }
        (*made)->advance(2, kForever, nullptr);
        if (i % 2 == 0) {
          EXPECT_TRUE(s.manager->remove("sessions/" + id).ok());
        }
      }
    });
  }
  for (auto& u : users) u.join();
  done = true;
  writer.join();
  EXPECT_EQ(s.manager->save_all().failed, 0);
  std::set<std::string> open;
  for (const auto& session : s.manager->list()) open.insert(session->name().substr(9));
  EXPECT_EQ(files(), open);
  EXPECT_FALSE(open.empty());
}

TEST_F(DurableSessionsTest, SaveNowFromManyThreadsWhileOneStepsWritesBetweenItsSteps) {
  Server s = start();
  auto a = s.manager->create(small_dam_break(), "busy");
  ASSERT_TRUE(a.ok()) << a.status();
  constexpr int64_t kSteps = 300;
  std::atomic<bool> stepping{true};
  std::atomic<int> ready{0};  // savers started: the stepper waits for all three
  std::thread stepper([&] {
    while (ready < 3) std::this_thread::yield();
    EXPECT_EQ((*a)->advance(kSteps, kForever, nullptr).steps, kSteps);
    stepping = false;
  });
  std::vector<std::thread> savers;
  std::atomic<int> inside{0};  // saves that returned while the stepper still ran
  for (int t = 0; t < 3; ++t) {
    savers.emplace_back([&] {
      ++ready;
      int64_t last = -1;
      while (stepping) {
        absl::StatusOr<Session::SaveResult> r = (*a)->save_now(nullptr);
        ASSERT_TRUE(r.ok()) << r.status();
        EXPECT_GE(r->step, last);  // what the file holds never goes back
        EXPECT_GT(r->bytes, 0);
        last = r->step;
        if (stepping) ++inside;
      }
    });
  }
  stepper.join();
  for (auto& t : savers) t.join();
  EXPECT_GT(inside.load(), 0);
  // After the call: the current state, written once.
  absl::StatusOr<Session::SaveResult> r = (*a)->save_now(nullptr);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->step, kSteps);
  EXPECT_EQ((*a)->durability().saved_step(), kSteps);
  EXPECT_FALSE((*a)->save_now(nullptr)->written);
  // Deleted: NOT_FOUND, and no file comes back.
  ASSERT_TRUE(s.manager->remove("sessions/busy").ok());
  EXPECT_EQ((*a)->save_now(nullptr).status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(files().empty());
  // A session kept in memory only.
  SessionManager plain(Limits{}, 1);
  auto m = plain.create(small_dam_break(), "mem");
  ASSERT_TRUE(m.ok());
  EXPECT_EQ((*m)->save_now(nullptr).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(DurableSessionsTest, RepeatedWriteFailuresLogOncePerIntervalWithACount) {
  // The log, read back from a sink on the default logger.
  auto out = std::make_shared<std::ostringstream>();
  auto previous = spdlog::default_logger();
  spdlog::set_default_logger(std::make_shared<spdlog::logger>(
      "test", std::make_shared<spdlog::sinks::ostream_sink_mt>(*out)));
  {
    auto store = StateStore::open(dir_.string());
    ASSERT_TRUE(store.ok()) << store.status();
    Limits limits;
    limits.max_state_bytes = int64_t{1} << 30;
    DurableOptions d;
    d.store = store->get();
    d.every_seconds = 300;
    d.every_steps = 1;  // a write (and, on a full disk, a failure) after every step
    d.error_log_every_seconds = 0.4;
    d.server_version = "test";
    SessionManager manager(limits, 1, d);
    auto a = manager.create(small_dam_break(), "full");
    ASSERT_TRUE(a.ok()) << a.status();
    ASSERT_TRUE((*a)->save().ok());
    // A directory at the temporary path fails every write (EISDIR) until it goes, as a full
    // disk does (a link to /dev/full would be removed by the first failed write).
    fs::create_directory(dir_ / "full.ckpt.tmp");
    const auto t0 = std::chrono::steady_clock::now();
    int64_t failures = 0;
    while (std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(1300)) {
      (*a)->advance(1, kForever, nullptr);
      ++failures;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ((*a)->durability().failed_writes(), failures);
    fs::remove(dir_ / "full.ckpt.tmp");
    (*a)->advance(1, kForever, nullptr);
    EXPECT_EQ((*a)->durability().failed_writes(), 0);
    spdlog::default_logger()->flush();
    const std::string log = out->str();
    // The first failure in full, then one line per 0.4 s, each counting the ones left out.
    std::vector<std::string> lines;
    for (absl::string_view l : absl::StrSplit(log, '\n')) {
      if (absl::StrContains(l, "sessions/full: checkpoint at step ")) lines.emplace_back(l);
    }
    ASSERT_GE(lines.size(), 2u) << log;
    EXPECT_LE(static_cast<double>(lines.size()), 2 + seconds / 0.4) << log;
    EXPECT_GT(failures, 20 * static_cast<int64_t>(lines.size())) << log;
    EXPECT_NE(lines[0].find("not written; the file keeps step 0: creating "), std::string::npos)
        << lines[0];
    EXPECT_NE(lines[0].find("(EISDIR)"), std::string::npos) << lines[0];
    EXPECT_EQ(lines[0].find("in a row"), std::string::npos) << lines[0];
    int64_t accounted = 1;
    for (size_t i = 1; i < lines.size(); ++i) {
      const size_t at = lines[i].find(" failed writes in a row; ");
      ASSERT_NE(at, std::string::npos) << lines[i];
      const std::string rest = lines[i].substr(at + 25);
      const int64_t left_out = std::stoll(rest);
      EXPECT_NE(rest.find(" more in the last "), std::string::npos) << lines[i];
      EXPECT_GT(left_out, 0) << lines[i];
      accounted += 1 + left_out;
      // The count in a row is every failure up to this one.
      EXPECT_EQ(std::stoll(lines[i].substr(lines[i].rfind('(', at) + 1)), accounted) << lines[i];
    }
    EXPECT_LE(accounted, failures);
    EXPECT_NE(log.find(absl::StrCat("sessions/full written again at step ", failures + 1, " after ",
                                    failures, " failed writes")),
              std::string::npos)
        << log;
  }
  spdlog::set_default_logger(previous);
}

}  // namespace
}  // namespace sph::service
