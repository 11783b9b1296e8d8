// FrameStream without gRPC: a real session streamed into a fake client. A driving stream sends a
// frame every N steps until max_frames, or every interval of simulated time until until_time;
// a lossless reader gets every frame while a stalled latest-only one gets the newest with a count
// of those it missed; a client gone, a cancelled call, a shutdown, a deadline and a deleted
// session each end the stream with their status; a diverged session's stream ends with its
// diagnosis; check() refuses bad requests naming the field.
#include "server/service/frame_stream.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "server/scenes/example_scenes.h"
#include "server/convert/convert.h"
#include "server/service/session_manager.h"

namespace sph::service {
namespace {

using std::chrono::milliseconds;

// A 2D dam break of 200 fluid particles (and the tank's solid particles).
v1::Scene small_dam_break() {
  scenes::DamBreakOptions o;
  o.spacing = 0.1;
  return convert::scene_to_proto(scenes::dam_break_2d(o));
}

// The same with a time step ~40 times the acoustic limit: it diverges within a few steps.
v1::Scene exploding_dam_break() {
  v1::Scene sc = small_dam_break();
  sc.mutable_time_step()->mutable_fixed()->set_dt(0.01);
  return sc;
}

// What a client of the stream received.
struct Received {
  std::vector<v1::FrameHeader> frames;  // the header of each frame, in order
  std::vector<v1::Diagnosis> diagnoses;
  int messages = 0;
  bool chunks_in_order = true;  // every frame's chunks 0..num_chunks-1, of its frame_index
  int64_t payload_bytes_short = 0;
  bool chunk_after_diagnosis = false;
};

// A fake client: records what it is sent; `on_frame(k)` runs once frame k is complete and may
// stall or act on the session; `refuse_from` (if >= 0) is the first message it refuses (gone).
class FakeClient {
 public:
  std::function<void(int)> on_frame;
  int refuse_from = -1;
  Received got;

  FrameStream::Sink sink() {
    return [this](const v1::StreamFramesResponse& msg) { return take(msg); };
  }

 private:
  bool take(const v1::StreamFramesResponse& msg) {
    if (refuse_from >= 0 && got.messages >= refuse_from) return false;
    ++got.messages;
    if (msg.has_diagnosis()) got.diagnoses.push_back(msg.diagnosis());
    if (!msg.has_chunk()) return true;
    if (!got.diagnoses.empty()) got.chunk_after_diagnosis = true;
    const v1::FrameChunk& c = msg.chunk();
    if (c.chunk_index() == 0) {
      if (!c.has_header() ||
          (!got.frames.empty() && next_chunk_ != got.frames.back().num_chunks())) {
        got.chunks_in_order = false;
      }
      got.frames.push_back(c.header());
      next_chunk_ = 0;
      payload_ = 0;
    }
    if (got.frames.empty() || c.chunk_index() != next_chunk_ ||
        c.frame_index() != got.frames.back().frame_index()) {
      got.chunks_in_order = false;
      return true;
    }
    ++next_chunk_;
    payload_ += static_cast<int64_t>(c.data().size());
    const v1::FrameHeader& h = got.frames.back();
    if (next_chunk_ == h.num_chunks()) {
      got.payload_bytes_short += h.payload_bytes() - payload_;
      if (on_frame) on_frame(static_cast<int>(got.frames.size()) - 1);
    }
    return true;
  }

  int next_chunk_ = 0;
  int64_t payload_ = 0;
};

class FrameStreamTest : public ::testing::Test {
 protected:
  std::shared_ptr<Session> make(const v1::Scene& scene, const std::string& id) {
    auto s = manager_.create(scene, id);
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *s : nullptr;
  }

  // check(), then run() with the session in use, as StreamFrames does.
  absl::Status stream(const std::shared_ptr<Session>& s, const v1::StreamFramesRequest& req,
                      FakeClient* client, const CallSignals& call = {}) {
    if (absl::Status st = stream_.check(*s, req); !st.ok()) return st;
    Session::Use use(s.get());
    return stream_.run(s, req, call, client->sink());
  }

  static v1::StreamFramesRequest every_steps(int64_t steps, int64_t max_frames) {
    v1::StreamFramesRequest req;
    req.set_every_steps(steps);
    req.set_max_frames(max_frames);
    req.mutable_frame()->add_fields(v1::FIELD_POSITION);
    return req;
  }

