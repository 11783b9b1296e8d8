// SPH_CHECK: the one check for a broken internal assumption (a caller that broke a documented
// precondition, an invariant between arrays), in the engine and the service alike.
//
//   SPH_CHECK(values.size() == probes.size(), values.size(), " values for ", probes.size());
//
// On failure it prints "file:line: check failed: <condition>: <message>" to stderr (the message
// is the absl::StrCat of the arguments after the condition; they are evaluated only then) and
// aborts. Bad user input never goes through it: that is an absl::Status naming the field.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>

#include "absl/strings/str_cat.h"

namespace sph::internal {

[[noreturn]] inline void check_failed(const char* file, int line, const char* condition,
                                      const std::string& message) {
  std::fprintf(stderr, "%s:%d: check failed: %s%s%s\n", file, line, condition,
               message.empty() ? "" : ": ", message.c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace sph::internal

#define SPH_CHECK(cond, ...)                                                                 \
  do {                                                                                       \
    if (!(cond)) {                                                                           \
      ::sph::internal::check_failed(__FILE__, __LINE__, #cond, ::absl::StrCat(__VA_ARGS__)); \
    }                                                                                        \
  } while (false)
