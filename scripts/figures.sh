#!/usr/bin/env bash
# Draws the figures of docs/: Listings 1 and 2 with `upsrun --plot` (gnuplot, like the paper's
# Figs. 8-10), and a screenshot of the cell view (scripts/screenshot.mjs: upsrun --serve in
# headless Chromium). Not part of the build or the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh
UPSRUN="${BUILD_DIR:-build}/upsrun"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
"$UPSRUN" --driver ideal --plot docs/figures/listing1-point-to-point.png examples/listing1.ups
"$UPSRUN" --driver ideal --plot docs/figures/listing1-continuous.png examples/listing1-continuous.ups
cp examples/listing2.ups "$tmp/listing2.ups"
"$UPSRUN" --driver ideal --plot docs/figures/listing2-tcp.png "$tmp/listing2.ups"
{ echo "enable continuouspath"; cat examples/listing2.ups; } >"$tmp/listing2-continuous.ups"
"$UPSRUN" --driver ideal --plot docs/figures/listing2-continuous.png "$tmp/listing2-continuous.ups"
UPSRUN="$PWD/$UPSRUN" UPS_SOURCE_DIR="$PWD" node scripts/screenshot.mjs docs/figures/cell-view.png
