#!/usr/bin/env bash
# Faults never hang a run, never mix it, and are named: a node killed with -9, the coordinator
# killed, a node stalled with SIGSTOP, a rogue publisher on the same domain (its samples
# dropped, its writers named as foreign endpoints), and a busy machine (the result must stay
# bit-identical under load).
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
scn=$SRC/tests/data/scenarios/short_pi.json
"$BIN/vsm-reference" "$scn" --out "$TMP/ref" --quiet

wait_for_file() { # wait_for_file FILE SECONDS
  local i
  for ((i = 0; i < $2 * 10; i++)); do [[ -s $1 ]] && return 0; sleep 0.1; done
  return 1
}
# mid_run DIR: the launch script wrote its PIDs and the run has recorded steps of every node
# (a fixed 0.5 s after the clock started stood in for that; wait_clock's failure went unseen)
mid_run() { wait_for_file "$1/pids" 30 && wait_rows "$1"; }
# elapsed DIR: wait for the launch script (PID $1), return its status in $rc and the time in $el
wait_run() {
  local t0=$SECONDS
  rc=0
  wait "$1" || rc=$?
  el=$((SECONDS - t0))
}

# 1. a node killed with -9 mid-run
"$RS" "$scn" --out "$TMP/k9" --run 9a --realtime 1 --quiet >"$TMP/k9.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
# mid-run: the run has recorded steps of every node (4 s paced, so it is still running)
check "node kill: the run is under way" mid_run "$TMP/k9"
victim=$(pid_of "$TMP/k9" node-2)
kill -KILL "$victim"
t_kill=$(date +%s.%N)
wait_run "$p"
check "node killed: run_scenario.sh exits non-zero (got $rc)" test "$rc" -ne 0
lim=$(lease_times 1 6 | cut -d. -f1) # the lease, then the exits
check "node killed: everything ended within a few seconds ($el s <= $lim s)" test "$el" -le "$lim"
log=$TMP/k9/logs/coordinator.log
check "the coordinator names the lost node and step: $(grep -o 'node 2 (pid [0-9]*) was lost at step [0-9]*' "$log")" \
  grep -q "node 2 (pid $victim) was lost at step" "$log"
t_abort=$(stat -c %Y.%y "$TMP/k9/summary.json" >/dev/null 2>&1; date -r "$TMP/k9/summary.json" +%s.%N)
within=$(lease_times 1 "${VSM_TIMEOUT_SCALE:-1}") # the lease, then the summary (1 s, both times $VSM_TIMEOUT_SCALE)
check "it noticed within $within s (summary written $(awk -v a="$t_abort" -v b="$t_kill" 'BEGIN{printf "%.2f", a-b}') s after the kill)" \
  awk -v a="$t_abort" -v b="$t_kill" -v w="$within" 'BEGIN { exit !(a - b < w) }'
check "summary status aborted" test "$(jget "$TMP/k9/summary.json" status)" = aborted
check "summary gives the reason" contains "$(jget "$TMP/k9/summary.json" reason)" "node 2"
last=$(jget "$TMP/k9/summary.json" steps)
check "trajectory written up to the last complete step ($last)" test "$(tail -1 "$TMP/k9/trajectory.csv" | cut -d, -f1)" != t
head -n "$(grep -c . "$TMP/k9/trajectory.csv")" "$TMP/ref/trajectory.csv" >"$TMP/ref-prefix.csv"
check "what was written matches the reference up to there" "$BIN/vsm-compare" "$TMP/k9/trajectory.csv" "$TMP/ref-prefix.csv" --tol 0
check "the other nodes exit non-zero" grep -q "exited with status 1" "$TMP/k9.out"
check "no process left behind" none_alive "$TMP/k9/pids"

# 2. the coordinator killed with -9: every node notices and exits non-zero
"$RS" "$scn" --out "$TMP/kc" --run 9b --realtime 1 --quiet >"$TMP/kc.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
check "coordinator kill: the run is under way" mid_run "$TMP/kc"
kill -KILL "$(pid_of "$TMP/kc" coordinator)"
wait_run "$p"
check "coordinator killed: run_scenario.sh exits non-zero (got $rc)" test "$rc" -ne 0
lim=$(lease_times 1 6 | cut -d. -f1) # the lease, then the exits
check "coordinator killed: nodes gave up within a few seconds ($el s <= $lim s)" test "$el" -le "$lim"
for i in 1 2 3; do
  check "node $i says it lost the coordinator" grep -q "lost the coordinator" "$TMP/kc/logs/node-$i.log"
