#!/usr/bin/env bash
# README's first command: set up a fresh machine, build, and run Listing 1 on the emulator.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh
./build/upsrun examples/listing1.ups
