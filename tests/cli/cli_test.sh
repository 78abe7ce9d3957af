#!/usr/bin/env bash
# End-to-end tests of upsrun: output formats, exit codes, error messages.
# Usage: cli_test.sh UPSRUN SOURCE_DIR CASE
set -u
UPSRUN=$1; SRC=$2; CASE=$3
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL ($CASE): $*"; exit 1; }
expect_rc() { local want=$1; shift; "$@" >"$T/out" 2>"$T/err"; local rc=$?; [ $rc -eq "$want" ] || { cat "$T/out" "$T/err"; fail "exit $rc, expected $want: $*"; }; }
# expect_rc for a run against a board on the wall clock (4 ms periods): a run that a loaded
# machine made miss the board's deadlines (a typed miss: no answer within the cycle, the
# board's lost-link stop, a burst beyond the pacing law), or that found the board still
# bringing the arm to rest after the run before, is run again, at most five times in all;
# anything else is judged as expect_rc does. NET_RETRIES counts the runs made again.
NET_RETRIES=0
expect_rc_net() {
  local want=$1; shift
  for attempt in 1 2 3 4 5; do
    "$@" >"$T/out" 2>"$T/err"; local rc=$?
    if [ $attempt -lt 5 ] &&
      grep -qE "no answer from the board at .* within its trajectory cycle|stopped the arm on a lost link|ahead of the trajectory period's schedule|refused the session: it is still bringing the axes to rest" "$T/err"; then
      # (the last: the board's own stop after the run before is not over; it takes its time)
      NET_RETRIES=$((NET_RETRIES + 1))
      sleep 0.5
      echo "run again after a missed deadline: $(head -c 300 "$T/err")" >&2
      continue
    fi
    [ $rc -eq "$want" ] || { cat "$T/out" "$T/err"; fail "exit $rc, expected $want: $*"; }
    return 0
  done
}
# A trace ends at rest and every change of velocity of actuator 3 (column 15) between two
# ticks is within its 57.3 in/s² (the UPSarm's amax = dmax of q3); the ticks are consecutive.
# Waits (up to a minute) until the trace $1 has more than $2 rows: a tick reached, not a duration.
wait_rows() {
  for _ in $(seq 1200); do
    [ -f "$1" ] && [ "$(wc -l <"$1")" -gt "$2" ] && return 0
    sleep 0.05
  done
  return 1
}
trace_ok() {
  awk -F, 'NR == 1 { next }
           NR > 2 { d = $15 - v; if (d < 0) d = -d; if (d / 0.032 > 57.3 * (1 + 1e-9)) { print "tick " $1 ": dv " d; exit 1 }
                    if ($1 != t + 1) { print "tick " $1 " after " t; exit 1 } }
           { v = $15; t = $1; last = $15 }
           END { if (last != 0) { print "not at rest: qd3 = " last; exit 1 } }' "$1"
}

case "$CASE" in
listing1_json)
  expect_rc 0 "$UPSRUN" --plan-json - "$SRC/examples/listing1.ups"
  want='{"tick_ms":32,"total_ticks":269,"segments":[{"index":1,"line":5,"command":"move","start_tick":0,"accel_ticks":20,"slew_ticks":92,"decel_ticks":50,"blend_ticks":0},{"index":2,"line":10,"command":"move","start_tick":162,"accel_ticks":24,"slew_ticks":59,"decel_ticks":24,"blend_ticks":0}]}'
  [ "$(cat "$T/out")" = "$want" ] || fail "got $(cat "$T/out")" ;;
listing1_continuous_json)
  expect_rc 0 "$UPSRUN" --plan-json - "$SRC/examples/listing1-continuous.ups"
  want='{"tick_ms":32,"total_ticks":245,"segments":[{"index":1,"line":5,"command":"move","start_tick":0,"accel_ticks":20,"slew_ticks":92,"decel_ticks":50,"blend_ticks":50},{"index":2,"line":10,"command":"move","start_tick":138,"accel_ticks":24,"slew_ticks":59,"decel_ticks":24,"blend_ticks":0}]}'
  [ "$(cat "$T/out")" = "$want" ] || fail "got $(cat "$T/out")" ;;
listing2_json)
  # Listing 2's ticks: the project's regression numbers (the paper prints none for Listing 2
  # and leaves its start D open; D is the calibrated home here). docs/planner.md derives them.
  expect_rc 0 "$UPSRUN" --plan-json - "$SRC/examples/listing2.ups"
  want='{"tick_ms":32,"total_ticks":1139,"segments":[{"index":1,"line":10,"command":"move","start_tick":0,"accel_ticks":50,"slew_ticks":115,"decel_ticks":50,"blend_ticks":0},{"index":2,"line":11,"command":"moves","start_tick":215,"accel_ticks":50,"slew_ticks":541,"decel_ticks":50,"blend_ticks":0},{"index":3,"line":12,"command":"moves","start_tick":856,"accel_ticks":25,"slew_ticks":233,"decel_ticks":25,"blend_ticks":0}]}'
  [ "$(cat "$T/out")" = "$want" ] || fail "got $(cat "$T/out")" ;;
listing2_continuous_json)
  expect_rc 0 "$UPSRUN" --plan-json - "$SRC/examples/listing2-continuous.ups"
  want='{"tick_ms":32,"total_ticks":1064,"segments":[{"index":1,"line":11,"command":"move","start_tick":0,"accel_ticks":50,"slew_ticks":115,"decel_ticks":50,"blend_ticks":50},{"index":2,"line":12,"command":"moves","start_tick":165,"accel_ticks":50,"slew_ticks":541,"decel_ticks":50,"blend_ticks":50},{"index":3,"line":13,"command":"moves","start_tick":781,"accel_ticks":25,"slew_ticks":233,"decel_ticks":25,"blend_ticks":0}]}'
  [ "$(cat "$T/out")" = "$want" ] || fail "got $(cat "$T/out")" ;;
listing1_table)
  expect_rc 0 "$UPSRUN" "$SRC/examples/listing1.ups"
  grep -qE '^ +1 +5 +move +0 +20 +92 +50 +0 +162$' "$T/out" || fail "segment 1 row: $(cat "$T/out")"
  grep -qE '^ +2 +10 +move +162 +24 +59 +24 +0 +269$' "$T/out" || fail "segment 2 row: $(cat "$T/out")"
  grep -q '^total 269 ticks' "$T/out" || fail "total: $(cat "$T/out")" ;;
plan_json_stdout_with_prints)
  printf 'print "hello"\nmove @3 20\nprint here[3]\n' >"$T/p.ups"
  expect_rc 0 "$UPSRUN" --plan-json - "$T/p.ups"
  head -c 1 "$T/out" | grep -q '{' || fail "stdout is not only JSON: $(cat "$T/out")"
  if command -v python3 >/dev/null; then python3 -m json.tool "$T/out" >/dev/null || fail "not JSON: $(cat "$T/out")"; fi
  grep -q '^hello$' "$T/err" || fail "prints: $(cat "$T/err")" ;;
plan_json_file)
  expect_rc 0 "$UPSRUN" --plan-json "$T/plan.json" "$SRC/examples/listing1.ups"
  grep -q '"total_ticks":269' "$T/plan.json" || fail "plan file: $(cat "$T/plan.json")"
  grep -q '^total 269 ticks' "$T/out" || fail "table still printed" ;;
trace)
  expect_rc 0 "$UPSRUN" --trace "$T/trace.csv" "$SRC/examples/listing1.ups"
  head -1 "$T/trace.csv" | grep -q '^tick,t,q1,q2,q3,q4,q5,q6,q7,q8,q9,q10,qd1,qd2,qd3,qd4,qd5,qd6,qd7,qd8,qd9,qd10,qdd1,qdd2,qdd3,qdd4,qdd5,qdd6,qdd7,qdd8,qdd9,qdd10' || fail "header: $(head -1 "$T/trace.csv")"
  rows=$(($(wc -l <"$T/trace.csv") - 1))
  [ "$rows" -eq 270 ] || fail "expected 270 rows (ticks 0..269), got $rows"
  last=$(tail -1 "$T/trace.csv")
  [ "$(echo "$last" | cut -d, -f1)" = 269 ] || fail "last tick: $last"
  awk -F, -v q="$(echo "$last" | cut -d, -f5)" 'BEGIN { d = q - 73.3; if (d < 0) d = -d; exit !(d < 5e-4) }' || fail "final q3: $last"
  [ "$(echo "$last" | cut -d, -f15)" = 0 ] || fail "final qd3 not 0: $last"
  first=$(sed -n 2p "$T/trace.csv")
  [ "$(echo "$first" | cut -d, -f5)" = 4.6 ] || fail "starts at home q3 = 4.6: $first" ;;
