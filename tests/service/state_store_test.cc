// The state directory (state_store.h) against real file systems: a write replaces the file
// whole and a failed one (a temporary path that cannot be a file, a full device, a full tmpfs, a
// read-only mount) leaves the old file as it was and says why with the errno text; a second
// store on the same directory is refused by the lock; leftovers of a killed writer are cleared;
// files are moved aside to quarantine/. The tmpfs cases need mount(2) and skip without it.
#include "server/service/state_store.h"

#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace sph::service {
namespace {

namespace fs = std::filesystem;

class StateStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("state-store-test-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    ::umount2((dir_ / "mnt").c_str(), MNT_DETACH);
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  static std::string slurp(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  }
  // A tmpfs of `bytes` at dir_/mnt, or false where mount(2) is not allowed.
  bool mount_tmpfs(size_t bytes) {
    fs::create_directories(dir_ / "mnt");
    const std::string opts = "size=" + std::to_string(bytes);
    return ::mount("tmpfs", (dir_ / "mnt").c_str(), "tmpfs", 0, opts.c_str()) == 0;
  }
  fs::path dir_;
};

TEST_F(StateStoreTest, AWriteReplacesTheFileWholeAndRemoveDeletesIt) {
  auto store = StateStore::open((dir_ / "state").string());
  ASSERT_TRUE(store.ok()) << store.status();
  const std::string path = (*store)->path_of("sessions/abc");
  EXPECT_EQ(path, fs::canonical(dir_ / "state").string() + "/abc.ckpt");
  ASSERT_TRUE((*store)->write("sessions/abc", "first").ok());
  ASSERT_TRUE((*store)->write("sessions/abc", "second, longer").ok());
  EXPECT_EQ(slurp(path), "second, longer");
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  ASSERT_TRUE((*store)->write("sessions/x.y", "other").ok());
  const auto found = (*store)->list();
  ASSERT_EQ(found.size(), 2u);
  EXPECT_EQ(found[0].session_id, "abc");
  EXPECT_EQ(found[0].bytes, 14);
  EXPECT_EQ(found[1].session_id, "x.y");
  EXPECT_TRUE((*store)->remove("sessions/abc").ok());
  EXPECT_FALSE(fs::exists(path));
  EXPECT_TRUE((*store)->remove("sessions/abc").ok());  // none: fine
  EXPECT_EQ((*store)->list().size(), 1u);
}

TEST_F(StateStoreTest, ASecondStoreOnTheDirectoryIsRefusedByTheLock) {
  auto first = StateStore::open(dir_.string());
  ASSERT_TRUE(first.ok()) << first.status();
  auto second = StateStore::open(dir_.string());
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(
      second.status().message().find("in use by another sphd (pid " + std::to_string(::getpid())),
      std::string::npos)
      << second.status();
  first->reset();  // released: the next one gets it
  EXPECT_TRUE(StateStore::open(dir_.string()).ok());
}

TEST_F(StateStoreTest, ADirectoryThatCannotBeMadeIsAClearError) {
  std::ofstream(dir_ / "file") << "x";
  auto st = StateStore::open((dir_ / "file").string());
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.status().message().find("is not a directory"), std::string::npos) << st.status();
  st = StateStore::open((dir_ / "file" / "below").string());
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.status().message().find("cannot create"), std::string::npos) << st.status();
}

TEST_F(StateStoreTest, LeftoversOfAKilledWriterAreClearedAndOtherFilesIgnored) {
  std::ofstream(dir_ / "abc.ckpt.tmp") << "half a file";
  std::ofstream(dir_ / "notes.txt") << "not mine";
  auto store = StateStore::open(dir_.string());
  ASSERT_TRUE(store.ok());
  EXPECT_FALSE(fs::exists(dir_ / "abc.ckpt.tmp"));
  EXPECT_TRUE(fs::exists(dir_ / "notes.txt"));
  EXPECT_TRUE((*store)->list().empty());
}

