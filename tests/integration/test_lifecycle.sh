#!/usr/bin/env bash
# A run's life from outside (issue 20, defects 1-4):
#  1. an output directory in use by a run is refused (exit 2, naming the run, its pid and
#     domain) by run_scenario.sh, vsm-coordinator and vsm-reference before anything in it is
#     touched; a directory whose run has ended is not blocked;
#  2. kill -9 of run_scenario.sh ends its run within the lease: summary.json "aborted", the
#     reason names the launcher, and no process of the run is left;
#  3. a coordinator stalled (SIGSTOP) longer than the lease says so in its reason instead of
#     blaming the node that lost it;
#  4. a failed start says its cause once, lists the missing nodes compactly and keeps
#     summary.json small ("delay": "none" when the run has no delays).
# and its weak points:
#  5. which process is node 2: DIR/pids has "NAME PID" lines (also when DIR held an earlier
#     run), ps shows a forked node as "vsm-node 2 run RUN", each log's first line has its pid;
#  6. vsm-inject: a tiny --dp is a value, a huge --duration is echoed compactly, an open-ended
#     run says so instead of an end at 2.3e15 s, and its summary.json has "t_end": null with
#     "open_ended": true; an event at or after a fixed run's end is refused, naming the last
#     step at which one still acts;
#  7. --stagger 0.0 is 0: no sleep, and the nodes are forked.
# shellcheck disable=SC2016  # bash -c '...' _ ARGS: the checks' own positional parameters
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
PI=$SRC/scenarios/paper_pi.json
NAT=$SRC/scenarios/paper_natural.json

# wait_gone PIDFILE SECONDS: until no process of the pid file is alive
wait_gone() {
  local i
  for ((i = 0; i < $2 * 20; i++)); do
    none_alive "$1" >/dev/null && return 0
    sleep 0.05
  done
  none_alive "$1"
}
# wait_exit PID SECONDS: until PID (a child of this shell) has exited; its status in RC
wait_exit() {
  local i
  for ((i = 0; i < $2 * 20; i++)); do
    if ! kill -0 "$1" 2>/dev/null; then
      RC=0
      wait "$1" || RC=$?
      return 0
    fi
    sleep 0.05
  done
  echo "  pid $1 still running after $2 s"
  return 1
}
# leave nothing behind even when a check failed: the run's processes are ours (by PID)
reap_run() {
  local p=()
  [[ ! -f $1/pids ]] || mapfile -t p < <(run_pids "$1")
  stop_pids "${p[@]}"
}
run_id_of() { sed -n 's/.*run \([0-9a-f]\{8\}\): scenario.*/\1/p' "$1/logs/coordinator.log" | head -n 1; }

# --- 1. one output directory, two runs ---------------------------------------------------
D=$TMP/shared
"$RS" "$PI" --t-end inf --out "$D" --quiet >"$TMP/first.out" 2>&1 &
FIRST=$!
BG_PIDS+=("$FIRST")
check "the first run's clock starts" wait_clock "$D" 60
ino=$(stat -c %i "$D/trajectory.csv")
rid=$(run_id_of "$D")
coord=$(pid_of "$D" coordinator)
rc=0
"$RS" "$NAT" --t-end 1 --out "$D" --quiet >"$TMP/second.out" 2>&1 || rc=$?
msg=$(cat "$TMP/second.out")
check "a second run_scenario.sh with the same --out is refused with exit 2 (got $rc)" test "$rc" = 2
check "its message names the run $rid, the pid and the domain: $msg" \
  bash -c '[[ $1 == *"$2"* && $1 == *"pid"* && $1 == *"domain $3"* ]]' _ "$msg" "$rid" "$VSM_DOMAIN"