carriage)
  # A carriage move run end to end: the plan's segment says "carriage", the trace has the
  # carriage's set point and measured position (c, mc) and ends with both at the target; a
  # world pose before and after it is the same world point (z + c), the arm 2 in lower.
  printf 'speed 1\nenable worldframe\nmove trans(rxyz(0, 0, 77.6), vect(110, -15.9, 30))\ncarriage 2\nmove trans(rxyz(0, 0, 77.6), vect(110, -15.9, 30))\n' >"$T/c.ups"
  expect_rc 0 "$UPSRUN" --trace "$T/trace.csv" --plan-json "$T/plan.json" "$T/c.ups"
  grep -q '{"index":2,"line":4,"command":"carriage",' "$T/plan.json" || fail "plan: $(cat "$T/plan.json")"
  head -1 "$T/trace.csv" | grep -q ',x,y,z,rx,ry,rz,c,mc$' || fail "header: $(head -1 "$T/trace.csv")"
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
           { z = $col["z"] + $col["c"]; if ($col["c"] == 0) seen = z   # the last row before the carriage moves
             last_c = $col["c"]; last_mc = $col["mc"]; last_z = z }
           END { d = last_z - seen; if (d < 0) d = -d; e = last_mc - 2; if (e < 0) e = -e
                 if (last_c != 2 || e > 0.005 || d > 1e-6) { print "c " last_c " mc " last_mc " world z " seen " then " last_z; exit 1 } }' \
    "$T/trace.csv" || fail "trace: $(tail -1 "$T/trace.csv")" ;;
describe)
  expect_rc 0 "$UPSRUN" --describe-robot
  grep -q '^{"name":"UPSarm","tick_ms":32,"actuators":\[{"name":"q1","unit":"in","min":' "$T/out" || fail "$(cat "$T/out")"
  grep -q '{"name":"q3","unit":"in","min":[0-9.]*,"max":[0-9.]*,"vmax":57.3,"amax":57.3,"dmax":57.3,"home":4.6,"following_error":0.5}' "$T/out" || fail "q3: $(cat "$T/out")"
  grep -q '"joints":\[{"name":"phi1","unit":"in","min":' "$T/out" || fail "joints: $(cat "$T/out")"
  grep -q '"lookahead":{"segments":4,"seconds":10.0}' "$T/out" || fail "lookahead: $(cat "$T/out")"
  grep -q '"workspace":{"name":"workspace","min":\[-20.0,-51.0,-24.0\],"max":\[150.0,51.0,86.0\]}' "$T/out" || fail "workspace: $(cat "$T/out")"
  grep -q '"carriage":{"min":0.0,"max":48.0,"vmax":2.0,"amax":2.0,"dmax":2.0,"home":0.0,"mass":2000.0,"counts_per_unit":2000.0,"following_error":0.5}' "$T/out" || fail "carriage: $(cat "$T/out")"
  if command -v python3 >/dev/null; then python3 -m json.tool "$T/out" >/dev/null || fail "not JSON"; fi ;;
servo_report)
  # The emulated servos' report: the feedforward as named, every axis, no fault; Listing 2 with
  # the full feedforward follows better than without any; the options' misuse is a usage error.
  for m in off full; do
    expect_rc 0 "$UPSRUN" --feedforward $m --package 20 --servo-report "$T/$m.json" "$SRC/examples/listing2.ups"
    grep -q '"feedforward": *"'$m'"' "$T/$m.json" || fail "$m: $(cat "$T/$m.json")"
  done
  if command -v python3 >/dev/null; then
    python3 - "$T/off.json" "$T/full.json" <<'PY' || fail "off $(cat "$T/off.json") full $(cat "$T/full.json")"
import json, sys
off, full = (json.load(open(p)) for p in sys.argv[1:3])
for d, m in ((off, "off"), (full, "full")):
    assert d["feedforward"] == m and d["faults"] == [] and d["package_lb"] == 20 and len(d["axes"]) == 11, d
    assert [a["name"] for a in d["axes"]] == ["q%d" % i for i in range(1, 11)] + ["carriage"], d   # the arm's, then [carriage]
worst = lambda d: max(a["max_following_error_counts"] for a in d["axes"][:10])
assert worst(full) * 3 <= worst(off), (worst(full), worst(off))
PY
  fi
  expect_rc 64 "$UPSRUN" --feedforward most "$SRC/examples/listing2.ups"
  grep -q 'expected off, paper or full' "$T/err" || fail "$(cat "$T/err")"
  expect_rc 64 "$UPSRUN" --driver ideal --package 20 "$SRC/examples/listing2.ups"
  expect_rc 64 "$UPSRUN" --driver ideal --servo-report "$T/x.json" "$SRC/examples/listing2.ups" ;;
servo_carriage)
  # The carriage is one more axis of the servo report, the servo trace and the summary: a
  # carriage move follows with a nonzero error, the trace's carriage columns after the arm's
  # (unchanged) follow it to its target; the arm stands still.
  printf 'carriage 2\n' >"$T/c.ups"
  expect_rc 0 "$UPSRUN" --servo-report "$T/r.json" --servo-trace "$T/s.csv" "$T/c.ups"
  grep -q 'servo samples; largest following error .*; carriage [0-9.e-]* in ([0-9.e+]* counts)$' "$T/out" || fail "summary: $(cat "$T/out")"
  arm="t$(for i in $(seq 10); do printf ',q%d_cmd,q%d,u%d' $i $i $i; done)"
  [ "$(head -1 "$T/s.csv")" = "$arm,c_cmd,c,uc" ] || fail "header: $(head -1 "$T/s.csv")"
  awk -F, 'NR > 1 { if (NF != 34) { print "row " NR " has " NF " fields"; exit 1 }
                    if ($32 > top) top = $32; if ($33 != 0) moved = 1; last = $0; lc = $32; lm = $33 }
           END { e = lm - 2; if (e < 0) e = -e
                 if (!moved || top != 2 || lc != 2 || e > 0.005) { print "top " top " last " last; exit 1 } }' "$T/s.csv" ||
    fail "trace: $(tail -1 "$T/s.csv")"
  if command -v python3 >/dev/null; then
    python3 - "$T/r.json" <<'PY' || fail "report: $(cat "$T/r.json")"
import json, sys
d = json.load(open(sys.argv[1]))
assert d["faults"] == [] and len(d["axes"]) == 11, d
c = d["axes"][-1]
assert c["name"] == "carriage" and c["unit"] == "in", c
assert 0 < c["max_following_error"] < 0.5 and c["rms_following_error"] > 0 and c["max_following_error_counts"] >= 1, c
assert abs(c["max_following_error"] * 2000 - c["max_following_error_counts"]) < 1e-6, c   # [carriage] counts_per_unit
assert c["rms_following_error"] <= c["max_following_error"] and c["saturated_ms"] == 0, c
PY
  fi
  # A robot without a [carriage]: the arm's columns and axes alone, the summary as it was.
  printf 'move @1 5\n' >"$T/p.ups"
  expect_rc 0 "$UPSRUN" --robot "$SRC/examples/robots/puma560.toml" --servo-report "$T/p.json" --servo-trace "$T/p.csv" "$T/p.ups"
  [ "$(head -1 "$T/p.csv")" = "t$(for i in $(seq 6); do printf ',q%d_cmd,q%d,u%d' $i $i $i; done)" ] || fail "puma header: $(head -1 "$T/p.csv")"
  grep -q 'carriage' "$T/p.json" "$T/out" && fail "puma: $(cat "$T/p.json" "$T/out")"
  grep -q 'servo samples; largest following error .* counts)$' "$T/out" || fail "puma summary: $(cat "$T/out")" ;;
