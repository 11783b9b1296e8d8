// step_session and run_steps without gRPC: a real session stepped on the StepPool. A call steps
// exactly as asked (a count, or up to a time it lands on) and reports it; bad requests are
// refused naming the field; a diverged session reports its diagnosis, then refuses to step; a
// cancelled call, a shutdown and a deadline each stop the run before its next step and leave
// the session free; CallSignals::stop_time leaves the reply its margin.
#include "server/service/step_session.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <string>
#include <thread>

#include "server/scenes/example_scenes.h"
#include "server/convert/convert.h"
#include "server/service/session_manager.h"

namespace sph::service {
namespace {

using std::chrono::milliseconds;
using Clock = CallSignals::Clock;

// A 2D dam break: a 1 x 2 m column of particles `spacing` apart in a tank of solid particles.
v1::Scene dam_break(double spacing) {
  scenes::DamBreakOptions o;
  o.spacing = spacing;
  return convert::scene_to_proto(scenes::dam_break_2d(o));
}

class StepSessionTest : public ::testing::Test {
 protected:
  std::shared_ptr<Session> make(const v1::Scene& scene) {
    auto s = manager_.create(scene);
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *s : nullptr;
  }

  absl::Status step(const std::shared_ptr<Session>& s, const v1::StepSessionRequest& req,
                    v1::StepSessionResponse* resp, const CallSignals& call = {}) {
    Session::Use use(s.get());
    return step_session(&pool_, s, req, kMaxSteps, call, resp);
  }

  static v1::StepSessionRequest steps(int64_t n) {
    v1::StepSessionRequest req;
    req.set_steps(n);
    return req;
  }

