#!/usr/bin/env bash
# Run-time control: a disturbance injected with vsm-inject into a paced run applies at one
# exact step (the one in the ack) on every node, giving exactly the trajectory of the same
# step scheduled in the scenario; events.csv replays bit for bit; rejected requests and a
# missing coordinator fail cleanly; an open-ended run stopped by vsm-inject --stop writes
# complete outputs; a monitor attaching and detaching changes nothing.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
base=$TMP/quiet.json
"$BIN/vsm-scenario" "$SRC/tests/data/scenarios/short_pi.json" --set 'disturbances=[]' --set name='"quiet"' \
  --set t_end=8 --out "$base" # long enough that a slow machine's requests still land in the paced run

# 1. no coordinator: bounded wait, exit 1
rc=0; msg=$("$BIN/vsm-inject" --node 1 --dp 1 --timeout 1 2>&1) || rc=$?
check "inject with no coordinator exits 1 (got $rc)" test "$rc" = 1
check "and says so: $msg" contains "$msg" "no running coordinator on domain $VSM_DOMAIN within 1 s"
rc=0; "$BIN/vsm-inject" --dp 1 >/dev/null 2>&1 || rc=$?
check "inject --dp without --node is a usage error (exit 2, got $rc)" test "$rc" = 2

# 2. a paced run with injections
"$RS" "$base" --out "$TMP/live" --run 1a2b --realtime 1.0 --quiet >"$TMP/live.out" 2>&1 &
run_pid=$!
BG_PIDS+=("$run_pid")
"$BIN/vsm-monitor" --run 1a2b --csv --timeout 10 >"$TMP/monitor.csv" 2>"$TMP/monitor.err" &
mon=$!
BG_PIDS+=("$mon")
# inject once the run is live and past t = 0.1 s (the request --at 0.1 below must find that
# time passed): the monitor has streamed a row after it. The earliest step a request can change
# is at least the last one recorded. (Start-up takes longer on a loaded machine; a fixed sleep
# made this test flaky, and the 0.2 s after the first row stood in for "past t = 0.1".)
# shellcheck disable=SC2016  # $1 is awk's first field
past() { awk -F, -v t="$1" 'NR > 1 && $1 > t { f = 1 } END { exit !f }' "$TMP/monitor.csv"; }
for ((i = 0; i < 600; i++)); do
  past 0.1 && break
  sleep 0.05
done
check "the monitor streamed the live run past t = 0.1 s" past 0.1
rc=0; ack=$("$BIN/vsm-inject" --run 1a2b --node 1 --dp 2.0 --timeout 5 2>&1) || rc=$?
check "inject exits 0 (got $rc): $ack" test "$rc" = 0
check "the ack says what was applied" contains "$ack" "node 1 dP=+2.000, balanced (+1.333 / -0.667 / -0.667)"
step=$(sed -n 's/.*(step \([0-9]*\)).*/\1/p' <<<"$ack")
check "the ack names the step ($step)" test -n "$step"
rc=0; msg=$("$BIN/vsm-inject" --run 1a2b --node 9 --dp 1 2>&1) || rc=$?
check "unknown node is rejected with exit 1 (got $rc)" test "$rc" = 1
check "with the coordinator's reason: $msg" contains "$msg" "node 9 is not in the run (nodes 1, 2, 3)"
rc=0; msg=$("$BIN/vsm-inject" --run 1a2b --node 1 --dp 1 --at 0.1 2>&1) || rc=$?
check "a time already passed is rejected (exit 1, got $rc)" test "$rc" = 1
check "with the reason: $msg" contains "$msg" "has already passed"
sleep 0.5 # not an event: the monitor stays attached while the injected step goes on (see below)
kill -TERM "$mon" 2>/dev/null || true
rc=0; wait "$mon" || rc=$?
check "the monitor detaches with exit 0 on SIGTERM (got $rc)" test "$rc" = 0
check "the monitor streamed rows" test "$(wc -l <"$TMP/monitor.csv")" -gt 3
check "monitor csv header" test "$(head -1 "$TMP/monitor.csv")" = "t,node,omega,theta_rel,u,p_e,rate"
rc=0; wait "$run_pid" || rc=$?
check "the paced run exits 0 (got $rc)" test "$rc" = 0
check "events.csv records the injection at the acked step" grep -q "^$step,.*,dP,1,2,true,vsm-inject" "$TMP/live/events.csv"
check "summary lists the event" test "$(jget "$TMP/live/summary.json" events.0.step)" = "$step"
t=$(awk -v s="$step" 'BEGIN { printf "%.3f", s * 0.001 }')
"$BIN/vsm-scenario" "$base" --set "disturbances=[{\"t\": $t, \"node\": 1, \"dP\": 2.0}]" --out "$TMP/scheduled.json"
"$BIN/vsm-reference" "$TMP/scheduled.json" --out "$TMP/ref" --quiet
# a monitor was attached for most of this run: the exact match below is also the proof that
# it changed nothing (so check that it really was receiving while the run went on)
t_inj=$(awk -v s="$step" 'BEGIN { print s * 0.001 }')
# shellcheck disable=SC2016  # $1 is awk's first field
check "the monitor received the run while it went on (rows before t = $t_inj)" \
  awk -F, -v t="$t_inj" 'NR > 1 && $1 < t { n++ } END { exit !(n > 0) }' "$TMP/monitor.csv"
check "injected run, monitor attached == the same step scheduled, in-process solver (exact)" \
  "$BIN/vsm-compare" "$TMP/live/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0