  SessionManager manager_{Limits{}, 1};
  StepPool pool_{2};
  // Chunks of 1 KiB: a frame of 200 2D float32 positions (1600 bytes) comes in two.
  FrameStream stream_{&pool_, manager_.limits().max_steps_per_call, 1024};
};

TEST_F(FrameStreamTest, AFrameEveryNStepsUntilMaxFrames) {
  auto s = make(small_dam_break(), "steps");
  FakeClient client;
  ASSERT_TRUE(stream(s, every_steps(3, 5), &client).ok());
  const Received& got = client.got;
  ASSERT_EQ(got.frames.size(), 5u);
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(got.frames[k].frame_index(), k);
    EXPECT_EQ(got.frames[k].step(), 3 * k);
    EXPECT_EQ(got.frames[k].frames_missed(), 0);
    EXPECT_EQ(got.frames[k].num_particles(), 200);
    EXPECT_EQ(got.frames[k].num_chunks(), 2);
  }
  EXPECT_TRUE(got.chunks_in_order);
  EXPECT_EQ(got.payload_bytes_short, 0);
  EXPECT_TRUE(got.diagnoses.empty());
  // The last frame is the session's state: no steps after it.
  EXPECT_EQ(s->describe(false).diagnostics().step(), 12);
  EXPECT_FALSE(s->hub().has_subscribers());
}

TEST_F(FrameStreamTest, AFrameEveryIntervalOfSimulatedTimeUntilUntilTime) {
  auto s = make(small_dam_break(), "time");
  v1::StreamFramesRequest req;
  req.set_every_time(0.01);
  req.set_until_time(0.05);
  FakeClient client;
  ASSERT_TRUE(stream(s, req, &client).ok());
  const Received& got = client.got;
  ASSERT_EQ(got.frames.size(), 6u);  // t = 0, 0.01, ..., 0.05
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(got.frames[k].time(), 0.01 * k, 1e-10);
  EXPECT_GT(got.frames[1].step(), 1) << "an interval of several steps";
  EXPECT_NEAR(s->time(), 0.05, 1e-10);
}

// A stream given the first one's grid origin (a client resuming after a restart) lands its
// frames on that grid: the session first advances to the next frame time or step, and the frame
// times are bitwise the first stream's, whatever step it started from.
TEST_F(FrameStreamTest, AStreamWithAGridOriginLandsOnTheFirstStreamsFrames) {
  auto a = make(small_dam_break(), "first");
  auto b = make(small_dam_break(), "resumed");
  v1::StreamFramesRequest req;
  req.set_every_time(0.01);
  req.set_until_time(0.05);
  FakeClient first;
  ASSERT_TRUE(stream(a, req, &first).ok());
  ASSERT_EQ(first.got.frames.size(), 6u);
  ASSERT_EQ(b->advance(3, INFINITY, nullptr).steps, 3);  // between frames 0 and 1
  ASSERT_GT(b->time(), 0);
  ASSERT_LT(b->time(), first.got.frames[1].time());
  req.set_every_time_origin(0);
  FakeClient resumed;
  ASSERT_TRUE(stream(b, req, &resumed).ok());
  ASSERT_EQ(resumed.got.frames.size(), 5u);
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(resumed.got.frames[k].time(), first.got.frames[k + 1].time()) << k;
    EXPECT_EQ(resumed.got.frames[k].step(), first.got.frames[k + 1].step()) << k;
  }
  EXPECT_EQ(first_frame_on_grid(0, 0.01, b->time()), 5);  // at until_time, the last frame
  EXPECT_EQ(first_frame_on_grid(0, 0.01, 0.03), 3);
  EXPECT_EQ(first_frame_on_grid(0, 0.01, 0.03 - 1e-15), 3);
  EXPECT_EQ(first_frame_on_grid(0, 0.01, 0.03 + 1e-15), 3);
  EXPECT_EQ(first_frame_on_grid(0.5, 0.01, 0.2), 0);

  auto c = make(small_dam_break(), "steps");
  ASSERT_EQ(c->advance(4, INFINITY, nullptr).steps, 4);
  v1::StreamFramesRequest steps = every_steps(3, 3);
  steps.set_every_steps_origin(0);
  FakeClient by_steps;
  ASSERT_TRUE(stream(c, steps, &by_steps).ok());
  ASSERT_EQ(by_steps.got.frames.size(), 3u);
  EXPECT_EQ(by_steps.got.frames[0].step(), 6);
  EXPECT_EQ(by_steps.got.frames[2].step(), 12);
  EXPECT_EQ(first_frame_on_step_grid(0, 3, 4), 2);
  EXPECT_EQ(first_frame_on_step_grid(0, 3, 6), 2);
  EXPECT_EQ(first_frame_on_step_grid(5, 3, 2), 0);
}

// A reader that stalls on the first frame it gets, recording the session's step after the stall.
struct StallingClient : FakeClient {
  explicit StallingClient(const Session* s) {
    on_frame = [this, s](int k) {
      if (k != 0) return;
      std::this_thread::sleep_for(milliseconds(300));
      step_after_stall = s->describe(false).diagnostics().step();
    };
  }
  int64_t step_after_stall = -1;
};

