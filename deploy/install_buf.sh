#!/usr/bin/env bash
# Installs buf, npm's @bufbuild/buf at a pinned version, into PREFIX for reflection_buf_test
# (`buf curl` by reflection, with no .proto files), which is skipped without it.
#
#   deploy/install_buf.sh [PREFIX]    (default build/tools; buf lands in PREFIX/node_modules/.bin)
#
# Optional: the README's commands need only Debian's archive and leave the test skipped. CI
# (.ci/run) runs this first and puts PREFIX/node_modules/.bin on the PATH, where CMake's
# find_program(SPH_BUF_PROGRAM buf) finds it. Needs npm (Debian's, installed here if missing)
# and the npm registry.
set -euo pipefail

version=1.76.0
prefix=${1:-build/tools}
buf="$prefix/node_modules/.bin/buf"

if [ -x "$buf" ] && [ "$("$buf" --version 2>/dev/null)" = "$version" ]; then
  echo "install_buf: buf $version present in $prefix"
  exit 0
fi
if ! command -v npm >/dev/null; then
  as_root=()
  if [ "$(id -u)" != 0 ]; then
    command -v sudo >/dev/null || { echo "install_buf: npm missing; run as root or install sudo" >&2; exit 1; }
    as_root=(sudo)
  fi
  echo "install_buf: installing Debian's npm"
  "${as_root[@]}" apt-get update -qq
  "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends npm
fi
mkdir -p "$prefix"
# (--no-save: PREFIX has no package.json to record it in.)
npm install --prefix "$prefix" --no-save --no-audit --no-fund --loglevel=error "@bufbuild/buf@$version"
got=$("$buf" --version)
[ "$got" = "$version" ] || { echo "install_buf: $buf says version $got, want $version" >&2; exit 1; }
echo "install_buf: buf $got in $buf"
