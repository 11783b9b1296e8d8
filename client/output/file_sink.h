// Buffered binary output to one file for the frame writers: POSIX writes through a 1 MiB
// buffer, little-endian array helpers, errors as absl::Status naming the path, and an atomic
// mode (write "<path>.<pid>.tmp", rename over <path> on a successful close) so that a reader
// never sees a half-written file. Internal to sph_client_output.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <utility>

#include "absl/status/status.h"

namespace sph::client::output_internal {

// Byte-reverses one value (for the big-endian hosts nobody builds on; kept so that output is
// little-endian everywhere).
template <typename T>
T byte_swap(T v) {
  static_assert(std::is_trivially_copyable_v<T>);
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  std::memcpy(&v, b, sizeof(T));
  return v;
}

// Stores `v` little-endian at `p` (sizeof(T) bytes, no alignment needed).
template <typename T>
inline void store_le(char* p, T v) {
  if constexpr (std::endian::native != std::endian::little) v = byte_swap(v);
  std::memcpy(p, &v, sizeof(T));
}

class FileSink {
 public:
  static constexpr size_t kBufferBytes = size_t{1} << 20;

  // `atomic`: write a temporary file next to `path` and rename it over `path` in close().
  explicit FileSink(std::string path, bool atomic = true);
  // Closes and, in atomic mode, removes the temporary file if close() was not called.
  ~FileSink();
  FileSink(const FileSink&) = delete;
  FileSink& operator=(const FileSink&) = delete;

  // Creates (truncates) the file. PERMISSION_DENIED naming the path and the system's reason
  // when it cannot be created (also for a missing directory).
  absl::Status open();

  // Appends n bytes. Errors are kept and reported by close(); later writes are then skipped.
  void write(const void* data, size_t n);
  void write(const std::string& s) { write(s.data(), s.size()); }

  // `count` values, little-endian.
  template <typename T>
  void write_le(const T* data, size_t count) {
    if constexpr (std::endian::native == std::endian::little || sizeof(T) == 1) {
      write(data, count * sizeof(T));
    } else {
      constexpr size_t kPer = kBufferBytes / sizeof(T);
      while (count > 0) {
        const size_t m = count < kPer ? count : kPer;
        char* p = reserve(m * sizeof(T));
        for (size_t i = 0; i < m; ++i) store_le(p + i * sizeof(T), data[i]);
        commit(m * sizeof(T));
        data += m;
        count -= m;
      }
    }
  }

  // Room for n <= kBufferBytes bytes at the end of the buffer (flushing first if needed); fill
  // them and call commit(n). The pointer is valid until the next call on this sink.
  char* reserve(size_t n);
  void commit(size_t n) { used_ += n; }

  // Flushes, closes and (atomic mode) renames. DATA_LOSS naming the path when a write, the
  // close or the rename failed; the temporary file is then removed.
  absl::Status close();

  const std::string& path() const { return path_; }

 private:
  void flush();
  void write_through(const char* p, size_t n);

  std::string path_;
  std::string tmp_path_;  // == path_ when not atomic
  bool atomic_;
  int fd_ = -1;
  int error_ = 0;  // first errno seen while writing
  char* buffer_ = nullptr;
  size_t used_ = 0;
};

}  // namespace sph::client::output_internal