board_servo_report)
  # The emulated board's servos are the emulator's, with the package the controller is not
  # told of: a short motion through upsboard --package 70 agrees with upsrun's own emulator
  # on every axis's largest following error (within 2 counts: on the clock the servos, seated
  # at the start's counts, settle at rest for as long as the machine takes to begin the
  # motion), and the board writes upsrun's report format.
  UPSBOARD="$(dirname "$UPSRUN")/upsboard"
  printf 'move @3 52\n' >"$T/short.ups"
  expect_rc 0 "$UPSRUN" --package 70 --servo-report "$T/local.json" "$T/short.ups"
  # A link the loaded machine lost (4 ms periods) is a safe outcome, not this case's subject:
  # the run is tried again, three times at most.
  for attempt in 1 2 3; do
    "$UPSBOARD" --idle 10 --time-scale 8 --package 70 --servo-report "$T/board.json" >"$T/board.log" 2>&1 &
    board=$!
    for _ in $(seq 50); do grep -q "127.0.0.1:" "$T/board.log" && break; sleep 0.1; done
    port=$(sed -n 's/.*127\.0\.0\.1:\([0-9]*\).*/\1/p' "$T/board.log" | head -1)
    grep -q "the servos run the rigid-body plant carrying an undeclared package of 70 lb" "$T/board.log" ||
      { kill $board; fail "$(cat "$T/board.log")"; }
    "$UPSRUN" --realtime --time-scale 8 --driver "net:127.0.0.1:$port" "$T/short.ups" >"$T/out" 2>"$T/err"; rc=$?
    kill -INT $board; wait $board
    [ $rc -eq 70 ] && [ $attempt -lt 3 ] && grep -qE "no answer from the board|stopped the arm on a lost link" "$T/err" && continue
    [ $rc -eq 0 ] || fail "exit $rc: $(cat "$T/err")"
    break
  done
  grep -q "0 set points refused" "$T/board.log" || fail "$(cat "$T/board.log")"
  if command -v python3 >/dev/null; then
    python3 - "$T/local.json" "$T/board.json" <<'PY' || fail "local $(cat "$T/local.json") board $(cat "$T/board.json")"
import json, sys
local, board = (json.load(open(p)) for p in sys.argv[1:3])
assert board["faults"] == [] and board["package_lb"] == 70 and len(board["axes"]) == 11 and board["servo_hz"] == 1000, board
assert len(local["axes"]) == 11 and board["axes"][10]["name"] == "carriage", board   # the arm's ten, then the carriage
for a, b in zip(local["axes"], board["axes"]):
    assert a["name"] == b["name"] and abs(a["max_following_error_counts"] - b["max_following_error_counts"]) <= 2, (a, b)
PY
  fi
  # A report that cannot be written: an I/O error before anything is served.
  expect_rc 74 "$UPSBOARD" --idle 1 --servo-report "$T/no/such/dir/r.json" ;;
check)
  expect_rc 0 "$UPSRUN" --check "$SRC/examples/listing1.ups"
  grep -q '^total 269 ticks' "$T/out" || fail "$(cat "$T/out")"
  # An option a mode would ignore is a usage error.
  expect_rc 64 "$UPSRUN" --check --trace "$T/t.csv" "$SRC/examples/listing1.ups"
  grep -q -- "--check moves nothing: it has no trace" "$T/err" || fail "$(cat "$T/err")"
  expect_rc 64 "$UPSRUN" --disasm --trace "$T/t.csv" "$SRC/examples/listing1.ups"
  expect_rc 64 "$UPSRUN" --describe-robot "$SRC/examples/listing1.ups"
  [ ! -e "$T/t.csv" ] || fail "a trace was written" ;;
usage)
  expect_rc 64 "$UPSRUN" --no-such-flag "$SRC/examples/listing1.ups" ;;
missing_script)
  expect_rc 74 "$UPSRUN" "$T/nope.ups"
  grep -q "nope.ups" "$T/err" || fail "$(cat "$T/err")" ;;
compile_error)
  printf 'speed 0.5\nspeed\nmove @3 50\n' >"$T/bad.ups"
  expect_rc 65 "$UPSRUN" "$T/bad.ups"
  grep -qE "^$T/bad.ups:2:[0-9]+: error: " "$T/err" || fail "$(cat "$T/err")" ;;
limit_before_motion)
  # The second target is checked ahead, before its motion could start, while the first runs:
  # the error names its line, the checked first motion finishes and the arm rests at its end.
  printf 'print "before"\nmove @3 50\nmove @3 500\nprint "never"\n' >"$T/limit.ups"
  expect_rc 70 "$UPSRUN" --trace "$T/trace.csv" "$T/limit.ups"
  grep -qE "^$T/limit.ups:3:[0-9]+: error: .*actuator 3" "$T/err" || fail "$(cat "$T/err")"
  [ "$(cat "$T/out")" = before ] || fail "prints: $(cat "$T/out")"
  last=$(tail -1 "$T/trace.csv")
  [ "$(echo "$last" | cut -d, -f5)" = 50 ] || fail "not at rest at the end of the checked motion: $last"
  [ "$(echo "$last" | cut -d, -f15)" = 0 ] || fail "still moving: $last"
  # Nothing beyond a limit was ever sent.
  awk -F, 'NR > 1 && ($5 > 73.6 || $5 < 4.0) { exit 1 }' "$T/trace.csv" || fail "a set point beyond the limit" ;;
bad_robot)
  sed 's/^vmax = 57.3/vmax = "fast"/' "$SRC/examples/robots/upsarm.toml" >"$T/robot.toml"
  expect_rc 65 "$UPSRUN" --robot "$T/robot.toml" "$SRC/examples/listing1.ups"
  grep -q "$T/robot.toml: actuators\[3\].vmax: expected a number, found the string \"fast\"" "$T/err" || fail "$(cat "$T/err")" ;;
missing_robot)
  expect_rc 74 "$UPSRUN" --robot "$T/none.toml" "$SRC/examples/listing1.ups" ;;
robot_file_same_as_builtin)
  expect_rc 0 "$UPSRUN" --robot "$SRC/examples/robots/upsarm.toml" --plan-json - "$SRC/examples/listing1.ups"
  grep -q '"total_ticks":269' "$T/out" || fail "$(cat "$T/out")" ;;
inputs)
  printf 'move @3 20\nwait input 2 on\nprint "got it"\nset output 5 on\nwait input 5 on\nmove @3 30\n' >"$T/io.ups"
  expect_rc 70 "$UPSRUN" "$T/io.ups"
  grep -qE "^$T/io.ups:2:1: error: wait input 2 on: nothing will ever change that input" "$T/err" || fail "$(cat "$T/err")"
  expect_rc 0 "$UPSRUN" --input 2=on@3.5 --loopback --plan-json - "$T/io.ups"
  grep -q "^got it$" "$T/err" || fail "$(cat "$T/err")"
  # The second move waits for input 2 (3.5 s = tick 109.4): it starts at tick 110 or later.
  start2=$(sed -n 's/.*"index":2,"line":6,"command":"move","start_tick":\([0-9]*\).*/\1/p' "$T/out")
  [ -n "$start2" ] && [ "$start2" -ge 109 ] || fail "second move starts at '$start2': $(cat "$T/out")"
  expect_rc 64 "$UPSRUN" --input 2=maybe "$T/io.ups"
  expect_rc 64 "$UPSRUN" --input 2=on@inf "$T/io.ups"
  expect_rc 64 "$UPSRUN" --input 2=on@nan "$T/io.ups"
  expect_rc 64 "$UPSRUN" --input 33=on@1 "$T/io.ups"
  grep -q "the driver's inputs are 1 to 32" "$T/err" || fail "$(cat "$T/err")" ;;
realtime)
  # The same plan in real time (the clock 4x faster than the wall clock, so 2 s). The clock
  # runs from the start: the plan starts at the tick the program reached its first motion,
  # and lasts 245 ticks, blended. A planning thread starved for the first segment's 113 ticks
  # (a loaded machine) makes the core start the second at rest instead: that must be said
  # (a warning with the line) and the run is tried again, up to three times in all.
  for attempt in 1 2 3; do
    expect_rc 0 "$UPSRUN" --realtime --time-scale 4 --plan-json "$T/plan.json" "$SRC/examples/listing1-continuous.ups"
    if grep -q '"index":1,[^}]*"blend_ticks":0' "$T/plan.json"; then
      grep -q "listing1-continuous.ups:10:1: warning: not blended with the motion before" "$T/err" ||
        fail "a blend was missed without a warning: $(cat "$T/plan.json") $(cat "$T/err")"
      [ $attempt -lt 3 ] || fail "never blended: $(cat "$T/plan.json")"
      continue
    fi
    grep -q "warning" "$T/err" && fail "a warning on a blended run: $(cat "$T/err")"
    break
  done
  start1=$(sed -n 's/.*"index":1,"line":5,"command":"move","start_tick":\([0-9]*\).*/\1/p' "$T/plan.json")
  total=$(sed -n 's/.*"total_ticks":\([0-9]*\).*/\1/p' "$T/plan.json")
  [ -n "$start1" ] && [ -n "$total" ] && [ $((total - start1)) -eq 245 ] || fail "$(cat "$T/plan.json")"
  grep -q '"blend_ticks":50' "$T/plan.json" || fail "not blended: $(cat "$T/plan.json")"
  grep -q '^real time: [0-9]* clock periods' "$T/out" || fail "$(cat "$T/out")" ;;
