#!/usr/bin/env bash
# Installs what sphd needs from Debian bookworm's archive. The one dependency script: CI, the
# README's commands and the container image all use it.
#
#   deploy/install_deps.sh [build|runtime|test|hardening]   (default: test = build + test tools)
#
#   build    compilers, CMake and the -dev packages (Eigen, gRPC, Protobuf, abseil, spdlog,
#            civetweb, OpenVDB, GoogleTest, Google Benchmark)
#   runtime  only the shared libraries the two programs load
#   test     build, plus the Python packages the tests use as real readers and clients, and
#            headless Chromium for the live view's browser test
#   hardening  clang with its sanitizer and libFuzzer runtimes, its OpenMP runtime and the
#            symbolizer, for .ci/hardening.sh (on top of test)
set -euo pipefail

mode=${1:-test}
build_pkgs=(
  ca-certificates cmake g++ make pkg-config
  libeigen3-dev libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc
  libabsl-dev libspdlog-dev libfmt-dev libgtest-dev libgmock-dev libbenchmark-dev zlib1g-dev
  libcivetweb-dev libopenvdb-dev libboost-dev
)
# libboost-dev: OpenVDB's headers include header-only Boost (numeric conversion, any, uuid), which
# libopenvdb-dev does not depend on; found by the container build, whose slim base has no Boost.
runtime_pkgs=(libgrpc++1.51 libgrpc29 libprotobuf32 libspdlog1.10 libgomp1 zlib1g libcivetweb1
              libopenvdb10.0)
# python3-protobuf, -setuptools, -wheel, -pip, -venv: building and installing sphclient
# (client/python) offline. python3-websocket and chromium: the live view's tests (sphctl view), a
# WebSocket client and a real browser (headless, software WebGL).
test_pkgs=(openssl python3 python3-numpy python3-matplotlib python3-vtk9 python3-grpcio python3-yaml
           python3-protobuf python3-setuptools python3-wheel python3-pip python3-venv
           python3-websocket chromium)
hardening_pkgs=(clang-14 libclang-rt-14-dev libomp-14-dev llvm-14)

case "$mode" in
  build) pkgs=("${build_pkgs[@]}") ;;
  runtime) pkgs=("${runtime_pkgs[@]}") ;;
  test) pkgs=("${build_pkgs[@]}" "${test_pkgs[@]}") ;;
  hardening) pkgs=("${build_pkgs[@]}" "${test_pkgs[@]}" "${hardening_pkgs[@]}") ;;
  *) echo "usage: $0 [build|runtime|test|hardening]" >&2; exit 2 ;;
esac

as_root=()
if [ "$(id -u)" != 0 ]; then
  command -v sudo >/dev/null || { echo "install_deps: run as root or install sudo" >&2; exit 1; }
  as_root=(sudo)
fi

# Skip the network when everything is there already.
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#pkgs[@]} packages present ($mode)"
  exit 0
fi
echo "install_deps: installing ${missing[*]}"
"${as_root[@]}" apt-get update -qq
"${as_root[@]}" env DEBIAN_FRONTEND=noninteractive \
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
