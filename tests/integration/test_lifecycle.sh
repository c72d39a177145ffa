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
  [[ ! -f $1/pids ]] || mapfile -t p <"$1/pids"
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
coord=$(head -n 1 "$D/pids")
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
coord=$(head -n 1 "$D/pids")
kill -STOP "$coord"
sleep 3 # the stall itself: longer than the 1.5 s lease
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
finish