workspace)
  # G lifted to 95 in: above the trailer's ceiling (86 in in the workspace box).
  printf 'G = trans(rxyz(-10.0, -10.0, 62.6), vect(125, -2, 10.0))\nmove G\nH = trans(rxyz(-10.0, -10.0, 62.6), vect(125, -2, 95.0))\nmoves H\n' >"$T/ws.ups"
  expect_rc 70 "$UPSRUN" --trace "$T/trace.csv" "$T/ws.ups"
  grep -qE "^$T/ws.ups:4:1: error: moves: the TCP would leave the workspace: \(125, -2, 86.00[0-9]*\) in is outside x \[-20, 150\], y \[-51, 51\], z \[-24, 86\]" "$T/err" || fail "$(cat "$T/err")"
  # The TCP never left the box: the z column stays under the ceiling.
  zcol=$(head -1 "$T/trace.csv" | tr ',' '\n' | grep -nx z | cut -d: -f1)
  awk -F, -v c="$zcol" 'NR > 1 && $c > 86 { exit 1 }' "$T/trace.csv" || fail "the TCP left the workspace" ;;
bad_workspace)
  sed 's/^max = \[150.0, 51.0, 86.0\]/max = [150.0, -60.0, 86.0]/' "$SRC/examples/robots/upsarm.toml" >"$T/robot.toml"
  expect_rc 65 "$UPSRUN" --robot "$T/robot.toml" "$SRC/examples/listing1.ups"
  grep -q "$T/robot.toml: workspace.max: expected each value above min's" "$T/err" || fail "$(cat "$T/err")" ;;
generic_robot_line)
  # A generic D-H robot (the UPSarm's chain, numeric inverse) tracks a line; its joint 7 at
  # 120 deg means nothing special to it (only the UPSarm has a loading mode).
  printf 'move #7 120\nQ = trans(rxyz(180, -60, -180), vect(74, -3.485343, -2.63195))\nmoves Q\n' >"$T/g.ups"
  expect_rc 0 "$UPSRUN" --robot "$SRC/examples/robots/upsarm-chain.toml" --driver ideal --plan-json - "$T/g.ups"
  grep -q '"command":"moves"' "$T/out" || fail "$(cat "$T/out")" ;;
net_driver)
  # An emulated board on loopback; the same plan, and the board saw every cycle. A board runs
  # on the clock: the run is a real-time one, at the board's time scale (8: 4 ms periods).
  UPSBOARD="$(dirname "$UPSRUN")/upsboard"
  "$UPSBOARD" --idle 5 --time-scale 8 >"$T/board.log" 2>&1 &
  board=$!
  for _ in $(seq 50); do grep -q "127.0.0.1:" "$T/board.log" && break; sleep 0.1; done
  port=$(sed -n 's/.*127\.0\.0\.1:\([0-9]*\).*/\1/p' "$T/board.log")
  [ -n "$port" ] || { kill $board; fail "no board: $(cat "$T/board.log")"; }
  # Without --realtime: a usage error, before anything is sent.
  expect_rc 64 "$UPSRUN" --driver "net:127.0.0.1:$port" "$SRC/examples/listing1.ups"
  grep -q "runs the arm on the clock: add --realtime" "$T/err" || { kill $board; fail "$(cat "$T/err")"; }
  # The plan starts at the tick the program reached its first motion (the clock runs from the
  # start): 269 ticks from there.
  expect_rc_net 0 "$UPSRUN" --realtime --time-scale 8 --driver "net:127.0.0.1:$port" --plan-json - "$SRC/examples/listing1.ups"
  start1=$(sed -n 's/.*"index":1,"line":[0-9]*,"command":"move","start_tick":\([0-9]*\).*/\1/p' "$T/out")
  total=$(sed -n 's/.*"total_ticks":\([0-9]*\).*/\1/p' "$T/out")
  [ -n "$start1" ] && [ -n "$total" ] && [ $((total - start1)) -eq 269 ] || { kill $board; fail "$(cat "$T/out")"; }
  # Another time scale than the board's: refused at the start (an I/O error before anything moves).
  expect_rc 74 "$UPSRUN" --realtime --time-scale 4 --driver "net:127.0.0.1:$port" "$SRC/examples/listing1.ups"
  grep -q "runs a trajectory period of 4.000 ms of wall time, this controller 8.000 ms" "$T/err" ||
    { kill $board; fail "$(cat "$T/err")"; }
  # The carriage is on the wire (protocol version 4): a carriage move runs on the board, whose
  # encoder reads it at its target at the end (the trace's c and mc).
  printf 'carriage 2\n' >"$T/car.ups"
  expect_rc_net 0 "$UPSRUN" --realtime --time-scale 8 --driver "net:127.0.0.1:$port" --trace "$T/car.csv" "$T/car.ups"
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
           { last_c = $col["c"]; last_mc = $col["mc"]; if ($col["c"] > 0) moved = 1 }
           END { e = last_mc - 2; if (e < 0) e = -e; if (!moved || last_c != 2 || e > 0.005) { print "c " last_c " mc " last_mc; exit 1 } }' \
    "$T/car.csv" || { kill $board; fail "carriage on the board: $(tail -2 "$T/car.csv") $(cat "$T/err")"; }
  # A program that waits for the board's input: the planning pass cannot know the input and
  # assumes it; the real run gets it from the board (upsboard --loopback: output 1 -> input 1).
  kill $board; wait $board 2>/dev/null
  "$UPSBOARD" --idle 5 --loopback --time-scale 8 >"$T/board.log" 2>&1 &
  board=$!
  for _ in $(seq 50); do grep -q "127.0.0.1:" "$T/board.log" && break; sleep 0.1; done
  port=$(sed -n 's/.*127\.0\.0\.1:\([0-9]*\).*/\1/p' "$T/board.log")
  printf 'move @3 20\nset output 1 on\nwait input 1 on\nprint "input came"\n' >"$T/io.ups"
  expect_rc_net 0 "$UPSRUN" --realtime --time-scale 8 --driver "net:127.0.0.1:$port" "$T/io.ups"
  grep -q '^input came$' "$T/out" || { kill $board; fail "$(cat "$T/out" "$T/err")"; }
  # Beyond the 32 inputs the protocol carries: a compile error, before anything moves.
  printf 'move @3 20\nwait input 33 on\n' >"$T/io33.ups"
  expect_rc 65 "$UPSRUN" --realtime --time-scale 8 --driver "net:127.0.0.1:$port" "$T/io33.ups"
  grep -q "io33.ups:2:12: error: input number 33 is out of range: the driver has 32 inputs (1 to 32)" "$T/err" ||
    { kill $board; fail "$(cat "$T/err")"; }
  kill $board; wait $board 2>/dev/null
  # Nobody listening: an I/O error before anything runs.
  expect_rc 74 "$UPSRUN" --realtime --driver "net:127.0.0.1:$port" "$SRC/examples/listing1.ups"
  grep -q "no answer from the board at 127.0.0.1:$port" "$T/err" || fail "$(cat "$T/err")"
  expect_rc 64 "$UPSRUN" --driver "net:nowhere" "$SRC/examples/listing1.ups"
  expect_rc 64 "$UPSRUN" --realtime --driver "net:nowhere" "$SRC/examples/listing1.ups" ;;