check "the first run's trajectory.csv is the same file (not unlinked)" test "$(stat -c %i "$D/trajectory.csv" 2>/dev/null)" = "$ino"
check "the first run's coordinator log is still there" grep -q "paper-pi" "$D/logs/coordinator.log"
rc=0
"$BIN/vsm-coordinator" "$NAT" --out "$D" --domain "$VSM_DOMAIN" --start-timeout 1 >"$TMP/coord.out" 2>&1 || rc=$?
msg=$(cat "$TMP/coord.out")
check "vsm-coordinator --out of a directory in use is refused with exit 2 (got $rc)" test "$rc" = 2
check "and names the run and its pid: $msg" bash -c '[[ $1 == *"$2"* && $1 == *"pid $3"* ]]' _ "$msg" "$rid" "$coord"
rc=0
"$BIN/vsm-reference" "$NAT" --out "$D" --quiet >"$TMP/ref.out" 2>&1 || rc=$?
msg=$(cat "$TMP/ref.out")
check "vsm-reference --out of a directory in use is refused with exit 2 (got $rc)" test "$rc" = 2
check "and names the run: $msg" contains "$msg" "$rid"
check "the first run's trajectory.csv is still the same file" test "$(stat -c %i "$D/trajectory.csv" 2>/dev/null)" = "$ino"
kill -TERM "$FIRST" 2>/dev/null || true
check "the first run ends when asked" wait_exit "$FIRST" 30
check "and succeeds (status $RC)" test "$RC" = 0
check "its summary is paper-pi's" test "$(jget "$D/summary.json" scenario)" = paper-pi
check "its events.csv has paper-pi's stop" grep -q "stop" "$D/events.csv"
reap_run "$D"
rc=0
"$BIN/vsm-reference" "$NAT" --out "$D" --quiet >"$TMP/ref2.out" 2>&1 || rc=$?
check "once the run has ended, the directory is free again (vsm-reference exit $rc)" test "$rc" = 0

# --- 2. kill -9 of the launcher ----------------------------------------------------------
D=$TMP/orphan
"$RS" "$PI" --t-end inf --out "$D" --quiet >"$TMP/orphan.out" 2>&1 &
L=$!
BG_PIDS+=("$L")
check "the run's clock starts" wait_clock "$D" 60
kill -KILL "$L"
wait "$L" 2>/dev/null || true
t0=$SECONDS
check "every process of the run has ended within 10 s of kill -9 of run_scenario.sh" wait_gone "$D/pids" 10
echo "  (gone after about $((SECONDS - t0)) s)"
check "summary.json says aborted" test "$(jget "$D/summary.json" status 2>/dev/null)" = aborted
reason=$(jget "$D/summary.json" reason 2>/dev/null || true)
check "the reason names the launcher: $reason" contains "$reason" "the launcher run_scenario.sh (pid $L) disappeared"
reap_run "$D"

# --- 3. a stalled coordinator ------------------------------------------------------------
D=$TMP/stall
"$RS" "$PI" --t-end inf --out "$D" --quiet >"$TMP/stall.out" 2>&1 &
L=$!
BG_PIDS+=("$L")
check "the run's clock starts" wait_clock "$D" 60
coord=$(pid_of "$D" coordinator)
kill -STOP "$coord"
sleep "$(lease_times 2)" # the stall itself: two leases (1.5 s each, times $VSM_TIMEOUT_SCALE)
kill -CONT "$coord"
check "the run ends after the stall" wait_exit "$L" 30
check "and fails (status $RC)" test "$RC" = 1
reason=$(jget "$D/summary.json" reason 2>/dev/null || true)
check "the reason says the coordinator was stalled: $reason" contains "$reason" "the coordinator was stalled for"
check "and does not start by blaming a node" bash -c '[[ $1 != node* ]]' _ "$reason"
reap_run "$D"

# --- 4. a failed start -------------------------------------------------------------------
# the coordinator alone, for 118 all-to-all nodes none of which comes
S=$TMP/a2a118.json
{
  printf '{"name": "a2a118", "dt": 0.001, "t_end": 0.01, "output_interval": 0.01, "controller": "none",\n "nodes": ['
  for ((i = 1; i <= 118; i++)); do printf '%s{"id": %d, "M": 2, "D": 3, "P": 0}' "$([[ $i == 1 ]] || echo ,)" "$i"; done
  printf '],\n "coupling": {"all_to_all": 1.0}}\n'
} >"$S"
D=$TMP/nostart
rc=0
"$BIN/vsm-coordinator" "$S" --out "$D" --domain "$VSM_DOMAIN" --start-timeout 1 --quiet >"$TMP/nostart.out" 2>&1 || rc=$?
check "a start with no node fails (exit $rc)" test "$rc" = 1
reason=$(jget "$D/summary.json" reason 2>/dev/null || true)
check "the reason lists the missing nodes compactly: $reason" \
  bash -c '[[ $1 == *"node(s) 1-118 "* && $1 == *"never joined"* && ${#1} -lt 200 ]]' _ "$reason"
