#!/usr/bin/env bash
# Runs the libFuzzer targets of build-asan/ (the `asan` preset: clang, ASan + UBSan), each for SECONDS.
#
#   scripts/fuzz.sh [--time SECONDS] [--no-build] [TARGET...] [-- LIBFUZZER_ARGS...]
#
# TARGET is compile, run or robot (default: all three). Each run starts from the seed corpus
# (build-asan/fuzz/seeds/TARGET, written at build time from examples/ and the golden corpus)
# and the corpus earlier runs grew (build-asan/fuzz/corpus/TARGET), with the target's
# dictionary (fuzz/dict/). Limits: 10 s per input, 2048 MB resident, 1024 MB per malloc,
# inputs up to 4 KiB (programs) or 16 KiB (robot descriptions). A finding (crash, sanitizer
# report, uncaught exception, FUZZ_CHECK, timeout, out of memory) is written to
# build-asan/fuzz/artifacts/TARGET/ and makes this script fail; docs/reliability.md says how
# to turn it into a regression input.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=10
build=1
targets=()
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --time) seconds=$2; shift 2 ;;
    --no-build) build=0; shift ;;
    --) shift; extra=("$@"); break ;;
    compile|run|robot) targets+=("$1"); shift ;;
    *) echo "fuzz.sh: unknown argument '$1' (targets: compile run robot)" >&2; exit 64 ;;
  esac
done
[ ${#targets[@]} -eq 0 ] && targets=(compile run robot)
./scripts/setup.sh
if [ $build -eq 1 ]; then
  if [ ! -f build-asan/build.ninja ]; then
    launcher=()
    command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
    cmake --preset asan "${launcher[@]}" >/dev/null
  fi
  cmake --build --preset asan --target "${targets[@]/#/fuzz_}" -- --quiet
fi
root=$PWD/build-asan/fuzz
status=0
for t in "${targets[@]}"; do
  dict=$PWD/fuzz/dict/ups.dict; max_len=4096
  [ "$t" = robot ] && { dict=$PWD/fuzz/dict/toml.dict; max_len=16384; }
  mkdir -p "$root/corpus/$t" "$root/artifacts/$t" "$root/work"
  log="$root/artifacts/$t/last-run.log"
  # Run where a fuzzed `include "..."` finds nothing of the tree.
  if (cd "$root/work" && "$root/fuzz_$t" "$root/corpus/$t" "$root/seeds/$t" \
        -dict="$dict" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
        -malloc_limit_mb=1024 -max_len=$max_len -artifact_prefix="$root/artifacts/$t/" \
        -print_final_stats=1 "${extra[@]}") >"$log" 2>&1; then
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1)
    echo "fuzz $t: ${seconds} s, $runs inputs, $cov, corpus $(ls "$root/corpus/$t" | wc -l) files: no finding"
  else
    status=1
    echo "fuzz $t: FINDING — $log:" >&2
    grep -E "^==[0-9]+==ERROR|FUZZ_CHECK|SUMMARY|deadly signal|uncaught|Test unit written|terminate called|runtime error" "$log" | head -20 >&2
    echo "  reproduce: $root/fuzz_$t ARTIFACT; keep it: copy it into fuzz/regressions/$t/ (docs/reliability.md)" >&2
  fi
done
exit $status
