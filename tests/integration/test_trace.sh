#!/usr/bin/env bash
# The trace topic (issue 12): observers read a run on vsm_trace without taking part in it. A
# late observer (started mid-run) gets the rows of trajectory.csv bit for bit from the first
# step (transient-local history), and an observer that stops reading (SIGSTOP) cannot stop or
# change the run.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
scn=$SRC/tests/data/scenarios/short_pi.json
sorted() { { head -1 "$1"; tail -n +2 "$1" | sort -t, -k1,1g -k2,2n; }; }

# 1. a late observer. The run's rows (2.5 s, every 10 steps: 251 per node) fit in the trace
# history (VSM_TRACE_DEPTH 256 per node), so an observer that finds the run at any time before
# its end gets them all; in slow motion (5 s) a sanitized build's discovery has time for that.
"$RS" "$scn" --out "$TMP/late" --run 7ace --t-end 2.5 --realtime 0.5 --quiet >"$TMP/late.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
# late: the run has recorded (and so published) rows before the observer starts (a fixed 0.5 s
# after an unchecked wait for the clock stood in for that)
check "the observed run is under way before the observer starts" wait_rows "$TMP/late"
rc=0
"$BIN/vsm-monitor" --run 7ace --trace --timeout 10 >"$TMP/trace.csv" 2>"$TMP/trace.err" || rc=$?
check "the trace observer exits 0 when the run ends (got $rc)" test "$rc" = 0
rc=0; wait "$p" || rc=$?
check "the observed run exits 0 (got $rc)" test "$rc" = 0
check "trace header is trajectory.csv's" test "$(head -1 "$TMP/trace.csv")" = "$(head -1 "$TMP/late/trajectory.csv")"
sorted "$TMP/trace.csv" >"$TMP/trace.sorted"
check "a late observer got every row from t = 0, bit for bit ($(grep -c . "$TMP/trace.sorted") lines)" \
  cmp "$TMP/trace.sorted" "$TMP/late/trajectory.csv"

# 1b. a run of more than 4 nodes keeps fewer rows per node (vsm_trace_depth: 1024 over all
# nodes, 42 for 24): an observer that comes after 120 rows per node gets, for each node, the
# last 42 of them and then the rest (241 in all), not the run from t = 0. In slow motion
# (1/8 of real time: 42 rows are 3.4 s) a sanitized observer that matches late still gets
# every row after them before the writer's keep-last history moves past it.
"$SRC/scenarios/make_network.sh" --topology ring --nodes 24 --steps 2400 --out "$TMP/ring24.json"
"$RS" "$TMP/ring24.json" --out "$TMP/deep" --run 7ad0 --realtime 0.125 --quiet >"$TMP/deep.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
check "the 24-node run is past 120 rows per node before the observer starts" wait_rows "$TMP/deep" 60 1.195
rc=0
"$BIN/vsm-monitor" --run 7ad0 --trace --timeout 10 >"$TMP/deep.csv" 2>"$TMP/deep.err" || rc=$?
check "the observer of the 24-node run exits 0 (got $rc)" test "$rc" = 0
rc=0; wait "$p" || rc=$?
check "the 24-node run exits 0 (got $rc)" test "$rc" = 0
check "its coordinator says how many rows it keeps" \
  grep -q "trace history for late observers: the last 42 rows per node" "$TMP/deep.out" "$TMP/deep/logs/"*
# per node: the observed rows are the last ones of trajectory.csv's, bit for bit, at least the
# 42 of the history and at most 42 + the 121 recorded after the observer started
got=$(awk -F, 'NR == FNR { if (FNR > 1) { n[$2]++; row[$2, n[$2]] = $0 }; next }
  FNR > 1 { m[$2]++; obs[$2, m[$2]] = $0 }
  END { bad = 0; lo = 1e9; hi = 0
    for (k in n) { c = m[k] + 0; if (c < lo) lo = c; if (c > hi) hi = c
      for (i = 1; i <= c; i++) if (obs[k, i] != row[k, n[k] - c + i]) bad++ }
    print length(n), lo, hi, bad }' "$TMP/deep/trajectory.csv" "$TMP/deep.csv")
read -r d_nodes d_lo d_hi d_bad <<<"$got"
check "each of the 24 nodes' observed rows are its last ones, bit for bit ($d_bad differ)" \
  test "$d_nodes:$d_bad" = "24:0"
check "each node's history is 42 rows, not the run from t = 0 ($d_lo to $d_hi rows per node)" \
  test "$d_lo" -ge 42 -a "$d_hi" -le 163
check "no process of the 24-node run is left" none_alive "$TMP/deep/pids"

# 2. an observer that stops reading cannot hold the run back
"$BIN/vsm-reference" "$scn" --out "$TMP/ref" --quiet
"$RS" "$scn" --out "$TMP/stop" --run 57e9 --quiet >"$TMP/stop.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
"$BIN/vsm-monitor" --run 57e9 --trace --timeout 10 >"$TMP/stopped.csv" 2>/dev/null &
mon=$!
BG_PIDS+=("$mon")
for ((i = 0; i < 200; i++)); do
  [[ $(wc -l <"$TMP/stopped.csv") -lt 2 ]] || break
  sleep 0.05
done
check "the trace reader was reading before it was stopped" test "$(wc -l <"$TMP/stopped.csv")" -ge 2
kill -STOP "$mon"
rc=0; wait "$p" || rc=$?
check "with a stopped trace reader the run exits 0 (got $rc)" test "$rc" = 0
check "and equals the in-process solver exactly" \
  "$BIN/vsm-compare" "$TMP/stop/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0
kill -CONT "$mon" 2>/dev/null || true
kill -TERM "$mon" 2>/dev/null || true
wait "$mon" 2>/dev/null || true
check "no process left behind" none_alive "$TMP/stop/pids"
finish
