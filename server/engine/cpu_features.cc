#include "server/engine/cpu_features.h"

namespace sph {
namespace {

struct Feature {
  const char* name;
  bool required;  // the build uses it
};

// The extensions the compiler was told it may use, from its predefined macros.
constexpr Feature kFeatures[] = {
#if defined(__x86_64__)
    {"sse4.2",
#if defined(__SSE4_2__)
     true
#else
     false
#endif
    },
    {"avx",
#if defined(__AVX__)
     true
#else
     false
#endif
    },
    {"avx2",
#if defined(__AVX2__)
     true
#else
     false
#endif
    },
    {"fma",
#if defined(__FMA__)
     true
#else
     false
#endif
    },
    {"bmi2",
#if defined(__BMI2__)
     true
#else
     false
#endif
    },
    {"avx512f",
#if defined(__AVX512F__)
     true
#else
     false
#endif
    },
#endif
    {nullptr, false},
};

}  // namespace

// Compiled for the baseline x86-64 whatever the build's -march, so the check itself runs on any
// x86-64 CPU.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target("arch=x86-64")))
#endif
std::string missing_cpu_features() {
  std::string missing;
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  for (const Feature* f = kFeatures; f->name != nullptr; ++f) {
    if (!f->required) continue;
    const std::string n = f->name;
    bool have = true;
    if (n == "sse4.2") have = __builtin_cpu_supports("sse4.2");
    if (n == "avx") have = __builtin_cpu_supports("avx");
    if (n == "avx2") have = __builtin_cpu_supports("avx2");
    if (n == "fma") have = __builtin_cpu_supports("fma");
    if (n == "bmi2") have = __builtin_cpu_supports("bmi2");
    if (n == "avx512f") have = __builtin_cpu_supports("avx512f");
    if (!have) missing += (missing.empty() ? "" : " ") + n;
  }
#endif
  if (missing.empty()) return {};
  return "this build needs CPU features this CPU lacks (" + missing +
         "); rebuild with cmake -DSPH_ARCH= (the compiler's default target) or -DSPH_ARCH=native";
}

std::string build_cpu_features() {
  std::string s;
  for (const Feature* f = kFeatures; f->name != nullptr; ++f) {
    if (f->required) s += (s.empty() ? "" : " ") + std::string(f->name);
  }
  return s.empty() ? "baseline" : s;
}

}  // namespace sph
