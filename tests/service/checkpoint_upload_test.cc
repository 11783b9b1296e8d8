// receive_checkpoint without gRPC: a checkpoint uploaded in pieces arrives whole with the
// session_id of its first message and a reservation that counts it against the limits until
// restore() takes it over; it is judged from its header as soon as that is in, so a checkpoint
// over the limits is refused before the rest is read; another session_id later, bytes past the
// announced end, a file that is no checkpoint, a cancelled call and a shutdown are refused with
// their status, and a refused upload gives its reservation back.
#include "server/service/checkpoint_upload.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "server/scenes/example_scenes.h"
#include "server/convert/convert.h"

namespace sph::service {
namespace {

// A fake client's upload: `file` in pieces of `piece` bytes, the first naming `session_id`.
class FakeUpload {
 public:
  FakeUpload(std::string file, size_t piece, std::string session_id)
      : file_(std::move(file)), piece_(piece), session_id_(std::move(session_id)) {}

  // Messages after the first name this session_id.
  std::string later_session_id;
  int reads = 0;  // messages handed out
  size_t pieces() const { return (file_.size() + piece_ - 1) / piece_; }

  UploadReader reader() {
    return [this](v1::RestoreSessionRequest* msg) {
      const size_t at = static_cast<size_t>(reads) * piece_;
      if (at >= file_.size()) return false;
      msg->Clear();
      msg->set_session_id(reads == 0 ? session_id_ : later_session_id);
      msg->set_data(file_.substr(at, piece_));
      ++reads;
      return true;
    };
  }

 private:
  std::string file_;
  size_t piece_;
  std::string session_id_;
};

v1::Scene small_dam_break() {
  scenes::DamBreakOptions o;
  o.spacing = 0.1;
  return convert::scene_to_proto(scenes::dam_break_2d(o));
}

class CheckpointUploadTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Limits limits;
    limits.max_sessions = 2;
    manager_ = std::make_unique<SessionManager>(limits, 1);
    auto s = manager_->create(small_dam_break(), "original");
    ASSERT_TRUE(s.ok()) << s.status();
    ASSERT_EQ((*s)->advance(3, INFINITY, nullptr).steps, 3);
    file_ = (*s)->checkpoint("test");
  }

  // Whether a session can be created now, within max_sessions.
  absl::Status create_one() {
    auto s = manager_->create(small_dam_break());
    if (s.ok()) return manager_->remove((*s)->name());
    return s.status();
  }

  std::unique_ptr<SessionManager> manager_;
  std::string file_;
};

TEST_F(CheckpointUploadTest, ArrivesWholeWithAReservationRestoreTakesOver) {
  FakeUpload client(file_, 1000, "copy");
  client.later_session_id = "copy";  // repeating it is allowed
  auto up = receive_checkpoint(manager_.get(), client.reader(), CallSignals{});
  ASSERT_TRUE(up.ok()) << up.status();
  EXPECT_EQ(static_cast<size_t>(client.reads), client.pieces());
  EXPECT_EQ(up->file, file_);
  EXPECT_EQ(up->session_id, "copy");
  ASSERT_NE(up->reservation, nullptr);
  // The original and the upload take the two sessions allowed.
  const absl::Status full = create_one();
  EXPECT_EQ(full.code(), absl::StatusCode::kResourceExhausted) << full;
  EXPECT_NE(full.message().find("max_sessions"), std::string::npos) << full;
  auto s = manager_->restore(up->file, up->session_id, std::move(up->reservation));
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ((*s)->name(), "sessions/copy");
  EXPECT_EQ((*s)->describe(false).diagnostics().step(), 3);
  EXPECT_EQ(manager_->size(), 2);
}

TEST_F(CheckpointUploadTest, OverTheLimitsIsRefusedAsSoonAsTheHeaderIsIn) {
  Limits tight;
  tight.max_session_bytes = 1000;
  SessionManager small(tight, 1);
  FakeUpload client(file_, 100, "");
  auto up = receive_checkpoint(&small, client.reader(), CallSignals{});
  EXPECT_EQ(up.status().code(), absl::StatusCode::kResourceExhausted) << up.status();
  EXPECT_NE(up.status().message().find("max_session_bytes"), std::string::npos) << up.status();
  EXPECT_LT(static_cast<size_t>(client.reads), client.pieces() / 2) << "read on after the header";
}

TEST_F(CheckpointUploadTest, RefusalsNameWhatIsWrongAndGiveTheReservationBack) {
  struct Case {
    std::string what;
    std::string file;
    std::string later_session_id;
    CallSignals call;
    absl::StatusCode code;
    std::string message_start;
  };
  std::vector<Case> cases = {
      {"another session_id later",
       file_,
       "other",
       {},
       absl::StatusCode::kInvalidArgument,
       "session_id: give it in the first message only"},
      {"bytes past the end",
       file_ + "x",
       "",
       {},
       absl::StatusCode::kInvalidArgument,
       "checkpoint: bytes past the end its header announces (" + std::to_string(file_.size()) +
           " bytes)"},
      {"no checkpoint",
       std::string(5000, 'x'),
       "",
       {},
       absl::StatusCode::kInvalidArgument,
       "checkpoint: "},
      {"cancelled", file_, "", {}, absl::StatusCode::kCancelled, "call cancelled"},
      {"shutting down", file_, "", {}, absl::StatusCode::kUnavailable, "server shutting down"},
  };
  cases[3].call.cancelled = [] { return true; };
  cases[4].call.shutting_down = [] { return true; };
  for (const Case& c : cases) {
    // Pieces that hold the header whole, so the reservation is made by the first.
    FakeUpload client(c.file, std::min<size_t>(c.file.size() - 1, 4000), "copy");
    client.later_session_id = c.later_session_id;
    auto up = receive_checkpoint(manager_.get(), client.reader(), c.call);
    EXPECT_EQ(up.status().code(), c.code) << c.what << ": " << up.status();
    EXPECT_EQ(up.status().message().substr(0, c.message_start.size()), c.message_start)
        << c.what << ": " << up.status();
    EXPECT_TRUE(create_one().ok()) << c.what << ": the refused upload kept its reservation";
  }
}

TEST_F(CheckpointUploadTest, AStreamEndingBeforeTheHeaderLeavesRestoreToSayWhy) {
  FakeUpload client(file_.substr(0, 10), 4, "");
  auto up = receive_checkpoint(manager_.get(), client.reader(), CallSignals{});
  ASSERT_TRUE(up.ok()) << up.status();
  EXPECT_EQ(up->file, file_.substr(0, 10));
  EXPECT_EQ(up->reservation, nullptr);
  auto s = manager_->restore(up->file, up->session_id, std::move(up->reservation));
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << s.status();
  EXPECT_EQ(s.status().message().substr(0, 12), "checkpoint: ") << s.status();
}

}  // namespace
}  // namespace sph::service
