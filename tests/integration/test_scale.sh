#!/usr/bin/env bash
# Scale (issue 8): a 64-node ring starts through the real launch script and equals the
# in-process solver bit for bit; more nodes than the shipped configuration holds are refused
# before anything starts; a node killed with -9 or stopped with SIGSTOP in a 64-node run is
# named, the coordinator killed with -9 is noticed by all 64 nodes, and nothing is left behind; and the lockstep that runs in Cyclone's receive thread
# never deadlocks when a peer stalls and its writes back up (a delayed run with look-ahead, one
# node stopped and resumed), and gives the same result as the main-thread (waitset) design.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
MK=$SRC/scenarios/make_network.sh

# 1. 64 nodes, 100 steps: starts, and is bit-identical to vsm-reference
"$MK" --topology ring --nodes 64 --steps 100 --out "$TMP/ring64.json"
check "ring64: run_scenario.sh exits 0" "$RS" "$TMP/ring64.json" --out "$TMP/r64" --quiet
"$BIN/vsm-reference" "$TMP/ring64.json" --out "$TMP/ref64" --quiet
check "ring64: DDS equals the in-process solver exactly" \
  "$BIN/vsm-compare" "$TMP/r64/trajectory.csv" "$TMP/ref64/trajectory.csv" --tol 0
n=$(find "$TMP/r64/logs" -name 'node-*.log' | wc -l)
check "ring64: 64 node processes ran (got $n)" test "$n" = 64
su=$(jget "$TMP/r64/summary.json" startup_seconds)
check "ring64: summary.json has startup_seconds ($su)" lt 0 "$su"
check "ring64: the coordinator prints the start-up time" grep -q "the clock starts .* s after launch" "$TMP/r64/logs/coordinator.log"
check "ring64: no process left behind" none_alive "$TMP/r64/pids"

# 2. more nodes than participant indices: refused before anything starts
"$MK" --topology ring --nodes 119 --steps 10 --out "$TMP/ring119.json"
rc=0
msg=$("$RS" "$TMP/ring119.json" --out "$TMP/r119" --quiet 2>&1) || rc=$?
check "119 nodes: refused with exit 2 (got $rc)" test "$rc" = 2
check "119 nodes: the message names the limit and how to raise it: $msg" \
  bash -c 'grep -q "at most 118" <<<"$1" && grep -q "CYCLONEDDS_URI" <<<"$1"' _ "$msg"
check "119 nodes: nothing was started" test ! -e "$TMP/r119/pids"
rc=0
"$BIN/vsm-coordinator" "$TMP/ring119.json" --out "$TMP/c119" >/dev/null 2>&1 || rc=$?
check "119 nodes: vsm-coordinator alone refuses too (exit 2, got $rc)" test "$rc" = 2

# 3. a node killed with -9 in a 64-node run (paced, so it is still running)
"$MK" --topology ring --nodes 64 --steps 600 --dt 0.01 --out "$TMP/ring64k.json"
"$RS" "$TMP/ring64k.json" --out "$TMP/k64" --realtime 1 --quiet >"$TMP/k64.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
wait_clock "$TMP/k64" 60
sleep 1
victim=$(sed -n 11p "$TMP/k64/pids") # node 10
kill -KILL "$victim"
rc=0
wait "$p" || rc=$?
check "ring64, node 10 killed: run_scenario.sh exits non-zero (got $rc)" test "$rc" -ne 0
check "ring64, node 10 killed: the coordinator names it" \
  grep -q "node 10 (pid $victim) was lost" "$TMP/k64/logs/coordinator.log"
check "ring64, node 10 killed: summary status aborted" test "$(jget "$TMP/k64/summary.json" status)" = aborted
check "ring64, node 10 killed: its neighbours stop with a reason" \
  grep -qE "lost neighbour node 10|node 10 .* was lost" "$TMP/k64/logs/node-9.log"
check "ring64, node 10 killed: no process left behind" none_alive "$TMP/k64/pids"

