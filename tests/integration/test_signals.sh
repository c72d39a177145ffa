#!/usr/bin/env bash
# Signals (issue 9): a terminal's Ctrl-C (through a pty made by script(1)) and signals to
# run_scenario.sh's whole process group reach only the script, which decides: the first
# INT/TERM/HUP stops an open-ended run cleanly (exit 0, every output written) and aborts a
# fixed one (exit 128+N), a second aborts. summary.json's reason names the signal and who got
# it (never "node ... was lost"), events.csv never has a step that was not reached, and no
# process is left behind. A signal sent to the coordinator itself names its sender.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
SC=$SRC/tests/data/scenarios/short_pi.json

# events.csv has no step after the last recorded one
events_reached() {
  local last
  last=$(jget "$1/summary.json" steps)
  _num "$last" || return 1
  awk -F, -v last="$last" 'NR > 1 && $1 > last { print "  event after step " last ": " $0; bad = 1 } END { exit bad }' "$1/events.csv"
}
# a run started in its own process group (setsid: the test's child is no group leader, so
# this is the script's PID and its group id)
start_group() {
  local out=$1
  shift
  setsid "$RS" "$SC" --out "$out" --quiet "$@" >"$out.out" 2>&1 &
  RUN_PID=$!
  BG_PIDS+=("$RUN_PID")
}
# wait for the script, at most 30 s (then the EXIT trap stops it)
wait_run() {
  local i
  for ((i = 0; i < 300; i++)); do kill -0 "$1" 2>/dev/null || break; sleep 0.1; done
  kill -0 "$1" 2>/dev/null && { echo "  run_scenario.sh (pid $1) still running after 30 s"; return 124; }
  wait "$1"
}
no_lost() { [[ -s $1/summary.json ]] && ! grep -q "was lost" "$1/summary.json"; } # (no summary: fails)
# on_pty OUT INTS CMD [VAR=VALUE...]: run CMD (sh -c) on a terminal made by script(1), as a user
# would, and type Ctrl-C once the run is under way (recorded rows: the clock runs); INTS=2: a
# second Ctrl-C once run_scenario.sh has handled the first (its note for the coordinator names
# it; two signals sent before the trap runs would be one). Sets rc (script's exit status).
# script(1) reads a FIFO that stays open until script exits: no EOF, so no hang-up, reaches the
# run however long it takes to end (a fixed wait stood in for all three events).
on_pty() {
  local out=$1 ints=$2 cmd=$3 fd spid
  shift 3
  mkdir -p "$out"
  mkfifo "$out.tty"
  exec {fd}<>"$out.tty"
  env "$@" SHELL=/bin/sh timeout 60 script -qec "$cmd" /dev/null <&"$fd" >"$out.out" 2>&1 &
  spid=$!
  BG_PIDS+=("$spid")
  check "$(basename "$out"): the run is under way before the Ctrl-C" wait_rows "$out"
  # PTY_WAIT: "LOG ERE", a further event the first Ctrl-C waits for
  [[ -z ${PTY_WAIT:-} ]] ||
    check "$(basename "$out"): ${PTY_WAIT#* } before the Ctrl-C" wait_log "$out/${PTY_WAIT%% *}" "${PTY_WAIT#* }" 60
  printf '\003' >&"$fd"
  if ((ints == 2)); then
    check "$(basename "$out"): run_scenario.sh handled the first Ctrl-C" wait_log "$out/logs/run_scenario.signal" "SIGINT" 30
    printf '\003' >&"$fd"
  fi
  rc=0; wait "$spid" || rc=$?
  exec {fd}>&-
  rm -f "$out.tty"
}