done
check "no process left behind" none_alive "$TMP/kc/pids"

# 2b. the coordinator killed before the clock starts (one node never comes): the configured
# nodes notice its Config writer go, not only a Tick's
"$BIN/vsm-coordinator" "$scn" --out "$TMP/kb" --run 9f --start-timeout 60 --quiet >/dev/null 2>"$TMP/kb.log" &
cp=$!
BG_PIDS+=("$cp")
np=()
for i in 1 2; do
  "$BIN/vsm-node" --id "$i" --run 9f --start-timeout 60 --verbose 2>"$TMP/kb-$i.log" &
  np+=($!)
  BG_PIDS+=($!)
done
configured() { grep -qs "configured for run" "$TMP/kb-1.log" && grep -qs "configured for run" "$TMP/kb-2.log"; }
for ((i = 0; i < 300; i++)); do # both have their Config (the kill must come after it)
  configured && break
  sleep 0.1
done
check "both nodes have their Config" configured
kill -KILL "$cp"
t0=$SECONDS
for i in 0 1; do
  rc=0; wait "${np[$i]}" || rc=$?
  check "coordinator killed before the start: node $((i + 1)) exits 1 (got $rc)" test "$rc" = 1
  check "and says it lost the coordinator: $(tail -n 1 "$TMP/kb-$((i + 1)).log")" grep -q "lost the coordinator" "$TMP/kb-$((i + 1)).log"
done
lim=$(lease_times 1 6 | cut -d. -f1) # the lease, then the exits
check "they noticed within a few seconds ($((SECONDS - t0)) s <= $lim s, not the 60 s start timeout)" test $((SECONDS - t0)) -le "$lim"

# 2c. the coordinator killed while a node that is wired up and ready waits for its first
# grant (a 6-ring without node 6: node 3's two-hop neighbourhood 1, 2, 4, 5 is all there, the
# others wait for 6). Node 3 has deleted its Config reader by then: the Tick writer it has
# matched going away is how it knows.
"$SRC/scenarios/make_network.sh" --topology ring --nodes 6 --steps 100 --out "$TMP/ring6.json" >/dev/null
"$BIN/vsm-coordinator" "$TMP/ring6.json" --out "$TMP/kr" --run 9e --start-timeout 60 --quiet >/dev/null 2>"$TMP/kr.log" &
cp=$!
BG_PIDS+=("$cp")
np=()
for i in 1 2 3 4 5; do
  "$BIN/vsm-node" --id "$i" --run 9e --start-timeout 60 --verbose 2>"$TMP/kr-$i.log" &
  np+=($!)
  BG_PIDS+=($!)
done
check "node 3 is wired up and ready (its neighbourhood is all there)" wait_log "$TMP/kr-3.log" "wired up: ready" 30
check "and nodes 1, 2, 4, 5 are not (they wait for node 6)" \
  bash -c "! grep -qs 'wired up' $TMP/kr-1.log $TMP/kr-2.log $TMP/kr-4.log $TMP/kr-5.log"
kill -KILL "$cp"
t0=$SECONDS
for i in 0 1 2 3 4; do
  rc=0; wait "${np[$i]}" || rc=$?
  check "coordinator killed before the first grant: node $((i + 1)) exits 1 (got $rc)" test "$rc" = 1
  check "and says it lost the coordinator: $(tail -n 1 "$TMP/kr-$((i + 1)).log")" grep -q "lost the coordinator" "$TMP/kr-$((i + 1)).log"
done
lim=$(lease_times 1 6 | cut -d. -f1)
check "they noticed within a few seconds ($((SECONDS - t0)) s <= $lim s, not the 60 s start timeout)" test $((SECONDS - t0)) -le "$lim"