not_a_file)
  # A directory or a device is not a program, an include or a robot: an error, never an
  # empty program or a read without end.
  mkdir "$T/dir"
  expect_rc 74 "$UPSRUN" "$T/dir"
  expect_rc 74 timeout 10 "$UPSRUN" /dev/zero
  expect_rc 74 "$UPSRUN" --robot "$T/dir" "$SRC/examples/listing1.ups"
  printf 'include "dir"\n' >"$T/inc.ups"
  expect_rc 65 "$UPSRUN" "$T/inc.ups"
  grep -q "inc.ups:1:9: error: cannot include '.*dir': it is not a program file" "$T/err" || fail "$(cat "$T/err")"
  printf 'include "/dev/zero"\n' >"$T/incz.ups"
  expect_rc 65 timeout 10 "$UPSRUN" "$T/incz.ups" ;;
upscal)
  # Calibration reproduces the shipped constants; its exit codes are upsrun's.
  UPSCAL="$(dirname "$UPSRUN")/upscal"
  expect_rc 0 "$UPSCAL" "$SRC/examples/robots/upsarm-facts.toml" -o "$T/fitted.toml"
  cmp -s "$T/fitted.toml" "$SRC/examples/robots/upsarm.toml" || fail "the fit does not reproduce upsarm.toml"
  expect_rc 74 "$UPSCAL" "$T/none.toml"
  expect_rc 64 "$UPSCAL"
  expect_rc 64 "$UPSCAL" --algorithm NOPE "$SRC/examples/robots/upsarm-facts.toml" ;;
endless_stop_after)
  # A cell program that never ends runs until its time is up, then stops under control.
  printf 'while true do\n  move @3 30\n  move @3 60\nend\n' >"$T/cell.ups"
  expect_rc 0 "$UPSRUN" --stop-after 60 --trace "$T/trace.csv" "$T/cell.ups"
  grep -qE "^upsrun: stopped after 60 s, as --stop-after asked, at $T/cell.ups:[23] \(tick 1875, 60 s\); the arm came to rest [0-9]+ ticks later within its deceleration limits" "$T/err" || fail "$(cat "$T/err")"
  trace_ok "$T/trace.csv" || fail "trace"
  # The table shows what ran: the segment stopped, the one planned after it not run.
  grep -qE "stopped: ran [0-9]+ of its [0-9]+ ticks$" "$T/out" || fail "table: $(cat "$T/out")"
  grep -qE "^total 18[0-9][0-9] ticks \(.* s\) run: stopped at the end of the run's time at tick 1875, line [23]; [0-9]+ segments? planned and not run" "$T/out" || fail "total: $(cat "$T/out")"
  # Nothing ran: no total of the plan.
  expect_rc 0 "$UPSRUN" --stop-after 0 "$SRC/examples/listing1.ups"
  grep -q "^total 269 ticks" "$T/out" && fail "--stop-after 0: $(cat "$T/out")"
  grep -qE "^ +2 +10 +move .*  planned, not run$" "$T/out" || fail "--stop-after 0: $(cat "$T/out")"
  grep -q "^total 0 ticks (0 s) run: stopped at the end of the run's time at tick 0, line 5; 1 segment planned and not run" "$T/out" || fail "--stop-after 0: $(cat "$T/out")" ;;
realtime_loops)
  # In real time the clock runs from the start: --stop-after ends any program, whatever it does.
  printf 'x = 0\nwhile true do\n  x = x + 1\nend\n' >"$T/spin.ups"
  printf 'while true do\n  wait 0\nend\n' >"$T/wait0.ups"
  printf 'move @3 20\nwhile true do\n  move @3 20\nend\n' >"$T/still.ups"
  for p in spin wait0 still; do
    expect_rc 0 timeout 30 "$UPSRUN" --realtime --time-scale 4 --stop-after 2 "$T/$p.ups"
    grep -q "^upsrun: stopped after 2 s, as --stop-after asked, at $T/$p.ups:[0-9]* (tick 63, 2.016 s)" "$T/err" || fail "$p: $(cat "$T/err")"
  done ;;
sigint_realtime)
  # Ctrl-C in the middle of a real-time run: a controlled stop, the whole trace, exit 130.
  "$UPSRUN" --realtime --time-scale 4 --trace "$T/trace.csv" "$SRC/examples/listing1.ups" >"$T/out" 2>"$T/err" &
  pid=$!
  wait_rows "$T/trace.csv" 40 || { kill $pid; fail "no motion: $(cat "$T/err")"; }
  kill -INT $pid
  wait $pid; rc=$?
  [ $rc -eq 130 ] || fail "exit $rc: $(cat "$T/err")"
  grep -qE "^upsrun: stopped by the operator \(SIGINT\) at .*listing1.ups:(5|10) \(tick [0-9]+, " "$T/err" || fail "$(cat "$T/err")"
  trace_ok "$T/trace.csv" || fail "trace"
  [ "$(($(wc -l <"$T/trace.csv") - 1))" -lt 269 ] || fail "the run was not stopped" ;;
sigterm)
  printf 'while true do\n  move @3 30\n  move @3 60\nend\n' >"$T/cell.ups"
  "$UPSRUN" --realtime --time-scale 4 --trace "$T/trace.csv" "$T/cell.ups" >"$T/out" 2>"$T/err" &
  pid=$!
  wait_rows "$T/trace.csv" 40 || { kill $pid; fail "no motion: $(cat "$T/err")"; }
  kill -TERM $pid
  wait $pid; rc=$?
  [ $rc -eq 143 ] || fail "exit $rc: $(cat "$T/err")"
  grep -q "^upsrun: stopped by the operator (SIGTERM) at $T/cell.ups:" "$T/err" || fail "$(cat "$T/err")"
  trace_ok "$T/trace.csv" || fail "trace" ;;
killed_board)
  # The board dies in the middle of a real-time run: no crash, the trace up to the last
  # answer, exit 70 with the tick and the line.
  UPSBOARD="$(dirname "$UPSRUN")/upsboard"
  "$UPSBOARD" --idle 10 --time-scale 4 >"$T/board.log" 2>&1 &
  board=$!
  for _ in $(seq 50); do grep -q "127.0.0.1:" "$T/board.log" && break; sleep 0.1; done
  port=$(sed -n 's/.*127\.0\.0\.1:\([0-9]*\).*/\1/p' "$T/board.log")
  "$UPSRUN" --realtime --time-scale 4 --driver "net:127.0.0.1:$port" --trace "$T/trace.csv" "$SRC/examples/listing1.ups" >"$T/out" 2>"$T/err" &
  pid=$!
  wait_rows "$T/trace.csv" 40 || { kill $pid $board; fail "no motion: $(cat "$T/err")"; }
  kill -KILL $board
  wait $pid; rc=$?
  [ $rc -eq 70 ] || fail "exit $rc: $(cat "$T/err")"
  grep -qE "listing1.ups:(5|10): error: .*no answer from the board at 127.0.0.1:$port.* \(tick [0-9]+, " "$T/err" || fail "$(cat "$T/err")"
  grep -q "no controlled stop was possible" "$T/err" || fail "$(cat "$T/err")"
  rows=$(($(wc -l <"$T/trace.csv") - 1))
  [ "$rows" -gt 5 ] && [ "$rows" -lt 269 ] || fail "$rows rows" ;;
killed_controller)
  # The controller dies (SIGKILL) in the middle of a motion: the board's watchdog finds the
  # link lost after 3 periods and brings the arm to rest itself, within its deceleration,
  # then holds it; a later request of that session is told so.
  UPSBOARD="$(dirname "$UPSRUN")/upsboard"
  "$UPSBOARD" --idle 10 --time-scale 4 >"$T/board.log" 2>&1 &
  board=$!
  for _ in $(seq 50); do grep -q "127.0.0.1:" "$T/board.log" && break; sleep 0.1; done
  port=$(sed -n 's/.*127\.0\.0\.1:\([0-9]*\).*/\1/p' "$T/board.log" | head -1)
  "$UPSRUN" --realtime --time-scale 4 --driver "net:127.0.0.1:$port" --trace "$T/trace.csv" "$SRC/examples/listing1.ups" >"$T/out" 2>"$T/err" &
  pid=$!
  # Synchronise on the motion, not on time: 60 ticks written (segment 1 is in its slew).
  for _ in $(seq 200); do [ -f "$T/trace.csv" ] && [ "$(wc -l <"$T/trace.csv")" -gt 60 ] && break; sleep 0.05; done
  [ "$(wc -l <"$T/trace.csv")" -gt 60 ] || { kill $board $pid; fail "no motion: $(cat "$T/err")"; }
  kill -KILL $pid
  wait $pid 2>/dev/null
  for _ in $(seq 100); do grep -q "at rest after the board's own stop" "$T/board.log" && break; sleep 0.05; done
  kill -INT $board; wait $board
  grep -q "the link is lost; the board brings the axes to rest itself" "$T/board.log" || fail "$(cat "$T/board.log")"
  grep -q "at rest after the board's own stop; the brakes hold them" "$T/board.log" || fail "$(cat "$T/board.log")"
  grep -qE "1 lost links; (9|[1-9][0-9]+) cycles of the board's own stops" "$T/board.log" || fail "$(cat "$T/board.log")" ;;
