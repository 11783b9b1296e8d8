// The server's state directory (sphd --state_dir): one checkpoint file per session, written
// atomically; a lock that keeps a second server out; the files a restarted server finds there,
// and a quarantine for those it cannot restore. Transport-free, and free of sessions: it stores
// bytes under session names (SessionManager decides what and when).
//
// Layout: DIR/LOCK (flock'd by the server that owns DIR, holding its pid), DIR/{id}.ckpt for
// session "sessions/{id}", DIR/{id}.ckpt.tmp while one is being written, and DIR/quarantine/ for
// the files moved aside.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace sph::service {

class StateStore {
 public:
  // Opens `dir` (creating it, mode 0700, if missing) and takes an exclusive flock on DIR/LOCK
  // for the store's lifetime; removes the temporary files a killed server left. FAILED_PRECONDITION
  // naming the other server's pid when it holds the lock; FAILED_PRECONDITION with the errno
  // text when the directory cannot be made or the lock file opened.
  static absl::StatusOr<std::unique_ptr<StateStore>> open(const std::string& dir);
  ~StateStore();
  StateStore(const StateStore&) = delete;
  StateStore& operator=(const StateStore&) = delete;

  const std::string& dir() const { return dir_; }
  // DIR/{id}.ckpt, the file of session "sessions/{id}".
  std::string path_of(const std::string& session_name) const;

  // Makes `bytes` the file of `session_name`: writes DIR/{id}.ckpt.tmp, fsyncs it, renames it
  // over DIR/{id}.ckpt and fsyncs the directory, so that after a crash at any point the file is
  // the old one or the new one, whole. On an error the old file is untouched and the temporary
  // one removed; the status names the step and the file and carries the errno text
  // (RESOURCE_EXHAUSTED for ENOSPC and EDQUOT, PERMISSION_DENIED for EACCES, EPERM and EROFS,
  // INTERNAL for others). Writes of all sessions are serialised.
  absl::Status write(const std::string& session_name, std::string_view bytes);
  // Removes the file of `session_name` (OK if there is none) and fsyncs the directory.
  absl::Status remove(const std::string& session_name);

  // The session files in the directory (DIR/*.ckpt), by name.
  struct Found {
    std::string session_id;  // the file name less ".ckpt"
    std::string path;
    int64_t bytes = 0;
  };
  std::vector<Found> list() const;
  // The whole file.
  absl::StatusOr<std::string> read(const std::string& path) const;
  // Moves `path` to DIR/quarantine/{file name}.bad-{UTC time, YYYYmmddTHHMMSSZ}; returns the
  // new path.
  absl::StatusOr<std::string> quarantine(const std::string& path) const;

 private:
  StateStore(std::string dir, int lock_fd) : dir_(std::move(dir)), lock_fd_(lock_fd) {}
  absl::Status sync_dir() const;

  const std::string dir_;
  const int lock_fd_;
  std::mutex write_mutex_;
};

}  // namespace sph::service