// The driver waits for a lossless reader: during the stall it gets two frames ahead (the
// mailbox's room) and steps to the third, whenever the reader first woke.
TEST_F(FrameStreamTest, LosslessReaderGetsEveryFrameAndHoldsTheDriverUp) {
  auto s = make(small_dam_break(), "lossless");
  StallingClient client(s.get());
  ASSERT_TRUE(stream(s, every_steps(2, 50), &client).ok());
  EXPECT_EQ(client.step_after_stall, 6);
  ASSERT_EQ(client.got.frames.size(), 50u);
  for (int k = 0; k < 50; ++k) {
    EXPECT_EQ(client.got.frames[k].step(), 2 * k);
    EXPECT_EQ(client.got.frames[k].frames_missed(), 0);
  }
}

// The driver runs on past a latest-only reader's stall; the mailbox keeps only the newest frame,
// counting those it replaced. (Which frame the reader gets first depends on thread scheduling;
// what it gets in all does not.)
TEST_F(FrameStreamTest, LatestOnlyReaderGetsTheNewestFrameAndTheCountItMissed) {
  auto s = make(small_dam_break(), "latest");
  v1::StreamFramesRequest req = every_steps(2, 50);
  req.set_delivery(v1::DELIVERY_LATEST_ONLY);
  StallingClient client(s.get());
  ASSERT_TRUE(stream(s, req, &client).ok());
  EXPECT_EQ(client.step_after_stall, 98) << "the stalled reader held the driver up";
  const std::vector<v1::FrameHeader>& frames = client.got.frames;
  // The first frame the reader got, then the newest after the stall, if that is another one.
  ASSERT_GE(frames.size(), 1u);
  ASSERT_LE(frames.size(), 2u);
  int64_t missed = 0;
  for (size_t k = 0; k < frames.size(); ++k) {
    EXPECT_EQ(frames[k].frame_index(), static_cast<int64_t>(k));
    missed += frames[k].frames_missed();
  }
  EXPECT_EQ(frames.back().step(), 98);
  EXPECT_GE(frames.back().frames_missed(), 1);
  EXPECT_EQ(static_cast<int64_t>(frames.size()) + missed, 50) << "every frame sent or counted";
}

TEST_F(FrameStreamTest, AClientGoneIsCancelledAndStopsTheDriver) {
  auto s = make(small_dam_break(), "gone");
  FakeClient client;
  client.refuse_from = 3;  // frame 1's second chunk
  const absl::Status st = stream(s, every_steps(1, 1'000'000), &client);
  EXPECT_EQ(st.code(), absl::StatusCode::kCancelled) << st;
  EXPECT_EQ(st.message(), "client went away");
  EXPECT_EQ(client.got.messages, 3);
  const int64_t step = s->describe(false).diagnostics().step();
  std::this_thread::sleep_for(milliseconds(100));
  EXPECT_EQ(s->describe(false).diagnostics().step(), step) << "the driver ran on";
  EXPECT_FALSE(s->hub().has_subscribers());
  EXPECT_FALSE(s->busy());
}

TEST_F(FrameStreamTest, DeletingTheSessionAbortsItsDrivingStream) {
  auto s = make(small_dam_break(), "deleted");
  FakeClient client;
  client.on_frame = [&](int k) {
    if (k == 1) {
      EXPECT_TRUE(manager_.remove(s->name()).ok());
    }
  };
  const absl::Status st = stream(s, every_steps(1, 1'000'000), &client);
  EXPECT_EQ(st.code(), absl::StatusCode::kAborted) << st;
  EXPECT_EQ(st.message(), "session sessions/deleted was deleted");
  EXPECT_LE(client.got.frames.size(), 4u) << "frames after the deletion beyond those queued";
}

// A watching stream with no driver is idle, so the writer sees every other reason to end.
TEST_F(FrameStreamTest, AnIdleWatcherEndsOnCancelShutdownDeadlineAndDeletion) {
  auto s = make(small_dam_break(), "watched");
  v1::StreamFramesRequest watch;
  watch.set_watch(true);
  const auto at_once = [] { return true; };
  struct Case {
    std::string what;
    CallSignals call;
    absl::StatusCode code;
    std::string message;
  };
  std::vector<Case> cases(3);
  cases[0] = {"cancelled", {}, absl::StatusCode::kCancelled, "call cancelled"};
  cases[0].call.cancelled = at_once;
  cases[1] = {"shutdown", {}, absl::StatusCode::kUnavailable, "server shutting down"};
  cases[1].call.shutting_down = at_once;
  cases[2] = {
      "deadline", {}, absl::StatusCode::kDeadlineExceeded, "deadline reached while streaming"};
  cases[2].call.deadline = CallSignals::Clock::now() + milliseconds(200);
  for (const Case& c : cases) {
    FakeClient client;
    const absl::Status st = stream(s, watch, &client, c.call);
    EXPECT_EQ(st.code(), c.code) << c.what << ": " << st;
    EXPECT_EQ(st.message(), c.message) << c.what;
    EXPECT_EQ(client.got.messages, 0) << c.what;
  }
  std::thread remover([&] {
    std::this_thread::sleep_for(milliseconds(100));
    EXPECT_TRUE(manager_.remove(s->name()).ok());
  });
  FakeClient client;
  const absl::Status st = stream(s, watch, &client);
  remover.join();
  EXPECT_EQ(st.code(), absl::StatusCode::kAborted) << st;
  EXPECT_EQ(st.message(), "session sessions/watched was deleted");
}