board_refuses)
  # A board whose q3 may accelerate at 5 in/s² only: the controller's set points (28.65 in/s²)
  # break its limit; it refuses the first such set point rather than execute it, brings the
  # arm to rest itself, and the run ends with the fault, exit 70. Without feedforward the
  # targets' change of step gives it away; with it (the default, full), the feedforward that
  # accelerates q3 beyond what the board's model allows comes first.
  UPSBOARD="$(dirname "$UPSRUN")/upsboard"
  sed 's/^amax = 57.3/amax = 5.0/; s/^dmax = 57.3/dmax = 5.0/' "$SRC/examples/robots/upsarm.toml" >"$T/slow.toml"
  "$UPSBOARD" --idle 10 --time-scale 8 --robot "$T/slow.toml" >"$T/board.log" 2>&1 &
  board=$!
  for _ in $(seq 50); do grep -q "127.0.0.1:" "$T/board.log" && break; sleep 0.1; done
  port=$(sed -n 's/.*127\.0\.0\.1:\([0-9]*\).*/\1/p' "$T/board.log" | head -1)
  expect_rc_net 70 "$UPSRUN" --realtime --time-scale 8 --feedforward off --driver "net:127.0.0.1:$port" "$SRC/examples/listing1.ups"
  grep -qE "listing1.ups:(5|10): error: .*refused the set point at tick [0-9]+: actuator 3 \(q3\).* a change of step beyond its acceleration limit" "$T/err" ||
    { kill $board; fail "$(cat "$T/err")"; }
  grep -q "the board brings the arm to rest itself within its deceleration limits" "$T/err" || { kill $board; fail "$(cat "$T/err")"; }
  expect_rc_net 70 "$UPSRUN" --realtime --time-scale 8 --driver "net:127.0.0.1:$port" "$SRC/examples/listing1.ups"
  grep -qE "listing1.ups:(5|10): error: .*refused the set point at tick [0-9]+: actuator 3 \(q3\).* a feedforward beyond its dynamics" "$T/err" ||
    { kill $board; fail "$(cat "$T/err")"; }
  # The whole message, not cut at a buffer's end.
  grep -q "the board brings the arm to rest itself within its deceleration limits" "$T/err" || { kill $board; fail "$(cat "$T/err")"; }
  kill -INT $board; wait $board
  # Two refusals, one a run (a run made again after a missed deadline may have met one too).
  refused=$(sed -n 's/.* \([0-9]*\) set points refused.*/\1/p' "$T/board.log")
  [ -n "$refused" ] && [ "$refused" -ge 2 ] && [ "$refused" -le $((2 + NET_RETRIES)) ] || fail "$(cat "$T/board.log")" ;;
timescale_trace)
  # The clock thread writes the trace while the run ends: never a crash, always whole.
  for i in $(seq 10); do
    expect_rc 0 "$UPSRUN" --realtime --time-scale 100 --trace "$T/trace.csv" "$SRC/examples/listing1.ups"
    # 270 rows when the planning task keeps up; more when a busy machine made it late (the arm
    # then waits at rest for the next segment): every tick there, and at rest on 73.3 at the end.
    [ "$(($(wc -l <"$T/trace.csv") - 1))" -ge 270 ] || fail "run $i: $(($(wc -l <"$T/trace.csv") - 1)) rows"
    trace_ok "$T/trace.csv" || fail "run $i: trace"
    awk -F, 'END { d = $5 - 73.3; if (d < 0) d = -d; exit !(d < 5e-4) }' "$T/trace.csv" || fail "run $i: not on target"
  done ;;
unwritable)
  # An output that cannot be written is an I/O error before anything moves ...
  expect_rc 74 "$UPSRUN" --plan-json /nonexistent/p.json --trace "$T/t1.csv" "$SRC/examples/listing1.ups"
  grep -q "cannot write the plan '/nonexistent/p.json'" "$T/err" || fail "$(cat "$T/err")"
  [ ! -s "$T/t1.csv" ] || fail "the arm moved"
  expect_rc 74 "$UPSRUN" --trace /nonexistent/t.csv "$SRC/examples/listing1.ups"
  grep -q "cannot write the trace '/nonexistent/t.csv'" "$T/err" || fail "$(cat "$T/err")"
  # ... and every write is checked, standard output included.
  expect_rc 74 "$UPSRUN" --plan-json /dev/full "$SRC/examples/listing1.ups"
  "$UPSRUN" --describe-robot >/dev/full 2>"$T/err"; [ $? -eq 74 ] || fail "describe to /dev/full"
  printf 'print "x"\nmove @3 30\n' >"$T/p.ups"
  "$UPSRUN" "$T/p.ups" >/dev/full 2>"$T/err"; [ $? -eq 74 ] || fail "prints to /dev/full: $(cat "$T/err")"
  grep -q "writing the program's output failed" "$T/err" || fail "$(cat "$T/err")" ;;
piped_repl)
  printf 'x = 1\nprint x +\n' | "$UPSRUN" >"$T/out" 2>"$T/err"; [ $? -eq 65 ] || fail "compile error: $?"
  printf 'x = 1\nprint y\nprint x\n' | "$UPSRUN" >"$T/out" 2>"$T/err"; [ $? -eq 70 ] || fail "runtime error: $?"
  [ "$(cat "$T/out")" = 1 ] || fail "goes on after an error: $(cat "$T/out")"
  printf 'move @3 30\nprint here[3]\n' | "$UPSRUN" --driver ideal >"$T/out" 2>"$T/err"; [ $? -eq 0 ] || fail "$(cat "$T/err")"
  [ "$(cat "$T/out")" = 30 ] || fail "$(cat "$T/out")" ;;
needs_script)
  for opt in --check --disasm "--plan-json -" "--stop-after 5"; do
    expect_rc 64 "$UPSRUN" $opt
    grep -q "needs a program" "$T/err" || fail "$opt: $(cat "$T/err")"
  done
  expect_rc 64 "$UPSRUN" --check-horizon 10 "$SRC/examples/listing1.ups" ;;
stdin_program)
  printf 'move @3 50\nprint "done"\n' >"$T/p.ups"
  "$UPSRUN" --plan-json - - <"$T/p.ups" >"$T/out" 2>"$T/err"; [ $? -eq 0 ] || fail "$(cat "$T/err")"
  grep -q '"line":1,"command":"move"' "$T/out" || fail "$(cat "$T/out")"
  grep -q '^done$' "$T/err" || fail "$(cat "$T/err")"
  printf 'move @3 500\n' | "$UPSRUN" - >"$T/out" 2>"$T/err"; [ $? -eq 70 ] || fail "exit"
  grep -q "^<stdin>:1:1: error: target beyond the limit of actuator 3" "$T/err" || fail "$(cat "$T/err")" ;;
check_bounds)
  # --check proves a program that ends, bounds one that does not, and names an endless loop.
  printf 'while true do\n  move @3 30\n  move @3 60\nend\n' >"$T/cell.ups"
  # Checked only up to its horizon: exit 3, never 0.
  expect_rc 3 "$UPSRUN" --check --check-horizon 120 "$T/cell.ups"
  grep -q "^check: stopped at the horizon, 120 s of planned motion; the program goes on beyond it, unchecked" "$T/err" || fail "$(cat "$T/err")"
  printf 'x = 0\nwhile true do\n  x = x + 1\nend\n' >"$T/spin.ups"
  expect_rc 70 "$UPSRUN" --check "$T/spin.ups"
  grep -qE "^$T/spin.ups:2:[0-9]+: error: the program ran [0-9]+ steps" "$T/err" || fail "$(cat "$T/err")" ;;
