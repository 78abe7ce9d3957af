#!/usr/bin/env bash
# README's second command: set up, build and run every test.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh
ctest --test-dir build --output-on-failure --timeout 600 -j"$(nproc)"
