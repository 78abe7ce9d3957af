#!/usr/bin/env bash
# Configures and builds ups in ./build (Release, Ninja). Used by demo.sh and test.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
if [ ! -f "$BUILD_DIR/build.ninja" ]; then
  launcher=()
  # ccache, when the machine has it, only speeds rebuilds up; nothing needs it.
  command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE="${BUILD_TYPE:-Release}" "${launcher[@]}" >/dev/null
fi
cmake --build "$BUILD_DIR" -j"$(nproc)" -- --quiet 2>&1 | grep -v '^ninja: no work to do' || true
# grep hides the noise; the build's own status decides.
cmake --build "$BUILD_DIR" -j"$(nproc)" -- --quiet >/dev/null
