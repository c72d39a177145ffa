#!/usr/bin/env bash
# Starting the nodes (run_scenario.sh --spawn): forked from one `vsm-node --spawn` process
# (the default: the coordinator too) or one exec each, the run is the same to the last bit, and
# equal to the in-process solver; the forked coordinator alone holds the output lock; the
# spawner's own input errors are named; a spawner killed with -9 takes its nodes and the
# coordinator with it, the launcher says so, and nothing is left behind.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
MK=$SRC/scenarios/make_network.sh

"$MK" --topology ring --nodes 8 --steps 400 --out "$TMP/ring8.json"
"$BIN/vsm-reference" "$TMP/ring8.json" --out "$TMP/ref" --quiet
for mode in fork exec; do
  check "$mode: run_scenario.sh --spawn $mode exits 0" "$RS" "$TMP/ring8.json" --out "$TMP/$mode" --quiet --spawn "$mode"
  check "$mode: equal to the in-process solver exactly" \
    "$BIN/vsm-compare" "$TMP/$mode/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0
  check "$mode: no process left behind" none_alive "$TMP/$mode/pids"
  n=$(grep -c 'steps; max RSS' "$TMP/$mode"/logs/node-*.log | awk -F: '{s += $2} END {print s + 0}')
  check "$mode: every node logged its end (got $n of 8)" test "$n" = 8
done
check "fork: the pids file lists the coordinator, 8 nodes and the spawner" test "$(wc -l <"$TMP/fork/pids")" = 10
check "fork: the spawner forked the coordinator" grep -q '^coordinator [0-9]*$' "$TMP/fork/logs/.spawned"
check "fork: the coordinator wrote its log and the power-sharing table" \
  grep -q "Steady-state power sharing" "$TMP/fork/power_sharing.txt"
check "fork: ... and its log is its own" grep -q "^vsm-coordinator: max RSS" "$TMP/fork/logs/coordinator.log"
check "fork: the spawner says how many processes it forked" grep -q "forking 9 processes" "$TMP/fork/logs/spawner.log"
check "exec: no coordinator from a spawner" test ! -e "$TMP/exec/logs/.spawned"
check "exec: the pids file lists the coordinator and 8 nodes" test "$(wc -l <"$TMP/exec/pids")" = 9
check "fork: one spawner log" test -f "$TMP/fork/logs/spawner.log"
out=$(VSM_SPAWN=exec "$RS" "$TMP/ring8.json" --out "$TMP/env" --quiet 2>&1) && rc=0 || rc=$?
check "VSM_SPAWN=exec sets the default (exit $rc)" test "$rc" = 0
check "VSM_SPAWN=exec: no spawner" test ! -e "$TMP/env/logs/spawner.log"
out=$("$RS" "$TMP/ring8.json" --out "$TMP/dflt" --quiet 2>&1) && rc=0 || rc=$?
check "the default run exits 0 (got $rc)" test "$rc" = 0
check "the default forks the nodes" test -f "$TMP/dflt/logs/spawner.log"

# bad input
out=$("$RS" "$TMP/ring8.json" --out "$TMP/bad" --spawn clone 2>&1) && rc=0 || rc=$?
check "--spawn clone is refused with exit 2 (got $rc)" test "$rc" = 2
check "--spawn clone: the error names the flag" contains "$out" "--spawn must be fork or exec"
mkdir -p "$TMP/st"
# refused SPEC LINE (TAB-separated fields) MESSAGE: the spawner exits 2 and names the problem
refused() {
  local what=$1 line=$2 want=$3 out rc
  printf '%s\n' "$line" >"$TMP/bad.spec"
  out=$("$BIN/vsm-node" --spawn "$TMP/bad.spec" "$TMP/st" 2>&1) && rc=0 || rc=$?
  check "$what: exit 2 (got $rc)" test "$rc" = 2
  check "$what: named" contains "$out" "$want"
}
T=$'\t'
refused "a spec line with a bad id" "x$T-$T$TMP/n.log" "spec line 1: the node id must be a positive integer"
refused "a relay line with a CPU" "relay${T}1$T$TMP/r.log" "spec line 1: the relay takes no CPU"
refused "a node line with a > field" "1$T-$T$TMP/n.log$T>$TMP/o.txt" "spec line 1: only the coordinator's line takes a > field"
refused "a coordinator line without @FILE" "coordinator$T-$T$TMP/c.log" \
  "spec line 1: the coordinator's line needs its arguments (@FILE)"
refused "a coordinator line keeping descriptor 2" "coordinator$T-$T$TMP/c.log$T@$TMP/args$T&2" \
  "spec line 1: a & field must be a descriptor number in [3, 1023]"
refused "a spec line without a log" "1$T-" "spec line 1: want ID<TAB>CPU<TAB>LOG"
refused "a second coordinator line" "coordinator$T-$T$TMP/c.log$T@$TMP/args"$'\n'"coordinator$T-$T$TMP/d.log$T@$TMP/args" \
  "spec line 2: a second coordinator"
