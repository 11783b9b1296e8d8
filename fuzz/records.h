// The record format of fuzz inputs that are a sequence of messages (frame_stream_fuzzer):
// each record is a 2-byte little-endian length and that many bytes. A length past the end takes
// what is left.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace sph::fuzz {

inline std::vector<std::string_view> split_records(const uint8_t* data, size_t size) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i + 2 <= size) {
    const size_t n = std::min<size_t>(data[i] | (data[i + 1] << 8), size - i - 2);
    out.emplace_back(reinterpret_cast<const char*>(data + i + 2), n);
    i += 2 + n;
  }
  return out;
}

inline void append_record(const std::string& bytes, std::string* out) {
  const size_t n = std::min<size_t>(bytes.size(), 0xffff);
  out->push_back(static_cast<char>(n & 0xff));
  out->push_back(static_cast<char>(n >> 8));
  out->append(bytes, 0, n);
}

}  // namespace sph::fuzz