TEST_F(StateStoreTest, AFailedWriteKeepsTheOldFileAndNamesTheError) {
  auto store = StateStore::open(dir_.string());
  ASSERT_TRUE(store.ok());
  ASSERT_TRUE((*store)->write("sessions/s", "good").ok());
  const std::string path = (*store)->path_of("sessions/s");
  // The temporary path cannot be a file.
  fs::create_directories(path + ".tmp");
  absl::Status st = (*store)->write("sessions/s", "better");
  EXPECT_EQ(st.code(), absl::StatusCode::kInternal);
  EXPECT_NE(st.message().find("creating " + path + ".tmp: Is a directory (EISDIR)"),
            std::string::npos)
      << st;
  EXPECT_EQ(slurp(path), "good");
  fs::remove(path + ".tmp");
  // A full device: write(2) fails with ENOSPC.
  fs::create_symlink("/dev/full", path + ".tmp");
  st = (*store)->write("sessions/s", "better");
  EXPECT_EQ(st.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(st.message().find("No space left on device (ENOSPC)"), std::string::npos) << st;
  EXPECT_EQ(slurp(path), "good");
  EXPECT_FALSE(fs::exists(fs::symlink_status(path + ".tmp")));  // the temporary path is cleared
  EXPECT_TRUE((*store)->write("sessions/s", "better").ok());
  EXPECT_EQ(slurp(path), "better");
}

TEST_F(StateStoreTest, AFullTmpfsKeepsTheOldFile) {
  if (!mount_tmpfs(64 << 10)) GTEST_SKIP() << "mount(2) of a tmpfs not allowed here";
  auto store = StateStore::open((dir_ / "mnt").string());
  ASSERT_TRUE(store.ok());
  const std::string old(40 << 10, 'a');
  ASSERT_TRUE((*store)->write("sessions/s", old).ok());
  // The old file and the new one do not both fit.
  const absl::Status st = (*store)->write("sessions/s", std::string(40 << 10, 'b'));
  EXPECT_EQ(st.code(), absl::StatusCode::kResourceExhausted) << st;
  EXPECT_NE(st.message().find("No space left on device"), std::string::npos) << st;
  EXPECT_EQ(slurp((*store)->path_of("sessions/s")), old);
  EXPECT_TRUE((*store)->write("sessions/s", std::string(10 << 10, 'c')).ok());
}

TEST_F(StateStoreTest, AReadOnlyMountKeepsTheOldFile) {
  if (!mount_tmpfs(1 << 20)) GTEST_SKIP() << "mount(2) of a tmpfs not allowed here";
  const fs::path mnt = dir_ / "mnt";
  {
    auto store = StateStore::open(mnt.string());
    ASSERT_TRUE(store.ok());
    ASSERT_TRUE((*store)->write("sessions/s", "good").ok());
  }
  auto store = StateStore::open(mnt.string());
  ASSERT_TRUE(store.ok());
  ASSERT_EQ(::mount("tmpfs", mnt.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, nullptr), 0);
  const absl::Status st = (*store)->write("sessions/s", "better");
  EXPECT_EQ(st.code(), absl::StatusCode::kPermissionDenied) << st;
  EXPECT_NE(st.message().find("Read-only file system (EROFS)"), std::string::npos) << st;
  EXPECT_EQ(slurp(mnt / "s.ckpt"), "good");
}

TEST_F(StateStoreTest, QuarantineMovesAFileAside) {
  auto store = StateStore::open(dir_.string());
  ASSERT_TRUE(store.ok());
  ASSERT_TRUE((*store)->write("sessions/bad", "junk").ok());
  auto moved = (*store)->quarantine((*store)->path_of("sessions/bad"));
  ASSERT_TRUE(moved.ok()) << moved.status();
  EXPECT_EQ(moved->rfind((*store)->dir() + "/quarantine/bad.ckpt.bad-", 0), 0u) << *moved;
  EXPECT_EQ(slurp(*moved), "junk");
  EXPECT_TRUE((*store)->list().empty());
  // The same file again in the same second gets a name of its own.
  ASSERT_TRUE((*store)->write("sessions/bad", "junk 2").ok());
  auto again = (*store)->quarantine((*store)->path_of("sessions/bad"));
  ASSERT_TRUE(again.ok());
  EXPECT_NE(*again, *moved);
}

}  // namespace
}  // namespace sph::service
