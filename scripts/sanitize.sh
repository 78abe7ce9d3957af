#!/usr/bin/env bash
# The sanitizer and fuzzing half of CI (docs/reliability.md): after ./scripts/test.sh,
# .ci/run calls this. Steps, each in its own build tree next to build/:
#
#   asan  build-asan/  clang, AddressSanitizer + UndefinedBehaviorSanitizer, no recovery (any
#                      report fails the test): builds the whole suite and the libFuzzer
#                      programs, runs the suite (ctest --preset asan)
#   tsan  build-tsan/  ThreadSanitizer: the real-time tests, i.e. every test whose GoogleTest
#                      suite name starts with "Realtime" (ctest --preset tsan). The tree
#                      builds the binaries that hold them (the tsan build preset's targets:
#                      runtime_tests, session_tests, view_tests); when build/ has a Realtime test the tree does not, this
#                      step fails and names it, so a new one cannot be left out unnoticed.
#   fuzz  build-asan/  libFuzzer: each fuzz target for UPS_FUZZ_SECONDS (default 10), built by
#                      the asan step (or here, when it did not run)
#
#   scripts/sanitize.sh [asan] [tsan] [fuzz]      (default: all three, in that order)
#
# Prints how long each step took; a failing step does not stop the next ones, the script fails
# at the end naming them. Installs what it needs through scripts/setup.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(asan tsan fuzz)
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
jobs=$(nproc)

# Always through the preset, so a changed preset reaches an existing tree (a no-op otherwise).
configure() { cmake --preset "$1" "${launcher[@]}" >/dev/null; }
failed=()
timed() {   # NAME COMMAND...: runs it, prints its wall and CPU time; records a failure
  local name=$1
  shift
  echo "== $name"
  local TIMEFORMAT="== $name: %0R s (CPU: %0U s user, %0S s system)"
  time "$@" || { failed+=("$name"); return 1; }
}

for step in "${steps[@]}"; do
  case "$step" in
    asan)
      configure asan
      timed "asan: build" cmake --build --preset asan -j"$jobs" -- --quiet &&
        timed "asan: whole suite" ctest --preset asan -j"$jobs" || true
      ;;
    tsan)
      configure tsan
      timed "tsan: build" cmake --build --preset tsan -j"$jobs" -- --quiet &&
        timed "tsan: real-time tests" ctest --preset tsan -j"$jobs" --no-tests=error || true
      if [ -f build/CTestTestfile.cmake ]; then
        names() { sed -n 's/^ *Test *#[0-9]*: *//p' | sort; }
        missing=$(comm -23 <(ctest --test-dir build -N -R '^Realtime' | names) <(ctest --preset tsan -N | names))
        if [ -n "$missing" ]; then
          echo "tsan: real-time tests that build-tsan does not build (add their binary to the tsan build preset's targets in CMakePresets.json):" >&2
          echo "$missing" >&2
          failed+=("tsan: real-time tests not built")
        fi
      fi
      ;;
    fuzz)
      configure asan
      timed "fuzz: build" cmake --build --preset asan --target fuzz_compile fuzz_run fuzz_robot -- --quiet &&
        timed "fuzz: ${UPS_FUZZ_SECONDS:-10} s per target" ./scripts/fuzz.sh --no-build --time "${UPS_FUZZ_SECONDS:-10}" || true
      ;;
    *) echo "sanitize.sh: unknown step '$step' (asan, tsan, fuzz)" >&2; exit 64 ;;
  esac
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "sanitize.sh: FAILED: ${failed[*]}" >&2
  exit 1
fi
echo "sanitize.sh: passed"