  static constexpr int64_t kMaxSteps = 1'000'000;
  SessionManager manager_{Limits{}, 1};
  StepPool pool_{1};
};

TEST_F(StepSessionTest, TakesTheStepsAskedAndReportsThem) {
  auto s = make(dam_break(0.1));
  v1::StepSessionResponse resp;
  ASSERT_TRUE(step(s, steps(7), &resp).ok());
  EXPECT_EQ(resp.steps_taken(), 7);
  EXPECT_FALSE(resp.truncated());
  EXPECT_EQ(resp.state(), v1::SESSION_STATE_READY);
  EXPECT_EQ(resp.diagnostics().step(), 7);
  EXPECT_GT(resp.diagnostics().time(), 0);
  EXPECT_GT(resp.wall_seconds(), 0);
  EXPECT_FALSE(resp.has_diagnosis());
  EXPECT_EQ(resp.probes().steps_size(), 0) << "a scene without probes";
  EXPECT_EQ(s->describe(false).diagnostics().step(), 7);
}

TEST_F(StepSessionTest, StepsUntilATimeAndLandsOnIt) {
  auto s = make(dam_break(0.1));
  v1::StepSessionRequest req;
  req.set_until_time(0.02);
  v1::StepSessionResponse resp;
  ASSERT_TRUE(step(s, req, &resp).ok());
  EXPECT_GT(resp.steps_taken(), 1);
  EXPECT_FALSE(resp.truncated());
  EXPECT_NEAR(resp.diagnostics().time(), 0.02, 1e-10);
}

TEST_F(StepSessionTest, RefusesBadRequestsNamingTheField) {
  auto s = make(dam_break(0.1));
  ASSERT_EQ(s->advance(3, INFINITY, nullptr).steps, 3);
  struct Case {
    std::string what;
    v1::StepSessionRequest req;
    std::string message;
  };
  v1::StepSessionRequest past;
  past.set_until_time(s->time() / 2);
  v1::StepSessionRequest nan;
  nan.set_until_time(NAN);
  const std::vector<Case> cases = {
      {"no steps", steps(0), "steps: must be in [1, 1000000] (max_steps_per_call), got 0"},
      {"too many", steps(kMaxSteps + 1),
       "steps: must be in [1, 1000000] (max_steps_per_call), got 1000001"},
      {"until_time passed", past, "until_time: must be finite and after the session's time"},
      {"until_time NaN", nan, "until_time: must be finite and after the session's time"},
      {"no target", v1::StepSessionRequest(), "until: give steps or until_time"},
  };
  for (const Case& c : cases) {
    v1::StepSessionResponse resp;
    const absl::Status st = step(s, c.req, &resp);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << c.what << ": " << st;
    EXPECT_EQ(st.message().substr(0, c.message.size()), c.message) << c.what << ": " << st;
  }
  EXPECT_EQ(s->describe(false).diagnostics().step(), 3) << "a refused call stepped";
}

TEST_F(StepSessionTest, ADivergedSessionReportsItsDiagnosisThenRefusesToStep) {
  v1::Scene sc = dam_break(0.1);
  sc.mutable_time_step()->mutable_fixed()->set_dt(0.01);  // ~40x the acoustic limit
  auto s = make(sc);
  v1::StepSessionResponse resp;
  ASSERT_TRUE(step(s, steps(1000), &resp).ok());
  EXPECT_LT(resp.steps_taken(), 1000);
  EXPECT_FALSE(resp.truncated());
  EXPECT_EQ(resp.state(), v1::SESSION_STATE_DIVERGED);
  EXPECT_FALSE(resp.diagnosis().message().empty());
  EXPECT_NE(resp.diagnosis().check(), v1::DIVERGENCE_CHECK_UNSPECIFIED);
  const absl::Status st = step(s, steps(1), &resp);
  EXPECT_EQ(st.code(), absl::StatusCode::kFailedPrecondition) << st;
  EXPECT_EQ(st.message(),
            "session diverged: " + resp.diagnosis().message() + " (ResetSession starts it over)");
}

// A call that would take minutes, stopped by each signal in turn from another thread; the
// session is free at once after each.
TEST_F(StepSessionTest, CancelShutdownAndDeadlineStopTheRun) {
  auto s = make(dam_break(0.02));
  std::atomic<bool> cancelled{false}, stopping{false};
  CallSignals call;
  call.cancelled = [&] { return cancelled.load(); };
  call.shutting_down = [&] { return stopping.load(); };
  const auto after = [](milliseconds wait, std::atomic<bool>* flag) {
    return std::thread([=] {
      std::this_thread::sleep_for(wait);
      *flag = true;
    });
  };
  {
    std::thread canceller = after(milliseconds(200), &cancelled);
    v1::StepSessionResponse resp;
    const absl::Status st = step(s, steps(kMaxSteps), &resp, call);
    canceller.join();
    EXPECT_EQ(st.code(), absl::StatusCode::kCancelled) << st;
    EXPECT_EQ(st.message(), "call cancelled");
    cancelled = false;
  }
  {
    std::thread stopper = after(milliseconds(200), &stopping);
    v1::StepSessionResponse resp;
    const auto t0 = Clock::now();
    const absl::Status st = step(s, steps(kMaxSteps), &resp, call);
    stopper.join();
    EXPECT_TRUE(st.ok()) << st;
    EXPECT_TRUE(resp.truncated());
    EXPECT_GT(resp.steps_taken(), 0);
    EXPECT_LT(Clock::now() - t0, std::chrono::seconds(2));
    stopping = false;
  }
  {
    call.deadline = Clock::now() + milliseconds(300);
    v1::StepSessionResponse resp;
    const absl::Status st = step(s, steps(kMaxSteps), &resp, call);
    // Stopped at the stop time, 30 ms before the deadline: in time, unless the last step ran
    // past it.
    EXPECT_TRUE(st.ok() || st.code() == absl::StatusCode::kDeadlineExceeded) << st;
    if (!st.ok()) {
      EXPECT_EQ(st.message(), "deadline passed while stepping");
    }
    EXPECT_TRUE(resp.truncated());
    EXPECT_GT(resp.steps_taken(), 0);
    EXPECT_LT(Clock::now() - call.deadline, milliseconds(500));
  }
  v1::StepSessionResponse resp;
  const auto t0 = Clock::now();
  ASSERT_TRUE(step(s, steps(3), &resp).ok());
  EXPECT_EQ(resp.steps_taken(), 3);
  EXPECT_LT(Clock::now() - t0, std::chrono::seconds(1)) << "a stopped job kept the session";
}

TEST(CallSignals, StopTimeLeavesATenthOfTheTimeLeftAtMost100Ms) {
  CallSignals call;
  EXPECT_EQ(call.stop_time(), Clock::time_point::max());
  call.deadline = Clock::now() + std::chrono::seconds(10);
  EXPECT_EQ(call.deadline - call.stop_time(), milliseconds(100));
  call.deadline = Clock::now() + milliseconds(200);
  const auto margin = call.deadline - call.stop_time();
  EXPECT_GT(margin, milliseconds(15));
  EXPECT_LE(margin, milliseconds(20));
}

}  // namespace
}  // namespace sph::service