size=$(stat -c %s "$D/summary.json" 2>/dev/null || echo 0)
check "summary.json stays small (${size} bytes < 64 kB)" lt "$size" 65536
check "its delay block says none" test "$(jget "$D/summary.json" delay 2>/dev/null)" = none
# through run_scenario.sh: 30 nodes that all fail at once (a stand-in vsm-node), then the
# coordinator's start deadline: the cause once, the nodes in one line
FB=$TMP/fakebin
mkdir -p "$FB"
ln -s "$BIN/vsm-coordinator" "$FB/vsm-coordinator"
ln -s "$BIN/vsm-relay" "$FB/vsm-relay"
ln -s "$BIN/vsm-ports" "$FB/vsm-ports"
printf '#!/bin/sh\necho "vsm-node: starting $*"\necho "vsm-node: error: a stand-in node that fails"\nexit 1\n' >"$FB/vsm-node"
chmod +x "$FB/vsm-node"
S30=$TMP/a2a30.json
{
  printf '{"name": "a2a30", "dt": 0.001, "t_end": 0.01, "output_interval": 0.01, "controller": "none",\n "nodes": ['
  for ((i = 1; i <= 30; i++)); do printf '%s{"id": %d, "M": 2, "D": 3, "P": 0}' "$([[ $i == 1 ]] || echo ,)" "$i"; done
  printf '],\n "coupling": {"all_to_all": 1.0}}\n'
} >"$S30"
D=$TMP/failstart
rc=0
VSM_GRACE=10 "$RS" "$S30" --build "$FB" --spawn exec --start-timeout 2 --out "$D" --quiet >"$TMP/failstart.out" 2>&1 || rc=$?
out=$(cat "$TMP/failstart.out")
check "a start whose nodes all fail fails (exit $rc)" test "$rc" = 1
check "the launcher's report is short ($(wc -l <"$TMP/failstart.out") lines <= 12)" test "$(wc -l <"$TMP/failstart.out")" -le 12
check "it says the cause once" test "$(grep -c "never joined" "$TMP/failstart.out")" = 1
check "it lists the nodes (and the relay) in one line: relay, node-1..node-30 (31 processes) exited with status 1" \
  contains "$out" "relay, node-1..node-30 (31 processes) exited with status 1: see"
reap_run "$D"

# --- 5. which process is which -----------------------------------------------------------
D=$TMP/who
rc=0
"$RS" "$PI" --t-end 0.05 --out "$D" --quiet >"$TMP/who0.out" 2>&1 || rc=$?
check "a first run into the directory (exit $rc)" test "$rc" = 0
# a second one into the same directory, open-ended: its pids must be its own, not the first's
rid=0000a7c5
"$RS" "$PI" --t-end inf --realtime 1 --run "$rid" --out "$D" --quiet >"$TMP/who.out" 2>&1 &
L=$!
BG_PIDS+=("$L")
# the first run's log and pids are there until the second run's launcher removes them: wait
# for the second coordinator's first line, then its clock, and the pids it writes
check "the second run's coordinator starts" wait_log "$D/logs/coordinator.log" "^vsm-coordinator: pid [0-9]+: run $rid" 60
check "the open-ended run's clock starts" wait_clock "$D" 60
check "its pids file is written" wait_log "$D/pids" "^spawner " 30
check "pids has NAME PID lines: $(tr '\n' ';' <"$D/pids")" \
  bash -c '[[ $(awk '\''{ print $1 }'\'' "$1" | sort | tr "\n" " ") == "coordinator node-1 node-2 node-3 spawner " ]] &&
    ! grep -qvE "^(coordinator|relay|spawner|node-[0-9]+) [0-9]+$" "$1"' _ "$D/pids"
n2=$(pid_of "$D" node-2)
check "ps shows node 2 (pid $n2) as vsm-node 2 run $rid" test "$(ps -o args= -p "${n2:-0}" 2>/dev/null)" = "vsm-node 2 run $rid"
check "and its comm is vsm-node 2" test "$(ps -o comm= -p "${n2:-0}" 2>/dev/null)" = "vsm-node 2"
check "node-2.log's first line has its pid: $(head -n 1 "$D/logs/node-2.log")" \
  contains "$(head -n 1 "$D/logs/node-2.log")" "pid $n2:"
for who in coordinator spawner; do
  wp=$(pid_of "$D" "$who")
  check "$who.log's first line has its pid $wp: $(head -n 1 "$D/logs/$who.log")" \
    contains "$(head -n 1 "$D/logs/$who.log")" "pid $wp:"
