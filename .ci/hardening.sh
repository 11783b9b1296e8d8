#!/usr/bin/env bash
# CI's hardening stage (issue 8; docs/hardening.md): sanitizer builds and bounded fuzzing.
#
#   .ci/hardening.sh [asan] [tsan] [fuzz]     (default: all three, in this order)
#
#   asan  build-asan: clang, SPH_SANITIZE=address,undefined (UB aborts, LeakSanitizer on) and
#         SPH_FUZZ; runs the unit, integration and fuzz-regression tests (not the physics,
#         validation or benchmark programs: label selection; nor SceneFiles.EverySceneFile).
#   tsan  build-tsan: clang, SPH_SANITIZE=thread, OpenMP through LLVM's libomp with its Archer
#         tool (which tells ThreadSanitizer about OpenMP's own synchronisation); runs the
#         concurrency tests (suites *Concurrency and Determinism) and the handlers that wait on
#         step workers (FrameStreamTest, StepSessionTest). Debian's libraries (gRPC,
#         protobuf, spdlog, libomp's runtime) are not instrumented and are left out of the
#         checks (ignore_noninstrumented_modules): the tests call the service classes
#         in-process, never through a socket.
#   fuzz  every fuzzer of build-asan for $SPH_FUZZ_SECONDS seconds (default 60), two at a time,
#         from its seeds (fuzz_seeds, scenes) and its regression inputs; any crash, leak,
#         timeout (25 s per input) or RSS over 2 GiB fails the stage. Corpora and crashers go to
#         build-asan/fuzz-out/<fuzzer>/.
#
# Environment: SPH_JOBS (build jobs, default 2), SPH_FUZZ_SECONDS, SPH_FUZZ_PARALLEL (default 2).
set -euo pipefail
cd "$(dirname "$0")/.."
stage_start=$(date +%s)
jobs=${SPH_JOBS:-2}
fuzz_seconds=${SPH_FUZZ_SECONDS:-60}
fuzz_parallel=${SPH_FUZZ_PARALLEL:-2}
phases=("$@")
[ ${#phases[@]} -gt 0 ] || phases=(asan tsan fuzz)

bash deploy/install_deps.sh hardening

llvm_bin=/usr/lib/llvm-14/bin
export ASAN_SYMBOLIZER_PATH=$llvm_bin/llvm-symbolizer
export ASAN_OPTIONS=detect_leaks=1:detect_stack_use_after_return=1:check_initialization_order=1:strict_init_order=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# Sanitizer builds keep assertions (no NDEBUG): protobuf's and Eigen's index checks too.
common=(-DCMAKE_CXX_COMPILER=$llvm_bin/clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo
        -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g" -DSPH_BUILD_BENCHMARKS=OFF)

log() { echo "hardening: $*"; }
elapsed() { echo $(( $(date +%s) - $1 )); }

run_asan() {
  local t=$(date +%s)
  cmake -S . -B build-asan "${common[@]}" -DSPH_SANITIZE=address,undefined -DSPH_FUZZ=ON >/dev/null
  cmake --build build-asan -j"$jobs"
  log "asan: built in $(elapsed "$t") s"
  t=$(date +%s)
  # SceneFiles.EverySceneFile steps the full-size example scenes (minutes each under ASan); the
  # scene fuzzers run the same files, coarsened, in this build.
  ctest --test-dir build-asan --output-on-failure -L 'unit|integration|fuzz' -E 'EverySceneFile'
  log "asan: tests passed in $(elapsed "$t") s"
}

run_tsan() {
  local t=$(date +%s)
  cmake -S . -B build-tsan "${common[@]}" -DSPH_SANITIZE=thread >/dev/null
  cmake --build build-tsan -j"$jobs" --target service_concurrency_test engine_concurrency_test \
    determinism_test frame_stream_test step_session_test durable_sessions_test
  log "tsan: built in $(elapsed "$t") s"
  t=$(date +%s)
  OMP_TOOL_LIBRARIES=/usr/lib/llvm-14/lib/libarcher.so \
    TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 ignore_noninstrumented_modules=1" \
    ctest --test-dir build-tsan --output-on-failure \
      -R 'Concurrency\.|^Determinism\.|^FrameStreamTest\.|^StepSessionTest\.|^DurableSessionsTest\.'
  log "tsan: tests passed in $(elapsed "$t") s"
}

# fuzz_one NAME MAX_LEN SEED_DIRS...: one bounded run; prints a summary line.
fuzz_one() {
  local name=$1 max_len=$2
  shift 2
  local out=build-asan/fuzz-out/$name
  rm -rf "$out"
  mkdir -p "$out/corpus" "$out/crashes"
  local seeds=()
  for d in "$@" "fuzz/regressions/$name"; do [ -d "$d" ] && seeds+=("$d"); done
  local rc=0
  build-asan/fuzz/"$name" -max_total_time="$fuzz_seconds" -timeout=25 -rss_limit_mb=2048 \
    -max_len="$max_len" -print_final_stats=1 -artifact_prefix="$out/crashes/" \
    "$out/corpus" "${seeds[@]}" >"$out/log" 2>&1 || rc=$?
  local runs seeded added
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$out/log")
  added=$(find "$out/corpus" -type f | wc -l)
  seeded=0
  [ ${#seeds[@]} -eq 0 ] || seeded=$(find "${seeds[@]}" -type f | wc -l)
  if [ "$rc" -ne 0 ]; then
    tail -n 60 "$out/log"
    log "fuzz: $name FAILED (exit $rc); inputs in $out/crashes/"
    return 1
  fi
  log "fuzz: $name: ${runs:-?} runs in ${fuzz_seconds} s, corpus ${seeded} seeds + ${added} new, 0 crashes"
}

run_fuzz() {
  local t=$(date +%s)
  [ -x build-asan/fuzz/fuzz_seeds ] || run_asan
  rm -rf build-asan/fuzz-seeds
  build-asan/fuzz/fuzz_seeds build-asan/fuzz-seeds scenes
  local s=build-asan/fuzz-seeds
  local specs=(
    "scene_json_fuzzer 8192 $s/scene_json scenes"
    "scene_proto_fuzzer 4096 $s/scene_proto"
    "frame_stream_fuzzer 16384 $s/frame_stream"
    "frame_encode_fuzzer 8192"
    "raw_stream_fuzzer 16384 $s/raw_stream"
    "frame_writers_fuzzer 4096"
    "probe_samples_fuzzer 4096 $s/probe_samples"
    "checkpoint_fuzzer 32768 $s/checkpoint"
  )
  local failed=0 running=0
  for spec in "${specs[@]}"; do
    # shellcheck disable=SC2086
    fuzz_one $spec &
    running=$((running + 1))
    if [ "$running" -ge "$fuzz_parallel" ]; then
      wait -n || failed=1
      running=$((running - 1))
    fi
  done
  while [ "$running" -gt 0 ]; do
    wait -n || failed=1
    running=$((running - 1))
  done
  [ "$failed" -eq 0 ] || { log "fuzz: a fuzzer failed"; return 1; }
  log "fuzz: ${#specs[@]} fuzzers passed in $(elapsed "$t") s"
}

for phase in "${phases[@]}"; do
  case "$phase" in
    asan) run_asan ;;
    tsan) run_tsan ;;
    fuzz) run_fuzz ;;
    *) echo "usage: $0 [asan] [tsan] [fuzz]" >&2; exit 2 ;;
  esac
done
log "done in $(elapsed "$stage_start") s"
