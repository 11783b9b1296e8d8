#include "server/service/state_store.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ctime>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/strip.h"

namespace sph::service {
namespace {

constexpr absl::string_view kSuffix = ".ckpt";
constexpr absl::string_view kTmpSuffix = ".ckpt.tmp";
constexpr absl::string_view kPrefix = "sessions/";

// "No space left on device (ENOSPC)".
std::string errno_text(int e) {
  const char* name = strerrorname_np(e);
  return absl::StrFormat("%s (%s)", std::strerror(e), name ? name : absl::StrCat("errno ", e));
}

absl::Status io_error(int e, const std::string& what) {
  const std::string msg = absl::StrCat(what, ": ", errno_text(e));
  switch (e) {
    case ENOSPC:
    case EDQUOT:
      return absl::ResourceExhaustedError(msg);
    case EACCES:
    case EPERM:
    case EROFS:
      return absl::PermissionDeniedError(msg);
    default:
      return absl::InternalError(msg);
  }
}

// Closes a file descriptor at scope exit.
struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

std::string utc_stamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

}  // namespace

absl::StatusOr<std::unique_ptr<StateStore>> StateStore::open(const std::string& dir_in) {
  std::string dir = dir_in;
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  if (dir.empty()) return absl::InvalidArgumentError("--state_dir: empty path");
  if (::mkdir(dir.c_str(), 0700) != 0 && errno != EEXIST) {
    return absl::FailedPreconditionError(
        absl::StrCat("--state_dir: cannot create ", dir, ": ", errno_text(errno)));
  }
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
    return absl::FailedPreconditionError(absl::StrCat("--state_dir: ", dir, " is not a directory"));
  }
  // Absolute, so that logs and Durability.path name the file wherever they are read.
  if (char* real = ::realpath(dir.c_str(), nullptr)) {
    dir = real;
    std::free(real);
  }
  const std::string lock_path = dir + "/LOCK";
  // Held read-only (flock needs no write access), so that nothing stays open for writing between
  // checkpoints.
  const int fd = ::open(lock_path.c_str(), O_RDONLY | O_CREAT | O_CLOEXEC, 0600);
  if (fd < 0) {
    return absl::FailedPreconditionError(absl::StrCat("--state_dir: cannot open the lock file ",
                                                      lock_path, ": ", errno_text(errno)));
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    char pid[32] = {};
    const ssize_t n = ::pread(fd, pid, sizeof pid - 1, 0);
    ::close(fd);
    if (e == EWOULDBLOCK) {
      return absl::FailedPreconditionError(absl::StrFormat(
          "--state_dir: %s is in use by another sphd (pid %s holds the lock on %s); one server "
          "per state directory",
          dir, n > 0 ? std::string(absl::StripTrailingAsciiWhitespace(pid)) : "unknown",
          lock_path));
    }
    return absl::FailedPreconditionError(
        absl::StrCat("--state_dir: cannot lock ", lock_path, ": ", errno_text(e)));
  }
  {
    // The pid is only for the other server's message; the lock holds without it.
    const std::string me = absl::StrCat(::getpid(), "\n");
    Fd w{::open(lock_path.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC)};
    if (w.fd >= 0) (void)!::write(w.fd, me.data(), me.size());
  }
  std::unique_ptr<StateStore> store(new StateStore(dir, fd));
  // Temporary files of a server that was killed while writing: never a session's good file.
  DIR* d = ::opendir(dir.c_str());
  if (d) {
    while (dirent* e = ::readdir(d)) {
      const std::string name = e->d_name;
      if (absl::EndsWith(name, kTmpSuffix)) ::unlink((dir + "/" + name).c_str());
    }
    ::closedir(d);
  }
  return store;
}

StateStore::~StateStore() { ::close(lock_fd_); }  // closing releases the flock

