#!/usr/bin/env bash
# Draws Listing 1's motion of actuator 3 as the paper's Figs. 8 and 9 do (position, velocity,
# acceleration against trajectory ticks), point-to-point and blended, into docs/figures/.
# Needs gnuplot (Debian: gnuplot-nox); not part of the build or the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v gnuplot >/dev/null || { echo "plot-listing1: needs gnuplot (apt-get install gnuplot-nox)" >&2; exit 1; }
./scripts/build.sh
UPSRUN="${BUILD_DIR:-build}/upsrun"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
"$UPSRUN" --driver ideal --trace "$tmp/p2p.csv" examples/listing1.ups >/dev/null
"$UPSRUN" --driver ideal --trace "$tmp/cp.csv" examples/listing1-continuous.ups >/dev/null
plot() {   # csv, png, title
  gnuplot <<GP
set terminal pngcairo size 900,540 font ",11"
set output "$2"
set datafile separator ","
set title "$3"
set xlabel "trajectory tick (32 ms)"
set ylabel "in, in/s, in/s²"
set key top left
set grid
plot "$1" every ::1 using 1:5 with lines lw 2 title "q3 (in)", \
     "" every ::1 using 1:15 with lines dt 3 lw 2 title "velocity (in/s)", \
     "" every ::1 using 1:25 with lines dt 2 lw 2 title "acceleration (in/s²)"
GP
}
plot "$tmp/p2p.csv" docs/figures/listing1-point-to-point.png "Listing 1, point to point (cf. Fig. 8): 20/92/50 + 24/59/24 = 269 ticks"
plot "$tmp/cp.csv" docs/figures/listing1-continuous.png "Listing 1 with enable continuouspath (cf. Fig. 9): 245 ticks, 50-tick cubic transition"
echo "wrote docs/figures/listing1-point-to-point.png and docs/figures/listing1-continuous.png"

# Listing 2's TCP seen from above, point to point and blended (cf. Fig. 10).
"$UPSRUN" --driver ideal --trace "$tmp/l2.csv" examples/listing2.ups >/dev/null
{ echo "enable continuouspath"; cat examples/listing2.ups; } >"$tmp/l2cp.ups"
"$UPSRUN" --driver ideal --trace "$tmp/l2cp.csv" "$tmp/l2cp.ups" >/dev/null
cols=$(head -1 "$tmp/l2.csv" | tr ',' '\n' | grep -nx x | cut -d: -f1)
gnuplot <<GP
set terminal pngcairo size 900,540 font ",11"
set output "docs/figures/listing2-tcp.png"
set datafile separator ","
set title "Listing 2: the TCP from home to E (point to point), E-F and F-G (straight lines) (cf. Fig. 10)"
set xlabel "x (in)"
set ylabel "y (in)"
set size ratio -1
set key bottom right
set grid
plot "$tmp/l2.csv" every ::1 using $cols:$((cols + 1)) with lines lw 2 title "point to point", \
     "$tmp/l2cp.csv" every ::1 using $cols:$((cols + 1)) with lines dt 2 lw 2 title "enable continuouspath"
GP
echo "wrote docs/figures/listing2-tcp.png"