idle_wait)
  # A long idle wait is one step of virtual time: the run is quick and its clock right.
  printf 'move @3 30\nwait 100000\nmove @3 40\n' >"$T/w.ups"
  expect_rc 0 timeout 20 "$UPSRUN" --plan-json - "$T/w.ups"
  start2=$(sed -n 's/.*"index":2,"line":3,"command":"move","start_tick":\([0-9]*\).*/\1/p' "$T/out")
  [ -n "$start2" ] && [ "$start2" -ge 3125000 ] || fail "second move at '$start2': $(cat "$T/out")" ;;
version)
  expect_rc 0 "$UPSRUN" --version
  grep -qE '^upsrun \(ups\) [0-9]+\.[0-9]+\.[0-9]+$' "$T/out" || fail "$(cat "$T/out")"
  dir=$(dirname "$UPSRUN")
  for p in upscal upsboard; do
    expect_rc 0 "$dir/$p" --version
    grep -qE "^$p \(ups\) [0-9.]+$" "$T/out" || fail "$p: $(cat "$T/out")"
  done ;;
help)
  # The synopsis names every option the parser takes, and shows --input as repeatable.
  expect_rc 0 "$UPSRUN" --help
  grep -q '^Usage: upsrun ' "$T/out" || fail "$(head -3 "$T/out")"
  grep -qF -- '[--input N=on|off@T]...' "$T/out" || fail "--input not shown repeatable"
  for opt in $(grep -oE -- '^ +--[a-z-]+' "$T/out" | tr -d ' '); do
    sed -n '/^Usage:/,/^$/p' "$T/out" | grep -qF -- "$opt" || fail "$opt is not in the synopsis"
  done
  for opt in --serve --plot --version --virtual-time --robot --driver --input --trace --plan-json --check; do
    grep -qF -- "$opt" "$T/out" || fail "$opt missing from --help"
  done ;;
input_repeat)
  # One event per --input, repeated; an event without its --input is told how to write it.
  printf 'wait input 3 on\nwait input 4 on\nprint "both"\n' >"$T/p.ups"
  expect_rc 0 "$UPSRUN" --input 3=on@1 --input 4=on@2 "$T/p.ups"
  grep -q '^both$' "$T/out" || fail "$(cat "$T/out" "$T/err")"
  expect_rc 64 "$UPSRUN" --input 3=on@1 4=on@2 "$T/p.ups"
  grep -qF -- "give each one its own --input (--input 4=on@2)" "$T/err" || fail "$(cat "$T/err")" ;;
plot_svg)
  command -v gnuplot >/dev/null || fail "gnuplot is missing (scripts/setup.sh installs gnuplot-nox)"
  expect_rc 0 "$UPSRUN" --plot "$T/l1.svg" "$SRC/examples/listing1-continuous.ups"
  grep -q "1 actuator panel and the TCP path" "$T/out" || fail "$(cat "$T/out")"
  python3 - "$T/l1.svg" <<'PY' || fail "not the expected SVG"
import sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()          # well-formed XML
assert root.tag.endswith('svg'), root.tag
text = ' '.join(t for t in root.itertext())
for want in ('q3 position (in)', 'q3 velocity (in/s)', 'q3 acceleration', 'TCP path', '245 ticks'):
    assert want in text, want
paths = [e for e in root.iter() if e.tag.endswith('path')]
assert len(paths) >= 4, len(paths)
PY
  ;;
plot_png)
  command -v gnuplot >/dev/null || fail "gnuplot is missing (scripts/setup.sh installs gnuplot-nox)"
  expect_rc 0 "$UPSRUN" --plot "$T/l2.png" --driver ideal "$SRC/examples/listing2.ups"
  grep -q "6 actuator panels and the TCP path" "$T/out" || fail "$(cat "$T/out")"
  python3 - "$T/l2.png" <<'PY' || fail "not a PNG of the expected size"
import struct, sys, zlib
b = open(sys.argv[1], 'rb').read()
assert b[:8] == b'\x89PNG\r\n\x1a\n'
w, h = struct.unpack('>II', b[16:24])
assert (w, h) == (1240, 1520), (w, h)            # two columns, four rows of panels
idat = b''.join(b[i + 8:i + 8 + struct.unpack('>I', b[i:i + 4])[0]] for i in range(8, len(b))
                if b[i + 4:i + 8] == b'IDAT')
raw = zlib.decompress(idat)
assert len(set(raw[::97])) > 20                   # drawn, not blank
PY
  expect_rc 64 "$UPSRUN" --plot "$T/x.pdf" "$SRC/examples/listing1.ups"
  expect_rc 64 "$UPSRUN" --plot "$T/x.svg" ;;
repl_commands)
  printf 'x = 2\n:where\nmove @3 10\n:where\n:robot\n:help\n:load %s\nprint y\n:nope\nquit\nprint "never"\n' "$T/lib.ups" >"$T/in"
  printf 'y = x * 3\n' >"$T/lib.ups"
  "$UPSRUN" --driver ideal --trace "$T/s.csv" --plan-json "$T/s.json" <"$T/in" >"$T/out" 2>"$T/err"; rc=$?
  [ $rc -eq 65 ] || fail "exit $rc (the unknown :nope is an error): $(cat "$T/err")"
  grep -q '^  actuator(0, 0, 4.6, 0, 0, 0, 0, 90, 9.8, 9.8)$' "$T/out" || fail "where: $(cat "$T/out")"
  grep -q '^  actuator(0, 0, 10, 0, 0, 0, 0, 90, 9.8, 9.8)$' "$T/out" || fail "where after the move: $(cat "$T/out")"
  grep -q '^  joint(' "$T/out" && grep -q '^  trans(rxyz(' "$T/out" || fail "three spaces: $(cat "$T/out")"
  grep -q '^  q3  \[4, 73.6\] in' "$T/out" || fail "robot: $(cat "$T/out")"
  grep -q ':load FILE' "$T/out" || fail "help: $(cat "$T/out")"
  grep -q '^6$' "$T/out" || fail ":load: $(cat "$T/out")"
  grep -q never "$T/out" && fail "quit did not leave"
  grep -q "unknown command ':nope'" "$T/err" || fail "$(cat "$T/err")"
  grep -q '"total_ticks":' "$T/s.json" || fail "plan: $(cat "$T/s.json")"
  [ "$(tail -1 "$T/s.csv" | cut -d, -f5)" = 10 ] || fail "trace: $(tail -1 "$T/s.csv")" ;;
repl_pty)
  # Through a pseudo-terminal: the banner, Tab completion, the result after a motion, the
  # history saved; real time by default on a terminal.
  command -v script >/dev/null || fail "needs script(1) (util-linux)"
  export UPS_HISTORY="$T/history"
  { printf 'accel\t 0.5\n'; printf 'move @3 5\n'; printf ':where\n'; printf ':quit\n'; } >"$T/in"
  script -qec "$UPSRUN --driver ideal --time-scale 20 --realtime" /dev/null <"$T/in" >"$T/out" 2>&1 || fail "exit $?: $(cat "$T/out")"
  tr -d '\r' <"$T/out" >"$T/screen"
  grep -q '^ups [0-9.]* — UPSarm (built-in), driver ideal, real time' "$T/screen" || fail "banner: $(cat "$T/screen")"
  grep -q 'ups> ' "$T/screen" || fail "prompt: $(cat "$T/screen")"
  grep -qE '  moved: 1 segment, [0-9]+ ticks .*; at actuator\(0, 0, 5, ' "$T/screen" || fail "result: $(cat "$T/screen")"
  grep -q 'error' "$T/screen" && fail "an error (Tab did not complete 'accel'?): $(cat "$T/screen")"
  grep -q '^acceleration' "$T/history" && grep -q '^move' "$T/history" || fail "history: $(cat "$T/history" 2>&1)"
  { printf ':quit\n'; } >"$T/in2"
  script -qec "$UPSRUN --virtual-time" /dev/null <"$T/in2" >"$T/out2" 2>&1
  grep -q 'virtual time' "$T/out2" || fail "virtual-time banner: $(cat "$T/out2")" ;;