std::string StateStore::path_of(const std::string& session_name) const {
  absl::string_view id = session_name;
  if (absl::StartsWith(id, kPrefix)) id.remove_prefix(kPrefix.size());
  return absl::StrCat(dir_, "/", id, kSuffix);
}

absl::Status StateStore::sync_dir() const {
  Fd d{::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)};
  if (d.fd < 0) return io_error(errno, "opening the directory " + dir_);
  if (::fsync(d.fd) != 0) return io_error(errno, "fsync of the directory " + dir_);
  return absl::OkStatus();
}

absl::Status StateStore::write(const std::string& session_name, std::string_view bytes) {
  std::lock_guard lock(write_mutex_);
  const std::string path = path_of(session_name);
  const std::string tmp = absl::StrCat(path, ".tmp");
  const auto fail = [&](int e, const std::string& what) {
    ::unlink(tmp.c_str());
    return io_error(e, what);
  };
  {
    Fd f{::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600)};
    if (f.fd < 0) return fail(errno, "creating " + tmp);
    size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(f.fd, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return fail(errno, absl::StrFormat("writing %s (at byte %d)", tmp, done));
      if (n == 0) return fail(EIO, "writing " + tmp);
      done += static_cast<size_t>(n);
    }
    if (::fsync(f.fd) != 0) return fail(errno, "fsync of " + tmp);
    const int fd = f.fd;
    f.fd = -1;
    if (::close(fd) != 0) return fail(errno, "closing " + tmp);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    return fail(errno, absl::StrCat("renaming ", tmp, " to ", path));
  }
  // The rename is durable once the directory is; the file is whole either way.
  return sync_dir();
}

absl::Status StateStore::remove(const std::string& session_name) {
  std::lock_guard lock(write_mutex_);
  const std::string path = path_of(session_name);
  if (::unlink(path.c_str()) != 0 && errno != ENOENT) return io_error(errno, "removing " + path);
  return sync_dir();
}

std::vector<StateStore::Found> StateStore::list() const {
  std::vector<Found> out;
  DIR* d = ::opendir(dir_.c_str());
  if (!d) return out;
  while (dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.size() <= kSuffix.size() || !absl::EndsWith(name, kSuffix)) continue;
    Found f;
    f.session_id = name.substr(0, name.size() - kSuffix.size());
    f.path = dir_ + "/" + name;
    struct stat st {};
    if (::stat(f.path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) continue;
    f.bytes = st.st_size;
    out.push_back(std::move(f));
  }
  ::closedir(d);
  std::sort(out.begin(), out.end(),
            [](const Found& a, const Found& b) { return a.session_id < b.session_id; });
  return out;
}

absl::StatusOr<std::string> StateStore::read(const std::string& path) const {
  Fd f{::open(path.c_str(), O_RDONLY | O_CLOEXEC)};
  if (f.fd < 0) return io_error(errno, "opening " + path);
  std::string out;
  char buf[1 << 16];
  while (true) {
    const ssize_t n = ::read(f.fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return io_error(errno, "reading " + path);
    if (n == 0) break;
    out.append(buf, static_cast<size_t>(n));
  }
  return out;
}

absl::StatusOr<std::string> StateStore::quarantine(const std::string& path) const {
  const std::string qdir = dir_ + "/quarantine";
  if (::mkdir(qdir.c_str(), 0700) != 0 && errno != EEXIST) {
    return io_error(errno, "creating " + qdir);
  }
  const std::string base = path.substr(path.rfind('/') + 1);
  std::string to = absl::StrCat(qdir, "/", base, ".bad-", utc_stamp());
  for (int k = 2; ::access(to.c_str(), F_OK) == 0; ++k) {
    to = absl::StrCat(qdir, "/", base, ".bad-", utc_stamp(), "-", k);
  }
  if (::rename(path.c_str(), to.c_str()) != 0) {
    return io_error(errno, absl::StrCat("moving ", path, " to ", to));
  }
  if (absl::Status st = sync_dir(); !st.ok()) return st;
  return to;
}

}  // namespace sph::service
