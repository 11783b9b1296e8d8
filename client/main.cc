// sphctl: the scripting CLI for sphd. Its commands (health, info, create, list, get, step,
// stream, snapshot, reset, delete, run) need the gRPC API and arrive with it (issues 3 and 4).
#include <cstdio>
#include <cstring>

int main(int argc, char** argv) {
  if (argc > 1 && (std::strcmp(argv[1], "--version") == 0)) {
    std::printf("sphctl 0.1.0\n");
    return 0;
  }
  std::fprintf(stderr,
               "usage: sphctl --version\n"
               "The client commands need the sph.v1 gRPC API, which is not built yet.\n");
  return (argc > 1 && (std::strcmp(argv[1], "--help") == 0)) ? 0 : 2;
}
