// What the build's instruction set (CMake's SPH_ARCH, -march) needs of the CPU, checked at run
// time, so that a binary built for AVX2 stops with a message on a CPU without it instead of
// dying of SIGILL in the middle of a step.
#pragma once

#include <string>

namespace sph {

// Empty if this CPU runs the build's code; else a one-line message naming the missing
// features and the CMake setting that builds for this CPU.
std::string missing_cpu_features();

// The instruction-set extensions this build was compiled to use, e.g. "avx2 fma".
std::string build_cpu_features();

}  // namespace sph
