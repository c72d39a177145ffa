#!/usr/bin/env bash
# The handshake refuses what it must and never waits forever: a node with an id the scenario
# does not have exits 2; a second process claiming a taken id exits 2 and the run goes on
# unharmed; a coordinator whose nodes never arrive names them when the start deadline passes;
# a node with no coordinator gives up after its own deadline.
source "$(dirname "$0")/lib.sh"
scn=$SRC/tests/data/scenarios/short_pi.json
run=5a1

# 1. a coordinator whose nodes never come: start deadline names them all
rc=0
msg=$("$BIN/vsm-coordinator" "$scn" --out "$TMP/lonely" --run 77 --start-timeout 2 --quiet 2>&1) || rc=$?
check "coordinator with no nodes exits 1 (got $rc)" test "$rc" = 1
check "it names the missing nodes: $(tail -1 <<<"$msg")" contains "$msg" "node(s) 1-3 never joined"
check "summary says aborted" test "$(jget "$TMP/lonely/summary.json" status)" = aborted

# 2. a node with no coordinator: bounded wait, says what it waited for
rc=0
msg=$("$BIN/vsm-node" --id 1 --run 99 --start-timeout 1.5 2>&1) || rc=$?
check "node with no coordinator exits 1 (got $rc)" test "$rc" = 1
check "it says what it waited for: $msg" contains "$msg" "configuration for node 1"

# 3. unknown id and duplicate id during a real run
"$BIN/vsm-coordinator" "$scn" --out "$TMP/run" --run "$run" --quiet 2>"$TMP/coord.log" &
coord=$!
BG_PIDS+=("$coord")
"$BIN/vsm-node" --id 1 --run "$run" --verbose 2>"$TMP/n1.log" &
n1=$!
BG_PIDS+=("$n1")
# node 1 holds its id once the coordinator has configured it (a fixed 0.5 s stood in for that)
check "node 1 has joined" wait_log "$TMP/n1.log" "configured for run"
rc=0; msg=$("$BIN/vsm-node" --id 7 --run "$run" --start-timeout 10 2>&1) || rc=$?
check "unknown id 7 exits 2 (got $rc)" test "$rc" = 2
check "it says why: $msg" contains "$msg" "node 7 is not in scenario short-pi (nodes 1, 2, 3)"
rc=0; msg=$("$BIN/vsm-node" --id 1 --run "$run" --start-timeout 10 2>&1) || rc=$?
check "duplicate id 1 exits 2 (got $rc)" test "$rc" = 2
check "it says why: $msg" contains "$msg" "node 1 is already taken by pid $n1"
"$BIN/vsm-node" --id 2 --run "$run" 2>"$TMP/n2.log" &
n2=$!
"$BIN/vsm-node" --id 3 --run "$run" 2>"$TMP/n3.log" &
n3=$!
BG_PIDS+=("$n2" "$n3")
for p in "$coord" "$n1" "$n2" "$n3"; do
  rc=0; wait "$p" || rc=$?
  check "process $p of the run exits 0 (got $rc)" test "$rc" = 0
done
"$BIN/vsm-reference" "$scn" --out "$TMP/ref" --quiet
check "the run is unharmed by the refused processes" "$BIN/vsm-compare" "$TMP/run/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0

# 4. after the first step the coordinator deletes its Config writer (its history is memory
# only): a process claiming a taken id mid-run is still refused, through a writer made again,
# and the nodes go on with the run (they deleted their Config readers before they said ready,
# so the writer's going reaches none of them; node 3 drives its lockstep from the waitset, the
# others from the listener). Paced (10 s) so that the refusal comes well before the end.
run4=5a2
"$BIN/vsm-coordinator" "$scn" --out "$TMP/run4" --run "$run4" --realtime 0.4 --quiet --verbose 2>"$TMP/coord4.log" &
coord=$!
BG_PIDS+=("$coord")
pids=()
for id in 1 2 3; do
  drive=listener
  [[ $id != 3 ]] || drive=waitset
  VSM_NODE_DRIVE=$drive "$BIN/vsm-node" --id "$id" --run "$run4" 2>"$TMP/n4-$id.log" &
  pids+=("$!")
done
BG_PIDS+=("${pids[@]}")
check "the coordinator deletes its Config writer once step 0 is recorded" wait_log "$TMP/coord4.log" "the Config writer and its history deleted"
rc=0; msg=$("$BIN/vsm-node" --id 2 --run "$run4" --start-timeout 10 2>&1) || rc=$?
check "mid-run, duplicate id 2 exits 2 (got $rc)" test "$rc" = 2
check "it says why: $msg" contains "$msg" "node 2 is already taken by pid ${pids[1]}"
check "the coordinator refused it before the run's end" \
  bash -c "grep -q 'refused pid .*: duplicate id 2' '$TMP/coord4.log' && ! grep -q 'steps done' '$TMP/coord4.log'"
for p in "$coord" "${pids[@]}"; do
  rc=0; wait "$p" || rc=$?
  check "process $p of the mid-run case exits 0 (got $rc)" test "$rc" = 0
done
check "the run is unharmed by the refused process" "$BIN/vsm-compare" "$TMP/run4/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0
finish
