#!/usr/bin/env bash
# Scale (issue 8): a 64-node ring and a 118-node ring (the shipped configuration's largest)
# start through the real launch script and equal the in-process solver bit for bit; more
# nodes than the shipped configuration holds are refused before anything starts; a node
# killed with -9 or stopped with SIGSTOP in a 64-node run is named, the coordinator killed
# with -9 is noticed by all 64 nodes, and nothing is left behind; and the lockstep that runs
# in Cyclone's receive thread never deadlocks when a peer stalls and its writes back up (a
# delayed run with look-ahead, one node stopped and resumed), and gives the same result as
# the main-thread (waitset) design. It runs alone under ctest (RUN_SERIAL).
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

# 1b. CPU placement: with two or more CPUs each node is pinned to the CPU of its block of the
#     ring (core/vsm_place.h): arcs, one per CPU (blocks of at least 2 nodes), so only the arcs'
#     ends talk across CPUs. Which CPU a block gets rotates with the run id; what must hold is
#     that a block is one CPU, blocks are different CPUs, and each is one this test may use.
mapfile -t allowed < <(awk '/^Cpus_allowed_list:/ {print $2}' /proc/self/status | tr , '\n' |
  awk -F- '{for (c = $1; c <= ($2 == "" ? $1 : $2); c++) print c}')
