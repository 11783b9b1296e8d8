#!/usr/bin/env bash
# Builds SPlisHSPlasH's command-line simulator (SPHSimulator) outside this repository, for
# bench/peer_side_by_side.sh. Nothing of it is copied into sphd.
#
#   bench/build_peer.sh [PEER_DIR]        (default /work/peers/SPlisHSPlasH)
#
# PEER_DIR must hold a SPlisHSPlasH checkout (2.16: version.txt says 2.16.0). Its CMake clones
# four of its own libraries from GitHub at build time (Discregrid, GenericParameters,
# PositionBasedDynamics, CompactNSearch). Where GitHub cannot be reached, set PEER_GIT_MIRRORS to
# a directory holding bare clones named InteractiveComputerGraphics+NAME/repo: git is then pointed
# at them through GIT_CONFIG_* url.insteadOf (nothing in the peer's tree is edited). If a pinned
# commit is missing from a mirror, PEER_COMPACTNSEARCH_TAG overrides CompactNSearch's pin through
# a one-line sed of a copy of the peer's CMake file (said in the output).
#
# Settings: Release, the peer's default single precision with AVX (the set-up of the earlier
# comparisons; set PEER_DOUBLE=1 for -DUSE_DOUBLE_PRECISION=ON, which turns its AVX off), no
# Python bindings, -j2 under nice. The simulator needs the X11 development headers at build time
# (libx11-dev libxrandr-dev libxinerama-dev libxcursor-dev libxi-dev libgl-dev) even though it is
# run with --no-gui.
set -euo pipefail
PEER_DIR=${1:-/work/peers/SPlisHSPlasH}
BUILD=${PEER_BUILD:-$PEER_DIR/build}
[[ -f $PEER_DIR/CMakeLists.txt ]] || { echo "build_peer.sh: no SPlisHSPlasH checkout at $PEER_DIR" >&2; exit 2; }
echo "SPlisHSPlasH at $PEER_DIR, version $(cat "$PEER_DIR/version.txt" 2>/dev/null || echo '?'), commit $(git -C "$PEER_DIR" rev-parse --short HEAD 2>/dev/null || echo '?')"

if [[ -n ${PEER_GIT_MIRRORS:-} ]]; then
  n=0
  for lib in Discregrid GenericParameters PositionBasedDynamics CompactNSearch; do
    m=$PEER_GIT_MIRRORS/InteractiveComputerGraphics+$lib/repo
    [[ -d $m ]] || { echo "build_peer.sh: no mirror $m" >&2; exit 2; }
    export "GIT_CONFIG_KEY_$n=url.$m.insteadOf" "GIT_CONFIG_VALUE_$n=https://github.com/InteractiveComputerGraphics/$lib.git"
    n=$((n + 1))
  done
  export GIT_CONFIG_COUNT=$n
  echo "git redirected to the mirrors under $PEER_GIT_MIRRORS"
fi

if [[ -n ${PEER_COMPACTNSEARCH_TAG:-} ]]; then
  if [[ -n ${PEER_GIT_MIRRORS:-} ]]; then  # ExternalProject wants the full hash
    PEER_COMPACTNSEARCH_TAG=$(git -C "$PEER_GIT_MIRRORS/InteractiveComputerGraphics+CompactNSearch/repo" rev-parse --verify "$PEER_COMPACTNSEARCH_TAG^{commit}")
  fi
  f=$PEER_DIR/CMake/NeighborhoodSearch.cmake
  grep -q "$PEER_COMPACTNSEARCH_TAG" "$f" || {
    sed -i.orig "/CompactNSearch.git/{n;s/GIT_TAG \"[0-9a-f]*\"/GIT_TAG \"$PEER_COMPACTNSEARCH_TAG\"/}" "$f"
    echo "NOTE: CompactNSearch pinned to $PEER_COMPACTNSEARCH_TAG instead of the peer's pin (original kept as $f.orig)"
  }
fi

# An older CompactNSearch (a mirror's) has no NeighborhoodSearch::reset(), which 2.16 calls only in
# SimulatorBase::reset(), the GUI's reset button and method-change callbacks: never in a --no-gui
# run. Where the installed header lacks it, that one call is commented out (original kept).
fix_reset() {
  local hdr f=$PEER_DIR/Simulator/SimulatorBase.cpp
  hdr=$BUILD/extern/install/NeighborhoodSearch/include/CompactNSearch.h
  if [[ -f $hdr ]] && ! grep -q 'void reset' "$hdr" && grep -q '^\s*Simulation::getCurrent()->getNeighborhoodSearch()->reset();' "$f"; then
    sed -i.orig 's|^\(\s*\)Simulation::getCurrent()->getNeighborhoodSearch()->reset();|\1// (bench/build_peer.sh: this CompactNSearch has no reset(); GUI only) &|' "$f"
    echo "NOTE: $f: the GUI-only NeighborhoodSearch::reset() call commented out (original kept as $f.orig)"
  fi
}

dbl=OFF
[[ ${PEER_DOUBLE:-0} == 1 ]] && dbl=ON
cmake -S "$PEER_DIR" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DUSE_DOUBLE_PRECISION=$dbl \
  -DUSE_PYTHON_BINDINGS=OFF -DCMAKE_POLICY_VERSION_MINIMUM=3.10
# CompactNSearch is installed first, so its header can be checked before the simulator compiles.
nice -n 10 cmake --build "$BUILD" -j2 --target Ext_NeighborhoodSearch
fix_reset
nice -n 10 cmake --build "$BUILD" -j2 --target SPHSimulator
ls -l "$PEER_DIR/bin/SPHSimulator"