# 1. a terminal's Ctrl-C, open-ended: a clean stop. script(1) runs its command with $SHELL -c
# (pinned to /bin/sh here); 'exec' makes run_scenario.sh the pty's own process, as under a
# terminal's shell: otherwise a dash in between (SHELL unset or /bin/sh, as on CI) dies of the
# Ctrl-C itself and script(1) reports 130 whatever run_scenario.sh does.
if command -v script >/dev/null; then
  out=$TMP/pty
  on_pty "$out" 1 "exec '$RS' '$SC' --t-end inf --realtime 1 --out '$out' --quiet"
  check "Ctrl-C on a terminal, open-ended: exit 0 (got $rc)" test "$rc" = 0
  [[ $rc == 0 ]] || sed 's/^/  | /' "$TMP/pty.out" # what the script said
  check "status ok (got $(jget "$out/summary.json" status))" test "$(jget "$out/summary.json" status)" = ok
  r=$(jget "$out/summary.json" reason)
  check "the reason names the signal and the script: $r" contains "$r" "SIGINT to run_scenario.sh (pid"
  check "no node was lost" no_lost "$out"
  check "events.csv: the stop is the last step" events_reached "$out"
  check "events.csv has the stop" grep -q ",stop,.*SIGINT to run_scenario.sh" "$out/events.csv"
  check "no process left (pty run)" none_alive "$out/pids"
  # 2. the same with a fixed end: an abort that says why, exit 130
  out=$TMP/pty-fixed
  on_pty "$out" 1 "exec '$RS' '$SC' --t-end 60 --realtime 1 --out '$out' --quiet"
  check "Ctrl-C on a terminal, fixed t_end: exit 130 (got $rc)" test "$rc" = 130
  [[ $rc == 130 ]] || sed 's/^/  | /' "$TMP/pty-fixed.out"
  check "status aborted" test "$(jget "$out/summary.json" status)" = aborted
  r=$(jget "$out/summary.json" reason)
  check "reason: $r" grep -qE '^interrupted: SIGINT to run_scenario.sh \(pid [0-9]+\), forwarded as SIGTERM$' <<<"$r"
  check "no node was lost (fixed)" no_lost "$out"
  check "the nodes name the coordinator's abort" grep -q "the coordinator aborted the run" "$out/logs/node-1.log"
  check "no process left (pty fixed run)" none_alive "$out/pids"
else
  echo "skip: script(1) not installed, no pty test"
fi

# 3. SIGTERM to the whole process group, open-ended: a clean stop
out=$TMP/group-term
start_group "$out" --t-end inf --realtime 1
check "group TERM: the run is under way" wait_rows "$out"
kill -TERM -- "-$RUN_PID" 2>/dev/null || true
rc=0; wait_run "$RUN_PID" || rc=$?
check "SIGTERM to the group, open-ended: exit 0 (got $rc)" test "$rc" = 0
r=$(jget "$out/summary.json" reason)
check "reason: $r" contains "$r" "SIGTERM to run_scenario.sh (pid $RUN_PID), forwarded as SIGTERM"
check "no process left (group TERM)" none_alive "$out/pids"

# 4. Ctrl-C twice on the terminal (an INT to the group that bash would make a background
# script ignore): the second aborts; events.csv has no stop after the last step reached (the
# nodes stall at step 400, so the stop that the first one asks for is never reached)
if command -v script >/dev/null; then
  out=$TMP/pty-int2
  # the first Ctrl-C once node 1 stalled: before, a slow (sanitized) run was still short of
  # step 400 at the first Ctrl-C, and the stop it asked for landed before the stall
  PTY_WAIT="logs/node-1.log stalling at step 400" \
    on_pty "$out" 2 "exec '$RS' '$SC' --t-end inf --out '$out' --quiet" VSM_NODE_STALL_AT=400 VSM_GRACE=1
  check "two Ctrl-Cs: exit 130 (got $rc)" test "$rc" = 130
  check "status aborted (two INTs)" test "$(jget "$out/summary.json" status)" = aborted
  r=$(jget "$out/summary.json" reason)
  check "reason: $r" grep -qE '^interrupted: a second SIGINT to run_scenario.sh \(pid [0-9]+\), forwarded as SIGTERM$' <<<"$r"
  check "no node was lost (two INTs)" no_lost "$out"
  check "events.csv records no step that was not reached" events_reached "$out"
  check "no process left (two INTs)" none_alive "$out/pids"
fi

# 5. SIGHUP to the script alone: handled like SIGTERM, and said so
out=$TMP/hup
start_group "$out" --t-end inf --realtime 1
check "HUP: the run is under way" wait_rows "$out"
kill -HUP "$RUN_PID" 2>/dev/null || true
rc=0; wait_run "$RUN_PID" || rc=$?
check "SIGHUP to the script, open-ended: exit 0 (got $rc)" test "$rc" = 0
check "the script says so" grep -q "SIGHUP: asking the coordinator" "$out.out"
r=$(jget "$out/summary.json" reason)
check "reason: $r" contains "$r" "SIGHUP to run_scenario.sh (pid $RUN_PID)"

# 6. SIGTERM to the coordinator itself (not from its launcher), fixed end: it names the sender
out=$TMP/coord-term
start_group "$out" --t-end 60 --realtime 1
check "coordinator TERM: the run is under way" wait_rows "$out"
coord=$(pid_of "$out" coordinator)
kill -TERM "$coord"
rc=0; wait_run "$RUN_PID" || rc=$?
check "SIGTERM to the coordinator: the run fails (exit 1, got $rc)" test "$rc" = 1
r=$(jget "$out/summary.json" reason)
check "reason: $r" contains "$r" "interrupted: SIGTERM received by vsm-coordinator (pid $coord) from pid $$"
check "no process left (coordinator TERM)" none_alive "$out/pids"
finish
