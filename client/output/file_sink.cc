#include "client/output/file_sink.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace sph::client::output_internal {

FileSink::FileSink(std::string path, bool atomic) : path_(std::move(path)), atomic_(atomic) {
  tmp_path_ = atomic_ ? absl::StrCat(path_, ".", ::getpid(), ".tmp") : path_;
}

FileSink::~FileSink() {
  if (fd_ >= 0) {
    ::close(fd_);
    if (atomic_) ::unlink(tmp_path_.c_str());
  }
  delete[] buffer_;
}

absl::Status FileSink::open() {
  fd_ = ::open(tmp_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    return absl::PermissionDeniedError(
        absl::StrCat("cannot create ", path_, ": ", std::strerror(errno)));
  }
  buffer_ = new char[kBufferBytes];
  used_ = 0;
  return absl::OkStatus();
}

void FileSink::write_through(const char* p, size_t n) {
  while (n > 0 && error_ == 0) {
    const ssize_t w = ::write(fd_, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      error_ = errno;
      return;
    }
    p += w;
    n -= static_cast<size_t>(w);
  }
}

void FileSink::flush() {
  if (used_ > 0) write_through(buffer_, used_);
  used_ = 0;
}

void FileSink::write(const void* data, size_t n) {
  if (error_ != 0 || n == 0) return;
  const char* p = static_cast<const char*>(data);
  if (used_ + n <= kBufferBytes) {
    std::memcpy(buffer_ + used_, p, n);
    used_ += n;
    return;
  }
  flush();
  if (n >= kBufferBytes / 2) {
    write_through(p, n);  // large: straight from the caller's memory
  } else {
    std::memcpy(buffer_, p, n);
    used_ = n;
  }
}

char* FileSink::reserve(size_t n) {
  if (used_ + n > kBufferBytes) flush();
  if (error_ != 0) used_ = 0;  // keep taking (and dropping) data after an error
  return buffer_ + used_;
}

absl::Status FileSink::close() {
  if (fd_ < 0) return absl::FailedPreconditionError(absl::StrCat(path_, " is not open"));
  flush();
  if (::close(fd_) != 0 && error_ == 0) error_ = errno;
  fd_ = -1;
  if (error_ == 0 && atomic_ && std::rename(tmp_path_.c_str(), path_.c_str()) != 0) {
    error_ = errno;
  }
  if (error_ != 0) {
    if (atomic_) ::unlink(tmp_path_.c_str());
    return absl::DataLossError(absl::StrCat("writing ", path_, ": ", std::strerror(error_)));
  }
  return absl::OkStatus();
}

}  // namespace sph::client::output_internal