progress)
  # On a terminal a long run shows a line of progress (here from the start: UPS_PROGRESS_AFTER),
  # cleared before the table; not on a pipe. The run lasts its real time, 1.6 s / 2.
  command -v script >/dev/null || fail "needs script(1) (util-linux)"
  printf 'move @3 30\nmove @3 10\n' >"$T/p.ups"
  UPS_PROGRESS_AFTER=0 script -qec "$UPSRUN --driver ideal --realtime --time-scale 2 $T/p.ups" /dev/null </dev/null >"$T/out" 2>&1 || fail "exit $?"
  grep -aq 'tick [0-9]* of [0-9]* planned' "$T/out" || fail "no progress: $(cat -A "$T/out")"
  grep -aq "$(printf '\r\033\[K')" "$T/out" || fail "not cleared"
  grep -aq '^total ' "$T/out" || fail "no table: $(cat "$T/out")"
  UPS_PROGRESS_AFTER=0 "$UPSRUN" --driver ideal --realtime --time-scale 2 "$T/p.ups" >"$T/out" 2>"$T/err" || fail "exit $?"
  [ -s "$T/err" ] && fail "progress on a pipe: $(cat "$T/err")"
  UPS_PROGRESS_AFTER=0 script -qec "$UPSRUN --no-progress --driver ideal --realtime --time-scale 2 $T/p.ups" /dev/null </dev/null >"$T/out" 2>&1
  grep -aq 'planned' "$T/out" && fail "--no-progress: $(cat "$T/out")"
  true ;;
serve_usage)
  # --serve's address and options are checked before anything is served.
  expect_rc 64 "$UPSRUN" --serve 99999 "$SRC/examples/listing1.ups"
  grep -q -- "--serve 99999: expected \[HOST:\]PORT" "$T/err" || fail "$(cat "$T/err")"
  expect_rc 64 "$UPSRUN" --serve 8080 --check "$SRC/examples/listing1.ups"
  expect_rc 64 "$UPSRUN" --serve 8080 --plot "$T/x.svg" "$SRC/examples/listing1.ups"
  expect_rc 64 "$UPSRUN" --serve 127.0.0.1:0 --trace "$T/t.csv" "$SRC/examples/listing1.ups"
  expect_rc 74 "$UPSRUN" --serve 127.0.0.1:0 "$T/nope.ups"
  printf 'move @3\n' >"$T/bad.ups"
  expect_rc 65 "$UPSRUN" --serve 127.0.0.1:0 "$T/bad.ups"
  grep -qE "^$T/bad.ups:1:[0-9]+: error: " "$T/err" || fail "$(cat "$T/err")" ;;
completion)
  # The bash completion offers what the programs take.
  out=$(bash -c 'source "$1/apps/completion/ups.bash"; COMP_WORDS=(upsrun --serve); COMP_CWORD=1; _ups_complete; echo "${COMPREPLY[*]}"' _ "$SRC")
  [ "$out" = "--serve" ] || fail "upsrun --serve: '$out'"
  out=$(bash -c 'source "$1/apps/completion/ups.bash"; COMP_WORDS=(upsrun --driver e); COMP_CWORD=2; _ups_complete; echo "${COMPREPLY[*]}"' _ "$SRC")
  [ "$out" = "emulator" ] || fail "--driver e: '$out'"
  out=$(bash -c 'source "$1/apps/completion/ups.bash"; COMP_WORDS=(upscal --al); COMP_CWORD=1; _ups_complete; echo "${COMPREPLY[*]}"' _ "$SRC")
  [ "$out" = "--algorithm" ] || fail "upscal --al: '$out'"
  # every option of upsrun's --help is offered
  "$UPSRUN" --help >"$T/help"
  for opt in $(grep -oE -- '^ +--[a-z-]+' "$T/help" | tr -d ' '); do
    grep -q -- "$opt" "$SRC/apps/completion/ups.bash" || fail "$opt is not completed"
  done ;;
run_bounds)
  # Every run ends: a loop that gets nowhere (no motion, no time passing) is an error at its
  # line after 10^8 steps, whatever --stop-after says; a string that would outgrow the memory
  # budget is an error at its line, and nothing of it is made.
  printf 'x = 0\nwhile true do x = x + 1 end\n' >"$T/spin.ups"
  expect_rc 70 timeout 60 "$UPSRUN" --stop-after 2 "$T/spin.ups"
  grep -qE "^$T/spin.ups:2:[0-9]+: error: the program ran [0-9]+ steps .* without moving the arm or letting time pass" "$T/err" || fail "$(cat "$T/err")"
  printf 'while true do\n  wait 0\nend\n' >"$T/wait0.ups"
  expect_rc 70 timeout 60 "$UPSRUN" --stop-after 2 "$T/wait0.ups"
  grep -qE "^$T/wait0.ups:2:[0-9]+: error: the program ran" "$T/err" || fail "$(cat "$T/err")"
  printf 's = "a"\nwhile true do\n  s = s + s\nend\n' >"$T/double.ups"
  expect_rc 70 timeout 60 "$UPSRUN" "$T/double.ups"
  grep -qE "^$T/double.ups:3:[0-9]+: error: out of memory: .* beyond 256 MiB" "$T/err" || fail "$(cat "$T/err")"
  expect_rc 70 timeout 60 "$UPSRUN" --memory-limit 1 "$T/double.ups"
  grep -qE "^$T/double.ups:3:[0-9]+: error: out of memory: .* beyond 1 MiB" "$T/err" || fail "$(cat "$T/err")"
  expect_rc 64 "$UPSRUN" --memory-limit -1 "$T/double.ups" ;;
many_errors)
  # 10^5 bad lines: the first 20 errors, the count of the rest, exit 65.
  awk 'BEGIN { for (i = 1; i <= 100000; i++) print "x = = " i }' >"$T/bad.ups"
  expect_rc 65 timeout 60 "$UPSRUN" --check "$T/bad.ups"
  [ "$(grep -c ': error: ' "$T/err")" -eq 20 ] || fail "$(head -c 2000 "$T/err")"
  grep -q "^$T/bad.ups:20:5: error: " "$T/err" || fail "$(head -c 2000 "$T/err")"
  tail -1 "$T/err" | grep -qx "and 99980 more errors (the first 20 are shown)" || fail "$(tail -3 "$T/err")" ;;
robot_refused)
  # Descriptions whose numbers no layer can use are refused (65), naming the key.
  sed 's/^vect = \[-27.867421, 3.023347, 0.0\]/vect = [0, inf, 2]/' "$SRC/examples/robots/upsarm.toml" >"$T/inf.toml"
  printf 'move @3 20\n' >"$T/p.ups"
  expect_rc 65 "$UPSRUN" --robot "$T/inf.toml" "$T/p.ups"
  grep -q "tool.vect: expected an array of 3 finite numbers" "$T/err" || fail "$(cat "$T/err")"
  for cpu in 1e300 1e-300; do
    awk -v c="$cpu" '!done && /^counts_per_unit/ { print "counts_per_unit = " c; done = 1; next } { print }' \
      "$SRC/examples/robots/upsarm.toml" >"$T/cpu.toml"
    expect_rc 65 "$UPSRUN" --robot "$T/cpu.toml" "$T/p.ups"
    grep -q "actuators\[1\].counts_per_unit: expected" "$T/err" || fail "$cpu: $(cat "$T/err")"
  done
  sed 's/^min = \[-20.0, -51.0, -24.0\]/min = [-20.0, nan, -24.0]/' "$SRC/examples/robots/upsarm.toml" >"$T/nan.toml"
  expect_rc 65 "$UPSRUN" --robot "$T/nan.toml" "$T/p.ups"
  grep -q "workspace.min: expected an array of 3 finite numbers" "$T/err" || fail "$(cat "$T/err")"
  # A run does not start while the emergency-stop input is active: nothing runs, exit 70.
  { cat "$SRC/examples/robots/upsarm.toml"; printf '\n[safety]\nestop_input = 5\n'; } >"$T/estop.toml"
  printf 'print "started"\nmove @3 20\n' >"$T/e.ups"
  expect_rc 70 "$UPSRUN" --robot "$T/estop.toml" --input 5=on@0 "$T/e.ups"
  grep -q "the emergency-stop input 5 is on (active): the run does not start" "$T/err" || fail "$(cat "$T/err")"
  if grep -q started "$T/out"; then fail "the program ran: $(cat "$T/out")"; fi
  expect_rc 0 "$UPSRUN" --robot "$T/estop.toml" "$T/e.ups" ;;
*) fail "unknown case" ;;
esac
echo "ok $CASE"