TEST_F(FrameStreamTest, ADivergedSessionsStreamEndsWithItsDiagnosis) {
  auto s = make(exploding_dam_break(), "exploding");
  FakeClient client;
  ASSERT_TRUE(stream(s, every_steps(1, 1000), &client).ok());
  ASSERT_TRUE(s->diverged());
  const Received& got = client.got;
  EXPECT_LT(got.frames.size(), 1000u);
  ASSERT_EQ(got.diagnoses.size(), 1u);
  EXPECT_FALSE(got.chunk_after_diagnosis);
  EXPECT_FALSE(got.diagnoses[0].message().empty());
  EXPECT_EQ(got.diagnoses[0].message(), s->diagnosis().message());
  EXPECT_NE(got.diagnoses[0].check(), v1::DIVERGENCE_CHECK_UNSPECIFIED);

  // Now it may be watched but not driven.
  const absl::Status refused = stream_.check(*s, every_steps(1, 10));
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition) << refused;
  EXPECT_EQ(refused.message(),
            "session diverged: " + s->diagnosis().message() + " (ResetSession starts it over)");
  v1::StreamFramesRequest watch;
  watch.set_watch(true);
  EXPECT_TRUE(stream_.check(*s, watch).ok());
}

TEST_F(FrameStreamTest, CheckRefusesBadRequestsNamingTheField) {
  auto s = make(small_dam_break(), "checked");
  ASSERT_EQ(s->advance(5, INFINITY, nullptr).steps, 5);
  struct Case {
    std::string what;
    std::function<void(v1::StreamFramesRequest*)> edit;
    std::string message_start;
  };
  const std::vector<Case> cases = {
      {"unknown field", [](auto* r) { r->mutable_frame()->add_fields(static_cast<v1::Field>(42)); },
       "frame.fields[1]: "},
      {"negative cadence", [](auto* r) { r->set_every_steps(-1); },
       "every_time, every_steps: must be >= 0"},
      {"NaN cadence", [](auto* r) { r->set_every_time(NAN); },
       "every_time, every_steps: must be >= 0"},
      {"two cadences", [](auto* r) { r->set_every_time(0.1); },
       "every_time, every_steps: give exactly one"},
      {"no cadence", [](auto* r) { r->set_every_steps(0); },
       "every_time, every_steps: give exactly one"},
      {"cadence over the step limit",
       [](auto* r) { r->set_every_steps(Limits{}.max_steps_per_call + 1); },
       "every_steps: at most 1000000 (max_steps_per_call), got 1000001"},
      {"negative end", [](auto* r) { r->set_max_frames(-1); },
       "until_time, max_frames: must be >= 0"},
      {"no end", [](auto* r) { r->set_max_frames(0); },
       "until_time, max_frames: give at least one"},
      {"until_time passed", [](auto* r) { r->set_until_time(1e-9); },
       "until_time: 1e-09 s is before the session's time"},
      {"time origin without every_time", [](auto* r) { r->set_every_time_origin(0); },
       "every_time_origin: only for a stream that advances the session with every_time > 0"},
      {"time origin ahead",
       [](auto* r) {
         r->set_every_steps(0);
         r->set_every_time(0.01);
         r->set_every_time_origin(1);
       },
       "every_time_origin: must be finite and at most the session's time"},
      {"step origin ahead", [](auto* r) { r->set_every_steps_origin(6); },
       "every_steps_origin: must be in [0, the session's step 5], got 6"},
  };
  for (const Case& c : cases) {
    v1::StreamFramesRequest req = every_steps(1, 10);
    c.edit(&req);
    const absl::Status st = stream_.check(*s, req);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << c.what << ": " << st;
    EXPECT_EQ(st.message().substr(0, c.message_start.size()), c.message_start) << c.what;
  }
  EXPECT_TRUE(stream_.check(*s, every_steps(1, 10)).ok());
  EXPECT_EQ(s->describe(false).diagnostics().step(), 5) << "check() stepped the session";
}

}  // namespace
}  // namespace sph::service