# 3. a node stalled with SIGSTOP: named, nothing waits forever
"$RS" "$scn" --out "$TMP/st" --run 9c --realtime 1 --step-timeout 2 --quiet >"$TMP/st.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
check "node stall: the run is under way" mid_run "$TMP/st"
stalled=$(pid_of "$TMP/st" node-3)
kill -STOP "$stalled"
wait_run "$p"
kill -CONT "$stalled" 2>/dev/null || true
check "stalled node: run_scenario.sh exits non-zero (got $rc)" test "$rc" -ne 0
lim=$((2 + GRACE + 8)) # the step timeout (2 s), the launcher's grace for the stopped node, its SIGTERM (SIGKILL 3 s later), the exits
check "stalled node: the run ended within a few seconds ($el s <= $lim s)" test "$el" -le "$lim"
reason=$(jget "$TMP/st/summary.json" reason)
check "the reason names node 3: $reason" contains "$reason" "3"
check "summary status aborted" test "$(jget "$TMP/st/summary.json" status)" = aborted
check "no process left behind" none_alive "$TMP/st/pids"

# 3b. a node alive but stuck (its DDS lease still renewed): the step timeout names it alone
"$BIN/vsm-coordinator" "$scn" --out "$TMP/stuck" --run 9e --step-timeout 1.5 --quiet >/dev/null 2>"$TMP/stuck.log" &
cp=$!
BG_PIDS+=("$cp")
np=()
for i in 1 2 3; do
  if ((i == 2)); then
    VSM_NODE_STALL_AT=500 "$BIN/vsm-node" --id "$i" --run 9e 2>"$TMP/stuck-$i.log" &
  else
    "$BIN/vsm-node" --id "$i" --run 9e 2>"$TMP/stuck-$i.log" &
  fi
  np+=($!)
  BG_PIDS+=($!)
done
rc=0; wait "$cp" || rc=$?
check "stuck node: the coordinator aborts with exit 1 (got $rc)" test "$rc" = 1
reason=$(jget "$TMP/stuck/summary.json" reason)
check "the step timeout names node 2 and only node 2: $reason" contains "$reason" "within the step timeout (1.5 s): no state from node(s) 2"
for i in 0 2; do
  rc=0; wait "${np[$i]}" || rc=$?
  check "node $((i + 1)) exits 1 on the abort (got $rc)" test "$rc" = 1
done
kill -TERM "${np[1]}" 2>/dev/null || true
rc=0; wait "${np[1]}" || rc=$?
check "the stuck node exits when told to (got $rc)" test "$rc" != 0

# 4. a rogue publisher in the run's partition: dropped, counted, never used
"$RS" "$scn" --out "$TMP/rg" --run 9d --realtime 1 --quiet >"$TMP/rg.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
# once the clock runs (a fixed sleep was too short on a loaded, sanitized build), for 2.5 s of
# the 4 s paced run
check "rogue: the clock runs" wait_clock "$TMP/rg" 30
"$BIN/rogue" -r 9d -d "$VSM_DOMAIN" -t 2.5 -n 2 >"$TMP/rogue.out" 2>&1 &
BG_PIDS+=($!)
wait_run "$p"
check "run with a rogue beside it exits 0 (got $rc)" test "$rc" = 0
check "and is unharmed: identical to the reference" "$BIN/vsm-compare" "$TMP/rg/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0
check "the coordinator counted foreign samples ($(jget "$TMP/rg/summary.json" dropped.foreign))" lt 0 "$(jget "$TMP/rg/summary.json" dropped.foreign)"
check "and invalid ones ($(jget "$TMP/rg/summary.json" dropped.invalid))" lt 0 "$(jget "$TMP/rg/summary.json" dropped.invalid)"
fe=$(jget "$TMP/rg/summary.json" foreign_endpoints)
missing=""
for t in vsm_report vsm_tick vsm_state; do
  contains "$fe" "{\"topic\":\"$t\",\"kind\":\"writer\",\"participant\":\"rogue\"" || missing+=" $t"
done
check "the rogue's writers are named as foreign endpoints (missing:${missing:- none}): $fe" test -z "$missing"
check "(one warning each)" test "$(grep -c 'warning: foreign writer on vsm_.* of participant "rogue"' "$TMP/rg/logs/coordinator.log")" = 3

# 5. determinism under load: a CPU hog on both cores, same bits
hogs=()
for _ in 1 2; do
  (while :; do :; done) &
  hogs+=($!)
  BG_PIDS+=($!)
done
check "run under load exits 0" "$RS" "$scn" --out "$TMP/load" --quiet
kill "${hogs[@]}" 2>/dev/null || true
check "run under load is bit-identical to the reference" cmp "$TMP/load/trajectory.csv" "$TMP/ref/trajectory.csv"
finish