# 3b. a node stopped with SIGSTOP in a 64-node run: named (its lease expires), nothing hangs
"$RS" "$TMP/ring64k.json" --out "$TMP/s64" --realtime 1 --quiet >"$TMP/s64.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
wait_clock "$TMP/s64" 60
sleep 1
stopped=$(sed -n 21p "$TMP/s64/pids") # node 20
kill -STOP "$stopped"
rc=0
wait "$p" || rc=$?
kill -CONT "$stopped" 2>/dev/null || true
check "ring64, node 20 stopped: run_scenario.sh exits non-zero (got $rc)" test "$rc" -ne 0
check "ring64, node 20 stopped: the coordinator names it: $(jget "$TMP/s64/summary.json" reason)" \
  contains "$(jget "$TMP/s64/summary.json" reason)" "node 20"
check "ring64, node 20 stopped: no process left behind" none_alive "$TMP/s64/pids"

# 3c. the coordinator killed with -9 in a 64-node run: every node notices and exits non-zero
"$RS" "$TMP/ring64k.json" --out "$TMP/c64" --realtime 1 --quiet >"$TMP/c64.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
wait_clock "$TMP/c64" 60
sleep 1
kill -KILL "$(sed -n 1p "$TMP/c64/pids")"
t0=$SECONDS
rc=0
wait "$p" || rc=$?
el=$((SECONDS - t0))
check "ring64, coordinator killed: run_scenario.sh exits non-zero (got $rc)" test "$rc" -ne 0
# the nodes notice within their lease (1.5 s); the bound is for 64 processes' exits on 2 cores,
# times $VSM_TIMEOUT_SCALE (a sanitized build's exits take seconds under load)
lim=$(awk -v s="${VSM_TIMEOUT_SCALE:-1}" 'BEGIN { printf "%d", 10 * s }')
check "ring64, coordinator killed: the run ended within $lim s ($el s)" test "$el" -le "$lim"
lost=$(grep -l "lost the coordinator" "$TMP"/c64/logs/node-*.log | wc -l)
check "ring64, coordinator killed: every node says it lost the coordinator ($lost of 64)" test "$lost" = 64
check "ring64, coordinator killed: no process left behind" none_alive "$TMP/c64/pids"

# 4. receive-thread lockstep under back-pressure: with a 0.2 s coupling delay every node runs up
#    to 200 steps ahead of its neighbours; node 2 is stopped for 0.7 s (its readers stop
#    acknowledging, the others' writes back up) and resumed. The run must complete, equal to the
#    reference and to the waitset-driven run.
"$BIN/vsm-scenario" "$SRC/tests/data/scenarios/short_pi.json" --set name='"lookahead"' \
  --set delay.coupling=0.2 --set t_end=4 --out "$TMP/look.json"
"$BIN/vsm-reference" "$TMP/look.json" --out "$TMP/ref-look" --quiet
"$RS" "$TMP/look.json" --out "$TMP/look" --realtime 2 --quiet >"$TMP/look.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
wait_clock "$TMP/look" 30
sleep 0.5
stalled=$(sed -n 3p "$TMP/look/pids") # node 2
kill -STOP "$stalled"
sleep 0.7
kill -CONT "$stalled"
rc=0
wait "$p" || rc=$?
check "stalled and resumed peer: the run completes (exit 0, got $rc)" test "$rc" = 0
check "stalled and resumed peer: equal to the reference" \
  "$BIN/vsm-compare" "$TMP/look/trajectory.csv" "$TMP/ref-look/trajectory.csv" --tol 0
check "stalled and resumed peer: no process left behind" none_alive "$TMP/look/pids"
check "waitset-driven nodes: exit 0" env VSM_NODE_DRIVE=waitset "$RS" "$TMP/look.json" --out "$TMP/look-ws" --quiet
check "waitset-driven nodes: identical trajectory" cmp "$TMP/look-ws/trajectory.csv" "$TMP/look/trajectory.csv"
finish