refused "a line over 2046 characters" "1$T-$T$TMP/$(printf '%02040d' 0)" "spec line 1 is longer than 2046 characters"
refused "a spec of blank lines" $'\n\n' "names no node"
refused "a bad line after blank lines" $'\n\n'"x$T-$T$TMP/n.log" "spec line 3: the node id must be a positive integer"
# the spec as written without a final newline: read whole (its one node runs; a status is recorded)
printf '1\t-\t%s' "$TMP/nonl.log" >"$TMP/nonl.spec"
rm -rf "$TMP/st3" && mkdir -p "$TMP/st3"
out=$("$BIN/vsm-node" --spawn "$TMP/nonl.spec" "$TMP/st3" --domain "$VSM_DOMAIN" --start-timeout 0.1 2>&1) && rc=0 || rc=$?
check "a spec without a final newline is read whole: node 1 started ($(head -c 120 <<<"$out"))" \
  grep -q "^1 [0-9]" <<<"$out"
check "... and its status recorded" test -n "$(ls "$TMP/st3")"
# a coordinator whose arguments cannot be read: its status is 2, and the spawner says why
printf 'coordinator\t-\t%s\t@%s\n' "$TMP/c.log" "$TMP/no-such-args" >"$TMP/noargsfile.spec"
rm -rf "$TMP/st2" && mkdir -p "$TMP/st2"
out=$("$BIN/vsm-node" --spawn "$TMP/noargsfile.spec" "$TMP/st2" 2>&1) && rc=0 || rc=$?
check "a coordinator without its arguments file: the spawner exits 0 (got $rc)" test "$rc" = 0
check "... the coordinator's status is 2" test "$(cat "$TMP"/st2/* 2>/dev/null)" = 2
check "... and its log says why" grep -q "cannot read the coordinator's arguments $TMP/no-such-args" "$TMP/c.log"
printf '1\t-\t%s\n' "$TMP/n.log" >"$TMP/good.spec"
out=$("$BIN/vsm-node" --spawn "$TMP/good.spec" "$TMP/no-such-dir" 2>&1) && rc=0 || rc=$?
check "a missing status directory: exit 2 (got $rc)" test "$rc" = 2
check "a missing status directory: named" contains "$out" "the status directory $TMP/no-such-dir does not exist"
out=$("$BIN/vsm-node" --spawn "$TMP/none.spec" "$TMP/st" 2>&1) && rc=0 || rc=$?
check "a missing spec file: exit 2 (got $rc)" test "$rc" = 2

# the spawner killed with -9 mid-run: its nodes die with it, the launcher fails and says so
"$MK" --topology ring --nodes 8 --steps 2000000 --out "$TMP/long.json"
"$RS" "$TMP/long.json" --out "$TMP/k" --quiet --spawn fork >"$TMP/k.out" 2>&1 &
rs=$!
BG_PIDS+=("$rs")
check "long run: the clock starts" wait_clock "$TMP/k"
sp=$(pid_of "$TMP/k" spawner)
check "the spawner is in the pids file (pid $sp)" grep -q vsm-node "/proc/${sp:-0}/cmdline"
# each forked node is its own session, as an exec'd node started with setsid is: the scheduler
# groups processes by session here, and nodes sharing one starved a run beside them
sid_of() { awk '{print $6}' "/proc/$1/stat" 2>/dev/null; }
sids=$(awk '$1 ~ /^node-/ { print $2 }' "$TMP/k/pids" | while read -r p; do sid_of "$p"; done | sort -u | wc -l)
check "forked nodes: 8 sessions of their own (got $sids)" test "$sids" = 8
n1=$(pid_of "$TMP/k" node-1)
check "a forked node's session is not its spawner's" test "$(sid_of "$n1")" != "$(sid_of "$sp")"
co=$(pid_of "$TMP/k" coordinator)
ppid_of() { awk '/^PPid:/ { print $2 }' "/proc/$1/status" 2>/dev/null; }
check "the coordinator is the spawner's child" test "$(ppid_of "${co:-0}")" = "$sp"
check "the coordinator's process title names it and the run" \
  bash -c '[[ $(tr "\0" " " <"/proc/$1/cmdline") == "vsm-coordinator run "* ]]' _ "${co:-0}"
check "the coordinator's session is its own" test "$(sid_of "$co")" != "$(sid_of "$sp")"
# the output directory's lock: the coordinator holds it, and no node and not the spawner
holds_lock() {
  local f
  for f in "/proc/$1/fd/"*; do [[ $(readlink "$f" 2>/dev/null) != "$TMP/k/.vsm-run.lock" ]] || return 0; done
  return 1
}
check "the coordinator holds the output lock" holds_lock "$co"
lock_free() { ! holds_lock "$1"; }
check "the spawner does not hold the output lock" lock_free "$sp"
check "no node holds the output lock" lock_free "$n1"
kill -KILL "$sp"
rc=0
wait "$rs" || rc=$?
check "the launcher fails (exit $rc)" test "$rc" = 1
check "the launcher names the spawner" grep -q "spawner (pid $sp) exited with status 137" "$TMP/k.out"
check "spawner killed: no process left behind" none_alive "$TMP/k/pids"

finish