declare -A want_slot=() got_cpu=() slot_cpu=() cpu_slot=()
if ((${#allowed[@]} >= 2)); then
  while read -r id pos slot rest; do want_slot[$id]=$slot; done \
    < <("$BIN/vsm-coordinator" --dds-layout "$TMP/ring64.json" --cpus "${#allowed[@]}")
  bad="" cross=0
  for ((i = 1; i <= 64; i++)); do
    got=$(sed -n "s/^node-$i: pinned to CPU \([0-9]*\)\$/\1/p" "$TMP/r64/logs/node-$i.log")
    got_cpu[$i]=$got
    sl=${want_slot[$i]}
    # (a membership test, not `printf | grep -q`: under pipefail grep's early exit can SIGPIPE
    # printf and fail the pipeline, which once reported a node on an allowed CPU as wrong)
    if [[ -z $got || " ${allowed[*]} " != *" $got "* ]]; then
      bad+=" node $i on '$got'"
    elif [[ -n ${slot_cpu[$sl]:-} && ${slot_cpu[$sl]} != "$got" ]]; then
      bad+=" block $sl on CPUs ${slot_cpu[$sl]} and $got"
    elif [[ -n ${cpu_slot[$got]:-} && ${cpu_slot[$got]} != "$sl" ]]; then
      bad+=" CPU $got holds blocks ${cpu_slot[$got]} and $sl"
    fi
    slot_cpu[$sl]=$got cpu_slot[$got]=$sl
  done
  for ((i = 1; i <= 64; i++)); do
    j=$((i % 64 + 1))
    [[ ${want_slot[$i]} == "${want_slot[$j]}" ]] || cross=$((cross + 1))
  done
  blocks=${#slot_cpu[@]}
  check "ring64: every node ran pinned, one allowed CPU per block of the layout (${bad:-none wrong})" test -z "$bad"
  check "ring64: $blocks blocks (2..${#allowed[@]}, >= 2 nodes each)" \
    test "$blocks" -ge 2 -a "$blocks" -le "${#allowed[@]}" -a "$blocks" -le 32
  check "ring64: the blocks are arcs: $blocks ring edges cross blocks (got $cross)" test "$cross" = "$blocks"
else
  echo "ring64: only one CPU allowed here (${allowed[*]}): no placement to check"
fi
"$MK" --topology ring --nodes 8 --steps 40 --out "$TMP/ring8.json"
check "ring8, --pin off: runs" "$RS" "$TMP/ring8.json" --out "$TMP/p8off" --quiet --pin off
check "ring8, --pin off: no node pinned (8 logs, none says so)" bash -c \
  '[[ $(ls "$1"/logs/node-*.log | wc -l) == 8 ]] && ! grep -l "pinned to CPU" "$1"/logs/node-*.log' _ "$TMP/p8off"
check "ring8, one CPU (taskset -c ${allowed[0]}): runs" taskset -c "${allowed[0]}" "$RS" "$TMP/ring8.json" --out "$TMP/p8one" --quiet
check "ring8, one CPU: nothing to place, no node pinned (8 logs, none says so)" bash -c \
  '[[ $(ls "$1"/logs/node-*.log | wc -l) == 8 ]] && ! grep -l "pinned to CPU" "$1"/logs/node-*.log' _ "$TMP/p8one"
"$BIN/vsm-reference" "$TMP/ring8.json" --out "$TMP/ref8" --quiet
check "ring8, unpinned: equals the in-process solver exactly" \
  "$BIN/vsm-compare" "$TMP/p8off/trajectory.csv" "$TMP/ref8/trajectory.csv" --tol 0
rc=0
msg=$("$RS" "$TMP/ring8.json" --out "$TMP/p8bad" --quiet --pin yes 2>&1) || rc=$?
check "--pin yes: refused with exit 2 naming --pin (got $rc: $msg)" \
  bash -c '[[ $1 == 2 ]] && grep -q -- "--pin must be on or off" <<<"$2"' _ "$rc" "$msg"
rc=0
msg=$(VSM_PIN=1 "$RS" "$TMP/ring8.json" --out "$TMP/p8bad" --quiet 2>&1) || rc=$?
check "VSM_PIN=1: refused with exit 2 naming VSM_PIN (got $rc: $msg)" \
  bash -c '[[ $1 == 2 ]] && grep -q "VSM_PIN" <<<"$2"' _ "$rc" "$msg"
rc=0
msg=$("$BIN/vsm-node" --id 1 --cpu 1000 2>&1) || rc=$?
check "vsm-node --cpu 1000: exit 2 naming --cpu and the CPUs it may use (got $rc: $msg)" \
  bash -c '[[ $1 == 2 ]] && grep -q -- "--cpu 1000: cannot run on CPU 1000" <<<"$2"' _ "$rc" "$msg"
rc=0
msg=$(VSM_DDS_HEARTBEAT_MS=5 "$RS" "$TMP/ring8.json" --out "$TMP/hbbad" --quiet 2>&1) || rc=$?
check "VSM_DDS_HEARTBEAT_MS=5: refused with exit 2 naming it (got $rc: $msg)" \
  bash -c '[[ $1 == 2 ]] && grep -q "VSM_DDS_HEARTBEAT_MS must be an integer number of ms in \[20, 10000\]" <<<"$2"' _ "$rc" "$msg"
rc=0
msg=$(VSM_DDS_HEARTBEAT_MS=2s "$BIN/vsm-node" --id 1 --run 1 --domain "$VSM_DOMAIN" 2>&1) || rc=$?
check "vsm-node with VSM_DDS_HEARTBEAT_MS=2s: fails at once naming it (got $rc: $msg)" \
  bash -c '[[ $1 != 0 ]] && grep -q "VSM_DDS_HEARTBEAT_MS must be an integer" <<<"$2"' _ "$rc" "$msg"
# VSM_DDS_HEARTBEAT_MS reaches Cyclone's configuration (its trace lists the settings)
VSM_DDS_TRACE=$TMP/hb.trace VSM_DDS_HEARTBEAT_MS=1500 "$BIN/vsm-node" --id 1 --run 1 \
  --domain "$VSM_DOMAIN" --start-timeout 1 >/dev/null 2>&1 || true
check "VSM_DDS_HEARTBEAT_MS=1500: Cyclone's heartbeat interval is 1500 ms" \
  grep -q "Internal/HeartbeatInterval/#text: 1500 ms" "$TMP/hb.trace"
# the relay's writers keep a 100 kB history limit (vsm_bus_writer_limit), a node's Cyclone's 30 kB
VSM_DDS_TRACE=$TMP/relay.trace "$BIN/vsm-relay" --run 1 --domain "$VSM_DOMAIN" --start-timeout 1 >/dev/null 2>&1 || true
check "the relay's writer history limit is 100 kB" grep -q "Internal/Watermarks/WhcHighInit/#text: 100 KiB" "$TMP/relay.trace"
check "a node's is Cyclone's 30 kB" grep -q "Internal/Watermarks/WhcHighInit/#text: 30 KiB" "$TMP/hb.trace"
# and its receive buffers are smaller (vsm_bus_receive_buffers), a node's the shipped file's
check "the relay's receive buffers are 140 kB" grep -q "Sizing/ReceiveBufferSize/#text: 140 KiB" "$TMP/relay.trace"
check "the relay takes a datagram in at most 66 kB" grep -q "Sizing/ReceiveBufferChunkSize/#text: 66 KiB" "$TMP/relay.trace"
check "a node's receive buffers are 256 kB, its chunk Cyclone's 128 kB" \
  bash -c 'grep -q "Sizing/ReceiveBufferSize/#text: 256 KiB" "$1" && grep -q "Sizing/ReceiveBufferChunkSize/#text: 128 KiB" "$1"' _ "$TMP/hb.trace"
rc=0
msg=$("$BIN/vsm-coordinator" --check "$TMP/ring8.json" --cpus 2 2>&1) || rc=$?
check "vsm-coordinator --cpus without --dds-layout: exit 2 (got $rc: $msg)" \
  bash -c '[[ $1 == 2 ]] && grep -q -- "--cpus only goes with --dds-layout" <<<"$2"' _ "$rc" "$msg"

# 1c. the shipped configuration's largest run, 118 nodes (README's limit): starts and equals
#     the reference. Not in a slowed (sanitized) build: 118 sanitized processes are several GB
#     and a long start-up for what the plain pass already shows. The ring runs 200 steps:
#     beyond 64 nodes the coordinator grants 68 steps ahead, not 128 (coord_window), so its
#     rows' ring (72 steps) wraps twice
if [[ ${VSM_TIMEOUT_SCALE:-1} == 1 ]]; then
  "$MK" --topology ring --nodes 118 --steps 200 --out "$TMP/ring118.json"
  check "ring118: run_scenario.sh exits 0" "$RS" "$TMP/ring118.json" --out "$TMP/r118" --quiet
  "$BIN/vsm-reference" "$TMP/ring118.json" --out "$TMP/ref118" --quiet
  check "ring118: DDS equals the in-process solver exactly" \
    "$BIN/vsm-compare" "$TMP/r118/trajectory.csv" "$TMP/ref118/trajectory.csv" --tol 0
  check "ring118: no process left behind" none_alive "$TMP/r118/pids"
  # and the densest run a domain holds: 118 nodes all-to-all, through the relay (120 indices:
  # the coordinator, 118 nodes and the relay; it never started before the relay)
  "$MK" --topology all --nodes 118 --steps 50 --out "$TMP/all118.json"
  check "all118: run_scenario.sh exits 0" "$RS" "$TMP/all118.json" --out "$TMP/a118" --quiet
  check "all118: through the relay" test "$(jget "$TMP/a118/summary.json" exchange)" = "one-round, relay"
  # bridged (80 nodes or more) and split (100 or more): each relay process discovers 59 nodes
  check "all118: the relay in two processes, 59 nodes each (--relay-split auto)" \
    grep -Eq "split: this relay discovers 59 nodes, its second half \(pid [0-9]+\) the other 59" "$TMP/a118/logs/relay.log"
  half118=$(sed -n 's/.*its second half (pid \([0-9]*\)).*/\1/p' "$TMP/a118/logs/relay.log" | head -n 1)
  check "all118: the relay's second half is gone" bash -c '[[ -n $1 ]] && ! kill -0 "$1" 2>/dev/null' _ "$half118"
  "$BIN/vsm-reference" "$TMP/all118.json" --out "$TMP/refa118" --quiet
  check "all118: DDS equals the in-process solver exactly" \
    "$BIN/vsm-compare" "$TMP/a118/trajectory.csv" "$TMP/refa118/trajectory.csv" --tol 0
  check "all118: no process left behind" none_alive "$TMP/a118/pids"
else
  echo "ring118, all118: skipped with VSM_TIMEOUT_SCALE=$VSM_TIMEOUT_SCALE (the plain build's pass runs them)"
fi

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
# 30 s paced: each fault ends its run within seconds, and a machine slow enough (a sanitized
# build beside other tests) that the fault comes late must not see the run end first
"$MK" --topology ring --nodes 64 --steps 3000 --dt 0.01 --out "$TMP/ring64k.json"
"$RS" "$TMP/ring64k.json" --out "$TMP/k64" --realtime 1 --quiet >"$TMP/k64.out" 2>&1 &
p=$!
BG_PIDS+=("$p")
# mid-run: every node has stepped (a fixed 1 s after an unchecked wait for the clock stood in
# for that; on a loaded machine 64 nodes may not have finished a step by then)
check "ring64, node kill: the run is under way" wait_rows "$TMP/k64"
victim=$(pid_of "$TMP/k64" node-10)
if ((${#allowed[@]} >= 2)); then # the live process, all its threads, on its block's CPU
  n20=$(pid_of "$TMP/k64" node-20)
  aff=$(awk '/^Cpus_allowed_list:/ {print $2}' /proc/"$n20"/task/*/status 2>/dev/null | sort -u | tr '\n' ' ') || true
  c20=$(sed -n 's/^node-20: pinned to CPU \([0-9]*\)$/\1/p' "$TMP/k64/logs/node-20.log")
  check "ring64: node 20's threads all run on the CPU its log names (${c20:-none}; got $aff)" \
    test -n "$c20" -a "$aff" = "$c20 "
fi
kill -KILL "$victim" || fail "ring64: node 10 had ended before it was killed: $(tail -n 2 "$TMP/k64/logs/node-10.log")"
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
check "ring64, node stop: the run is under way" wait_rows "$TMP/s64"
stopped=$(pid_of "$TMP/s64" node-20)
kill -STOP "$stopped" || fail "ring64: node 20 had ended before it was stopped: $(tail -n 2 "$TMP/s64/logs/node-20.log")"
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
check "ring64, coordinator kill: the run is under way" wait_rows "$TMP/c64"
kill -KILL "$(pid_of "$TMP/c64" coordinator)" ||
  fail "ring64: the coordinator had ended before it was killed: $(tail -n 2 "$TMP/c64/logs/coordinator.log")"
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
# once the delayed states flow (the run is past the 0.2 s delay: a fixed 0.5 s after an
# unchecked wait for the clock stood in for that)
check "look-ahead: the run is past the coupling delay" wait_rows "$TMP/look" 30 0.2
stalled=$(pid_of "$TMP/look" node-2)
kill -STOP "$stalled"
sleep 0.7 # not an event: the stall itself, long enough for the others' writes to back up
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