done

# --- 6. vsm-inject on the open-ended run ---------------------------------------------------
rc=0; msg=$("$BIN/vsm-inject" --run "$rid" --node 1 --dp 1e-310 2>&1) || rc=$?
check "--dp 1e-310 is a value (exit $rc): $msg" test "$rc" = 0
rc=0; msg=$("$BIN/vsm-inject" --run "$rid" --node 1 --dp 0.1 --duration 1e300 2>&1) || rc=$?
check "--duration 1e300 is echoed compactly (exit $rc, ${#msg} chars): $msg" \
  bash -c '[[ $2 == 0 && ${#1} -lt 200 && $1 == *"pulse of 1e+300 s"* ]]' _ "$msg" "$rc"
rc=0; msg=$("$BIN/vsm-inject" --run "$rid" --node 1 --dp 0.1 --at 1e300 2>&1) || rc=$?
check "--at 1e300 is refused (exit $rc) saying the run is open-ended: $msg" \
  bash -c '[[ $2 == 1 && $1 == *"open-ended"* && $1 != *2305843009213694* ]]' _ "$msg" "$rc"
rc=0; msg=$("$BIN/vsm-inject" --run "$rid" --node 1 --dp 0.1 --in 1e300 2>&1) || rc=$?
check "--in 1e300 likewise (exit $rc): $msg" \
  bash -c '[[ $2 == 1 && $1 == *"open-ended"* && $1 != *2305843009213694* ]]' _ "$msg" "$rc"
"$BIN/vsm-inject" --run "$rid" --stop >/dev/null 2>&1 || true
check "the open-ended run ends when stopped" wait_exit "$L" 30
check "and succeeds (status $RC)" test "$RC" = 0
check "summary.json: t_end is null" test "$(jget "$D/summary.json" t_end)" = null
check "summary.json: open_ended is true" test "$(jget "$D/summary.json" open_ended)" = true
check "the metrics still read it" "$BIN/vsm-metrics" "$D" --t0 0 >/dev/null
reap_run "$D"
# a fixed run: an event at its end or later acts on nothing and is refused
D=$TMP/fixed
"$RS" "$PI" --t-end 30 --realtime 1 --out "$D" --quiet >"$TMP/fixed.out" 2>&1 &
L=$!
BG_PIDS+=("$L")
check "the fixed run's clock starts" wait_clock "$D" 60
rid=$(run_id_of "$D")
for at in 30 31; do
  rc=0; msg=$("$BIN/vsm-inject" --run "$rid" --node 1 --dp 0.5 --at "$at" 2>&1) || rc=$?
  check "--dp --at $at (t_end 30) is refused (exit $rc), naming the last step that acts: $msg" \
    bash -c '[[ $2 == 1 && $1 == *"acts on nothing"* && $1 == *"starts at t = 29.999 s (step 29999)"* ]]' _ "$msg" "$rc"
done
rc=0; msg=$("$BIN/vsm-inject" --run "$rid" --omega-ref 0.05 --at 30 2>&1) || rc=$?
check "--omega-ref --at 30 is refused too (exit $rc): $msg" \
  bash -c '[[ $2 == 1 && $1 == *"acts on nothing"* ]]' _ "$msg" "$rc"
rc=0; msg=$("$BIN/vsm-inject" --run "$rid" --node 1 --dp 0.5 --at 29.999 2>&1) || rc=$?
check "--at 29.999, the last step, is applied (exit $rc): $msg" test "$rc" = 0
"$BIN/vsm-inject" --run "$rid" --stop >/dev/null 2>&1 || true
check "the fixed run ends when stopped" wait_exit "$L" 30
check "events.csv holds no event at step 30000" bash -c '! grep -q "^30000," "$1"' _ "$D/events.csv"
reap_run "$D"

# --- 7. --stagger 0.0 ---------------------------------------------------------------------
D=$TMP/stagger
rc=0
"$RS" "$PI" --t-end 0.05 --stagger 0.0 --out "$D" --quiet >"$TMP/stagger.out" 2>&1 || rc=$?
check "--stagger 0.0 runs (exit $rc)" test "$rc" = 0
check "and forks the nodes, as --stagger 0 does (a spawner in pids)" grep -q "^spawner " "$D/pids"
reap_run "$D"
finish
