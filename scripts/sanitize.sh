#!/usr/bin/env bash
# The sanitizer and fuzzing half of CI (docs/reliability.md): after ./scripts/test.sh,
# .ci/run calls this. Steps, each in its own build tree next to build/:
#
#   asan  build-asan/  AddressSanitizer + UndefinedBehaviorSanitizer, no recovery (any report
#                      fails the test): the whole suite (ctest --preset asan)
#   tsan  build-tsan/  ThreadSanitizer: the real-time tests, i.e. every test whose GoogleTest
#                      suite name starts with "Realtime" (ctest --preset tsan)
#   fuzz  build-fuzz/  clang + libFuzzer: each fuzz target for UPS_FUZZ_SECONDS (default 10)
#
#   scripts/sanitize.sh [asan] [tsan] [fuzz]      (default: all three, in that order)
#
# Prints how long each step took. Installs what it needs through scripts/setup.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(asan tsan fuzz)
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
jobs=$(nproc)

configure() { [ -f "build-$1/build.ninja" ] || cmake --preset "$1" "${launcher[@]}" >/dev/null; }
timed() {   # NAME COMMAND...: runs it, prints its duration
  local name=$1 t0=$SECONDS
  shift
  echo "== $name"
  "$@"
  echo "== $name: $((SECONDS - t0)) s"
}

for step in "${steps[@]}"; do
  case "$step" in
    asan)
      configure asan
      timed "asan: build" cmake --build --preset asan -j"$jobs" -- --quiet
      timed "asan: whole suite" ctest --preset asan -j"$jobs"
      ;;
    tsan)
      configure tsan
      timed "tsan: build" cmake --build --preset tsan -j"$jobs" -- --quiet
      timed "tsan: real-time tests" ctest --preset tsan -j"$jobs" --no-tests=error
      ;;
    fuzz)
      configure fuzz
      timed "fuzz: build" cmake --build --preset fuzz -- --quiet
      timed "fuzz: ${UPS_FUZZ_SECONDS:-10} s per target" ./scripts/fuzz.sh --no-build --time "${UPS_FUZZ_SECONDS:-10}"
      ;;
    *) echo "sanitize.sh: unknown step '$step' (asan, tsan, fuzz)" >&2; exit 64 ;;
  esac
done
