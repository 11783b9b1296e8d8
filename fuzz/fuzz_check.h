// FUZZ_CHECK: a property every input must keep. A failure prints the condition and a message
// (absl::StrCat arguments) and aborts, which libFuzzer records as a crash with its input.
#pragma once

#include <cstdio>
#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "google/protobuf/stubs/logging.h"

#define FUZZ_CHECK(cond, ...)                                                               \
  do {                                                                                      \
    if (!(cond)) {                                                                          \
      std::fprintf(stderr, "%s:%d: FUZZ_CHECK failed: %s: %s\n", __FILE__, __LINE__, #cond, \
                   absl::StrCat(__VA_ARGS__).c_str());                                      \
      std::fflush(stderr);                                                                  \
      std::abort();                                                                         \
    }                                                                                       \
  } while (false)

// Protobuf logs every string field with invalid UTF-8 it parses; a fuzzer parses millions.
#define FUZZ_QUIET_PROTOBUF_LOGS()                     \
  extern "C" int LLVMFuzzerInitialize(int*, char***) { \
    google::protobuf::SetLogHandler(nullptr);          \
    return 0;                                          \
  }
