// send_checkpoint without gRPC: a session's checkpoint arrives in pieces of at most the chunk
// size, back to back, the first carrying the step, time and format version, and put together
// they are a checkpoint that restores the session; a client gone ends the transfer, CANCELLED.
#include "server/service/checkpoint_chunks.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "server/scenes/example_scenes.h"
#include "server/service/checkpoint.h"
#include "server/convert/convert.h"
#include "server/service/session_manager.h"

namespace sph::service {
namespace {

v1::Scene small_dam_break() {
  scenes::DamBreakOptions o;
  o.spacing = 0.1;
  return convert::scene_to_proto(scenes::dam_break_2d(o));
}

TEST(CheckpointChunks, PiecesBackToBackMakeACheckpointThatRestores) {
  SessionManager manager(Limits{}, 1);
  auto s = manager.create(small_dam_break());
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_EQ((*s)->advance(4, INFINITY, nullptr).steps, 4);
  constexpr int64_t kChunk = 1000;
  std::vector<v1::CheckpointSessionResponse> got;
  ASSERT_TRUE(send_checkpoint(s->get(), "test", kChunk, [&](const auto& msg) {
                got.push_back(msg);
                return true;
              }).ok());
  ASSERT_GT(got.size(), 2u);
  std::string file;
  for (size_t k = 0; k < got.size(); ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(got[k].offset(), static_cast<int64_t>(file.size()));
    EXPECT_EQ(got[k].total_bytes(), got[0].total_bytes());
    EXPECT_LE(got[k].data().size(), static_cast<size_t>(kChunk));
    if (k + 1 < got.size()) {
      EXPECT_EQ(got[k].data().size(), static_cast<size_t>(kChunk));
    }
    if (k > 0) {
      EXPECT_EQ(got[k].step(), 0);
      EXPECT_EQ(got[k].format_version(), 0);
    }
    file += got[k].data();
  }
  EXPECT_EQ(static_cast<int64_t>(file.size()), got[0].total_bytes());
  EXPECT_EQ(got[0].step(), 4);
  EXPECT_EQ(got[0].time(), (*s)->time());
  EXPECT_EQ(got[0].format_version(), static_cast<int32_t>(kCheckpointFormatVersion));
  auto read = read_checkpoint_file(file);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->header.step(), 4);
  auto restored = manager.restore(file);
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ((*restored)->describe(false).diagnostics().step(), 4);
}

TEST(CheckpointChunks, AClientGoneEndsTheTransferCancelled) {
  SessionManager manager(Limits{}, 1);
  auto s = manager.create(small_dam_break());
  ASSERT_TRUE(s.ok()) << s.status();
  int pieces = 0;
  const absl::Status st = send_checkpoint(s->get(), "test", 1024, [&](const auto&) {
    return ++pieces < 2;  // takes the first piece, refuses the second
  });
  EXPECT_EQ(st.code(), absl::StatusCode::kCancelled) << st;
  EXPECT_EQ(st.message(), "client went away");
  EXPECT_EQ(pieces, 2);
}

}  // namespace
}  // namespace sph::service