# 3. replay: DDS and in-process, bit for bit
check "replay over DDS exits 0" "$RS" "$base" --out "$TMP/replay" --replay "$TMP/live/events.csv" --quiet
check "replay over DDS is bit-identical" cmp "$TMP/live/trajectory.csv" "$TMP/replay/trajectory.csv"
check "vsm-reference --replay exits 0" "$BIN/vsm-reference" "$base" --replay "$TMP/live/events.csv" --out "$TMP/replay-ref" --quiet
check "vsm-reference --replay is bit-identical" cmp "$TMP/live/trajectory.csv" "$TMP/replay-ref/trajectory.csv"
printf 'step,t,kind,node,value,balanced,source\n10,0.01,dP,7,1,true,x\n' >"$TMP/bad-events.csv"
rc=0; msg=$("$BIN/vsm-reference" "$base" --replay "$TMP/bad-events.csv" --out "$TMP/x" 2>&1) || rc=$?
check "replay naming an unknown node: exit 2 (got $rc): $msg" test "$rc" = 2
printf 'step,t,kind,node,value,balanced,source\n1000,1,dP,1,2,true,scenario\n500,0.5,stop,,,,signal\n' >"$TMP/early-stop.csv"
check "a recorded stop before a scheduled disturbance replays (exit 0)" \
  "$BIN/vsm-reference" "$SRC/tests/data/scenarios/short_pi.json" --replay "$TMP/early-stop.csv" --out "$TMP/early" --quiet
check "and ends at the stop, before the disturbance" test "$(jget "$TMP/early/summary.json" steps)" = 500
printf 'step,t,kind\n' >"$TMP/bad2.csv"
rc=0; msg=$("$BIN/vsm-coordinator" "$base" --replay "$TMP/bad2.csv" --out "$TMP/x" 2>&1) || rc=$?
check "replay file without the header: exit 2 (got $rc): $msg" test "$rc" = 2

# 4. open-ended run stopped by vsm-inject --stop: complete outputs
"$RS" "$base" --out "$TMP/open" --run 3c --t-end inf --realtime 2 --quiet >"$TMP/open.out" 2>&1 &
open_pid=$!
BG_PIDS+=("$open_pid")
check "open-ended run: the clock runs" wait_clock "$TMP/open"
rc=0; "$BIN/vsm-inject" --run 3c --omega-ref 0.02 >"$TMP/ref.ack" 2>&1 || rc=$?
check "omega_ref change applied (exit $rc): $(cat "$TMP/ref.ack")" test "$rc" = 0
rc=0; "$BIN/vsm-inject" --run 3c --node 2 --dp 0.3 --duration 1e300 >"$TMP/huge.ack" 2>&1 || rc=$?
check "a pulse longer than any run is applied, its end never comes (exit $rc)" test "$rc" = 0
rc=0; "$BIN/vsm-inject" --run 3c --node 3 --dp 0.2 --unbalanced >"$TMP/after.ack" 2>&1 || rc=$?
check "and a later disturbance still applies (exit $rc): $(cat "$TMP/after.ack")" test "$rc" = 0
sleep 0.5 # not an event: 1 s of the run at 2 x with the injections in force, for the replay below
rc=0; stopmsg=$("$BIN/vsm-inject" --run 3c --stop 2>&1) || rc=$?
check "stop applied (exit $rc): $stopmsg" test "$rc" = 0
rc=0; wait "$open_pid" || rc=$?
check "the open-ended run exits 0 after the stop (got $rc)" test "$rc" = 0
final=$(sed -n 's/.*(step \([0-9]*\)).*/\1/p' <<<"$stopmsg")
check "summary status ok" test "$(jget "$TMP/open/summary.json" status)" = ok
check "trajectory ends at the stop step ($final)" test "$(jget "$TMP/open/summary.json" steps)" = "$final"
last_t=$(tail -1 "$TMP/open/trajectory.csv" | cut -d, -f1)
check "last trajectory row is t = $last_t = step $final" approx "$last_t" "$(awk -v s="$final" 'BEGIN { print s * 0.001 }')" 1e-9
check "no process left behind" none_alive "$TMP/open/pids"
check "the open-ended run replays bit for bit" "$BIN/vsm-reference" "$base" --replay "$TMP/open/events.csv" --out "$TMP/open-ref" --quiet
check "(compare)" cmp "$TMP/open/trajectory.csv" "$TMP/open-ref/trajectory.csv"
rc=0; msg=$("$BIN/vsm-inject" --run 3c --node 1 --dp 1 --timeout 1 2>&1) || rc=$?
check "inject into a finished run fails (exit 1, got $rc)" test "$rc" = 1
check "every injected event is in events.csv" test "$(grep -c vsm-inject "$TMP/open/events.csv")" -ge 4

# 5. slow motion: 0.5 s of wall time per step (partial reports while waiting for the clock)
"$BIN/vsm-scenario" "$base" --set t_end=0.008 --set output_interval=0.001 --out "$TMP/slow.json"
check "a run paced at 0.002 x real time completes" "$RS" "$TMP/slow.json" --out "$TMP/slow" --realtime 0.002 --quiet
"$BIN/vsm-reference" "$TMP/slow.json" --out "$TMP/slow-ref" --quiet
check "and matches the reference exactly" "$BIN/vsm-compare" "$TMP/slow/trajectory.csv" "$TMP/slow-ref/trajectory.csv" --tol 0
finish
